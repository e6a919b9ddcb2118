"""The run summary of docs/design.md ("Run summary"), computed from a closed-loop trace."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from closed_loop.car import car_geometry
from closed_loop.runner import RunResult
from nearlimit.envelope import AccelerationEnvelope
from nearlimit.obstacles import footprint_clearance
from nearlimit.plan_check import footprint_offsets
from nearlimit.qss import qss_profile
from sim.vehicle import VehicleParams


@dataclass(frozen=True)
class RunSummary:
    """The run summary (summary.json), every field as docs/design.md "Run summary" lists it."""

    scenario: str
    planner: str
    finished: bool
    end_reason: str
    sim_time_s: float
    distance_m: float
    mean_speed_mps: float
    max_speed_mps: float
    lateral_error_rms_m: float
    lateral_error_max_m: float
    min_obstacle_clearance_m: float | None  # footprint to circle, negative = collision
    collisions: int  # obstacles the footprint touched
    plans: int
    plan_failures: int
    solve_time_ms: dict  # median, p95, max
    latency_ms: dict  # median, max: from each driven plan's request to its taking over
    replans_skipped: int  # replanning ticks skipped while a solve was under way (latency)
    wall_time_s: float
    qss_lap_time_s: float
    lap_time_ratio_to_qss: float | None  # None when the lap did not finish
    limit_lap_time_s: float | None  # the car's limit lap (limit.lap), None when not given
    lap_time_ratio_to_limit: float | None  # None when the lap did not finish or no limit
    max_sideslip_deg: float
    stitch_resets: int
    half_width_m: float  # the road's drivable half width
    road_departures: int  # times the footprint left the road (a corner beyond half_width)
    max_footprint_offset_m: float  # farthest footprint corner from the path
    unsafe_plans_driven: int  # driven plans that fail the plan check (must be 0 for MPCs)
    plans_rejected: int  # plans the safety guard rejected
    emergency_plans: int  # emergency braking plans driven
    max_plan_acceleration_mps2: float  # the hardest a driven plan's own motion accelerates
    plans_beyond_grip: int  # driven plans asking for more than 1.1x the envelope's reach
    blocked_by: int | None  # 1-based obstacle the car stopped in front of (end_reason stalled)

    def to_dict(self) -> dict:
        return asdict(self)


def obstacle_clearances(result: RunResult, vehicle: VehicleParams) -> np.ndarray:
    """(steps, obstacles) distance from the car's footprint to each obstacle circle, m."""
    trace = result.trace.array()
    if not result.obstacles or len(trace) == 0:
        return np.zeros((len(trace), 0))
    t, xy, psi = trace[:, 0], trace[:, 1:3], trace[:, 3]
    columns = [
        footprint_clearance(
            xy,
            psi,
            vehicle.length / 2,
            vehicle.width / 2,
            o.centre_at(t),
            o.radius,
        )
        for o in result.obstacles
    ]
    return np.column_stack(columns)


def trace_footprint_offsets(result: RunResult, vehicle: VehicleParams) -> np.ndarray:
    """(steps,) the largest lateral offset of the footprint's corners from the path, m."""
    trace = result.trace
    if not trace.rows:
        return np.zeros(0)
    relative = trace.column("psi") - result.path.heading_at(trace.column("s"))
    return footprint_offsets(trace.column("lateral_error"), relative, car_geometry(vehicle))


def departures(offsets: np.ndarray, half_width: float) -> int:
    """How many times the footprint went from on the road to off it."""
    off = offsets > half_width
    return int(np.sum(off[1:] & ~off[:-1]) + (off[0] if len(off) else 0))


def blocking_obstacle(result: RunResult, clearances: np.ndarray) -> int | None:
    """The 1-based obstacle nearest to the car when a run stalled (None otherwise)."""
    if result.end_reason != "stalled" or clearances.size == 0:
        return None
    return int(np.argmin(clearances[-1])) + 1


def summarize(
    result: RunResult,
    scenario: str,
    planner: str,
    envelope: AccelerationEnvelope,
    mu: float,
    start_speed: float,
    vehicle: VehicleParams | None = None,
    limit_lap_time: float | None = None,
) -> RunSummary:
    """Summary of a run; the QSS lap uses ``envelope`` scaled to ``mu``. ``limit_lap_time``
    (s) is the car's limit lap of the same path, mu and start speed, computed by the caller
    (``limit.lap.limit_lap``: this floor cannot import it)."""
    vehicle = vehicle or VehicleParams()
    trace = result.trace
    lateral = trace.column("lateral_error")
    speed = np.hypot(trace.column("vx"), trace.column("vy"))
    xy = np.column_stack([trace.column("x"), trace.column("y")])
    distance = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0
    clearances = obstacle_clearances(result, vehicle)
    offsets = trace_footprint_offsets(result, vehicle)
    qss = qss_profile(result.path, envelope.scaled(mu), start_speed)
    finished = result.end_reason == "finished"
    times = result.solve_times * 1e3 if result.plans else np.zeros(1)
    latencies = result.latencies * 1e3 if result.plans else np.zeros(1)
    return RunSummary(
        scenario=scenario,
        planner=planner,
        finished=finished,
        end_reason=result.end_reason,
        sim_time_s=float(result.sim_time),
        distance_m=distance,
        mean_speed_mps=distance / result.sim_time if result.sim_time > 0 else 0.0,
        max_speed_mps=float(speed.max()) if len(speed) else 0.0,
        lateral_error_rms_m=float(np.sqrt(np.mean(lateral**2))) if len(lateral) else 0.0,
        lateral_error_max_m=float(np.abs(lateral).max()) if len(lateral) else 0.0,
        min_obstacle_clearance_m=float(clearances.min()) if clearances.size else None,
        collisions=int(np.sum(np.any(clearances < 0, axis=0))) if clearances.size else 0,
        plans=result.plans,
        plan_failures=result.plan_failures,
        solve_time_ms={
            "median": float(np.median(times)),
            "p95": float(np.percentile(times, 95)),
            "max": float(times.max()),
        },
        latency_ms={"median": float(np.median(latencies)), "max": float(latencies.max())},
        replans_skipped=result.replans_skipped,
        wall_time_s=float(result.wall_time),
        qss_lap_time_s=qss.lap_time,
        lap_time_ratio_to_qss=float(result.sim_time / qss.lap_time) if finished else None,
        limit_lap_time_s=limit_lap_time,
        lap_time_ratio_to_limit=float(result.sim_time / limit_lap_time)
        if finished and limit_lap_time
        else None,
        max_sideslip_deg=float(np.degrees(np.abs(trace.column("sideslip")).max()))
        if len(lateral)
        else 0.0,
        stitch_resets=result.stitch_resets,
        half_width_m=result.half_width,
        road_departures=departures(offsets, result.half_width),
        max_footprint_offset_m=float(offsets.max()) if offsets.size else 0.0,
        unsafe_plans_driven=result.unsafe_plans_driven,
        plans_rejected=result.plans_rejected,
        emergency_plans=result.emergency_plans,
        max_plan_acceleration_mps2=result.max_plan_acceleration,
        plans_beyond_grip=result.plans_beyond_grip,
        blocked_by=blocking_obstacle(result, clearances),
    )
