"""The native Compensator (c/compensator.c) equals the Python model step by step, alone and as an FMU.

Randomized runs of 1000 steps, parameters and inputs drawn across their declared ranges, with speed references
beyond the command limit and jumps beyond the acceleration limit (the saturations), a step size constant or
varying from step to step (the Python model caches its Tustin coefficients per step size): the state and the
outputs at every step within 1e-12 relative (1e-12 absolute near zero).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from conftest import needs
from wcfmi.models.compensator import Compensator, CompensatorParams
from wcfmi.native.kernel import KernelLibrary
from wcfmi.native.layout import fmu_class, layout_of_fmu

SCRIPT = Path(__file__).resolve().parents[1] / "fmus" / "compensator.py"
STEPS = 1000
TOL = 1e-12


def close(a: np.ndarray[Any, Any], b: np.ndarray[Any, Any]) -> np.ndarray[Any, Any]:
    """Element-wise: within 1e-12 relative, or 1e-12 absolute near zero."""
    return np.abs(a - b) <= np.maximum(TOL * np.maximum(np.abs(a), np.abs(b)), TOL)


@pytest.fixture(scope="module")
def kernel() -> Iterator[KernelLibrary]:
    """The Compensator kernel, compiled once (parameters set per run)."""
    lib = KernelLibrary(layout_of_fmu(fmu_class(SCRIPT)), list(vars_of(CompensatorParams())))
    yield lib
    lib.close()


def vars_of(p: CompensatorParams) -> tuple[float, ...]:
    """The kernel's params struct of a parameter set: its fields in order."""
    return (p.tau_f, p.tau_v, p.I_dev, p.T_c, p.b_v, p.omega_eps, p.k_M, p.omega_max, p.alpha_max)


@st.composite
def parameters(draw: st.DrawFn) -> CompensatorParams:
    """Any admissible parameter set: every bound reachable (ge bounds included), tau_v >= tau_f."""
    tau_f = draw(st.floats(1e-5, 2e-2))
    return CompensatorParams(
        tau_f=tau_f, tau_v=tau_f + draw(st.one_of(st.just(0.0), st.floats(0.0, 2e-2))),
        I_dev=draw(st.floats(0.0, 2.0)), T_c=draw(st.floats(0.0, 10.0)), b_v=draw(st.floats(0.0, 1.0)),
        omega_eps=draw(st.floats(1e-4, 1.0)), k_M=draw(st.floats(0.0, 1.0)), omega_max=draw(st.floats(0.1, 30.0)),
        alpha_max=draw(st.floats(0.1, 2000.0)))


@st.composite
def runs(draw: st.DrawFn) -> tuple[CompensatorParams, np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    """(parameters, inputs of every step (STEPS x 4), step sizes): piecewise constant references with jumps,
    sines and random walks, up to twice the speed limit; hand moments up to 150 N.m."""
    p = draw(parameters())
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    scale = draw(st.floats(0.0, 2.0)) * p.omega_max
    t = np.arange(STEPS)
    columns = []
    for _ in range(2):
        kind = draw(st.sampled_from(["steps", "sine", "walk"]))
        if kind == "steps":
            columns.append(np.repeat(rng.uniform(-scale, scale, STEPS // 50 + 1), 50)[:STEPS])
        elif kind == "sine":
            columns.append(scale * np.sin(2 * math.pi * rng.uniform(0.0, 0.05) * t + rng.uniform(0, 6)))
        else:
            columns.append(np.cumsum(rng.normal(0.0, scale / 10 + 1e-9, STEPS)))
    moment = draw(st.floats(0.0, 150.0))
    columns += [rng.uniform(-moment, moment, STEPS), np.repeat(rng.uniform(-moment, moment, 20), 50)]
    h = draw(st.floats(1e-4, 1e-2))
    steps = rng.uniform(0.5 * h, 2.0 * h, STEPS) if draw(st.booleans()) else np.full(STEPS, h)
    return p, np.column_stack(columns), steps


def trajectory(step: Any, state: Any, inputs: np.ndarray[Any, Any],
               steps: np.ndarray[Any, Any]) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    """States and outputs after every step of ``step(state, u, h) -> (state, y)`` from ``state``."""
    states, outputs = [], []
    for u, h in zip(inputs, steps, strict=True):
        state, y = step(state, tuple(map(float, u)), float(h))
        states.append(state)
        outputs.append(y)
    return np.array(states), np.array(outputs)


def python_run(p: CompensatorParams, inputs: np.ndarray[Any, Any],
               steps: np.ndarray[Any, Any]) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    """States and outputs of the Python model at every step, from its initial state."""
    model = Compensator(p)
    return trajectory(model.step, model.initial_state(), inputs, steps)


def kernel_run(lib: KernelLibrary, p: CompensatorParams, inputs: np.ndarray[Any, Any],
               steps: np.ndarray[Any, Any]) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    """States and outputs of the kernel at every step, from its initial state."""
    lib.set_params(vars_of(p))
    state = lib.initial_state(tuple(map(float, inputs[0])))
    assert state == Compensator(p).initial_state()
    return trajectory(lib.step, state, inputs, steps)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(run=runs())
def test_kernel_equals_python_model(kernel: KernelLibrary, run: tuple[CompensatorParams, Any, Any]) -> None:
    p, inputs, steps = run
    states, outputs = python_run(p, inputs, steps)
    native_states, native_outputs = kernel_run(kernel, p, inputs, steps)
    for name, flags in (("speed limit", states[:, 8:10]), ("acceleration limit", states[:, 10:12])):
        event(f"{name} {'reached' if flags.any() else 'not reached'}")
    assert close(native_states, states).all(), np.argwhere(~close(native_states, states))[:5]
    assert close(native_outputs, outputs).all(), np.argwhere(~close(native_outputs, outputs))[:5]


def test_saturations_are_exercised(kernel: KernelLibrary) -> None:
    """Beyond both limits, both flag every clip at the same steps, and give the same commands."""
    p = CompensatorParams(omega_max=5.0, alpha_max=100.0)
    inputs = np.zeros((STEPS, 4))
    inputs[100:, 0], inputs[300:, 1], inputs[500:, 2] = 8.0, -8.0, 40.0
    steps = np.full(STEPS, 1e-3)
    states, _ = python_run(p, inputs, steps)
    native_states, _ = kernel_run(kernel, p, inputs, steps)
    assert np.array_equal(native_states, states)
    assert states[:, 8].any() and states[:, 9].any() and states[:, 10].any() and states[:, 11].any()
    assert states[-1, 4] == 5.0 and states[-1, 5] == -5.0


def test_cross_field_check(kernel: KernelLibrary) -> None:
    """tau_v < tau_f is refused by the kernel's setup, as by CompensatorParams.check."""
    from wcfmi.native.layout import NativeBuildError

    with pytest.raises(NativeBuildError, match=re.escape("tau_v = 0.001 s: must be >= tau_f = 0.002 s")):
        kernel.set_params((2e-3, 1e-3, 0.1, 1.0, 0.02, 0.01, 1.0, 20.0, 150.0))
    kernel.set_params(vars_of(CompensatorParams()))


@pytest.fixture(scope="module")
def fmu_folders(built_fmus: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The native Compensator FMU, built, and its Python twin (the session's), extracted."""
    needs("fmpy")
    from fmpy import extract

    from wcfmi.native.build import build_native_fmu

    out = tmp_path_factory.mktemp("compensator_fmus")
    return (Path(extract(str(build_native_fmu(SCRIPT, out, portable=False)), unzipdir=str(out / "native"))),
            Path(extract(str(built_fmus["Compensator"]), unzipdir=str(out / "python"))))


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                                                HealthCheck.function_scoped_fixture])
@given(run=runs())
def test_native_fmu_equals_python_fmu(fmu_folders: tuple[Path, Path], run: tuple[CompensatorParams, Any, Any]) -> None:
    """Through fmpy, set + doStep + get at every step: the native FMU's outputs are the Python FMU's."""
    from native_slave import Slave

    p, inputs, steps = run
    slaves = [Slave(folder) for folder in fmu_folders]
    t = np.concatenate([[0.0], np.cumsum(steps)])
    results = []
    for slave in slaves:
        slave.start({f.name: getattr(p, f.name) for f in dataclasses.fields(p)})
        results.append(np.array([slave.step(float(t[k]), float(h), list(map(float, u)))
                                 for k, (u, h) in enumerate(zip(inputs, steps, strict=True))]))
        slave.free()
    assert close(results[0], results[1]).all(), np.argwhere(~close(results[0], results[1]))[:5]
