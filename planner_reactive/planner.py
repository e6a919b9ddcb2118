"""The CommonRoad reactive planner (Werling et al. 2010) as a :class:`nearlimit.planning.Planner`.

At each request :class:`ReactivePlanner` replans from the request's state: the path around s0
becomes the reactive planner's reference (its curvilinear frame), the request's obstacles at
their predicted positions and the road's outline its collision checker (:mod:`planner_reactive.
scene`, in the local frame of :mod:`planner_reactive.frame`); it samples lateral end offsets
within the road's half width less the car's half width, the margin and the edge slack, end
speeds from v0 - braking_share |a_min(v0)| T to the lower of v0 + accel_share a_max(v0) T and
the clear-road QSS ahead (:class:`~planner_reactive.settings.ReactiveSettings`), and keeps
only samples inside the envelope and under the QSS speed (:mod:`planner_reactive.limits`).
Its best collision-free sample becomes the :class:`~nearlimit.planning.Plan` (the centre of
gravity's positions, headings, speeds at the sample times), tracked by the same controller.

The car's initial curvature and acceleration continue the previous plan at the request's time
(the runner stitches plans: its state is the previous plan's there); without one, the curvature
is the yaw rate over the speed and the acceleration 0.

When no level holds a sample, or ``commonroad_rp`` raises (it raises a bare ``Exception`` for a
car heading against the reference, an ``AssertionError`` or a ``TypeError`` at a standstill it
cannot sample), the plan is :func:`nearlimit.fallback.fallback_plan`: the previous plan shifted
to the request's time, or braking along the reference at ``fallback_deceleration`` (as the
MPCs), flagged ``success=False, fallback=True`` with the reason in its message.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.envelope import AccelerationEnvelope
from nearlimit.fallback import fallback_plan
from nearlimit.path import ReferencePath
from nearlimit.planning import DI, Plan, PlanRequest
from nearlimit.qss import SpeedProfile, qss_profile
from planner_reactive.extra import require_commonroad
from planner_reactive.frame import LocalFrame
from planner_reactive.limits import SampleCost
from planner_reactive.scene import collision_checker, coordinate_system, reference_points
from planner_reactive.settings import ReactiveSettings

logger = logging.getLogger(__name__)


def commonroad_planner(car: CarGeometry, settings: ReactiveSettings):
    """``commonroad_rp``'s planner configured for ``car`` and ``settings``: the car's footprint,
    axle distances and steering limit, the plant's steering rate, one process (no worker pool:
    the machine's cores are the closed loop's), sampling as the settings say, its own log quiet
    below errors. Its ``a_max`` is set per request (the envelope's alpha at the request's mu)."""
    from commonroad.scenario.scenario import Scenario
    from commonroad_rp.reactive_planner import ReactivePlanner as CommonRoadReactivePlanner
    from commonroad_rp.utility.config import (
        DebugConfiguration,
        PlanningConfiguration,
        ReactivePlannerConfiguration,
        SamplingConfiguration,
        VehicleConfiguration,
    )

    config = ReactivePlannerConfiguration(
        vehicle=VehicleConfiguration(
            length=2 * car.half_length,
            width=2 * car.half_width,
            wb_front_axle=car.cg_to_front,
            wb_rear_axle=car.cg_to_rear,
            v_switch=float("inf"),  # no power-limit fall-off: a_max(v) is checked in limits
            delta_min=-car.max_steer,
            delta_max=car.max_steer,
            v_delta_min=-settings.max_steer_rate,
            v_delta_max=settings.max_steer_rate,
        ),
        planning=PlanningConfiguration(dt=settings.dt, time_steps_computation=settings.steps),
        sampling=SamplingConfiguration(
            num_sampling_levels=settings.levels,
            t_min=settings.t_min,
            vel_init_samples=settings.v_samples,
            pos_init_samples=settings.d_samples,
        ),
        debug=DebugConfiguration(multiproc=False, logging_level="ERROR"),
    )
    config.scenario = Scenario(dt=settings.dt)
    return CommonRoadReactivePlanner(config)


class ReactivePlanner:
    """The CommonRoad reactive planner on ``path`` with a road of ``half_width`` m either side
    (module docstring). ``car``: the footprint, axles and steering limit it plans for."""

    model = "frenet"  # Plan.states: (N+1, 1) the planned curvature, 1/m

    def __init__(
        self,
        path: ReferencePath,
        half_width: float,
        car: CarGeometry | None = None,
        settings: ReactiveSettings | None = None,
        name: str = "reactive",
    ):
        require_commonroad()
        self.car = car or CarGeometry()
        self.settings = settings or ReactiveSettings()
        room = half_width - self.settings.margin - self.settings.edge_slack
        self.room = room - self.car.half_width  # m, the largest lateral end offset sampled
        if not self.room > 0:
            raise ValueError(
                f"reactive planner: a road of half width {half_width} m leaves no lateral room "
                f"for a car {2 * self.car.half_width} m wide with a margin of "
                f"{self.settings.margin + self.settings.edge_slack} m"
            )
        self.path = path
        self.half_width = half_width
        self.name = name
        self._planner = commonroad_planner(self.car, self.settings)
        self._previous: Plan | None = None
        self._profiles: dict[AccelerationEnvelope, SpeedProfile] = {}

    def reset(self) -> None:
        self._previous = None

    def snapshot(self) -> object:
        return self._previous

    def restore(self, snapshot: object) -> None:
        self._previous = snapshot

    def qss(self, envelope: AccelerationEnvelope) -> SpeedProfile:
        """The clear-road QSS profile of the path under ``envelope`` (already at the request's
        mu), computed once per envelope."""
        if envelope not in self._profiles:
            self._profiles[envelope] = qss_profile(self.path, envelope, start_speed=np.inf)
        return self._profiles[envelope]

    def plan(self, request: PlanRequest) -> Plan:
        start = time.perf_counter()
        plan, message = self._sampled_plan(request)
        elapsed = time.perf_counter() - start
        if plan is None:
            logger.info("reactive planner at t = %.1f s: %s", request.time, message)
            plan = fallback_plan(
                self._previous,
                request,
                self.settings.fallback_deceleration,
                self.model,
                "no sample",
                message,
                elapsed,
            )
        else:
            plan = replace(plan, solve_time_s=elapsed, solver_time_s=elapsed)
        self._previous = plan
        return plan

    def _continuation(self, request: PlanRequest) -> tuple[float, float]:
        """(curvature 1/m, acceleration m/s^2) the car starts with (module docstring)."""
        previous, v0 = self._previous, max(request.v0, 0.0)
        curvature = float(request.state[DI.VPSI]) / max(v0, 1.0)
        accel = 0.0
        if previous is not None and previous.t[0] <= request.time <= previous.t[-1]:
            accel = previous.sample(request.time)[3]
            if previous.model == self.model and previous.states.shape[1] == 1:
                curvature = float(np.interp(request.time, previous.t, previous.states[:, 0]))
        limit = self.car.max_curvature
        return float(np.clip(curvature, -limit, limit)), float(accel)

    def _sampled_plan(self, request: PlanRequest) -> tuple[Plan | None, str]:
        """The best feasible, collision-free sample as a Plan, or (None, why not)."""
        settings, env = self.settings, request.envelope
        v0 = max(request.v0, 0.0)
        gain = max(float(env.a_max(v0)), 0.0) * settings.horizon
        fastest = v0 + gain
        s_ref, points = reference_points(
            self.path,
            request.s0 - settings.behind,
            request.s0 + fastest * settings.horizon + settings.ahead_extra,
            settings.reference_spacing,
        )
        profile = self.qss(env)
        ahead = s_ref >= request.s0
        v_low = max(v0 - settings.braking_share * abs(float(env.a_min(v0))) * settings.horizon, 0.0)
        v_top = v0 + settings.accel_share * gain
        v_high = max(min(v_top, float(np.max(profile.speed_at(s_ref[ahead])))), v_low)
        frame = LocalFrame(
            tuple(float(c) for c in self.path.position(request.s0)),
            float(self.path.heading_at(request.s0)),
        )
        edge = self.half_width - settings.margin
        road = tuple(
            frame.to_local(self.path.extended_offset_point(s_ref, lateral))
            for lateral in (edge, 0.0, -edge)
        )
        try:
            system = coordinate_system(frame.to_local(points))
            checker = collision_checker(
                request, frame, settings.dt, settings.steps, settings.margin, road
            )
            return self._best_sample(request, frame, system, checker, profile, (v_low, v_high))
        except Exception as err:  # commonroad_rp's own errors: see the module docstring
            logger.warning(
                "reactive planner at t = %.1f s: commonroad_rp failed: %r", request.time, err
            )
            return None, f"commonroad_rp failed: {type(err).__name__}: {err}"

    def _best_sample(self, request, frame, system, checker, profile, speeds):
        """Sampling levels in turn (module docstring); (Plan | None, message)."""
        from commonroad_rp.state import ReactivePlannerState

        settings, planner, car = self.settings, self._planner, self.car
        psi = float(request.state[DI.PSI])
        rear = request.state[:2] - car.cg_to_rear * np.array([np.cos(psi), np.sin(psi)])
        curvature, accel = self._continuation(request)
        v0 = max(request.v0, 0.0)
        orientation = float(np.angle(np.exp(1j * frame.heading_to_local(psi))))
        initial = ReactivePlannerState(
            time_step=0,
            position=frame.to_local(rear),
            orientation=orientation,
            velocity=v0,
            acceleration=accel,
            steering_angle=float(np.arctan(car.wheelbase * curvature)),
            yaw_rate=float(request.state[DI.VPSI]),
        )
        cost = SampleCost(
            request.envelope,
            settings.weights,
            profile.speed_at,
            settings.speed_factor,
            v0,
            settings.dt,
            request.s0,
            float(system.convert_to_curvilinear_coords(0.0, 0.0)[0]),
            car.cg_to_rear,
        )
        planner.vehicle_params.a_max = request.envelope.alpha
        planner.set_cost_function(cost)
        planner.set_d_sampling_parameters(-self.room, self.room)
        planner.set_v_sampling_parameters(*speeds)
        # commonroad_rp converts the initial state in reset() with the low-speed mode of its
        # last plan() (it sets the mode only in plan()): set it first for this state.
        planner._low_vel_mode = v0 < planner.config.planning.low_vel_mode_threshold
        planner.reset(
            initial_state_cart=initial, collision_checker=checker, coordinate_system=system
        )
        for level in range(settings.first_level, settings.levels):
            found = planner.plan(level)
            if found is not None:
                plan = self._as_plan(request, frame, system, cost, found, level)
                if plan is not None:
                    return plan, ""
        return None, (
            f"no sample within the envelope and the QSS bound is collision-free at levels "
            f"{settings.first_level}..{settings.levels - 1}"
        )

    def _as_plan(self, request, frame, system, cost, found, level) -> Plan | None:
        """The planner's output (trajectory, longitudinal and lateral states) as a Plan of the
        centre of gravity in the ground frame; None when its cost is infinite (it broke the
        envelope or the QSS bound: every finite-cost sample collided)."""
        trajectory, longitudinal, lateral = found
        states = trajectory.state_list
        rear = np.array([state.position for state in states])
        theta = np.array([state.orientation for state in states])
        speed = np.array([state.velocity for state in states])
        accel = np.array([state.acceleration for state in states])
        curvature = np.tan([state.steering_angle for state in states]) / self.car.wheelbase
        s_curvilinear = np.array([row[0] for row in longitudinal])
        offset = np.array([row[0] for row in lateral])
        relative = theta - np.interp(s_curvilinear, system.ref_pos, system.ref_theta)
        value = cost.of_samples(s_curvilinear, offset, relative, speed, accel, curvature)
        if not np.isfinite(value):
            return None
        along = np.column_stack([np.cos(theta), np.sin(theta)])
        xy = frame.to_ground(rear + self.car.cg_to_rear * along)
        heading = np.unwrap(frame.heading_to_ground(theta))
        psi = float(request.state[DI.PSI])
        heading += 2 * np.pi * np.round((psi - heading[0]) / (2 * np.pi))
        path_s = cost.path_s(s_curvilinear)
        s_closest, _ = self.path.project(xy, s_hint=path_s)
        step = self.settings.dt
        return Plan(
            t=request.time + step * np.arange(len(states)),
            xy=xy,
            heading=heading,
            speed=speed,
            accel=np.diff(speed) / step,
            sigma=np.asarray(s_closest) - request.s0,
            states=curvature[:, None],
            controls=np.zeros((len(states) - 1, 0)),
            model=self.model,
            success=True,
            status=f"level {level}",
            cost=value,
            iterations=level,
            s0=request.s0,
            speed_target=cost.target(s_curvilinear)[1:],
        )
