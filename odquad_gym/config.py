"""Validation helpers shared by every YAML-backed configuration.

Each helper raises ``ValueError`` naming the offending key and value, so a bad file
or keyword argument is reported where it was written, never deep inside a run.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


def load_yaml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config file {str(path)!r} does not exist")
    with path.open() as stream:
        try:
            data = yaml.safe_load(stream)
        except yaml.YAMLError as error:
            raise ValueError(f"config file {str(path)!r} is not valid YAML: {error}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"config file {str(path)!r} must hold a mapping, got {type(data).__name__}")
    return data


def check_keys(
    data: Mapping[str, Any], allowed: Iterable[str], where: str, required: Iterable[str] = ()
) -> None:
    allowed = set(allowed)
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(
            f"{where}: unknown key {unknown[0]!r} (value {data[unknown[0]]!r}); "
            f"allowed keys: {sorted(allowed)}"
        )
    missing = sorted(set(required) - set(data))
    if missing:
        raise ValueError(f"{where}: missing key {missing[0]!r}")


def as_array(key: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected numbers of shape {shape}, got {value!r}") from None
    if array.shape != shape:
        raise ValueError(f"{key}: expected shape {shape}, got shape {array.shape} ({value!r})")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{key}: values must be finite, got {value!r}")
    return array


def as_float(key: str, value: Any, low: float = -np.inf, high: float = np.inf,
             low_open: bool = False, high_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{key}: expected a number, got {value!r}")
    number = float(value)
    below = number <= low if low_open else number < low
    above = number >= high if high_open else number > high
    if not np.isfinite(number) or below or above:
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ValueError(f"{key}: {value!r} is outside the allowed range {left}{low}, {high}{right}")
    return number


def as_bool(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{key}: expected true or false, got {value!r}")
    return value


def as_int(key: str, value: Any, low: int = 0, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{key}: expected an integer, got {value!r}")
    if value < low or (high is not None and value > high):
        raise ValueError(f"{key}: {value!r} is outside the allowed range [{low}, {high}]")
    return int(value)
