"""Random scenarios: every seed gives a valid file, the passing gap holds at every time (checked
from the parsed scenario, not from the generator's bookkeeping), the same seed gives the same
text, and the hand-written TOML reads back exactly."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import experiments.random_scenario as rs
from experiments.cli import main
from experiments.random_scenario import (
    RandomScenarioError,
    random_scenario,
    scenario_toml,
    write_scenario_toml,
)
from experiments.scenario import _CAR, load_scenario, parse_scenario

SEEDS = range(1, 51)
GAP = 2.8  # m, the passing gap every scenario must leave
TIMES = np.arange(0.0, 60.0 + 1e-9, 1.0)  # s
TOLERANCE = 1e-3  # m, projection error (the path is sampled every 5 cm)


@pytest.fixture(scope="module")
def scenarios(tmp_path_factory):
    """Every seed with and without --moving: (dict, file path, parsed scenario)."""
    folder = tmp_path_factory.mktemp("random")
    out = {}
    for seed in SEEDS:
        for moving in (False, True):
            data = random_scenario(seed, moving=moving)
            file = write_scenario_toml(data, folder / f"{data['name']}.toml")
            out[seed, moving] = (data, file, load_scenario(file))
    return out


def _free_widths(lateral: np.ndarray, radius: np.ndarray, half_width: float) -> np.ndarray:
    """Largest free width across [-half_width, half_width] left by circles covering the
    lateral intervals [lateral - radius, lateral + radius], m."""
    lo = np.clip(lateral - radius, -half_width, half_width)
    hi = np.clip(lateral + radius, -half_width, half_width)
    order = np.argsort(lo)
    edge, best = -half_width, 0.0
    for a, b in zip(lo[order], hi[order], strict=True):
        best = max(best, a - edge)
        edge = max(edge, b)
    return max(best, half_width - edge)


def test_every_seed_gives_a_scenario_the_loader_accepts(scenarios):
    movers = {"speed": 0, "drift": 0}
    for (seed, moving), (data, file, scenario) in scenarios.items():
        where = f"seed {seed}, moving {moving}"
        assert scenario.name == data["name"] and scenario.source == str(file), where
        assert scenario.mu == 1.0 and scenario.half_width == 5.0, where
        assert 8.0 <= scenario.start_speed <= 15.0, where
        segments = data["segment"]
        assert 4 <= len(segments) <= 7 and segments[0]["kind"] == "straight", where
        for table in segments:
            if table["kind"] == "straight":
                assert 20.0 <= table["length"] <= 120.0, where
            elif table["kind"] == "arc":
                assert 15.0 <= table["radius"] <= 90.0, where
                assert 30.0 <= abs(table["angle_deg"]) <= 180.0, where
            else:
                assert 30.0 <= abs(table["angle_deg"]) <= 135.0, where
                assert 20.0 <= table["length"] <= 60.0, where
        obstacles = data["obstacle"]
        assert 5 <= len(obstacles) == len(scenario.obstacles) <= 11, where
        s = np.array([o["s"] for o in obstacles])
        assert np.all(np.diff(s) >= 25.0 - 1e-9), where
        assert s[0] >= 30.0 and s[-1] <= scenario.path.length - 20.0, where
        for o in obstacles:
            assert 0.4 <= o["radius"] <= 1.2 and abs(o["offset"]) <= 1.0, where
        moved = sum(o.moving for o in scenario.obstacles)
        if moving:
            assert 1 <= moved <= max(1, round(len(obstacles) / 3)), where
            movers["speed"] += sum("speed" in o for o in obstacles)
            movers["drift"] += sum("vx" in o for o in obstacles)
            assert all(3.0 <= o["speed"] <= 10.0 for o in obstacles if "speed" in o), where
        else:
            assert moved == 0, where
    # Both kinds of motion occur, about a third of the obstacles move.
    assert movers["speed"] >= 40 and movers["drift"] >= 15, movers
    total = sum(len(d["obstacle"]) for (_, moving), (d, _, _) in scenarios.items() if moving)
    assert 0.25 <= (movers["speed"] + movers["drift"]) / total <= 0.4


def test_the_path_never_comes_back_within_15_m_of_itself(scenarios):
    for (seed, moving), (_, _, scenario) in scenarios.items():
        if moving:
            continue
        path = scenario.path
        s = np.arange(0.0, path.length, 1.0)
        xy = path.position(s)
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        far = np.abs(s[:, None] - s[None, :]) > 50.0
        assert d[far].min(initial=np.inf) >= 15.0 - 1.0, f"seed {seed}"  # 1 m: sampling


def test_the_passing_gap_holds_for_every_obstacle_at_every_time(scenarios):
    """Each obstacle's centre at t = 0, 1, ..., 60 s, projected on the path: the road leaves
    >= 2.8 m free beside it, beside it and every obstacle next to it (within a car's length
    along the path), and moving ones stay within the +-1 m band they started in."""
    reach = 2 * _CAR.half_length  # m, obstacles this close along the path are passed together
    for (seed, moving), (_, _, scenario) in scenarios.items():
        path, half_width = scenario.path, scenario.half_width
        radius = np.array([o.radius for o in scenario.obstacles])
        times = TIMES if any(o.moving for o in scenario.obstacles) else TIMES[:1]
        centres = np.stack([o.centre_at(times) for o in scenario.obstacles], axis=1)  # (t, o, 2)
        for k, t in enumerate(times):
            # The closest point of the whole path (no hint): an obstacle that runs past the
            # path's end and across another part of the road is checked against that part.
            s, lateral = path.project(centres[k])
            foot = path.position(s)
            on_road = np.hypot(*(centres[k] - foot).T) < half_width + radius
            where = f"seed {seed}, moving {moving}, t = {t} s"
            # One side of each circle alone (the wording).
            left = half_width - np.clip(lateral + radius, -half_width, half_width)
            right = np.clip(lateral - radius, -half_width, half_width) + half_width
            assert np.all(np.maximum(left, right)[on_road] >= GAP - TOLERANCE), where
            # Every group of obstacles the car passes at once.
            for i in np.flatnonzero(on_road):
                near = on_road & (np.abs(s - s[i]) < radius + radius[i] + reach)
                free = _free_widths(lateral[near], radius[near], half_width)
                assert free >= GAP - TOLERANCE, f"{where}: obstacles {np.flatnonzero(near) + 1}"
            # The band: a moving obstacle still on its part of the path stays within 1 m of it.
            assert np.all(np.abs(lateral[on_road]) <= 1.0 + TOLERANCE), where


def test_the_same_seed_gives_the_same_text_and_moving_only_adds_motion():
    for seed in (1, 17, 42):
        for moving in (False, True):
            assert scenario_toml(random_scenario(seed, moving)) == scenario_toml(
                random_scenario(seed, moving)
            )
        still, moving = random_scenario(seed), random_scenario(seed, moving=True)
        assert still["segment"] == moving["segment"]
        assert [(o["s"], o["offset"], o["radius"]) for o in still["obstacle"]] == [
            (o["s"], o["offset"], o["radius"]) for o in moving["obstacle"]
        ]
    assert scenario_toml(random_scenario(1)) != scenario_toml(random_scenario(2))


def _same_scenario(a, b) -> None:
    assert (a.name, a.mu, a.start_speed, a.half_width, a.duration) == (
        b.name,
        b.mu,
        b.start_speed,
        b.half_width,
        b.duration,
    )
    assert np.array_equal(a.path.s, b.path.s) and np.array_equal(a.path.xy, b.path.xy)
    assert len(a.obstacles) == len(b.obstacles)
    for p, q in zip(a.obstacles, b.obstacles, strict=True):
        assert (p.x, p.y, p.radius, p.vx, p.vy) == (q.x, q.y, q.radius, q.vx, q.vy)
        assert (p.along is None) == (q.along is None)
        if p.along is not None:
            assert (p.along.s, p.along.offset, p.along.speed) == (
                q.along.s,
                q.along.offset,
                q.along.speed,
            )


@pytest.mark.parametrize("seed", [3, 28])
def test_the_toml_text_reads_back_as_the_same_scenario(seed):
    data = random_scenario(seed, moving=True)
    text = scenario_toml(data, header="a header\nof two lines")
    assert text.startswith("# a header\n# of two lines\n")
    assert tomllib.loads(text) == data
    _same_scenario(parse_scenario(tomllib.loads(text)), parse_scenario(data))


_scalars = (
    st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text()
)
_values = _scalars | st.lists(_scalars | st.lists(_scalars, max_size=3), max_size=4)


@given(
    top=st.dictionaries(st.text(min_size=1), _values, max_size=5),
    tables=st.lists(st.dictionaries(st.text(min_size=1), _values, max_size=4), max_size=3),
)
def test_any_document_of_scalars_arrays_and_table_arrays_round_trips(top, tables):
    data = dict(top)
    data.pop("table", None)
    if tables:
        data["table"] = tables
    assert tomllib.loads(scenario_toml(data)) == data


@pytest.mark.parametrize(
    ("data", "error", "message"),
    [
        ({"mu": math.inf}, ValueError, "mu: a scenario holds finite numbers only, got inf"),
        ({"obstacle": [{"s": math.nan}]}, ValueError, "obstacle 1: s: a scenario holds finite"),
        ({"name": {"a": 1}}, TypeError, "name: nested tables are not part of a scenario file"),
        ({"when": object()}, TypeError, "when: cannot write object"),
    ],
)
def test_the_writer_refuses_what_toml_or_a_scenario_cannot_hold(data, error, message):
    with pytest.raises(error, match=message.replace("(", r"\(")):
        scenario_toml(data)


def test_a_bad_seed_and_an_exhausted_redraw_get_clear_errors(monkeypatch):
    with pytest.raises(ValueError, match=r"seed must be an integer >= 0, got -1"):
        random_scenario(-1)
    monkeypatch.setattr(rs, "MIN_SEPARATION", 1e4)  # every path comes back within 10 km
    monkeypatch.setattr(rs, "MAX_DRAWS", 4)
    with pytest.raises(RandomScenarioError, match=r"seed 3\): no path .* in 4 draws stays"):
        random_scenario(3)


def test_the_command_line_writes_the_file_and_says_what_it_wrote(tmp_path, capsys):
    out = tmp_path / "deep" / "r.toml"
    assert main(["scenario", "random", "--seed", "12", "--moving", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    scenario = load_scenario(out)
    moving = sum(o.moving for o in scenario.obstacles)
    assert f"wrote {out}: random-12-moving, path {scenario.path.length:.1f} m" in printed
    assert f"{len(scenario.obstacles)} obstacles ({moving} moving)" in printed and moving > 0
    assert tomllib.loads(out.read_text()) == random_scenario(12, moving=True)
    assert out.read_text().startswith(
        "# Written by `nearlimit scenario random --seed 12 --moving`."
    )
    with pytest.raises(SystemExit) as info:
        main(["scenario", "random", "--seed", "-4", "--out", str(out)])
    assert info.value.code == 2
    assert "argument --seed: must be an integer >= 0, got -4" in capsys.readouterr().err
