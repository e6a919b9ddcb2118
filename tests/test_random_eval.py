"""Planners on random scenarios (experiments.random_eval, `nearlimit scenario evaluate`, a
front end on the sweep engine)."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import pytest

from experiments.cli import main
from experiments.cli.options import seeds
from experiments.random_eval import evaluation_sweep, planner_table, result_of, runs_table
from experiments.sweep import cell_tasks
from experiments.sweep_worker import run_cell


def test_an_unguarded_planner_is_not_clean_and_a_failing_cell_is_a_row():
    task = cell_tasks(evaluation_sweep([3], [False], [1.0], ["qss-tracker"]))[0]
    tracker = result_of(run_cell(task))
    # The qss-tracker ignores obstacles: it finishes, hits them, and drives unsafe plans.
    assert tracker.end_reason == "finished" and tracker.collisions > 0
    assert tracker.unsafe_plans_driven > 0 and not tracker.clean
    # It follows 0.95 of the clear-road QSS profile: a little under the QSS mean speed.
    assert 0.9 < tracker.speed_ratio_to_qss < 1.0
    broken = result_of(run_cell(replace(task, timeout=1e-9)))
    assert broken.end_reason == "error" and "wall-time limit" in broken.message
    runs, planners = runs_table([tracker, broken]), planner_table([tracker, broken])
    assert "wall-time limit" in runs
    row = next(line for line in planners.splitlines() if line.startswith("qss-tracker"))
    assert row.split()[2:5] == ["2", "0", "1"]  # runs, clean, finished
    assert row.split()[-2] == "1"  # errors


def test_evaluate_writes_its_tables_from_a_local_cluster(tmp_path, capsys):
    out = tmp_path / "evaluate"
    command = ["scenario", "evaluate", "2", "--moving", "no", "--planners", "qss-tracker"]
    assert main([*command, "--workers", "1", "--out", str(out)]) == 0
    (result,) = json.loads((out / "results.json").read_text())
    assert (result["seed"], result["moving"], result["mu"]) == (2, False, 1.0)
    assert result["end_reason"] == "finished" and result["message"] == ""
    assert "qss-tracker  1.00     1" in (out / "planners.txt").read_text()
    assert (out / "results.jsonl").exists()  # the sweep's table: the same command resumes
    assert "1 cells on 1 local worker processes: 0 already in" in capsys.readouterr().out


def test_seed_ranges():
    assert seeds("1-3,7") == [1, 2, 3, 7]
    for bad in ("a-b", "-2", ""):
        with pytest.raises(argparse.ArgumentTypeError):
            seeds(bad)


@pytest.mark.parametrize(
    "args",
    [["--mu", "0"], ["--mu", "3"], ["--planners", "no-such-planner"], ["--workers", "0"]],
)
def test_evaluate_refuses_bad_options_with_a_message(args, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["scenario", "evaluate", "1", *args])
    assert stop.value.code == 2
    assert f"argument {args[0]}" in capsys.readouterr().err
