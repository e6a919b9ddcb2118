"""One cell of a sweep, as a worker runs it (docs/design.md "Sweep results").

A :class:`CellTask` holds everything a cell needs, the scenario as its TOML text and the
envelope itself, so a worker on another machine needs no shared disk. :func:`run_cell` runs
it and returns its row of ``results.jsonl``; it never raises: an exception, or a run past the
task's wall-time ``timeout``, becomes a row with ``status = "error"`` and the message.

Each worker thread builds an MPC once per (planner, envelope gamma, horizon, stage speed
bounds) and reuses it for every cell it runs (the CasADi build and the CVXPY compile take
about a second each): the cell's scenario gets its own stall escape and safety guard around
it (:func:`experiments.planners.make_planner`), and before each run the MPC forgets its warm
start and its solvers' memory (``forget_solver_memory``), so that a cell's row does not
depend on which cells its worker ran before. A planner is stateful: threads do not share one.
"""

from __future__ import annotations

import logging
import tempfile
import threading
import time
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from closed_loop.car import car_geometry
from experiments.comparison import run_planner
from experiments.planners import SCENARIO_PLANNERS, make_bare_planner
from experiments.scenario import Scenario, commonroad_support, parse_scenario
from experiments.setup import Setup
from nearlimit import __version__
from nearlimit.envelope import AccelerationEnvelope
from nearlimit.planning import Planner
from sim.vehicle import VehicleParams

MAX_LOGGED = 10  # warnings kept per row


@dataclass(frozen=True)
class CellKey:
    """What identifies a cell in ``results.jsonl`` (a resumed sweep skips the keys it has)."""

    scenario: str  # the spec: a built-in name, a file as the sweep file names it, random:N
    mu: float  # road friction of the run (the sweep's, or the scenario's own)
    planner: str
    setup: str  # the setup's name


@dataclass(frozen=True)
class CellTask:
    """One cell, self-contained (module docstring)."""

    key: CellKey
    scenario_text: str  # the scenario file's text (TOML, or CommonRoad XML)
    scenario_format: str  # "toml" or "commonroad"
    scenario_source: str  # where it came from, for error messages
    scenario_default_name: str  # the name of a scenario file without ``name``
    setup: Setup
    envelope: AccelerationEnvelope
    time_limit: float | None  # s, simulated; None: the scenario's duration, else 120
    timeout: float  # s, wall time the cell may take
    path_length_m: float  # m, the scenario's path: the longest cells are sent first


class CellTimeoutError(RuntimeError):
    """A cell that passed its wall-time limit."""


_local = threading.local()  # per worker thread: the MPCs it built


def _bare_planner(task: CellTask) -> Planner | None:
    """This thread's MPC for the task's planner and settings (built on first use), or None
    for a planner built from the scenario (the qss-tracker, the reactive planner)."""
    name = task.key.planner
    if name in SCENARIO_PLANNERS:
        return None
    built = getattr(_local, "planners", None)
    if built is None:
        built = _local.planners = {}
    setup = task.setup
    settings = (
        name,
        task.envelope.gamma,
        setup.horizon,
        setup.stage_speed_bounds,
        setup.point_mass,
    )
    if settings not in built:
        car = car_geometry(VehicleParams())
        built[settings] = make_bare_planner(
            name, task.envelope, setup.horizon, setup.stage_speed_bounds, car, setup.point_mass
        )
    planner = built[settings]
    planner.forget_solver_memory()
    return planner


class _ThreadWarnings(logging.Handler):
    """Collects the warnings this thread logs while a cell runs (for the row)."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.thread = threading.get_ident()
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if record.thread == self.thread and message not in self.messages:
            self.messages.append(message)


def _deadline(task: CellTask, start: float):
    """The run's progress callback: raises :class:`CellTimeoutError` past the task's timeout."""

    def check(s: float) -> None:
        if time.perf_counter() - start > task.timeout:
            raise CellTimeoutError(
                f"the cell passed its wall-time limit of {task.timeout:g} s at s = {s:.0f} m"
            )

    return check


def task_scenario(task: CellTask) -> Scenario:
    """The cell's scenario, read from the text the task carries (a CommonRoad file through a
    temporary file of the same name: its reader takes a file)."""
    if task.scenario_format == "commonroad":
        with tempfile.TemporaryDirectory() as folder:
            file = Path(folder) / f"{task.scenario_default_name}.xml"
            file.write_text(task.scenario_text, encoding="utf-8")
            loader = commonroad_support(task.scenario_source).load_commonroad
            return loader(file, mu=task.key.mu)
    data = tomllib.loads(task.scenario_text)
    return parse_scenario(data, task.scenario_source, task.scenario_default_name)


def _run(task: CellTask, start: float) -> dict:
    """The cell's summary fields (raises what the run raises)."""
    scenario = replace(task_scenario(task), mu=task.key.mu)
    _, summary = run_planner(
        scenario,
        task.key.planner,
        task.envelope,
        task.time_limit,
        task.setup,
        progress=_deadline(task, start),
        bare=_bare_planner(task),
    )
    fields = summary.to_dict()
    fields["scenario_name"] = fields.pop("scenario")
    del fields["planner"]  # the cell's key
    return {"status": "ok", "message": "", **fields, "path_length_m": scenario.path.length}


def run_cell(task: CellTask) -> dict:
    """The cell's row: its key, ``status`` (``ok`` or ``error``), ``message``, every field of
    the run summary (``scenario`` renamed ``scenario_name``) and ``path_length_m`` (none of
    them when the cell failed), ``cell_wall_time_s``, ``warnings`` and ``package_version``. Never raises."""
    start = time.perf_counter()
    collected = _ThreadWarnings()
    logging.getLogger().addHandler(collected)
    try:
        outcome = _run(task, start)
    except Exception as err:  # a failed cell is a row; the sweep goes on
        outcome = {"status": "error", "message": f"{type(err).__name__}: {err}"}
    finally:
        logging.getLogger().removeHandler(collected)
    return {
        **vars(task.key),
        **outcome,
        "cell_wall_time_s": time.perf_counter() - start,
        "warnings": collected.messages[:MAX_LOGGED],
        "package_version": __version__,
    }
