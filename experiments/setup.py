"""How the closed loop around a planner is set up: our defaults and the paper's switches."""

from __future__ import annotations

from dataclasses import dataclass, field

from controllers.by_name import DEFAULT_CONTROLLER
from nearlimit.horizon import HorizonConfig


@dataclass(frozen=True)
class Setup:
    """How the closed loop around a planner is set up. Each field is one departure from the
    paper (README "Ablation"); the defaults are ours, :func:`paper_setup` is the paper's."""

    controller: str = DEFAULT_CONTROLLER  # low-level controller (controllers.by_name)
    stitching: bool = True  # docs/design.md, pitfall 1
    friction_cap: bool = True  # docs/design.md, pitfall 2, in the speed loop
    driven_axle_cap: bool = True  # docs/design.md, pitfall 48, in the speed loop
    stage_speed_bounds: bool = True  # docs/design.md, pitfall 4, in planner_nlp and planner_convex
    safety_guard: bool = True  # nearlimit.guard: every plan checked before it is driven
    stall_escape: bool = True  # nearlimit.escape: a second guess when a plan stops for an obstacle
    point_mass: bool = True  # nlp and scp plan with the point mass, not eq. (7): pitfall 29
    horizon: HorizonConfig = field(default_factory=HorizonConfig)  # pitfalls 3 and 5
    replan_period: float = 0.1  # s, the paper's; a multiple of the 10 ms controller period
    latency: float | str = 0.0  # s from a request to its plan, or "measured" (closed_loop.latency);
    # 0: the simulation pauses while the planner solves, as the paper's


def paper_setup() -> Setup:
    """Algorithm 1 and section V as the paper reads: a quintic fit on [s0, s0 + v0 T],
    kappa_max and v_max = sqrt(mu g / kappa_max) from the fit, plans from the measured state,
    the look-ahead PID without a friction cap or a driven-axle cap, planners that see no road
    edge, parabolas that are not opened to the swerve, each obstacle on its own side, every
    obstacle in the window kept and eq. (13) tracking the path beside obstacles too."""
    return Setup(
        controller="paper",
        stitching=False,
        friction_cap=False,
        driven_axle_cap=False,
        stage_speed_bounds=False,
        stall_escape=False,
        safety_guard=False,
        point_mass=False,
        horizon=HorizonConfig(
            reference="poly",
            window="paper",
            kappa_source="fit",
            lateral_limit="paper",
            road_bounds=False,
            swerve_parabolas=False,
            shared_sides=False,
            drop_passed=False,
            passing_line=False,
            swerve_moves=False,
        ),
    )
