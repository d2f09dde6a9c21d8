"""The native MotorPlant kernel (``native/c/motor_plant.c``) against the Python model (models.md §3, "Motor plant").

The Python model, built as its FMU builds it (``fmus/motor_plant.py``), is the oracle: on randomized runs the
kernel's state and outputs must equal it at every step. Closed forms of the loop, run through the kernel alone,
say which physics broke when something does.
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
from wcfmi.models.motor import MotorPlant as Model  # noqa: E402
from wcfmi.native.kernel import KernelLibrary  # noqa: E402
from wcfmi.native.layout import Layout, NativeBuildError, fmu_class, layout_of_fmu  # noqa: E402

FMU = fmu_class(Path(__file__).resolve().parents[1] / "fmus" / "motor_plant.py")
RTOL = ATOL = 1e-12


@pytest.fixture(scope="module")
def layout() -> Layout:
    return layout_of_fmu(FMU)


@pytest.fixture(scope="module")
def kernel(layout: Layout) -> Iterator[KernelLibrary]:
    """The kernel compiled once (strict C99, -Werror); each run sets its parameters."""
    lib = KernelLibrary(layout, kernel_params(layout, {}))
    yield lib
    lib.close()


def python_model(values: dict[str, Any]) -> Model:
    """The model as the FMU makes it when initialization ends (ModelSlave._start_model, not overridden)."""
    assert FMU.make_model is ModelSlave.make_model and FMU.initial_state is ModelSlave.initial_state
    model = FMU.model(FMU.parameters(**values))
    assert isinstance(model, Model)
    return model


def kernel_params(layout: Layout, values: dict[str, Any]) -> list[float]:
    params = FMU.parameters(**values)
    return [float(getattr(params, v.name)) for v in layout.params]


def run_both(kernel: KernelLibrary, values: dict[str, Any], inputs: Sequence[Sequence[float]], h: float,
             ) -> tuple[np.ndarray, np.ndarray]:
    """Rows (state, outputs) at every step of the Python model and of the kernel, from the FMU's initial state.

    Parameters or a step that the Python model refuses (a loop too fast for its sub-steps) the kernel must refuse
    too; the rows end there.
    """
    empty = np.zeros((0, len(names(kernel.layout))))
    try:
        model = python_model(values)
    except WcfmiError as err:
        assert "reduce h_max" in str(err)
        with pytest.raises(NativeBuildError, match="reduce h_max"):
            kernel.set_params(kernel_params(kernel.layout, values))
        return empty, empty
    kernel.set_params(kernel_params(kernel.layout, values))
    state = model.initial_state()
    native = kernel.initial_state(inputs[0])
    assert native == tuple(state)
    py_x: list[tuple[float, ...]] = []
    py_y: list[tuple[float, ...]] = []
    c_x: list[tuple[float, ...]] = []
    c_y: list[tuple[float, ...]] = []
    for u in inputs:
        try:
            state, out = model.step(state, tuple(u), h)
        except WcfmiError as err:            # a sub-step too long for the loop: both refuse the step
            assert "reduce h_max" in str(err)
            with pytest.raises(NativeBuildError, match="reduce h_max"):
                kernel.step(native, u, h)
            break
        native, native_out = kernel.step(native, u, h)
        py_x.append(state)
        py_y.append(out)
        c_x.append(native)
        c_y.append(native_out)
    if not py_x:
        return empty, empty
    return (np.hstack([np.array(py_x, float), np.array(py_y, float)]),
            np.hstack([np.array(c_x, float), np.array(c_y, float)]))


def assert_equal_runs(py: np.ndarray, c: np.ndarray, names: Sequence[str]) -> None:
    bad = np.abs(c - py) > ATOL + RTOL * np.abs(py)
    if bad.any():
        step, col = np.argwhere(bad)[0]
        raise AssertionError(f"step {step + 1}: {names[col]} native {c[step, col]!r} != Python {py[step, col]!r}")


def names(layout: Layout) -> list[str]:
    return [*layout.state, *(f"out.{v.name}" for v in layout.outputs)]


# --- randomized equality -----------------------------------------------------------------------------------------

def _loop_params() -> st.SearchStrategy[dict[str, Any]]:
    """Parameters across their declared ranges (upper bounds, not declared, kept physical).

    The gains are drawn as the AKD tuner sets them (K_p from a bandwidth and the inertia, K_i from K_p and a corner),
    so that the loop is a velocity loop and not an oscillator. h_max is drawn with the step (:func:`_sub_steps`).
    """
    return st.fixed_dictionaries({
        "r": st.floats(0.15, 0.4), "r_roll": st.floats(0.02, 0.15), "I_w": st.floats(0.0, 0.3),
        "I_m": st.floats(1e-4, 5e-3), "tau_max": st.floats(0.5, 30.0), "tau_c": st.floats(5e-5, 5e-3),
        "bandwidth": st.floats(2.0, 150.0), "corner": st.floats(0.1, 20.0),
        "T_c": st.one_of(st.just(0.0), st.floats(0.0, 5.0)), "b_v": st.one_of(st.just(0.0), st.floats(0.0, 0.5)),
        "omega_eps": st.floats(1e-4, 0.2), "counts": st.one_of(st.integers(1, 4096), st.integers(1, 2**24)),
        "T_vel": st.floats(1e-5, 2e-3), "delay_cycles": st.integers(0, 1),
    }).map(_gains)


def _gains(draw: dict[str, Any]) -> dict[str, Any]:
    values = {k: v for k, v in draw.items() if k not in ("bandwidth", "corner")}
    inertia = values["I_w"] + (values["r"] / values["r_roll"]) ** 2 * values["I_m"]
    values["K_p"] = 2 * math.pi * draw["bandwidth"] * inertia
    values["K_i"] = values["K_p"] * 2 * math.pi * draw["corner"]
    return values


_level = st.one_of(st.just(0.0), st.floats(-1.0, 1.0), st.floats(-40.0, 40.0))
_moment = st.one_of(st.just(0.0), st.floats(-3.0, 3.0), st.floats(-120.0, 120.0))
# A hand on the rim (P4): its stiffness, damping and inertia about the axle (K_h, B_h, I_h) and the angle its spring
# is referred to (θ_ref, up to 10⁴ rad: a long run's wheel), each side's own.
_hand = st.one_of(st.just((0.0,) * 8), st.tuples(*[st.one_of(st.just(0.0), st.floats(0.0, 40.0))] * 2,
                                                 *[st.one_of(st.just(0.0), st.floats(0.0, 3.0))] * 2,
                                                 *[st.one_of(st.just(0.0), st.floats(0.0, 0.3))] * 2,
                                                 *[st.one_of(st.just(0.0), st.floats(-1.0, 1.0),
                                                             st.floats(-1e4, 1e4))] * 2))
_segment = st.one_of(st.tuples(st.integers(1, 400), _level, _level, _moment, _moment, _moment, _moment, _hand),
                     st.tuples(st.integers(1, 400), *[st.just(0.0)] * 6, st.just((0.0,) * 8)))  # standstill


def full(u: Sequence[float]) -> list[float]:
    """The plant's inputs (ω_c, τ_ff, M, K_h, B_h, I_h, θ_ref, each L/R) from the first six, no hand impedance."""
    return [*u, *[0.0] * (14 - len(u))]


def _inputs(segments: list[tuple[Any, ...]], steps: int) -> list[list[float]]:
    """Piecewise-constant inputs (ω_c L/R, τ_ff L/R, M L/R, K_h, B_h, I_h, θ_ref L/R) over ``steps`` steps, the last
    held."""
    rows: list[list[float]] = []
    for length, *u, hand in segments:
        rows += [[*u, *hand]] * length
    return (rows + [rows[-1]] * steps)[:steps]


def _steps() -> st.SearchStrategy[float]:
    """h across [1e-4, 2e-2], sometimes on or next to a tie of the 15-decimal rounding of the sub-step."""
    tie = st.tuples(st.integers(10**11, 2 * 10**13), st.integers(-2, 2)).map(lambda nk: ulps((nk[0] + 0.5) * 1e-15,
                                                                                             nk[1]))
    return st.one_of(st.floats(1e-4, 2e-2), st.sampled_from([1e-4, 1e-3, 2e-3, 1e-2, 2e-2]), tie)


@st.composite
def _sub_steps(draw: st.DrawFn) -> tuple[float, float]:
    """(h, h_max): h_max anywhere in [1e-4, 5e-3] or h over a whole number of sub-steps (the kernel then uses the
    coefficients its setup computed), at most 16 sub-steps a step (the cost of the Python oracle)."""
    h = draw(_steps())
    h_max = draw(st.one_of(st.floats(1e-4, 5e-3), st.integers(1, 16).map(lambda n: h / n)))
    return h, max(h_max, h / 16.0)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values=_loop_params(), segments=st.lists(_segment, min_size=1, max_size=8), steps=_sub_steps())
def test_kernel_equals_python_model(kernel: KernelLibrary, values: dict[str, Any],
                                    segments: list[tuple[Any, ...]],
                                    steps: tuple[float, float]) -> None:
    # 1000 steps: saturation in and out (commands of tens of rad/s, moments beyond τ_lim), reversals, rest.
    h, values["h_max"] = steps
    py, c = run_both(kernel, values, _inputs(segments, 1000), h)
    assert_equal_runs(py, c, names(kernel.layout))
    state = kernel.layout.state
    sat, omega = py[:, state.index("sat_L")], py[:, state.index("omega_L")]
    event("refused" if not len(py) else "saturated and back" if np.any(np.diff(sat) < 0) else
          "saturated" if sat.any() else "linear")
    event("reversal" if omega.max(initial=0.0) > 0.0 > omega.min(initial=0.0) else "one way")
    event("at rest a while" if np.any((np.abs(omega) < 1e-6)[:-10] & (np.abs(omega) < 1e-6)[10:]) else "moving")
    event("whole sub-steps" if h / math.ceil(h / values["h_max"] - 1e-9) == values["h_max"] else "other sub-steps")


def test_saturation_and_reversal_are_exercised(kernel: KernelLibrary) -> None:
    # What the randomized runs must reach, shown on one of them: the torque clips (flag up, integrator held),
    # then leaves the clip, and the wheel reverses.
    hand, none = (21.9, 21.9, 1.46, 1.46, 0.109, 0.109, 0.3, -0.2), (0.0,) * 8
    segments = [(300, 30.0, -30.0, 0.0, 0.0, 0.0, 0.0, none), (300, -5.0, 5.0, 0.0, 0.0, 20.0, -20.0, hand),
                (400, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, none)]
    py, c = run_both(kernel, {}, _inputs(segments, 1000), 1e-3)
    assert_equal_runs(py, c, names(kernel.layout))
    layout = kernel.layout
    sat, omega = c[:, layout.state.index("sat_L")], c[:, layout.state.index("omega_L")]
    z = c[:, layout.state.index("z_L")]
    assert sat.max() == 1.0 and sat[-1] == 0.0
    held = np.flatnonzero(sat[1:] == 1.0) + 1
    assert np.all(z[held] == z[held - 1])                      # integrator holds while the torque clips
    assert omega.max() > 20.0 and omega.min() < -1.0


# --- closed forms through the kernel ----------------------------------------------------------------------------

def kernel_run(kernel: KernelLibrary, values: dict[str, Any], u: Sequence[float], h: float, n: int,
               state: Sequence[float] | None = None) -> list[tuple[float, ...]]:
    kernel.set_params(kernel_params(kernel.layout, values))
    u = full(u)
    x = tuple(state) if state is not None else kernel.initial_state(u)
    rows = []
    for _ in range(n):
        x, y = kernel.step(x, u, h)
        rows.append((*x, *y))
    return rows


def test_loop_steady_state(kernel: KernelLibrary) -> None:
    # Integral action: under a constant command, feed-forward and hand moment the wheel settles at the command,
    # the motor torque balances friction minus the hand moment, τ = T_c tanh(ω_c/ω_ε) + b_v ω_c − M, and the
    # integrator holds what the feed-forward does not supply, z = τ − τ_ff (models.md §3 (P1)-(P3)).
    p = FMU.parameters()
    rows = kernel_run(kernel, {}, (2.0, -1.5, 1.0, 0.0, 4.0, -3.0), 1e-3, 3000)
    x = dict(zip(kernel.layout.state, rows[-1], strict=False))
    for side, w_c, t_ff, M in (("L", 2.0, 1.0, 4.0), ("R", -1.5, 0.0, -3.0)):
        tau = p.T_c * math.tanh(w_c / p.omega_eps) + p.b_v * w_c - M
        assert x[f"omega_{side}"] == pytest.approx(w_c, abs=1e-9), "the loop leaves a speed offset"
        assert x[f"tau_{side}"] == pytest.approx(tau, abs=1e-8), "the torque does not balance friction and hand"
        assert x[f"z_{side}"] == pytest.approx(tau - t_ff, abs=1e-8), "the integrator holds the wrong torque"
        assert x[f"sat_{side}"] == 0.0


def test_torque_lag_step_response(kernel: KernelLibrary) -> None:
    # While the command clips, the torque loop is the first-order lag (P2) driven by τ_lim = n τ_max:
    # τ(t) = τ_lim (1 − e^{−t/τ_c}) from rest, exactly at every step, and the integrator holds at 0.
    p = FMU.parameters()
    lim = p.r / p.r_roll * p.tau_max
    h = 1e-4
    rows = kernel_run(kernel, {"delay_cycles": 0}, (1e4, -1e4, 0.0, 0.0, 0.0, 0.0), h, 200)
    i_tau, i_z, i_sat = (kernel.layout.state.index(f) for f in ("tau_L", "z_L", "sat_L"))
    for k, row in enumerate(rows, 1):
        expected = lim * (1.0 - math.exp(-k * h / p.tau_c))
        assert row[i_tau] == pytest.approx(expected, rel=1e-12, abs=1e-12), f"torque lag wrong at step {k}"
        assert row[i_tau + 1] == pytest.approx(-expected, rel=1e-12, abs=1e-12)
        assert row[i_z] == 0.0 and row[i_sat] == 1.0


def test_transport_delay_and_encoder(kernel: KernelLibrary) -> None:
    # One step of transport delay: the first command acts over the second step, so the wheel at rest stays exactly
    # at rest over the first. The encoder reports whole counts q = 2π/(N_enc n) and count differences over T_vel.
    p = FMU.parameters(counts=1000)
    q = 2.0 * math.pi / (1000 * (p.r / p.r_roll))
    rows = kernel_run(kernel, {"counts": 1000}, (5.0, 5.0, 0.0, 0.0, 0.0, 0.0), 1e-3, 400)
    layout = kernel.layout
    n_state = len(layout.state)
    th, w = layout.state.index("theta_L"), layout.state.index("omega_L")
    y_th = n_state + [v.name for v in layout.outputs].index("theta_L")
    y_w = n_state + [v.name for v in layout.outputs].index("omega_L")
    assert rows[0][w] == 0.0 and rows[0][th] == 0.0 and rows[1][w] > 0.0
    for row in rows:
        assert row[y_th] == q * math.floor(row[th] * (1.0 / q))
        counts = math.floor(row[th] * (1.0 / q)) - math.floor((row[th] - row[w] * p.T_vel) * (1.0 / q))
        assert row[y_w] == pytest.approx(q * counts / p.T_vel, rel=1e-15)


def ulps(x: float, k: int) -> float:
    """The double k steps of one ulp from x."""
    for _ in range(abs(k)):
        x = math.nextafter(x, math.copysign(math.inf, k))
    return x


def test_equal_bits_on_jittered_steps(kernel: KernelLibrary) -> None:
    # The kernel does the Python model's operations in its order: equal to the last bit, also when the step
    # changes at every step by an ulp across a tie of the 15-decimal rounding of the sub-step (the coefficients'
    # key), below and above h_max.
    tie = 0.0004000000000005
    steps = [ulps(tie, k) for k in range(-3, 4)] + [ulps(0.0012345678901235, k) for k in (-1, 0, 1)]
    steps += [2e-3, ulps(2e-3, 1), 3e-3, ulps(1e-3, -4), 1e-3 * (1 + 1e-10), 0.0123]
    model = python_model({})
    kernel.set_params(kernel_params(kernel.layout, {}))
    state, native = model.initial_state(), kernel.initial_state([0.0] * 14)
    for k, h in enumerate(steps * 4):
        hand = (21.9, 0.0, 1.46, 0.0, 0.109, 0.0, 0.1 * k, 0.0) if k % 3 else (0.0,) * 8  # on and off the left rim
        u = (10.0 * math.sin(k), -3.0, 0.5, 0.0, 2.0 * math.cos(k), 60.0 * (k % 2), *hand)
        state, out = model.step(state, u, h)
        native, native_out = kernel.step(native, u, h)
        assert native == tuple(state) and native_out == tuple(out), f"step {k}, h = {h!r}"


@pytest.mark.parametrize(("values", "words"), [
    ({"delay_cycles": 0.5}, ["delay_cycles", "0.5", "0 or 1"]),
    ({"K_p": 10.0, "K_i": 1e4, "h_max": 0.02}, ["h_max = 0.02 s", "reduce h_max"]),
])
def test_refused_parameters_are_named(kernel: KernelLibrary, values: dict[str, float], words: list[str]) -> None:
    # The cross-field checks (MotorParams.check and the coefficients' sign) are the kernel's setup's.
    params = [float(values.get(v.name, v.start)) for v in kernel.layout.params]  # type: ignore[arg-type]
    with pytest.raises(NativeBuildError) as err:
        kernel.set_params(params)
    assert all(w in str(err.value) for w in words), str(err.value)


def test_refused_step(kernel: KernelLibrary) -> None:
    # A loop whose wheel speed responds negatively to a torque over 20 ms but not over h_max = 30 ms (the
    # response oscillates): it is set up, then a step of 20 ms is refused by both, naming the sub-step.
    values = {"K_p": 10.0, "K_i": 1e4, "h_max": 0.03}
    py, c = run_both(kernel, values, [full([1.0, 1.0, 0.0, 0.0, 0.0, 0.0])], 0.02)
    assert len(py) == len(c) == 0
    with pytest.raises(NativeBuildError, match=r"sub-step of 0\.02 s"):
        kernel.step((0.5,) * len(kernel.layout.state), [0.0] * 14, 0.02)
