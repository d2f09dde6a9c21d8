"""The native Biofeedback kernel (``native/c/biofeedback.c``) against the Python model (models.md §4).

The Python model, built by its FMU from the parameters and the table nodes (``fmus/biofeedback.py``), is the
oracle: on randomized runs the kernel's state and outputs must equal it at every step. Closed forms through the
kernel alone (check K10, the law, the push angle, FEF) say which part broke when something does.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from conftest import needs

needs("pythonfmu")  # the Python FMU classes are the oracle

from wcfmi.errors import WcfmiError  # noqa: E402
from wcfmi.fmi.slave import ModelSlave  # noqa: E402
from wcfmi.native.kernel import KernelLibrary  # noqa: E402
from wcfmi.native.layout import Layout, NativeBuildError, fmu_class, layout_of_fmu  # noqa: E402

FMU = fmu_class(Path(__file__).resolve().parents[1] / "fmus" / "biofeedback.py")
RTOL = ATOL = 1e-12
NODES = 5


@pytest.fixture(scope="module")
def kernel() -> Iterator[KernelLibrary]:
    """The kernel compiled once (strict C99, -Werror); each run sets its parameters."""
    layout = layout_of_fmu(FMU)
    lib = KernelLibrary(layout, [float(v.start) for v in layout.params])  # type: ignore[arg-type]
    yield lib
    lib.close()


def python_fmu(values: dict[str, float]) -> ModelSlave:
    """A Python FMU instance with these parameter (and table node) values set, initialization not ended."""
    slave = FMU(instance_name="oracle")
    vr = {v.name: k for k, v in enumerate(FMU.variable_table())}
    slave.set_real([vr[name] for name in values], list(values.values()))
    return slave


def run_both(kernel: KernelLibrary, values: dict[str, float], inputs: Sequence[Sequence[float]], h: float,
             ) -> tuple[np.ndarray, np.ndarray]:
    """Rows (state, outputs) at every step of the Python model, made as the FMU makes it when initialization
    ends (ModelSlave._start_model: make_model, then initial_state from the first inputs), and of the kernel.
    Parameters the Python FMU refuses the kernel must refuse too (no rows then)."""
    slave = python_fmu(values)
    params = [float(slave.value(v.name)) for v in kernel.layout.params]  # type: ignore[arg-type]
    empty = np.zeros((0, len(names(kernel.layout))))
    try:
        model = slave.make_model(slave.parameters(**slave.parameter_values()))
    except WcfmiError as err:
        assert "strictly increasing" in str(err)
        with pytest.raises(NativeBuildError, match="strictly increasing"):
            kernel.set_params(params)
        return empty, empty
    kernel.set_params(params)
    state = slave.initial_state(model, model.Inputs._make(inputs[0]))
    native = kernel.initial_state(inputs[0])
    assert native == tuple(state), "initial states differ"
    rows: tuple[list[tuple[float, ...]], ...] = ([], [], [], [])
    for u in inputs:
        state, out = model.step(state, tuple(u), h)
        native, native_out = kernel.step(native, u, h)
        for row, value in zip(rows, (state, out, native, native_out), strict=True):
            row.append(value)
    py, c = (np.hstack([np.array(rows[k], float), np.array(rows[k + 1], float)]) for k in (0, 2))
    return py, c


def names(layout: Layout) -> list[str]:
    return [*layout.state, *(f"out.{v.name}" for v in layout.outputs)]


def assert_equal_runs(py: np.ndarray, c: np.ndarray, columns: Sequence[str]) -> None:
    bad = np.abs(c - py) > ATOL + RTOL * np.abs(py)
    if bad.any():
        step, col = np.argwhere(bad)[0]
        raise AssertionError(f"step {step + 1}: {columns[col]} native {c[step, col]!r} != Python {py[step, col]!r}")


# --- randomized equality -----------------------------------------------------------------------------------------

@st.composite
def _parameters(draw: st.DrawFn) -> dict[str, float]:
    """Scalars across their declared ranges and tables of five nodes: values across [0, 100] % and ε >= 0,
    breakpoints from a start and increments, one in twenty times with one not increasing (the FMU refuses it)."""
    broken = draw(st.integers(0, 19)) == 0
    values = {"r_h": draw(st.floats(0.15, 0.4)), "phi_on": draw(st.floats(-math.pi, math.pi)),
              "F_min": draw(st.one_of(st.just(0.0), st.floats(0.0, 30.0))),
              "omega_eps": draw(st.floats(1e-4, 0.5))}
    for x_name, y_name, values_of in (("theta_T", "MEF_T", st.floats(0.0, 100.0)),
                                      ("theta_eps", "eps", st.one_of(st.just(0.0), st.floats(0.0, 2.0)))):
        x = draw(st.floats(-0.5, 0.5))
        bad = draw(st.integers(1, NODES - 1)) if broken and x_name == "theta_T" else 0
        for k in range(NODES):
            if k:
                x += draw(st.floats(-0.1, 0.0) if k == bad else st.floats(1e-3, 0.8))
            values[f"{x_name}_{k}"] = x
            values[f"{y_name}_{k}"] = draw(values_of)
    return values


_force = st.one_of(st.just(0.0), st.floats(-3.0, 3.0), st.floats(-150.0, 150.0))
_contact = st.one_of(st.sampled_from([0.0, 1.0, 0.5, math.nextafter(0.5, 0.0)]), st.floats(0.0, 1.0))
_speed = st.one_of(st.just(0.0), st.floats(-6.0, 6.0))
_side_inputs = st.tuples(st.floats(-40.0, 40.0), _force, _force, _force, _speed, _contact)
_segment = st.tuples(st.integers(1, 300), _side_inputs, _side_inputs)


def _inputs(segments: list[Any], steps: int, h: float, theta0: tuple[float, float]) -> list[list[float]]:
    """Piecewise-constant inputs over ``steps`` steps (the last segment held), the wheel angles integrating the
    speeds: Mz, Fx, Fy, Fz, θ, ω, contact per side, in the model's L, R order."""
    theta = list(theta0)
    rows: list[list[float]] = []
    for length, *sides in (segments + [segments[-1]] * steps):
        for _ in range(length):
            if len(rows) == steps:
                return rows
            row = [0.0] * 14
            for s, (Mz, Fx, Fy, Fz, omega, contact) in enumerate(sides):
                theta[s] += omega * h
                row[s::2] = [Mz, Fx, Fy, Fz, theta[s], omega, contact]
            rows.append(row)
    return rows


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values=_parameters(), segments=st.lists(_segment, min_size=1, max_size=10), h=st.floats(1e-4, 2e-2),
       theta0=st.tuples(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0)))
def test_kernel_equals_python_model(kernel: KernelLibrary, values: dict[str, float], segments: list[Any], h: float,
                                    theta0: tuple[float, float]) -> None:
    # 1000 steps: pushes starting and ending (contact around 0.5), forces at and below F_min, MEF short of the
    # target and beyond it, push angles before, inside and past the tables' nodes, both directions of turning.
    py, c = run_both(kernel, values, _inputs(segments, 1000, h, theta0), h)
    assert_equal_runs(py, c, names(kernel.layout))
    columns = names(kernel.layout)
    bf = py[:, columns.index("M_BF_L")] if len(py) else np.zeros(0)
    event("refused" if not len(py) else "biofeedback acts" if np.any(bf != 0.0) else "no biofeedback")


# --- closed forms through the kernel ----------------------------------------------------------------------------

def kernel_rows(kernel: KernelLibrary, values: dict[str, float], inputs: Sequence[Sequence[float]],
                ) -> list[dict[str, float]]:
    layout = kernel.layout
    kernel.set_params([float(values.get(v.name, v.start)) for v in layout.params])  # type: ignore[arg-type]
    x = kernel.initial_state(inputs[0])
    rows = []
    for u in inputs:
        x, y = kernel.step(x, u, 1e-3)
        rows.append(dict(zip(names(layout), (*x, *y), strict=True)))
    return rows


def left(Mz: float = 0.0, Fx: float = 0.0, Fy: float = 0.0, Fz: float = 0.0, theta: float = 0.0,
         omega: float = 0.0, contact: float = 0.0) -> list[float]:
    """Inputs with the left side as given and the right side at rest, out of contact."""
    row = [0.0] * 14
    row[0::2] = [Mz, Fx, Fy, Fz, theta, omega, contact]
    return row


CONSTANT = {**{f"MEF_T_{k}": 80.0 for k in range(NODES)}, **{f"eps_{k}": 0.1 for k in range(NODES)}}


def test_check_k10_and_the_law(kernel: KernelLibrary) -> None:
    # K10: Mz = 8 N.m, r_h = 0.27 m, F_tot = 50 N: MEF = 59.3 %. With a target of 80 % and ε = 0.1 N.m/%, at
    # ω = 3 rad/s: M_BF = 0.1 (80 − 59.26) tanh(300) N.m, subtracted from the hand moment.
    [y] = kernel_rows(kernel, CONSTANT, [left(Mz=8.0, Fx=30.0, Fy=-40.0, omega=3.0, contact=1.0)])
    MEF = 8.0 / 0.27 / 50.0 * 100.0
    assert y["out.MEF_L"] == pytest.approx(59.26, abs=0.01) and y["out.MEF_L"] == pytest.approx(MEF, rel=1e-15)
    M_BF = 0.1 * (80.0 - MEF) * math.tanh(3.0 / 0.01)
    assert y["out.M_BF_L"] == pytest.approx(M_BF, rel=1e-15), "the law's moment is wrong"
    assert y["out.M_eff_L"] == pytest.approx(8.0 - M_BF, rel=1e-15), "M_BF is not subtracted from Mz"
    assert y["out.M_BF_R"] == 0.0 and y["out.M_eff_R"] == 0.0


def test_resistance_only(kernel: KernelLibrary) -> None:
    # M_BF ω >= 0: the biofeedback takes energy out of the wheel whichever way it turns, none at rest, and none
    # when the push is more effective than the target or the force is at most F_min.
    for omega in (-2.0, 0.0, 2.0):
        [y] = kernel_rows(kernel, CONSTANT, [left(Mz=2.0, Fx=30.0, Fy=-40.0, omega=omega, contact=1.0)])
        assert y["out.M_BF_L"] * omega >= 0.0 and (omega or y["out.M_BF_L"] == 0.0)
    [above] = kernel_rows(kernel, {**CONSTANT, "MEF_T_0": 10.0, "MEF_T_1": 10.0, "MEF_T_2": 10.0, "MEF_T_3": 10.0,
                                   "MEF_T_4": 10.0}, [left(Mz=8.0, Fx=30.0, Fy=-40.0, omega=3.0, contact=1.0)])
    [weak] = kernel_rows(kernel, CONSTANT, [left(Mz=1.0, Fx=3.0, Fy=-4.0, omega=3.0, contact=1.0)])
    assert above["out.M_BF_L"] == 0.0 and weak["out.M_BF_L"] == 0.0 and weak["out.MEF_L"] == 0.0


def test_push_angle_and_tables(kernel: KernelLibrary) -> None:
    # A push starts when contact rises to 0.5: θ_p is the wheel angle turned since, and the target is read from
    # the table at θ_p (linear between nodes: 60 % halfway from 50 % to 70 %); θ_p is 0 once contact is lost.
    values = {"F_min": 0.0, **{f"eps_{k}": 0.1 for k in range(NODES)}}
    inputs = [left(theta=1.0, contact=0.2), left(Fx=10.0, theta=1.0, contact=0.5),
              left(Fx=10.0, theta=1.2, omega=5.0, contact=1.0), left(theta=1.3, contact=0.49)]
    rows = kernel_rows(kernel, values, inputs)
    assert [r["out.theta_p_L"] for r in rows] == [0.0, 0.0, pytest.approx(0.2, abs=1e-15), 0.0]
    assert rows[2]["theta_on_L"] == 1.0 and rows[3]["on_L"] == 0.0
    expected = 0.1 * 60.0 * math.tanh(5.0 / 0.01)          # MEF = 0: no moment, all force
    assert rows[2]["out.M_BF_L"] == pytest.approx(expected, rel=1e-12), "the target table is not interpolated"


def test_fef_of_a_tangential_force(kernel: KernelLibrary) -> None:
    # A force along the rim's forward tangent at the hand, φ_h = φ_on + θ_p, e_t = (cos φ_h, −sin φ_h): FEF = 100 %.
    phi = -1.0 + 0.3
    inputs = [left(theta=2.0, contact=1.0), left(Mz=5.0, Fx=40.0 * math.cos(phi), Fy=-40.0 * math.sin(phi),
                                                  theta=2.3, contact=1.0)]
    rows = kernel_rows(kernel, {}, inputs)
    assert rows[1]["out.FEF_L"] == pytest.approx(100.0, rel=1e-14)


@pytest.mark.parametrize(("node", "value", "words"), [
    ("theta_T_2", 0.3, ["theta_T[2] (node theta_T_2) = 0.3 rad", "> theta_T_1 = 0.4 rad"]),
    ("theta_eps_0", math.nan, ["theta_eps[0] (node theta_eps_0) = nan rad", "finite"]),
])
def test_bad_tables_are_named(kernel: KernelLibrary, node: str, value: float, words: list[str]) -> None:
    with pytest.raises(NativeBuildError) as err:
        kernel.set_params([value if v.name == node else float(v.start)  # type: ignore[arg-type]
                           for v in kernel.layout.params])
    assert all(w in str(err.value) for w in words), str(err.value)
