"""Scenario files (TOML, docs/design.md "Scenario file") and the built-in scenarios; a
CommonRoad XML file goes to :mod:`experiments.commonroad_scenario` (the ``commonroad`` extra).

A scenario is a reference path (segments or points), road friction, the start speed, an
optional duration limit, the road's half-width and circular obstacles. Every error names the
file, the field and what is wrong (:class:`ScenarioError`).

Top-level keys: ``name``, ``description``, ``mu`` (default 1.0), ``start_speed`` (m/s,
default 10.0), ``duration`` (s), ``half_width`` (m, default 5.0: the drivable half-width
either side of the reference; a finite number, not smaller than the car's half width), and
exactly one of ``[[segment]]`` tables, ``points = [[x, y], ...]`` or ``path = "NAME"``.

``[[obstacle]]`` tables: ``radius`` (m, > 0) and the centre at t = 0, either along the path
(``s``, m, within the path; ``offset``, m, positive left, default 0) or in the ground frame
(``x``, ``y``, m). An obstacle may move:

- ``vx``, ``vy`` (m/s, default 0): a constant ground-frame velocity;
- ``speed`` (m/s, >= 0): a constant speed along the path at its ``offset`` (a slower car
  ahead; past the path's end it goes on straight). Only with ``s``/``offset``, never with
  ``vx``/``vy``; ``speed = 0`` is a static obstacle.

No obstacle may cover the start point at t = 0. An obstacle may close the whole road: that is
valid input (the car has to stop before it).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from closed_loop.car import car_geometry
from nearlimit.obstacles import CircleObstacle, PathMotion, footprint_clearance
from nearlimit.path import (
    Arc,
    BezierTurn,
    PathError,
    ReferencePath,
    Segment,
    Straight,
    paper_path,
)
from sim.vehicle import VehicleParams

BUILTIN = ("paper-lap", "paper-obstacles", "esses")
MIN_PATH_LENGTH = 30.0  # m, a path shorter than this cannot hold one planning horizon
PLANNING_HORIZON = 3.0  # s, T: a path must be at least start_speed * T long
DEFAULT_HALF_WIDTH = 5.0  # m, drivable half-width either side of the reference
_CAR = car_geometry(VehicleParams())  # the car a scenario's start must leave room for

_TOP_KEYS = {
    "name",
    "mu",
    "start_speed",
    "duration",
    "segment",
    "points",
    "path",
    "obstacle",
    "description",
    "half_width",
}
_SEGMENT_KEYS = {
    "straight": {"length"},
    "arc": {"radius", "angle_deg"},
    "bezier": {"angle_deg", "length"},
}
_OBSTACLE_KEYS = {"s", "offset", "x", "y", "radius", "vx", "vy", "speed"}


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario."""

    name: str
    mu: float  # road friction
    start_speed: float  # m/s along the path at s = 0
    path: ReferencePath
    obstacles: tuple[CircleObstacle, ...]
    duration: float | None  # s, time limit of a run (None: the runner's default)
    source: str  # file it was read from, or "built-in"
    half_width: float = DEFAULT_HALF_WIDTH  # m, drivable half-width either side of the path


def _number(
    table: dict, key: str, where: str, positive: bool = False, required: bool = True
) -> float | None:
    if key not in table:
        if required:
            raise ScenarioError(f"{where}: missing field '{key}'")
        return None
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{where}: field '{key}' must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise ScenarioError(f"{where}: {key} must be > 0, got {value}")
    return float(value)


def _unknown(table: dict, allowed: set[str], where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        raise ScenarioError(f"{where}: unknown field(s) {extra}; allowed: {sorted(allowed)}")


def _segment(table: Any, index: int, source: str) -> Segment:
    where = f"{source}: segment {index}"
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: must be a table, got {table!r}")
    kind = table.get("kind")
    if kind is None:
        raise ScenarioError(f"{where}: missing field 'kind' (straight, arc or bezier)")
    if kind not in _SEGMENT_KEYS:
        raise ScenarioError(f"{where}: unknown segment kind {kind!r}; use straight, arc or bezier")
    _unknown(table, _SEGMENT_KEYS[kind] | {"kind"}, where)
    if kind == "straight":
        return Straight(_number(table, "length", where, positive=True))
    angle = _number(table, "angle_deg", where)
    if angle == 0:
        raise ScenarioError(f"{where}: angle_deg must be non-zero, got 0")
    if kind == "arc":
        return Arc(_number(table, "radius", where, positive=True), math.radians(angle))
    if not abs(angle) < 180:
        raise ScenarioError(
            f"{where}: a bezier turn's angle_deg must be within (-180, 180), got {angle}"
        )
    return BezierTurn(math.radians(angle), _number(table, "length", where, positive=True))


NAMED_PATHS = {"paper": paper_path}  # path = "NAME": a path defined once in nearlimit.path


def _path(data: dict, source: str) -> ReferencePath:
    given = [key for key in ("segment", "points", "path") if key in data]
    if len(given) != 1:
        raise ScenarioError(
            f"{source}: give exactly one of [[segment]] tables, points = [[x, y], ...] or "
            f'path = "NAME" ({", ".join(NAMED_PATHS)}); got {", ".join(given) or "none"}'
        )
    if "path" in data:
        name = data["path"]
        if not isinstance(name, str) or name not in NAMED_PATHS:
            raise ScenarioError(
                f"{source}: path = {name!r} is not a named path; use one of {', '.join(NAMED_PATHS)}"
            )
        return NAMED_PATHS[name]()
    has_segments = "segment" in data
    try:
        if has_segments:
            segments = data["segment"]
            if not isinstance(segments, list) or not segments:
                raise ScenarioError(f"{source}: [[segment]] must be a non-empty array of tables")
            return ReferencePath.from_segments(
                [_segment(t, i, source) for i, t in enumerate(segments, start=1)]
            )
        points = data["points"]
        if not isinstance(points, list) or not all(
            isinstance(p, list) and len(p) == 2 for p in points
        ):
            raise ScenarioError(f"{source}: points must be a list of [x, y] pairs")
        if not all(
            isinstance(c, int | float) and not isinstance(c, bool) for p in points for c in p
        ):
            raise ScenarioError(f"{source}: points must hold numbers only")
        return ReferencePath.from_points(points)
    except PathError as err:
        raise ScenarioError(f"{source}: {err}") from None


def _obstacle(table: Any, index: int, source: str, path: ReferencePath) -> CircleObstacle:
    where = f"{source}: obstacle {index}"
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: must be a table, got {table!r}")
    _unknown(table, _OBSTACLE_KEYS, where)
    radius = _number(table, "radius", where, positive=True)
    vx = _number(table, "vx", where, required=False) or 0.0
    vy = _number(table, "vy", where, required=False) or 0.0
    speed = _number(table, "speed", where, required=False)
    along_path = "s" in table or "offset" in table
    in_ground = "x" in table or "y" in table
    if along_path == in_ground:
        raise ScenarioError(
            f"{where}: give either s and offset (along the path) or x and y (ground frame)"
        )
    if speed is not None:
        if speed < 0:
            raise ScenarioError(f"{where}: speed must be >= 0, got {speed}")
        if "vx" in table or "vy" in table:
            raise ScenarioError(
                f"{where}: give either speed (along the path) or vx and vy (ground frame), not both"
            )
        if in_ground:
            raise ScenarioError(
                f"{where}: speed (along the path) needs the along-path form s and offset, not x and y"
            )
    if along_path:
        s = _number(table, "s", where)
        offset = _number(table, "offset", where, required=False) or 0.0
        if not 0.0 <= s <= path.length:
            raise ScenarioError(f"{where}: s = {s} is outside the path [0, {path.length:.1f}] m")
        x, y = path.offset_point(s, offset)
        if speed:  # speed = 0: a static obstacle
            return CircleObstacle(
                float(x), float(y), radius, along=PathMotion(path, s, offset, speed)
            )
    else:
        x, y = _number(table, "x", where), _number(table, "y", where)
    return CircleObstacle(float(x), float(y), radius, vx, vy)


def parse_scenario(
    data: dict, source: str = "<scenario>", default_name: str = "scenario"
) -> Scenario:
    """Validate the content of a scenario file (a parsed TOML document)."""
    _unknown(data, _TOP_KEYS, source)
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{source}: name must be a non-empty string, got {name!r}")
    mu = _number(data, "mu", source, positive=True, required=False) or 1.0
    if mu > 2.0:
        raise ScenarioError(f"{source}: mu = {mu} is not a road friction (expected 0 < mu <= 2)")
    start_speed = _number(data, "start_speed", source, required=False)
    start_speed = 10.0 if start_speed is None else start_speed
    if start_speed < 0:
        raise ScenarioError(f"{source}: start_speed must be >= 0, got {start_speed}")
    duration = _number(data, "duration", source, positive=True, required=False)
    half_width = _number(data, "half_width", source, required=False)
    half_width = DEFAULT_HALF_WIDTH if half_width is None else half_width
    path = _path(data, source)
    raw = data.get("obstacle", [])
    if not isinstance(raw, list):
        raise ScenarioError(f"{source}: [[obstacle]] must be an array of tables")
    obstacles = tuple(_obstacle(t, i, source, path) for i, t in enumerate(raw, start=1))
    return validated_scenario(
        Scenario(name, mu, start_speed, path, obstacles, duration, source, half_width)
    )


def validated_scenario(scenario: Scenario) -> Scenario:
    """``scenario`` itself once the checks every scenario file gets have passed (the road at
    least as wide as the car, a path at least one planning horizon long, no obstacle on the
    car at the start), else ScenarioError naming its source."""
    source, half_width, path = scenario.source, scenario.half_width, scenario.path
    if half_width < _CAR.half_width:
        raise ScenarioError(
            f"{source}: half_width = {half_width} m is smaller than the car's half width ({_CAR.half_width} m)"
        )
    needed = max(MIN_PATH_LENGTH, scenario.start_speed * PLANNING_HORIZON)
    if path.length < needed:
        raise ScenarioError(
            f"{source}: the path is {path.length:.1f} m long, shorter than one planning horizon ({needed:.1f} m at {scenario.start_speed} m/s)"
        )
    start_xy, start_heading = path.position(0.0), float(path.heading_at(0.0))
    for i, o in enumerate(scenario.obstacles, start=1):
        gap = footprint_clearance(
            start_xy, start_heading, _CAR.half_length, _CAR.half_width, (o.x, o.y), o.radius
        )
        if gap <= 0:
            raise ScenarioError(
                f"{source}: obstacle {i} at ({o.x:.1f}, {o.y:.1f}) covers the start point (overlaps the car by {-gap:.2f} m)"
            )
    return scenario


def commonroad_support(source: str):
    """The module :mod:`experiments.commonroad_scenario`, or ScenarioError naming what to
    install when the ``commonroad`` extra is not there."""
    try:
        from experiments import commonroad_scenario
    except ModuleNotFoundError as err:
        if not (err.name or "").startswith("commonroad"):
            raise
        raise ScenarioError(
            f"{source}: CommonRoad files need the packages of the commonroad extra "
            "(pyproject.toml), installed after nearlimit in a pip call of their own: README "
            f'"CommonRoad" (missing module {err.name!r})'
        ) from None
    return commonroad_scenario


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name (``paper-lap``, ``paper-obstacles``, ``esses``), a TOML
    file, or a CommonRoad XML file (``.xml``: :func:`experiments.commonroad_scenario.load_commonroad`,
    with its default friction; the command line's ``--mu`` replaces it)."""
    if str(name_or_path) in BUILTIN:
        resource = resources.files("experiments") / "scenarios" / f"{name_or_path}.toml"
        text, source = resource.read_text(encoding="utf-8"), f"built-in scenario {name_or_path}"
        default_name = str(name_or_path)
    else:
        path = Path(name_or_path)
        if not path.exists():
            raise ScenarioError(
                f"{path}: no such scenario file (built-in scenarios: {', '.join(BUILTIN)})"
            )
        if path.suffix.lower() == ".xml":
            return commonroad_support(str(path)).load_commonroad(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as err:
            raise ScenarioError(f"{path}: cannot read: {err.strerror}") from None
        source, default_name = str(path), path.stem
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not valid TOML: {err}") from None
    return parse_scenario(data, source=source, default_name=default_name)
