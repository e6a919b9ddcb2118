"""The reactive planner's configuration for our car: sampling, cost weights, margins.

The numbers were chosen by measurement (docs/design.md "The CommonRoad reactive planner",
README "The CommonRoad reactive planner"); the acceleration and curvature limits are not here:
they come from the request's envelope and the car's :class:`nearlimit.car.CarGeometry`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from nearlimit.guard import CHECK_MARGIN


@dataclass(frozen=True)
class ReactiveCostWeights:
    """Weights of a sampled trajectory's cost, summed over its samples i = 0..N (the terms of
    ``commonroad_rp.cost_function.DefaultCostFunction``, whose weights are the defaults here,
    squared as it squares them; its one desired speed becomes a target at each sample):

    acceleration sum a_i^2 + speed sum (v_i - v*_i)^2 + speed_end (v_N - v*_N)^2
    + speed_mid (v_M - v*_M)^2 + offset sum d_i^2 + offset_end d_N^2
    + orientation sum theta_i^2 + orientation_end theta_N^2,

    with v*_i the target speed at sample i (m/s), d_i the lateral offset from the reference (m),
    theta_i the heading relative to the reference (rad), M = N // 2."""

    acceleration: float = 25.0  # s^4/m^2
    speed: float = 25.0  # s^2/m^2
    speed_end: float = 50.0  # s^2/m^2
    speed_mid: float = 100.0  # s^2/m^2
    offset: float = 0.0625  # 1/m^2
    offset_end: float = 400.0  # 1/m^2
    orientation: float = 0.0625  # 1/rad^2
    orientation_end: float = 25.0  # 1/rad^2

    def __post_init__(self):
        for name, value in vars(self).items():
            if not value >= 0:
                raise ValueError(f"reactive cost weights: {name} must be >= 0, got {value}")


@dataclass(frozen=True)
class ReactiveSettings:
    """How the CommonRoad reactive planner samples and what it keeps clear of.

    Sampling (``commonroad_rp``'s fixed-interval sampling): at level l the end times run from
    ``t_min`` to the horizon every int(1 / (l + 1) / dt) dt s, and the ``d_samples`` lateral end
    offsets and ``v_samples`` end speeds of level 0 become 2 n - 1 at each next level. Each
    request tries levels ``first_level`` .. ``levels`` - 1 in turn until one holds a trajectory
    that is kinematically feasible, within the envelope and the QSS bound, and collision-free.
    """

    dt: float = 0.1  # s, time step of the sampled trajectories and of their collision checks
    horizon: float = 3.0  # s, the sampled trajectories' length
    t_min: float = 0.4  # s, shortest sampled manoeuvre (end state reached at t_min..horizon)
    levels: int = 3  # sampling levels (commonroad_rp's num_sampling_levels)
    first_level: int = 1  # the first level tried at every request (commonroad_rp's plan()
    # starts at level 1 too)
    d_samples: int = 5  # lateral end offsets at level 0, over the road's drivable width
    v_samples: int = 3  # end speeds at level 0, from the lowest to the highest (below)
    braking_share: float = 2 / 3  # the lowest end speed: v0 - braking_share |a_min(v0)| horizon
    accel_share: float = 2 / 3  # the highest: v0 + accel_share a_max(v0) horizon, at most the
    # QSS ahead (a velocity-keeping quartic reaching v0 + dv at t peaks at 1.5 dv / t)
    speed_factor: float = 0.95  # target speed: this share of the clear-road QSS speed
    margin: float = CHECK_MARGIN  # m, kept from obstacle circles and the road's edges (the
    # safety guard's margin, so that a collision-free sample also passes its check)
    edge_slack: float = 0.1  # m, the outermost lateral end offsets keep the footprint this far
    # inside the road's outline (at the outline itself the footprint touches it: a collision)
    reference_spacing: float = 0.5  # m, between the path points handed over as the reference
    behind: float = 10.0  # m of path kept behind s0 in the reference
    ahead_extra: float = 20.0  # m of path kept beyond the farthest a sample can reach
    max_steer_rate: float = 12.0  # rad/s, the plant's steering rate limit
    # (sim.vehicle.VehicleParams.max_steer_rate; tests/test_planner_reactive.py checks they agree)
    fallback_deceleration: float = 6.0  # m/s^2, braking plan when no sample is left (as the MPCs)
    weights: ReactiveCostWeights = field(default_factory=ReactiveCostWeights)

    def __post_init__(self):
        steps = self.horizon / self.dt
        if not (self.dt > 0 and self.horizon > 0) or abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"reactive settings: horizon {self.horizon} s must be a whole number of dt "
                f"{self.dt} s steps, both > 0"
            )
        if not 2 * self.dt <= self.t_min <= self.horizon:
            raise ValueError(
                f"reactive settings: t_min must be in [2 dt, horizon] = [{2 * self.dt}, "
                f"{self.horizon}] s, got {self.t_min}"
            )
        if not 0 <= self.first_level < self.levels:
            raise ValueError(
                f"reactive settings: first_level must be in [0, levels) = [0, {self.levels}), "
                f"got {self.first_level}"
            )
        if self.d_samples < 2 or self.v_samples < 2:
            raise ValueError(
                f"reactive settings: d_samples and v_samples must be >= 2, got "
                f"{self.d_samples} and {self.v_samples}"
            )
        for name in ("braking_share", "accel_share", "speed_factor"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(
                    f"reactive settings: {name} must be in (0, 1], got {getattr(self, name)}"
                )
        for name in ("margin", "edge_slack", "behind", "ahead_extra"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"reactive settings: {name} must be >= 0")
        for name in ("reference_spacing", "max_steer_rate", "fallback_deceleration"):
            if not getattr(self, name) > 0:
                raise ValueError(f"reactive settings: {name} must be > 0")

    @property
    def steps(self) -> int:
        """N, the sampled trajectories' time steps."""
        return round(self.horizon / self.dt)
