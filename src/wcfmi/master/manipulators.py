"""Manipulators: inputs overridden from outside, by scenarios (a function, a file) or injected faults.

Scenarios give ``comp.var`` against time, from a function or a CSV/JSON file; faults set an input from a time on.

A manipulator names inputs as ``component.input``; the execution resolves the names once (:meth:`names`)
and, before each step ``k`` at time ``t``, asks :meth:`values` for the overriding values of that step (in
the order of :meth:`names`; NaN would be passed on as NaN, so use :class:`Scenario` with a missing key to
leave an input alone). Overrides apply after the connections, so a manipulated input ignores its source.

A manipulator whose values depend only on ``(k, t)`` says so with ``ahead = True`` (all those here): a run in
C blocks (:mod:`wcfmi.native.loop`) asks it for a whole block's steps before the block; any other manipulator
makes the run step in Python.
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

    ahead: bool
    """Whether its values are a function of the step and its time alone, so a run may ask them ahead for a block
    of steps (module docstring)."""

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

    ahead = True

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

    ahead = True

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

        Raises
        ------
        MasterError
            The file is missing, not UTF-8, not valid JSON, empty, or has a row of the wrong length or a value
            that is not a number: one line naming the file, the line and what is wrong.
        """
        path = Path(path)
        if not path.is_file():
            raise MasterError(f"{path}: no such scenario file")
        data = path.read_bytes()
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as err:
            line = data.count(b"\n", 0, err.start) + 1
            raise MasterError(f"{path}:{line}: not UTF-8 text (byte 0x{data[err.start]:02x}); save the scenario "
                              "as UTF-8") from err
        if path.suffix.lower() == ".json":
            return cls._from_json(path, text)
        return cls._from_csv(path, text)

    @classmethod
    def _from_json(cls, path: Path, text: str) -> Table:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise MasterError(f"{path}:{err.lineno}:{err.colno}: invalid JSON: {err.msg}") from err
        expected = 'expected {"component.input": [[time, value], ...], ...}'
        if not isinstance(data, dict) or not data:
            raise MasterError(f"{path}: {expected}")
        pairs_of: dict[str, list[tuple[float, float]]] = {}
        for name, pairs in data.items():
            try:
                pairs_of[name] = [(float(t), float(v)) for t, v in pairs]
            except (TypeError, ValueError) as err:
                raise MasterError(f"{path}: {name!r}: {expected} ({err})") from err
        times = sorted({t for pairs in pairs_of.values() for t, _ in pairs})
        columns = {}
        for name, pairs in pairs_of.items():
            table = cls._checked(path, name, [t for t, _ in pairs], {name: [v for _, v in pairs]})
            columns[name] = [table.values(0, t).get(name, math.nan) for t in times]
        return cls._checked(path, "", times, columns)

    @classmethod
    def _from_csv(cls, path: Path, text: str) -> Table:
        reader = csv.reader(text.splitlines())
        rows = [(reader.line_num, row) for row in reader if row and not row[0].lstrip().startswith("#")]
        if not rows:
            raise MasterError(f"{path}: empty; expected a header 'time,component.input,...' and rows of numbers")
        header = [h.split("[")[0].strip() for h in rows[0][1]]
        if header[0] != "time":
            raise MasterError(f"{path}:{rows[0][0]}: the first column must be 'time' [s], got {header[0]!r}")
        values = []
        for line, row in rows[1:]:
            if len(row) != len(header):
                raise MasterError(f"{path}:{line}: {len(row)} values for the {len(header)} columns of the header")
            try:
                values.append([float(x) for x in row])
            except ValueError:
                column = next(j for j, x in enumerate(row) if not _is_number(x))
                raise MasterError(f"{path}:{line}: {header[column]} = {row[column]!r} is not a number") from None
        if not values:
            raise MasterError(f"{path}: a header but no rows; add rows 'time,value,...'")
        array = np.array(values, dtype=np.float64)
        return cls._checked(path, "", array[:, 0], {name: array[:, j] for j, name in enumerate(header) if j})

    @classmethod
    def _checked(cls, path: Path, name: str, time: Sequence[float] | NDArray[np.float64],
                 columns: Mapping[str, ArrayLike]) -> Table:
        """The table, its MasterError prefixed by the file (and column)."""
        try:
            return cls(time, columns)
        except MasterError as err:
            raise MasterError(f"{path}: {name + ': ' if name else ''}{err}") from err


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


class Fault:
    """Set ``component.input`` to ``value`` (NaN by default) from ``time`` [s] on (fault injection)."""

    ahead = True

    def __init__(self, name: str, time: float, value: float = math.nan) -> None:
        self.name, self.time, self.value = name, float(time), float(value)

    def names(self) -> Sequence[str]:
        """The one input."""
        return (self.name,)

    def values(self, k: int, t: float) -> Mapping[str, float]:
        """The fault's value once ``t`` has reached its time (within 1e-9 s)."""
        return {self.name: self.value} if t >= self.time - 1e-9 else {}
