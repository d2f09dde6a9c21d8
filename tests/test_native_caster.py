"""The native CasterEstimator kernel (c/caster_estimator.c) against its Python model (models.md §1, (C1), (C2)).

Both twins are built from the FMU script as native_twins describes and compared at every step.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from native_twins import Twins
from wcfmi.models.caster import steady_angle, straight_line_angle
from wcfmi.native.kernel import KernelLibrary
from wcfmi.native.layout import NativeBuildError

TWINS = Twins("caster_estimator.py")
LAYOUT = TWINS.layout
DEFAULTS = TWINS.defaults
STEPS = 1000


@pytest.fixture(scope="module")
def kernel() -> Iterator[KernelLibrary]:
    """The kernel compiled once for the module; each run sets its parameters."""
    compiled = TWINS.compile()
    yield compiled
    compiled.close()


# --- randomized runs ---------------------------------------------------------------------------------------

SPEED = st.one_of(st.floats(-3.0, 3.0), st.sampled_from([0.0, 3.0, -3.0]), st.floats(-1e-6, 1e-6))
"""Forward speed v [m/s] of a segment: across the chair's range, at rest, at its ends, and tiny motion."""
YAW = st.one_of(st.floats(-6.0, 6.0), st.just(0.0), st.floats(-1e-6, 1e-6))
"""Yaw rate ω [rad/s] of a segment: pivot spins and turns, straight lines, and tiny turns."""
SEGMENT = st.tuples(SPEED, YAW, st.integers(1, 400))
"""(v, ω, steps) of a piece of motion; the run repeats its segments: a sign change of v is a reverse."""

PARAMS: dict[str, st.SearchStrategy[Any]] = {
    "feed": st.sampled_from(["speed", "angle"]),
    "r": st.floats(0.05, 1.0),
    "b": st.floats(0.1, 0.6),
    "x_s": st.floats(0.05, 1.0),
    "y_s": st.one_of(st.just(0.0), st.floats(0.0, 0.5)),
    "d": st.floats(0.005, 0.2),  # u_c/d up to 600 1/s: the stiff case and beyond
    "r_c": st.floats(0.02, 0.2),
    "phi_L0": st.one_of(st.floats(-math.pi, math.pi), st.sampled_from([-math.pi, 0.0, math.pi])),
    "phi_R0": st.one_of(st.floats(-math.pi, math.pi), st.sampled_from([-math.pi, 0.0, math.pi])),
}
"""Every parameter of the FMU across its declared range (a parameter added to the FMU needs a line here)."""


@st.composite
def parameter_values(draw: st.DrawFn) -> dict[str, Any]:
    return {v.name: draw(PARAMS[v.name]) for v in LAYOUT.params}


def wheel_run(segments: list[tuple[float, float, int]], h: float, jitter: bool, noise: float, ticks: bool,
              theta0: tuple[float, float], r: float, b: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Inputs (ω_L, ω_R, θ_L, θ_R) of STEPS steps and the steps h: the segments repeated, with noise.

    The angles are the speeds integrated from ``theta0``, quantized to the SmartWheel's 4096 ticks per turn if
    ``ticks`` (the angle feed then sees ±1-tick jitter).
    """
    rng = np.random.default_rng(seed)
    repeats = -(-STEPS // sum(n for _, _, n in segments))
    v = np.tile(np.concatenate([np.full(n, s) for s, _, n in segments]), repeats)[:STEPS]
    omega = np.tile(np.concatenate([np.full(n, w) for _, w, n in segments]), repeats)[:STEPS]
    v = v + noise * rng.standard_normal(STEPS)
    omega = omega + noise * rng.standard_normal(STEPS)
    steps = h * rng.uniform(0.5, 1.0, STEPS) if jitter else np.full(STEPS, h)
    wheel_l, wheel_r = (v - omega * b) / r, (v + omega * b) / r
    theta = np.array(theta0) + np.cumsum(np.column_stack([wheel_l, wheel_r]) * steps[:, None], axis=0)
    if ticks:
        tick = 2.0 * math.pi / 4096
        theta = np.round(theta / tick) * tick
    return np.column_stack([wheel_l, wheel_r, theta]), steps


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(values=parameter_values(), segments=st.lists(SEGMENT, min_size=1, max_size=6), h=st.floats(1e-4, 2e-2),
       jitter=st.booleans(), noise=st.sampled_from([0.0, 1e-3, 0.3]), ticks=st.booleans(),
       theta0=st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), seed=st.integers(0, 2**32 - 1))
def test_equals_the_python_model_at_every_step(kernel, values, segments, h, jitter, noise, ticks, theta0, seed):
    inputs, steps = wheel_run(segments, h, jitter, noise, ticks, theta0, values["r"], values["b"], seed)
    speeds = [v for v, _, _ in segments]
    if any(a * b < 0.0 for a, b in zip(speeds, speeds[1:] + speeds[:1], strict=True)):
        event("reverse (caster flip)")
    if any(v == 0.0 and w != 0.0 for v, w, _ in segments):
        event("pivot spin")
    if max(abs(v) for v in speeds) / values["d"] >= 60.0:
        event("stiff: |v|/d >= 60 1/s")
    TWINS.run(kernel, values, inputs, steps, (0.0, 0.0, *theta0))


# --- closed forms through the kernel (a wrong kernel shows a physical message) ------------------------------

def kernel_run(kernel: KernelLibrary, state: Sequence[float], v: float, omega: float, h: float, n: int,
               **values: Any) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """The kernel alone over n steps of h with (v, ω) held, wheel speeds from the default geometry."""
    TWINS.set_params(kernel, values)
    r, b = DEFAULTS["r"], DEFAULTS["b"]
    row = [(v - omega * b) / r, (v + omega * b) / r, 0.0, 0.0]
    rows = []
    for _ in range(n):
        state, out = kernel.step(state, row, h)
        rows.append((state, out))
    return rows


@pytest.mark.parametrize("v", [1.0, -1.0])
def test_straight_line_closed_form_forward_and_reverse(kernel, v):
    # tan(φ/2) = tan(φ0/2) exp(−s/d) (§1): aligning over distance forward; reversing, the casters flip away
    # from 0 towards ±π (s < 0) and the closed form holds all the way.
    d = DEFAULTS["d"]
    rows = kernel_run(kernel, (2.9, -0.1, 0.0, 0.0, 0.0, 0.0), v, 0.0, 1e-3, 500)
    for k, (_, out) in enumerate(rows):
        s = v * 1e-3 * (k + 1)
        assert out[0] == pytest.approx(straight_line_angle(2.9, s, d), abs=1e-12), f"left caster at s = {s} m"
        assert out[1] == pytest.approx(straight_line_angle(-0.1, s, d), abs=1e-12), f"right caster at s = {s} m"
    if v < 0.0:  # the caster flip: after 10 d of reverse both casters lead their swivels, to within 0.6°
        assert abs(rows[-1][1][0]) > math.pi - 0.01 and abs(rows[-1][1][1]) > math.pi - 0.01


def test_caster_wheel_spins_at_the_chairs_speed_when_aligned(kernel):
    # (C2): trailing straight (φ = 0) on a straight line, u_c = v, spin u_c / r_c.
    (_, out), = kernel_run(kernel, (0.0,) * 6, 1.5, 0.0, 1e-3, 1)
    assert out[2] == pytest.approx(1.5 / DEFAULTS["r_c"], rel=1e-15)
    assert out[3] == pytest.approx(1.5 / DEFAULTS["r_c"], rel=1e-15)


@pytest.mark.parametrize(("v", "omega"), [(1.0, 1.0), (0.0, 1.0), (1.0, -0.5)])
def test_steady_turn_reaches_the_stable_equilibrium(kernel, v, omega):
    # K2, K3: in a steady motion each caster settles at φ* = atan2(v_sy, v_sx) − asin(ω d/|V_S|).
    y_s, x_s, d = DEFAULTS["y_s"], DEFAULTS["x_s"], DEFAULTS["d"]
    state, out = kernel_run(kernel, (0.0,) * 6, v, omega, 1e-2, 1000)[-1]
    assert out[0] == pytest.approx(steady_angle(v, omega, x_s, y_s, d), abs=1e-9), "left caster"
    assert out[1] == pytest.approx(steady_angle(v, omega, x_s, -y_s, d), abs=1e-9), "right caster"
    assert state[0] == pytest.approx(out[0], abs=1e-12), "a steady turn unwinds nothing: φ stays in (−π, π]"


def test_continuous_angle_winds_where_no_equilibrium_exists_and_only_the_output_wraps(kernel):
    # With the swivel behind the trail (x_s = 0.03 m < d) at the instantaneous centre's abscissa (v = ω y_s),
    # |V_S| = |ω| x_s < |ω| d: (C1) has no equilibrium and the left caster keeps turning, about −ω. Its
    # continuous angle winds over turns; its output stays in (−π, π], the same angle.
    omega = 10.0
    *_, (state, out) = kernel_run(kernel, (0.0,) * 6, omega * DEFAULTS["y_s"], omega, 1e-2, 200, x_s=0.03)
    assert state[0] < -4 * math.pi
    assert -math.pi < out[0] <= math.pi and math.remainder(state[0], 2 * math.pi) == out[0]


def test_angle_feed_takes_the_first_difference_over_the_step(kernel):
    # The angle feed is the speed feed with ω = Δθ/h: wheel angles that advance by ω h each step give the
    # speed feed's angles (to rounding of the difference).
    h, w_l, w_r = 1e-3, 2.0, 4.0
    s_state = a_state = (0.5, -0.5, 0.0, 0.0, 0.0, 0.0)
    TWINS.set_params(kernel, {})
    for _ in range(300):
        s_state, s_out = kernel.step(s_state, [w_l, w_r, 0.0, 0.0], h)
    TWINS.set_params(kernel, {"feed": "angle"})
    for k in range(1, 301):
        a_state, a_out = kernel.step(a_state, [0.0, 0.0, w_l * h * k, w_r * h * k], h)
    assert a_out == pytest.approx(s_out, rel=1e-9, abs=1e-9)


def test_a_step_whose_turn_cannot_be_counted_is_refused_as_in_python(kernel):
    # A wheel speed of 1e300 rad/s: R² overflows and the count of pieces is infinite; Python raises on
    # math.ceil, the kernel refuses the step with a message naming the turn.
    model, state, c_state = TWINS.make(kernel, {}, (0.0,) * 4)
    with pytest.raises(OverflowError):
        model.step(state, (1e300, -1e300, 0.0, 0.0), 1e-3)
    with pytest.raises(NativeBuildError, match="would turn by up to inf rad"):
        kernel.step(c_state, [1e300, -1e300, 0.0, 0.0], 1e-3)
