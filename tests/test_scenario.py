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
    with pytest.raises(ScenarioError, match=r"named.toml: path = \['paper'\] is not a named"):
        parse_scenario({"path": ["paper"]}, "named.toml")
    both = {"path": "paper", "segment": [{"kind": "straight", "length": 50.0}]}
    with pytest.raises(ScenarioError, match=r"exactly one of .* got segment, path"):
        parse_scenario(both, "named.toml")


STRAIGHT = '[[segment]]\nkind = "straight"\nlength = 100.0\n'


def test_half_width_defaults_to_5_m_and_is_read(tmp_path):
    assert load_scenario("paper-lap").half_width == 5.0
    assert load_scenario(_write(tmp_path, GOOD)).half_width == 5.0
    narrow = load_scenario(_write(tmp_path, "half_width = 2.5\n" + STRAIGHT))
    assert narrow.half_width == 2.5
    # A road exactly as wide as the car is still a road.
    from experiments.scenario import _CAR

    exact = load_scenario(_write(tmp_path, f"half_width = {_CAR.half_width!r}\n" + STRAIGHT))
    assert exact.half_width == _CAR.half_width


def test_an_obstacle_with_speed_moves_along_the_path_at_its_offset(tmp_path):
    from nearlimit.obstacles import PathMotion

    text = GOOD + "[[obstacle]]\ns = 30.0\noffset = -1.0\nradius = 0.8\nspeed = 6.0\n"
    scenario = load_scenario(_write(tmp_path, text))
    o = scenario.obstacles[0]
    assert o.moving and (o.x, o.y, o.radius) == pytest.approx((30.0, -1.0, 0.8))
    assert isinstance(o.along, PathMotion) and o.along.path is scenario.path
    assert (o.along.s, o.along.offset, o.along.speed) == (30.0, -1.0, 6.0)
    # 10 s later it is 60 m further along the path (into the R 20 m arc), still 1 m right of it.
    s, lateral = scenario.path.project(o.centre_at(10.0), s_hint=90.0)
    assert (float(s), float(lateral)) == pytest.approx((90.0, -1.0), abs=1e-3)


def test_speed_zero_is_a_static_obstacle_and_vx_vy_still_move(tmp_path):
    text = (
        STRAIGHT
        + "[[obstacle]]\ns = 40.0\nradius = 0.5\nspeed = 0.0\n"
        + "[[obstacle]]\ns = 60.0\noffset = 1.0\nradius = 0.5\nvx = -2.0\nvy = 0.5\n"
    )
    still, drifting = load_scenario(_write(tmp_path, text)).obstacles
    assert not still.moving and still.along is None
    assert drifting.moving and drifting.along is None
    assert drifting.centre_at(2.0) == pytest.approx([56.0, 2.0])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "half_width = 0.5\n" + STRAIGHT,
            "half_width = 0.5 m is smaller than the car's half width (0.805 m)",
        ),
        (
            "half_width = -5.0\n" + STRAIGHT,
            "half_width = -5.0 m is smaller than the car's half width (0.805 m)",
        ),
        (
            'half_width = "wide"\n' + STRAIGHT,
            "field 'half_width' must be a finite number, got 'wide'",
        ),
        ("half_width = nan\n" + STRAIGHT, "field 'half_width' must be a finite number, got nan"),
        (
            STRAIGHT + "[[obstacle]]\ns = 50.0\nradius = 1.0\nspeed = -2\n",
            "obstacle 1: speed must be >= 0, got -2.0",
        ),
        (
            STRAIGHT
            + "[[obstacle]]\ns = 50.0\nradius = 1.0\n[[obstacle]]\ns = 70.0\nradius = 1.0\nspeed = -0.5\n",
            "obstacle 2: speed must be >= 0, got -0.5",
        ),
        (
            STRAIGHT + '[[obstacle]]\ns = 50.0\nradius = 1.0\nspeed = "fast"\n',
            "obstacle 1: field 'speed' must be a finite number, got 'fast'",
        ),
        (
            STRAIGHT + "[[obstacle]]\nx = 50.0\ny = 0.0\nradius = 1.0\nspeed = 3.0\n",
            "obstacle 1: speed (along the path) needs the along-path form s and offset, not x and y",
        ),
        (
            STRAIGHT + "[[obstacle]]\ns = 50.0\nradius = 1.0\nspeed = 3.0\nvx = 1.0\n",
            "obstacle 1: give either speed (along the path) or vx and vy (ground frame), not both",
        ),
        (
            STRAIGHT + "[[obstacle]]\ns = 50.0\nradius = 1.0\nspeed = 3.0\nvy = 0.0\n",
            "obstacle 1: give either speed (along the path) or vx and vy (ground frame), not both",
        ),
        (
            STRAIGHT + "[[obstacle]]\ns = 50.0\nradius = 1.0\nspeeed = 3.0\n",
            "obstacle 1: unknown field(s) ['speeed']; allowed: ['offset', 'radius', 's', 'speed', 'vx', 'vy', 'x', 'y']",
        ),
        (
            "halfwidth = 4.0\n" + STRAIGHT,
            "unknown field(s) ['halfwidth']; allowed: ...",
        ),
        (
            STRAIGHT + "[[obstacle]]\ns = 1.0\nradius = 1.0\nspeed = 10.0\n",
            "obstacle 1 at (1.0, 0.0) covers the start point (overlaps the car by ...",
        ),
        (
            STRAIGHT + "[[obstacle]]\nx = 1.0\ny = 0.5\nradius = 1.0\nvx = 20.0\n",
            "obstacle 1 at (1.0, 0.5) covers the start point (overlaps the car by ...",
        ),
    ],
)
def test_bad_new_keys_get_a_message_naming_file_field_and_value(tmp_path, text, message):
    path = _write(tmp_path, text, "bad.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    if message.endswith("..."):  # the rest of the message is a measured number
        assert str(info.value).startswith(f"{path}: {message[:-3]}")
    else:
        assert str(info.value) == f"{path}: {message}"


def test_an_obstacle_may_close_the_whole_road(tmp_path):
    text = "half_width = 2.0\n" + STRAIGHT + "[[obstacle]]\ns = 60.0\nradius = 3.0\n"
    scenario = load_scenario(_write(tmp_path, text))
    assert scenario.half_width == 2.0 and scenario.obstacles[0].radius == 3.0
