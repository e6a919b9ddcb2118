"""Planners on many random scenarios: how often each drives them clean, and how fast.

Every (seed, moving, mu, planner) cell is one closed-loop run of
:func:`experiments.comparison.run_planner` on :func:`experiments.random_scenario.random_scenario`,
in ``workers`` processes. A run is **clean** when it finishes with no collision, no road
departure and no unsafe plan driven. The speed is reported as the run's mean speed over the
QSS profile's mean speed on the same path with no obstacles (the clear road's limit under the
identified envelope), so that later work can raise it. A run that raises is a row with its
error, and the others go on. (The sweep issue brings the same on Dask, with resuming.)
"""

from __future__ import annotations

import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from statistics import median

from experiments.comparison import run_planner
from experiments.random_scenario import random_scenario, write_scenario_toml
from experiments.scenario import load_scenario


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
    message: str = ""

    @property
    def clean(self) -> bool:
        return (
            self.end_reason == "finished"
            and self.collisions == 0
            and self.road_departures == 0
            and self.unsafe_plans_driven == 0
        )


def run_cell(cell: Cell) -> CellResult:
    """One closed loop (never raises: an error becomes the row's message)."""
    try:
        data = random_scenario(cell.seed, moving=cell.moving)
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / f"{data['name']}.toml"
            write_scenario_toml(data, path)
            scenario = replace(load_scenario(path), mu=cell.mu)
        _, summary = run_planner(scenario, cell.planner)
        qss_mean = scenario.path.length / summary.qss_lap_time_s  # the summary's QSS at cell.mu
        ratio = summary.mean_speed_mps / qss_mean if summary.finished else None
        return CellResult(
            cell,
            summary.end_reason,
            summary.collisions,
            summary.road_departures,
            summary.unsafe_plans_driven,
            summary.plans_rejected,
            summary.emergency_plans,
            summary.min_obstacle_clearance_m,
            ratio,
        )
    except Exception as err:  # a failed cell is a row, the evaluation goes on
        return CellResult(cell, "error", 0, 0, 0, 0, 0, None, None, f"{type(err).__name__}: {err}")


def evaluate(cells: list[Cell], workers: int = 2) -> list[CellResult]:
    """Every cell, in ``workers`` processes, in order."""
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(run_cell, cells))


def cells_for(
    seeds: list[int], moving: list[bool], mu: list[float], planners: list[str]
) -> list[Cell]:
    return [Cell(s, m, f, p) for s in seeds for m in moving for f in mu for p in planners]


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
