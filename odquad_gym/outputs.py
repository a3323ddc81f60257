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
import io
import json
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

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
                try:
                    candidate.mkdir()
                except FileExistsError:  # another command made it since (two evaluations into one parent)
                    if not candidate.is_dir():
                        raise
                    continue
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


UMASK = os.umask(0o022)  # the process's umask, read once (os.umask only reads it by setting it)
os.umask(UMASK)


def atomic_write(path: str | os.PathLike, data: bytes | str | Callable[[io.BytesIO], Any]) -> Path:
    """Write ``data`` (or what ``data(buffer)`` writes) to ``path`` through a temporary file in its folder,
    fsync'ed and ``os.replace``'d onto it: on any error ``path`` is as it was and no temporary file is left."""
    if callable(data):
        buffer = io.BytesIO()
        data(buffer)
        data = buffer.getvalue()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(temporary, 0o666 & ~UMASK)  # mkstemp makes 0600
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data.encode("utf-8") if isinstance(data, str) else data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def to_jsonable(value: Any) -> Any:
    """Plain JSON types from numpy scalars/arrays, tuples, paths and mappings; NaN and inf as null."""
    if isinstance(value, Mapping):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (np.ndarray, np.generic)):
        return to_jsonable(value.tolist())
    if isinstance(value, Path):
        return str(value)
    return None if isinstance(value, float) and not np.isfinite(value) else value


def write_json(path: str | os.PathLike, data: Any, indent: int = 2) -> Path:
    """``data`` as JSON (:func:`to_jsonable`) written by :func:`atomic_write`; the absolute path."""
    return atomic_write(path, json.dumps(to_jsonable(data), indent=indent) + "\n").resolve()


def save_figure(figure, path: str | os.PathLike, dpi: int = 110) -> Path:
    """A matplotlib figure as PNG, written atomically, then closed."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    plt.close(figure)
    return atomic_write(path, buffer.getvalue())


__all__ = ["DEFAULT_OUTPUT_DIR", "OUTPUT_DIR_ENV", "atomic_write", "check_writable", "output_root", "save_figure", "timestamped",
           "to_jsonable", "write_json"]
