"""Obstacles side by side along the path are passed on one side (docs/design.md pitfall 47).

Each obstacle's passing side comes from its own offset (:func:`nearlimit.obstacles.
passing_side`: opposite the side of the path it sits on). Two obstacles whose grown shapes
overlap along the path (their centres closer along it than the sum of their parabolas' half
lengths ``L_x``, which hold the car's half length: no position of the car is beside one and
not beside the other) with one left of the path and passed on the right and the other right
of it and passed on the left ask the car to drive between them, and when the slot between
their vertices is empty it stops in front of them. It happens when a moving obstacle meets
another: on random-moving:135 (nlp, mu 1.0) a static obstacle 0.33 m left of the path and an
oncoming one 0.70 m right of it met 10 m ahead of the car, which stood still in front of them
until the oncoming one and a slow one from behind struck it.

:func:`shared_sides` finds the pairs of a request's obstacles that conflict so at some stage
time of the horizon at which the car may be beside them (between hardest braking and
full acceleration from its speed; positions predicted as :mod:`nearlimit.stage_obstacles`
predicts them: moved along and across the path tangent at each obstacle), joins conflicting pairs into
groups, and gives every obstacle of a group one side: of the sides where the group leaves the
car room inside the road's corridor (:mod:`nearlimit.corridor`), the one nearer the car's own
offset (a side chosen at speed is kept as the car moves toward it); when neither leaves room,
the roomier.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.corridor import corridor_inset
from nearlimit.obstacles import PlacedObstacle, moved

CAR = CarGeometry()  # the default car: its corridor inset (nearlimit.corridor) weighs the sides


def predicted_path_coordinates(
    placed: PlacedObstacle, s0: float, time: float, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(sigma (K,), lateral (K,)) m of an obstacle at ``times`` (s, absolute): its arc length
    relative to ``s0`` and its offset from the path, moved along and across the path's
    tangent at where it stands at ``time``."""
    parabola = placed.parabola
    tangent = np.array([np.cos(parabola.axis_heading), np.sin(parabola.axis_heading)])
    normal = np.array([-tangent[1], tangent[0]])
    shift = placed.obstacle.centre_at(times) - placed.obstacle.centre_at(time)
    return placed.s - s0 + shift @ tangent, placed.lateral_offset + shift @ normal


def _conflicts(
    first: PlacedObstacle, second: PlacedObstacle, coordinates, car_sigma: np.ndarray
) -> int | None:
    """The first stage at which two obstacles overlapping along the path, where the car may
    be by then (``car_sigma`` (K, 2) m, its nearest and farthest arc length), are passed on
    opposite sides through no slot between them, None if none: the car cannot be on both
    sides at once, and between them only where their vertices leave room."""
    if first.parabola.side == second.parabola.side:
        return None
    (sigma_a, lateral_a), (sigma_b, lateral_b) = coordinates
    reach = first.parabola.half_length + second.parabola.half_length
    eta_a, eta_b = first.parabola.vertex_offset, second.parabola.vertex_offset
    # between them: the upper one passed on its right, the lower on its left
    a_upper = lateral_a >= lateral_b
    between = np.where(a_upper, first.parabola.side == -1, second.parabola.side == -1)
    slot = np.where(
        a_upper, lateral_a - eta_a - lateral_b - eta_b, lateral_b - eta_b - lateral_a - eta_a
    )
    near = np.minimum(sigma_a, sigma_b) - reach <= car_sigma[:, 1]
    near &= np.maximum(sigma_a, sigma_b) + reach >= car_sigma[:, 0]
    conflict = near & (np.abs(sigma_a - sigma_b) < reach) & ~(between & (slot > 0))
    return int(np.argmax(conflict)) if conflict.any() else None


def _find(root: list[int], i: int) -> int:
    while root[i] != i:
        i = root[i]
    return i


def _group_side(
    group: list[PlacedObstacle], lateral: list[float], car_lateral: float, road_half_width: float
) -> int:
    """+1 (left) or -1 (right): of the sides where the group's vertices leave the car room
    inside the road's corridor, the one nearer the car's own offset; when neither leaves room,
    the roomier one."""
    pairs = list(zip(group, lateral, strict=True))
    left_edge = max(lat + o.parabola.vertex_offset for o, lat in pairs)
    right_edge = min(lat - o.parabola.vertex_offset for o, lat in pairs)
    corridor = road_half_width - corridor_inset(CAR)
    room_left, room_right = corridor - left_edge, corridor + right_edge
    if min(room_left, room_right) >= 0 or not np.isfinite(road_half_width):
        return 1 if abs(left_edge - car_lateral) <= abs(right_edge - car_lateral) else -1
    return 1 if room_left >= room_right else -1


def shared_sides(
    obstacles: list[PlacedObstacle],
    s0: float,
    time: float,
    times: np.ndarray,
    car_sigma: np.ndarray,
    car_lateral: float = 0.0,
    road_half_width: float = float("inf"),
) -> list[PlacedObstacle]:
    """The obstacles, in the same order, with one passing side per conflicting group (module
    docstring). ``times`` (K,) s are the absolute times the conflicts are looked for at,
    ``car_sigma`` (K, 2) m the nearest and farthest arc length from s0 the car may have
    reached by each (a conflict counts only where the car may be beside it by then);
    ``car_lateral`` m is the car's offset from the path, ``road_half_width`` m (infinite: no
    edges) the road's."""
    coordinates = [predicted_path_coordinates(o, s0, time, times) for o in obstacles]
    result, root, stage = list(obstacles), list(range(len(obstacles))), {}
    while True:  # a group's side can set it against another obstacle: join them and again
        joined = False
        for i in range(len(result)):
            for j in range(i + 1, len(result)):
                pair = (coordinates[i], coordinates[j])
                k = _conflicts(result[i], result[j], pair, car_sigma)
                if k is None:
                    continue
                stage[i], stage[j] = min(stage.get(i, k), k), min(stage.get(j, k), k)
                root[_find(root, i)] = _find(root, j)
                joined = True
        if not joined:
            return result
        for group in _members(root):
            lateral = [float(coordinates[i][1][stage[i]]) for i in group]
            members = [obstacles[i] for i in group]
            side = _group_side(members, lateral, car_lateral, road_half_width)
            for i in group:
                p = obstacles[i].parabola
                flipped = moved(p, p.centre, p.axis_heading, side)
                result[i] = (
                    obstacles[i] if p.side == side else replace(obstacles[i], parabola=flipped)
                )


def _members(root: list[int]) -> list[list[int]]:
    """The groups of two or more that ``root`` (union-find parents) joins."""
    groups: dict[int, list[int]] = {}
    for i in range(len(root)):
        groups.setdefault(_find(root, i), []).append(i)
    return [group for group in groups.values() if len(group) > 1]
