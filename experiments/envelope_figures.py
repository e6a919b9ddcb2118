"""Figures of the envelope identification: the paper's Figs. 2-4 (fig:feasible,
fig:polygon-approx, fig:alpha-beta), drawn from our plant's samples."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy.spatial import ConvexHull

from identification.fit import DIRECTIONS, UNIT, EnvelopeFit
from identification.sampling import AccelerationSamples


def _hull_outline(points: np.ndarray) -> np.ndarray:
    hull = ConvexHull(points)
    return points[np.append(hull.vertices, hull.vertices[0])]


def _region_outline(fit: EnvelopeFit, speed: float) -> np.ndarray:
    r = fit.envelope.radius_along(speed, DIRECTIONS)
    points = r[:, None] * UNIT
    return np.vstack([points, points[:1]])


def plot_feasible(samples: AccelerationSamples, path: Path) -> Path:
    """Fig. 2: envelopes of the sampled (a_x, a_y) per speed, and (a_y, a_psi)."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 8))
    speeds = sorted(set(samples.v0.tolist()))
    colours = plt.cm.viridis(np.linspace(0, 1, len(speeds)))
    for speed, colour in zip(speeds, colours, strict=True):
        m = samples.at_speed(speed)
        outline = _hull_outline(np.column_stack([samples.ax[m], samples.ay[m]]))
        top.plot(outline[:, 0], outline[:, 1], color=colour, label=f"v_x0 = {speed:g} m/s")
        bottom.scatter(samples.ay[m], samples.yaw_acc[m], s=1, color=colour)
    top.set(
        xlabel="a_x (m/s^2)",
        ylabel="a_y (m/s^2)",
        title="Feasible accelerations, v_y0 in [-0.2, 0.2] v_x0",
    )
    top.set_aspect("equal")
    top.legend(fontsize=7, loc="upper left")
    bottom.set(xlabel="a_y (m/s^2)", ylabel="a_psi (rad/s^2)", title="Yaw vs lateral acceleration")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_polygon_approx(
    samples: AccelerationSamples, fit: EnvelopeFit, path: Path, speed: float = 20.0
) -> Path:
    """Fig. 3: the sampled set (blue) and the fitted approximation (red) at one speed."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), gridspec_kw={"width_ratios": [2, 1]})
    m = samples.at_speed(speed)
    points = np.column_stack([samples.ax[m], samples.ay[m]])
    outline = _hull_outline(points)
    region = _region_outline(fit, speed)
    for ax in axes:
        ax.scatter(points[:, 0], points[:, 1], s=1, color="tab:blue", alpha=0.4)
        ax.fill(
            outline[:, 0], outline[:, 1], color="tab:blue", alpha=0.15, label="sampled set (hull)"
        )
        ax.plot(region[:, 0], region[:, 1], color="tab:red", label="fitted approximation")
        ax.set_aspect("equal")
        ax.set(xlabel="a_x (m/s^2)", ylabel="a_y (m/s^2)")
    axes[0].set_title(f"v_x0 = {speed:g} m/s")
    axes[0].legend(fontsize=8)
    axes[1].set(xlim=(0, 5), ylim=(3, 9.5), title="detail: drive side")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_alpha_beta(fit: EnvelopeFit, path: Path) -> Path:
    """Fig. 4: sampled a_min, a_max against v_x0 with the polynomial fits (dashed)."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    speeds = np.array([p.speed for p in fit.per_speed])
    fine = np.linspace(speeds.min(), speeds.max(), 100)
    ax.plot(
        speeds,
        [p.a_max_sampled for p in fit.per_speed],
        "o",
        color="tab:green",
        label="a_max sampled",
    )
    ax.plot(
        speeds,
        [p.a_min_sampled for p in fit.per_speed],
        "o",
        color="tab:purple",
        label="a_min sampled",
    )
    ax.plot(fine, fit.envelope.a_max(fine), "--", color="tab:green", label="a_max(v0) fit")
    ax.plot(fine, fit.envelope.a_min(fine), "--", color="tab:purple", label="a_min(v0) fit")
    ax.set(xlabel="v_x0 (m/s)", ylabel="a_x bound (m/s^2)")
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_all(samples: AccelerationSamples, fit: EnvelopeFit, directory: Path) -> list[Path]:
    """Write the three figures as PNG into ``directory``; returns their paths."""
    directory.mkdir(parents=True, exist_ok=True)
    return [
        plot_feasible(samples, directory / "envelope_feasible.png"),
        plot_polygon_approx(samples, fit, directory / "envelope_polygon_approx.png"),
        plot_alpha_beta(fit, directory / "envelope_alpha_beta.png"),
    ]
