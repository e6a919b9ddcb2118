"""A test helper: an envelope's boundary found on the planners' own constraints."""

import numpy as np

from nearlimit.envelope import AccelerationEnvelope


def radius_by_margins(envelope: AccelerationEnvelope, speed: float, directions) -> np.ndarray:
    """Distance (n,) m/s^2 from the origin to the envelope's boundary along ``directions``
    (n,) rad, by bisection on its margins (>= 0 inside): the region is convex and holds the
    origin, so along each ray it is one segment from 0. Independent of
    :meth:`AccelerationEnvelope.radius_along`."""
    directions = np.asarray(directions, dtype=float)
    unit = np.column_stack([np.cos(directions), np.sin(directions)])
    lo, hi = np.zeros(len(unit)), np.full(len(unit), 50.0)
    for _ in range(50):
        mid = (lo + hi) / 2
        inside = np.all(envelope.margins(mid[:, None] * unit, speed) >= 0, axis=1)
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return lo
