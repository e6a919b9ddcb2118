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


# ---------------------------------------------------------------- planners
REFERENCE_OF = {"nlp": "nlp-converged", "kinematic": "kinematic-converged", "scp": "nlp-converged"}


@dataclass(frozen=True)
class RecordedRequest:
    """What rebuilds one planning request: scenario, time, double-integrator state, s hint."""

    scenario: str
    time: float
    state: tuple[float, ...]
    s_hint: float


def record_requests(per_scenario: int = 120) -> list[RecordedRequest]:
    """Requests met along the paper's path (with and without obstacles) by the converged
    double-integrator planner when each plan is followed exactly for 0.1 s (plan stitching),
    so the set is fixed by the code and the shipped envelope."""
    from experiments.scenario import load_scenario
    from nearlimit.envelope import identified_envelope
    from nearlimit.horizon import prepare_request
    from nearlimit.obstacles import place_obstacle
    from nearlimit.planning import DI
    from planner_nlp import NlpPlanner

    envelope = identified_envelope()
    recorded = []
    for name in ("paper-lap", "paper-obstacles"):
        scenario = load_scenario(name)
        placed = tuple(place_obstacle(o, scenario.path) for o in scenario.obstacles)
        planner = NlpPlanner(mode="converged", gamma=envelope.gamma)
        start = scenario.path.position(0.0)
        state = np.array(
            [
                start[0],
                start[1],
                float(scenario.path.heading_at(0.0)),
                scenario.start_speed,
                0.0,
                0.0,
            ]
        )
        t, s_hint = 0.0, 0.0
        for _ in range(per_scenario):
            recorded.append(RecordedRequest(name, t, tuple(float(v) for v in state), s_hint))
            request = prepare_request(
                state,
                scenario.path,
                envelope,
                scenario.mu,
                placed,
                time=t,
                s_hint=s_hint,
                road_half_width=scenario.half_width,
            )
            plan = planner.plan(request)
            t, s_hint = t + 0.1, request.s0
            if plan.states.shape[1] == 7:
                state = np.array([np.interp(t, plan.t, plan.states[:, i]) for i in range(DI.S)])
            else:
                xy, heading, speed, _ = plan.sample(t)
                state = np.array([xy[0], xy[1], heading, speed, 0.0, 0.0])
    return recorded


def rebuild_requests(recorded: list[RecordedRequest]):
    """PlanRequests from recorded rows (scenarios loaded once)."""
    from experiments.scenario import load_scenario
    from nearlimit.envelope import identified_envelope
    from nearlimit.horizon import prepare_request
    from nearlimit.obstacles import place_obstacle

    envelope = identified_envelope()
    cache = {}
    requests = []
    for row in recorded:
        if row.scenario not in cache:
            scenario = load_scenario(row.scenario)
            cache[row.scenario] = (
                scenario,
                tuple(place_obstacle(o, scenario.path) for o in scenario.obstacles),
            )
        scenario, placed = cache[row.scenario]
        requests.append(
            prepare_request(
                np.array(row.state),
                scenario.path,
                envelope,
                scenario.mu,
                placed,
                time=row.time,
                s_hint=row.s_hint,
                road_half_width=scenario.half_width,
            )
        )
    return requests


@dataclass(frozen=True)
class PlannerBench:
    """One planner over the recorded requests (docs/design.md "Benchmark report")."""

    median_ms: float  # wall time of plan(), median
    p95_ms: float
    iterations_median: float
    failures: int
    cost_gap_median: (
        float  # (J - J_converged) / max(J_converged, 1), same request; NaN for a reference
    )
    solver_median_ms: float  # time inside the numerical solver (QPs or IPOPT)
    requests: int


def bench_planners(
    names=("nlp", "nlp-converged", "kinematic", "kinematic-converged", "scp"), recorded=None
) -> dict[str, PlannerBench]:
    """Solve the recorded requests in order with each planner (warm starts as in a closed loop).
    The planners are measured bare, without the stall escape (whose extra solves the closed
    loop's solve-time statistics include)."""
    from experiments.planners import make_planner
    from nearlimit.envelope import identified_envelope

    recorded = recorded or record_requests()
    requests = rebuild_requests(recorded)
    envelope = identified_envelope()
    plans = {}
    for name in dict.fromkeys([*names, *(REFERENCE_OF[n] for n in names if n in REFERENCE_OF)]):
        planner = make_planner(name, envelope, stall_escape=False, safety_guard=False)
        out, previous = [], None
        for request in requests:
            if previous is not None and (request.time <= previous.time):
                planner.reset()  # a new scenario starts
            out.append(planner.plan(request))
            previous = request
        plans[name] = out
    report = {}
    for name in names:
        out = plans[name]
        times = np.array([p.solve_time_s for p in out]) * 1e3
        gaps = []
        if name in REFERENCE_OF:
            for p, ref in zip(out, plans[REFERENCE_OF[name]], strict=True):
                if p.success and ref.success:
                    gaps.append((p.cost - ref.cost) / max(ref.cost, 1.0))
        report[name] = PlannerBench(
            median_ms=float(np.median(times)),
            p95_ms=float(np.percentile(times, 95)),
            iterations_median=float(np.median([p.iterations for p in out])),
            failures=int(sum(not p.success for p in out)),
            cost_gap_median=float(np.median(gaps)) if gaps else float("nan"),
            solver_median_ms=float(np.median([p.solver_time_s for p in out]) * 1e3),
            requests=len(out),
        )
    return report


def sweep_scp(
    trust_weights=(1.0, 0.1, 0.01), iterations=(2, 3, 5), per_scenario: int = 60
) -> list[dict]:
    """SCP cost gap and time against trust weight and iteration count (README "planner_convex")."""
    from nearlimit.envelope import identified_envelope
    from planner_convex import ScpPlanner, ScpSettings
    from planner_nlp import NlpPlanner

    envelope = identified_envelope()
    requests = rebuild_requests(record_requests(per_scenario))

    def solve_all(planner):
        out, previous = [], None
        for request in requests:
            if previous is not None and request.time <= previous.time:
                planner.reset()
            out.append(planner.plan(request))
            previous = request
        return out

    reference = solve_all(NlpPlanner(mode="converged", gamma=envelope.gamma))
    rows = []
    for rho in trust_weights:
        for count in iterations:
            plans = solve_all(
                ScpPlanner(
                    gamma=envelope.gamma,
                    settings=ScpSettings(max_iterations=count, trust_weight=rho),
                )
            )
            gaps = [
                (p.cost - r.cost) / max(r.cost, 1.0)
                for p, r in zip(plans, reference, strict=True)
                if p.success and r.success
            ]
            rows.append(
                {
                    "trust_weight": rho,
                    "iterations": count,
                    "median_ms": float(np.median([p.solve_time_s for p in plans]) * 1e3),
                    "cost_gap_median": float(np.median(gaps)),
                    "failures": int(sum(not p.success for p in plans)),
                }
            )
    return rows
