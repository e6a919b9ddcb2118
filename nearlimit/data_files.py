"""Data files (envelopes, g-g-v diagrams, caches): JSON read with one clear error, written
atomically, and the project's cache directory."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

CACHE_ENV = "NEARLIMIT_CACHE_DIR"  # environment variable naming the cache directory


def cache_directory() -> Path:
    """``$NEARLIMIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/nearlimit``, else ``~/.cache/nearlimit``:
    where the limit laps, the offline laps, the g-g-v diagrams at other frictions and the
    compiled planner libraries are kept."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "nearlimit"


def read_json(path: str | Path, kind: str, error: type[ValueError]) -> Any:
    """The content of the JSON file ``path``; ``error`` ("PATH: cannot read KIND: why") when
    it is missing, unreadable or not JSON."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise error(f"{path}: cannot read {kind}: {err}") from None


def write_atomically(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder renamed over it:
    a reader (another sweep worker filling the same cache) sees the old file or the whole new
    one, never half of it."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)
