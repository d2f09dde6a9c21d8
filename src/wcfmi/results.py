"""Results as fmpy users know them: a structured numpy array, ``time`` first, with units kept beside it.

Every FMI 2.0 type is recorded. In a :class:`Result`, Real fields are float64, Integer and Enumeration
fields int32 (an Enumeration as its integer value), Boolean fields bool, as ``fmpy.simulate_fmu`` gives
them; String fields hold Python strings (dtype object). Rows handed to :meth:`Result.from_rows` and to the
writers are floats: Integers, Enumerations and Booleans as numbers, Strings as codes of :data:`STRINGS`.

Files: a CSV holds the numbers only, so that ``fmpy.util.read_csv`` reads it by name (Integers and
Booleans as integers); String columns go to a second CSV beside it, ``run.strings.csv`` (``time`` and one
quoted text column per String variable, :func:`strings_path`). A MAT file is in the dsres layout of Dymola,
OpenModelica and OMSimulator (:class:`MatWriter`), its String columns beside it as for a CSV. The writers
format and write on a thread of their own, in blocks, so a run streams to a file at simulation speed and in
memory that does not grow with it.
"""

from __future__ import annotations

import csv
import queue
import struct
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import DefinitionError, RecordingError
from wcfmi.pacing import idle_turn

try:  # the block formatter in C++ (setup.py), the GIL released: a pure install and an FMU have this module without it
    from wcfmi import _csvformat
except ImportError:  # pragma: no cover - built by every install but WCFMI_PURE=1's
    _csvformat = None  # type: ignore[assignment]
try:  # the formatter in Python's stead: an FMU carries this module without it, and writes no results file
    import orjson
except ImportError:  # pragma: no cover - wcfmi itself requires it
    orjson = None  # type: ignore[assignment]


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

_DTYPES = {"Real": np.float64, "Integer": np.int32, "Enumeration": np.int32, "Boolean": np.bool_, "String": object,
           "Float64": np.float64, "Float32": np.float32, "Int8": np.int8, "UInt8": np.uint8, "Int16": np.int16,
           "UInt16": np.uint16, "Int32": np.int32, "UInt32": np.uint32, "Int64": np.int64, "UInt64": np.uint64,
           "Binary": object}
"""The recorded dtype of each FMI 2.0 and 3.0 type, as ``fmpy.simulate_fmu`` records them (a Binary as hex text)."""

TEXT = frozenset({"String", "Binary"})
"""FMI types whose values travel as codes of :data:`STRINGS` (a Binary as its bytes in hex) and are written as text."""

_FAMILIES = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer",
             "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer"}


def family(kind: str) -> str:
    """The FMI 2.0 type an FMI 3.0 type is read and parsed as (``Int8`` -> ``Integer``); others as they are."""
    return _FAMILIES.get(kind, kind)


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
        Unit of every field, by field name (empty where a variable declares none).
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
            if kind in TEXT:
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
        return np.column_stack([[STRINGS.code(str(v)) for v in self.array[name]] if kind in TEXT
                                else self[name] for name, kind in zip(self.names, self.types, strict=True)])

    def __len__(self) -> int:
        return len(self.array)

    def write_csv(self, path: str | Path) -> Path:
        """Write a CSV file that ``fmpy.util.read_csv`` reads by name, its units beside it (:class:`CsvWriter`)."""
        with CsvWriter(path, self.names, self._units(), block=len(self) or 1, types=self.types) as writer:
            rows = self._rows()
            writer.append_rows(rows[:, 0], rows[:, 1:])
        return writer.path

    def write_mat(self, path: str | Path) -> Path:
        """Write a MATLAB file in the dsres layout (:class:`MatWriter`)."""
        with MatWriter(path, self.names, self._units(), block=len(self) or 1, types=self.types,
                       descriptions=[self.descriptions.get(n, "") for n in self.names]) as writer:
            rows = self._rows()
            writer.append_rows(rows[:, 0], rows[:, 1:])
        return writer.path

    def _units(self) -> list[str]:
        return [self.units.get(name, "") for name in self.names]

    @classmethod
    def from_csv(cls, path: str | Path) -> Result:
        """Read a CSV file of :meth:`write_csv` or :class:`CsvWriter`, even a partial one, with its units file.

        A last line cut short (a run killed while writing) is dropped. Files of wcfmi 0.1, whose header carried
        the units (``name [unit]``), are read too. Numbers come back as floats; String columns from the file
        of :func:`strings_path`, where there is one.
        """
        path = Path(path)
        with path.open(encoding="utf-8") as stream:
            first = stream.readline().rstrip("\n")
            header = next(csv.reader([first])) if '"' in first else first.split(",")  # an array's "y[1,2]" is quoted
            lines = [line for line in stream if line.endswith("\n")]
        names, units = [], []
        for item in header:
            name, _, unit = item.strip('"').partition(" [")
            names.append(name.strip())
            units.append(unit.rstrip("]"))
        sidecar = units_path(path)
        if sidecar.is_file():
            known = dict(line.rstrip("\n").rsplit(",", 1) for line in sidecar.open(encoding="utf-8").readlines()[1:])
            units = [known.get(name, unit) for name, unit in zip(names, units, strict=True)]
        rows = [line.split(",") for line in lines]
        values = np.array([[float(x) for x in row] for row in rows if len(row) == len(names)], dtype=np.float64)
        if not names or names[0] != "time":
            raise RecordingError(f"{path}: the first column must be 'time', got {names[:1]}")
        return cls._with_strings(path, values.reshape(-1, len(names)), names, units, ["Real"] * len(names))

    @classmethod
    def from_mat(cls, path: str | Path) -> Result:
        """Read a dsres MATLAB file (:class:`MatWriter`, Dymola's and OpenModelica's), or one of wcfmi 0.1.

        dsres files of the ``binTrans`` and ``binNormal`` kinds are read; the unit from the end of each
        description (``[rad/s]``), the FMI types from ``types`` where the file has them (else all Real). A file of
        wcfmi 0.1 has one variable per field.
        """
        from scipy.io import loadmat

        path = Path(path)
        data = loadmat(path, chars_as_strings=False)
        if "Aclass" not in data:
            return cls._from_mat_01(path)
        aclass = ["".join(row).rstrip() for row in np.asarray(data["Aclass"]).tolist()]
        normal = len(aclass) > 3 and aclass[3] == "binNormal"

        def matrix(key: str) -> NDArray[Any]:
            return np.asarray(data[key]).T if normal else np.asarray(data[key])

        names, notes = _v4_texts(matrix("name")), _v4_texts(matrix("description"))
        info = matrix("dataInfo")
        if not names or names[0] != "time":
            raise RecordingError(f"{path}: the first variable must be 'time', got {names[:1]}")
        trajectory = np.asarray(matrix("data_2"), dtype=np.float64)
        columns = []
        for i in range(len(names)):
            block, at = int(info[0, i]), int(info[1, i])
            source = trajectory if block in (0, 2) else np.asarray(matrix("data_1"), dtype=np.float64)
            column = source[abs(at) - 1] * (1.0 if at > 0 else -1.0)
            columns.append(column if block != 1 else np.full(trajectory.shape[1], column[0]))
        units = [_unit_of(note) for note in notes]
        types = _v4_texts(matrix("types")) if "types" in data else ["Real"] * len(names)
        values = np.column_stack(columns) if columns else np.zeros((0, 0))
        return cls._with_strings(path, values, names, units, types)

    @classmethod
    def _with_strings(cls, path: Path, values: NDArray[np.float64], names: list[str], units: list[str],
                      types: list[str]) -> Result:
        """The result of a file's numbers (``time`` first) and of the String columns beside it, if any."""
        texts = strings_path(path)
        if texts.is_file():
            with texts.open(newline="", encoding="utf-8") as stream:
                table = list(csv.reader(stream))
            count = min(len(values), len(table) - 1)  # a run killed while writing: the rows both files have
            values = np.column_stack([values[:count]] + [[STRINGS.code(row[j]) for row in table[1:count + 1]]
                                                          for j in range(1, len(table[0]))])
            names, units = names + table[0][1:], units + [""] * (len(table[0]) - 1)
            types = types + ["String"] * (len(table[0]) - 1)
        return cls.from_rows(values[:, 0], names[1:], values[:, 1:], units[1:], types=types[1:])

    @classmethod
    def _from_mat_01(cls, path: Path) -> Result:
        """A MATLAB file of wcfmi 0.1: one column vector per field, ``names``, ``units`` and ``types`` beside."""
        from scipy.io import loadmat

        data = loadmat(path)
        names = [str(np.ravel(n)[0]) if np.size(n) else "" for n in data["names"].ravel()]
        units = [str(np.ravel(u)[0]) if np.size(u) else "" for u in data["units"].ravel()]
        if not names or names[0] != "time":
            raise RecordingError(f"{path}: the first field must be 'time', got {names[:1]}")
        types = [str(np.ravel(t)[0]) for t in data["types"].ravel()] if "types" in data else ["Real"] * len(names)
        columns = [np.array([STRINGS.code(str(np.ravel(v)[0]) if np.size(v) else "")
                             for v in data[mat_name(n)].ravel()]) if kind in TEXT
                   else np.asarray(data[mat_name(n)], dtype=np.float64).ravel()
                   for n, kind in zip(names, types, strict=True)]
        rows = np.column_stack(columns[1:]) if len(columns) > 1 else np.zeros((len(columns[0]), 0))
        return cls.from_rows(columns[0], names[1:], rows, units[1:], types=types[1:])


def _unit_of(description: str) -> str:
    """The unit at the end of a dsres description, ``Angular velocity [rad/s]`` → ``rad/s`` (else empty)."""
    text = description.rstrip()
    return text[text.rindex("[") + 1:-1] if text.endswith("]") and "[" in text else ""


def mat_name(name: str) -> str:
    """The MATLAB variable of a field in files of wcfmi 0.1 (one variable per field): dots as underscores."""
    return name.replace(".", "_")


def units_path(csv: str | Path) -> Path:
    """The units file beside a results CSV: ``run.csv`` → ``run.units.csv`` (columns ``name,unit``)."""
    csv = Path(csv)
    return csv.with_name(f"{csv.stem}.units.csv")


def strings_path(path: str | Path) -> Path:
    """The String columns beside a results file: ``run.csv`` → ``run.strings.csv`` (``time``, then quoted texts)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.strings.csv")


def written_files(path: str | Path) -> list[Path]:
    """Every file a writer to ``path`` (:class:`CsvWriter`, :class:`MatWriter`) may create."""
    path = Path(path)
    return [path, units_path(path), strings_path(path)] if path.suffix.lower() == ".csv" else [path,
                                                                                              strings_path(path)]


# --- formatting --------------------------------------------------------------------------------------------------

INTEGRAL = frozenset({"Integer", "Enumeration", "Boolean", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                      "Int64", "UInt64"})
"""FMI types whose values are whole numbers: a CSV writes them as integers (``7``, not ``7.0``)."""

_COMMA, _NEWLINE = ord(","), ord("\n")
_WHOLE = 1e15
"""Magnitude below which orjson writes a whole double as digits and ``.0`` (past it: exponent form)."""


def format_rows(rows: NDArray[np.float64], integral: NDArray[np.bool_] | None = None) -> bytes:
    """CSV lines of ``rows``: each value the shortest decimal that reads back to the same double, whole ones whole.

    ``0.003``, not ``0.0030000000000000001``; the columns where ``integral`` is true as ``7``, not ``7.0``.
    The C++ formatter (``wcfmi._csvformat``, built by setup.py) formats a whole block with the GIL released, so the
    writer thread does not hold back the stepping loop, and writes every value as ``repr`` does (``1e-05``,
    ``1.5e+16``, ``inf``). Where it is not built, orjson formats the block in one call, the GIL held: the same
    digits, small magnitudes spelled otherwise (``0.00001`` and ``1e-7`` for ``1e-05`` and ``1e-07``); every row's
    last comma becomes a newline, and the integral columns' values lose their ``.0``, by index arithmetic on the
    bytes. A block that neither holds (orjson: inf, nan, integral columns with something else than whole numbers;
    both: an integral column's whole number of 2**63 or more) is formatted by ``repr``, value by value (as is every
    block where neither is installed: inside an FMU, which carries this module but writes no file).
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    if not len(rows):
        return b""
    if _csvformat is not None:
        text = _csvformat.format_block(rows, None if integral is None else np.ascontiguousarray(integral, np.bool_))
        if text is not None:
            return text
    whole = None if integral is None or not integral.any() else rows[:, integral]
    if orjson is None or not np.isfinite(rows).all() or (whole is not None and not (
            (np.abs(whole) < _WHOLE).all() and (whole == np.trunc(whole)).all())):
        return _format_each(rows, integral)
    return _format_orjson(rows, integral, whole is not None)


def _format_orjson(rows: NDArray[np.float64], integral: NDArray[np.bool_] | None, whole: bool) -> bytes:
    """:func:`format_rows` by orjson: a finite block, its integral columns (if ``whole``) whole below 1e15."""
    n, m = rows.shape
    text = orjson.dumps(rows.reshape(-1), option=orjson.OPT_SERIALIZE_NUMPY)  # [v,v,...,v]
    out = np.frombuffer(text, dtype=np.uint8)[1:].copy()
    ends = np.append(np.flatnonzero(out == _COMMA), len(out) - 1)  # the comma (or the "]") after each value
    out[ends[m - 1::m]] = _NEWLINE  # after each row's last
    if not whole or integral is None:
        return bytes(out.tobytes())
    keep = np.ones(len(out), dtype=np.bool_)
    at = ends.reshape(n, m)[:, integral].ravel()
    keep[at - 1] = keep[at - 2] = False  # "7.0" -> "7"
    return bytes(out[keep].tobytes())


def _format_each(rows: NDArray[np.float64], integral: NDArray[np.bool_] | None) -> bytes:
    """:func:`format_rows` by ``repr``, value by value (``inf``, ``nan`` as Python writes them)."""
    cells: list[list[float | int]] = rows.tolist()
    at = [] if integral is None else np.flatnonzero(integral).tolist()
    for row in cells:
        for j in at:
            value = row[j]
            if isinstance(value, float) and value.is_integer():
                row[j] = int(value)
    return "".join(",".join(map(repr, row)) + "\n" for row in cells).encode()


# --- writing -----------------------------------------------------------------------------------------------------

class Worker:
    """A thread that hands each block it is given to ``write``: the stepping loop waits on no formatting nor disk.

    Each block waits for its :class:`~wcfmi.pacing.IdleTurn` first: in a paced run, the cycle's sleep.

    The loop waits only when ``depth`` blocks are queued (the writer cannot keep up).

    An error of ``write`` is kept and raised by the next :meth:`put`, :meth:`wait` or :meth:`close` (the blocks
    after it are dropped); ``done`` gets every block once it is written, for reuse.
    """

    def __init__(self, write: Callable[[NDArray[np.float64]], None], done: Callable[[NDArray[np.float64]], None],
                 *, name: str, depth: int = 8, failed: str = "writing the results failed") -> None:
        self._write, self._done, self._failed = write, done, failed
        self._queue: queue.Queue[NDArray[np.float64] | None] = queue.Queue(maxsize=depth)
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name=f"wcfmi {name}", daemon=True)
        self._turn = idle_turn(self._thread)
        self._thread.start()
        self._turn.native_id = self._thread.native_id

    def _drain(self) -> None:
        turn = self._turn
        while True:
            block = self._queue.get()
            try:
                if block is None:
                    turn.close()
                    return
                if self.error is None:
                    turn.wait()  # a paced cycle's sleep: the GIL is free (wcfmi.pacing)
                    self._write(block)
                    self._done(block)
            except BaseException as err:  # raised again on the caller's thread
                self.error = err
            finally:
                self._queue.task_done()

    def put(self, block: NDArray[np.float64]) -> None:
        """Queue ``block`` to be written."""
        self._check()
        self._queue.put(block)

    def wait(self) -> None:
        """Return once every queued block is written."""
        self._queue.join()
        self._check()

    def close(self) -> None:
        """Write what is queued, end the thread (idempotent)."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self._check()

    def _check(self) -> None:
        if self.error is not None:
            raise RecordingError(f"{self._failed}: {self.error}") from self.error


_Writer = TypeVar("_Writer", bound="_BlockWriter")


class Blocks:
    """Rows appended one at a time or in blocks, handed to :meth:`_write` in blocks of ``block`` rows.

    :meth:`_write` runs on a worker thread (:class:`Worker`); a few blocks are held, however long the run, and
    their buffers are reused (nothing allocated in the stepping loop once the run has warmed up).
    """

    def __init__(self, columns: int, block: int, name: str, *, failed: str = "writing the results failed") -> None:
        self._size, self._columns = max(int(block), 1), columns
        self._spare: queue.SimpleQueue[NDArray[np.float64]] = queue.SimpleQueue()
        self._buffer = self._empty()
        self._count = 0
        self.rows = 0
        self._worker = Worker(self._write, self._recycle, name=name, failed=failed)

    def _recycle(self, block: NDArray[np.float64]) -> None:
        """A written block's buffer, for the next block (a whole one: a last partial block is a copy)."""
        if len(block) == self._size:
            self._spare.put(block)

    def _empty(self) -> NDArray[np.float64]:
        try:
            return self._spare.get_nowait()
        except queue.Empty:
            return np.empty((self._size, self._columns))

    def append(self, row: ArrayLike) -> None:
        """Add one row (``time`` first)."""
        self._buffer[self._count] = row
        self._count += 1
        if self._count == self._size:
            self.hand()

    def append_rows(self, times: NDArray[np.float64], values: NDArray[np.float64]) -> None:
        """Add several rows at once: the points at ``times``, one row of ``values`` each (without the time)."""
        done = 0
        while done < len(times):
            n = min(len(times) - done, self._size - self._count)
            self._buffer[self._count:self._count + n, 0] = times[done:done + n]
            self._buffer[self._count:self._count + n, 1:] = values[done:done + n]
            self._count += n
            done += n
            if self._count == self._size:
                self.hand()

    def hand(self) -> None:
        """Queue the buffered rows for writing (a full block whole: its buffer comes back when written)."""
        if not self._count:
            return
        block = self._buffer if self._count == self._size else self._buffer[: self._count].copy()
        self.rows += self._count
        self._worker.put(block)
        if block is self._buffer:
            self._buffer = self._empty()
        self._count = 0

    def flush(self) -> None:
        """Write out every row appended so far, and return once it is on the disk."""
        self.hand()
        self._worker.wait()

    def close(self) -> None:
        """Hand over what is left and end the worker thread; raise what a block's :meth:`_write` raised."""
        try:
            self.hand()
        finally:
            self._worker.close()  # raises a failed write, after the thread ended

    def _write(self, block: NDArray[np.float64]) -> None:
        raise NotImplementedError


class _BlockWriter(Blocks):
    """:class:`Blocks` written to a file.

    A subclass opens ``_file`` (and ``_strings``, the String columns' file, or None).
    """

    _file: BinaryIO
    _strings: _Strings | None

    def close(self) -> None:
        """Write what is left, end the writer thread and close the file(s) (idempotent)."""
        if self._file.closed:
            return
        try:
            super().close()
        finally:
            self._last()
            self._file.close()
            if self._strings is not None:
                self._strings.close()

    def _last(self) -> None:
        """What the file gets after the last block, before it closes (nothing but in a subclass)."""

    def __enter__(self: _Writer) -> _Writer:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class _Strings:
    """The String columns of a results file, in their own CSV beside it (:func:`strings_path`)."""

    def __init__(self, path: Path, names: Sequence[str], at: Sequence[int]) -> None:
        self.at = list(at)
        self._file = strings_path(path).open("w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._file, quoting=csv.QUOTE_NONNUMERIC)
        self._csv.writerow([names[0], *(names[j] for j in self.at)])

    def write(self, block: NDArray[np.float64]) -> None:
        self._csv.writerows([row[0], *(STRINGS.text(code) for code in row[self.at].tolist())] for row in block)
        self._file.flush()

    def close(self) -> None:
        self._file.close()


GIL_VALUES = 1024
"""Values a CSV writer formats in one call. orjson and numpy's whole-array steps hold the GIL through a call, and
the paced cycle waits for it: formatting a block of 256 rows of 58 columns took 1-2 ms on a loaded machine, and
9 of the 17 stalls over 1 ms of a paced 30 s native run (3-6 ms each) fell on such a block's formatting; 1024
values (17 rows) take about 0.1 ms there, within the GIL switch interval of a paced run."""


class CsvWriter(_BlockWriter):
    """A CSV file written as the run goes, as fmpy writes and reads them, and its units in a second file.

    The header is the column names (``time`` first), so that ``fmpy.util.read_csv`` reads the file by name;
    every value is written as the shortest decimal that reads back to the same double (``0.003``, not
    ``0.0030000000000000001``), Integers, Enumerations and Booleans as integers (:func:`format_rows`). The units
    go to :func:`units_path` (``name,unit`` per column, empty where a variable has none), written first. String
    columns (``types``) go to :func:`strings_path` instead, as quoted texts after the time.

    Parameters
    ----------
    path
        The file (parent folders created, an existing file replaced).
    names, units
        Column names (``time`` first) and units.
    types
        The FMI type of every column (all Real if empty); String values in the rows are codes of :data:`STRINGS`.
    block
        Rows formatted and written at once, on a writer thread: a process killed outright loses the rows not yet
        written (at most some ten blocks); :meth:`flush` waits until they are, :meth:`close` (also on an error)
        writes the rest.
    """

    def __init__(self, path: str | Path, names: Sequence[str], units: Sequence[str], *, block: int = 1000,
                 types: Sequence[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        kinds = list(types) or ["Real"] * len(names)
        numbers = [j for j, kind in enumerate(kinds) if kind not in TEXT]
        self._numbers = None if len(numbers) == len(kinds) else np.array(numbers, dtype=np.intp)
        self._integral = np.array([kinds[j] in INTEGRAL for j in numbers], dtype=np.bool_)
        units_path(self.path).write_text("name,unit\n" + "".join(
            f"{names[j]},{units[j]}\n" for j in numbers), encoding="utf-8")
        self._file = self.path.open("wb")
        self._file.write((",".join(f'"{names[j]}"' if "," in names[j] else names[j] for j in numbers) + "\n").encode())
        self._file.flush()
        texts = [j for j, kind in enumerate(kinds) if kind in TEXT]
        self._strings = _Strings(self.path, names, texts) if texts else None
        super().__init__(len(names), block, f"writer {self.path.name}")

    def _write(self, block: NDArray[np.float64]) -> None:
        """Format and write a block: in C with the GIL released throughout, else in Python.

        (The C formatter writes to the file descriptor: the file's buffer is empty, flushed after every write.) The
        Python formatters hold the GIL through a call: :data:`GIL_VALUES` values at a time, so the stepping loop
        waits at most about 0.1 ms for it.
        """
        numbers = block if self._numbers is None else block[:, self._numbers]
        if _csvformat is None or not _csvformat.write_block(self._file.fileno(), np.ascontiguousarray(numbers),
                                                            self._integral):
            step = max(1, GIL_VALUES // max(1, numbers.shape[1]))
            for start in range(0, len(numbers), step):
                self._file.write(format_rows(numbers[start:start + step], self._integral))
            self._file.flush()
        if self._strings is not None:
            self._strings.write(block)


# --- dsres .mat ---------------------------------------------------------------------------------------------------

_V4_DOUBLE, _V4_INT32, _V4_TEXT = 0, 20, 51
"""MAT v4 type codes (little endian): float64 numbers, int32 numbers, uint8 text."""


def _v4_header(name: str, kind: int, rows: int, columns: int) -> bytes:
    return struct.pack("<5i", kind, rows, columns, 0, len(name) + 1) + name.encode("ascii") + b"\0"


def _v4_text(name: str, texts: Sequence[str]) -> bytes:
    """A MAT v4 char matrix holding one text per column (the dsres ``binTrans`` form), blank padded."""
    data = [t.encode("utf-8") for t in texts]
    width = max([len(d) for d in data] + [1])
    return _v4_header(name, _V4_TEXT, width, len(data)) + b"".join(d.ljust(width) for d in data)


class MatWriter(_BlockWriter):
    """A MATLAB file in the dsres layout that Dymola, OpenModelica and OMSimulator write, written as the run goes.

    A MAT v4 file of six matrices: ``Aclass`` (``Atrajectory``, ``1.1``, ``binTrans``), ``name`` and
    ``description`` (one text per variable; the unit in brackets, ``[rad/s]``, as Dymola writes it),
    ``dataInfo`` (where each variable is: ``time`` the abscissa, every other one a row of ``data_2``),
    ``data_1`` (the first and last time) and ``data_2``, one column per point (time first), appended as the
    blocks come, its column count and ``data_1`` set after each block. ``types`` as for :class:`CsvWriter`: the FMI
    types follow in a seventh matrix, ``types``, that dsres readers pass over; String columns go beside, as in
    a CSV (:func:`strings_path`). A run killed outright leaves a file of every block written, without ``types``.
    """

    def __init__(self, path: str | Path, names: Sequence[str], units: Sequence[str], *, block: int = 1000,
                 types: Sequence[str] = (), descriptions: Sequence[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        kinds = list(types) or ["Real"] * len(names)
        numbers = [j for j, kind in enumerate(kinds) if kind not in TEXT]
        self._numbers = None if len(numbers) == len(kinds) else np.array(numbers, dtype=np.intp)
        self._kinds = [kinds[j] for j in numbers]
        described = list(descriptions) + [""] * (len(names) - len(descriptions))
        notes = [f"{described[j]} [{units[j]}]".strip() if units[j] else described[j] for j in numbers]
        info = np.zeros((len(numbers), 4), dtype="<i4")
        info[:, 0], info[:, 1], info[:, 3] = 2, np.arange(1, len(numbers) + 1), -1
        info[0, 0] = 0  # time: the abscissa
        self._file = self.path.open("wb")
        self._file.write(_aclass())
        self._file.write(_v4_text("name", [names[j] for j in numbers]))
        self._file.write(_v4_text("description", notes))
        self._file.write(_v4_header("dataInfo", _V4_INT32, 4, len(numbers)) + info.tobytes())
        self._file.write(_v4_header("data_1", _V4_DOUBLE, 1, 2))
        self._span_at = self._file.tell()
        self._file.write(np.zeros(2).tobytes())
        self._columns_at = self._file.tell() + 8
        self._file.write(_v4_header("data_2", _V4_DOUBLE, len(numbers), 0))
        self._file.flush()
        texts = [j for j, kind in enumerate(kinds) if kind in TEXT]
        self._strings = _Strings(self.path, names, texts) if texts else None
        self._written, self._span = 0, np.zeros(2)
        super().__init__(len(names), block, f"writer {self.path.name}")

    def _write(self, block: NDArray[np.float64]) -> None:
        numbers = block if self._numbers is None else block[:, self._numbers]
        self._file.write(np.ascontiguousarray(numbers, dtype="<f8").tobytes())  # a row: one column of data_2
        if not self._written:
            self._span[0] = float(block[0, 0])
        self._span[1] = float(block[-1, 0])
        self._written += len(block)
        end = self._file.tell()  # the point count and time span so far: a run killed outright leaves a file
        self._file.seek(self._span_at)
        self._file.write(self._span.astype("<f8").tobytes())
        self._file.seek(self._columns_at)
        self._file.write(struct.pack("<i", self._written))
        self._file.seek(end)
        self._file.flush()
        if self._strings is not None:
            self._strings.write(block)

    def _last(self) -> None:
        """The types, after the last block."""
        self._file.write(_v4_text("types", self._kinds))


def _aclass() -> bytes:
    """The dsres ``Aclass``: four texts as the rows of a char matrix (MAT v4 stores it column by column)."""
    rows = [t.encode("ascii").ljust(11) for t in ("Atrajectory", "1.1", " ", "binTrans")]
    return _v4_header("Aclass", _V4_TEXT, 4, 11) + bytes(rows[i][j] for j in range(11) for i in range(4))


def _v4_texts(matrix: NDArray[Any]) -> list[str]:
    """The texts of a dsres char matrix read by scipy (``binTrans``: one per column), blanks stripped."""
    return ["".join(column).rstrip() for column in np.asarray(matrix).T.tolist()]
