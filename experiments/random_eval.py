"""Planners on many random scenarios: how often each drives them clean, and how fast.

``nearlimit scenario evaluate`` is a front end on the sweep engine (:mod:`experiments.sweep`):
its (seed, moving, mu, planner) cells are the cells of the sweep :func:`evaluation_sweep`
makes (scenarios ``random:SEED`` / ``random-moving:SEED``, our default setup), run on Dask
into ``DIR/results.jsonl`` (so an evaluation resumes as a sweep does), and this module turns
the rows into its tables. A run is **clean** when it finishes with no collision, no road
departure and no unsafe plan driven (:func:`experiments.sweep_report.is_clean`). The speed is
reported as the run's mean speed over the QSS profile's mean speed on the same path with no
obstacles (the clear road's limit under the identified envelope), so that later work can
raise it. A run that raises is a row with its error, and the others go on.
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import median

from experiments.sweep_file import RANDOM_KINDS, Sweep, parse_sweep, random_spec
from experiments.sweep_report import is_clean


@dataclass(frozen=True)
class Cell:
    """One run: a random scenario, a road friction, a planner."""

    seed: int
    moving: bool
    mu: float
    planner: str


@dataclass(frozen=True)
class CellResult:
    cell: Cell
    end_reason: str  # the run's, or "error"
    collisions: int
    road_departures: int
    unsafe_plans_driven: int
    plans_rejected: int
    emergency_plans: int
    min_clearance_m: float | None
    speed_ratio_to_qss: float | None  # mean speed / clear-road QSS mean speed (finished runs)
    clean: bool
    message: str = ""


def evaluation_sweep(
    seeds: list[int], moving: list[bool], mu: list[float], planners: list[str]
) -> Sweep:
    """The sweep of every (seed, moving, mu, planner) cell, in that order."""
    scenarios = [random_spec(seed, m) for seed in seeds for m in moving]
    data = {"scenarios": scenarios, "mu": mu, "planners": planners}
    return parse_sweep(data, source="nearlimit scenario evaluate")


def result_of(row: dict) -> CellResult:
    """A sweep row of a random scenario as an evaluation's result."""
    kind, _, seed = row["scenario"].partition(":")
    cell = Cell(int(seed), RANDOM_KINDS[kind], row["mu"], row["planner"])
    if row["status"] == "error":
        return CellResult(cell, "error", 0, 0, 0, 0, 0, None, None, False, row["message"])
    qss_mean = row["path_length_m"] / row["qss_lap_time_s"]  # the summary's QSS at the cell's mu
    ratio = row["mean_speed_mps"] / qss_mean if row["finished"] else None
    return CellResult(
        cell,
        row["end_reason"],
        row["collisions"],
        row["road_departures"],
        row["unsafe_plans_driven"],
        row["plans_rejected"],
        row["emergency_plans"],
        row["min_obstacle_clearance_m"],
        ratio,
        is_clean(row),
    )


def runs_table(results: list[CellResult]) -> str:
    """One row per run."""
    rows = [
        f"{'seed':>5}{'moving':>8}{'mu':>5}  {'planner':<12}{'end':>11}{'coll':>5}{'off rd':>7}{'unsafe':>7}{'reject':>7}{'emerg':>6}{'clear m':>8}{'v/QSS':>7}"
    ]
    for r in results:
        c = r.cell
        clear = "-" if r.min_clearance_m is None else f"{r.min_clearance_m:.2f}"
        ratio = "-" if r.speed_ratio_to_qss is None else f"{r.speed_ratio_to_qss:.3f}"
        rows.append(
            f"{c.seed:>5}{'yes' if c.moving else 'no':>8}{c.mu:>5.2f}  {c.planner:<12}{r.end_reason:>11}"
            f"{r.collisions:>5}{r.road_departures:>7}{r.unsafe_plans_driven:>7}{r.plans_rejected:>7}"
            f"{r.emergency_plans:>6}{clear:>8}{ratio:>7}" + (f"  {r.message}" if r.message else "")
        )
    return "\n".join(rows)


def planner_table(results: list[CellResult]) -> str:
    """Per planner and mu: runs, clean runs, the failures by kind, the median speed ratio."""
    rows = [
        f"{'planner':<12}{'mu':>5}{'runs':>6}{'clean':>7}{'finished':>9}{'collided':>9}{'off road':>9}{'unsafe':>7}{'errors':>7}{'median v/QSS':>13}"
    ]
    keys = sorted({(r.cell.planner, r.cell.mu) for r in results}, key=lambda k: (k[0], -k[1]))
    for planner, mu in keys:
        group = [r for r in results if (r.cell.planner, r.cell.mu) == (planner, mu)]
        ratios = [r.speed_ratio_to_qss for r in group if r.speed_ratio_to_qss is not None]
        rows.append(
            f"{planner:<12}{mu:>5.2f}{len(group):>6}{sum(r.clean for r in group):>7}"
            f"{sum(r.end_reason == 'finished' for r in group):>9}{sum(r.collisions > 0 for r in group):>9}"
            f"{sum(r.road_departures > 0 or r.end_reason == 'left_road' for r in group):>9}"
            f"{sum(r.unsafe_plans_driven > 0 for r in group):>7}{sum(r.end_reason == 'error' for r in group):>7}"
            f"{(f'{median(ratios):.3f}' if ratios else '-'):>13}"
        )
    return "\n".join(rows)
