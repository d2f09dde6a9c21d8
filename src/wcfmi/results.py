"""Results as fmpy users know them: a structured numpy array, ``time`` first, with units kept beside it."""

from __future__ import annotations

import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import DefinitionError, RecordingError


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
    ) -> Result:
        """Build a result from a time vector and one row of values per time."""
        time = np.asarray(time, dtype=np.float64)
        values = np.asarray(rows, dtype=np.float64).reshape(len(time), len(names))
        dtype = np.dtype([("time", np.float64)] + [(name, np.float64) for name in names])
        array = np.empty(len(time), dtype=dtype)
        array["time"] = time
        for j, name in enumerate(names):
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

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        """Column ``name`` as a float array."""
        return np.asarray(self.array[name], dtype=np.float64)

    def __len__(self) -> int:
        return len(self.array)

    def write_csv(self, path: str | Path) -> Path:
        """Write a CSV file that ``fmpy.util.read_csv`` reads by name, its units beside it (:class:`CsvWriter`)."""
        writer = CsvWriter(path, self.names, [self.units.get(name, "") for name in self.names], block=len(self) or 1)
        with writer:
            for row in np.column_stack([self[name] for name in self.names]):
                writer.append(row)
        return writer.path

    def write_mat(self, path: str | Path) -> Path:
        """Write a MATLAB file (:func:`write_mat`)."""
        return write_mat(path, self.names, [self.units.get(n, "") for n in self.names],
                         {name: self[name] for name in self.names})

    @classmethod
    def from_csv(cls, path: str | Path) -> Result:
        """Read a CSV file of :meth:`write_csv` or :class:`CsvWriter`, even a partial one, with its units file.

        A last line cut short (a run killed while writing) is dropped. Files of wcfmi 0.1, whose header carried
        the units (``name [unit]``), are read too.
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
        return cls.from_rows(values[:, 0], names[1:], values[:, 1:], units[1:])

    @classmethod
    def from_mat(cls, path: str | Path) -> Result:
        """Read a MATLAB file of :func:`write_mat` (:meth:`write_mat`, :class:`MatWriter`)."""
        from scipy.io import loadmat

        data = loadmat(Path(path))
        names = [str(np.ravel(n)[0]) if np.size(n) else "" for n in data["names"].ravel()]
        units = [str(np.ravel(u)[0]) if np.size(u) else "" for u in data["units"].ravel()]
        if not names or names[0] != "time":
            raise RecordingError(f"{path}: the first field must be 'time', got {names[:1]}")
        columns = [np.asarray(data[mat_name(n)], dtype=np.float64).ravel() for n in names]
        rows = np.column_stack(columns[1:]) if len(columns) > 1 else np.zeros((len(columns[0]), 0))
        return cls.from_rows(columns[0], names[1:], rows, units[1:])


def mat_name(name: str) -> str:
    """A MATLAB variable name for a result field: ``chair.omega_L`` → ``chair_omega_L``."""
    return name.replace(".", "_")


def write_mat(path: str | Path, names: Sequence[str], units: Sequence[str],
              columns: Mapping[str, ArrayLike | Callable[[], ArrayLike]]) -> Path:
    """Write a MATLAB (v5) file with scipy.

    One column vector per field (dots as underscores), plus ``names`` and ``units``, cell arrays giving each
    field's dotted name and unit in order.

    A column may be given as a function that returns it: it is then loaded, written and released one at a
    time (scipy appends each variable to the open file), so a long table is never in memory at once.
    """
    from scipy.io import savemat

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as stream:
        savemat(stream, {"names": np.array(list(names), dtype=object), "units": np.array(list(units), dtype=object)},
                do_compression=False, oned_as="column")
        for name in names:
            column = columns[name]
            values = column() if callable(column) else column
            savemat(stream, {mat_name(name): np.asarray(values, dtype=np.float64).reshape(-1, 1)},
                    do_compression=False, oned_as="column")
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


class CsvWriter(_BlockWriter):
    """A CSV file written as the run goes, as fmpy writes and reads them, and its units in a second file.

    The header is the column names (``time`` first), so that ``fmpy.util.read_csv`` reads the file by name;
    every value is written as the shortest decimal that reads back to the same double (``0.003``, not
    ``0.0030000000000000001``). The units go to :func:`units_path` (``name,unit`` per column), written first.

    Parameters
    ----------
    path
        The file (parent folders created, an existing file replaced).
    names, units
        Column names (``time`` first) and units.
    block
        Rows kept before they are formatted, written and flushed: a process killed outright loses at most
        that many rows; :meth:`close` (also on an error) writes the rest.
    """

    def __init__(self, path: str | Path, names: Sequence[str], units: Sequence[str], *, block: int = 1000) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        units_path(self.path).write_text("name,unit\n" + "".join(
            f"{n},{u}\n" for n, u in zip(names, units, strict=True)), encoding="utf-8")
        self._file = self.path.open("w", encoding="utf-8")
        self._file.write(",".join(names) + "\n")
        self._file.flush()
        super().__init__(len(names), block)
        self._format = ",".join(["%r"] * len(names)) + "\n"  # repr: the shortest exact decimal

    def _write(self, block: NDArray[np.float64]) -> None:
        self._file.write((self._format * len(block)) % tuple(block.ravel().tolist()))
        self._file.flush()

    def close(self) -> None:
        """Write what is left and close the file (idempotent)."""
        if not self._file.closed:
            self.flush()
            self._file.close()

    def __enter__(self) -> CsvWriter:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class MatWriter(_BlockWriter):
    """A MATLAB file written as the run goes.

    Each column is spooled to its own raw float64 file in the folder ``<path>.spool`` (appended and flushed in
    blocks); :meth:`close` (also after an error) assembles the MAT file of :func:`write_mat` from them one column
    at a time, so a long run never holds its table in memory.
    """

    def __init__(self, path: str | Path, names: Sequence[str], units: Sequence[str], *, block: int = 1000) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.names, self.units = list(names), list(units)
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
        write_mat(self.path, self.names, self.units,
                  {n: partial(np.fromfile, p, dtype=np.float64) for n, p in zip(self.names, paths, strict=True)})
        shutil.rmtree(self.spool, ignore_errors=True)
