"""The MPC cost's weights, paper eq. (13): one definition for every MPC planner."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MpcWeights:
    """Cost weights of eq. (13). The paper's are w_v = 1, w_X = w_Y = 10, w_o = 100
    (:meth:`paper`); our default raises w_o to 1e4. Measured on paper-obstacles with the
    real-time double integrator: w_o = 100 hit one obstacle (footprint 0.3 m into it),
    300 cleared by 0.06 m, 1000 by 0.71 m, 1e4 by 1.06 m at the same mean speed (12.8 m/s)."""

    speed: float = 1.0  # w_v
    x: float = 10.0  # w_X
    y: float = 10.0  # w_Y
    obstacle: float = 1e4  # w_o (the paper: 100)
    overspeed: float = 100.0  # ours: w_over on max(v - v_max, 0)^2, on top of w_v: a speed
    # above the stage's target costs w_v + w_over per (m/s)^2 (docs/design.md pitfall 32;
    # the paper: 0, symmetric)
    control: float = 1e-4  # ours: sum |u|^2 regularization (0 for the paper's exact cost)
    road: float = 1e4  # ours: w_r on the road-corridor slack (nearlimit.corridor); the paper
    # has no road edges (0)

    @classmethod
    def paper(cls) -> MpcWeights:
        """The paper's weights exactly (section V), without our control regularization."""
        return cls(obstacle=100.0, overspeed=0.0, control=0.0, road=0.0)
