"""A short run logged to Rerun, read back with Rerun's own reader."""

import json

import numpy as np
import pytest
import rerun.chunk as rrc

from experiments.cli import main

CURVE = """
name = "short-curve"
start_speed = 10.0
[[segment]]
kind = "straight"
length = 20.0
[[segment]]
kind = "arc"
radius = 20.0
angle_deg = 90.0
[[segment]]
kind = "straight"
length = 30.0
[[obstacle]]
s = 60.0
offset = 3.0
radius = 0.5
speed = 2.0
"""


def _run_recorded(scenario, out, recording) -> int:
    """``nearlimit run`` of the nlp planner with a Rerun recording; its exit code."""
    return main(
        ["run", str(scenario), "--planner", "nlp", "--out", str(out), "--rerun", str(recording)]
    )


@pytest.fixture(scope="module")
def logged_run(tmp_path_factory):
    directory = tmp_path_factory.mktemp("rerun")
    scenario = directory / "curve.toml"
    scenario.write_text(CURVE)
    recording = directory / "run.rrd"
    assert _run_recorded(scenario, directory / "out", recording) == 0
    reader = rrc.RrdReader(recording)
    chunks = reader.store().stream().to_chunks()
    trace = np.genfromtxt(directory / "out" / "trace.csv", delimiter=",", names=True)
    summary = json.loads((directory / "out" / "summary.json").read_text())
    return reader, chunks, trace, summary


def _rows(chunks, entity):
    return sum(c.num_rows for c in chunks if c.entity_path == entity)


def _scalars(chunks, entity):
    values = []
    for chunk in chunks:
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            column = batch.column(batch.schema.get_field_index("Scalars:scalars"))
            values.extend(column.flatten().to_pylist())
    return np.array(values)


def test_recording_holds_the_expected_entities(logged_run):
    _, chunks, _, _ = logged_run
    paths = {c.entity_path for c in chunks}
    expected = {"/world/reference", "/world/road_edges", "/world/obstacles", "/world/plan", "/world/reference_fit", "/world/car", "/world/trace", "/world/target",
                "/speed/vx", "/speed/v_max", "/speed/stage_target", "/errors/lateral", "/steering/angle", "/steering/rate", "/tires/kappa/fl", "/tires/alpha/rr",
                "/tires/fz/rl", "/solver/solve_time_ms", "/solver/iterations", "/solver/envelope_usage", "/solver/cost/speed"}  # fmt: skip
    assert expected <= paths


def test_one_plan_strip_per_replanning_and_one_row_per_step(logged_run):
    _, chunks, trace, summary = logged_run
    assert _rows(chunks, "/world/plan") == summary["plans"]
    assert _rows(chunks, "/solver/solve_time_ms") == summary["plans"]
    assert _rows(chunks, "/speed/vx") == len(trace)
    assert _rows(chunks, "/world/car") == len(trace)


def test_logged_values_equal_the_trace(logged_run):
    _, chunks, trace, summary = logged_run
    assert np.allclose(_scalars(chunks, "/speed/vx"), trace["vx"], rtol=1e-5, atol=1e-6)
    assert np.allclose(
        _scalars(chunks, "/errors/lateral"), trace["lateral_error"], rtol=1e-5, atol=1e-6
    )
    solve_ms = _scalars(chunks, "/solver/solve_time_ms")
    assert np.median(solve_ms) == pytest.approx(summary["solve_time_ms"]["median"], rel=1e-6)


def test_stage_targets_are_logged_for_every_solved_plan(logged_run):
    _, chunks, _, summary = logged_run
    assert _rows(chunks, "/speed/stage_target") == summary["plans"] - summary["plan_failures"]
    targets, v_max = _scalars(chunks, "/speed/stage_target"), _scalars(chunks, "/speed/v_max")
    assert np.all(np.isfinite(targets)) and np.all(targets > 0)
    # The obstacle is in every request of this short run, and the targets are per stage there
    # too (nearlimit.horizon.stage_speed_bounds): not the paper's single v_max throughout.
    assert not np.allclose(targets, v_max, rtol=1e-6)


def test_blueprint_is_in_the_file(logged_run):
    reader, _, _, _ = logged_run
    assert len(reader.blueprints()) >= 1
    assert len(reader.recordings()) == 1


def test_unwritable_file_does_not_stop_the_run(tmp_path, capsys):
    scenario = tmp_path / "curve.toml"
    scenario.write_text(CURVE)
    blocker = tmp_path / "not-a-directory"
    blocker.write_text("a file where a directory should be")
    assert _run_recorded(scenario, tmp_path / "out", blocker / "run.rrd") == 0
    assert "cannot write" in capsys.readouterr().err
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["finished"]


def test_moving_obstacles_and_rejected_plans_are_logged_at_every_replanning(logged_run):
    _, chunks, _, summary = logged_run
    assert _rows(chunks, "/world/obstacles") == summary["plans"]  # the obstacle moves
    assert _rows(chunks, "/solver/rejected") == summary["plans"]
    assert _scalars(chunks, "/solver/rejected").sum() == summary["plans_rejected"]
