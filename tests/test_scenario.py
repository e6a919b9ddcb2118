"""Scenario files: built-ins load, every kind of bad file gets its own clear message."""

import numpy as np
import pytest

from experiments.scenario import ScenarioError, load_scenario

GOOD = """
name = "demo"
mu = 0.8
start_speed = 12.0
[[segment]]
kind = "straight"
length = 60.0
[[segment]]
kind = "arc"
radius = 20.0
angle_deg = 90.0
"""


def _write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_builtin_scenarios_load():
    lap = load_scenario("paper-lap")
    assert lap.name == "paper-lap" and lap.mu == 1.0 and not lap.obstacles
    assert lap.path.length == pytest.approx(556.43, abs=0.01)
    obstacles = load_scenario("paper-obstacles")
    assert len(obstacles.obstacles) >= 5
    # Some obstacles sit in the two half circles (s in 60-122.8 m and 473.9-505.3 m).
    s = [float(obstacles.path.project([o.x, o.y])[0]) for o in obstacles.obstacles]
    assert any(60 < v < 122.8 for v in s) and any(473.9 < v < 505.3 for v in s)
    esses = load_scenario("esses")
    # 50 + 2 x (30 pi / 2) + 80 + 15 pi + 60 m
    assert esses.path.length == pytest.approx(190 + 45 * np.pi, abs=0.05)
    assert esses.path.max_abs_curvature(0.0, esses.path.length) == pytest.approx(1 / 15, rel=1e-3)


def test_user_file_loads(tmp_path):
    scenario = load_scenario(_write(tmp_path, GOOD))
    assert scenario.name == "demo" and scenario.mu == 0.8 and scenario.start_speed == 12.0
    assert scenario.path.length == pytest.approx(60 + 10 * np.pi)


def test_points_and_ground_frame_obstacles(tmp_path):
    xs = np.linspace(0, 100, 201)
    points = ", ".join(f"[{x:.2f}, {0.001 * x * x:.4f}]" for x in xs)
    text = f"points = [{points}]\n[[obstacle]]\nx = 50.0\ny = 4.0\nradius = 1.0\n"
    scenario = load_scenario(_write(tmp_path, text, "curve.toml"))
    assert scenario.name == "curve"
    assert scenario.obstacles[0].x == 50.0


def test_obstacle_along_the_path(tmp_path):
    text = GOOD + "[[obstacle]]\ns = 30.0\noffset = 1.5\nradius = 0.5\n"
    o = load_scenario(_write(tmp_path, text)).obstacles[0]
    assert (o.x, o.y, o.radius) == pytest.approx((30.0, 1.5, 0.5))


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('[[segment]]\nkind = "arc"\nangle_deg = 90.0\n', "segment 1: missing field 'radius'"),
        (
            '[[segment]]\nkind = "arc"\nradius = -5.0\nangle_deg = 90.0\n',
            "segment 1: radius must be > 0, got -5.0",
        ),
        (
            '[[segment]]\nkind = "straight"\nlength = 50.0\n[[segment]]\nkind = "arc"\nradius = 5.0\nangle_deg = 0\n',
            "segment 2: angle_deg must be non-zero",
        ),
        (
            '[[segment]]\nkind = "spiral"\nlength = 50.0\n',
            "segment 1: unknown segment kind 'spiral'",
        ),
        (
            '[[segment]]\nkind = "straight"\nlenght = 50.0\n',
            "segment 1: unknown field(s) ['lenght']",
        ),
        (
            '[[segment]]\nkind = "straight"\nlength = "long"\n',
            "field 'length' must be a finite number",
        ),
        ('[[segment]]\nkind = "bezier"\nangle_deg = 200.0\nlength = 30.0\n', "within (-180, 180)"),
        ('[[segment]]\nkind = "straight"\nlength = 12.0\n', "shorter than one planning horizon"),
        ('mu = -1.0\n[[segment]]\nkind = "straight"\nlength = 50.0\n', "mu must be > 0"),
        (
            'start_speed = -3\n[[segment]]\nkind = "straight"\nlength = 50.0\n',
            "start_speed must be >= 0",
        ),
        (
            'speed = 3\n[[segment]]\nkind = "straight"\nlength = 50.0\n',
            "unknown field(s) ['speed']",
        ),
        ("name = 'x'\n", "give exactly one of [[segment]] tables, points"),
        ("points = [[0, 0], [1, 0], [2, 0]]\n", "at least 4 points"),
        (
            '[[segment]]\nkind = "straight"\nlength = 50.0\n[[obstacle]]\ns = 1.0\nradius = 1.0\n',
            "obstacle 1 at (1.0, 0.0) covers the start point",
        ),
        (
            '[[segment]]\nkind = "straight"\nlength = 50.0\n[[obstacle]]\ns = 80.0\nradius = 1.0\n',
            "obstacle 1: s = 80.0 is outside the path",
        ),
        (
            '[[segment]]\nkind = "straight"\nlength = 50.0\n[[obstacle]]\ns = 20.0\n',
            "obstacle 1: missing field 'radius'",
        ),
        (
            '[[segment]]\nkind = "straight"\nlength = 50.0\n[[obstacle]]\ns = 20.0\nx = 3.0\nradius = 1.0\n',
            "either s and offset",
        ),
        ("[[segment]\n", "not valid TOML"),
    ],
)
def test_bad_file_gets_a_message_naming_file_and_field(tmp_path, text, fragment):
    path = _write(tmp_path, text, "bad.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message
    assert fragment in message


def test_missing_file_lists_the_builtins(tmp_path):
    with pytest.raises(ScenarioError, match="paper-lap, paper-obstacles, esses"):
        load_scenario(tmp_path / "nope.toml")


def test_a_named_path_is_the_paper_path_and_errors_name_the_key():
    from experiments.scenario import parse_scenario
    from nearlimit.path import paper_path

    scenario = parse_scenario({"path": "paper"}, "named.toml")
    assert scenario.path.length == pytest.approx(paper_path().length, abs=1e-9)
    with pytest.raises(ScenarioError, match=r"named.toml: path = 'ring' is not a named path"):
        parse_scenario({"path": "ring"}, "named.toml")
    both = {"path": "paper", "segment": [{"kind": "straight", "length": 50.0}]}
    with pytest.raises(ScenarioError, match=r"exactly one of .* got segment, path"):
        parse_scenario(both, "named.toml")
