"""The notebooks run end to end on a short scenario, and print what a direct run gives."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from experiments.comparison import compare_planners
from experiments.scenario import load_scenario
from experiments.tables import summary_table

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
# Columns of experiments.tables.summary_table holding solve wall times, which differ from
# run to run: the only ones not compared.
WALL_TIME_COLUMNS = ("med ms", "p95 ms")
# Columns read back by name: (header, RunSummary field, decimals printed).
NAMED_COLUMNS = [
    ("lap s", "sim_time_s", 1),
    ("/QSS", "lap_time_ratio_to_qss", 2),
    ("mean v", "mean_speed_mps", 2),
    ("lat RMS", "lateral_error_rms_m", 3),
    ("lat max", "lateral_error_max_m", 3),
    ("slip deg", "max_sideslip_deg", 1),
]


def _span(header: str, name: str) -> slice:
    """Characters of a right-aligned column: from the end of the header word before it to
    the end of its name."""
    end = header.index(name) + len(name)
    return slice(len(header[: header.index(name)].rstrip()), end)


def _masked(line: str, header: str) -> str:
    for name in WALL_TIME_COLUMNS:
        span = _span(header, name)
        line = line[: span.start] + "#" * (span.stop - span.start) + line[span.stop :]
    return line


def test_compare_planners_notebook_prints_what_a_direct_run_gives(tmp_path, monkeypatch):
    """The notebook's printed table against compare_planners run here on the same scenario
    (the closed loop is deterministic: the simulation pauses during each solve): the same
    text in every column but the solve wall times, and the lap time, lap / QSS, mean speed,
    lateral error and sideslip read back from it equal to the direct run's summaries to the
    precision they are printed with."""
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
    first = next(i for i, line in enumerate(lines) if line.startswith("planner"))
    header, printed = lines[first], lines[first + 1 : first + 1 + len(PLANNERS)]

    direct = compare_planners(load_scenario(scenario), PLANNERS)
    expected_header, *expected = summary_table(direct.summaries).splitlines()
    assert header == expected_header
    assert [row.split()[0] for row in printed] == PLANNERS
    for row, expected_row in zip(printed, expected, strict=True):
        assert _masked(row, header) == _masked(expected_row, header)
    for row, summary in zip(printed, direct.summaries, strict=True):
        assert summary.end_reason == "finished" and row.split()[1] == "finished"
        for name, field, decimals in NAMED_COLUMNS:
            value = float(row[_span(header, name)])
            # the printed value is the direct one rounded: within half its last digit
            tolerance = 0.5 * 10.0**-decimals + 1e-9
            assert value == pytest.approx(getattr(summary, field), abs=tolerance), name
    assert (tmp_path / "out" / "speed.png").exists() and (tmp_path / "out" / "nlp.rrd").exists()
