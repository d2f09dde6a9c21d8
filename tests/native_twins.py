"""A native kernel held against its Python model, both built from one FMU script of ``fmus/`` (test helper).

The Python model is built as its FMU builds it (``ModelSlave._start_model``: the parameter dataclass, then
``make_model`` and ``initial_state`` of the FMU class), the kernel from the same parameter values through the
layout of the same FMU; both run the same inputs from their own initial states and are compared at every step.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wcfmi.native.kernel import KernelLibrary, param_vector
from wcfmi.native.layout import fmu_class, layout_of_fmu

FMUS = Path(__file__).resolve().parents[1] / "fmus"
TOL = 1e-12
"""Largest difference of the twins: relative, and absolute near zero."""


class Twins:
    """The Python FMU class of ``fmus/<script>``, its kernel layout and its default parameter values."""

    def __init__(self, script: str) -> None:
        self.fmu = fmu_class(FMUS / script)
        self.layout = layout_of_fmu(self.fmu)
        self.slave = self.fmu(instance_name="python twin")
        self.defaults = self.slave.parameter_values()

    def compile(self) -> KernelLibrary:
        """The kernel, compiled, with the default parameter values (:meth:`make` sets others)."""
        return KernelLibrary(self.layout, param_vector(self.layout, self.defaults))

    def set_params(self, kernel: KernelLibrary, values: Mapping[str, Any]) -> KernelLibrary:
        """The kernel with these parameter values (over the defaults)."""
        kernel.set_params(param_vector(self.layout, {**self.defaults, **values}))
        return kernel

    def make(self, kernel: KernelLibrary, values: Mapping[str, Any],
             inputs0: Sequence[float]) -> tuple[Any, Any, tuple[float, ...]]:
        """The Python model and its initial state as the FMU makes them, and the kernel's initial state, for
        these parameter values (over the defaults) and the inputs ``inputs0`` set at initialization."""
        model = self.slave.make_model(self.fmu.parameters(**{**self.defaults, **values}))
        state = self.slave.initial_state(model, model.Inputs._make(inputs0))
        return model, state, self.set_params(kernel, values).initial_state(inputs0)

    def run(self, kernel: KernelLibrary, values: Mapping[str, Any], inputs: np.ndarray, steps: np.ndarray,
            inputs0: Sequence[float]) -> None:
        """Both twins over the input rows (one step of ``steps[k]`` each) from their initial states (:meth:`make`):
        states and outputs equal within TOL at every step (0: initial)."""
        model, py_state, c_state = self.make(kernel, values, inputs0)
        py_rows, c_rows = [(py_state, ())], [(c_state, ())]
        for row, h in zip(inputs.tolist(), steps.tolist(), strict=True):
            py_state, py_out = model.step(py_state, tuple(row), h)
            c_state, c_out = kernel.step(c_state, row, h)
            py_rows.append((py_state, py_out))
            c_rows.append((c_state, c_out))
        assert_close("state", [s for s, _ in c_rows], [s for s, _ in py_rows], self.layout.state, 0)
        assert_close("output", [y for _, y in c_rows[1:]], [y for _, y in py_rows[1:]],
                     [v.name for v in self.layout.outputs], 1)


def assert_close(what: str, native: Sequence[Sequence[float]], python: Sequence[Sequence[float]],
                 names: Sequence[str], first: int) -> None:
    """Row k of ``native`` (after step k + first) equals that of ``python`` within TOL; else where it differs."""
    a, b = np.array(native, dtype=np.float64), np.array(python, dtype=np.float64)
    bad = ~(np.abs(a - b) <= TOL + TOL * np.abs(b))
    if bad.any():
        k, j = np.argwhere(bad)[0]
        native_value, python_value = float(a[k, j]), float(b[k, j])
        raise AssertionError(f"after step {k + first}: {what} {names[j]}: native {native_value!r} != Python "
                             f"{python_value!r} (diff {native_value - python_value:.3g})")
