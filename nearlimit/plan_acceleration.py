"""How hard a plan's own motion accelerates: what the tires would have to give to drive it.

The double integrator's envelope bounds its controls u, not the acceleration of its motion:
the body turning at v_psi adds v_psi v_x of centripetal acceleration that no constraint sees
(docs/design.md, pitfall 29). This module measures a plan the way the plant meets it, from
its positions alone: the world-frame acceleration at each interior stage by central second
differences over the plan's (uniform) stage times. The closed loop reports the largest one of
the plans it drove and how many of them asked for more than :data:`GRIP_EXCESS` times the
envelope's largest acceleration (the run summary's ``max_plan_acceleration_mps2`` and
``plans_beyond_grip``).
"""

from __future__ import annotations

import numpy as np

from nearlimit.envelope import AccelerationEnvelope
from nearlimit.planning import Plan

GRIP_EXCESS = 1.1  # a plan asking for more than this times the envelope's reach is beyond grip


def planned_acceleration(plan: Plan) -> np.ndarray:
    """|d^2 (X, Y) / dt^2| (K - 1,) m/s^2 at the plan's interior stages, central second
    differences of ``plan.xy`` (K + 1, 2) m over its stage step (empty when the plan has
    fewer than three stages)."""
    if len(plan.t) < 3:
        return np.zeros(0)
    step = float(plan.t[1] - plan.t[0])
    second = np.diff(np.asarray(plan.xy, dtype=float), 2, axis=0) / step**2
    return np.hypot(second[:, 0], second[:, 1])


def envelope_reach(envelope: AccelerationEnvelope) -> float:
    """The largest acceleration (m/s^2) the envelope allows in any direction at any speed
    bound it holds: its larger semi-axis (the polygon and the bounds only cut it)."""
    return max(envelope.alpha, envelope.beta)


def beyond_grip(acceleration: np.ndarray, envelope: AccelerationEnvelope) -> bool:
    """Whether a plan whose :func:`planned_acceleration` is ``acceleration`` (n,) m/s^2 asks
    somewhere for more than :data:`GRIP_EXCESS` times the reach of ``envelope`` (already
    scaled to the road's mu)."""
    return bool(acceleration.size and acceleration.max() > GRIP_EXCESS * envelope_reach(envelope))
