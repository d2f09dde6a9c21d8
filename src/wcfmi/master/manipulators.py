"""Manipulators: inputs overridden from outside, by scenarios (a function, a file) or injected faults.

Scenarios give ``comp.var`` against time, from a function or a CSV/JSON file; faults set an input from a time on.

A manipulator names inputs as ``component.input``; the execution resolves the names once (:meth:`names`)
and, before each step ``k`` at time ``t``, asks :meth:`values` for the overriding values of that step (in
the order of :meth:`names`; NaN would be passed on as NaN, so leave a key out to leave an input alone).
Overrides apply after the connections, so a manipulated input ignores its source. The values at the start
time also apply before initialization ends, so that the first recorded point has them (as in fmpy).

A manipulator whose values depend only on ``(k, t)`` says so with ``ahead = True`` (all those here): a run in
C blocks (:mod:`wcfmi.native.loop`) asks it for a whole block's steps before the block; any other manipulator
makes the run step in Python.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import InputError, MasterError
from wcfmi.results import TEXT, family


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

    def __init__(self, function: Callable[[float], Mapping[str, float | str]], names: Sequence[str]) -> None:
        self._function, self._names = function, tuple(names)

    def names(self) -> Sequence[str]:
        """The names given."""
        return self._names

    def values(self, k: int, t: float) -> Mapping[str, float | str]:
        """The function's values at ``t``."""
        return self._function(t)


Cell = float | str | None
"""A scenario table's value: a number, a String input's text, or ``None`` (the input left alone)."""


class Table:
    """Inputs from a table of times and values, held from each time to the next (zero-order hold).

    Before the first time an input is left alone; after the last it keeps the last value. A value is a number
    (an Integer, Enumeration or Boolean input takes its integer value) or, for a String input, a ``str``;
    ``None`` leaves the input alone at that time.

    Parameters
    ----------
    time
        Increasing times [s] (a time given twice is a step: the later row holds from it).
    columns
        Values by ``component.input`` name, one per time.
    """

    ahead = True

    def __init__(self, time: Sequence[float] | NDArray[np.float64], columns: Mapping[str, Sequence[Cell] | ArrayLike]
                 ) -> None:
        self.time = np.asarray(time, dtype=np.float64)
        if self.time.ndim != 1 or np.any(np.diff(self.time) < 0):
            raise MasterError("scenario: times must be a 1-D increasing sequence [s]")
        self.columns: dict[str, list[Cell]] = {name: [_cell(x) for x in np.asarray(v, dtype=object).ravel()]
                                               for name, v in columns.items()}
        for name, column in self.columns.items():
            if len(column) != self.time.size:
                raise MasterError(f"scenario: {name} has {len(column)} values for {self.time.size} times")
        self._names = tuple(self.columns)
        self._rows = [_row(self.columns, i) for i in range(self.time.size)]

    def names(self) -> Sequence[str]:
        """The column names."""
        return self._names

    def values(self, k: int, t: float) -> Mapping[str, float | str]:
        """The values of the last row at or before ``t`` (tolerating rounding of ``t`` by 1e-9 s)."""
        i = int(np.searchsorted(self.time, t + 1e-9, side="right")) - 1
        return self._rows[i] if i >= 0 else {}

    @classmethod
    def read(cls, path: str | Path, types: Mapping[str, str] | None = None,
             items: Mapping[str, Mapping[str, int]] | None = None) -> Table:
        """Read a CSV (``time`` then ``component.input`` columns, units in brackets ignored) or JSON file.

        The JSON form is ``{"component.input": [[t, value], ...], ...}``; its times are merged. ``types``
        gives the FMI type of each input (``Real``, ``Integer``, ``Enumeration``, ``Boolean``, ``String``), so
        that each value is read as its input takes it: a String's text as written (``007`` stays text), a
        Boolean as ``true``/``false``/``1``/``0``, an Integer or Enumeration as a whole number, or an
        Enumeration as the name of one of its ``items`` (name → value, by input). An input ``types`` does not
        name takes a number, or else the text (a String).

        Raises
        ------
        MasterError
            The file is missing, not UTF-8, not valid JSON, empty, or has a row of the wrong length or a value
            its input cannot take: one line naming the file, the line and what is wrong.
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
        kinds = {name: (kind, (items or {}).get(name, {})) for name, kind in (types or {}).items()}
        if path.suffix.lower() == ".json":
            return cls._from_json(path, text, kinds)
        return cls._from_csv(path, text, kinds)

    @classmethod
    def _from_json(cls, path: Path, text: str, types: Mapping[str, _Kind]) -> Table:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise MasterError(f"{path}:{err.lineno}:{err.colno}: invalid JSON: {err.msg}") from err
        expected = 'expected {"component.input": [[time, value], ...], ...}'
        if not isinstance(data, dict) or not data:
            raise MasterError(f"{path}: {expected}")
        pairs_of: dict[str, list[tuple[float, Cell]]] = {}
        for name, pairs in data.items():
            try:
                given = [(float(t), v) for t, v in pairs]
            except (TypeError, ValueError) as err:
                raise MasterError(f"{path}: {name!r}: {expected} ({err})") from err
            kind = types.get(name) or _untyped(any(isinstance(v, str) for _, v in given))
            pairs_of[name] = []
            for t, v in given:
                try:
                    pairs_of[name].append((t, _parse(_json_text(v), kind)))
                except ValueError as err:
                    raise MasterError(f"{path}: {name} = {v!r} at t = {t:g} s {err}") from None
        times = sorted({t for pairs in pairs_of.values() for t, _ in pairs})
        columns = {}
        for name, pairs in pairs_of.items():
            table = cls._checked(path, name, [t for t, _ in pairs], {name: [v for _, v in pairs]})
            columns[name] = [table.values(0, t).get(name) for t in times]
        return cls._checked(path, "", times, columns)

    @classmethod
    def _from_csv(cls, path: Path, text: str, types: Mapping[str, _Kind]) -> Table:
        reader = csv.reader(text.splitlines())
        rows = [(reader.line_num, row) for row in reader if row and not row[0].lstrip().startswith("#")]
        if not rows:
            raise MasterError(f"{path}: empty; expected a header 'time,component.input,...' and rows of numbers")
        header = [_column(h) for h in rows[0][1]]
        if header[0] != "time":
            raise MasterError(f"{path}:{rows[0][0]}: the first column must be 'time' [s], got {header[0]!r}")
        body = rows[1:]
        for line, row in body:
            if len(row) != len(header):
                raise MasterError(f"{path}:{line}: {len(row)} values for the {len(header)} columns of the header")
        # an input of no known type with a word in its column is a String
        kinds = [types.get(name) or _untyped(any(not _is_number(row[j]) for _, row in body))
                 for j, name in enumerate(header)]
        times: list[float] = []
        columns: dict[str, list[Cell]] = {name: [] for name in header[1:]}
        for line, row in body:
            if not _is_number(row[0]):
                raise MasterError(f"{path}:{line}: time = {row[0]!r} is not a number [s]")
            times.append(float(row[0]))
            for name, cell, kind in zip(header[1:], row[1:], kinds[1:], strict=True):
                try:
                    columns[name].append(_parse(cell, kind))
                except ValueError as err:
                    raise MasterError(f"{path}:{line}: {name} = {cell!r} {err}") from None
        if not times:
            raise MasterError(f"{path}: a header but no rows; add rows 'time,value,...'")
        return cls._checked(path, "", times, columns)

    @classmethod
    def _checked(cls, path: Path, name: str, time: Sequence[float] | NDArray[np.float64],
                 columns: Mapping[str, Sequence[Cell]]) -> Table:
        """The table, its MasterError prefixed by the file (and column)."""
        try:
            return cls(time, columns)
        except MasterError as err:
            raise MasterError(f"{path}: {name + ': ' if name else ''}{err}") from err


def _column(header: str) -> str:
    """A scenario column's input: the header without its unit (``v [m/s]``), an array's element kept (``u[1,2]``).

    An element's indices follow the name at once; a unit follows a blank (``u [1]`` is ``u`` in the unit 1).
    """
    element = re.fullmatch(r"(\S*[^\s\[]\[\d+(?:,\d+)*\])(\s+\[[^\]]*\])?", header.strip())
    return element[1] if element else header.split("[")[0].strip()


_Kind = tuple[str | None, Mapping[str, int]]
"""An input's FMI type (``None``: unknown) and, for an Enumeration, its items (name → value)."""


def _untyped(has_text: bool) -> _Kind:
    """The kind of an input of unknown type: a String if its column holds text, else a number."""
    return ("String" if has_text else None), {}


def _parse(text: str, of: _Kind) -> float | str:
    """A scenario's cell as an input of this kind takes it; InputError: why not."""
    kind, items = of[0] and family(of[0]), of[1]  # an FMI 3.0 Int8 parses as an Integer
    if kind == "Enumeration" and text.strip() in items:
        return float(items[text.strip()])
    if kind in TEXT:
        return text
    if kind == "Boolean":
        word = text.strip().lower()
        if word not in ("true", "false", "1", "0"):
            raise InputError("is not a Boolean (true, false, 1 or 0)")
        return 1.0 if word in ("true", "1") else 0.0
    if not _is_number(text):
        named = f" nor an item ({', '.join(items)})" if items else ""
        raise InputError(f"is not a number{named}")
    value = float(text)
    if kind in ("Integer", "Enumeration") and not value.is_integer():
        raise InputError(f"is not a whole number (the input is an {kind})")
    return value


def _json_text(value: object) -> str:
    """A JSON value as the text a CSV cell would hold (``true``, ``1.5``); InputError for a list or ``null``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if not isinstance(value, str):
        raise InputError("is not a number or a text")
    return value


def _row(columns: Mapping[str, list[Cell]], i: int) -> dict[str, float | str]:
    """The values of row ``i`` by name, those left alone (``None``) left out."""
    found = {}
    for name, column in columns.items():
        value = column[i]
        if value is not None:
            found[name] = value
    return found


def _cell(value: object) -> Cell:
    """A table's value as it is kept: a ``str`` or ``None`` as given, anything else as a float."""
    return value if value is None or isinstance(value, str) else float(value)  # type: ignore[arg-type]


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
