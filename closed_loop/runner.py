"""The closed loop: plant at 1 ms, controller at 100 Hz, replanning every 100 ms.

As the paper (section V) the simulation is paused while the planner solves by default; the
wall time of each solve is recorded. With a ``latency`` the plant keeps driving on the
previous plan while the new one is computed, and the new plan, planned from the state
predicted for the time it takes over, is driven from then on (:mod:`closed_loop.latency`). Plans are **stitched** by default (docs/design.md, pitfall 1): each
request starts from the previous plan's state at the current time, and from the measured
state when they differ by more than ``stitch_position`` m or ``stitch_speed`` m/s;
``stitching=False`` plans from the measured state as the paper's Algorithm 1 reads.

A run ends at the path's end, at the time limit, when the car leaves the road (lateral
more than ``off_road_margin`` beyond the road's ``half_width``), spins (sideslip above ``max_sideslip``) or stalls
(stands still for ``stall_time``: a planner stuck in front of an obstacle would otherwise run
to the time limit). A planner
failure never stops a run: the planner's fallback plan is used and counted. Moving obstacles
are placed where they stand at each replanning (and predicted per stage by the request).
Every plan that is driven is checked (:func:`nearlimit.plan_check.check_plan`, against the
true obstacle motion and the road's half width) and counted when it fails, whichever planner
made it. Observers get a :class:`StepRecord` every controller step.
"""

from __future__ import annotations

import logging
import math
import time as wallclock
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from closed_loop.car import car_geometry, parabola_margins
from closed_loop.latency import MEASURED, predicted_state, takeover_delay
from controllers.by_name import DEFAULT_CONTROLLER, make_controller
from controllers.speed_loop import ControlOutput
from nearlimit.envelope import AccelerationEnvelope
from nearlimit.horizon import HorizonConfig, prepare_request
from nearlimit.obstacles import CircleObstacle, PlacedObstacle, place_obstacle
from nearlimit.path import ReferencePath
from nearlimit.plan_acceleration import beyond_grip, planned_acceleration
from nearlimit.plan_check import check_plan
from nearlimit.planning import DI, Plan, Planner, PlanRequest
from sim.plant import Plant, PlantOutputs, PlantStateError, S
from sim.vehicle import VehicleParams

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunConfig:
    """Closed-loop settings (the paper's rates by default)."""

    control_period: float = 0.01  # s, controller rate 100 Hz
    replan_period: float = 0.1  # s, the paper's replanning period
    time_limit: float = 120.0  # s
    stitching: bool = True
    stitch_position: float = 1.0  # m
    stitch_speed: float = 1.5  # m/s
    off_road_margin: float = 1.0  # m, beyond half_width + this the car has left the road
    max_sideslip: float = 0.7  # rad, beyond this the car is spinning
    stall_speed: float = 0.3  # m/s, below this the car counts as standing
    stall_time: float = 5.0  # s standing still (after the start) that ends the run as stalled
    end_margin: float = 1.0  # m before the path's end that counts as finished
    horizon: HorizonConfig = field(default_factory=HorizonConfig)
    latency: float | str = 0.0  # s from a request to its plan taking over, or "measured"
    # (each solve's wall time); 0: the simulation pauses while the planner solves (the paper)

    def __post_init__(self):
        if self.latency != MEASURED and not (
            isinstance(self.latency, int | float)
            and not isinstance(self.latency, bool)
            and 0 <= self.latency < math.inf
        ):
            raise ValueError(
                f"latency must be a number of seconds >= 0 or {MEASURED!r}, got {self.latency!r}"
            )
        if not (self.control_period > 0 and self.replan_period > 0):
            raise ValueError(
                f"control and replanning periods must be > 0 s, got {self.control_period} and "
                f"{self.replan_period}"
            )
        steps = self.replan_period / self.control_period
        if abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"the replanning period {self.replan_period} s must be a whole number of "
                f"controller periods ({self.control_period} s)"
            )


@dataclass(frozen=True)
class StepRecord:
    """What observers receive every controller step."""

    time: float  # s, simulation time at the start of the step
    state: np.ndarray  # (14,) plant state
    control: ControlOutput
    outputs: PlantOutputs
    s: float  # m, arc length of the closest path point
    lateral_error: float  # m, signed, against the reference path
    plan: Plan  # the plan being tracked
    request: PlanRequest | None  # the new plan's request, on steps where one takes over
    new_plan: bool  # a new plan takes over at this step (with a latency: made earlier)
    stitched: bool  # the tracked plan's request started from the plan before it
    solve_wall_time: float  # s, the runner's wall time of the tracked plan's plan() call


@dataclass
class Trace:
    """Per-step arrays of a run (filled by the runner)."""

    rows: list = field(default_factory=list)
    plans: list = field(default_factory=list)  # (time, s0, Plan)

    COLUMNS = (
        "t", "x", "y", "psi", "vx", "vy", "yaw_rate", "s", "lateral_error", "steer", "steer_rate",
        "accel_command", "sideslip", "kappa_fl", "kappa_fr", "kappa_rl", "kappa_rr",
        "alpha_fl", "alpha_fr", "alpha_rl", "alpha_rr", "fz_fl", "fz_fr", "fz_rl", "fz_rr",
    )  # fmt: skip

    def array(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, len(self.COLUMNS))

    def column(self, name: str) -> np.ndarray:
        return self.array()[:, self.COLUMNS.index(name)]


@dataclass(frozen=True)
class RunResult:
    """The outcome of a closed-loop run."""

    trace: Trace
    end_reason: str  # finished | time_limit | left_road | spin | stalled | plant_error
    sim_time: float  # s
    wall_time: float  # s
    plans: int
    plan_failures: int
    stitch_resets: int
    unsafe_plans_driven: int  # plans tracked that fail the plan check (nearlimit.plan_check)
    plans_rejected: int  # plans the safety guard rejected before returning another
    emergency_plans: int  # the safety guard's emergency braking plans driven
    max_plan_acceleration: float  # m/s^2, the hardest any driven plan's motion accelerates
    plans_beyond_grip: int  # driven plans asking for more than the envelope gives (GRIP_EXCESS)
    solve_times: np.ndarray  # (plans,) s
    latencies: np.ndarray  # (plans,) s from each driven plan's request to its taking over
    replans_skipped: int  # replanning ticks that came while a solve was under way
    path: ReferencePath
    obstacles: tuple[CircleObstacle, ...]
    half_width: float  # m, the road's drivable half width


def _measured_di_state(x: np.ndarray) -> np.ndarray:
    return np.array([x[S.X], x[S.Y], x[S.PSI], x[S.VX], x[S.VY], x[S.YAW_RATE]])


def _planned_di_state(plan: Plan, time: float) -> np.ndarray:
    if plan.model == "double-integrator" and plan.states.shape[1] == len(DI):
        return np.array([np.interp(time, plan.t, plan.states[:, i]) for i in range(DI.S)])
    xy, heading, speed, _ = plan.sample(time)
    return np.array([xy[0], xy[1], heading, speed, 0.0, 0.0])


def _start_state(
    plan: Plan | None, measured: np.ndarray, time: float, delay: float, config: RunConfig
) -> tuple[np.ndarray, bool]:
    """A request's start state (6,) for ``time`` + ``delay`` s and whether it is stitched:
    the tracked plan's state there when the measured state (6,) at ``time`` is within the
    stitching tolerances of the plan's, else the measured state carried forward by the
    delay (:func:`closed_loop.latency.predicted_state`)."""
    if config.stitching and plan is not None:
        planned = _planned_di_state(plan, time)
        if (
            np.hypot(*(planned[:2] - measured[:2])) <= config.stitch_position
            and abs(planned[DI.VX] - measured[DI.VX]) <= config.stitch_speed
        ):
            return (_planned_di_state(plan, time + delay) if delay > 0 else planned), True
    return (predicted_state(measured, delay) if delay > 0 else measured), False


@dataclass
class _Tally:
    """What the runner counts over the plans it drives (RunResult's fields)."""

    solve_times: list = field(default_factory=list)  # s
    latencies: list = field(default_factory=list)  # s
    failures: int = 0
    resets: int = 0
    unsafe: int = 0
    rejected: int = 0
    emergencies: int = 0
    beyond: int = 0
    skipped: int = 0
    peak_acceleration: float = 0.0

    def drive(self, pending: _Pending, path, half_width, obstacles, car) -> None:
        """Count a plan that takes over: its solve, the guard's work, the plan check."""
        plan = pending.plan
        self.solve_times.append(pending.solve_time)
        self.latencies.append(pending.latency)
        self.failures += not plan.success
        self.rejected += len(plan.rejected)
        self.emergencies += plan.emergency
        self.unsafe += not check_plan(plan, path, half_width, obstacles, car).safe
        acceleration = planned_acceleration(plan)
        self.peak_acceleration = max(
            self.peak_acceleration, float(np.max(acceleration, initial=0.0))
        )
        self.beyond += beyond_grip(acceleration, pending.request.envelope)


@dataclass(frozen=True)
class _Pending:
    """A plan solved, and when it takes over."""

    takeover: float  # s, simulation time
    plan: Plan
    request: PlanRequest
    stitched: bool
    solve_time: float  # s, wall time of plan()
    latency: float  # s, from the request to the takeover


def run_closed_loop(
    planner: Planner,
    path: ReferencePath,
    envelope: AccelerationEnvelope,
    mu: float = 1.0,
    start_speed: float = 10.0,
    obstacles: Sequence[CircleObstacle] = (),
    vehicle: VehicleParams | None = None,
    controller=None,
    config: RunConfig = RunConfig(),
    observers: Sequence[Callable[[StepRecord], None]] = (),
    plant: Plant | None = None,
    progress: Callable[[float], None] | None = None,
    half_width: float = 5.0,
) -> RunResult:
    """Drive ``planner`` on ``path`` (module docstring). ``progress`` gets the arc length."""
    vehicle = vehicle or VehicleParams()
    block = round(config.control_period / 1e-3)
    plant = plant or Plant(vehicle, mu=mu, block=block)
    controller = controller or make_controller(
        DEFAULT_CONTROLLER, vehicle, mu, config.control_period
    )
    controller.reset()
    planner.reset()
    margins = parabola_margins(vehicle)
    car = car_geometry(vehicle)
    static: tuple[PlacedObstacle, ...] = tuple(
        place_obstacle(o, path, margins) for o in obstacles if not o.moving
    )
    moving = tuple(o for o in obstacles if o.moving)
    obstacles = tuple(obstacles)
    tally = _Tally()
    measured_latency = config.latency == MEASURED
    expected_delay = (
        0.0 if measured_latency else takeover_delay(config.latency, config.control_period)
    )
    start_xy = path.position(0.0)
    state = plant.rolling_state(
        start_speed, x=float(start_xy[0]), y=float(start_xy[1]), psi=float(path.heading_at(0.0))
    )
    trace = Trace()
    plan: Plan | None = None
    pending: _Pending | None = None
    tracked: _Pending | None = None  # the plan driven, as it was solved
    s_hint = 0.0
    steps_per_plan = round(config.replan_period / config.control_period)
    t, step, end_reason = 0.0, 0, "time_limit"
    standing_since: float | None = None
    wall_start = wallclock.perf_counter()
    while t < config.time_limit:
        s, lateral = path.project(state[[S.X, S.Y]], s_hint=s_hint)
        s, lateral = float(s), float(lateral)
        s_hint = s
        sideslip = float(np.arctan2(state[S.VY], max(abs(state[S.VX]), 0.5)))
        if s >= path.length - config.end_margin:
            end_reason = "finished"
            break
        if abs(lateral) > half_width + config.off_road_margin:
            end_reason = "left_road"
            break
        if abs(sideslip) > config.max_sideslip:
            end_reason = "spin"
            break
        if abs(state[S.VX]) >= config.stall_speed:
            standing_since = None
        elif standing_since is None:
            standing_since = t
        elif t - standing_since >= config.stall_time:
            end_reason = "stalled"
            break
        new = pending is not None and pending.takeover <= t + 1e-9
        if new:
            tracked, plan, pending = pending, pending.plan, None
            tally.drive(tracked, path, half_width, obstacles, car)
        if step % steps_per_plan == 0 and pending is not None:
            tally.skipped += 1
        elif step % steps_per_plan == 0:
            # No plan yet: the first one is solved before the run starts (closed_loop.latency).
            delay = expected_delay if plan is not None else 0.0
            start, stitched = _start_state(plan, _measured_di_state(state), t, delay, config)
            tally.resets += plan is not None and config.stitching and not stitched
            placed = static + tuple(
                place_obstacle(o, path, margins, time=t + delay) for o in moving
            )
            request = prepare_request(
                start,
                path,
                envelope,
                mu,
                placed,
                time=t + delay,
                s_hint=s,
                config=config.horizon,
                road_half_width=half_width,
                margins=margins,
            )
            solve_start = wallclock.perf_counter()
            solved = planner.plan(request)
            solve_time = wallclock.perf_counter() - solve_start
            if measured_latency:
                expected_delay = takeover_delay(solve_time, config.control_period)
                delay = max(delay, expected_delay) if plan is not None else 0.0
            pending = _Pending(t + delay, solved, request, stitched, solve_time, delay)
            if delay == 0:
                tracked, plan, pending, new = pending, pending.plan, None, True
                tally.drive(tracked, path, half_width, obstacles, car)
        control = controller.step(state, plan, t)
        outputs = plant.outputs(state, control.inputs)
        record = StepRecord(
            t,
            state,
            control,
            outputs,
            s,
            lateral,
            plan,
            tracked.request if new else None,
            new,
            tracked.stitched,
            tracked.solve_time,
        )
        for observer in observers:
            observer(record)
        trace.rows.append(
            (t, *state[[S.X, S.Y, S.PSI, S.VX, S.VY, S.YAW_RATE]], s, lateral, control.inputs[-1], control.steer_rate,
             control.accel_command, sideslip, *outputs.kappa, *outputs.alpha, *outputs.fz)
        )  # fmt: skip
        if new:
            trace.plans.append((t, tracked.request.s0, plan))
        try:
            state = plant.step(state, control.inputs, block)
        except PlantStateError as err:
            logger.warning("plant integration failed at t = %.2f s: %s", t, err)
            end_reason = "plant_error"
            break
        step += 1
        t = step * config.control_period
        if progress and step % 50 == 0:
            progress(s)
    return RunResult(
        trace=trace,
        end_reason=end_reason,
        sim_time=t,
        wall_time=wallclock.perf_counter() - wall_start,
        plans=len(tally.solve_times),
        plan_failures=tally.failures,
        stitch_resets=tally.resets,
        unsafe_plans_driven=tally.unsafe,
        plans_rejected=tally.rejected,
        emergency_plans=tally.emergencies,
        max_plan_acceleration=float(tally.peak_acceleration),
        plans_beyond_grip=tally.beyond,
        solve_times=np.array(tally.solve_times),
        latencies=np.array(tally.latencies),
        replans_skipped=tally.skipped,
        path=path,
        obstacles=obstacles,
        half_width=half_width,
    )
