"""Sweeps on Dask distributed: every cell of a sweep file, streamed into ``results.jsonl``.

:func:`cell_tasks` turns a :class:`~experiments.sweep_file.Sweep` into self-contained
:class:`~experiments.sweep_worker.CellTask` s (scenario files read, random scenarios drawn and
envelopes loaded here, on the client: the workers need no shared disk). :func:`run_sweep`
sends the cells the table does not hold yet to a Dask cluster and appends each row to
``DIR/results.jsonl`` as it arrives, so that the same command resumes after a crash or Ctrl-C.
:func:`open_client` gives the cluster: a ``LocalCluster`` of worker processes on this machine
(one thread each), or an existing scheduler by its address.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from experiments.random_scenario import RandomScenarioError, random_scenario, scenario_toml
from experiments.scenario import (
    BUILTIN,
    Scenario,
    ScenarioError,
    load_scenario,
    parse_scenario,
)
from experiments.sweep_file import RANDOM_KINDS, Sweep, SweepError
from experiments.sweep_worker import CellKey, CellTask, run_cell
from nearlimit import __version__
from nearlimit.envelope import ENVELOPE_PRESETS, AccelerationEnvelope, load_envelope

logger = logging.getLogger(__name__)

RESULTS = "results.jsonl"  # the table's file name in the sweep's directory


@dataclass(frozen=True)
class SweepRun:
    """What one :func:`run_sweep` call did."""

    cells: int  # in the sweep
    skipped: int  # already in the table
    ran: int  # rows written now
    failed: int  # of them, status "error"


def _scenario_text(spec: str, folder: Path) -> tuple[str, str, str]:
    """(text, source, default name) of one scenario spec: a TOML file's, or a CommonRoad
    file's (``.xml``)."""
    kind, _, seed = spec.partition(":")
    if kind in RANDOM_KINDS:
        data = random_scenario(int(seed), moving=RANDOM_KINDS[kind])
        return scenario_toml(data), spec, data["name"]
    if spec in BUILTIN:
        resource = resources.files("experiments") / "scenarios" / f"{spec}.toml"
        return resource.read_text(encoding="utf-8"), f"built-in scenario {spec}", spec
    path = folder / spec
    try:
        return path.read_text(encoding="utf-8"), str(path), path.stem
    except OSError as err:
        raise ScenarioError(
            f"{path}: cannot read the scenario file: {err.strerror} (built-in scenarios: "
            f"{', '.join(BUILTIN)}; random ones: random:SEEDS, random-moving:SEEDS)"
        ) from None


def _format(spec: str) -> str:
    """How a scenario spec's text is read: ``commonroad`` for a ``.xml`` file, else ``toml``."""
    return "commonroad" if Path(spec).suffix.lower() == ".xml" else "toml"


def _parsed(text: str, source: str, default_name: str, folder: Path, spec: str) -> Scenario:
    """The scenario of a scenario file's text, validated whole (ScenarioError if bad; a
    CommonRoad file is read from its own file, which names it in errors)."""
    if _format(spec) == "commonroad":
        return load_scenario(folder / spec)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not valid TOML: {err}") from None
    return parse_scenario(data, source, default_name)


def _envelope(name: str, sweep: Sweep) -> AccelerationEnvelope:
    """A setup's envelope: a preset, or a file relative to the sweep file's folder."""
    return load_envelope(name if name in ENVELOPE_PRESETS else sweep.folder / name)


def cell_tasks(sweep: Sweep) -> list[CellTask]:
    """Every cell of the sweep, in the order scenario, mu, setup, planner (each scenario is
    validated here: a bad one stops the sweep before it starts, with ScenarioError)."""
    envelopes = {s.name: _envelope(s.envelope, sweep) for s in sweep.setups}
    tasks = []
    for spec in sweep.scenarios:
        try:
            text, source, default_name = _scenario_text(spec, sweep.folder)
        except RandomScenarioError as err:
            raise SweepError(f"{sweep.source}: scenarios: {spec}: {err}") from None
        scenario = _parsed(text, source, default_name, sweep.folder, spec)
        for mu in sweep.mu or (scenario.mu,):
            for setup in sweep.setups:
                for planner in sweep.planners:
                    key = CellKey(spec, mu, planner, setup.name)
                    task = CellTask(
                        key,
                        text,
                        _format(spec),
                        source,
                        default_name,
                        setup.setup,
                        envelopes[setup.name],
                        setup.time_limit,
                        sweep.timeout,
                        scenario.path.length,
                    )
                    tasks.append(task)
    return tasks


def row_key(row: dict) -> CellKey:
    return CellKey(row["scenario"], row["mu"], row["planner"], row["setup"])


def read_rows(path: Path) -> list[dict]:
    """The rows of a results table (none when the file does not exist). A line that is not
    a JSON object (the end of a sweep killed while writing) is skipped with a warning: its
    cell runs again."""
    if not path.exists():
        return []
    rows = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        try:
            row = json.loads(line)
            row_key(row)
        except (json.JSONDecodeError, KeyError, TypeError):
            logger.warning("%s: line %d is not a row; its cell runs again", path, number)
            continue
        rows.append(row)
    return rows


def latest_rows(rows: list[dict]) -> list[dict]:
    """One row per cell, the last written (a retried cell has several)."""
    return list({row_key(row): row for row in rows}.values())


def _json_line(row: dict) -> str:
    return json.dumps(row, allow_nan=False, default=str) + "\n"


def _error_row(task: CellTask, err: BaseException) -> dict:
    """The row of a cell whose task itself failed (its worker died, or it was lost)."""
    return {
        **vars(task.key),
        "status": "error",
        "message": f"{type(err).__name__}: {err}",
        "package_version": __version__,
    }


def _open_table(path: Path):
    """The table opened for appending, starting on a new line (after a line cut short)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    table = path.open("a", encoding="utf-8")
    if path.stat().st_size and not path.read_bytes().endswith(b"\n"):
        table.write("\n")
    return table


def run_sweep(
    tasks: list[CellTask],
    out: Path,
    client,
    retry_errors: bool = False,
    progress: bool = True,
    cell_runner: Callable[[CellTask], dict] = run_cell,
) -> SweepRun:
    """Run the cells ``out/results.jsonl`` does not hold yet (with ``retry_errors``, also those
    whose row is an error) on ``client`` (a ``distributed.Client``), appending each row as it
    arrives. A progress bar shows cells done, failed and the time left."""
    from distributed import as_completed
    from tqdm import tqdm

    table_path = Path(out) / RESULTS
    done = {
        row_key(row)
        for row in latest_rows(read_rows(table_path))
        if not (retry_errors and row["status"] == "error")
    }
    todo = sorted(
        (task for task in tasks if task.key not in done), key=lambda task: -task.path_length_m
    )
    # The longest paths first: the last cells to finish are short ones, so the workers end
    # together (a long cell started last would run alone while the others stand idle).
    futures = {
        client.submit(
            cell_runner,
            task,
            pure=False,
            key=f"nearlimit-cell-{i}-{os.getpid()}",
            priority=round(task.path_length_m),
        ): task
        for i, task in enumerate(todo)
    }
    failed = 0
    with (
        _open_table(table_path) as table,
        tqdm(total=len(todo), unit="cell", desc="sweep", disable=not progress) as bar,
    ):
        try:
            for future in as_completed(futures):
                try:
                    row = future.result()
                except Exception as err:  # the worker died or the task was lost
                    row = _error_row(futures[future], err)
                table.write(_json_line(row))
                table.flush()
                failed += row["status"] == "error"
                bar.set_postfix(failed=failed)
                bar.update()
        finally:
            client.cancel(list(futures))  # Ctrl-C: nothing left running
    return SweepRun(len(tasks), len(tasks) - len(todo), len(todo), failed)


@contextlib.contextmanager
def open_client(workers: int | None = None, scheduler: str | None = None) -> Iterator:
    """A ``distributed.Client``: on the scheduler at ``scheduler`` (an existing cluster), or on
    a new ``LocalCluster`` of ``workers`` processes (default: the number of cores), one thread
    each, closed on exit."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler)
        except OSError as err:
            raise SweepError(f"cannot reach the Dask scheduler at {scheduler}: {err}") from None
        with client:
            yield client
        return
    with (
        LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client
