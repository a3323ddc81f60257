"""Where the project's commands write by default: one output root.

Every command that writes (``train.py`` run folders, ``agents.evaluate`` comparisons,
``odquad_gym.envs.record`` videos, ``agents.curves`` plots) defaults to a path under
:func:`output_root`: ``runs/`` in the current directory (gitignored in the repository),
or the folder named by the environment variable ``ODQUAD_OUTPUT_DIR``. Paths are made
absolute here, so the commands can print where the files are, whatever the caller's
working directory.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import tempfile
from pathlib import Path

OUTPUT_DIR_ENV = "ODQUAD_OUTPUT_DIR"
DEFAULT_OUTPUT_DIR = "runs"
TIMESTAMP_FORMAT = "%Y%m%d-%H%M%S"


def output_root() -> Path:
    """``$ODQUAD_OUTPUT_DIR`` if set (and not empty), else ``./runs``; absolute, not created."""
    return Path(os.environ.get(OUTPUT_DIR_ENV) or DEFAULT_OUTPUT_DIR).expanduser().resolve()


def timestamped(name: str, suffix: str = "") -> Path:
    """``output_root() / f"{name}-<YYYYmmdd-HHMMSS>{suffix}"``: a default output path that does not collide."""
    return output_root() / f"{name}-{_dt.datetime.now().strftime(TIMESTAMP_FORMAT)}{suffix}"


def check_writable(folder: str | os.PathLike) -> None:
    """ValueError (one line, naming the folder) unless ``folder`` can be created and written into.

    For a command to check its output before it works for minutes: the folders it lacks are made
    and a file is written and removed, then the folders it made are removed again, so that a
    command which fails later leaves nothing behind."""
    folder = Path(folder)
    made: list[Path] = []
    try:
        for candidate in reversed((folder, *folder.parents)):
            if not candidate.exists():
                candidate.mkdir()
                made.append(candidate)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise ValueError(f"output folder {str(folder)!r} cannot be written "
                         f"({error.strerror or error}{f': {error.filename}' if error.filename else ''})") from None
    finally:
        for candidate in reversed(made):
            try:
                candidate.rmdir()
            except OSError:
                pass


def write_json(path: str | os.PathLike, data, indent: int = 2) -> Path:
    """Write ``data`` as JSON to ``path`` (its folder made), through a temporary file that
    replaces it, so that a reader never meets a half-written file; returns the absolute path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_suffix(path.suffix + ".tmp")
    temporary.write_text(json.dumps(data, indent=indent))
    temporary.replace(path)
    return path.resolve()


__all__ = ["DEFAULT_OUTPUT_DIR", "OUTPUT_DIR_ENV", "check_writable", "output_root", "timestamped", "write_json"]
