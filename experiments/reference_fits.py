"""How far the horizon's reference fit strays from the path (README "Reference fits").

For a speed v, a horizon starts every 2 m along the path; each request's fit p_X, p_Y is
compared with the path itself over [s0, s0 + v T] (the path continued straight past its
end), and the worst distance over all horizons is kept.
"""

from __future__ import annotations

import numpy as np

from nearlimit.envelope import paper_envelope
from nearlimit.horizon import HorizonConfig, prepare_request
from nearlimit.path import ReferencePath, paper_path

PAPER_FIT = HorizonConfig(reference="poly", window="paper", kappa_source="fit")
FIT_SPEEDS = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0)  # m/s


def worst_fit_error(path: ReferencePath, config: HorizonConfig, speed: float) -> float:
    """m: the largest distance between fit and path over every horizon at ``speed`` m/s."""
    envelope, worst = paper_envelope(), 0.0
    for s0 in np.arange(0.0, path.length, 2.0):
        xy, heading = path.position(s0), float(path.heading_at(s0))
        state = np.array([xy[0], xy[1], heading, speed, 0.0, 0.0])
        request = prepare_request(state, path, envelope, 1.0, s_hint=s0, config=config)
        sigma = np.linspace(0.0, speed * config.horizon, 200)
        px, py = request.reference(sigma)
        truth = path.extended_offset_point(request.s0 + sigma)
        worst = max(worst, float(np.max(np.hypot(px - truth[:, 0], py - truth[:, 1]))))
    return worst


def fit_table(path: ReferencePath | None = None, speeds=FIT_SPEEDS) -> str:
    """The README's table: the paper's quintic against our spline, on the paper's path."""
    path = path or paper_path()
    rows = {"paper: one quintic": PAPER_FIT, "ours: cubic spline, 48 pieces": HorizonConfig()}
    lines = ["| speed | " + " | ".join(f"{v:g} m/s" for v in speeds) + " |"]
    lines.append("|---" * (len(speeds) + 1) + "|")
    for label, config in rows.items():
        errors = [worst_fit_error(path, config, v) for v in speeds]
        lines.append(f"| {label} | " + " | ".join(f"{e:.3f} m" for e in errors) + " |")
    return "\n".join(lines)
