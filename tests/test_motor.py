"""Motor plant of the ergometer (models.md §3, "Motor plant"): closed form, saturation, rest, bad input."""

from __future__ import annotations

import math
import timeit

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from wcfmi.errors import InputError, ParameterError
from wcfmi.models.motor import (
    MotorParams,
    MotorPlant,
    encoder_angle,
    encoder_speed,
    expm,
    friction_torque,
    loop_matrices,
    saturated_matrices,
)


def closed_loop_step(p: MotorParams, t: np.ndarray, h: float, *, disturbance: bool = False) -> np.ndarray:
    """Unit-step response of the linearised loop (P1)-(P3) from its transfer function, delayed by h if given.

    ω/ω_c = (K_p s + K_i) / D(s) and ω/M = s (τ_c s + 1) / D(s), D = τ_c I s³ + (I + τ_c b_v) s² + (b_v + K_p) s
    + K_i: an independent route (scipy's LTI step response) to what the plant integrates.
    """
    inertia = p.inertia
    den = [p.tau_c * inertia, inertia + p.tau_c * p.b_v, p.b_v + p.K_p, p.K_i]
    num = [p.tau_c, 1.0, 0.0] if disturbance else [p.K_p, p.K_i]
    delay = h if p.delay_cycles and not disturbance else 0.0
    shifted = t - delay
    out = np.zeros_like(t)
    live = shifted >= -1e-12
    _, y = scipy.signal.step(scipy.signal.lti(num, den), T=np.maximum(shifted[live], 0.0))
    out[live] = y
    return out


def run(plant: MotorPlant, state: tuple, inputs: tuple, h: float, n: int) -> tuple[np.ndarray, list]:
    states = [state]
    for _ in range(n):
        state, _ = plant.step(state, inputs, h)
        states.append(state)
    return np.arange(n + 1) * h, states


@pytest.mark.parametrize("h", [1e-3, 5e-3, 20e-3])
def test_velocity_step_matches_closed_form(h: float) -> None:
    # Step of the command 1 -> 1.5 rad/s from the steady state at 1 rad/s (Coulomb term saturated there:
    # tanh(100) = 1, so the loop is exactly linear). The plant integrates (P1)-(P3) exactly, so the true wheel
    # speed must follow the closed form to rounding: tolerance 1e-9 rad/s, at steps up to 20 ms; the one-step
    # transport delay shifts it by h.
    plant = MotorPlant()
    p = plant.params
    t, states = run(plant, plant.steady_state(1.0, 1.0), plant.Inputs(1.5, 1.0), h, round(0.3 / h))
    expected = 1.0 + 0.5 * closed_loop_step(p, t, h)
    omega = np.array([s.omega_L for s in states])
    assert np.max(np.abs(omega - expected)) < 1e-9
    assert np.max(np.abs([s.omega_R - 1.0 for s in states])) < 1e-12     # the other side is untouched
    assert omega[-1] == pytest.approx(1.5, abs=1e-3)                       # integral action: no offset


def test_hand_moment_step_matches_closed_form() -> None:
    # The hand moment acts on the real wheel at once (no transport delay): ω/M of the linearised loop.
    plant = MotorPlant()
    h = 1e-3
    t, states = run(plant, plant.steady_state(2.0, 2.0), plant.Inputs(2.0, 2.0, M_L=20.0), h, 300)
    expected = 2.0 + 20.0 * closed_loop_step(plant.params, t, h, disturbance=True)
    omega = np.array([s.omega_L for s in states])
    assert np.max(np.abs(omega - expected)) < 1e-9
    # the drive rejects the push: the wheel is back within 1 mrad/s after 0.3 s, the motor torque opposes M
    assert abs(omega[-1] - 2.0) < 1e-3
    assert states[-1].tau_L == pytest.approx(friction_torque(2.0, 1.0, 0.02, 0.01) - 20.0, abs=0.05)


def test_saturation_sets_flag_limits_torque_and_winds_up_nothing() -> None:
    plant = MotorPlant()
    p = plant.params
    h = 1e-3
    state = plant.initial_state()
    outs = []
    for _ in range(200):
        state, y = plant.step(state, plant.Inputs(8.0, 0.5), h)
        outs.append(y)
    tau = np.array([y.tau_m_L for y in outs])
    sat = np.array([y.sat_L for y in outs])
    omega = np.array([y.omega_L for y in outs])
    assert np.all(np.abs(tau) <= p.tau_lim * (1 + 1e-12))
    assert sat[5] == 1.0 and sat[-1] == 0.0 and set(np.unique(sat)) == {0.0, 1.0}
    assert all(y.sat_R == 0.0 for y in outs)                 # a 0.5 rad/s step stays linear
    # while saturated the wheel accelerates at (τ_lim − T_c − b_v ω)/I (P1), the torque at its limit
    k = np.flatnonzero(sat)[1:-2]
    accel = np.diff(omega)[k[:-1]] / h
    expected = (p.tau_lim - p.T_c - p.b_v * omega[k[:-1]]) / p.inertia
    assert np.max(np.abs(accel / expected - 1.0)) < 0.01
    # conditional integration: the integrator held, so the wheel overshoots 8 rad/s by less than 0.5 %
    assert omega.max() < 8.0 * 1.005
    assert omega[-1] == pytest.approx(8.0, abs=0.01)


@pytest.mark.parametrize(("command", "tolerance", "order"), [(8.0, 2.5e-3, 1.6), (0.3, 5e-4, 1.0)])
def test_switches_converge_with_substep(command: float, tolerance: float, order: float) -> None:
    # Saturation switches (8 rad/s step from rest) and the Coulomb term's breakaway (0.3 rad/s step, no
    # saturation) are resolved at the sub-step: with 20 ms caller steps, the default 1 ms sub-step stays within
    # `tolerance` of the step size of a 10 µs reference. The saturation error is first order (halving the
    # sub-step halves it); the breakaway's (1.6e-4 of the step) comes from its first 0.5 ms, where the friction
    # the implicit step implies is held at T_c, and does not grow with the sub-step.
    def trajectory(h_max: float) -> np.ndarray:
        plant = MotorPlant(MotorParams(h_max=h_max))
        _, states = run(plant, plant.initial_state(), plant.Inputs(command, -command), 20e-3, 10)
        return np.array([[s.omega_L, s.omega_R] for s in states])

    reference = trajectory(10e-6)
    errors = [np.max(np.abs(trajectory(h_max) - reference)) for h_max in (1e-3, 0.5e-3)]
    assert errors[0] < tolerance * command
    assert errors[0] / errors[1] >= order * (1 - 1e-9)
    assert np.allclose(reference[:, 0], -reference[:, 1], atol=1e-9)     # odd symmetry of (P1)-(P3)


@pytest.mark.parametrize("h", [1e-3, 20e-3])
def test_nothing_drifts_at_zero_command(h: float) -> None:
    # Zero command, no hand moment, 120 s, starting from a disturbed drive (wheel turning 0.05 rad/s, torque
    # and integrator off balance): the wheel stops, stays stopped (no creep of a single count over the last
    # 60 s) and no state wanders, even with the stiff Coulomb term (T_c/ω_ε = 100 N.m.s/rad) at 20 ms steps.
    plant = MotorPlant()
    state = plant.initial_state(omega_L=0.05, tau_L=0.3, z_L=-0.2, omega_R=-0.02, z_R=0.1)
    zero = plant.Inputs()
    n = round(60.0 / h)
    for _ in range(n):
        state, y0 = plant.step(state, zero, h)
    for _ in range(n):
        state, y = plant.step(state, zero, h)
        assert y.theta_L == y0.theta_L and y.theta_R == y0.theta_R
        assert y.omega_L == 0.0 and y.omega_R == 0.0
    assert max(abs(v) for v in state) < 1e-3
    assert max(abs(state.omega_L), abs(state.omega_R), abs(state.tau_L), abs(state.tau_R)) < 1e-12


def test_exact_rest_stays_exactly_at_rest() -> None:
    plant = MotorPlant()
    state = plant.initial_state()
    for _ in range(1000):
        state, y = plant.step(state, plant.Inputs(), 1e-3)
    assert all(v == 0.0 for v in state) and all(v == 0.0 for v in y)


def test_encoder_quantisation() -> None:
    p = MotorParams()
    q = p.angle_quantum
    assert q == pytest.approx(2 * math.pi / (2**24 * 6))
    plant = MotorPlant()
    for theta, omega in [(0.123456789, 2.5), (-3.7, -1.25), (100.0, 0.0)]:
        y = plant.outputs(plant.initial_state(theta_L=theta, omega_L=omega))
        assert theta - q < y.theta_L <= theta
        assert y.theta_L == encoder_angle(theta, q)
        assert y.omega_L == pytest.approx(encoder_speed(theta, omega, q, p.T_vel), abs=1e-12)
        assert abs(y.omega_L - omega) <= q / p.T_vel                 # within one count per window
    coarse = MotorParams(counts=4096)
    y = MotorPlant(coarse).outputs(MotorPlant(coarse).initial_state(theta_L=1.0, omega_L=0.5))
    assert y.omega_L == 0.0                                          # less than a count in 62.5 µs
    qc = coarse.angle_quantum
    assert y.theta_L == pytest.approx(math.floor(1.0 / qc) * qc) and 1.0 - y.theta_L < qc


def test_delay_can_be_removed() -> None:
    fast = MotorPlant(MotorParams(delay_cycles=0))
    slow = MotorPlant()
    u = fast.Inputs(1.0, 1.0)
    s_fast, _ = fast.step(fast.initial_state(), u, 1e-3)
    s_slow, _ = slow.step(slow.initial_state(), u, 1e-3)
    assert s_fast.omega_L > 1e-3 and s_slow.omega_L == 0.0


@pytest.mark.parametrize("h", [1e-5, 1e-3, 2e-2, 0.3])
@pytest.mark.parametrize("values", [{}, {"tau_c": 1e-2, "K_p": 500.0, "K_i": 1e5, "b_v": 3.0}])
def test_expm_equals_scipy(h: float, values: dict[str, float]) -> None:
    # The plant's own matrix exponential (plain floats, so that the native kernel can equal it) is as accurate
    # as scipy's on the Van Loan blocks it exponentiates: both within 1e-13 of the block's largest entry.
    p = MotorParams(**values)
    for A, B in (loop_matrices(p), saturated_matrices(p)):
        n, m = B.shape
        block = np.zeros((n + m, n + m))
        block[:n, :n], block[:n, n:] = A, B
        reference = scipy.linalg.expm(block * h)
        ours = np.array(expm((block * h).tolist()))
        assert np.max(np.abs(ours - reference)) <= 1e-13 * np.max(np.abs(reference))


def test_expm_of_a_rotation() -> None:
    # e^{[[0, w], [-w, 0]]} is the rotation by w: a closed form beside the plant's (here scaled 2^4 times).
    w = 100.0
    (c, s), (minus_s, c2) = expm([[0.0, w], [-w, 0.0]])
    assert c == pytest.approx(math.cos(w), abs=1e-13) and c2 == pytest.approx(math.cos(w), abs=1e-13)
    assert s == pytest.approx(math.sin(w), abs=1e-13) and minus_s == pytest.approx(-math.sin(w), abs=1e-13)


def test_defaults_are_the_documented_device() -> None:
    p = MotorParams()
    assert p.ratio == pytest.approx(6.0)
    assert p.inertia == pytest.approx(0.10 + 36 * 1.7e-3)
    assert p.tau_lim == pytest.approx(60.0)
    assert p.K_p / p.inertia == pytest.approx(2 * math.pi * 75.0)       # AKD slider default bandwidth
    assert p.K_i / p.K_p == pytest.approx(2 * math.pi * 5.0)            # VL.KI = 75 · 0.08 − 1 Hz


@pytest.mark.parametrize(("field", "value", "words"), [
    ("I_m", -1e-3, ["I_m", "-0.001", "kg.m2"]),
    ("K_p", 0.0, ["K_p", "0.0", "N.m.s/rad"]),
    ("K_i", 0.0, ["K_i", "0.0", "N.m/rad"]),
    ("tau_c", 0.0, ["tau_c", "0.0", "s"]),
    ("r_roll", float("nan"), ["r_roll", "nan", "m"]),
    ("delay_cycles", 0.5, ["delay_cycles", "0.5", "0 or 1"]),
])
def test_invalid_parameters_are_named(field: str, value: float, words: list[str]) -> None:
    with pytest.raises(ParameterError) as err:
        MotorParams(**{field: value})
    assert all(w in str(err.value) for w in words)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_inputs_are_rejected(bad: float) -> None:
    plant = MotorPlant()
    with pytest.raises(InputError) as err:
        plant.step(plant.initial_state(), plant.Inputs(tau_ff_R=bad), 1e-3)
    assert "tau_ff_R" in str(err.value) and "N.m" in str(err.value) and repr(bad) in str(err.value)
    with pytest.raises(InputError, match="step h"):
        plant.step(plant.initial_state(), plant.Inputs(), 0.0)


def test_cost_per_step() -> None:
    plant = MotorPlant()
    state, inputs = plant.steady_state(3.0, 2.5), plant.Inputs(3.0, 2.5, 1.0, 1.0, 5.0, 5.0)
    cost = min(timeit.repeat(lambda: plant.step(state, inputs, 1e-3), number=5000, repeat=5)) / 5000
    print(f"\nMotorPlant.step (1 ms, both sides, moving): {cost * 1e6:.2f} µs")
    assert cost < 50e-6      # generous: shared machine; the figure is printed


def test_hand_inertia_and_damping_are_the_wheels_own():
    # (P4): a hand of inertia I_h and damping B_h gripping the rim, applied by the plant with its own state, is a
    # wheel of inertia I + I_h and viscous friction b_v + B_h (the same loop, other parameters). Its stiffness
    # K_h referred to θ_ref = θ_0 with no free moment holds the wheel's spring at θ_0: at θ_0 it adds nothing.
    p = MotorParams()
    I_h, B_h, K_h = 0.109, 1.46, 21.9
    hand, heavier = MotorPlant(p), MotorPlant(p.replace(I_w=p.I_w + I_h, b_v=p.b_v + B_h))
    a, b = hand.initial_state(), heavier.initial_state()
    for k in range(2000):
        cmd = 3.0 * math.sin(4.0 * k * 1e-3)
        a, _ = hand.step(a, (cmd, cmd, 0.0, 0.0, 5.0, -5.0, 0.0, 0.0, B_h, B_h, I_h, I_h, 0.0, 0.0), 1e-3)
        b, _ = heavier.step(b, (cmd, cmd, 0.0, 0.0, 5.0, -5.0) + (0.0,) * 8, 1e-3)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    spring = MotorPlant(p)
    held = spring.initial_state(theta_L=0.7, theta_R=0.7)
    free = spring.initial_state(theta_L=0.7, theta_R=0.7)
    for _ in range(50):
        held, _ = spring.step(held, (0.0,) * 6 + (K_h, K_h) + (0.0,) * 4 + (0.7, 0.7), 1e-3)
        free, _ = spring.step(free, (0.0,) * 14, 1e-3)
    assert held == free


def test_the_hands_spring_is_referred_to_the_hands_planned_angle_not_to_zero():
    # (P4) referred to θ_ref: a wheel 10⁴ rad further on (a long run), with θ_ref as far on, moves as the wheel near 0
    # with the same free moment, to rounding (K_h (θ − θ_ref) is the same stretch); and the same wheel given the form
    # referred to θ = 0 instead, M_free + K_h θ_ref with θ_ref = 0 (the old convention), moves alike to rounding.
    p = MotorParams()
    I_h, B_h, K_h, far = 0.109, 1.46, 21.9, 1e4
    plant = MotorPlant(p)
    near, moved, absolute = (plant.initial_state(theta_L=th, theta_R=-th) for th in (0.1, far + 0.1, far + 0.1))
    for k in range(2000):
        cmd = 3.0 * math.sin(4.0 * k * 1e-3)
        push = (cmd, -cmd, 0.0, 0.0, 8.0, -8.0, K_h, K_h, B_h, B_h, I_h, I_h)
        near, _ = plant.step(near, (*push, 0.3, -0.3), 1e-3)
        moved, _ = plant.step(moved, (*push, far + 0.3, -far - 0.3), 1e-3)
        old = (cmd, -cmd, 0.0, 0.0, 8.0 + K_h * (far + 0.3), -8.0 - K_h * (far + 0.3), *push[6:], 0.0, 0.0)
        absolute, _ = plant.step(absolute, old, 1e-3)
    assert abs(near.omega_L) > 0.5
    for state in (moved, absolute):
        assert state.omega_L == pytest.approx(near.omega_L, rel=1e-8)
        assert state.omega_R == pytest.approx(near.omega_R, rel=1e-8)
        assert state.theta_L - far == pytest.approx(near.theta_L, abs=1e-8)
        assert state.theta_R + far == pytest.approx(near.theta_R, abs=1e-8)


def test_negative_hand_impedance_is_refused():
    plant = MotorPlant()
    with pytest.raises(InputError, match=r"input I_h = -0\.1 kg\.m2 must be >= 0"):
        plant.step(plant.initial_state(), (0.0,) * 10 + (-0.1, 0.0, 0.0, 0.0), 1e-3)
