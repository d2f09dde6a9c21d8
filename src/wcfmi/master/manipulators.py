"""Manipulators: inputs overridden from outside, by scenarios (a function, a file) or injected faults.

Scenarios give ``comp.var`` against time, from a function or a CSV/JSON file; faults set an input from a time on.

A manipulator names inputs as ``component.input``; the execution resolves the names once (:meth:`names`)
and, before each step ``k`` at time ``t``, asks :meth:`values` for the overriding values of that step (in
the order of :meth:`names`; NaN would be passed on as NaN, so use :class:`Scenario` with a missing key to
leave an input alone). Overrides apply after the connections, so a manipulated input ignores its source.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import MasterError


class Manipulator(Protocol):
    """Overrides some inputs at every step."""

    def names(self) -> Sequence[str]:
        """The ``component.input`` names this manipulator may override."""

    def values(self, k: int, t: float) -> Mapping[str, float | str]:
        """The overrides for step ``k`` starting at ``t`` [s], by name (a subset of :meth:`names`).

        Integer, Enumeration and Boolean inputs take numbers; a String input takes a ``str``.
        """


class Scenario:
    """Inputs from a function of time ``t -> {"component.input": value}``.

    For example :func:`wcfmi.ergometer.turning_scenario`.

    Parameters
    ----------
    function
        Called at the start of every step with the step's time [s].
    names
        Every name the function may return (checked against the system before the run).
    """

    def __init__(self, function: Callable[[float], Mapping[str, float]], names: Sequence[str]) -> None:
        self._function, self._names = function, tuple(names)

    def names(self) -> Sequence[str]:
        """The names given."""
        return self._names

    def values(self, k: int, t: float) -> Mapping[str, float]:
        """The function's values at ``t``."""
        return self._function(t)


class Table:
    """Inputs from a table of times and values, held from each time to the next (zero-order hold).

    Before the first time an input is left alone; after the last it keeps the last value.

    Parameters
    ----------
    time
        Increasing times [s].
    columns
        Values by ``component.input`` name, one per time.
    """

    def __init__(self, time: Sequence[float] | NDArray[np.float64], columns: Mapping[str, ArrayLike]) -> None:
        self.time = np.asarray(time, dtype=np.float64)
        if self.time.ndim != 1 or np.any(np.diff(self.time) < 0):
            raise MasterError("scenario: times must be a 1-D increasing sequence [s]")
        self.columns: dict[str, NDArray[np.float64]] = {name: np.asarray(v, dtype=np.float64)
                                                        for name, v in columns.items()}
        for name, column in self.columns.items():
            if column.shape != self.time.shape:
                raise MasterError(f"scenario: {name} has {column.size} values for {self.time.size} times")
        self._names = tuple(self.columns)
        self._rows = np.column_stack([self.columns[n] for n in self._names]) if self._names else np.zeros((0, 0))

    def names(self) -> Sequence[str]:
        """The column names."""
        return self._names

    def values(self, k: int, t: float) -> Mapping[str, float]:
        """The values of the last row at or before ``t`` (tolerating rounding of ``t`` by 1e-9 s)."""
        i = int(np.searchsorted(self.time, t + 1e-9, side="right")) - 1
        if i < 0:
            return {}
        return dict(zip(self._names, self._rows[i].tolist(), strict=True))

    @classmethod
    def read(cls, path: str | Path) -> Table:
        """Read a CSV (``time`` then ``component.input`` columns, units in brackets ignored) or JSON file.

        The JSON form is ``{"component.input": [[t, value], ...], ...}``; its times are merged.
        """
        path = Path(path)
        if not path.is_file():
            raise MasterError(f"{path}: no such scenario file")
        if path.suffix.lower() == ".json":
            data = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(data, dict):
                raise MasterError(f"{path}: expected an object of name -> [[time, value], ...]")
            times = sorted({float(t) for pairs in data.values() for t, _ in pairs})
            columns = {}
            for name, pairs in data.items():
                table = Table([float(t) for t, _ in pairs], {name: [float(v) for _, v in pairs]})
                columns[name] = [table.values(0, t).get(name, math.nan) for t in times]
            return cls(times, columns)
        with path.open(newline="", encoding="utf-8") as stream:
            rows = [row for row in csv.reader(stream) if row and not row[0].startswith("#")]
        header = [h.split("[")[0].strip() for h in rows[0]]
        if not header or header[0] != "time":
            raise MasterError(f"{path}: the first column must be 'time' [s], got {rows[0][:1]}")
        try:
            values = np.array([[float(x) for x in row] for row in rows[1:]], dtype=np.float64)
        except ValueError as err:
            raise MasterError(f"{path}: {err}") from err
        values = values.reshape(-1, len(header))
        return cls(values[:, 0], {name: values[:, j] for j, name in enumerate(header) if j})


class Fault:
    """Set ``component.input`` to ``value`` (NaN by default) from ``time`` [s] on (fault injection)."""

    def __init__(self, name: str, time: float, value: float = math.nan) -> None:
        self.name, self.time, self.value = name, float(time), float(value)

    def names(self) -> Sequence[str]:
        """The one input."""
        return (self.name,)

    def values(self, k: int, t: float) -> Mapping[str, float]:
        """The fault's value once ``t`` has reached its time (within 1e-9 s)."""
        return {self.name: self.value} if t >= self.time - 1e-9 else {}
