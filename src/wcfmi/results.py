"""Results as fmpy users know them: a structured numpy array, ``time`` first, with units kept beside it.

Every FMI 2.0 type is recorded. In a :class:`Result`, Real fields are float64, Integer and Enumeration
fields int32 (an Enumeration as its integer value), Boolean fields bool, as ``fmpy.simulate_fmu`` gives
them; String fields hold Python strings (dtype object). Rows handed to :meth:`Result.from_rows` and to the
writers are floats: Integers, Enumerations and Booleans as numbers, Strings as codes of :data:`STRINGS`.

Files: a CSV holds the numbers only, so that ``fmpy.util.read_csv`` reads it by name (Integers and
Booleans as numbers); String columns go to a second CSV beside it, ``run.strings.csv`` (``time`` and one
quoted text column per String variable, :func:`strings_path`). A MAT file holds String fields as cell
arrays of char, and a ``types`` cell array beside ``names`` and ``units``.
"""

from __future__ import annotations

import csv
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import DefinitionError, RecordingError


class Strings:
    """Text values as float codes, so that String variables travel in the master's float vectors.

    A String output is stored in the output vector as the code of its text; a String input reads its text
    back from the code. Codes are indices of a table shared by the process (:data:`STRINGS`), so that every
    component and observer decodes them alike; a text is given one code however often it is seen, so the
    table grows with the number of different texts, not with the steps.
    """

    def __init__(self) -> None:
        self._codes: dict[str, float] = {"": 0.0}
        self._texts: list[str] = [""]

    def code(self, text: str) -> float:
        """The code of ``text`` (given one on first sight)."""
        code = self._codes.get(text)
        if code is None:
            code = self._codes[text] = float(len(self._texts))
            self._texts.append(text)
        return code

    def text(self, code: float) -> str:
        """The text of ``code``."""
        return self._texts[int(code)]


STRINGS = Strings()
"""The process's table of String codes (:class:`Strings`)."""

_DTYPES = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32, "Boolean": np.bool_, "String": object}


def _kind(dtype: np.dtype[Any]) -> str:
    """The FMI type recorded in a field of this dtype."""
    if dtype.kind == "O":
        return "String"
    if dtype == np.bool_:
        return "Boolean"
    return "Integer" if np.issubdtype(dtype, np.integer) else "Real"


@dataclass(frozen=True)
class Result:
    """A recorded trajectory.

    Attributes
    ----------
    array
        Structured array with a float64 field ``time`` [s] first, then one field per recorded variable
        (``fmpy.util.write_csv`` and ``fmpy.util.plot_result`` accept it as it is).
    units
        Unit of every field, by field name (``"1"`` for dimensionless).
    descriptions
        One line per field, where known.
    """

    array: NDArray[np.void]
    units: dict[str, str]
    descriptions: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_rows(
        cls,
        time: ArrayLike,
        names: Sequence[str],
        rows: Sequence[Sequence[float]] | NDArray[np.float64],
        units: Sequence[str],
        descriptions: Sequence[str] = (),
        *,
        types: Sequence[str] = (),
    ) -> Result:
        """Build a result from a time vector and one row of values per time.

        ``types`` gives each variable's FMI type (all Real if empty); String values in ``rows`` are codes of
        :data:`STRINGS` (module docstring).
        """
        time = np.asarray(time, dtype=np.float64)
        values = np.asarray(rows, dtype=np.float64).reshape(len(time), len(names))
        kinds = tuple(types) or ("Real",) * len(names)
        dtype = np.dtype([("time", np.float64)] + [(name, _DTYPES[kind]) for name, kind in zip(names, kinds,
                                                                                               strict=True)])
        array = np.empty(len(time), dtype=dtype)
        array["time"] = time
        for j, (name, kind) in enumerate(zip(names, kinds, strict=True)):
            if kind == "String":
                array[name] = [STRINGS.text(code) for code in values[:, j].tolist()]
            elif kind == "Boolean":
                array[name] = values[:, j] != 0.0
            else:
                array[name] = values[:, j]
        return cls(
            array,
            {"time": "s", **dict(zip(names, units, strict=True))},
            {"time": "time", **dict(zip(names, descriptions, strict=False))},
        )

    @property
    def names(self) -> tuple[str, ...]:
        """Field names, ``time`` first."""
        names = self.array.dtype.names
        if names is None:
            raise DefinitionError(f"Result.array of dtype {self.array.dtype}: must be a structured array, time first")
        return names

    @property
    def types(self) -> tuple[str, ...]:
        """The FMI type of every field, ``time`` (Real) first; Enumerations show as Integer."""
        return tuple(_kind(self.array.dtype[name]) for name in self.names)

    def __getitem__(self, name: str) -> NDArray[Any]:
        """Column ``name`` as a float array (a String field: as its strings, dtype object)."""
        column = self.array[name]
        return column if column.dtype == object else np.asarray(column, dtype=np.float64)

    def _rows(self) -> NDArray[np.float64]:
        """The table as the writers take it (Strings as codes)."""
        return np.column_stack([[STRINGS.code(str(v)) for v in self.array[name]] if kind == "String"
                                else self[name] for name, kind in zip(self.names, self.types, strict=True)])

    def __len__(self) -> int:
        return len(self.array)

    def write_csv(self, path: str | Path) -> Path:
        """Write a CSV file that ``fmpy.util.read_csv`` reads by name, its units beside it (:class:`CsvWriter`)."""
        writer = CsvWriter(path, self.names, [self.units.get(name, "") for name in self.names], block=len(self) or 1,
                           types=self.types)
        with writer:
            for row in self._rows():
                writer.append(row)
        return writer.path

    def write_mat(self, path: str | Path) -> Path:
        """Write a MATLAB file (:func:`write_mat`)."""
        return write_mat(path, self.names, [self.units.get(n, "") for n in self.names],
                         {name: self[name] for name in self.names}, types=self.types)

    @classmethod
    def from_csv(cls, path: str | Path) -> Result:
        """Read a CSV file of :meth:`write_csv` or :class:`CsvWriter`, even a partial one, with its units file.

        A last line cut short (a run killed while writing) is dropped. Files of wcfmi 0.1, whose header carried
        the units (``name [unit]``), are read too. Numbers come back as floats; String columns from the file
        of :func:`strings_path`, where there is one.
        """
        path = Path(path)
        with path.open(encoding="utf-8") as stream:
            header = stream.readline().rstrip("\n").split(",")
            lines = [line for line in stream if line.endswith("\n")]
        names, units = [], []
        for item in header:
            name, _, unit = item.strip('"').partition(" [")
            names.append(name.strip())
            units.append(unit.rstrip("]"))
        sidecar = units_path(path)
        if sidecar.is_file():
            known = dict(line.rstrip("\n").split(",", 1) for line in sidecar.open(encoding="utf-8").readlines()[1:])
            units = [known.get(name, unit) for name, unit in zip(names, units, strict=True)]
        rows = [line.split(",") for line in lines]
        values = np.array([[float(x) for x in row] for row in rows if len(row) == len(names)], dtype=np.float64)
        values = values.reshape(-1, len(names))
        if not names or names[0] != "time":
            raise RecordingError(f"{path}: the first column must be 'time', got {names[:1]}")
        types = ["Real"] * (len(names) - 1)
        texts = strings_path(path)
        if texts.is_file():
            with texts.open(newline="", encoding="utf-8") as stream:
                table = list(csv.reader(stream))
            count = min(len(values), len(table) - 1)  # a run killed while writing: the rows both files have
            values = np.column_stack([values[:count]] + [[STRINGS.code(row[j]) for row in table[1:count + 1]]
                                                          for j in range(1, len(table[0]))])
            names, units = names + table[0][1:], units + ["1"] * (len(table[0]) - 1)
            types += ["String"] * (len(table[0]) - 1)
        return cls.from_rows(values[:, 0], names[1:], values[:, 1:], units[1:], types=types)

    @classmethod
    def from_mat(cls, path: str | Path) -> Result:
        """Read a MATLAB file of :func:`write_mat` (:meth:`write_mat`, :class:`MatWriter`)."""
        from scipy.io import loadmat

        data = loadmat(Path(path))
        names = [str(np.ravel(n)[0]) if np.size(n) else "" for n in data["names"].ravel()]
        units = [str(np.ravel(u)[0]) if np.size(u) else "" for u in data["units"].ravel()]
        if not names or names[0] != "time":
            raise RecordingError(f"{path}: the first field must be 'time', got {names[:1]}")
        types = [str(np.ravel(t)[0]) for t in data["types"].ravel()] if "types" in data else ["Real"] * len(names)
        columns = [np.array([STRINGS.code(str(np.ravel(v)[0]) if np.size(v) else "")
                             for v in data[mat_name(n)].ravel()]) if kind == "String"
                   else np.asarray(data[mat_name(n)], dtype=np.float64).ravel()
                   for n, kind in zip(names, types, strict=True)]
        rows = np.column_stack(columns[1:]) if len(columns) > 1 else np.zeros((len(columns[0]), 0))
        return cls.from_rows(columns[0], names[1:], rows, units[1:], types=types[1:])


def mat_name(name: str) -> str:
    """A MATLAB variable name for a result field: ``chair.omega_L`` → ``chair_omega_L``."""
    return name.replace(".", "_")


def write_mat(path: str | Path, names: Sequence[str], units: Sequence[str],
              columns: Mapping[str, ArrayLike | Callable[[], ArrayLike]], *, types: Sequence[str] = ()) -> Path:
    """Write a MATLAB (v5) file with scipy.

    One column vector per field (dots as underscores), plus ``names``, ``units`` and ``types``, cell arrays
    giving each field's dotted name, unit and FMI type in order. A String field (``types``) is a cell array
    of char, its column given as strings.

    A column may be given as a function that returns it: it is then loaded, written and released one at a
    time (scipy appends each variable to the open file), so a long table is never in memory at once.
    """
    from scipy.io import savemat

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as stream:
        kinds = list(types) or ["Real"] * len(names)
        savemat(stream, {"names": np.array(list(names), dtype=object), "units": np.array(list(units), dtype=object),
                         "types": np.array(kinds, dtype=object)}, do_compression=False, oned_as="column")
        for name, kind in zip(names, kinds, strict=True):
            column = columns[name]
            values = column() if callable(column) else column
            array = (np.array([str(v) for v in np.ravel(values)], dtype=object) if kind == "String"
                     else np.asarray(values, dtype=np.float64))
            savemat(stream, {mat_name(name): array.reshape(-1, 1)}, do_compression=False, oned_as="column")
            del values
    return path


class _BlockWriter:
    """Rows appended one at a time and handed to :meth:`_write` in blocks of ``block`` rows."""

    def __init__(self, columns: int, block: int) -> None:
        self._buffer = np.empty((block, columns))
        self._count = 0
        self.rows = 0

    def append(self, row: ArrayLike) -> None:
        """Add one row (``time`` first)."""
        self._buffer[self._count] = row
        self._count += 1
        if self._count == len(self._buffer):
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows out."""
        if self._count:
            self._write(self._buffer[: self._count])
            self.rows += self._count
            self._count = 0

    def _write(self, block: NDArray[np.float64]) -> None:
        raise NotImplementedError


def units_path(csv: str | Path) -> Path:
    """The units file beside a results CSV: ``run.csv`` → ``run.units.csv`` (columns ``name,unit``)."""
    csv = Path(csv)
    return csv.with_name(f"{csv.stem}.units.csv")


def strings_path(path: str | Path) -> Path:
    """The String columns beside a results CSV: ``run.csv`` → ``run.strings.csv`` (``time``, then quoted texts)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.strings.csv")


class CsvWriter(_BlockWriter):
    """A CSV file written as the run goes, as fmpy writes and reads them, and its units in a second file.

    The header is the column names (``time`` first), so that ``fmpy.util.read_csv`` reads the file by name;
    every value is written as the shortest decimal that reads back to the same double (``0.003``, not
    ``0.0030000000000000001``). The units go to :func:`units_path` (``name,unit`` per column), written first.
    String columns (``types``) go to :func:`strings_path` instead, as quoted texts after the time.

    Parameters
    ----------
    path
        The file (parent folders created, an existing file replaced).
    names, units
        Column names (``time`` first) and units.
    types
        The FMI type of every column (all Real if empty); String values in the rows are codes of :data:`STRINGS`.
    block
        Rows kept before they are formatted, written and flushed: a process killed outright loses at most
        that many rows; :meth:`close` (also on an error) writes the rest.
    """

    def __init__(self, path: str | Path, names: Sequence[str], units: Sequence[str], *, block: int = 1000,
                 types: Sequence[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        kinds = list(types) or ["Real"] * len(names)
        self._numbers = [j for j, kind in enumerate(kinds) if kind != "String"]
        self._texts = [j for j, kind in enumerate(kinds) if kind == "String"]
        units_path(self.path).write_text("name,unit\n" + "".join(
            f"{names[j]},{units[j]}\n" for j in self._numbers), encoding="utf-8")
        self._file = self.path.open("w", encoding="utf-8")
        self._file.write(",".join(names[j] for j in self._numbers) + "\n")
        self._file.flush()
        self._strings: Any = None
        if self._texts:
            self._strings_file = strings_path(self.path).open("w", newline="", encoding="utf-8")
            self._strings = csv.writer(self._strings_file, quoting=csv.QUOTE_NONNUMERIC)
            self._strings.writerow([names[0], *(names[j] for j in self._texts)])
        super().__init__(len(names), block)
        self._format = ",".join(["%r"] * len(self._numbers)) + "\n"  # repr: the shortest exact decimal

    def _write(self, block: NDArray[np.float64]) -> None:
        numbers = block if self._strings is None else block[:, self._numbers]
        self._file.write((self._format * len(numbers)) % tuple(numbers.ravel().tolist()))
        self._file.flush()
        if self._strings is not None:
            self._strings.writerows([row[0], *(STRINGS.text(code) for code in row[self._texts].tolist())]
                                    for row in block)
            self._strings_file.flush()

    def close(self) -> None:
        """Write what is left and close the file(s) (idempotent)."""
        if not self._file.closed:
            self.flush()
            self._file.close()
            if self._strings is not None:
                self._strings_file.close()

    def __enter__(self) -> CsvWriter:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class MatWriter(_BlockWriter):
    """A MATLAB file written as the run goes.

    Each column is spooled to its own raw float64 file in the folder ``<path>.spool`` (appended and flushed in
    blocks); :meth:`close` (also after an error) assembles the MAT file of :func:`write_mat` from them one column
    at a time, so a long run never holds its table in memory. ``types`` as for :class:`CsvWriter`.
    """

    def __init__(self, path: str | Path, names: Sequence[str], units: Sequence[str], *, block: int = 1000,
                 types: Sequence[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.names, self.units = list(names), list(units)
        self.types = list(types) or ["Real"] * len(self.names)
        self.spool = self.path.with_name(self.path.name + ".spool")
        self.spool.mkdir(exist_ok=True)
        self._files = [(self.spool / f"{j}.f64").open("wb") for j in range(len(names))]
        super().__init__(len(names), block)

    def _write(self, block: NDArray[np.float64]) -> None:
        for j, file in enumerate(self._files):
            file.write(block[:, j].tobytes())
            file.flush()

    def close(self) -> None:
        """Write the MAT file from the column files, then remove them (idempotent)."""
        if not self._files:
            return
        self.flush()
        for file in self._files:
            file.close()
        self._files = []
        paths = [self.spool / f"{j}.f64" for j in range(len(self.names))]
        columns: dict[str, Callable[[], ArrayLike]] = {
            n: partial(_texts, p) if kind == "String" else partial(np.fromfile, p, dtype=np.float64)
            for n, p, kind in zip(self.names, paths, self.types, strict=True)}
        write_mat(self.path, self.names, self.units, columns, types=self.types)
        shutil.rmtree(self.spool, ignore_errors=True)


def _texts(path: Path) -> list[str]:
    """A spooled String column: its codes decoded."""
    return [STRINGS.text(code) for code in np.fromfile(path, dtype=np.float64).tolist()]
