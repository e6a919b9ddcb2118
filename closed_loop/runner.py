"""The closed loop: plant at 1 ms, controller at 100 Hz, replanning every 100 ms.

As the paper (section V) the simulation is paused while the planner solves; the wall time
of each solve is recorded. Plans are **stitched** by default (docs/design.md, pitfall 1): each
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
import time as wallclock
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from closed_loop.car import car_geometry, parabola_margins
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

    def __post_init__(self):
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
    request: PlanRequest | None  # the request, on steps where a new plan was made
    new_plan: bool
    stitched: bool  # the last request started from the previous plan
    solve_wall_time: float  # s, the runner's wall time of the last plan() call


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
    unsafe, rejected, emergencies, beyond = 0, 0, 0, 0
    peak_acceleration = 0.0
    start_xy = path.position(0.0)
    state = plant.rolling_state(
        start_speed, x=float(start_xy[0]), y=float(start_xy[1]), psi=float(path.heading_at(0.0))
    )
    trace = Trace()
    solve_times, failures, resets = [], 0, 0
    plan: Plan | None = None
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
        request = None
        stitched = False
        if step % steps_per_plan == 0:
            measured = _measured_di_state(state)
            start = measured
            if config.stitching and plan is not None:
                planned = _planned_di_state(plan, t)
                if (
                    np.hypot(*(planned[:2] - measured[:2])) <= config.stitch_position
                    and abs(planned[DI.VX] - measured[DI.VX]) <= config.stitch_speed
                ):
                    start, stitched = planned, True
                else:
                    resets += 1
            placed = static + tuple(place_obstacle(o, path, margins, time=t) for o in moving)
            request = prepare_request(
                start,
                path,
                envelope,
                mu,
                placed,
                time=t,
                s_hint=s,
                config=config.horizon,
                road_half_width=half_width,
            )
            solve_start = wallclock.perf_counter()
            plan = planner.plan(request)
            solve_times.append(wallclock.perf_counter() - solve_start)
            failures += not plan.success
            rejected += len(plan.rejected)
            emergencies += plan.emergency
            unsafe += not check_plan(plan, path, half_width, tuple(obstacles), car).safe
            acceleration = planned_acceleration(plan)
            peak_acceleration = max(peak_acceleration, float(np.max(acceleration, initial=0.0)))
            beyond += beyond_grip(acceleration, request.envelope)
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
            request,
            request is not None,
            stitched,
            solve_times[-1],
        )
        for observer in observers:
            observer(record)
        trace.rows.append(
            (t, *state[[S.X, S.Y, S.PSI, S.VX, S.VY, S.YAW_RATE]], s, lateral, control.inputs[-1], control.steer_rate,
             control.accel_command, sideslip, *outputs.kappa, *outputs.alpha, *outputs.fz)
        )  # fmt: skip
        if request is not None:
            trace.plans.append((t, request.s0, plan))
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
        plans=len(solve_times),
        plan_failures=failures,
        stitch_resets=resets,
        unsafe_plans_driven=unsafe,
        plans_rejected=rejected,
        emergency_plans=emergencies,
        max_plan_acceleration=float(peak_acceleration),
        plans_beyond_grip=beyond,
        solve_times=np.array(solve_times),
        path=path,
        obstacles=tuple(obstacles),
        half_width=half_width,
    )
