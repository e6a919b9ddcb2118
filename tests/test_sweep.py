"""Sweeps on Dask distributed (experiments.sweep*, `nearlimit sweep`): sweep files, rows,
errors, resume, an existing scheduler, the report, and planners reused from cell to cell."""

from __future__ import annotations

import json
import tomllib
from dataclasses import fields, replace
from pathlib import Path

import pytest

from closed_loop.summary import RunSummary
from experiments.cli import main
from experiments.comparison import run_planner
from experiments.scenario import load_scenario
from experiments.setup import Setup
from experiments.sweep import RESULTS, cell_tasks, read_rows, run_sweep
from experiments.sweep_file import SweepError, load_sweep, parse_seeds
from experiments.sweep_worker import CellKey, run_cell
from nearlimit import __version__
from nearlimit.horizon import HorizonConfig

STRAIGHT = """name = "straight"
start_speed = 8.0
[[segment]]
kind = "straight"
length = 60.0
"""
BEND = """name = "bend"
start_speed = 10.0
[[segment]]
kind = "straight"
length = 30.0
[[segment]]
kind = "arc"
radius = 30.0
angle_deg = 60.0
[[segment]]
kind = "straight"
length = 30.0
"""
SWEEP = """scenarios = ["straight.toml"]
mu = [1.0, 0.7]
planners = ["qss-tracker", "scp"]
"""
TIMING = {"wall_time_s", "solve_time_ms"}  # the only fields that differ between equal runs


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture()
def sweep_file(tmp_path) -> Path:
    _write(tmp_path, "straight.toml", STRAIGHT)
    return _write(tmp_path, "sweep.toml", SWEEP)


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as local:
        yield local


def _outcome(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING}


def test_a_sweep_on_a_running_scheduler_writes_every_row_and_resumes(
    cluster, sweep_file, tmp_path, capsys
):
    out = tmp_path / "out"
    command = [
        "sweep",
        str(sweep_file),
        "--out",
        str(out),
        "--scheduler",
        cluster.scheduler_address,
    ]
    assert main(command) == 0
    rows = read_rows(out / RESULTS)
    keys = {CellKey(r["scenario"], r["mu"], r["planner"], r["setup"]) for r in rows}
    assert keys == {
        CellKey("straight.toml", mu, planner, "default")
        for mu in (1.0, 0.7)
        for planner in ("qss-tracker", "scp")
    }
    summary_fields = {f.name for f in fields(RunSummary)} - {"scenario", "planner"}
    for row in rows:
        assert row["status"] == "ok" and row["message"] == ""
        assert summary_fields | {"scenario_name", "cell_wall_time_s", "package_version"} <= set(row)
        assert row["package_version"] == __version__ and row["scenario_name"] == "straight"
        assert row["finished"] and row["path_length_m"] == pytest.approx(60.0)
    # The row is the run the cell names: the same as running it here, at the cell's mu.
    scp_07 = next(r for r in rows if (r["planner"], r["mu"]) == ("scp", 0.7))
    scenario = replace(load_scenario(sweep_file.parent / "straight.toml"), mu=0.7)
    _, summary = run_planner(scenario, "scp")
    expected = {k: v for k, v in summary.to_dict().items() if k not in TIMING | {"scenario"}}
    assert {k: scp_07[k] for k in expected} == expected
    # Resume: the second run runs nothing and leaves the table as it was.
    table = (out / RESULTS).read_bytes()
    capsys.readouterr()
    assert main(command) == 0
    printed = capsys.readouterr().out
    assert "4 already in" in printed and "ran 0 (0 failed)" in printed
    assert (out / RESULTS).read_bytes() == table
    # The report: one table row per planner and one per planner and mu, and the figures.
    assert main(["sweep", "report", str(out)]) == 0
    report = (out / "report.md").read_text()
    per_planner = [line for line in report.splitlines() if line.startswith("| qss-tracker |")]
    assert per_planner[0].split(" | ")[1:5] == ["2", "0", "2", "2"]  # runs, errors, finished, clean
    assert len(per_planner) == 3  # pooled, then mu 0.7 and mu 1.0
    assert "lap/" in report
    for figure in ("lap_ratio.png", "clearance.png", "success_vs_mu.png"):
        assert (out / figure).stat().st_size > 1000


def test_cells_that_raise_are_error_rows_and_the_sweep_goes_on(cluster, sweep_file, tmp_path):
    """One cell passes its wall-time limit inside run_cell, one task raises outright (as when
    a worker dies): both become error rows with their message, the two others run."""
    from distributed import Client

    tasks = cell_tasks(load_sweep(sweep_file))
    timed_out, broken = tasks[0].key, tasks[1].key

    def runner(task):
        if task.key == broken:
            raise RuntimeError("the worker fell over")
        return run_cell(replace(task, timeout=1e-9) if task.key == timed_out else task)

    with Client(cluster) as client:
        run = run_sweep(tasks, tmp_path / "out", client, progress=False, cell_runner=runner)
    assert (run.ran, run.failed, run.skipped) == (4, 2, 0)
    rows = {
        CellKey(r["scenario"], r["mu"], r["planner"], r["setup"]): r
        for r in read_rows(tmp_path / "out" / RESULTS)
    }
    assert len(rows) == 4
    assert rows[timed_out]["status"] == "error"
    assert "wall-time limit" in rows[timed_out]["message"]
    assert rows[broken]["status"] == "error"
    assert rows[broken]["message"] == "RuntimeError: the worker fell over"
    assert sum(r["status"] == "ok" for r in rows.values()) == 2


@pytest.mark.parametrize("planner", ["scp", "nlp"])
def test_a_reused_planner_plans_as_a_new_one(planner, tmp_path):
    """A worker builds the MPC once; a cell after another one on the same planner gives the
    row a planner just built gives (the solvers' memory is forgotten, not only the warm start)."""
    from experiments import sweep_worker

    _write(tmp_path, "straight.toml", STRAIGHT)
    _write(tmp_path, "bend.toml", BEND)
    text = f'scenarios = ["straight.toml", "bend.toml"]\nmu = [0.8]\nplanners = ["{planner}"]\n'
    first, second = cell_tasks(load_sweep(_write(tmp_path, "sweep.toml", text)))
    assert run_cell(first)["status"] == "ok"
    built = dict(sweep_worker._local.planners)
    reused = run_cell(second)
    assert sweep_worker._local.planners == built  # the same MPC object, not a new one
    scenario = replace(load_scenario(tmp_path / "bend.toml"), mu=0.8)
    _, fresh = run_planner(scenario, planner)
    expected = {k: v for k, v in fresh.to_dict().items() if k not in TIMING | {"scenario"}}
    assert {k: reused[k] for k in expected} == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (SWEEP + "workers = 2\n", "unknown field(s) ['workers']"),
        (SWEEP.replace('"scp"', '"spc"'), "planners: unknown planner 'spc'"),
        (SWEEP.replace('"straight.toml"', '"random:9-3"'), "scenarios: 'random:9-3': seeds must"),
        (SWEEP.replace('"straight.toml"', '"random-moving:a"'), "'random-moving:a': seeds must"),
        (SWEEP.replace("0.7", "2.5"), "mu: 2.5 is not a road friction"),
        (SWEEP + "[setup]\nno-stiching = true\n", "[setup]: unknown field(s) ['no-stiching']"),
        (SWEEP + '[setup]\ncontroller = "pid"\n', "controller: unknown controller 'pid'"),
        (SWEEP + "timeout = -1\n", "timeout must be a wall time in s > 0, got -1"),
        (SWEEP + "[setup]\nreplan-period = 0.015\n", "replan-period: the replanning period"),
        (SWEEP + '[setup]\nreplan-period = "fast"\n', "replan-period must be a number"),
    ],
)
def test_a_malformed_sweep_file_gets_one_clear_error(text, message, tmp_path):
    path = _write(tmp_path, "bad.toml", text)
    with pytest.raises(SweepError) as error:
        load_sweep(path)
    assert str(error.value).startswith(f"{path}: ") and message in str(error.value)


def test_the_command_line_names_the_mistake(tmp_path, capsys):
    path = _write(tmp_path, "bad.toml", SWEEP.replace('"scp"', '"spc"'))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert f"nearlimit: {path}: planners: unknown planner 'spc'" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing ran
    missing = _write(tmp_path, "missing.toml", SWEEP.replace("straight.toml", "nowhere.toml"))
    assert main(["sweep", str(missing), "--out", str(tmp_path / "out")]) == 2
    assert "nowhere.toml: cannot read the scenario file" in capsys.readouterr().err


def test_seed_ranges_and_random_scenarios_expand_to_cells(tmp_path):
    assert parse_seeds("1-3,7") == [1, 2, 3, 7]
    for bad in ("a-b", "-2", "", "5-2", "1,,2"):
        with pytest.raises(ValueError, match="seeds must look like"):
            parse_seeds(bad)
    text = 'scenarios = ["random:1-2", "random-moving:2"]\nplanners = ["nlp", "scp"]\n'
    tasks = cell_tasks(load_sweep(_write(tmp_path, "sweep.toml", text)))
    assert [(t.key.scenario, t.key.planner) for t in tasks] == [
        (s, p) for s in ("random:1", "random:2", "random-moving:2") for p in ("nlp", "scp")
    ]
    assert {t.key.mu for t in tasks} == {1.0}  # no mu: the scenario's own
    static, moving = (tomllib.loads(tasks[i].scenario_text)["obstacle"] for i in (2, 4))
    assert not any({"speed", "vx", "vy"} & set(o) for o in static)
    assert any({"speed", "vx", "vy"} & set(o) for o in moving)


def test_a_line_cut_short_is_not_a_row(tmp_path):
    """A sweep killed while writing leaves half a line: it is skipped, so its cell runs again."""
    table = tmp_path / RESULTS
    row = {"scenario": "esses", "mu": 1.0, "planner": "nlp", "setup": "default", "status": "ok"}
    table.write_text(json.dumps(row) + '\n{"scenario": "esses", "mu"')
    assert read_rows(table) == [row]


def test_setup_tables_are_the_flags_of_nearlimit_run(tmp_path):
    text = (
        'scenarios = ["esses"]\nplanners = ["nlp"]\n'
        '[[setup]]\nname = "ours"\n'
        '[[setup]]\nname = "bare"\ncontroller = "paper"\nno-stitching = true\n'
        "no-safety-guard = true\nno-road-bounds = true\ntime-limit = 30\n"
        "replan-period = 0.05\nno-point-mass = true\nno-passing-line = true\n"
        "no-driven-axle-cap = true\nswerve-zones-from-path = true\n"
    )
    ours, bare = cell_tasks(load_sweep(_write(tmp_path, "sweep.toml", text)))
    assert (ours.key.setup, bare.key.setup) == ("ours", "bare")
    assert ours.setup == Setup() and ours.time_limit is None
    expected = Setup(
        controller="paper",
        stitching=False,
        safety_guard=False,
        horizon=HorizonConfig(road_bounds=False, passing_line=False, swerve_moves=False),
        replan_period=0.05,
        point_mass=False,
        driven_axle_cap=False,
    )
    assert bare.setup == expected and bare.time_limit == 30.0
    twice = text.replace('"bare"', '"ours"')
    with pytest.raises(SweepError, match="each needs its own name"):
        load_sweep(_write(tmp_path, "twice.toml", twice))


def test_the_longest_cells_are_sent_first(tmp_path):
    """The cells leave in order of path length, longest first (so the workers end together),
    whatever the sweep file's order: one worker thread runs them in the order they arrive."""
    from distributed import Client, LocalCluster

    _write(tmp_path, "straight.toml", STRAIGHT)  # 60 m
    _write(tmp_path, "bend.toml", BEND)  # 60 m + 31.4 m
    text = 'scenarios = ["straight.toml", "bend.toml"]\nplanners = ["qss-tracker", "nlp"]\n'
    tasks = cell_tasks(load_sweep(_write(tmp_path, "sweep.toml", text)))
    assert [round(t.path_length_m, 1) for t in tasks] == [60.0, 60.0, 91.4, 91.4]

    def runner(task):
        return {**vars(task.key), "status": "ok"}

    with (
        LocalCluster(n_workers=1, threads_per_worker=1, processes=False) as cluster,
        Client(cluster) as client,
    ):
        run_sweep(tasks, tmp_path / "out", client, progress=False, cell_runner=runner)
    order = [row["scenario"] for row in read_rows(tmp_path / "out" / RESULTS)]
    assert order == ["bend.toml", "bend.toml", "straight.toml", "straight.toml"]


def test_a_commonroad_file_is_a_sweep_scenario(cluster, tmp_path):
    """A CommonRoad file in a sweep runs on a worker from the text the task carries: the row
    is the run of the same file here (at the sweep's mu; CommonRoad has no friction)."""
    pytest.importorskip("commonroad", reason="needs the commonroad extra's packages")
    from distributed import Client

    from experiments.commonroad_scenario import export_commonroad

    export_commonroad(load_scenario(_write(tmp_path, "bend.toml", BEND)), tmp_path / "bend.xml")
    text = 'scenarios = ["bend.xml"]\nmu = [0.8]\nplanners = ["qss-tracker"]\n'
    tasks = cell_tasks(load_sweep(_write(tmp_path, "sweep.toml", text)))
    assert [t.scenario_format for t in tasks] == ["commonroad"]
    with Client(cluster) as client:
        run_sweep(tasks, tmp_path / "out", client, progress=False)
    (row,) = read_rows(tmp_path / "out" / RESULTS)
    assert row["status"] == "ok", row["message"]
    scenario = replace(load_scenario(tmp_path / "bend.xml"), mu=0.8)
    _, summary = run_planner(scenario, "qss-tracker")
    expected = {k: v for k, v in summary.to_dict().items() if k not in TIMING | {"scenario"}}
    assert {k: row[k] for k in expected} == expected


def test_the_reactive_planner_runs_in_a_sweep_cell(tmp_path):
    """A planner built from the scenario (the reactive planner) is a sweep cell like any other:
    its row is the run of the same cell here."""
    pytest.importorskip("commonroad_rp", reason="needs the commonroad extra's packages")
    _write(tmp_path, "straight.toml", STRAIGHT)
    text = 'scenarios = ["straight.toml"]\nplanners = ["reactive"]\n[setup]\ntime-limit = 3.0\n'
    (task,) = cell_tasks(load_sweep(_write(tmp_path, "sweep.toml", text)))
    row = run_cell(task)
    assert row["status"] == "ok", row["message"]
    _, summary = run_planner(load_scenario(tmp_path / "straight.toml"), "reactive", time_limit=3.0)
    expected = {k: v for k, v in summary.to_dict().items() if k not in TIMING | {"scenario"}}
    assert {k: row[k] for k in expected} == expected
