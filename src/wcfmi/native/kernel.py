"""A native kernel compiled on its own and called through ctypes: the twin of a Python model, step by step.

This is how a kernel is held against its Python model (the tests' randomized comparison) and timed (``bench/``),
without the FMI wrapper in between. The kernel of the FMU ``Name`` is ``c/<name>.c`` (snake case), whose
descriptor ``wc_<name>_kernel`` follows ``c/wcfmi_kernel.h``; its layout header is generated into the build
folder from the Python FMU's variable table (:mod:`wcfmi.native.layout`).
"""

from __future__ import annotations

import ctypes
import functools
import math
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from wcfmi.errors import NativeBuildError
from wcfmi.fmi.description import Value
from wcfmi.native import C_SOURCES
from wcfmi.native.layout import Layout, header

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-Werror", "-fno-fast-math", "-ffp-contract=off")
"""Strict C99, warnings as errors, and IEEE arithmetic as Python's: no fused multiply-add, no fast math, so that a
kernel that does the Python model's operations in its order gives its numbers."""

_D = ctypes.POINTER(ctypes.c_double)


class _Kernel(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("n_params", ctypes.c_size_t), ("n_state", ctypes.c_size_t),
                ("n_inputs", ctypes.c_size_t), ("n_outputs", ctypes.c_size_t), ("derived_size", ctypes.c_size_t),
                ("setup", ctypes.CFUNCTYPE(ctypes.c_int, _D, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t)),
                ("init", ctypes.CFUNCTYPE(None, _D, ctypes.c_void_p, _D, _D)),
                ("advance", ctypes.CFUNCTYPE(ctypes.c_int, _D, ctypes.c_void_p, _D, _D, ctypes.c_double,
                                             ctypes.c_char_p, ctypes.c_size_t)),
                ("outputs", ctypes.CFUNCTYPE(None, _D, ctypes.c_void_p, _D, _D)),
                ("advance_at", ctypes.CFUNCTYPE(ctypes.c_int, _D, ctypes.c_void_p, _D, _D, ctypes.c_double,
                                                ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t)),
                ("load", ctypes.CFUNCTYPE(ctypes.c_int, _D, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p,
                                          ctypes.c_size_t)),
                ("n_continuous", ctypes.c_size_t), ("n_indicators", ctypes.c_size_t),
                ("derivatives", ctypes.CFUNCTYPE(ctypes.c_int, _D, ctypes.c_void_p, _D, _D, _D, ctypes.c_char_p,
                                                 ctypes.c_size_t)),
                ("indicators", ctypes.CFUNCTYPE(None, _D, ctypes.c_void_p, _D, _D, _D))]


def kernel_sources(layout: Layout) -> list[Path]:
    """The C files of a kernel: ``c/<name>.c`` and any ``c/<name>_*.c`` beside it."""
    stem = layout.prefix[len("wc_"):]
    main = C_SOURCES / f"{stem}.c"
    if not main.is_file():
        raise NativeBuildError(f"{layout.name}: no native kernel {main}")
    return [main, *sorted(C_SOURCES.glob(f"{stem}_*.c"))]


def compile_kernel(layout: Layout, folder: Path, *, cc: str = "cc", flags: Sequence[str] = CFLAGS) -> Path:
    """Write the layout header into ``folder`` and compile the kernel into a shared library there."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{layout.name}_layout.h").write_text(header(layout), encoding="utf-8")
    library = folder / f"lib{layout.prefix}.so"
    command = [cc, *flags, "-shared", f"-I{folder}", f"-I{C_SOURCES}",
               *map(str, kernel_sources(layout)), "-o", str(library), "-lm"]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode:
        raise NativeBuildError(f"{layout.name}: the kernel does not compile ({' '.join(command)}):\n{done.stderr}")
    return library


def kernel_counts(layout: Layout) -> tuple[int, int]:
    """Model Exchange: the kernel's numbers of continuous states and event indicators (0, 0: not continuous)."""
    with tempfile.TemporaryDirectory(prefix="wcfmi_kernel_") as tmp:
        kernel = _Kernel.in_dll(ctypes.CDLL(str(compile_kernel(layout, Path(tmp)))), f"{layout.prefix}_kernel")
        return int(kernel.n_continuous), int(kernel.n_indicators)


def param_vector(layout: Layout, values: Mapping[str, Value]) -> list[float]:
    """The params struct of ``layout`` for parameter values by name (a Python FMU's ``parameter_values()``).

    A String parameter with choices becomes the index of its value; a missing field or a value that is not one
    of the choices raises :class:`NativeBuildError`.
    """
    vector = []
    for variable in layout.params:
        if variable.name not in values:
            raise NativeBuildError(f"{layout.name}: no value for parameter {variable.name}")
        value = values[variable.name]
        if variable.name in layout.choices:
            options = layout.choices[variable.name]
            if value not in options:
                raise NativeBuildError(f"{layout.name}: {variable.name} = {value!r} is not one of {options}")
            vector.append(float(options.index(str(value))))
        else:
            vector.append(float(value))
    return vector


class KernelLibrary:
    """One kernel, compiled, with its parameters set: ``state, outputs = lib.step(state, inputs, h, t)``.

    Parameters
    ----------
    layout
        The kernel's layout (:func:`wcfmi.native.layout.layout_of_fmu`).
    params
        A value for every field of the params struct, in its order (choices as their index).
    folder
        Where to compile (default: a temporary folder, removed by :meth:`close`).
    resources
        The resources folder the kernel's ``load`` reads (an FMU's ``fmuResourceLocation``: a file URI), or None.
    """

    def __init__(self, layout: Layout, params: Sequence[float], folder: Path | None = None,
                 resources: str | None = None) -> None:
        self.layout = layout
        self.resources = resources
        self._tmp = None if folder is not None else Path(tempfile.mkdtemp(prefix="wcfmi_kernel_"))
        build = folder if folder is not None else Path(self._tmp or ".")
        self._dll = ctypes.CDLL(str(compile_kernel(layout, build)))
        self._k = _Kernel.in_dll(self._dll, f"{layout.prefix}_kernel")
        expected = (len(layout.params), len(layout.state), len(layout.inputs), len(layout.outputs))
        got = (self._k.n_params, self._k.n_state, self._k.n_inputs, self._k.n_outputs)
        if got != expected:
            raise NativeBuildError(f"{layout.name}: the kernel's sizes {got} are not the layout's {expected}")
        self._p = (ctypes.c_double * len(layout.params))()
        self._derived = ctypes.create_string_buffer(max(1, self._k.derived_size))
        self._msg = ctypes.create_string_buffer(512)
        self.set_params(params)
        self._x = (ctypes.c_double * max(1, len(layout.state)))()
        self._u = (ctypes.c_double * max(1, len(layout.inputs)))()
        self._y = (ctypes.c_double * max(1, len(layout.outputs)))()
        # The calls of a step with their arguments bound once, as pointers: ctypes converts nothing per step.
        p, x, u, y = (ctypes.cast(a, _D) for a in (self._p, self._x, self._u, self._y))
        # A kernel that schedules on time takes the communication point t (advance_at); the others ignore it.
        timed = bool(ctypes.cast(self._k.advance_at, ctypes.c_void_p).value)
        advance = self._k.advance_at if timed else self._untimed(self._k.advance)
        self._advance_at = functools.partial(advance, p, self._derived, x, u)
        self._outputs = functools.partial(self._k.outputs, p, self._derived, x, y)
        self._sizes = (len(layout.state), len(layout.inputs), len(layout.outputs))

    def set_params(self, params: Sequence[float]) -> None:
        """Set every parameter (in the params struct's order) and run the kernel's setup on them.

        One compiled library then serves many parameter sets (a randomized test draws hundreds).
        """
        if len(params) != len(self.layout.params):
            raise NativeBuildError(f"{self.layout.name}: {len(params)} parameter values for "
                                   f"{len(self.layout.params)} fields")
        self._p[:] = list(params)
        if self._k.setup(self._p, self._derived, self._msg, len(self._msg)):
            raise NativeBuildError(f"{self.layout.name}: parameters refused: {self._msg.value.decode()}")
        uri = None if self.resources is None else self.resources.encode("utf-8")
        if self._k.load and self._k.load(self._p, self._derived, uri, self._msg, len(self._msg)):
            raise NativeBuildError(f"{self.layout.name}: resources refused: {self._msg.value.decode()}")

    def initial_state(self, inputs: Sequence[float]) -> tuple[float, ...]:
        """The kernel's initial state for these inputs."""
        self._u[:len(inputs)] = list(inputs)
        self._k.init(self._p, self._derived, self._u, self._x)
        return tuple(self._x[:len(self.layout.state)])

    @staticmethod
    def _untimed(advance: Any) -> Any:
        """``advance`` of a kernel that does not read the time, called as ``advance_at`` (t dropped)."""
        return lambda p, derived, x, u, t, h, msg, size: advance(p, derived, x, u, h, msg, size)

    def step(self, state: Sequence[float], inputs: Sequence[float], h: float, t: float = 0.0,
             ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Advance ``state`` from ``t`` by ``h`` with ``inputs`` held: the new state and its outputs (as is).

        A refusal of the kernel raises :class:`NativeBuildError` with its message; the wrapper's checks (finite
        inputs, h > 0, finite state) are not made here.
        """
        n, m, k = self._sizes
        self._x[:n] = list(state)
        self._u[:m] = list(inputs)
        if self._advance_at(t, h, self._msg, len(self._msg)):
            raise NativeBuildError(f"{self.layout.name}: step refused: {self._msg.value.decode()}")
        self._outputs()
        new = tuple(self._x[:n])
        if not all(map(math.isfinite, new)):
            raise NativeBuildError(f"{self.layout.name}: the state became non-finite: {new}")
        return new, tuple(self._y[:k])

    @property
    def continuous(self) -> tuple[int, int]:
        """Model Exchange: how many continuous states (the state's first fields) and event indicators (0, 0: none)."""
        return int(self._k.n_continuous), int(self._k.n_indicators)

    def derivatives(self, state: Sequence[float], inputs: Sequence[float],
                    ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """The derivatives of the continuous states, the state as the kernel completes it, and the event indicators.

        Raises :class:`NativeBuildError` for a kernel with no Model Exchange form, or with its refusal.
        """
        n_x, n_z = self.continuous
        if not n_x:
            raise NativeBuildError(f"{self.layout.name}: the kernel has no Model Exchange form")
        n, m, _ = self._sizes
        self._x[:n] = list(state)
        self._u[:m] = list(inputs)
        dx, z = (ctypes.c_double * n_x)(), (ctypes.c_double * max(1, n_z))()
        if self._k.derivatives(self._p, self._derived, self._x, self._u, dx, self._msg, len(self._msg)):
            raise NativeBuildError(f"{self.layout.name}: derivatives refused: {self._msg.value.decode()}")
        self._k.indicators(self._p, self._derived, self._x, self._u, z)
        return tuple(dx), tuple(self._x[:n]), tuple(z[:n_z])

    def close(self) -> None:
        """Remove the temporary build folder (the library stays loaded in this process)."""
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None
