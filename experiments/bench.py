"""Benchmarks: the plant's real-time factor (and, as planners land, their solve times).

Speed is measured here, never asserted in unit tests. Each figure is a median over repeats
in one process, next to a reference measured in the same run (e.g. the compiled plant
against CasADi's virtual machine), so ratios stay meaningful on a noisy shared machine.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import numpy as np

from sim.plant import N_INPUTS, Plant, U


@dataclass(frozen=True)
class PlantBench:
    """Plant speed: simulated seconds per wall-clock second, median over repeats."""

    real_time_factor: float  # compiled step (JIT when a C compiler is present)
    real_time_factor_vm: float  # CasADi's SX virtual machine, same run
    step_us: float  # wall time per 1 ms integration step, microseconds
    sim_seconds: float  # simulated time per repeat, s
    repeats: int


def _time_lap(plant: Plant, sim_seconds: float, control_period_steps: int) -> float:
    """Wall time to simulate ``sim_seconds`` with inputs changing every control period."""
    state = plant.rolling_state(15.0)
    inputs = np.zeros(N_INPUTS)
    calls = round(sim_seconds / (plant.dt * control_period_steps))
    start = time.perf_counter()
    for k in range(calls):
        # A slalom with throttle: the tire works in its nonlinear range, as on a lap.
        inputs[U.STEER] = 0.04 * np.sin(0.5 * k * plant.dt * control_period_steps)
        inputs[U.DRIVE_RL] = inputs[U.DRIVE_RR] = 150.0
        state = plant.step(state, inputs, control_period_steps)
    return time.perf_counter() - start


def bench_plant(
    sim_seconds: float = 60.0, repeats: int = 5, control_period_steps: int = 10
) -> PlantBench:
    """Real-time factor of the plant over a ``sim_seconds`` lap, stepped as the closed loop does."""
    compiled = Plant(block=control_period_steps)
    interpreted = Plant(block=control_period_steps, jit=False)
    walls = [_time_lap(compiled, sim_seconds, control_period_steps) for _ in range(repeats)]
    walls_vm = [_time_lap(interpreted, sim_seconds, control_period_steps) for _ in range(repeats)]
    wall, wall_vm = statistics.median(walls), statistics.median(walls_vm)
    return PlantBench(
        real_time_factor=sim_seconds / wall,
        real_time_factor_vm=sim_seconds / wall_vm,
        step_us=wall / (sim_seconds / compiled.dt) * 1e6,
        sim_seconds=sim_seconds,
        repeats=repeats,
    )
