"""A geometric path-tracking controller (beyond the paper): Stanley at the centre of gravity,
on the course angle, with a steady-state steering feed-forward, an integral and optional
yaw-rate damping.

The plan's positions are tracked as a path (its speed by the shared :class:`SpeedLoop`):
each new plan is turned into a smooth curve (:func:`plan_curve`), the CoG is projected on it,
and the steering angle is

    delta = delta_ss(kappa, v) + k_course * (theta_path - (psi + beta_ss))
            - atan(k_lateral * e / (v_soft + v)) - k_i int(e) + k_yaw * (v kappa - r)

with e the CoG's lateral offset to the left of the curve (m), theta_path the curve's heading
at the projection, psi + beta_ss the course angle (heading plus the steady-state body
sideslip, so the car's velocity, not its nose, is aligned with the path), kappa the curve's
curvature
``preview`` s ahead, and delta_ss the steady-state steering of the single-track model with
the Magic Formula's axle curves: delta_ss = L kappa + alpha_f - alpha_r, where alpha_f and
alpha_r are the slip angles at which each axle (static load plus the roll springs' share
of the load transfer) delivers its share of m v^2 kappa (:class:`SteadyStateSteering`; in the linear range this is
(L + K_us v^2) kappa with the understeer gradient K_us). Tracking at the CoG with the course
angle avoids counting curvature twice, which a front-axle Stanley with an added L kappa does
(docs/design.md, pitfall 7).

Linearized around the path with a kinematic course response, the error dynamics are
e'' + (v k_course / L) e' + (k_lateral v / L) e = 0 for small e: the defaults give a damping
ratio 0.9-1.6 between 10 and 30 m/s. Gains were then chosen by a sweep on the paper's path
with the qss-tracker plan (README "Closed loop"); the integral removes the offset the
feed-forward leaves (it ignores combined slip and roll dynamics). The steady-state sideslip,
not the measured one, enters the course angle: feeding back the measured sideslip made the
loop unstable above 20 m/s.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from controllers.speed_loop import LowLevelController
from nearlimit.path import PathError, ReferencePath
from nearlimit.planning import Plan
from sim.plant import S
from sim.tire import pure_lateral
from sim.vehicle import VehicleParams

logger = logging.getLogger(__name__)

_MIN_STEP = 0.05  # m, plan points closer than this to the previous one are dropped
_LEAD_IN = 5.0  # m, the curve is continued this far behind the plan's start and past its end
_MAX_LENGTH = 1000.0  # m, a longer plan is not a plan (3 s at 80 m/s is 240 m)
_LEAD_CURVATURE = 0.25  # 1/m, bound on the lead-ins' curvature (about the car's tightest
# turn, tan(0.6 rad) / 2.58 m: three plan points closer together can be jitter)


@dataclass(frozen=True)
class StanleyGains:
    """Gains of :class:`StanleyController` (module docstring)."""

    course_gain: float = 1.5  # rad per rad of course-angle error, k_course
    lateral_gain: float = 2.5  # 1/s, k_lateral (Stanley's k)
    softening_speed: float = 1.0  # m/s, v_soft
    yaw_damping: float = 0.0  # s, k_yaw, rad of steering per rad/s of yaw-rate error (off:
    # on the paper's lap 0.05 s raised the lateral RMS from 0.04 to 0.06 m, 0.3 s to 0.34 m)
    lateral_integral_gain: float = 0.1  # rad per (m s), removes the steady-state offset
    integral_limit: float = 0.1  # m s, anti-windup bound on the lateral integral (0.5: the
    # integral wound up in the curves and held 0.2 m offsets on the straights after them)
    preview: float = 0.1  # s, the curvature feed-forward looks this far ahead
    feed_forward: bool = True  # the steady-state steering delta_ss


class SteadyStateSteering:
    """delta_ss(kappa, v) = L kappa + alpha_f - alpha_r of the single-track model (module
    docstring). Each axle's slip angle is where its two Magic Formula tires, loaded with the
    static axle load plus the steady lateral load transfer of the roll springs, deliver the
    axle's share of m a_y (a_y = v^2 kappa); beyond the axle's peak force it is held at the
    peak's slip angle. Tables over a_y in [0, ``max_accel``] are built once."""

    def __init__(
        self,
        vehicle: VehicleParams,
        mu: float = 1.0,
        max_accel: float = 15.0,  # m/s^2, top of the lateral-acceleration table
        samples: int = 200,
    ):
        self.vehicle = vehicle
        v = vehicle
        roll_front = v.spring_front * v.track_front**2
        roll_rear = v.spring_rear * v.track_rear**2
        front_share = roll_front / (roll_front + roll_rear)
        self.accel = np.linspace(0.0, max_accel, samples)
        alpha = np.linspace(0.0, 0.3, 4 * samples)
        self._slips = []
        axles = (
            (v.static_axle_loads()[0], front_share, v.track_front, v.cg_to_rear),
            (v.static_axle_loads()[1], 1.0 - front_share, v.track_rear, v.cg_to_front),
        )
        for load, share, track, arm in axles:
            transfer = v.mass * self.accel * v.cg_height * share / track  # N per wheel
            inner = np.maximum(load / 2 - transfer, 0.0)[:, None]
            outer = (load / 2 + transfer)[:, None]
            # Turning left: the left (inner) wheel runs the tire file, the right (outer)
            # wheel runs it mirrored (sim.plant), so its force is -F(-alpha).
            force = pure_lateral(alpha, inner, v.tire, mu) - pure_lateral(-alpha, outer, v.tire, mu)
            needed = v.mass * self.accel * arm / v.wheelbase
            slips = np.empty(samples)
            for i in range(samples):
                peak = int(np.argmax(force[i]))
                slips[i] = np.interp(needed[i], force[i, : peak + 1], alpha[: peak + 1])
            self._slips.append(slips)

    def _axle_slips(self, kappa, speed):
        lateral_accel = np.asarray(speed) ** 2 * np.asarray(kappa)
        size = np.abs(lateral_accel)
        front = np.sign(lateral_accel) * np.interp(size, self.accel, self._slips[0])
        rear = np.sign(lateral_accel) * np.interp(size, self.accel, self._slips[1])
        return front, rear

    def __call__(self, kappa, speed):
        """Steering angle, rad, for curvature ``kappa`` (1/m, signed) at ``speed`` (m/s)."""
        front, rear = self._axle_slips(kappa, speed)
        return self.vehicle.wheelbase * np.asarray(kappa) + front - rear

    def sideslip(self, kappa, speed):
        """Steady-state body sideslip at the CoG, beta_ss = l_r kappa - alpha_r, rad."""
        _, rear = self._axle_slips(kappa, speed)
        return self.vehicle.cg_to_rear * np.asarray(kappa) - rear

    def understeer_gradient(self) -> float:
        """K_us = d(alpha_f - alpha_r) / d a_y at a_y = 0, rad per m/s^2: in the linear range
        (m / L) (l_r / C_f - l_f / C_r)."""
        return float((self._slips[0][1] - self._slips[1][1]) / self.accel[1])


def plan_curve(plan: Plan) -> ReferencePath:
    """The plan's positions as a smooth path (a smoothing cubic spline, about 1 cm RMS: with
    1 mm the spline follows the MPC plans' wiggles into the curvature feed-forward and the
    double-integrator planner's lateral error on the paper's lap grew from 0.08 to 0.14 m),
    continued for 5 m behind its start and past its end (:func:`_lead_in`) so a car slightly
    behind the plan still projects on it. A plan that hardly moves, or is longer than 1 km (a broken
    plan: sampling it every 0.1 m would not fit in memory), becomes a straight line along its
    initial heading."""
    xy = np.asarray(plan.xy, dtype=float)
    keep = [0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - xy[keep[-1]])) >= _MIN_STEP:
            keep.append(i)
    points = xy[keep]
    length = float(np.sum(np.hypot(*np.diff(points, axis=0).T))) if len(points) > 1 else 0.0
    if not np.isfinite(length) or length > _MAX_LENGTH:
        logger.warning("plan curve: the plan is %.0f m long; tracking a straight line", length)
    elif len(points) >= 3:
        lead = np.linspace(_LEAD_IN, 0.0, 4, endpoint=False)  # 5, 3.75, 2.5, 1.25 m
        behind = _lead_in(points[2::-1], lead)
        ahead = _lead_in(points[-3:], lead[::-1])
        points = np.vstack([behind, points, ahead])
        try:
            return ReferencePath.from_points(points, spacing=0.1)
        except PathError as err:
            logger.warning("plan curve: %s; tracking a straight line instead", err)
    heading = float(plan.heading[0]) if np.isfinite(plan.heading[0]) else 0.0
    direction = np.array([np.cos(heading), np.sin(heading)])
    line = xy[0] + np.outer(np.linspace(-_LEAD_IN, 2 * _LEAD_IN, 4), direction)
    return ReferencePath.from_points(line, smoothing=0.0, spacing=0.1)


def _lead_in(three: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """(n, 2) m: points ``distances`` (n,) m beyond the last of ``three`` (3, 2) plan points,
    on the circle through the three (its curvature bounded by ``_LEAD_CURVATURE``), continuing
    their direction. Continued straight, the lead-in behind a plan in a curve pulled the
    smoothing spline's curvature at the car (about 1.2 m into the plan) to 0.02-0.035 1/m on
    an arc of 0.05 1/m, and the curvature feed-forward with it (docs/design.md pitfall 43)."""
    first, second = three[1] - three[0], three[2] - three[1]
    chords = np.hypot(*first), np.hypot(*second), np.hypot(*(three[2] - three[0]))
    cross = first[0] * second[1] - first[1] * second[0]
    kappa = float(np.clip(2 * cross / np.prod(chords), -_LEAD_CURVATURE, _LEAD_CURVATURE))
    half_turn = np.arcsin(np.clip(0.5 * kappa * chords[1], -1.0, 1.0))  # chord to tangent
    heading = np.arctan2(second[1], second[0]) + half_turn
    tangent = np.array([np.cos(heading), np.sin(heading)])
    normal = np.array([-tangent[1], tangent[0]])
    turn = kappa * distances
    along = distances * np.sinc(turn / np.pi)  # sin(kappa d) / kappa
    across = 0.5 * turn * distances * np.sinc(turn / (2 * np.pi)) ** 2  # (1 - cos(kappa d)) / kappa
    return three[2] + np.outer(along, tangent) + np.outer(across, normal)


class StanleyController(LowLevelController):
    """The shared speed loop plus the Stanley steering law of the module docstring."""

    name = "stanley"
    gains_type = StanleyGains

    @cached_property
    def steady_state(self) -> SteadyStateSteering:
        """The feed-forward's steady-state steering of this controller's car and road."""
        return SteadyStateSteering(self.vehicle, self.mu)

    def _reset_lateral(self) -> None:
        self._plan: Plan | None = None
        self._curve: ReferencePath | None = None
        self._s: float | None = None  # m, last projection on the curve (None: a new plan)
        self.lateral_integral = 0.0  # m s, integral of the lateral offset

    def curve(self, plan: Plan) -> ReferencePath:
        """The tracked curve of ``plan`` (built once per plan)."""
        if plan is not self._plan:
            self._plan, self._curve, self._s = plan, plan_curve(plan), None
        return self._curve

    def lateral(
        self, state: np.ndarray, plan: Plan, time: float
    ) -> tuple[float, float, np.ndarray]:
        """(steering angle before rate limiting, CoG lateral offset from the plan's path, the
        CoG's projection on that path)."""
        g = self.gains
        curve = self.curve(plan)
        if self._s is None:  # a new plan: start from its point at ``time`` (plans may loop)
            chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(plan.xy, axis=0).T))])
            self._s = _LEAD_IN + float(np.interp(time, plan.t, chord))
        s, offset = curve.project(state[[S.X, S.Y]], s_hint=self._s, window=10.0)
        self._s = float(s)
        speed = max(float(state[S.VX]), 0.0)
        kappa_here = float(curve.curvature_at(s))
        sideslip = float(self.steady_state.sideslip(kappa_here, speed))
        course_error = float(np.angle(np.exp(1j * (curve.heading_at(s) - state[S.PSI] - sideslip))))
        kappa_ahead = float(curve.curvature_at(s + g.preview * speed))
        g_i = g.integral_limit
        self.lateral_integral = float(
            np.clip(self.lateral_integral + offset * self.period, -g_i, g_i)
        )
        feed_forward = float(self.steady_state(kappa_ahead, speed)) if g.feed_forward else 0.0
        steer = (
            feed_forward
            + g.course_gain * course_error
            - np.arctan(g.lateral_gain * offset / (g.softening_speed + speed))
            - g.lateral_integral_gain * self.lateral_integral
            + g.yaw_damping * (speed * kappa_here - state[S.YAW_RATE])
        )
        return float(steer), float(offset), curve.position(s)
