"""The native PushrimCompensator kernel (c/pushrim_compensator.c) against its Python model (models.md §3, (O1)).

Both twins are built from the FMU script as native_twins describes and compared at every step.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from native_twins import Twins
from wcfmi.models.pushrim import KINETICS
from wcfmi.native.kernel import KernelLibrary
from wcfmi.native.layout import NativeBuildError

TWINS = Twins("pushrim_compensator.py")
LAYOUT = TWINS.layout
DEFAULTS = TWINS.defaults
STEPS = 1000
SCALES = (300.0, 300.0, 300.0, 50.0, 50.0, 50.0)
"""Typical magnitudes of the channels Fx, Fy, Fz [N] and Mx, My, Mz [N·m] on a SmartWheel."""


@pytest.fixture(scope="module")
def kernel() -> Iterator[KernelLibrary]:
    """The kernel compiled once for the module; each run sets its parameters."""
    compiled = TWINS.compile()
    yield compiled
    compiled.close()


# --- randomized runs ---------------------------------------------------------------------------------------

OFFSET = st.one_of(st.just(0.0), st.floats(-200.0, 200.0), st.floats(-1e-9, 1e-9))
"""A coefficient of (O1) [N or N·m]: none, a large offset (a cambered wheel, a heavy pushrim), a tiny one."""

PARAMS: dict[str, st.SearchStrategy[Any]] = {
    **{f"{row}_{name}": OFFSET for row in "ABC" for name in KINETICS},
    "f_s": st.one_of(st.just(240.0), st.floats(1.0, 5000.0), st.sampled_from([100.0, 1000.0, 2048.0])),
    "rate_conversion": st.sampled_from(["hold", "linear"]),
}
"""Every parameter of the FMU across its declared range (a parameter added to the FMU needs a line here)."""


@st.composite
def parameter_values(draw: st.DrawFn) -> dict[str, Any]:
    return {v.name: draw(PARAMS[v.name]) for v in LAYOUT.params}


STEP = st.one_of(
    st.floats(1e-4, 2e-2),
    st.tuples(st.integers(1, 8), st.booleans()),  # a fraction or a multiple of the sensor period
)
"""The communication step: any h, or one on the sensor's grid (steps that end on sample instants)."""


def step_size(choice: float | tuple[int, bool], f_s: float) -> float:
    if isinstance(choice, float):
        return choice
    m, multiple = choice
    return m / f_s if multiple else 1.0 / (m * f_s)


def pushrim_run(h: float, jitter: bool, wrapped: bool, turn_rate: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Inputs (θ, six raw channels) of STEPS steps and the steps h: a turning wheel, noisy channels with pushes.

    θ integrates ``turn_rate`` plus noise, continuous or wrapped to (−π, π]; each channel is noise plus a push
    every 100 steps.
    """
    rng = np.random.default_rng(seed)
    steps = h * rng.uniform(0.5, 1.5, STEPS) if jitter else np.full(STEPS, h)
    theta = np.cumsum((turn_rate + rng.standard_normal(STEPS)) * steps) + rng.uniform(-10.0, 10.0)
    if wrapped:
        theta = np.remainder(theta + math.pi, 2.0 * math.pi) - math.pi
    pushing = (np.arange(STEPS) % 100) < 40
    channels = np.array(SCALES) * (0.05 * rng.standard_normal((STEPS, 6)) + pushing[:, None] * rng.uniform(
        -1.0, 1.0, 6))
    return np.column_stack([theta, channels]), steps


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(values=parameter_values(), step=STEP, jitter=st.booleans(), wrapped=st.booleans(),
       turn_rate=st.floats(-10.0, 10.0), seed=st.integers(0, 2**32 - 1))
def test_equals_the_python_model_at_every_step(kernel, values, step, jitter, wrapped, turn_rate, seed):
    inputs, steps = pushrim_run(step_size(step, values["f_s"]), jitter, wrapped, turn_rate, seed)
    TWINS.run(kernel, values, inputs, steps, inputs[0].tolist())


# --- closed forms through the kernel (a wrong kernel shows a physical message) ------------------------------

def kernel_run(kernel: KernelLibrary, rows: Sequence[Sequence[float]], h: float,
               **values: Any) -> list[tuple[float, ...]]:
    """The kernel alone from its initial state over the input rows, one step of h each: the outputs."""
    TWINS.set_params(kernel, values)
    state = kernel.initial_state(rows[0])
    outs = []
    for row in rows:
        state, out = kernel.step(state, row, h)
        outs.append(out)
    return outs


def test_hold_removes_the_angle_dependent_offsets(kernel):
    # (O1): with nobody on the pushrim the channels read A sin θ + B cos θ + C; compensated, they read 0.
    coefficients = {f"{row}_{name}": 10.0 * (i + 1) * (1 if row == "A" else -0.5)
                    for i, name in enumerate(KINETICS) for row in "ABC"}
    rows = []
    for k in range(240):
        theta = 0.05 * k
        rows.append([theta, *(coefficients[f"A_{n}"] * math.sin(theta) + coefficients[f"B_{n}"] * math.cos(theta)
                              + coefficients[f"C_{n}"] for n in KINETICS)])
    outs = kernel_run(kernel, rows, 1.0 / 240.0, rate_conversion="hold", **coefficients)
    assert np.max(np.abs(outs)) < 1e-12, "the offsets (O1) at the input angle are not removed"


def test_hold_keeps_the_latest_sample_between_samples(kernel):
    # At 1 kHz, the 240 Hz wheel's latest sample at the end of step k is the last instant j / f_s before
    # (k + 1) h, taken in the step m = floor(j / (f_s h)) that contains it: held, the output is step m's input.
    rows = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(k)] for k in range(200)]
    outs = kernel_run(kernel, rows, 1e-3, rate_conversion="hold")
    for k, out in enumerate(outs):
        j = math.ceil((k + 1) * Fraction(240, 1000)) - 1
        assert out[5] == math.floor(j * Fraction(1000, 240)), f"held sample at the end of step {k}"


def test_linear_is_the_input_ramp_one_sensor_period_late(kernel):
    # Steps on the sensor's grid (h = 1/(4 f_s)), the input a ramp Mz = t at each step's start: the linear
    # conversion gives the ramp delayed by one sensor period, Mz(t) = t − 1/f_s, once two samples are in.
    f_s, h = 240.0, 1.0 / 960.0
    rows = [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, k * h] for k in range(400)]
    outs = kernel_run(kernel, rows, h, f_s=f_s)
    for k in range(8, 400):
        assert outs[k][5] == pytest.approx((k + 1) * h - 1.0 / f_s, abs=1e-12), f"ramp at t = {(k + 1) * h} s"


def test_a_sample_count_that_overflows_is_refused_as_in_python(kernel):
    # t f_s = inf: Python raises on math.ceil, the kernel refuses the step with a message naming t and f_s.
    model, state, c_state = TWINS.make(kernel, {"f_s": 1e308}, (0.0,) * 7)
    with pytest.raises(OverflowError):
        model.step(state, (0.0,) * 7, 10.0)
    with pytest.raises(NativeBuildError, match=r"t f_s = inf at t = 10 s with f_s = 1\.?0*e\+308 Hz"):
        kernel.step(c_state, [0.0] * 7, 10.0)
