"""Obstacles side by side along the path are passed on one side (docs/design.md pitfall 47).

Each obstacle's passing side comes from its own offset (:func:`nearlimit.obstacles.
passing_side`: opposite the side of the path it sits on). Two obstacles whose grown shapes
overlap along the path (their centres closer along it than the sum of their parabolas' half
lengths ``L_x``, which hold the car's half length: somewhere the car is beside both at once)
passed on opposite sides ask the car to be on both sides of them at once, or between them,
and when the slot between their vertices is closed it stops in front of them. It happens
when a moving obstacle meets another: on random-moving:135 (nlp, mu 1.0) a static obstacle
0.33 m left of the path and an oncoming one 0.70 m right of it met 10 m ahead of the car,
which stood still in front of them until the oncoming one and a slow one from behind struck
it.

:func:`shared_sides` finds the pairs of a request's obstacles that conflict so at a stage
time at which the car may be beside them (between hardest braking and full acceleration
from its speed; positions predicted as :mod:`nearlimit.stage_obstacles` predicts them: moved
along and across the path tangent at each obstacle), joins conflicting pairs into groups,
and gives every obstacle of a group one side: of the sides where the group's vertices fit in
the centre of gravity's corridor (:mod:`nearlimit.corridor`), the one nearer the car's own
offset (a side chosen at speed is kept as the car moves toward it); when they do not fit on
both, the roomier.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nearlimit.obstacles import PlacedObstacle, moved

MIN_SLOT = 0.25  # m: a slot between two vertices narrower than this counts as closed (the
# safety guard's check margin; a 0.1 m slot stalled nlp and scp on the handwritten
# CommonRoad file, README "CommonRoad scenarios")


def predicted_path_coordinates(
    placed: PlacedObstacle, s0: float, time: float, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(sigma (K,), lateral (K,)) m of an obstacle at ``times`` (s, absolute): its arc length
    relative to ``s0`` and its offset from the path, moved along and across the path's
    tangent at where it stands at ``time``."""
    sigma, lateral = placed.s - s0, placed.lateral_offset
    if not placed.obstacle.moving:
        return np.full(len(times), sigma), np.full(len(times), lateral)
    heading = placed.parabola.axis_heading
    tangent = np.array([np.cos(heading), np.sin(heading)])
    centres = placed.obstacle.centre_at(np.append(time, times))
    shift = centres[1:] - centres[0]
    return sigma + shift @ tangent, lateral + shift @ np.array([-tangent[1], tangent[0]])


def _conflict_stages(
    sides: np.ndarray,
    sigma: np.ndarray,
    lateral: np.ndarray,
    vertex_and_half: tuple[np.ndarray, np.ndarray],
    car_sigma: np.ndarray,
) -> np.ndarray:
    """(n, n): for each pair of obstacles, the first stage at which they overlap along the
    path where the car may be by then (``car_sigma`` (K, 2) m, its nearest and farthest arc
    length) and are passed on opposite sides (``sides`` (n,)) through no slot of
    ``MIN_SLOT`` between them; -1 where they never do. The car cannot be on both sides of
    them at once, and between them only where their vertices leave room. ``sigma``, ``lateral`` (n, K) m are their predicted
    path coordinates, ``vertex_and_half`` their parabolas' vertex offsets and half lengths
    (n,) m."""
    vertex, half = vertex_and_half
    reach = (half[:, None] + half[None, :])[..., None]  # (n, n, 1)
    lower = np.minimum(sigma[:, None], sigma[None, :]) - reach
    upper = np.maximum(sigma[:, None], sigma[None, :]) + reach
    near = (lower <= car_sigma[:, 1]) & (upper >= car_sigma[:, 0])
    overlap = np.abs(sigma[:, None] - sigma[None, :]) < reach
    # between them: the one above passed on its right, the one below on its left
    i_above = lateral[:, None] >= lateral[None, :]
    between = np.where(i_above, sides[:, None, None] == -1, sides[None, :, None] == -1)
    slot = (
        np.abs(lateral[:, None] - lateral[None, :]) - (vertex[:, None] + vertex[None, :])[..., None]
    )
    opposite = (sides[:, None] != sides[None, :])[..., None]
    conflict = opposite & near & overlap & ~(between & (slot > MIN_SLOT))
    return np.where(conflict.any(axis=2), np.argmax(conflict, axis=2), -1)


def _may_conflict(sides: np.ndarray, sigma: np.ndarray, half: np.ndarray) -> bool:
    """Whether any two obstacles on opposite sides come within their half lengths ``half``
    (n,) m of each other's arc-length range ``sigma`` (n, K) m (a quick test that most
    requests, their obstacles tens of metres apart, pass)."""
    low, high = sigma.min(axis=1) - half, sigma.max(axis=1) + half
    close = (low[:, None] < high[None, :]) & (low[None, :] < high[:, None])
    return bool(np.any(close & (sides[:, None] != sides[None, :])))


def _find(root: list[int], i: int) -> int:
    """The root of item ``i`` in the union-find parents ``root``."""
    while root[i] != i:
        i = root[i]
    return i


def _group_side(
    lateral: np.ndarray, vertex: np.ndarray, car_lateral: float, corridor: float
) -> int:
    """+1 (left) or -1 (right) for a group of obstacles at offsets ``lateral`` (g,) m with
    vertex offsets ``vertex`` (g,) m: of the sides where their vertices fit inside the
    centre of gravity's corridor (``corridor`` m either side of the path), the one nearer the
    car's own offset ``car_lateral`` m; when they do not fit on both, the roomier one."""
    left_edge, right_edge = float(np.max(lateral + vertex)), float(np.min(lateral - vertex))
    room_left, room_right = corridor - left_edge, corridor + right_edge
    if min(room_left, room_right) >= 0:
        return 1 if abs(left_edge - car_lateral) <= abs(right_edge - car_lateral) else -1
    return 1 if room_left >= room_right else -1


def shared_sides(
    obstacles: list[PlacedObstacle],
    s0: float,
    time: float,
    times: np.ndarray,
    car_sigma: np.ndarray,
    car_lateral: float = 0.0,
    corridor: float = float("inf"),
) -> list[PlacedObstacle]:
    """The obstacles, in the same order, with one passing side per conflicting group (module
    docstring). ``times`` (K,) s are the absolute times the conflicts are looked for at,
    ``car_sigma`` (K, 2) m the nearest and farthest arc length from s0 the car may have
    reached by each (a conflict counts only where the car may be beside it by then);
    ``car_lateral`` m is the car's offset from the path, ``corridor`` m how far either side of
    the path its centre of gravity may go (the road's half width less the planners' inset,
    :mod:`nearlimit.corridor`; infinite: no edges)."""
    if len(obstacles) < 2:
        return list(obstacles)
    coordinates = [predicted_path_coordinates(o, s0, time, times) for o in obstacles]
    sigma, lateral = (np.array([c[axis] for c in coordinates]) for axis in (0, 1))
    vertex = np.array([o.parabola.vertex_offset for o in obstacles])
    vertex_and_half = (vertex, np.array([o.parabola.half_length for o in obstacles]))
    sides = np.array([o.parabola.side for o in obstacles])
    if not _may_conflict(sides, sigma, vertex_and_half[1]):
        return list(obstacles)
    root, stage = list(range(len(obstacles))), np.full(len(obstacles), len(times))
    while True:  # a group's side can set it against another obstacle: join them and again
        # (each pass that finds a conflict joins two groups: at most n - 1 passes)
        stages = _conflict_stages(sides, sigma, lateral, vertex_and_half, car_sigma)
        pairs = np.argwhere(np.triu(stages >= 0, 1))
        if len(pairs) == 0:
            return [_on_side(o, int(side)) for o, side in zip(obstacles, sides, strict=True)]
        for i, j in pairs:
            stage[[i, j]] = np.minimum(stage[[i, j]], stages[i, j])
            root[_find(root, i)] = _find(root, j)
        for group in _members(root):
            at_stage = lateral[group, stage[group]]
            sides[group] = _group_side(at_stage, vertex[group], car_lateral, corridor)


def _on_side(placed: PlacedObstacle, side: int) -> PlacedObstacle:
    """The placed obstacle with its parabola on ``side`` (itself when it is there already)."""
    p = placed.parabola
    if p.side == side:
        return placed
    return replace(placed, parabola=moved(p, p.centre, p.axis_heading, side))


def _members(root: list[int]) -> list[list[int]]:
    """The groups of two or more that ``root`` (union-find parents) joins."""
    groups: dict[int, list[int]] = {}
    for i in range(len(root)):
        groups.setdefault(_find(root, i), []).append(i)
    return [group for group in groups.values() if len(group) > 1]
