"""Passing sides chosen together for the static obstacles along a path (beyond the paper).

The paper fixes each obstacle's side by itself (:func:`nearlimit.obstacles.passing_side`:
opposite the side its centre sits on). In a row of obstacles that alternate sides by a few
tenths of a metre that rule sends the car from one side of the road to the other at every
obstacle: on random:3 (eight obstacles about 30 m apart on a straight, offsets within 1 m)
the passing points swing by up to 4.3 m between neighbours, where passing all of them on the
left needs at most 1.6 m. By eq. (1) of :mod:`nearlimit.swerve`, a move of d m in g m of road
at v m/s takes a lateral acceleration of

    a = 4 v^2 d / g^2                                                        (2)

so at a given speed and grip the row is driven fastest when the largest d / g^2 over
neighbouring obstacles is smallest. :func:`chosen_sides` picks the sides by dynamic
programming over the obstacles in the order of their arc lengths: the cost of a choice is the
sum of (d / g^2)^2 over neighbours (the car's own start, at offset 0, counts as the first
neighbour), which the largest term dominates, plus ``FREE_MOVE``^2 for each obstacle passed
against the per-obstacle rule, so that moves of d / g^2 below ``FREE_MOVE`` (obstacles a
hundred metres apart) leave the rule alone. The side against the rule is open only when its
passing point leaves at least ``MIN_SLOT`` m to the corridor's edge: passing an obstacle on
the side its centre leans to puts the car's centre of gravity near the road's edge, and
through slots of 0.16-0.8 m (the first version, without the limit) nlp, scp and the bicycle
stalled in front of the obstacle on 7 of the first 69 random cells that had finished clean.

The sides are chosen once, from the path's geometry alone, for the obstacles that do not
move: a choice made again at every replanning, from the car's position, could change its mind
on the way to an obstacle (pitfall 33). Moving obstacles keep the per-obstacle rule.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from nearlimit.obstacles import PlacedObstacle, moved

FREE_MOVE = 1e-3  # 1/m: a d / g^2 this small is no reason to leave the rule (by eq. (2) it
# takes 0.9 m/s^2 at 15 m/s, 3.6 at 30: 4 m of lateral move in 63 m of road)
RULE_PREFERENCE = FREE_MOVE**2  # (1/m)^2: the cost of passing an obstacle against the rule
MIN_SLOT = 0.8  # m: against the rule, the room the passing point leaves to the corridor's edge


def passing_points(placed: PlacedObstacle) -> dict[int, float]:
    """m: the lateral offset of the parabola's vertex from the path for each side (+1 left,
    -1 right), the point the car's centre of gravity passes the obstacle at."""
    return {side: placed.lateral_offset + side * placed.parabola.vertex_offset for side in (1, -1)}


def _pair_cost(offset_from: float, offset_to: float, gap: float) -> float:
    """(d / g^2)^2 of eq. (2), (1/m)^2, for a move between two passing points ``gap`` m apart."""
    return (abs(offset_to - offset_from) / max(gap, 1.0) ** 2) ** 2


def chosen_sides(
    placed: Sequence[PlacedObstacle], lateral_room: float, start_s: float = 0.0
) -> tuple[PlacedObstacle, ...]:
    """``placed`` (static obstacles, any order) with each parabola on the side chosen by the
    dynamic programme of the module docstring; same order. ``lateral_room`` m: how far from
    the path the centre of gravity may pass (the road's half width less the corridor's inset,
    :func:`nearlimit.corridor.corridor_inset`); ``start_s`` m: where the car starts, at
    offset 0."""
    if not placed:
        return tuple(placed)
    order = np.argsort([p.s for p in placed], kind="stable")
    points = [passing_points(placed[i]) for i in order]
    # best[side] = (cost, sides so far) for the row up to the current obstacle
    best = {0: (0.0, ())}
    previous_s, previous_points = start_s, {0: 0.0}
    for i, row_points in zip(order, points, strict=True):
        rule = placed[i].parabola.side
        allowed = _allowed_sides(row_points, rule, lateral_room)
        gap = placed[i].s - previous_s
        step = {}
        for side in allowed:
            penalty = 0.0 if side == rule else RULE_PREFERENCE
            step[side] = min(
                (
                    cost + _pair_cost(previous_points[before], row_points[side], gap) + penalty,
                    (*sides, side),
                )
                for before, (cost, sides) in best.items()
            )
        best, previous_s, previous_points = step, placed[i].s, row_points
    _, sides = min(best.values())
    chosen = list(placed)
    for i, side in zip(order, sides, strict=True):
        chosen[i] = _on_side(placed[i], side)
    return tuple(chosen)


def _allowed_sides(points: dict[int, float], rule: int, lateral_room: float) -> set[int]:
    """The rule's side, and the other when its passing point leaves ``MIN_SLOT`` to the
    corridor's edge; of those, the ones whose passing point is on the road (all of them when
    none is)."""
    sides = {rule}
    if lateral_room - abs(points[-rule]) >= MIN_SLOT:
        sides.add(-rule)
    inside = {side for side in sides if abs(points[side]) <= lateral_room}
    return inside or sides


def _on_side(placed: PlacedObstacle, side: int) -> PlacedObstacle:
    parabola = placed.parabola
    if side == parabola.side:
        return placed
    return replace(placed, parabola=moved(parabola, parabola.centre, parabola.axis_heading, side))
