"""Random scenarios: a random path with obstacles along it that always leave a passing gap.

``random_scenario(seed, moving)`` returns a scenario file's content (the dict that
:func:`experiments.scenario.parse_scenario` reads), the same for the same seed (numpy
``default_rng(seed)``); ``scenario_toml`` / ``write_scenario_toml`` write it as TOML (by hand:
the standard library only reads TOML). ``nearlimit scenario random --seed N [--moving]
--out FILE`` is the command line's way to it.

What is drawn:

- **Path**: 4-7 segments, chained from (0, 0) heading +X. The first is a straight of 30-120 m
  (room to brake from the start speed to any curve's speed, and no obstacle in the first
  30 m); the others are straights of 20-120 m, arcs of radius 15-90 m turning 30-180 deg, or
  Bezier turns of 30-135 deg with a chord of 20-60 m, either way, with equal odds. A path
  whose samples (every 2 m) come within ``MIN_SEPARATION`` (15 m) of a part of itself more
  than ``NEIGHBOUR_ARC`` (50 m) away along it, or too short for 5 obstacles, is drawn again
  from the same generator, at most ``MAX_DRAWS`` times (then :class:`RandomScenarioError`).
- ``mu = 1.0`` (sweeps set their own), ``start_speed`` 8-15 m/s, ``half_width = 5.0`` m.
- **Obstacles**: 5-11 (fewer if the path cannot hold them: never fewer than 5), radius
  0.4-1.2 m, offset within +-1 m of the path, at least ``SPACING`` (25 m) apart along the
  path, none in the first 30 m or the last 20 m.
- With ``moving``, about a third of them move (at least one); the static layout is the same
  as without. Each mover, with even odds, either moves along the path at its offset with
  ``speed`` 3-10 m/s (a slower car ahead; slow enough that where it runs past the path's end,
  going on straight, it stays ``MIN_SEPARATION`` from the rest of the path for
  ``GUARANTEE_TIME``, 60 s), or *drifts* at a small ground-frame velocity (``vx``, ``vy``):
  on a straight up to 2 m/s along its tangent, either way, without leaving the straight in
  60 s; elsewhere (or when no along-path speed of at least 3 m/s is safe) only across the
  path. Its lateral part moves the offset by at most 1 m over 60 s, inside the +-1 m band.

The passing-gap guarantee: every obstacle's centre stays within +-1 m of the path (for moving
ones at every time up to ``GUARANTEE_TIME``; along-path ones for ever), and radii are at most
1.2 m, so each circle stays inside the band +-2.2 m and the road leaves at least
``half_width - 2.2 = 2.8`` m free on both sides of the band, wherever the obstacles are and
however many stand side by side. ``tests/test_random_scenario.py`` checks it from the parsed
scenario.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from nearlimit.path import Arc, BezierTurn, ReferencePath, Segment, Straight

SEGMENTS = (4, 7)  # segments per path, inclusive
FIRST_STRAIGHT = (30.0, 120.0)  # m
STRAIGHT = (20.0, 120.0)  # m
ARC_RADIUS = (15.0, 90.0)  # m
ARC_ANGLE = (30.0, 180.0)  # deg, either way
BEZIER_ANGLE = (30.0, 135.0)  # deg, either way
BEZIER_CHORD = (20.0, 60.0)  # m
START_SPEED = (8.0, 15.0)  # m/s
HALF_WIDTH = 5.0  # m
OBSTACLES = (5, 11)  # obstacles per scenario, inclusive
RADIUS = (0.4, 1.2)  # m
MAX_OFFSET = 1.0  # m, |offset| of every obstacle centre, at every time
SPACING = 25.0  # m, between obstacles along the path at t = 0
CLEAR_START = 30.0  # m, no obstacle in the first CLEAR_START m
CLEAR_END = 20.0  # m, nor in the last CLEAR_END m
PATH_SPEED = (3.0, 10.0)  # m/s, obstacles moving along the path
DRIFT_SPEED = (0.5, 2.0)  # m/s, drifting obstacles' speed along the straight's tangent
GUARANTEE_TIME = 60.0  # s, moving obstacles keep the gap at least this long
MIN_SEPARATION = 15.0  # m, least distance between non-neighbouring parts of the path
NEIGHBOUR_ARC = 50.0  # m, parts of the path closer than this along it are neighbours
SAMPLE_STEP = 2.0  # m, sample spacing of the self-approach check
MAX_DRAWS = 200  # paths drawn before giving up


class RandomScenarioError(RuntimeError):
    """No acceptable path in MAX_DRAWS draws (the message says which seed)."""


def _round(value: float, digits: int) -> float:
    return float(round(float(value), digits))


def _floor(value: float, digits: int) -> float:
    scale = 10**digits
    return float(math.floor(value * scale + 1e-9) / scale)


def _draw_segments(rng: np.random.Generator) -> list[dict]:
    tables = [{"kind": "straight", "length": _round(rng.uniform(*FIRST_STRAIGHT), 1)}]
    for _ in range(int(rng.integers(SEGMENTS[0], SEGMENTS[1] + 1)) - 1):
        kind = ("straight", "arc", "bezier")[int(rng.integers(3))]
        sign = 1.0 if rng.random() < 0.5 else -1.0
        if kind == "straight":
            tables.append({"kind": kind, "length": _round(rng.uniform(*STRAIGHT), 1)})
        elif kind == "arc":
            radius = _round(rng.uniform(*ARC_RADIUS), 1)
            angle = _round(sign * rng.uniform(*ARC_ANGLE), 1)
            tables.append({"kind": kind, "radius": radius, "angle_deg": angle})
        else:
            angle = _round(sign * rng.uniform(*BEZIER_ANGLE), 1)
            chord = _round(rng.uniform(*BEZIER_CHORD), 1)
            tables.append({"kind": kind, "angle_deg": angle, "length": chord})
    return tables


def _segment(table: dict) -> Segment:
    if table["kind"] == "straight":
        return Straight(table["length"])
    if table["kind"] == "arc":
        return Arc(table["radius"], math.radians(table["angle_deg"]))
    return BezierTurn(math.radians(table["angle_deg"]), table["length"])


def _bad_pairs(s: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Pairs (i, j) of samples closer than MIN_SEPARATION and more than NEIGHBOUR_ARC apart
    along the path, (n, 2)."""
    pairs = cKDTree(xy).query_pairs(MIN_SEPARATION, output_type="ndarray")
    if len(pairs) == 0:
        return pairs
    return pairs[np.abs(s[pairs[:, 0]] - s[pairs[:, 1]]) > NEIGHBOUR_ARC]


def _samples(path: ReferencePath) -> np.ndarray:
    return np.append(np.arange(0.0, path.length, SAMPLE_STEP), path.length)


def _clear_extension(path: ReferencePath) -> float:
    """How far (m) the path continued straight past its end stays MIN_SEPARATION from the
    rest of it (the same test as the path's own), up to the farthest any obstacle runs."""
    reach = PATH_SPEED[1] * GUARANTEE_TIME
    s = _samples(path)
    beyond = np.arange(SAMPLE_STEP, reach + SAMPLE_STEP, SAMPLE_STEP)
    heading = float(path.heading_at(path.length))
    ray = path.position(path.length) + beyond[:, None] * np.array(
        [math.cos(heading), math.sin(heading)]
    )
    all_s = np.concatenate([s, path.length + beyond])
    bad = _bad_pairs(all_s, np.concatenate([path.position(s), ray]))
    if len(bad) == 0:
        return reach
    first = float(np.min(np.max(all_s[bad], axis=1))) - path.length
    return max(first - SAMPLE_STEP, 0.0)


def _straights(tables: list[dict]) -> list[tuple[float, float]]:
    """(start, end) arc lengths of the path's straight segments, m."""
    spans, start = [], 0.0
    for table in tables:
        length = ReferencePath.from_segments([_segment(table)], spacing=1.0).length
        if table["kind"] == "straight":
            spans.append((start, start + length))
        start += length
    return spans


def _draw_path(rng: np.random.Generator, seed: int) -> tuple[list[dict], ReferencePath]:
    least = CLEAR_START + CLEAR_END + SPACING * (OBSTACLES[0] - 1)
    for _ in range(MAX_DRAWS):
        tables = _draw_segments(rng)
        path = ReferencePath.from_segments([_segment(t) for t in tables], spacing=0.25)
        if path.length < least:
            continue
        s = _samples(path)
        if len(_bad_pairs(s, path.position(s))) == 0:
            return tables, path
    raise RandomScenarioError(
        f"random scenario (seed {seed}): no path of {SEGMENTS[0]}-{SEGMENTS[1]} segments in "
        f"{MAX_DRAWS} draws stays {MIN_SEPARATION} m from itself and is {least:.0f} m long"
    )


def _drift_velocity(rng, path, span, s0: float, offset: float) -> tuple[float, float]:
    """A small ground-frame velocity that keeps an obstacle within the +-MAX_OFFSET band (and
    1 m of its start offset) for GUARANTEE_TIME: on a straight ``span`` (start, end) it also
    moves along the straight, either way, without leaving it; elsewhere (``span`` None) it
    only crosses slowly along the path's normal."""
    along = 0.0
    if span is not None:
        direction = 1.0 if rng.random() < 0.5 else -1.0
        room = {1.0: span[1] - s0, -1.0: s0 - span[0]}
        if room[direction] < min(room[-direction], DRIFT_SPEED[0] * GUARANTEE_TIME):
            direction = -direction
        top = min(DRIFT_SPEED[1], room[direction] / GUARANTEE_TIME)
        if top > DRIFT_SPEED[0]:
            # 0.99 and rounding down: vx, vy's rounding never carries it off the straight.
            along = direction * _floor(rng.uniform(DRIFT_SPEED[0], top) * 0.99, 3)
    band = MAX_OFFSET - 0.02  # margin for the rounding of vx, vy
    lo, hi = max(-band, offset - 1.0), min(band, offset + 1.0)
    target = rng.uniform(lo, hi)
    if along == 0.0 and abs(target - offset) < 0.2:  # it must visibly move: the far end
        target = lo if offset - lo > hi - offset else hi
    lateral = (target - offset) / GUARANTEE_TIME
    heading = float(path.heading_at(s0))
    c, s = math.cos(heading), math.sin(heading)
    return _round(along * c - lateral * s, 4), _round(along * s + lateral * c, 4)


def random_scenario(seed: int, moving: bool = False) -> dict:
    """A random scenario file's content for ``seed`` (see the module docstring)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"random scenario: seed must be an integer >= 0, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    tables, path = _draw_path(rng, seed)
    start_speed = _round(rng.uniform(*START_SPEED), 1)

    usable = path.length - CLEAR_START - CLEAR_END
    count = min(int(rng.integers(OBSTACLES[0], OBSTACLES[1] + 1)), int(usable // SPACING) + 1)
    slack = _floor(usable - SPACING * (count - 1), 1)
    gaps = np.sort(np.floor(rng.uniform(0.0, slack, count) * 10) / 10)
    obstacles = []
    for i, u in enumerate(gaps):
        obstacles.append(
            {
                "s": _round(CLEAR_START + float(u) + SPACING * i, 1),
                "offset": _round(rng.uniform(-MAX_OFFSET, MAX_OFFSET), 2),
                "radius": _round(rng.uniform(*RADIUS), 2),
            }
        )

    if moving:
        straights = _straights(tables)
        extension = _clear_extension(path)
        movers = max(1, round(count / 3))
        for index in sorted(int(i) for i in rng.choice(count, movers, replace=False)):
            o = obstacles[index]
            span = next(((a, b) for a, b in straights if a <= o["s"] <= b), None)
            drift = rng.random() < 0.5
            top = min(PATH_SPEED[1], (path.length + extension - o["s"]) / GUARANTEE_TIME)
            if top >= PATH_SPEED[0] and not (drift and span is not None):
                o["speed"] = _floor(rng.uniform(PATH_SPEED[0], top), 1)
            else:  # drifting; where there is no room to run along the path, only crossing
                o["vx"], o["vy"] = _drift_velocity(rng, path, span, o["s"], o["offset"])

    moved = sum(1 for o in obstacles if "speed" in o or "vx" in o)
    name = f"random-{seed}" + ("-moving" if moving else "")
    return {
        "name": name,
        "description": (
            f"random scenario, seed {seed}: {len(tables)} segments, {path.length:.0f} m, "
            f"{count} obstacles ({moved} moving)"
        ),
        "mu": 1.0,
        "start_speed": start_speed,
        "half_width": HALF_WIDTH,
        "segment": tables,
        "obstacle": obstacles,
    }


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f"}
_ESCAPES["\r"] = "\\r"


def _string(text: str) -> str:
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(key) -> str:
    if not isinstance(key, str):
        raise TypeError(f"TOML keys are strings, got {key!r}")
    return key if _BARE_KEY.fullmatch(key) else _string(key)


def _value(value, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            raise ValueError(f"{where}: a scenario holds finite numbers only, got {value}")
        return repr(float(value))
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v, where) for v in value) + "]"
    raise TypeError(f"{where}: cannot write {type(value).__name__} {value!r} as TOML")


def _is_table_array(value) -> bool:
    return (
        isinstance(value, list | tuple) and bool(value) and all(isinstance(v, dict) for v in value)
    )


def scenario_toml(data: dict, header: str | None = None) -> str:
    """``data`` (a scenario file's content) as TOML text: top-level values first, then each
    array of tables (``[[segment]]``, ``[[obstacle]]``). ``header`` becomes comment lines."""
    lines = [f"# {line}".rstrip() for line in (header.splitlines() if header else [])]
    arrays = []
    for key, value in data.items():
        if _is_table_array(value):
            arrays.append((key, value))
        elif isinstance(value, dict):
            raise TypeError(f"{key}: nested tables are not part of a scenario file")
        else:
            lines.append(f"{_key(key)} = {_value(value, key)}")
    for key, tables in arrays:
        for index, table in enumerate(tables, start=1):
            lines += ["", f"[[{_key(key)}]]"]
            for field, value in table.items():
                if isinstance(value, dict) or _is_table_array(value):
                    raise TypeError(f"{key} {index}: nested tables are not part of a scenario file")
                lines.append(f"{_key(field)} = {_value(value, f'{key} {index}: {field}')}")
    return "\n".join(lines) + "\n"


def write_scenario_toml(data: dict, path: str | Path, header: str | None = None) -> Path:
    """Write ``data`` as a TOML scenario file (parent directories created); returns the path."""
    path = Path(path)
    text = scenario_toml(data, header)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path
