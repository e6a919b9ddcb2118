"""Comparison plots of closed-loop runs: the paper's Figs. 6-10."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from closed_loop.runner import RunResult
from nearlimit.qss import SpeedProfile


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_trajectories(results: dict[str, RunResult], path: Path) -> Path:
    """Fig. 6: the reference path (dotted), each car's trajectory and the obstacles."""
    first = next(iter(results.values()))
    fig, ax = plt.subplots(figsize=(9, 6))
    ax.plot(first.path.xy[:, 0], first.path.xy[:, 1], "k:", lw=1, label="reference")
    for name, result in results.items():
        ax.plot(result.trace.column("x"), result.trace.column("y"), lw=1.2, label=name)
    for o in first.obstacles:
        ax.add_patch(plt.Circle((o.x, o.y), o.radius, color="tab:orange", alpha=0.8))
    ax.set(xlabel="X (m)", ylabel="Y (m)", title="Trajectories")
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_speed(
    results: dict[str, RunResult],
    qss: SpeedProfile,
    lateral_accel: float,
    path: Path,
    limit: SpeedProfile | None = None,
) -> Path:
    """Fig. 7: speed against s, with sqrt(a_lat / kappa), the QSS profile under the planners'
    envelope and, when given, the car's limit lap (``limit``, :mod:`limit.lap`)."""
    first = next(iter(results.values()))
    fig, ax = plt.subplots(figsize=(9, 4))
    s = first.path.s
    lateral_limit = np.sqrt(lateral_accel / np.maximum(np.abs(first.path.curvature), 1e-6))
    ax.plot(s, np.minimum(lateral_limit, 45), color="0.7", lw=1, label="sqrt(a_lat / kappa)")
    ax.plot(qss.s, qss.speed, "k--", lw=1, label=f"QSS, planners' envelope ({qss.lap_time:.1f} s)")
    if limit is not None:
        ax.plot(
            limit.s,
            limit.speed,
            "k-",
            lw=1,
            label=f"limit lap, car's g-g-v ({limit.lap_time:.1f} s)",
        )
    for name, result in results.items():
        ax.plot(
            result.trace.column("s"),
            np.hypot(result.trace.column("vx"), result.trace.column("vy")),
            lw=1.2,
            label=name,
        )
    ax.set(xlabel="s (m)", ylabel="speed (m/s)", ylim=(0, 40), title="Speed along the path")
    ax.legend(fontsize=8, ncol=2)
    return _save(fig, path)


def plot_lateral_error(results: dict[str, RunResult], path: Path) -> Path:
    """Figs. 8-9: lateral error against s."""
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for name, result in results.items():
        ax.plot(result.trace.column("s"), result.trace.column("lateral_error"), lw=1, label=name)
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="s (m)", ylabel="lateral error (m)", title="Lateral error against the reference")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_solve_times(results: dict[str, RunResult], path: Path) -> Path:
    """Fig. 10: solve time of each plan against s."""
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for name, result in results.items():
        s0 = [s for _, s, _ in result.trace.plans]
        ax.semilogy(s0, result.solve_times * 1e3, ".", ms=3, label=name)
    ax.set(xlabel="s (m)", ylabel="solve time (ms)", title="Planner solve time")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_comparison(
    results: dict[str, RunResult],
    qss: SpeedProfile,
    lateral_accel: float,
    directory: Path,
    limit: SpeedProfile | None = None,
) -> list[Path]:
    """All four figures into ``directory`` (``limit``: the limit lap's profile, in the speed
    figure)."""
    directory.mkdir(parents=True, exist_ok=True)
    return [
        plot_trajectories(results, directory / "trajectories.png"),
        plot_speed(results, qss, lateral_accel, directory / "speed.png", limit),
        plot_lateral_error(results, directory / "lateral_error.png"),
        plot_solve_times(results, directory / "solve_time.png"),
    ]
