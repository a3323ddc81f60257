"""Command-line plumbing shared by every CLI of the project (train.py, agents.*, soak, bench).

* :class:`ArgumentParser`: argparse whose errors are one line (``prog: error: ...``, exit
  status 2) instead of the usage block; ``--help`` is unchanged.
* argument types built on :mod:`odquad_gym.config`'s checks, so a command-line value
  obeys the same rule as the same value in a YAML file: :func:`int_in`,
  :func:`float_in`, :func:`input_file`, :func:`output_file`, :func:`output_dir`.
* :func:`fail`: the one-line error of a CLI's own checks (exit status 2).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import NoReturn

from odquad_gym.config import as_float, as_int, parse_yaml

_KEY = "value"  # the key the config checks name; replaced by the option's name in the message
EXIT_USAGE = 2  # argparse's status for a bad command line; every CLI uses it for bad input


INSTALLED_SCRIPT_PREFIX = "odquad-"  # the wheel's console scripts (pyproject.toml, [project.scripts])


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2); its ``prog`` is the installed script's name when run as one
    (``odquad-train``, ``odquad-evaluate``, ...), else the ``prog`` given (``train.py``, ``python -m ...``)."""

    def __init__(self, *args, prog: str | None = None, **kwargs) -> None:
        script = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
        super().__init__(*args, prog=script if script.startswith(INSTALLED_SCRIPT_PREFIX) else prog, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {' '.join(message.split())}\n")


def key_value(flag: str, max_chars: int | None = None):
    """An argument type ``KEY=VALUE`` -> ``(key, value)``, the value read as YAML (bounded as every YAML the project
    reads); text over ``max_chars`` is refused."""

    def parse(text: str) -> tuple[str, object]:
        key, sep, raw = text.partition("=")
        if not sep or not key.strip() or (max_chars is not None and len(text) > max_chars):
            raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text[:40]!r}")
        try:
            return key.strip(), parse_yaml(raw, f"{flag} {key.strip()[:40]}")
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None

    return parse


def fail(prog: str, message: str) -> int:
    """Print ``prog: error: message`` on one line to stderr; returns the exit status 2."""
    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return EXIT_USAGE


def _argument(check):
    def convert(text: str):
        try:
            return check(text)
        except ValueError as error:
            # argparse names the option itself: drop the validators' key
            raise argparse.ArgumentTypeError(str(error).removeprefix(f"{_KEY}: ")) from None

    return convert


def int_in(low: int, high: int | None = None):
    """An integer in [low, high] (as_int's rule)."""

    def check(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f"{text[:40]!r} is not an integer") from None
        return as_int(_KEY, value, low, high)

    convert = _argument(check)
    convert.__name__ = "integer"
    return convert


def float_in(low: float, high: float, low_open: bool = False, high_open: bool = False):
    """A finite number in the range (as_float's rule: no nan, no inf)."""

    def check(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"{text[:40]!r} is not a number") from None
        return as_float(_KEY, value, low, high, low_open, high_open)

    convert = _argument(check)
    convert.__name__ = "number"
    return convert


def input_file(text: str) -> Path:
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} {'is not a file' if path.exists() else 'does not exist'}")
    return path


def input_dir(text: str) -> Path:
    path = Path(text)
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} {'is not a folder' if path.exists() else 'does not exist'}")
    return path


def output_file(text: str) -> Path:
    """A file to write: not a folder, and no file where its folder should be."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder, expected a file name")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r}: {str(parent)!r} is a file, not a folder")
    return path


def output_dir(text: str) -> Path:
    """A folder to write into: not an existing file, and no file on its path."""
    path = Path(text)
    for candidate in (path, *path.parents):
        if candidate.exists() and not candidate.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r}: {str(candidate)!r} is a file, not a folder")
    return path


def seed_range(text: str) -> list[int]:
    """``A:B`` (A .. B-1) or a comma-separated list of non-negative seeds."""
    try:
        if ":" in text:
            low, high = (int(part) for part in text.split(":", 1))
            seeds = list(range(low, high))
        else:
            seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A:B or a comma-separated list of seeds, got {text[:40]!r}") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"expected at least one non-negative seed, got {text[:40]!r}")
    return seeds
