"""A Rerun recording of one closed-loop run, to a file and/or a spawned viewer.

What the command line opens for ``--rerun FILE.rrd`` and ``--rerun-spawn``: a recording stream
named after the scenario and planner, the default blueprint, and a :class:`RerunObserver` to
pass to the runner. A file that cannot be written or a viewer that cannot be spawned is logged
as a warning and the run goes on without it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import rerun as rr

from nearlimit.obstacles import CircleObstacle
from nearlimit.path import ReferencePath
from rerun_logging.observer import RerunObserver, default_blueprint, save_recording

logger = logging.getLogger(__name__)


@dataclass
class RunRecording:
    """An open recording of one run: ``observer`` goes to the runner, :meth:`close` after it."""

    stream: rr.RecordingStream
    observer: RerunObserver
    file: Path | None  # the .rrd written, None when only streamed to a viewer

    def close(self) -> None:
        self.observer.close()
        self.stream.disconnect()


def open_recording(
    recording_id: str,
    path: ReferencePath,
    obstacles: tuple[CircleObstacle, ...],
    file: Path | None,
    spawn: bool = False,
    road_half_width: float = 5.0,
) -> RunRecording | None:
    """A recording of one run to ``file`` and/or a spawned viewer; None when neither could be
    opened (each failure is logged as a warning)."""
    stream = rr.RecordingStream("nearlimit", recording_id=recording_id)
    written = save_recording(stream, file) if file is not None else False
    spawned = False
    if spawn:
        try:
            stream.spawn(default_blueprint=default_blueprint())
            spawned = True
        except Exception as err:  # no viewer installed: say so, keep the run
            logger.warning("cannot spawn a Rerun viewer: %s", err)
    if not (written or spawned):
        return None
    observer = RerunObserver(stream, path, obstacles, road_half_width=road_half_width)
    return RunRecording(stream, observer, file if written else None)
