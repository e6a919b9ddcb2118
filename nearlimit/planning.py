"""The contracts every planner shares: :class:`PlanRequest`, :class:`Plan`, :class:`Planner`."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from nearlimit.envelope import AccelerationEnvelope
from nearlimit.obstacles import CircleObstacle, Parabola
from nearlimit.reference import PiecewisePolynomial


class DI(IntEnum):
    """State of the double integrator (paper eq. (7)) plus the path coordinate s."""

    X = 0  # m, ground frame
    Y = 1  # m
    PSI = 2  # rad, heading
    VX = 3  # m/s, vehicle-frame longitudinal speed
    VY = 4  # m/s, vehicle-frame lateral speed
    VPSI = 5  # rad/s, yaw rate
    S = 6  # m, arc length along the reference path, relative to the request's s0


def _frozen(array) -> np.ndarray:
    out = np.array(array, dtype=float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class PlanRequest:
    """Everything a planner needs for one solve (paper Algorithm 1), and nothing else.

    The reference p_X, p_Y is a piecewise polynomial in the relative arc length
    sigma = s - s0 (one fifth-order piece as the paper, or a cubic spline); the planner's own
    s starts at 0.
    """

    time: float  # s, simulation time of the initial state
    state: np.ndarray  # (6,) [X, Y, psi, v_x, v_y, v_psi], SI units, as DI without S
    s0: float  # m, arc length of the path point closest to (X, Y)
    horizon: float  # s, T
    step: float  # s, h
    ref_x: PiecewisePolynomial  # p_X(sigma), m
    ref_y: PiecewisePolynomial  # p_Y(sigma), m
    fit_window: tuple[float, float]  # m, [sigma_start, sigma_end] the polynomials were fitted on
    kappa_max: float  # 1/m, max |curvature| over the horizon (source per HorizonConfig)
    v_max: (
        float  # m/s, min(v0 + a_max(v0) T, sqrt(a_lat / kappa_max)), Algorithm 1 (see horizon.py)
    )
    mu: float  # road friction
    envelope: AccelerationEnvelope  # already scaled to mu
    obstacles: tuple[Parabola, ...]  # relevant obstacles, nearest first
    speed_limit_sigma: np.ndarray  # (m,) m, relative arc lengths of the speed-limit samples
    speed_limit: np.ndarray  # (m,) m/s, sqrt(a_lat / |kappa(s)|) of the path (beyond the paper)
    obstacle_sigma: tuple[float, ...] = ()  # m, each obstacle's arc length relative to s0
    road_half_width: float = float("inf")  # m, drivable half width either side of the path
    obstacle_circles: tuple[CircleObstacle, ...] = ()  # the obstacles behind ``obstacles``
    # (same order), with their motion: centre_at(t) predicts each at any absolute time t, s
    passed_circles: tuple[CircleObstacle, ...] = ()  # obstacles the car has left behind
    # (nearlimit.obstacles.left_behind): no planner sees them, the safety guard checks them
    speed_target_cap: float = float("inf")  # m/s, no stage's speed target above it (0: a plan
    # that brakes to a stop, the safety guard's braking guess)
    passing_line: bool = False  # eq. (13)'s reference beside an obstacle on the passing line
    # (nearlimit.passing_line; HorizonConfig.passing_line); False: on the path, as the paper
    swerve_moves: tuple[float, ...] = ()  # m, per obstacle: the lateral move it still asks of
    # the car from where it is (nearlimit.horizon.swerve_moves); (): each parabola's vertex
    # offset from the path, as a car on the path (nearlimit.swerve.swerve_zones)

    def __post_init__(self):
        for name in ("state", "speed_limit_sigma", "speed_limit"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        if not (self.horizon > 0 and self.step > 0):
            raise ValueError(
                f"plan request: horizon and step must be > 0, got {self.horizon} s and {self.step} s"
            )
        if abs(self.horizon / self.step - round(self.horizon / self.step)) > 1e-9:
            raise ValueError(
                f"plan request: horizon {self.horizon} s is not a whole number of {self.step} s steps"
            )
        if self.state.shape != (6,):
            raise ValueError(f"plan request: state must be (6,), got {self.state.shape}")
        if self.swerve_moves and len(self.swerve_moves) != len(self.obstacles):
            raise ValueError(
                f"plan request: {len(self.swerve_moves)} swerve moves for "
                f"{len(self.obstacles)} obstacles (one per obstacle, or none)"
            )

    @property
    def steps(self) -> int:
        """K = T / h, the number of control intervals."""
        return round(self.horizon / self.step)

    @property
    def v0(self) -> float:
        """Initial longitudinal speed, m/s."""
        return float(self.state[DI.VX])

    @property
    def a_min(self) -> float:
        """a_min(v0), m/s^2."""
        return float(self.envelope.a_min(self.v0))

    @property
    def a_max(self) -> float:
        """a_max(v0), m/s^2."""
        return float(self.envelope.a_max(self.v0))

    def reference(self, sigma):
        """(p_X(sigma), p_Y(sigma)), m."""
        return self.ref_x(sigma), self.ref_y(sigma)

    def reference_with_tangent(self, sigma):
        """(p_X, p_Y, dp_X/dsigma, dp_Y/dsigma) at sigma: m, m and two unitless slopes."""
        (px, dx), (py, dy) = self.ref_x.with_slope(sigma), self.ref_y.with_slope(sigma)
        return px, py, dx, dy


@dataclass(frozen=True)
class Plan:
    """A planned trajectory over the horizon, with how it was obtained.

    Arrays: ``t`` (K+1,) absolute s; ``xy`` (K+1, 2) m; ``heading`` (K+1,) rad, continuous
    (unwrapped on construction: a heading from arctan2 jumps by 2 pi where the course crosses
    +-pi, and the heading sampled between two stages across the jump pointed up to pi away;
    the safety guard's emergency plans on a path heading along -x did, and the next request,
    stitched there, started backwards); ``speed`` (K+1,) m/s, longitudinal; ``accel`` (K,)
    m/s^2, longitudinal acceleration command; ``sigma`` (K+1,) m along the path from the
    request's s0; ``states`` (K+1, n) and ``controls`` (K, m) in the planner model's own
    layout (``model`` names it).
    """

    t: np.ndarray
    xy: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    sigma: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    model: str  # "double-integrator", "kinematic-bicycle", "path"
    success: bool
    status: str  # the solver's own word
    cost: float = float("nan")
    cost_terms: dict = field(default_factory=dict, compare=False)  # name -> value
    iterations: int = 0
    solve_time_s: float = 0.0  # wall time of plan(), s
    solver_time_s: float = (
        0.0  # s, in the numerical solver: the QPs (real time), the IPOPT call (converged)
    )
    max_violation: float = float("nan")  # max constraint violation of the returned plan
    fallback: bool = False  # True when this is the previous plan shifted or a braking plan
    message: str = ""
    s0: float = 0.0  # m, arc length of the request's closest point (sigma is measured from it)
    speed_target: np.ndarray = field(
        default_factory=lambda: np.zeros(0)
    )  # (K,) m/s, the speed the planner aimed at for the states k = 1..K (empty: none)
    emergency: bool = False  # True for the safety guard's emergency braking plan
    rejected: tuple = field(default=(), compare=False)  # (Plan, reason) pairs the safety
    # guard (nearlimit.guard) rejected for this request before returning this plan

    def __post_init__(self):
        for name in (
            "t", "xy", "speed", "accel", "sigma", "states", "controls", "speed_target",
        ):  # fmt: skip
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "heading", _frozen(np.unwrap(np.asarray(self.heading, float))))

    def sample(self, time: float) -> tuple[np.ndarray, float, float, float]:
        """(xy (2,), heading, speed, accel) at ``time`` (s), held at the ends. In between, the
        position is on :func:`position_curve` (on the curve through the stages, not on the
        chord: the runner stitches the next request here, docs/design.md pitfall 43), the
        heading and the speed are linear, the acceleration is the stage's."""
        t = float(np.clip(time, self.t[0], self.t[-1]))
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.accel) - 1))
        return (
            self._positions(t),
            float(np.interp(t, self.t, self.heading)),
            float(np.interp(t, self.t, self.speed)),
            float(self.accel[k]),
        )

    @cached_property
    def _positions(self) -> CubicHermiteSpline:
        """This plan's :func:`position_curve`, built once (the controllers sample it every
        10 ms)."""
        return position_curve(self.t, self.xy)


def position_curve(t: np.ndarray, xy: np.ndarray) -> CubicHermiteSpline:
    """The cubic Hermite curve through the points ``xy`` (n, 2) m at times ``t`` (n,) s, with
    the velocities of the parabolas through each point and its neighbours (numpy's
    second-order gradient; at the ends, the parabola through the first or last three). On a
    circle of R = 20 m at 12.5 m/s with h = 0.2 s between the points it stays within 0.2 mm
    of the circle, where the chord (linear interpolation) runs up to (v h)^2 / (8 R) = 4 cm
    inside it. Two points: the line between them."""
    t, xy = np.asarray(t, dtype=float), np.asarray(xy, dtype=float)
    velocity = np.gradient(xy, t, axis=0, edge_order=2 if len(t) > 2 else 1)
    return CubicHermiteSpline(t, xy, velocity)


@runtime_checkable
class Planner(Protocol):
    """What the closed loop needs of a planner. ``plan`` never raises inside a closed loop:
    a failed solve comes back as a Plan with ``success=False`` and ``fallback=True``."""

    name: str

    def plan(self, request: PlanRequest) -> Plan: ...

    def reset(self) -> None: ...


@runtime_checkable
class WarmStartedPlanner(Planner, Protocol):
    """A planner whose next solve starts from what its last one left (warm start, the
    previous plan its fallback shifts). A wrapper that plans several times per request and
    returns one of the plans (:mod:`nearlimit.escape`) takes a :meth:`snapshot` after each
    and :meth:`restore` s the one of the plan it returns, so the next request starts from
    the plan that was driven."""

    def snapshot(self) -> object: ...

    def restore(self, snapshot: object) -> None: ...
