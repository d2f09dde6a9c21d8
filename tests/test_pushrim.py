"""Measurement compensation of the pushrim channels (models.md §3): offsets (O1) and rate conversion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wcfmi.errors import InputError, ParameterError
from wcfmi.models.pushrim import (
    KINETICS,
    PushrimCompensator,
    PushrimInputs,
    PushrimParams,
    angle_basis,
    find_recovery,
    fit_offsets,
    remove_offsets,
    to_control_rate,
)
from wcfmi.recordings.smartwheel import PushrimRecording

FS = 240.0


def synthetic_trial(seed: int = 1, n: int = 4800, wheel_rate: float = 2.3) -> tuple[np.ndarray, ...]:
    """Angle over several turns; six channels = offsets A sin θ + B cos θ + C plus rectangular pushes.

    A push starts every 2 s and lasts 0.8 s; the wheel turns at ``wheel_rate`` [rad/s] plus an intra-cycle
    ripple. Returns θ, the offsets alone, the pushes alone, the coefficients (rows A, B, C), the contact mask.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    theta = 0.7 + wheel_rate * t + 0.4 * np.sin(np.pi * t)
    a, b, c = rng.uniform(-6.0, 6.0, size=(3, 6))
    offsets = a * np.sin(theta)[:, np.newaxis] + b * np.cos(theta)[:, np.newaxis] + c
    pushing = (t % 2.0) < 0.8
    pushes = np.where(pushing[:, np.newaxis], rng.uniform(5.0, 20.0, size=6), 0.0)
    return theta, offsets, pushes, np.array([a, b, c]), pushing


def test_offsets_fitted_on_pure_offsets_leave_zero_residual() -> None:
    theta, offsets, _, coefficients, _ = synthetic_trial()
    fitted = fit_offsets(theta, offsets)
    assert np.max(np.abs(fitted - coefficients)) < 1e-12
    assert np.max(np.abs(remove_offsets(theta, offsets, fitted))) < 1e-12


def test_offsets_from_detected_recovery_leave_zero_residual_and_keep_the_pushes() -> None:
    theta, offsets, pushes, _, pushing = synthetic_trial()
    signals = offsets + pushes
    recovery = find_recovery(theta, signals[:, 5])
    corrected = remove_offsets(theta, signals, fit_offsets(theta[recovery], signals[recovery]))
    assert np.max(np.abs(corrected[~pushing])) < 1e-12
    assert np.max(np.abs(corrected - pushes)) < 1e-12


@pytest.mark.parametrize("wheel_rate", [2.3, np.pi])
def test_recovery_is_the_no_contact_samples_minus_the_margin(wheel_rate: float) -> None:
    """Also when every push meets the same wheel angles (one turn per cycle at π rad/s)."""
    theta, offsets, pushes, _, pushing = synthetic_trial(wheel_rate=wheel_rate)
    mz = offsets[:, 5] + pushes[:, 5]
    margin = 6
    widened = pushing.copy()
    for shift in range(1, margin + 1):
        widened[shift:] |= pushing[:-shift]
        widened[:-shift] |= pushing[shift:]
    assert np.array_equal(find_recovery(theta, mz, margin=margin), ~widened)
    assert np.array_equal(find_recovery(theta, mz, margin=0), ~pushing)


def test_recovery_found_under_offsets_larger_than_a_constant_band() -> None:
    """A 3 N.m sinusoid (cambered wheel) spans more than Kinetics Toolkit's 2.24 N.m band about the median."""
    theta, _, _, _, pushing = synthetic_trial()
    mz = 3.0 * np.sin(theta) + 1.0 + np.where(pushing, 15.0, 0.0)
    assert np.array_equal(find_recovery(theta, mz, margin=0), ~pushing)


def test_recovery_refused_on_noise() -> None:
    rng = np.random.default_rng(3)
    theta = np.linspace(0.0, 30.0, 2000)
    with pytest.raises(InputError, match="no recovery found"):
        find_recovery(theta, rng.uniform(-50.0, 50.0, size=2000))


@pytest.mark.parametrize(("call", "message"), [
    (lambda: fit_offsets([0.0, 1.0], [1.0, 2.0]), "at least 3 samples"),
    (lambda: fit_offsets([0.0, 1.0, 2.0], [1.0, 2.0]), "one row per angle"),
    (lambda: fit_offsets([0.0, 1.0, math.nan], [1.0, 2.0, 3.0]), "finite"),
    (lambda: remove_offsets([0.0, 1.0], [[1.0, 2.0], [3.0, 4.0]], [1.0, 2.0, 3.0]), r"shape \(3, 2\)"),
    (lambda: find_recovery([0.0, 1.0, 2.0], [0.0, 0.0, 0.0], tolerance=0.0), "tolerance > 0"),
])
def test_bad_arguments_are_refused(call: object, message: str) -> None:
    with pytest.raises(InputError, match=message):
        call()  # type: ignore[operator]


def test_control_rate_hold_and_linear() -> None:
    t = np.arange(25) / FS
    values = np.column_stack([2.0 * t, -t])
    t_control = np.arange(101) * 1e-3
    linear = to_control_rate(t, values, t_control)
    assert np.max(np.abs(linear - np.column_stack([2.0 * t_control, -t_control]))) < 1e-12
    held = to_control_rate(t, values[:, 0], t_control, method="hold")
    assert np.array_equal(held, 2.0 * t[np.floor(t_control * FS + 1e-9).astype(int)])
    assert to_control_rate(t, values[:, 0], [t[-1]], method="hold")[0] == values[-1, 0]
    with pytest.raises(InputError, match="within the samples' span"):
        to_control_rate(t, values, [t[-1] + 1e-3])


def test_parameters_from_coefficients_round_trip() -> None:
    coefficients = np.arange(18.0).reshape(3, 6) - 9.0
    params = PushrimParams.from_coefficients(coefficients, rate_conversion="hold")
    assert np.array_equal(params.coefficients, coefficients)
    assert (params.A_Fy, params.B_Mz, params.C_Fx) == (coefficients[0, 1], coefficients[1, 5],
                                                        coefficients[2, 0])
    with pytest.raises(InputError, match=r"shape \(3, 6\)"):
        PushrimParams.from_coefficients(coefficients[:, :5])
    with pytest.raises(ParameterError, match="rate_conversion"):
        PushrimParams(rate_conversion="cubic")


def _inputs(theta: np.ndarray, coefficients: np.ndarray, true: np.ndarray) -> dict[str, np.ndarray]:
    raw = angle_basis(theta) @ coefficients + true
    return {"theta": theta, **{f"{name}_raw": raw[:, j] for j, name in enumerate(KINETICS)}}


def test_compensator_hold_takes_the_input_of_the_step_holding_each_sensor_instant() -> None:
    rng = np.random.default_rng(4)
    coefficients = rng.uniform(-5.0, 5.0, size=(3, 6))
    h = 1e-3
    t = np.arange(1001) * h
    theta = 2.0 * t
    true = np.column_stack([np.sin(7.0 * t + j) for j in range(6)])
    comp = PushrimCompensator(PushrimParams.from_coefficients(coefficients, rate_conversion="hold"))
    result = comp.simulate(t, **_inputs(theta, coefficients, true))
    # latest sensor instant n/240 < k/1000 (integers: n < 6k/25), then the step j = floor(25n/6) holding it
    k = np.arange(1, len(t))
    sample = (6 * k - 1) // 25
    step = (25 * sample) // 6
    for j, name in enumerate(KINETICS):
        assert np.max(np.abs(result[name][1:] - true[step, j])) < 1e-12
        assert result[name][0] == 0.0


def test_compensator_on_the_sensor_grid_delays_by_exactly_one_sample() -> None:
    """h = 1/240 s: every step takes one sample, whatever the rounding of the accumulated time."""
    n = 20000
    t = np.arange(n) / FS
    theta = 0.01 * np.arange(n)
    true = np.column_stack([np.cos(0.37 * np.arange(n) + j) for j in range(6)])
    coefficients = np.full((3, 6), 2.0)
    comp = PushrimCompensator(PushrimParams.from_coefficients(coefficients, rate_conversion="hold"))
    result = comp.simulate(t, **_inputs(theta, coefficients, true))
    for j, name in enumerate(KINETICS):
        assert np.max(np.abs(result[name][1:] - true[:-1, j])) < 1e-12


def test_compensator_linear_is_the_ramp_one_sensor_period_late() -> None:
    h = 1.0 / (4 * FS)
    t = np.arange(801) * h
    true = np.column_stack([5.0 * t] * 6)
    comp = PushrimCompensator(PushrimParams())
    result = comp.simulate(t, **_inputs(np.zeros_like(t), np.zeros((3, 6)), true))
    late = t >= 2.0 / FS
    assert np.max(np.abs(result["Mz"][late] - 5.0 * (t[late] - 1.0 / FS))) < 1e-9


def test_compensator_linear_with_steps_longer_than_the_sensor_period_holds_the_last_sample() -> None:
    comp = PushrimCompensator(PushrimParams(C_Mz=1.0))
    state = comp.initial_state()
    for value in (3.0, 7.0, 4.0):
        state, out = comp.step(state, PushrimInputs(Mz_raw=value), 0.01)
        assert out.Mz == value - 1.0


def test_compensator_online_matches_the_offline_removal_on_a_real_trial(offsets_trial: PushrimRecording,
                                                                       baseline: PushrimRecording) -> None:
    trial = offsets_trial
    coefficients = trial.offset_coefficients(baseline=baseline)
    offline = trial.remove_offsets(baseline=baseline).kinetics
    comp = PushrimCompensator(PushrimParams.from_coefficients(coefficients, rate_conversion="hold"))
    raw = trial.kinetics
    result = comp.simulate(trial.time, theta=trial.angle,
                           **{f"{name}_raw": raw[:, j] for j, name in enumerate(KINETICS)})
    for j, name in enumerate(KINETICS):
        assert np.max(np.abs(result[name][1:] - offline[:-1, j])) < 1e-12
