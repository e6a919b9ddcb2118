"""The car's footprint as smooth constraints: clear of a circle and within the road's edges.

What "clear" means is :mod:`nearlimit.plan_check`'s: the footprint rectangle (half-sizes
``half_length`` x ``half_width`` of :class:`nearlimit.car.CarGeometry`, centred on the centre
of gravity) turned to the course angle, the direction of the motion between two samples (a
chord). Both functions take the chord's unit direction ``(ex, ey)`` and are plain arithmetic,
so they hold for numpy arrays and CasADi symbols alike (arrays broadcast).

- :func:`circle_separation`: a rectangle and a circle of radius R are at least R apart
  from its centre exactly when some unit direction w separates them: w . (c - p) minus the
  rectangle's support h(w) = L |w . e| + W |w . e_perp| is at least R (the distance from a
  point to a convex set is the largest such margin over w). The four sign choices of the
  absolute values give four smooth constraints; w = (cos phi, sin phi) is a free variable of
  the optimization, one per chord. With the same w at both ends of a chord, the rectangle
  swept along it (and a circle moving linearly meanwhile) stays separated too.
- :func:`road_corner_offsets`: the corners' lateral offsets from the path, the centre's
  offset plus the corner across the path tangent (:func:`nearlimit.plan_check.footprint_offsets`
  without the absolute values: the two outer corners on each side).
"""

from __future__ import annotations

from nearlimit.car import CarGeometry

_SIGNS = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))


def circle_separation(wx, wy, px, py, ex, ey, cx, cy, car: CarGeometry) -> list:
    """The four margins (each like the inputs), m, that must all be >= the circle's radius
    for the footprint at (px, py) m on the chord direction (ex, ey) (unit) to keep that far
    from the centre (cx, cy) m, along the unit separating direction (wx, wy) (module
    docstring)."""
    along = wx * ex + wy * ey  # w . e
    across = -wx * ey + wy * ex  # w . e_perp
    gap = wx * (cx - px) + wy * (cy - py)
    return [gap - a * car.half_length * along - b * car.half_width * across for a, b in _SIGNS]


def road_corner_offsets(lateral, tx, ty, ex, ey, car: CarGeometry) -> tuple[list, list]:
    """(left, right): the lateral offsets (m, positive left) of the two corners farthest to
    the left, and of the two farthest to the right, of the footprint whose centre is
    ``lateral`` m from the path, on the chord direction (ex, ey), where the path's unit
    tangent is (tx, ty). Left ones must stay <= the road's half width, right ones >= minus it
    (the chord within 90 degrees of the tangent)."""
    sin_rel = tx * ey - ty * ex  # sin of the chord's angle to the tangent
    cos_rel = tx * ex + ty * ey
    left = [lateral + car.half_width * cos_rel + a * car.half_length * sin_rel for a in (1, -1)]
    right = [lateral - car.half_width * cos_rel + a * car.half_length * sin_rel for a in (1, -1)]
    return left, right
