"""Sweep files (TOML, docs/design.md "Sweep file"): the grid a sweep runs, validated.

A sweep file names scenarios, frictions, planners and closed-loop setups; every combination
is one **cell** (one closed loop). Top-level keys:

- ``scenarios`` (required): built-in names, scenario TOML files (relative to the sweep file's
  folder unless absolute), ``random:SEEDS`` (random scenarios with static obstacles) and
  ``random-moving:SEEDS`` (the same seeds with about a third of the obstacles moving);
  ``SEEDS`` is ``1-50``, ``3`` or ``1,4,9``.
- ``planners`` (required): names of :data:`experiments.planners.AVAILABLE`.
- ``mu`` (optional): road frictions in (0, 2]; absent, each scenario runs at its own.
- ``timeout`` (optional, s, default :data:`DEFAULT_TIMEOUT`): the wall time one cell may take;
  a cell past it becomes an error row.
- ``[setup]`` (optional): the switches of ``nearlimit run``, spelled as its flags without the
  dashes (:data:`SETUP_KEYS`); or ``[[setup]]`` tables, each with a ``name``, to sweep several
  setups. Without one, the cells run with our defaults under the setup name ``default``.

Every mistake is a :class:`SweepError` naming the file, the field and the value.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from closed_loop.latency import MEASURED
from closed_loop.runner import RunConfig
from controllers.by_name import CONTROLLERS
from experiments.planners import AVAILABLE
from experiments.setup import Setup
from nearlimit.horizon import HorizonConfig

TOP_KEYS = {"scenarios", "planners", "mu", "timeout", "setup"}
SETUP_FLAGS = {  # sweep-file key -> Setup field the flag turns off
    "no-stitching": "stitching",
    "no-friction-cap": "friction_cap",
    "no-driven-axle-cap": "driven_axle_cap",
    "no-stage-speed-bounds": "stage_speed_bounds",
    "no-stall-escape": "stall_escape",
    "no-safety-guard": "safety_guard",
    "no-point-mass": "point_mass",
}
HORIZON_FLAGS = {  # sweep-file key -> HorizonConfig field the flag turns off
    "no-road-bounds": "road_bounds",
    "no-swerve-parabolas": "swerve_parabolas",
    "no-shared-sides": "shared_sides",
    "keep-passed-obstacles": "drop_passed",
    "no-passing-line": "passing_line",
    "swerve-zones-from-path": "swerve_moves",
}
SETUP_KEYS = {
    "name",
    "envelope",
    "time-limit",
    "replan-period",
    "latency",
    "controller",
    *SETUP_FLAGS,
    *HORIZON_FLAGS,
}
RANDOM_KINDS = {"random": False, "random-moving": True}  # prefix -> moving obstacles
DEFAULT_SETUP = "default"  # the setup name of a sweep without [setup]
DEFAULT_TIMEOUT = 900.0  # s, wall time of one cell (a random scenario takes 5-30 s)


class SweepError(ValueError):
    """A sweep file that cannot be run; the message names the file, the field and the value."""


@dataclass(frozen=True)
class SetupSpec:
    """One closed-loop setup of a sweep: ``nearlimit run``'s switches."""

    name: str  # the cells' ``setup`` key
    setup: Setup
    envelope: str  # a preset name or an envelope file (resolved against the sweep file)
    time_limit: float | None  # s, simulated; None: the scenario's duration, else 120


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file."""

    source: str  # the file it was read from
    scenarios: tuple[str, ...]  # one spec per scenario: a built-in, a file, random[-moving]:N
    mu: tuple[float, ...] | None  # None: each scenario's own
    planners: tuple[str, ...]
    setups: tuple[SetupSpec, ...]
    timeout: float  # s, wall time of one cell
    folder: Path  # the sweep file's folder, against which scenario files are read


def parse_seeds(text: str) -> list[int]:
    """Seeds as ``1-50``, ``3`` or ``1,4,9``: integers >= 0, each range first <= last.
    Raises ValueError with the rule otherwise."""
    seeds = []
    try:
        for part in text.split(","):
            first, _, last = part.partition("-")
            span = range(int(first), int(last or first) + 1)
            if not span:
                raise ValueError
            seeds += list(span)
    except ValueError:
        raise ValueError(
            f"seeds must look like 1-50, 3 or 1,4,9 (integers >= 0, first <= last), got {text!r}"
        ) from None
    return seeds


def random_spec(seed: int, moving: bool) -> str:
    """The scenario spec of one random scenario, as the cells' ``scenario`` key holds it."""
    return f"{'random-moving' if moving else 'random'}:{seed}"


def _strings(data: dict, key: str, where: str) -> list[str]:
    value = data.get(key)
    if value is None:
        raise SweepError(f"{where}: missing field '{key}'")
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise SweepError(f"{where}: {key} must be a non-empty list of strings, got {value!r}")
    return value


def _scenarios(data: dict, where: str) -> tuple[str, ...]:
    specs = []
    for entry in _strings(data, "scenarios", where):
        kind, colon, seeds = entry.partition(":")
        if colon and kind in RANDOM_KINDS:
            try:
                specs += [random_spec(s, RANDOM_KINDS[kind]) for s in parse_seeds(seeds)]
            except ValueError as err:
                raise SweepError(f"{where}: scenarios: {entry!r}: {err}") from None
        else:
            specs.append(entry)
    twice = sorted({s for s in specs if specs.count(s) > 1})
    if twice:
        raise SweepError(f"{where}: scenarios: listed more than once: {twice}")
    return tuple(specs)


def _planners(data: dict, where: str) -> tuple[str, ...]:
    planners = _strings(data, "planners", where)
    for name in planners:
        if name not in AVAILABLE:
            raise SweepError(
                f"{where}: planners: unknown planner {name!r}; available: {', '.join(AVAILABLE)}"
            )
    if len(set(planners)) < len(planners):
        raise SweepError(f"{where}: planners: a planner is listed more than once: {planners}")
    return tuple(planners)


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _mu(data: dict, where: str) -> tuple[float, ...] | None:
    if "mu" not in data:
        return None
    values = data["mu"]
    if not isinstance(values, list) or not values:
        raise SweepError(f"{where}: mu must be a non-empty list of road frictions, got {values!r}")
    for value in values:
        if not (_is_number(value) and 0 < value <= 2.0):
            raise SweepError(f"{where}: mu: {value!r} is not a road friction in (0, 2]")
    if len(set(values)) < len(values):
        raise SweepError(f"{where}: mu: a friction is listed more than once: {values}")
    return tuple(float(v) for v in values)


def _timeout(data: dict, where: str) -> float:
    value = data.get("timeout", DEFAULT_TIMEOUT)
    if not (_is_number(value) and value > 0):
        raise SweepError(f"{where}: timeout must be a wall time in s > 0, got {value!r}")
    return float(value)


def _setup(table, where: str, default_name: str | None) -> SetupSpec:
    if not isinstance(table, dict):
        raise SweepError(f"{where}: must be a table, got {table!r}")
    extra = sorted(set(table) - SETUP_KEYS)
    if extra:
        raise SweepError(f"{where}: unknown field(s) {extra}; allowed: {sorted(SETUP_KEYS)}")
    name = table.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise SweepError(f"{where}: name must be a non-empty string, got {name!r}")
    for flag in [*SETUP_FLAGS, *HORIZON_FLAGS]:
        if not isinstance(table.get(flag, False), bool):
            raise SweepError(f"{where}: {flag} must be true or false, got {table[flag]!r}")
    controller = table.get("controller", Setup().controller)
    if controller not in CONTROLLERS:
        raise SweepError(
            f"{where}: controller: unknown controller {controller!r}; available: {', '.join(CONTROLLERS)}"
        )
    envelope = table.get("envelope", "identified")
    if not isinstance(envelope, str) or not envelope:
        raise SweepError(f"{where}: envelope must be a preset name or a file, got {envelope!r}")
    time_limit = table.get("time-limit")
    if time_limit is not None and not (_is_number(time_limit) and time_limit > 0):
        raise SweepError(
            f"{where}: time-limit must be a simulated time in s > 0, got {time_limit!r}"
        )
    switches = {field: not table.get(flag, False) for flag, field in SETUP_FLAGS.items()}
    horizon = {field: not table.get(flag, False) for flag, field in HORIZON_FLAGS.items()}
    setup = Setup(
        controller=controller,
        horizon=HorizonConfig(**horizon),
        replan_period=_replan_period(table.get("replan-period", Setup().replan_period), where),
        latency=_latency(table.get("latency", Setup().latency), where),
        **switches,
    )
    return SetupSpec(name, setup, envelope, None if time_limit is None else float(time_limit))


def _replan_period(value, where: str) -> float:
    """The setup's replanning period, s, as the closed loop accepts it."""
    if not _is_number(value):
        raise SweepError(f"{where}: replan-period must be a number of seconds, got {value!r}")
    try:
        RunConfig(replan_period=float(value))
    except ValueError as err:
        raise SweepError(f"{where}: replan-period: {err}") from None
    return float(value)


def _latency(value, where: str) -> float | str:
    """The setup's planning latency: s, or "measured" (closed_loop.latency)."""
    if value == MEASURED:
        return MEASURED
    try:
        RunConfig(latency=float(value) if _is_number(value) else value)
    except ValueError as err:
        raise SweepError(f"{where}: {err}") from None
    return float(value)


def _setups(data: dict, where: str) -> tuple[SetupSpec, ...]:
    raw = data.get("setup", {})
    if isinstance(raw, dict):  # one [setup] table (or none)
        return (_setup(raw, f"{where}: [setup]", DEFAULT_SETUP),)
    if not isinstance(raw, list) or not raw:
        raise SweepError(f"{where}: setup must be a [setup] table or [[setup]] tables")
    setups = tuple(_setup(t, f"{where}: [[setup]] {i}", None) for i, t in enumerate(raw, start=1))
    names = [s.name for s in setups]
    if len(set(names)) < len(names):
        raise SweepError(f"{where}: [[setup]]: each needs its own name, got {names}")
    return setups


def parse_sweep(data: dict, source: str = "<sweep>", folder: Path = Path()) -> Sweep:
    """Validate the content of a sweep file (a parsed TOML document)."""
    extra = sorted(set(data) - TOP_KEYS)
    if extra:
        raise SweepError(f"{source}: unknown field(s) {extra}; allowed: {sorted(TOP_KEYS)}")
    return Sweep(
        source,
        _scenarios(data, source),
        _mu(data, source),
        _planners(data, source),
        _setups(data, source),
        _timeout(data, source),
        folder,
    )


def load_sweep(path: str | Path) -> Sweep:
    """A sweep file, validated (:class:`SweepError` names every mistake)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise SweepError(f"{path}: cannot read the sweep file: {err.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{path}: not valid TOML: {err}") from None
    return parse_sweep(data, str(path), path.parent)
