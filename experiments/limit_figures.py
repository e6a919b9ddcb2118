"""The car's g-g-v diagram beside the planners' identified envelope, and what the envelope
gives up: figures and the comparison table of ``nearlimit limit ggv``.

The diagram is in the path frame (a_t, a_n), the envelope in the vehicle frame (u_x, u_y);
the two differ by the sideslip (at most 0.1-0.3 rad at the limit), which the comparison
ignores. Areas are integrated in polar form, 0.5 * integral r(theta)^2 dtheta, both sets
being stars around the origin.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from limit.ggv import GGVDiagram
from nearlimit.envelope import AccelerationEnvelope

FIGURE_SPEEDS = (10.0, 20.0, 30.0, 40.0)  # m/s
_ANGLES = np.linspace(-np.pi, np.pi, 3601)


def comparison_rows(
    ggv: GGVDiagram, envelope: AccelerationEnvelope, speeds=FIGURE_SPEEDS
) -> list[dict]:
    """Per speed: the car's steady lateral limit and the envelope's (m/s^2), the car's
    largest acceleration and braking and the envelope's (along u_y, u_x), the share of the car's
    diagram the envelope covers and the envelope's area outside the car's (a share of the
    car's area)."""
    rows = []
    for v in speeds:
        car, inner = ggv.radius_along(v, _ANGLES), envelope.radius_along(v, _ANGLES)
        area = np.trapezoid(car**2, _ANGLES)
        low, high = ggv.tangential_limits(v, 0.0)
        axes = envelope.radius_along(v, np.array([0.0, np.pi / 2, np.pi]))
        rows.append(
            {
                "speed": v,
                "car_lateral": ggv.steady_normal(v),
                "envelope_lateral": float(axes[1]),
                "car_accel": high,
                "envelope_accel": float(axes[0]),
                "car_brake": low,
                "envelope_brake": -float(axes[2]),
                "covered": float(np.trapezoid(np.minimum(car, inner) ** 2, _ANGLES) / area),
                "outside": float(
                    np.trapezoid(np.maximum(inner, car) ** 2 - car**2, _ANGLES) / area
                ),
            }
        )
    return rows


def plot_ggv_beside_envelope(
    ggv: GGVDiagram, envelope: AccelerationEnvelope, path: Path, speeds=FIGURE_SPEEDS
) -> Path:
    """One panel per speed: the car's g-g-v boundary and the identified envelope."""
    fig, axes = plt.subplots(1, len(speeds), figsize=(4 * len(speeds), 4.4), sharey=True)
    for ax, v in zip(np.atleast_1d(axes), speeds, strict=True):
        car, inner = ggv.radius_along(v, _ANGLES), envelope.radius_along(v, _ANGLES)
        ax.plot(car * np.sin(_ANGLES), car * np.cos(_ANGLES), "k-", lw=1.5, label="car (g-g-v)")
        ax.plot(
            inner * np.sin(_ANGLES), inner * np.cos(_ANGLES), "tab:blue", lw=1.2, label="envelope"
        )
        ax.set(title=f"{v:.0f} m/s", xlabel="a_n, u_y (m/s^2)", aspect="equal")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("a_t, u_x (m/s^2)")
    np.atleast_1d(axes)[0].legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
