"""The report of a sweep (``nearlimit sweep report DIR``): tables and figures from its rows.

Markdown tables, one row per planner and one per planner and mu (and per setup when the sweep
has several): runs, errors, finished, clean, runs with a collision, runs that left the road,
the median and p95 of the lap ratio over the finished runs, the mean speed, and the solve
times. The lap ratio is lap / limit (``lap_time_ratio_to_limit``) when the rows have it, else
lap / QSS (``lap_time_ratio_to_qss``). Figures: box plots of the lap ratio and of the least
obstacle clearance per planner and mu, and the share of clean runs against mu per planner.
"""

from __future__ import annotations

from pathlib import Path
from statistics import mean, median

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

RATIO_FIELDS = (  # (row field, column label), the first one the rows have is used
    ("lap_time_ratio_to_limit", "lap/limit"),
    ("lap_time_ratio_to_qss", "lap/QSS"),
)
REPORT = "report.md"  # the report's file name in the sweep's directory


def is_clean(row: dict) -> bool:
    """A run that finished with no collision, no road departure and no unsafe plan driven."""
    return (
        row["status"] == "ok"
        and row["end_reason"] == "finished"
        and row["collisions"] == 0
        and row["road_departures"] == 0
        and row["unsafe_plans_driven"] == 0
    )


def left_road(row: dict) -> bool:
    """A run whose footprint left the road, or that ended ``left_road``."""
    return row["status"] == "ok" and (
        row["road_departures"] > 0 or row["end_reason"] == "left_road"
    )


def ratio_field(rows: list[dict]) -> tuple[str, str]:
    """(field, label) of the lap ratio the report uses (module docstring)."""
    for field, label in RATIO_FIELDS:
        if any(field in row for row in rows):
            return field, label
    return RATIO_FIELDS[-1]


def _fmt(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _p95(values: list[float]) -> float | None:
    return float(np.percentile(values, 95)) if values else None


def _median(values: list[float]) -> float | None:
    return median(values) if values else None


def _group_line(label: list[str], group: list[dict], ratio: str) -> str:
    ok = [r for r in group if r["status"] == "ok"]
    ratios = [r[ratio] for r in ok if r.get(ratio) is not None]
    cells = [
        *label,
        str(len(group)),
        str(len(group) - len(ok)),
        str(sum(r["finished"] for r in ok)),
        str(sum(is_clean(r) for r in group)),
        str(sum(r["collisions"] > 0 for r in ok)),
        str(sum(left_road(r) for r in group)),
        _fmt(_median(ratios)),
        _fmt(_p95(ratios)),
        _fmt(mean(r["mean_speed_mps"] for r in ok) if ok else None, 2),
        _fmt(_median([r["solve_time_ms"]["median"] for r in ok]), 1),
        _fmt(_p95([r["solve_time_ms"]["p95"] for r in ok]), 1),
    ]
    return "| " + " | ".join(cells) + " |"


def _table(rows: list[dict], keys: list[str]) -> str:
    """One markdown row per distinct value of ``keys`` (row fields), sorted."""
    ratio, label = ratio_field(rows)
    header = [
        *keys,
        "runs",
        "errors",
        "finished",
        "clean",
        "collided",
        "off road",
        f"median {label}",
        f"p95 {label}",
        "mean v m/s",
        "solve med ms",
        "solve p95 ms",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    groups = sorted({tuple(row[k] for k in keys) for row in rows}, key=str)
    for values in groups:
        group = [row for row in rows if tuple(row[k] for k in keys) == values]
        lines.append(_group_line([str(v) for v in values], group, ratio))
    return "\n".join(lines)


def report_tables(rows: list[dict]) -> str:
    """The report's markdown: the tables per planner and per planner and mu."""
    extra = ["setup"] if len({row["setup"] for row in rows}) > 1 else []
    _, label = ratio_field(rows)
    return "\n".join(
        [
            f"{len(rows)} runs of {len({row['scenario'] for row in rows})} scenarios.",
            "",
            "### Per planner",
            "",
            _table(rows, ["planner", *extra]),
            "",
            "### Per planner and mu",
            "",
            _table(rows, ["planner", *extra, "mu"]),
            "",
            "clean: finished with no collision, no road departure and no unsafe plan driven; "
            "collided / off road: runs with a collision / a road departure; "
            f"{label} over the finished runs; solve med: median of the runs' median solve times, "
            "solve p95: p95 of the runs' p95.",
        ]
    )


def _groups(rows: list[dict]) -> list[tuple[str, float]]:
    return sorted({(row["planner"], row["mu"]) for row in rows}, key=lambda k: (k[0], -k[1]))


def _box_plot(rows: list[dict], field: str, ylabel: str, path: Path) -> Path:
    """Box plot of ``field`` over the successful rows that have it, per planner and mu."""
    groups = _groups(rows)
    data = [
        [
            r[field]
            for r in rows
            if (r["planner"], r["mu"]) == group and r["status"] == "ok" and r.get(field) is not None
        ]
        for group in groups
    ]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.1 * len(groups) + 1), 4))
    ax.boxplot([d if d else [np.nan] for d in data], showfliers=True)
    ax.set_xticks(range(1, len(groups) + 1), [f"{p}\nmu {m:g}" for p, m in groups], fontsize=8)
    ax.set(ylabel=ylabel)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def _success_plot(rows: list[dict], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(5, 4))
    for planner in sorted({row["planner"] for row in rows}):
        mus = sorted({r["mu"] for r in rows if r["planner"] == planner})
        share = [
            mean(is_clean(r) for r in rows if (r["planner"], r["mu"]) == (planner, mu))
            for mu in mus
        ]
        ax.plot(mus, share, "o-", label=planner)
    ax.set(xlabel="mu", ylabel="clean runs (share)", ylim=(-0.05, 1.05))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report_figures(rows: list[dict], out: Path) -> list[Path]:
    """lap_ratio.png, clearance.png and success_vs_mu.png in ``out``."""
    field, label = ratio_field(rows)
    return [
        _box_plot(rows, field, f"{label} (finished runs)", out / "lap_ratio.png"),
        _box_plot(
            rows, "min_obstacle_clearance_m", "least obstacle clearance, m", out / "clearance.png"
        ),
        _success_plot(rows, out / "success_vs_mu.png"),
    ]
