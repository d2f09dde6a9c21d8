"""Per-push metrics (models.md §4, check K10): detection by hysteresis, recovery of a synthetic user's pushes."""

import math
import warnings

import numpy as np
import pytest

from wcfmi.errors import InputError, ParameterError
from wcfmi.models.propulsion.pushes import METRICS, PushParams, detect_pushes, push_metrics
from wcfmi.models.propulsion.synthetic import SyntheticUser, SyntheticUserParams

FS = 240.0  # SmartWheel sampling rate [Hz] (models.md §3)
DT = 1.0 / FS


def boxcar_push(t: np.ndarray, start: float, stop: float) -> np.ndarray:
    return ((t >= start) & (t < stop)).astype(float)


def test_k10_mef_and_power_of_a_steady_push():
    # models.md §6, K10: Mz = 8 N·m, r_h = 0.27 m, F_tot = 50 N, ω = 3 rad/s -> MEF = 59.3 %, power 24 W.
    t = np.arange(0.0, 2.0, DT)
    on = boxcar_push(t, 0.5, 1.25)
    res = push_metrics(t, 8.0 * on, Fx=30.0 * on, Fy=-40.0 * on, Fz=0.0 * on, omega=np.full(t.size, 3.0))
    [row] = res.table
    assert res.signal == "force"
    assert row["MEF_mean"] == pytest.approx(59.3, abs=0.05)
    assert row["MEF_peak"] == pytest.approx(59.3, abs=0.05)
    assert row["P_mean"] == pytest.approx(24.0, abs=0.5)
    assert row["push_time"] == pytest.approx(0.75, abs=DT)
    # 8 N·m at 3 rad/s for 0.75 s, to one sample of the push's edges (24 W × Δt)
    assert row["work"] == pytest.approx(8.0 * 3.0 * 0.75, abs=24.0 * DT)
    assert row["push_angle"] == pytest.approx(3.0 * 0.75, abs=3.0 * DT)
    assert row["F_tot_mean"] == pytest.approx(50.0)


@pytest.mark.parametrize("t_start", [0.25, 0.2513])  # onsets on samples, and between them
def test_recovers_the_synthetic_users_cadence_push_time_and_peaks(t_start):
    p = SyntheticUserParams(cadence=0.9, duty=0.38, M_peak_L=11.0, M_peak_R=8.0, t_start=t_start,
                            v_target=0.0)  # unregulated: the half-sine at M_peak
    steer = 0.1
    t = np.arange(0.0, 12.0, DT)
    theta = 2.0 * t
    res = SyntheticUser(p).simulate(t, theta_L=theta, theta_R=theta, omega_L=2.0, omega_R=2.0, steer=steer)
    T_p = p.duty / p.cadence
    # the best sample of a half-sine is within half a sample of its peak
    sampling = 1.0 - math.cos(math.pi * DT / 2 / T_p)
    for side, M_peak in (("L", p.M_peak_L * (1 - steer)), ("R", p.M_peak_R * (1 + steer))):
        pushes = push_metrics(t, res[f"M_{side}"], Fx=res[f"Fx_{side}"], Fy=res[f"Fy_{side}"],
                              Fz=res[f"Fz_{side}"], theta=theta)
        assert len(pushes) == math.floor((12.0 - t_start - T_p) * p.cadence) + 1
        assert np.all(np.abs(pushes["cycle_time"][:-1] - 1.0 / p.cadence) <= DT + 1e-9)
        assert np.all(np.abs(pushes["push_time"] - T_p) <= DT + 1e-9)
        assert np.all(np.abs(pushes["recovery_time"][:-1] - (1.0 / p.cadence - T_p)) <= DT + 1e-9)
        assert np.all(np.abs(pushes["t_on"] - (t_start + np.arange(len(pushes)) / p.cadence)) <= DT)
        assert np.all(pushes["Mz_peak"] <= M_peak * (1 + 1e-12))
        assert np.all(pushes["Mz_peak"] >= M_peak * (1 - sampling))
        assert np.all(np.abs(pushes["push_angle"] - 2.0 * T_p) <= 2.0 * DT + 1e-9)
        # work of a half-sine moment at constant ω: ω ∫ M_peak sin(πτ/T_p) dτ = ω M_peak 2 T_p / π
        assert np.allclose(pushes["work"], 2.0 * M_peak * 2.0 * T_p / math.pi, rtol=1e-3)
        summary = pushes.summary()
        assert 1.0 / summary["cycle_time"].mean == pytest.approx(p.cadence, abs=1e-3)
        # The user applies no moment of its own hand: its FEF is its MEF, but for the hand angle, which
        # push_metrics counts from the onset sample: up to ω Δt late, which tilts F_t by at most 100 ω Δt %.
        assert np.all(np.abs(pushes["FEF_mean"] - pushes["MEF_mean"]) <= 100.0 * 2.0 * DT)
        assert np.all((pushes["MEF_peak"] > 60.0) & (pushes["MEF_peak"] < 80.0))


def test_angle_or_speed_give_the_same_push():
    t = np.arange(0.0, 3.0, DT)
    omega = 1.0 + 0.5 * np.sin(2.0 * t)
    theta = t + 0.25 * (1.0 - np.cos(2.0 * t))
    M = 6.0 * boxcar_push(t, 1.0, 1.5)
    from_speed = push_metrics(t, M, omega=omega)
    from_angle = push_metrics(t, M, theta=theta)
    both = push_metrics(t, M, theta=theta, omega=omega)
    for name in ("push_angle", "omega_mean", "work", "P_mean"):
        assert from_speed[name] == pytest.approx(both[name], rel=1e-3)
        assert from_angle[name] == pytest.approx(both[name], rel=1e-3)
    assert both["push_angle"][0] == pytest.approx(theta[360] - theta[240])


def test_hysteresis_holds_through_chatter_and_short_dips():
    t = np.arange(0.0, 3.0, DT)
    force = 40.0 * boxcar_push(t, 0.5, 1.0) + 40.0 * boxcar_push(t, 1.04, 1.5)  # 40 ms dip inside a push
    force += 7.0 * boxcar_push(t, 2.0, 2.6) * (1 + np.sign(np.sin(200 * t))) / 2  # 0–7 N: never reaches on
    force += 40.0 * boxcar_push(t, 2.7, 2.8)  # a 0.1 s touch of the rim
    zero = np.zeros_like(t)
    [push] = push_metrics(t, force * 0.2, Fx=force, Fy=zero, Fz=zero).table
    assert (push["t_on"], push["t_off"]) == pytest.approx((0.5, 1.5), abs=DT)
    # MEF is averaged where the hand pushes (F_tot > F_off), not over the dip where it is undefined
    assert push["MEF_mean"] == pytest.approx(100.0 * 0.2 / 0.27)
    split = push_metrics(t, force * 0.2, Fx=force, Fy=zero, Fz=zero, params=PushParams(min_recovery=0.0))
    assert len(split) == 2
    touches = push_metrics(t, force * 0.2, Fx=force, Fy=zero, Fz=zero, params=PushParams(min_push=0.05))
    assert len(touches) == 2
    assert touches["t_on"][1] == pytest.approx(2.7, abs=DT)


def test_hysteresis_thresholds_define_the_edges():
    # A ramp up and down: the push starts where the signal reaches F_on, ends where it falls to F_off.
    t = np.arange(0.0, 4.0, DT)
    force = np.interp(t, [0.0, 1.0, 2.0, 3.0], [0.0, 0.0, 40.0, 0.0])
    zero = np.zeros_like(t)
    [push] = push_metrics(t, 0.2 * force, Fx=force, Fy=zero, Fz=zero).table
    assert push["t_on"] == pytest.approx(1.0 + 10.0 / 40.0, abs=DT)
    assert push["t_off"] == pytest.approx(2.0 + 35.0 / 40.0, abs=DT)


def test_incomplete_pushes_are_left_out():
    t = np.arange(0.0, 3.0, DT)
    M = 5.0 * (boxcar_push(t, 0.0, 0.6) + boxcar_push(t, 1.0, 1.6) + boxcar_push(t, 2.5, 4.0))
    pushes = push_metrics(t, M)
    assert len(pushes) == 1
    assert pushes["t_on"][0] == pytest.approx(1.0)
    assert np.isnan(pushes["cycle_time"][0])


def test_moment_only_detection():
    # Without forces, detection runs on |Mz| / r_h (thresholds in N); MEF and FEF are not available.
    t = np.arange(0.0, 4.0, DT)
    M = np.interp(t, [0.0, 1.0, 2.0, 3.0], [0.0, 0.0, 10.8, 0.0])  # 10.8 N·m = 40 N at r_h = 0.27 m
    pushes = push_metrics(t, M, omega=np.ones_like(t))
    assert pushes.signal == "moment"
    assert pushes["t_on"][0] == pytest.approx(1.0 + 10.0 / 40.0, abs=DT)
    assert np.isnan(pushes["MEF_mean"][0]) and np.isnan(pushes["FEF_peak"][0])
    summary = pushes.summary()
    assert summary["MEF_mean"].n == 0 and math.isnan(summary["MEF_mean"].mean)
    mean, sd, n = summary["Mz_peak"]
    assert (mean, n) == (pytest.approx(10.8, abs=0.05), 1) and math.isnan(sd)  # one push: no spread


def test_summary_over_pushes():
    t = np.arange(0.0, 5.0, DT)
    M = sum(k * boxcar_push(t, 0.5 + k, 0.9 + k) for k in (1.0, 2.0, 3.0))  # peaks 1, 2, 3 N·m... x 4
    pushes = push_metrics(t, 4.0 * M, params=PushParams(min_peak=0.0))  # the 4 N·m one peaks at 14.8 N
    summary = pushes.summary()
    assert summary["Mz_peak"].mean == pytest.approx(8.0)
    assert summary["Mz_peak"].sd == pytest.approx(4.0)
    assert summary["cycle_time"].n == 2  # the last push's cycle is not over
    assert set(summary) == {name for name, _, _ in METRICS}
    assert pushes.units["work"] == "J" and pushes.units["MEF_mean"] == "%"


def test_no_pushes():
    t = np.arange(0.0, 1.0, DT)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pushes = push_metrics(t, np.zeros_like(t))
        summary = pushes.summary()
    assert len(pushes) == 0
    assert summary["work"].n == 0 and math.isnan(summary["work"].mean)
    assert detect_pushes(t, np.zeros_like(t), on=10.0, off=5.0, min_push=0.0, min_recovery=0.0).shape == (0, 2)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"Mz": "nan"}, r"Mz\[7\] = nan N.m must be finite"),
    ({"omega": "inf"}, r"omega\[7\] = inf rad/s must be finite"),
    ({"Mz": "short"}, r"Mz must be a 1-D array of 240 samples \(as t\), got shape \(239,\)"),
    ({"Fx": "alone"}, "all three force components Fx, Fy, Fz"),
    ({"t": "backwards"}, "strictly increasing"),
])
def test_bad_input(kwargs, message):
    t = np.arange(0.0, 1.0, DT)
    args = {"t": t, "Mz": np.zeros_like(t)}
    extra = {}
    for name, how in kwargs.items():
        if how in ("nan", "inf"):
            values = np.zeros_like(t)
            values[7] = float(how)
            (args if name in args else extra)[name] = values
        elif how == "short":
            args[name] = np.zeros(t.size - 1)
        elif how == "alone":
            extra[name] = np.zeros_like(t)
        else:
            args[name] = t[::-1]
    with pytest.raises(InputError, match=message):
        push_metrics(args["t"], args["Mz"], **extra)


def test_force_signal_needs_forces():
    t = np.arange(0.0, 1.0, DT)
    with pytest.raises(InputError, match="signal='force' needs Fx, Fy and Fz"):
        push_metrics(t, np.zeros_like(t), params=PushParams(signal="force"))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"F_off": 12.0}, "F_off = 12.0 N: must be <= F_on = 10.0 N"),
    ({"signal": "torque"}, "signal = 'torque': must be one of auto, force, moment"),
    ({"min_push": -0.1}, "min_push = -0.1 s: must be >= 0"),
    ({"r_h": 0.0}, "r_h = 0.0 m: must be > 0"),
])
def test_bad_parameters(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        PushParams(**kwargs)


def test_a_light_touch_below_the_minimum_peak_is_no_push():
    # Three 0.4 s contacts peaking at 12, 14.9 and 40 N (F_on 10 N): only the last reaches min_peak = 15 N.
    t = np.arange(0.0, 4.0, DT)
    force = sum(peak * boxcar_push(t, on, on + 0.4) for peak, on in ((12.0, 0.5), (14.9, 1.5), (40.0, 2.5)))
    zero = np.zeros_like(t)
    pushes = push_metrics(t, 0.2 * force, Fx=force, Fy=zero, Fz=zero)
    assert list(pushes["t_on"]) == [pytest.approx(2.5, abs=DT)]
    assert len(push_metrics(t, 0.2 * force, Fx=force, Fy=zero, Fz=zero, params=PushParams(min_peak=12.0))) == 3


def test_braking_contacts_are_told_apart_by_their_work():
    # Rolling forward at 3 rad/s: two pushes (+8 N·m) and, between them, a brake (-6 N·m: negative work).
    t = np.arange(0.0, 5.0, DT)
    M = 8.0 * (boxcar_push(t, 0.5, 1.0) + boxcar_push(t, 3.5, 4.0)) - 6.0 * boxcar_push(t, 2.0, 2.6)
    force = np.abs(M) / 0.2
    zero = np.zeros_like(t)
    result = push_metrics(t, M, Fx=force, Fy=zero, Fz=zero, omega=np.full(t.size, 3.0))
    assert list(result["t_on"]) == [pytest.approx(0.5, abs=DT), pytest.approx(3.5, abs=DT)]
    [brake] = result.brakes
    assert (brake["t_on"], brake["t_off"]) == (pytest.approx(2.0, abs=DT), pytest.approx(2.6, abs=DT))
    assert brake["work"] == pytest.approx(-6.0 * 3.0 * 0.6, rel=1e-9) and brake["Mz_mean"] == pytest.approx(-6.0)
    # the brake is no push: the cycle runs from push to push, and the mean moment is the pushes' own
    assert result["cycle_time"][0] == pytest.approx(3.0, abs=DT)
    assert result.summary()["Mz_mean"].mean == pytest.approx(8.0)
    # without the wheel's motion, the sign of the mean moment decides
    assert len(push_metrics(t, M, Fx=force, Fy=zero, Fz=zero).brakes) == 1


def test_offsets_left_in_are_warned_about():
    t = np.arange(0.0, 4.0, DT)
    zero = np.zeros_like(t)
    push = 40.0 * boxcar_push(t, 1.0, 1.5)
    assert push_metrics(t, 0.2 * push, Fx=push + 2.0, Fy=zero, Fz=zero).warnings == ()  # 2 N: below F_off / 2
    offset = 4.0 + 3.0 * np.sin(2.0 * t)  # an angle-dependent offset, 1 to 7 N
    [warning] = push_metrics(t, 0.2 * push, Fx=push + offset, Fy=zero, Fz=zero).warnings
    assert "F_tot reads" in warning and "offsets" in warning
