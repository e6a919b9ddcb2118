"""Sampling the plant for the acceleration envelope (identification, paper section III).

The paper's section III (and its reference [Altche2017]): for a grid of initial
longitudinal speeds v_x0, draw initial lateral speeds v_y0 in [-0.2 v_x0, 0.2 v_x0] (zero
yaw rate), steering angles and wheel torques within the car's limits; simulate; record the
accelerations the tire forces produce. :mod:`identification.fit` fits the paper's shapes to
the sampled sets.

Choices, each measured (README "Acceleration envelope"):

- **State at the start of a sample**: the plant's :meth:`~sim.plant.Plant.rolling_state`:
  wheels rolling at the ground speed, suspension at static equilibrium, yaw rate zero.
- **Inputs**: steering uniform in [-max_steer, max_steer]; half the samples drive (total
  rear torque uniform in [0, drive limit at that speed], split equally: an open
  differential), half brake (total brake torque uniform in [0, the torque that brings the
  front wheels to their 3000 N m cap], split 66/34 front/rear).
- **Hold time**: the body's position and velocities are frozen at the sampled state
  (``Plant(hold_body=True)``) while the wheel spins, roll and pitch evolve under the held
  inputs: the recorded accelerations belong exactly to (v_x0, v_y0, zero yaw rate), with
  the wheel slip settled (milliseconds) and the load transfer developed (pitch mode
  9.6 rad/s, damping ratio 0.38: it overshoots, then rings down). Inputs are held for
  ``hold_time`` = 0.5 s and the accelerations averaged over the last ``average_window`` =
  0.1 s: within 0.5 % of their 1 s values for full braking, full drive and a saturated step
  steer (measured by :func:`hold_time_study`; README "Acceleration envelope"). Letting the
  body move instead changes the state the sample was drawn for: in 0.15 s of full braking
  the speed drops by 1.5 m/s, and at 5 m/s a held steering angle builds enough yaw rate to
  shrink the measured lateral set by a third.
- **What is recorded**: a_x = (sum F_x - F_aero) / M and a_y = sum F_y / M in the vehicle
  frame (what u_x, u_y of f_2di stand for: dV_x/dt and dV_y/dt of eq. (1) free of the
  yaw-rate coupling terms) and a_psi from eq. (2a).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from sim.plant import Plant, S
from sim.vehicle import VehicleParams, drive_torque_limit, split_torques

logger = logging.getLogger(__name__)

CONTROL_BLOCK = 10  # plant steps per call (10 ms at dt = 1 ms)


@dataclass(frozen=True)
class IdentificationConfig:
    """How the envelope is sampled (defaults: enough samples for the fits to converge)."""

    speeds: tuple[float, ...] = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)  # m/s, v_x0 grid
    samples_per_speed: int = 2500
    lateral_speed_ratio: float = 0.2  # v_y0 / v_x0 bound, the paper's 0.2
    hold_time: float = 0.5  # s, inputs held this long (body state frozen)
    average_window: float = 0.1  # s, accelerations averaged over the end of the hold
    seed: int = 0
    chunk: int = 250  # samples per worker task (a fixed split keeps results seed-determined)


@dataclass(frozen=True)
class AccelerationSamples:
    """Sampled inputs and accelerations, arrays (n,)."""

    v0: np.ndarray  # m/s, initial longitudinal speed
    vy0: np.ndarray  # m/s, initial lateral speed
    steer: np.ndarray  # rad
    drive: np.ndarray  # N m, total drive torque
    brake: np.ndarray  # N m, total brake torque
    ax: np.ndarray  # m/s^2
    ay: np.ndarray  # m/s^2
    yaw_acc: np.ndarray  # rad/s^2

    def at_speed(self, v0: float) -> np.ndarray:
        """Boolean mask of the samples drawn at initial speed v0."""
        return np.isclose(self.v0, v0)


_PLANTS: dict = {}


def _plant(vehicle: VehicleParams, mu: float) -> Plant:
    """One compiled plant per worker process and (vehicle, mu)."""
    key = (vehicle, mu)
    if key not in _PLANTS:
        _PLANTS[key] = Plant(vehicle, mu=mu, block=CONTROL_BLOCK, hold_body=True)
    return _PLANTS[key]


def _max_brake_total(vehicle: VehicleParams) -> float:
    """Total brake torque at which the front wheels reach their cap, N m."""
    return 2 * vehicle.max_brake_torque / vehicle.brake_front_share


def _simulate_chunk(task) -> dict[str, np.ndarray]:
    vehicle, mu, config, speed, seed, count = task
    plant = _plant(vehicle, mu)
    rng = np.random.default_rng(seed)
    hold_blocks = max(round(config.hold_time / (plant.dt * CONTROL_BLOCK)), 1)
    average_blocks = min(
        max(round(config.average_window / (plant.dt * CONTROL_BLOCK)), 1), hold_blocks
    )
    out = {k: np.empty(count) for k in ("vy0", "steer", "drive", "brake", "ax", "ay", "yaw_acc")}
    for i in range(count):
        vy0 = rng.uniform(-1.0, 1.0) * config.lateral_speed_ratio * speed
        steer = rng.uniform(-vehicle.max_steer, vehicle.max_steer)
        state = plant.rolling_state(speed, lateral_speed=vy0)
        if rng.random() < 0.5:
            drive = rng.uniform(0.0, 1.0) * drive_torque_limit(vehicle, state[S.OMEGA_RL])
            brake = 0.0
        else:
            drive, brake = 0.0, rng.uniform(0.0, _max_brake_total(vehicle))
        drive_w, brake_w = split_torques(vehicle, drive, brake, state[S.OMEGA_RL])
        inputs = np.concatenate([drive_w, brake_w, [steer]])
        acc = np.zeros(3)
        for block in range(hold_blocks):
            state = plant.step(state, inputs, CONTROL_BLOCK)
            if block >= hold_blocks - average_blocks:
                o = plant.outputs(state, inputs)
                acc += (o.ax, o.ay, o.yaw_acc)
        acc /= average_blocks
        for key, value in zip(
            out,
            (vy0, steer, drive, brake, acc[0], acc[1], acc[2]),
            strict=True,
        ):
            out[key][i] = value
    return out


def sample_accelerations(
    config: IdentificationConfig = IdentificationConfig(),
    vehicle: VehicleParams | None = None,
    mu: float = 1.0,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> AccelerationSamples:
    """Random sampling of the plant (module docstring). Deterministic for a given seed.

    ``workers``: processes (default: all cores; 1 runs in this process). ``progress`` is
    called with the number of samples finished by each completed task.
    """
    vehicle = vehicle or VehicleParams()
    tasks = []
    seeds = np.random.SeedSequence(config.seed).spawn(len(config.speeds))
    for speed, seed in zip(config.speeds, seeds, strict=True):
        chunks = -(-config.samples_per_speed // config.chunk)
        for k, child in enumerate(seed.spawn(chunks)):
            count = min(config.chunk, config.samples_per_speed - k * config.chunk)
            tasks.append((vehicle, float(mu), config, float(speed), child, count))
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        results = []
        for task in tasks:
            results.append(_simulate_chunk(task))
            if progress:
                progress(task[-1])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = []
            for task, result in zip(tasks, pool.map(_simulate_chunk, tasks), strict=True):
                results.append(result)
                if progress:
                    progress(task[-1])
    v0 = np.concatenate([np.full(t[-1], t[3]) for t in tasks])
    merged = {k: np.concatenate([r[k] for r in results]) for k in results[0]}
    return AccelerationSamples(v0=v0, **merged)


def hold_time_study(
    vehicle: VehicleParams | None = None,
    speed: float = 20.0,
    config: IdentificationConfig = IdentificationConfig(),
    settle: float = 1.0,
) -> dict[str, float]:
    """How far the hold-and-average estimate is from the settled accelerations.

    Three extreme samples at ``speed`` (full braking, full drive, a saturated step steer
    sliding at v_y0 = -0.1 v_x0): for each, the relative difference between the acceleration
    averaged as :func:`sample_accelerations` does and its value averaged over the last
    ``average_window`` of a ``settle``-second hold. Returns {case: relative difference}.
    """
    vehicle = vehicle or VehicleParams()
    plant = _plant(vehicle, 1.0)
    period = plant.dt * CONTROL_BLOCK
    hold, window, total = (
        round(t / period) for t in (config.hold_time, config.average_window, settle)
    )
    cases = {
        "full braking": (0.0, _max_brake_total(vehicle), 0.0, 0.0, 0),
        "full drive": (vehicle.max_drive_torque, 0.0, 0.0, 0.0, 0),
        "step steer": (0.0, 0.0, 0.3, -0.1, 1),
    }
    result = {}
    for name, (drive, brake, steer, vy_ratio, axis) in cases.items():
        state = plant.rolling_state(speed, lateral_speed=vy_ratio * speed)
        drive_w, brake_w = split_torques(vehicle, drive, brake, state[S.OMEGA_RL])
        inputs = np.concatenate([drive_w, brake_w, [steer]])
        trace = []
        for _ in range(total):
            state = plant.step(state, inputs, CONTROL_BLOCK)
            o = plant.outputs(state, inputs)
            trace.append((o.ax, o.ay)[axis])
        trace = np.array(trace)
        estimate, settled = trace[hold - window : hold].mean(), trace[-window:].mean()
        result[name] = float(abs(estimate - settled) / abs(settled))
    return result
