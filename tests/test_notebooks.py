"""The notebooks run end to end on a short scenario, and print what a direct run gives."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from experiments.comparison import compare_planners
from experiments.scenario import load_scenario

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
SHORT = """
name = "short"
start_speed = 10.0
[[segment]]
kind = "straight"
length = 30.0
[[segment]]
kind = "arc"
radius = 20.0
angle_deg = 60.0
[[segment]]
kind = "straight"
length = 20.0
"""
PLANNERS = ["nlp", "scp"]

# experiments.tables.summary_table's fixed-width columns: (header, width, decimals of the
# printed value; None for text and integers). "med ms" and "p95 ms" are solve wall times,
# which differ from run to run: they are the only columns not compared.
COLUMNS = [
    ("planner", 20, None), ("end", 10, None), ("lap s", 8, 1), ("/QSS", 7, 2),
    ("mean v", 8, 2), ("lat RMS", 9, 3), ("lat max", 9, 3), ("clear m", 9, 2),
    ("coll", 6, None), ("fail", 6, None), ("med ms", 8, 2), ("p95 ms", 8, 2),
    ("slip deg", 9, 1),
]  # fmt: skip
WALL_TIME_COLUMNS = {"med ms", "p95 ms"}


def _cells(line: str) -> dict[str, str]:
    cells, start = {}, 0
    for name, width, _ in COLUMNS:
        cells[name] = line[start : start + width].strip()
        start += width
    assert start == len(line), f"unexpected table line {line!r}"
    return cells


def _expected(summary) -> dict:
    return {
        "planner": summary.planner,
        "end": summary.end_reason,
        "lap s": summary.sim_time_s,
        "/QSS": summary.lap_time_ratio_to_qss,
        "mean v": summary.mean_speed_mps,
        "lat RMS": summary.lateral_error_rms_m,
        "lat max": summary.lateral_error_max_m,
        "clear m": summary.min_obstacle_clearance_m,
        "coll": summary.collisions,
        "fail": summary.plan_failures,
        "slip deg": summary.max_sideslip_deg,
    }


def test_compare_planners_notebook_prints_what_a_direct_run_gives(tmp_path, monkeypatch):
    """The notebook's printed table against compare_planners run here on the same scenario
    (the closed loop is deterministic: the simulation pauses during each solve): every
    column but the solve wall times, each to the precision it is printed with."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT)
    monkeypatch.setenv("NEARLIMIT_SCENARIO", str(scenario))
    monkeypatch.setenv("NEARLIMIT_PLANNERS", " ".join(PLANNERS))
    monkeypatch.setenv("NEARLIMIT_NOTEBOOK_OUT", str(tmp_path / "out"))
    notebook = nbformat.read(NOTEBOOKS / "compare_planners.ipynb", as_version=4)
    NotebookClient(
        notebook,
        timeout=600,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    ).execute()
    outputs = "".join(
        o.get("text", "")
        for cell in notebook.cells
        if cell.cell_type == "code"
        for o in cell.outputs
    )
    lines = outputs.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("planner"))
    assert list(_cells(lines[header]).values()) == [name for name, _, _ in COLUMNS]
    printed = [_cells(line) for line in lines[header + 1 : header + 1 + len(PLANNERS)]]

    direct = compare_planners(load_scenario(scenario), PLANNERS)
    assert [row["planner"] for row in printed] == PLANNERS
    for row, summary in zip(printed, direct.summaries, strict=True):
        assert summary.end_reason == "finished"
        for name, _, decimals in COLUMNS:
            if name in WALL_TIME_COLUMNS:
                continue
            value = _expected(summary)[name]
            if value is None:
                assert row[name] == "-", name
            elif decimals is None:
                assert row[name] == str(value), name
            else:
                # the printed value is the direct one rounded: within half its last digit
                tolerance = 0.5 * 10.0**-decimals + 1e-9
                assert float(row[name]) == pytest.approx(value, abs=tolerance), name
    assert (tmp_path / "out" / "speed.png").exists() and (tmp_path / "out" / "nlp.rrd").exists()
