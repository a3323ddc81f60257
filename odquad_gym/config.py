"""Validation helpers shared by every YAML-backed configuration (env, task, vehicle, controller, training).

Each helper raises ``ValueError`` naming the offending key and value, so a bad file
or keyword argument is reported where it was written, never deep inside a run. This
module is the one validator library of the project: ``odquad_gym.envs``, the tasks and
``agents.config`` all build their schemas from it, so a validator name means the same
thing everywhere.

YAML is read by :func:`load_yaml` / :func:`parse_yaml` only: a ``SafeLoader`` that
refuses anchors and aliases (``&a`` / ``*a``: the "billion laughs" bomb expands a 1 KB
file into gigabytes), nesting deeper than :data:`MAX_YAML_DEPTH` and files larger than
:data:`MAX_YAML_BYTES`. No config of the project needs any of them.

Every message quotes a value through :func:`quote`, which keeps a short prefix of its
``repr``: a bad value of any size gives a one-line message.
"""

from __future__ import annotations

import copy
import difflib
import functools
import json
import math
import re
import reprlib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

# configs/ sits at the repository root in a checkout; a wheel ships the same files inside the
# package as odquad_gym/configs (setup.py maps them there), which is looked up first
CONFIG_DIR = next(
    (
        folder
        for folder in (Path(__file__).resolve().parent / "configs", Path(__file__).resolve().parent.parent / "configs")
        if folder.is_dir()
    ),
    Path(__file__).resolve().parent / "configs",
)

# The largest config of the project is ~5 KB; 1 MiB leaves room for any hand-written one
# and bounds what a crafted file can make the parser build.
MAX_YAML_BYTES = 1 << 20
# Configs nest 3 levels deep; the composer recurses per level, so a bound keeps a file of
# "[[[[..." from reaching Python's recursion limit.
MAX_YAML_DEPTH = 32
# Parsed YAML files kept by load_yaml (the project has a few dozen; each at most MAX_YAML_BYTES of text).
YAML_CACHE_FILES = 64
# Characters of a value quoted in an error message (the rest is elided with "...").
QUOTE_CHARS = 80

Validator = Callable[[str, Any], Any]


# ----------------------------------------------------------------- messages
_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 8, 8, 8
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = QUOTE_CHARS


def is_number(value: Any) -> bool:
    """A finite int or float of JSON (a bool is no number)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def quote(value: Any) -> str:
    """``repr(value)`` cut to :data:`QUOTE_CHARS` characters (bounded work for any value)."""
    if isinstance(value, np.ndarray):
        value = value.ravel()[: _REPR.maxlist + 1].tolist() if value.size > _REPR.maxlist else value.tolist()
    text = _REPR.repr(value)
    return text if len(text) <= QUOTE_CHARS else text[: QUOTE_CHARS - 3] + "..."


_CONTROL_CHARACTERS = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def printable(text: Any) -> str:
    """``str(text)`` with control characters (newlines, ANSI escapes) as ``?``: safe for a terminal or a table row."""
    return _CONTROL_CHARACTERS.sub("?", str(text))


def markdown_cell(text: Any) -> str:
    """:func:`printable` text with ``|`` escaped: one cell of a Markdown table row."""
    return printable(text).replace("|", "\\|")


def did_you_mean(word: Any, options: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``options``, or ``""``."""
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


# ----------------------------------------------------------------- YAML
class SafeYamlLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` without anchors/aliases and with a nesting bound."""

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise yaml.composer.ComposerError(
                None, None, "anchors and aliases (&name, *name, <<) are not allowed", event.start_mark
            )
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f"nested deeper than {MAX_YAML_DEPTH} levels", event.start_mark
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


    def construct_mapping(self, node, deep=False):
        """A mapping whose keys are distinct: a key written twice is refused (PyYAML keeps the last silently)."""
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                    seen.add(key)
                except TypeError:  # an unhashable key: the base class refuses it
                    continue
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {quote(key)} (each key once)", key_node.start_mark
                    )
        return super().construct_mapping(node, deep)


def parse_yaml(text: str, where: str) -> Any:
    """YAML ``text`` to Python values with :class:`SafeYamlLoader`; ValueError naming ``where``."""
    if len(text) > MAX_YAML_BYTES:
        raise ValueError(f"{where}: {len(text)} characters, more than the {MAX_YAML_BYTES} allowed")
    try:
        # SafeYamlLoader is a SafeLoader (plain YAML types only, no Python objects)
        return yaml.load(text, Loader=SafeYamlLoader)
    except yaml.YAMLError as error:
        message = " ".join(str(error).split())  # one line
        raise ValueError(f"{where} is not valid YAML: {message[: 4 * QUOTE_CHARS]}") from None


def read_text(path: str | Path, what: str = "config file", limit: int = MAX_YAML_BYTES) -> str:
    """A UTF-8 text file of at most ``limit`` bytes; ValueError naming the file otherwise."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} {str(path)!r} does not exist" if not path.exists() else f"{what} {str(path)!r} is not a file")
    try:
        with path.open("rb") as stream:
            data = stream.read(limit + 1)
    except OSError as error:
        raise ValueError(f"{what} {str(path)!r} cannot be read ({error.strerror})") from None
    if len(data) > limit:
        raise ValueError(f"{what} {str(path)!r} is larger than {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{what} {str(path)!r} is not UTF-8 text") from None


def read_json(path: str | Path, what: str = "JSON file", limit: int = MAX_YAML_BYTES) -> Any:
    """A JSON file of at most ``limit`` bytes (:func:`read_text`) parsed; ValueError naming the file otherwise.

    Nesting too deep for the parser (``[[[[...``) is a ValueError too, not a RecursionError.
    """
    text = read_text(path, what, limit)
    try:
        return json.loads(text)
    except ValueError as error:  # JSONDecodeError
        raise ValueError(f"{what} {str(path)!r} is not valid JSON ({quote(str(error))})") from None
    except RecursionError:
        raise ValueError(f"{what} {str(path)!r} is nested too deeply to be read") from None


@functools.lru_cache(maxsize=YAML_CACHE_FILES)
def _parse_file(path: str, version: tuple[int, int, int, int]) -> Any:
    """The parsed content of ``path`` as of ``version`` (its inode, size and times): each file is parsed once."""
    return parse_yaml(read_text(path), f"config file {path!r}")


def load_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML file holding a mapping (empty file: ``{}``); ValueError naming the file otherwise.

    The parsed file is cached (keyed by its inode, size and modification times, so an edit is
    read again) and each call gets its own copy: a sweep validating thousands of configs reads
    the env and controller files once, not once per config.
    """
    path = Path(path)
    try:
        info = path.stat()
    except OSError:
        info = None
    if info is None or not path.is_file():
        read_text(path)  # the message of a missing path or of a folder
    version = (info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns)
    data = copy.deepcopy(_parse_file(str(path), version))
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"config file {str(path)!r} must hold a mapping, got {type(data).__name__}")
    return data


def check_keys(
    data: Mapping[str, Any], allowed: Iterable[str], where: str, required: Iterable[str] = ()
) -> None:
    allowed = set(allowed)
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        key = next(k for k in data if str(k) == unknown[0])
        raise ValueError(
            f"{where}: unknown key {quote(unknown[0])} (value {quote(data[key])}){did_you_mean(unknown[0], allowed)}; "
            f"allowed keys: {sorted(allowed)}"
        )
    missing = sorted(set(required) - set(data))
    if missing:
        raise ValueError(f"{where}: missing key {missing[0]!r}")


# ----------------------------------------------------------------- scalar checks
def _number_hint(key: str, value: Any) -> None:
    """YAML 1.1 reads ``3e-4`` (no dot) as a string: say so instead of "expected a number"."""
    if isinstance(value, str) and len(value) <= QUOTE_CHARS:
        try:
            float(value)
        except ValueError:
            return
        raise ValueError(f"{key}: {quote(value)} is a string to YAML (write numbers with a dot, e.g. 3.0e-4)")


def _is_real(value: Any) -> bool:
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, float, np.floating, np.integer))


def as_array(key: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Finite float array of ``shape``; the elements follow the scalar rule (numbers only, no bool/str)."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected numbers of shape {shape}, got {quote(value)}") from None
    # the same rule as as_float: True, "0.1" or 1j are not numbers, in a list or alone
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"{key}: expected numbers of shape {shape}, got {quote(value)}")
    array = raw.astype(float)
    if array.shape != shape:
        raise ValueError(f"{key}: expected shape {shape}, got shape {array.shape} ({quote(value)})")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{key}: values must be finite, got {quote(value)}")
    return array


def as_float(key: str, value: Any, low: float = -np.inf, high: float = np.inf,
             low_open: bool = False, high_open: bool = False) -> float:
    _number_hint(key, value)
    if not _is_real(value):
        raise ValueError(f"{key}: expected a number, got {quote(value)}")
    number = float(value)
    below = number <= low if low_open else number < low
    above = number >= high if high_open else number > high
    if not np.isfinite(number):
        raise ValueError(
            f"{key}: {quote(value)} is not finite; it must be in the allowed range {_range_text(low, high, low_open, high_open)}"
        )
    if below or above:
        raise ValueError(f"{key}: {quote(value)} is outside the allowed range {_range_text(low, high, low_open, high_open)}")
    return number


def as_bool(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{key}: expected true or false, got {quote(value)}")
    return value


def as_int(key: str, value: Any, low: int = 0, high: int | None = None) -> int:
    _number_hint(key, value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{key}: expected an integer, got {quote(value)}")
    if value < low or (high is not None and value > high):
        raise ValueError(f"{key}: {quote(value)} is outside the allowed range {_int_range_text(low, high)}")
    return int(value)


def _int_range_text(low: int, high: int | None) -> str:
    return f"[{low}, {high}]" if high is not None else f"[{low}, inf)"


# ----------------------------------------------------------------- validators
# A validator is ``(key, value) -> checked value``. Every message names the key and the
# allowed values: a mistyped value ("0.1" for 0.1, a list of the wrong length) gets the
# same range text as an out-of-range one.
def _with_allowed(check: Callable[[str, Any], Any], allowed: str) -> Validator:
    def validate(key: str, value: Any) -> Any:
        try:
            return check(key, value)
        except ValueError as error:
            message = str(error)
            if "allowed" not in message:
                message = f"{message}; allowed: {allowed}"
            raise ValueError(message) from None

    validate.allowed = allowed
    validate.raw = check  # unwrapped, for validators built on others
    return validate


def _range_text(low: float, high: float, low_open: bool = False, high_open: bool = False) -> str:
    return f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"


def number(low: float = -np.inf, high: float = np.inf, low_open: bool = False, high_open: bool = False) -> Validator:
    """A finite real number in the range (never a bool or a string)."""
    return _with_allowed(
        lambda key, value: as_float(key, value, low, high, low_open, high_open),
        f"a number in {_range_text(low, high, low_open, high_open)}",
    )


def optional(inner: Validator) -> Validator:
    """``None`` (null in YAML) or what ``inner`` accepts."""
    raw = getattr(inner, "raw", inner)
    return _with_allowed(
        lambda key, value: None if value is None else raw(key, value),
        f"null or {getattr(inner, 'allowed', 'a valid value')}",
    )


def boolean() -> Validator:
    return _with_allowed(as_bool, "true or false")


def vector(size: int, low: float = -np.inf, high: float = np.inf, low_open: bool = False) -> Validator:
    """``size`` finite numbers, each in [low, high] (``low_open``: each above ``low``)."""
    bounds = _range_text(low, high, low_open)

    def check(key: str, value: Any) -> np.ndarray:
        array = as_array(key, value, (size,))
        below = array <= low if low_open else array < low
        if np.any(below) or np.any(array > high):
            raise ValueError(f"{key}: {quote(array)} has elements outside the allowed range {bounds}")
        array.setflags(write=False)
        return array

    return _with_allowed(check, f"{size} numbers, each in {bounds}")


def interval(low: float = -np.inf, high: float = np.inf, low_open: bool = False) -> Validator:
    """A pair [a, b] with low <= a <= b <= high (``low_open``: low < a)."""
    inner = vector(2, low, high, low_open).raw

    def check(key: str, value: Any) -> np.ndarray:
        pair = inner(key, value)
        if pair[0] > pair[1]:
            raise ValueError(f"{key}: expected [low, high] with low <= high, got {pair.tolist()}")
        return pair

    return _with_allowed(check, f"[a, b] with {low} {'<' if low_open else '<='} a <= b <= {high}")


def integer(low: int = 0, high: int | None = None) -> Validator:
    return _with_allowed(lambda key, value: as_int(key, value, low, high), f"an integer in {_int_range_text(low, high)}")


def choice(*options: str) -> Validator:
    def check(key: str, value: Any) -> str:
        if not isinstance(value, str) or value not in options:
            raise ValueError(
                f"{key}: {quote(value)} is not one of the allowed values {list(options)}{did_you_mean(value, options)}"
            )
        return value

    return _with_allowed(check, f"one of {list(options)}")


def check_box(config: Mapping[str, Any], low_key: str, high_key: str) -> None:
    """``config[low_key] <= config[high_key]`` element-wise, else ValueError naming both."""
    low, high = config[low_key], config[high_key]
    if np.any(low > high):
        raise ValueError(f"{low_key} {np.asarray(low).tolist()} must be <= {high_key} {np.asarray(high).tolist()} element-wise")
