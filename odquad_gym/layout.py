"""Flat float64 buffers described once: a field list from which offsets and packing follow.

The compiled loop keeps its state and its constants in flat vectors (Numba kernels
take arrays, not objects). A :class:`Layout` is declared once as a list of
:class:`Field` (name, size, meaning, and for constants the *source*: a function of
the loop's parts that gives the value). From it come

* ``layout.at``: a named tuple of offsets, ``state[S.QD + i]`` in a kernel (Numba
  freezes a global named tuple into constants, so the indexing costs nothing);
* ``layout.size``;
* ``layout.pack(parts)``: the vector of every sourced field, and ``layout.fill`` for
  one group of fields (e.g. the sensor constants after a noise change);
* ``layout.view(vector, name)``: a field's slice, for readers outside the kernels.

A new term therefore takes one ``Field`` line beside the kernel math that reads it;
no offset is chained or packed by hand.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Field:
    """One named range of a flat buffer.

    ``source(parts)`` gives the value (a number, bool or array of ``size`` values) where
    the field is packed from the loop's configuration; None for state that the kernels
    write. ``group`` names a set of fields that is refilled together.
    """

    name: str
    size: int = 1
    doc: str = ""
    source: Callable[[Any], Any] | None = None
    group: str = ""


class Layout:
    """Fields laid end to end in declaration order."""

    def __init__(self, title: str, fields: Iterable[Field]) -> None:
        self.title = title
        self.fields = tuple(fields)
        offsets: dict[str, int] = {}
        start = 0
        for field in self.fields:
            if field.name in offsets:
                raise ValueError(f"{title}: field {field.name!r} is declared twice")
            if field.size < 1:
                raise ValueError(f"{title}: field {field.name!r} has size {field.size}")
            offsets[field.name] = start
            start += field.size
        self.size = start
        self.offsets = offsets
        self.at = namedtuple(f"{title.title().replace(' ', '')}Offsets", list(offsets))(**offsets)
        self._by_name = {field.name: field for field in self.fields}

    def window(self, name: str) -> slice:
        field = self._by_name[name]
        start = self.offsets[name]
        return slice(start, start + field.size)

    def view(self, vector: np.ndarray, name: str) -> np.ndarray:
        """The field's values in ``vector`` (a view; the last axis is the layout's)."""
        return vector[..., self.window(name)]

    def fill(self, vector: np.ndarray, parts: Any, group: str | None = None) -> np.ndarray:
        """Write every sourced field (of ``group`` only, when given) from ``parts``; returns ``vector``."""
        for field in self.fields:
            if field.source is None or (group is not None and field.group != group):
                continue
            value = np.asarray(field.source(parts), dtype=np.float64).ravel()
            if value.size != field.size:
                raise ValueError(f"{self.title}: field {field.name!r} expects {field.size} values, its source gave {value.size}")
            vector[self.window(field.name)] = value
        return vector

    def pack(self, parts: Any) -> np.ndarray:
        """A new vector with every sourced field filled (the others zero)."""
        return self.fill(np.zeros(self.size), parts)

    def table(self) -> str:
        """Markdown table of the layout (docs)."""
        rows = ["| offset | name | size | meaning |", "|---|---|---|---|"]
        rows += [f"| {self.offsets[f.name]} | {f.name} | {f.size} | {f.doc} |" for f in self.fields]
        return "\n".join(rows)
