"""One closed loop as ``nearlimit run`` and ``compare`` drive it: a progress bar, the Rerun
recording the options ask for, and its trace file."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from experiments.cli.run_options import setup_from


def rerun_path(args: argparse.Namespace, planner_name: str, several: bool) -> Path | None:
    """The .rrd file of one planner's run: FILE itself, or FILE_<planner>.rrd in a compare."""
    if not args.rerun:
        return None
    path = Path(args.rerun)
    return path.with_name(f"{path.stem}_{planner_name}{path.suffix or '.rrd'}") if several else path


def run_one(scenario, planner_name: str, args: argparse.Namespace, rerun_file: Path | None = None):
    """One closed loop with a progress bar; returns (RunResult, RunSummary). With
    ``rerun_file`` every step is logged to that Rerun recording (or spawned to a viewer)."""
    from tqdm import tqdm

    from experiments.comparison import run_planner

    recording = None
    if rerun_file is not None or args.rerun_spawn:
        from rerun_logging.recording import open_recording

        recording = open_recording(
            f"{scenario.name}-{planner_name}",
            scenario.path,
            scenario.obstacles,
            rerun_file,
            spawn=args.rerun_spawn,
            road_half_width=scenario.half_width,
        )
        if recording is None and rerun_file is not None:
            print(
                f"nearlimit: cannot write {rerun_file}; the run goes on without a recording",
                file=sys.stderr,
            )
    observers = [recording.observer] if recording is not None else []
    with tqdm(
        total=round(scenario.path.length),
        unit="m",
        desc=f"{scenario.name} / {planner_name}",
        leave=False,
    ) as bar:

        def progress(s: float) -> None:
            bar.update(max(round(s) - bar.n, 0))

        result, summary = run_planner(
            scenario,
            planner_name,
            args.envelope,
            args.time_limit,
            setup_from(args),
            observers,
            progress,
        )
    if recording is not None:
        recording.close()
        if recording.file is not None:
            print(
                f"wrote the Rerun recording {recording.file} (open it with: rerun {recording.file})"
            )
    return result, summary


def write_trace(result, path: Path) -> None:
    """The run's trace as CSV, a header of its column names."""
    import numpy as np

    np.savetxt(
        path,
        result.trace.array(),
        delimiter=",",
        header=",".join(result.trace.COLUMNS),
        comments="",
        fmt="%.6g",
    )
