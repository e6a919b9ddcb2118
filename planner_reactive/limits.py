"""What a sampled trajectory must respect beyond the reactive planner's own checks, and its cost.

``commonroad_rp`` checks each sample's tangential acceleration against one bound |a| <= a_max
and its curvature against the steering limit; it knows nothing of the lateral grip. Here a
sample is kept only when at every sample i >= 1 its tangential acceleration a_i and normal
acceleration v_i^2 kappa_i are inside the request's acceleration envelope at v_i (friction
ellipse, polygon, a_min(v_i) <= a_i <= a_max(v_i); paper eqs. (8)-(10),
:meth:`nearlimit.envelope.AccelerationEnvelope.margins`), and its speed stays at or below the
clear-road QSS speed at its arc length (the lateral limit and the braking for the curves
ahead, :func:`nearlimit.qss.qss_profile`), plus the excess it starts with (a car already
faster than the QSS at s0 may keep, never grow, that excess). A sample that breaks either
gets an infinite cost: the planner's lazy collision check goes through the samples by cost,
so it returns one of them only when every finite-cost sample collides, and the adapter then
treats the level as empty.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from nearlimit.envelope import AccelerationEnvelope
from planner_reactive.settings import ReactiveCostWeights


def within_envelope(
    envelope: AccelerationEnvelope, speed: np.ndarray, accel: np.ndarray, curvature: np.ndarray
) -> bool:
    """True when every sample i >= 1 of ``speed`` (N+1,) m/s, tangential ``accel`` (N+1,) m/s^2
    and ``curvature`` (N+1,) 1/m is inside ``envelope`` at its own speed (sample 0 is the
    car's state, given)."""
    v = np.asarray(speed, dtype=float)[1:]
    controls = np.column_stack([np.asarray(accel)[1:], v**2 * np.asarray(curvature)[1:]])
    return bool(np.all(envelope.margins(controls, v) >= 0.0))


def within_qss(speed: np.ndarray, qss_speed: np.ndarray) -> bool:
    """True when ``speed`` (N+1,) m/s stays at or below ``qss_speed`` (N+1,) m/s, the QSS
    speed at each sample's arc length, plus the excess of sample 0 over it."""
    excess = max(float(speed[0] - qss_speed[0]), 0.0)
    return bool(np.all(speed <= qss_speed + excess + 1e-9))


def sample_cost(
    weights: ReactiveCostWeights,
    speed: np.ndarray,
    accel: np.ndarray,
    target: np.ndarray,
    offset: np.ndarray,
    orientation: np.ndarray,
) -> float:
    """The cost of :class:`ReactiveCostWeights` for samples (N+1,): ``speed`` m/s, ``accel``
    m/s^2, ``target`` speeds m/s, lateral ``offset`` m and relative ``orientation`` rad."""
    gap = speed - target
    middle = len(speed) // 2
    return float(
        weights.acceleration * np.sum(accel**2)
        + weights.speed * np.sum(gap**2)
        + weights.speed_end * gap[-1] ** 2
        + weights.speed_mid * gap[middle] ** 2
        + weights.offset * np.sum(offset**2)
        + weights.offset_end * offset[-1] ** 2
        + weights.orientation * np.sum(orientation**2)
        + weights.orientation_end * orientation[-1] ** 2
    )


class SampleCost:
    """The cost function handed to ``commonroad_rp`` (its ``CostFunction`` interface:
    ``evaluate(trajectory) -> float``) for one request: :func:`sample_cost` for samples that
    pass :func:`within_envelope` and :func:`within_qss`, infinite for the others.

    The target speed at sample i (time i dt) is the lower of ``speed_factor`` times the QSS
    speed at its arc length and the speed the car reaches by then from ``v0`` accelerating at
    ``a_max(v0)``: as fast as the path allows and the car can get (the QSS alone, 80 m/s on a
    straight, would make every sample's speed gap so large that the few tenths of a m/s a
    lateral move adds to the Cartesian speed decided the choice).

    ``qss_speed(s)`` gives the clear-road QSS speed (m/s) at path arc lengths s (m); a sample's
    curvilinear s (its rear axle's, m along the reference) is the path's s0 at ``s_at_s0``, and
    its centre of gravity is ``cg_to_rear`` m ahead of the rear axle."""

    def __init__(
        self,
        envelope: AccelerationEnvelope,
        weights: ReactiveCostWeights,
        qss_speed: Callable[[np.ndarray], np.ndarray],
        speed_factor: float,
        v0: float,
        dt: float,
        s0: float,
        s_at_s0: float,
        cg_to_rear: float,
    ):
        self.envelope = envelope
        self.weights = weights
        self.qss_speed = qss_speed
        self.speed_factor = speed_factor
        self.v0 = v0
        self.dt = dt
        self.s0 = s0
        self.s_at_s0 = s_at_s0
        self.cg_to_rear = cg_to_rear

    def target(self, s_curvilinear: np.ndarray) -> np.ndarray:
        """Target speeds (m/s) at the samples (N+1,) of curvilinear s (m) (class docstring)."""
        qss = self.speed_factor * self.qss_speed(self.path_s(s_curvilinear))
        rate = max(float(self.envelope.a_max(self.v0)), 0.0)
        return np.minimum(qss, self.v0 + rate * self.dt * np.arange(len(qss)))

    def path_s(self, s_curvilinear: np.ndarray) -> np.ndarray:
        """Path arc lengths (m) of the centre of gravity at curvilinear s (m, rear axle)."""
        return self.s0 + np.asarray(s_curvilinear) - self.s_at_s0 + self.cg_to_rear

    def of_samples(self, s, offset, orientation, speed, accel, curvature) -> float:
        """The cost of samples (N+1,): curvilinear ``s`` m, lateral ``offset`` m, relative
        ``orientation`` rad, ``speed`` m/s, ``accel`` m/s^2, ``curvature`` 1/m."""
        qss = self.qss_speed(self.path_s(s))
        if not (within_qss(speed, qss) and within_envelope(self.envelope, speed, accel, curvature)):
            return float("inf")
        return sample_cost(self.weights, speed, accel, self.target(s), offset, orientation)

    def evaluate(self, trajectory) -> float:
        """The cost of a ``commonroad_rp.trajectories.TrajectorySample``."""
        cartesian, curvilinear = trajectory.cartesian, trajectory.curvilinear
        return self.of_samples(
            curvilinear.s,
            curvilinear.d,
            curvilinear.theta,
            cartesian.v,
            cartesian.a,
            cartesian.kappa,
        )
