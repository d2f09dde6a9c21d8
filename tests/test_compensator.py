"""Haptic-interface compensators (models.md §3, "Compensators"): accuracy on a push pattern, Bode, limits, input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wcfmi.errors import InputError, ParameterError
from wcfmi.models.compensator import (
    Compensator,
    CompensatorParams,
    lead_coefficients,
    lead_step,
)
from wcfmi.models.merit import ergometer_frequency_response, tracking_error
from wcfmi.models.motor import MotorParams, MotorPlant, coulomb_friction
from wcfmi.models.wheelchair import ChairParams, Wheelchair

H = 1e-3


def push(t: float, peak: float, *, cadence: float = 1.0, duty: float = 0.4, start: float = 0.2) -> float:
    """Smooth push pulses: peak sin²(π τ/T_p) during the push of T_p = duty/cadence, 0 in recovery [N.m]."""
    if t < start:
        return 0.0
    phase = ((t - start) * cadence) % 1.0
    return peak * math.sin(math.pi * phase / duty) ** 2 if phase < duty else 0.0


def ergometer_run(compensator: Compensator | None, *, duration: float = 6.0) -> tuple[np.ndarray, np.ndarray]:
    """Start-up from rest, pushes of 35 N·m (left) and 25 N·m (right) peak at 1 Hz, WSC chair, default plant.

    Jacobi exchange every H: at t_k each component reads the others' outputs at t_k. The same hand moments
    act on the real wheels (plant input M) and feed the virtual chair and the compensator (measured exactly
    here; the pushrim's own compensation is another component). Returns ω* and ω_wheel (measured), (n, 2).
    """
    chair, plant = Wheelchair(ChairParams(dynamics="WSC")), MotorPlant()
    c_state, p_state = chair.initial_state(), plant.initial_state()
    c_out, p_out = chair.outputs(c_state), plant.outputs(p_state)
    q_state = None if compensator is None else compensator.initial_state()
    ref, wheel = [], []
    for k in range(round(duration / H)):
        t = k * H
        M_L, M_R = push(t, 35.0), push(t, 25.0)
        ref.append((c_out.omega_L, c_out.omega_R))
        wheel.append((p_out.omega_L, p_out.omega_R))
        if compensator is None or q_state is None:
            p_in = plant.Inputs(c_out.omega_L, c_out.omega_R, 0.0, 0.0, M_L, M_R)
        else:
            q = compensator.outputs(q_state)
            p_in = plant.Inputs(q.omega_cmd_L, q.omega_cmd_R, q.tau_ff_L, q.tau_ff_R, M_L, M_R)
            q_state, _ = compensator.step(q_state, compensator.Inputs(c_out.omega_L, c_out.omega_R, M_L, M_R), H)
        c_state, c_out = chair.step(c_state, chair.Inputs(M_L, M_R), H)
        p_state, p_out = plant.step(p_state, p_in, H)
    return np.asarray(ref), np.asarray(wheel)


def errors(ref: np.ndarray, wheel: np.ndarray) -> list[float]:
    return [tracking_error(wheel[:, i], ref[:, i]) for i in range(2)]


def test_tracking_error_on_a_push_pattern() -> None:
    # models.md §3 [P]: the wheels followed the simulated wheel speeds with 0.9 % RMS error.
    ref, with_comp = ergometer_run(Compensator())
    _, without = ergometer_run(None)
    e_with, e_without = errors(ref, with_comp), errors(ref, without)
    _, lead_only = ergometer_run(Compensator(CompensatorParams(I_dev=0.0, T_c=0.0, b_v=0.0, k_M=0.0)))
    _, no_hand_ff = ergometer_run(Compensator(CompensatorParams(k_M=0.0)))
    print(f"\nRMS tracking error (left, right), push pattern 35/25 N·m at 1 Hz, WSC, 6 s from rest "
          f"(ω* peak {ref.max():.2f} rad/s, RMS {np.sqrt(np.mean(ref**2)):.2f} rad/s):")
    for name, e in [("compensated", e_with), ("uncompensated", e_without),
                    ("lead pre-filter only", errors(ref, lead_only)),
                    ("lead + inertia/friction, no hand-moment feed-forward", errors(ref, no_hand_ff))]:
        print(f"  {name:55s} {100 * e[0]:.3f} %  {100 * e[1]:.3f} %")
    assert ref.max() > 5.0 and np.ptp(ref[:, 0] - ref[:, 1]) > 0.3     # a real push, and it turns
    assert max(e_with) <= 0.009
    assert min(e_without) > 5 * max(e_with)


def test_tracking_survives_a_wrong_device_model() -> None:
    # The drive's PI loop absorbs what the feed-forward gets wrong: inertia 20 % low, friction half the real
    # one, and a hand-moment measurement 10 % low still track within the paper's 0.9 %.
    p = MotorParams()
    wrong = CompensatorParams(I_dev=0.8 * p.inertia, T_c=0.5 * p.T_c, b_v=0.5 * p.b_v, k_M=0.9)
    ref, wheel = ergometer_run(Compensator(wrong))
    e = errors(ref, wheel)
    print(f"\nRMS tracking error with a wrong device model: {100 * e[0]:.3f} %  {100 * e[1]:.3f} %")
    assert max(e) <= 0.009


def test_bode_with_and_without_compensation() -> None:
    freqs = [0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0]
    _, mag_c, ph_c = ergometer_frequency_response(freqs)
    _, mag_u, ph_u = ergometer_frequency_response(freqs, compensated=False)
    db_c, db_u = 20 * np.log10(mag_c), 20 * np.log10(mag_u)
    print("\n|ω_wheel/ω*| and phase, ω* = 3 + 0.5 sin(2π f t) rad/s, h = 1 ms")
    print("   f [Hz] | compensated: gain [dB]  phase [°] | uncompensated: gain [dB]  phase [°]")
    for row in zip(freqs, db_c, ph_c, db_u, ph_u, strict=True):
        print("  {:6.1f}  |            {:9.4f}  {:9.3f} |              {:9.4f}  {:9.3f}".format(*row))
    # compensated: flat to 0.3 dB and 0.2° up to 10 Hz; uncompensated: the 2.5-step delay and the PI loop's lag
    assert np.all(np.abs(db_c) < 0.3) and np.all(np.abs(ph_c) < 0.2)
    assert np.all(ph_u < 0.0) and ph_u[-1] < -5.0
    assert np.all(np.abs(ph_u[1:]) > 10 * np.abs(ph_c[1:]))


def test_lead_prefilter_is_tustins_discretisation() -> None:
    tau_v, tau_f = 3.5e-3, 1e-3
    for h in (1e-3, 20e-3):
        b0, b1, a1 = lead_coefficients(tau_v, tau_f, h)
        assert abs(a1) < 1.0                                          # stable at any step

        def response(w: float, b0: float = b0, b1: float = b1, a1: float = a1, h: float = h) -> complex:
            return complex((b0 + b1 * np.exp(-1j * w * h)) / (1 + a1 * np.exp(-1j * w * h)))

        assert response(0.0) == pytest.approx(1.0)                    # DC gain 1
        assert abs(response(math.pi / h)) == pytest.approx(tau_v / tau_f)   # Nyquist gain τ_v/τ_f
        w = 2 * math.pi * 0.1                                       # low frequency: advance τ_v − τ_f
        assert np.angle(response(w)) / w == pytest.approx(tau_v - tau_f, rel=1e-3)
    # a ramp comes out advanced by exactly τ_v − τ_f, once the pole −1/3 has died out
    b0, b1, a1 = lead_coefficients(tau_v, tau_f, H)
    u_prev = y_prev = 0.0
    for k in range(60):
        u = 2.0 * k * H
        u_prev, y_prev = u, lead_step(u, u_prev, y_prev, b0, b1, a1)
    assert y_prev == pytest.approx(2.0 * (59 * H + tau_v - tau_f), abs=1e-12)


def test_feedforward_on_a_ramp() -> None:
    # (F1) on a ramp ω* = 1 + α t with a steady hand moment: ω_cmd is the ramp advanced by τ_v − τ_f and
    # τ_ff = I α + T_c s(ω_cmd) + b_v ω_cmd − k_M M exactly.
    comp = Compensator()
    p = comp.params
    alpha, M = 4.0, 12.0
    state = comp.steady_state(1.0, 1.0)
    for k in range(80):
        t = k * H
        state, out = comp.step(state, comp.Inputs(1.0 + alpha * t, 1.0, M, 0.0), H)
    cmd = 1.0 + alpha * (79 * H + p.tau_v - p.tau_f)
    assert out.omega_cmd_L == pytest.approx(cmd, abs=1e-12)
    expected = p.I_dev * alpha + coulomb_friction(cmd, p.T_c, p.omega_eps) + p.b_v * cmd - M
    assert out.tau_ff_L == pytest.approx(expected, abs=1e-9)
    assert out.omega_cmd_R == pytest.approx(1.0, abs=1e-12)
    assert out.tau_ff_R == pytest.approx(coulomb_friction(1.0, 1.0, 0.01) + 0.02)
    assert p.I_dev == MotorParams().inertia                           # the device it feeds forward


def test_speed_and_acceleration_limits_flag() -> None:
    comp = Compensator(CompensatorParams(omega_max=5.0, alpha_max=100.0))
    state = comp.initial_state()
    outs = []
    for _ in range(100):
        state, out = comp.step(state, comp.Inputs(8.0, -2.0), H)
        outs.append(out)
    cmd = np.array([o.omega_cmd_L for o in outs])
    assert np.all(np.diff(np.concatenate([[0.0], cmd])) <= 100.0 * H + 1e-12)   # rate limited
    assert outs[0].a_lim_L == 1.0 and outs[0].omega_cmd_L == pytest.approx(0.1)
    assert outs[-1].omega_cmd_L == 5.0 and outs[-1].v_lim_L == 1.0 and outs[-1].a_lim_L == 0.0
    assert outs[-1].omega_cmd_R == pytest.approx(-2.0) and outs[-1].v_lim_R == 0.0 and outs[-1].a_lim_R == 0.0
    assert outs[0].tau_ff_L == pytest.approx(comp.params.I_dev * 100.0 + coulomb_friction(0.1, 1.0, 0.01)
                                             + 0.02 * 0.1)          # the feed-forward follows the limited command


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_inputs_are_rejected(bad: float) -> None:
    comp = Compensator()
    with pytest.raises(InputError) as err:
        comp.step(comp.initial_state(), comp.Inputs(omega_ref_L=bad), H)
    assert "omega_ref_L" in str(err.value) and "rad/s" in str(err.value) and repr(bad) in str(err.value)
    with pytest.raises(InputError) as err:
        comp.step(comp.initial_state(), comp.Inputs(M_R=bad), H)
    assert "M_R" in str(err.value) and "N.m" in str(err.value)


@pytest.mark.parametrize(("changes", "words"), [
    ({"tau_v": 0.5e-3}, ["tau_v", "0.0005", "s", "tau_f"]),
    ({"I_dev": -0.1}, ["I_dev", "-0.1", "kg.m2"]),
    ({"alpha_max": 0.0}, ["alpha_max", "0.0", "rad/s2"]),
    ({"k_M": 1.5}, ["k_M", "1.5", "<= 1"]),
    ({"tau_f": float("inf")}, ["tau_f", "inf", "s"]),
])
def test_invalid_parameters_are_named(changes: dict[str, float], words: list[str]) -> None:
    with pytest.raises(ParameterError) as err:
        CompensatorParams(**changes)
    assert all(w in str(err.value) for w in words)
