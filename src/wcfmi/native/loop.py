"""The master's stepping loop in C (``c/wcfmi_loop.c``) for a system whose FMUs are all native: blocks of steps.

:class:`wcfmi.master.execution.Execution` hands a run to :class:`Block` when every component is an FMU with a
native binary (not pythonfmu's), every input is a Real and every output a Real or a Boolean, and nothing needs
the Python side between two steps: only manipulators whose values are functions of the step and its time
(``ahead = True``: Scenario, Table, Fault; asked ahead for a block's steps), no pacing but as fast as possible.
One call then runs up to :data:`BLOCK` communication steps with the FMUs' own ``fmi2*`` functions on the
components' buffers, the connections as index arrays, and writes the outputs after each step into a block of
rows that the observers see afterwards, point by point. The calls and their order are those of the Python
loop, so the results are bit for bit the same (``tests/test_native_loop.py``).

The library is compiled once per version of its source into the user's cache (``$XDG_CACHE_HOME/wcfmi``, else
``~/.cache/wcfmi``); without a C compiler there is no block loop and the execution steps in Python.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wcfmi.native import C_SOURCES
from wcfmi.native.kernel import CFLAGS

logger = logging.getLogger(__name__)

SOURCE = C_SOURCES / "wcfmi_loop.c"
BLOCK = 1024
"""Communication steps per call at most: control comes back to Python between blocks (stop, progress)."""
FUNCTIONS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2GetBoolean")
"""The FMI function that failed, by the code the C loop gives."""

_P = ctypes.c_ssize_t
_UINT_P, _INDEX_P, _DOUBLE_P = ctypes.POINTER(ctypes.c_uint), ctypes.POINTER(_P), ctypes.POINTER(ctypes.c_double)


class _Unit(ctypes.Structure):
    _fields_ = [("instance", ctypes.c_void_p), ("set_real", ctypes.c_void_p), ("do_step", ctypes.c_void_p),
                ("get_real", ctypes.c_void_p), ("get_boolean", ctypes.c_void_p),
                ("n_in", ctypes.c_size_t), ("in_vr", _UINT_P), ("gather", _INDEX_P), ("inputs", _DOUBLE_P),
                ("n_real", ctypes.c_size_t), ("real_vr", _UINT_P), ("real_at", _INDEX_P), ("reals", _DOUBLE_P),
                ("n_bool", ctypes.c_size_t), ("bool_vr", _UINT_P), ("bool_at", _INDEX_P),
                ("bools", ctypes.POINTER(ctypes.c_int))]


class _Overrides(ctypes.Structure):
    _fields_ = [("first", _INDEX_P), ("unit", _INDEX_P), ("input", _INDEX_P), ("value", _DOUBLE_P)]


class _Stop(ctypes.Structure):
    _fields_ = [("unit", ctypes.c_long), ("status", ctypes.c_int), ("function", ctypes.c_int),
                ("nonfinite", ctypes.c_int)]


def _cache() -> Path:
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "wcfmi"


@functools.cache
def library() -> Any:
    """The compiled loop (``ctypes.CDLL``), built into the cache if missing; ``None`` without a C compiler."""
    source = SOURCE.read_bytes()
    digest = hashlib.sha256(source + " ".join(CFLAGS).encode()).hexdigest()[:16]
    path = _cache() / f"wcfmi_loop-{digest}.so"
    if not path.is_file():
        cc = shutil.which("cc")
        if cc is None:
            logger.info("no C compiler (cc): the native FMUs are stepped from Python, one call per step")
            return None
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            built = Path(tmp) / path.name
            done = subprocess.run([cc, *CFLAGS, "-shared", str(SOURCE), "-o", str(built), "-lm"],
                                  capture_output=True, text=True, check=False)
            if done.returncode:
                logger.warning("%s does not compile (%s); stepping from Python", SOURCE, done.stderr.strip())
                return None
            os.replace(built, path)  # atomic: another process may build it at the same time
    lib = ctypes.CDLL(str(path))
    lib.wc_run_block.restype = ctypes.c_long
    lib.wc_run_block.argtypes = [ctypes.POINTER(_Unit), ctypes.c_size_t, _DOUBLE_P, _DOUBLE_P, ctypes.c_size_t,
                                 ctypes.c_size_t, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_long,
                                 ctypes.c_long, ctypes.POINTER(_Overrides), _DOUBLE_P, ctypes.POINTER(_Stop)]
    return lib


def _address(function: Any) -> int | None:
    return ctypes.cast(function, ctypes.c_void_p).value


def _array(kind: Any, values: Sequence[int]) -> Any:
    return (kind * max(len(values), 1))(*values)


class Block:
    """Blocks of steps of components in C, each given by its ``native_unit()`` and its ``gather`` indices.

    Each gathers its inputs from ``y`` (Gauss-Seidel) or from ``previous`` (Jacobi) and writes its outputs
    into ``y``, as :meth:`wcfmi.master.execution.Execution._loop` does.
    """

    def __init__(self, lib: Any, units: list[dict[str, Any]], y: NDArray[np.float64], previous: NDArray[np.float64],
                 n_out: int, jacobi: bool) -> None:
        self._lib, self._y, self._previous = lib, y, previous
        self._keep: list[Any] = []  # the ctypes arrays the structs point into
        self._units = (_Unit * len(units))()
        for slot, u in zip(self._units, units, strict=True):
            inputs: NDArray[np.float64] = u["inputs"]
            arrays = {"in_vr": _array(ctypes.c_uint, u["in_vr"]), "gather": _array(_P, u["gather"]),
                      "real_vr": _array(ctypes.c_uint, u["real_vr"]), "real_at": _array(_P, u["real_at"]),
                      "reals": (ctypes.c_double * max(len(u["real_vr"]), 1))(),
                      "bool_vr": _array(ctypes.c_uint, u["bool_vr"]), "bool_at": _array(_P, u["bool_at"]),
                      "bools": (ctypes.c_int * max(len(u["bool_vr"]), 1))()}
            self._keep.append(arrays)
            for field, value in arrays.items():
                setattr(slot, field, ctypes.cast(value, dict(slot._fields_)[field]))
            slot.instance = u["instance"]
            for field in ("set_real", "do_step", "get_real", "get_boolean"):
                setattr(slot, field, _address(u[field]))
            slot.inputs = inputs.ctypes.data_as(_DOUBLE_P)
            self._keep.append(inputs)
            slot.n_in, slot.n_real, slot.n_bool = len(u["in_vr"]), len(u["real_vr"]), len(u["bool_vr"])
        self.n_out, self.jacobi = n_out, int(jacobi)
        self.rows = np.empty((BLOCK, n_out))
        self._stop = _Stop()
        self._none = _Overrides()
        self._pointers = (y.ctypes.data_as(_DOUBLE_P), previous.ctypes.data_as(_DOUBLE_P),
                          self.rows.ctypes.data_as(_DOUBLE_P))

    def run(self, t0: float, h: float, k: int, n: int,
            overrides: tuple[list[int], list[int], list[int], list[float]] | None = None,
            ) -> tuple[int, int | None, int, str, bool]:
        """Steps ``k .. k + n - 1`` (n <= BLOCK); the outputs after each step done are in :attr:`rows`.

        ``overrides``: (for each step and one more, the offset of its first entry; then by entry: the unit, its
        input's index, the value), the inputs that manipulators set after the connections, in their order.
        Returns (steps done, the failed unit or None, its status, the FMI function, whether the last step done
        left an output non-finite).
        """
        y, previous, rows = self._pointers
        stop, over = self._stop, self._none
        if overrides is not None:
            arrays = (*(np.array(a, dtype=np.intp) for a in overrides[:3]), np.array(overrides[3], dtype=np.float64))
            over = _Overrides(*(a.ctypes.data_as(_DOUBLE_P if a.dtype == np.float64 else _INDEX_P) for a in arrays))
        done = self._lib.wc_run_block(self._units, len(self._units), y, previous, self._y.size, self.n_out,
                                      self.jacobi, t0, h, k, n, ctypes.byref(over), rows, ctypes.byref(stop))
        failed = None if stop.unit < 0 else int(stop.unit)
        return int(done), failed, int(stop.status), FUNCTIONS[stop.function], bool(stop.nonfinite)
