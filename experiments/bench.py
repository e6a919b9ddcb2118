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
BENCH_PLANNERS = ("nlp", "nlp-converged", "kinematic", "kinematic-converged", "scp")
REFERENCE_OF = {"nlp": "nlp-converged", "kinematic": "kinematic-converged", "scp": "nlp-converged"}


CLOSED_LOOP_SCENARIOS = ("paper-lap", "paper-obstacles", "random:3", "random-moving:5")


@dataclass(frozen=True)
class RecordedRequest:
    """What rebuilds one planning request: scenario (a built-in name, ``random:SEED`` or
    ``random-moving:SEED``), time (s), double-integrator start state (6,) and the s hint (m)."""

    scenario: str
    time: float
    state: tuple[float, ...]
    s_hint: float


def bench_scenario(key: str):
    """The scenario a recorded request names (built-in, or a random one by seed)."""
    from experiments.random_scenario import random_scenario
    from experiments.scenario import load_scenario, parse_scenario
    from experiments.sweep_file import RANDOM_KINDS

    kind, _, seed = key.partition(":")
    if kind in RANDOM_KINDS:
        return parse_scenario(random_scenario(int(seed), moving=RANDOM_KINDS[kind]), key, key)
    return load_scenario(key)


def record_requests(per_scenario: int = 120) -> list[RecordedRequest]:
    """Requests met along the paper's path (with and without obstacles) by the converged
    double-integrator planner when each plan is followed exactly for 0.1 s (plan stitching),
    so the set is fixed by the code and the shipped envelope."""
    from nearlimit.envelope import identified_envelope
    from nearlimit.planning import DI
    from planner_nlp import NlpPlanner

    envelope = identified_envelope()
    recorded = []
    for name in ("paper-lap", "paper-obstacles"):
        case = BenchCase.of(name)
        scenario = case.scenario
        planner = NlpPlanner(mode="converged", gamma=envelope.gamma)
        start = scenario.path.position(0.0)
        heading = float(scenario.path.heading_at(0.0))
        state = np.array([start[0], start[1], heading, scenario.start_speed, 0.0, 0.0])
        t, s_hint = 0.0, 0.0
        for _ in range(per_scenario):
            row = RecordedRequest(name, t, tuple(float(v) for v in state), s_hint)
            recorded.append(row)
            request = prepare_recorded(row, case, envelope)
            plan = planner.plan(request)
            t, s_hint = t + 0.1, request.s0
            if plan.states.shape[1] == 7:
                state = np.array([np.interp(t, plan.t, plan.states[:, i]) for i in range(DI.S)])
            else:
                xy, heading, speed, _ = plan.sample(t)
                state = np.array([xy[0], xy[1], heading, speed, 0.0, 0.0])
    return recorded


def record_closed_loop_requests(
    scenarios: tuple[str, ...] = CLOSED_LOOP_SCENARIOS,
    per_scenario: int = 120,
    time_limit: float | None = None,
    observe_request=None,
) -> list[RecordedRequest]:
    """Requests met in closed loop on the plant: every replanning of the real-time nlp planner
    as ``nearlimit run`` drives it (stall escape, safety guard, Stanley), ``per_scenario`` of
    them spread evenly over each run (its start state after stitching, time and s hint).
    ``time_limit``: simulated seconds per run (default the scenario's own);
    ``observe_request(row, request)`` sees every row with the PlanRequest the run planned on."""
    from experiments.comparison import run_planner

    recorded = []
    for key in scenarios:
        rows = []

        def observe(record, key=key, rows=rows):
            if record.new_plan:
                state = tuple(float(v) for v in record.request.state)
                rows.append(RecordedRequest(key, record.time, state, record.s))
                if observe_request is not None:
                    observe_request(rows[-1], record.request)

        run_planner(bench_scenario(key), "nlp", time_limit=time_limit, observers=(observe,))
        keep = np.unique(np.linspace(0, len(rows) - 1, min(per_scenario, len(rows))).round())
        recorded.extend(rows[int(i)] for i in keep)
    return recorded


@dataclass(frozen=True)
class BenchCase:
    """A recorded request's scenario as the closed loop holds it: its static obstacles
    placed once (with the default car's parabola margins), the moving ones placed anew at
    each replanning."""

    scenario: object  # experiments.scenario.Scenario
    static: tuple  # (PlacedObstacle, ...)
    moving: tuple  # (CircleObstacle, ...)
    margins: object  # nearlimit.obstacles.ParabolaMargins

    @classmethod
    def of(cls, key: str) -> BenchCase:
        from closed_loop.car import parabola_margins
        from nearlimit.obstacles import place_obstacle
        from sim.vehicle import VehicleParams

        scenario = bench_scenario(key)
        margins = parabola_margins(VehicleParams())
        static = tuple(
            place_obstacle(o, scenario.path, margins) for o in scenario.obstacles if not o.moving
        )
        return cls(scenario, static, tuple(o for o in scenario.obstacles if o.moving), margins)


def prepare_recorded(row: RecordedRequest, case: BenchCase, envelope):
    """The request of a recorded row as the closed loop builds it at each replanning: the
    moving obstacles placed where they stand at its time, then Algorithm 1 on its state."""
    from nearlimit.horizon import prepare_request
    from nearlimit.obstacles import place_obstacle

    path = case.scenario.path
    moving = tuple(place_obstacle(o, path, case.margins, time=row.time) for o in case.moving)
    return prepare_request(
        np.array(row.state),
        path,
        envelope,
        case.scenario.mu,
        case.static + moving,
        time=row.time,
        s_hint=row.s_hint,
        road_half_width=case.scenario.half_width,
        margins=case.margins,
    )


def _cases(recorded: list[RecordedRequest]) -> dict[str, BenchCase]:
    return {key: BenchCase.of(key) for key in dict.fromkeys(r.scenario for r in recorded)}


def rebuild_requests(recorded: list[RecordedRequest]):
    """PlanRequests from recorded rows (scenarios loaded once)."""
    from nearlimit.envelope import identified_envelope

    envelope = identified_envelope()
    cases = _cases(recorded)
    return [prepare_recorded(row, cases[row.scenario], envelope) for row in recorded]


@dataclass(frozen=True)
class PlannerBench:
    """One planner over the recorded requests (docs/design.md "Benchmark report")."""

    median_ms: float  # wall time of plan(), median
    p95_ms: float
    end_to_end_median_ms: float  # prepare_request (Algorithm 1) + plan(), median
    end_to_end_p95_ms: float
    iterations_median: float
    failures: int
    cost_gap_median: float  # (J - J_converged) / max(J_converged, 1), same request; NaN for
    # a reference
    solver_median_ms: float  # time inside the numerical solver (QPs or IPOPT)
    requests: int


def _replan_all(planner, recorded: list[RecordedRequest], cases: dict, envelope):
    """Each recorded row in order as the closed loop replans: Algorithm 1, then plan();
    (plans, plan() wall times (n,) s, Algorithm 1 + plan() wall times (n,) s)."""
    plans, plan_s, total_s, previous = [], [], [], None
    for row in recorded:
        if previous is not None and (
            row.time <= previous.time or row.scenario != previous.scenario
        ):
            planner.reset()  # a new scenario starts
        start = time.perf_counter()
        request = prepare_recorded(row, cases[row.scenario], envelope)
        prepared = time.perf_counter()
        plans.append(planner.plan(request))
        done = time.perf_counter()
        plan_s.append(done - prepared)
        total_s.append(done - start)
        previous = row
    return plans, np.array(plan_s), np.array(total_s)


def bench_planners(
    names: tuple[str, ...] | list[str] | None = None,
    recorded: list[RecordedRequest] | None = None,
) -> dict[str, PlannerBench]:
    """Replan the recorded requests in order with each planner (warm starts as in a closed
    loop), timing Algorithm 1 and plan() (the whole replanning step) and plan() alone. The
    planners are measured bare, without the stall escape and the safety guard (whose extra
    solves and plan check the closed loop's solve-time statistics include)."""
    from experiments.planners import make_planner
    from nearlimit.envelope import identified_envelope

    names = tuple(names or BENCH_PLANNERS)
    recorded = recorded or record_requests()
    envelope = identified_envelope()
    cases = _cases(recorded)
    runs = {}
    for name in dict.fromkeys([*names, *(REFERENCE_OF[n] for n in names if n in REFERENCE_OF)]):
        planner = make_planner(name, envelope, stall_escape=False, safety_guard=False)
        runs[name] = _replan_all(planner, recorded, cases, envelope)
    report = {}
    for name in names:
        out, plan_s, total_s = runs[name]
        gaps = []
        if name in REFERENCE_OF:
            for p, ref in zip(out, runs[REFERENCE_OF[name]][0], strict=True):
                if p.success and ref.success:
                    gaps.append((p.cost - ref.cost) / max(ref.cost, 1.0))
        report[name] = PlannerBench(
            median_ms=float(np.median(plan_s) * 1e3),
            p95_ms=float(np.percentile(plan_s, 95) * 1e3),
            end_to_end_median_ms=float(np.median(total_s) * 1e3),
            end_to_end_p95_ms=float(np.percentile(total_s, 95) * 1e3),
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
