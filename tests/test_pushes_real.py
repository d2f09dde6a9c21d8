"""Per-push metrics on a real SmartWheel propulsion trial (models.md §4; data: tests/data/smartwheel)."""

import numpy as np

from wcfmi.models.propulsion import PushParams, push_metrics
from wcfmi.recordings import PushrimRecording


def onsets_by_threshold(t: np.ndarray, F_tot: np.ndarray, p: PushParams) -> np.ndarray:
    """Times where F_tot rises through F_on after min_recovery below it and then stays above F_off for min_push.

    A plain reading of the raw signal, not push_metrics' hysteresis detector (enough on this trial's clean edges).
    """
    fs = 1.0 / np.median(np.diff(t))
    before, after = round(p.min_recovery * fs), round(p.min_push * fs)
    rising = np.flatnonzero((F_tot[1:] >= p.F_on) & (F_tot[:-1] < p.F_on)) + 1
    return np.array([t[i] for i in rising
                     if np.all(F_tot[max(i - before, 0):i] < p.F_on) and np.all(F_tot[i:i + after] > p.F_off)])


def test_push_metrics_on_the_real_trial(propulsion: PushrimRecording):
    rec = propulsion
    fx, fy, fz = rec.forces.T
    mz = rec.moments[:, 2]
    omega = rec.velocity()
    on_force = push_metrics(rec.time, mz, Fx=fx, Fy=fy, Fz=fz, theta=rec.angle, omega=omega)
    on_moment = push_metrics(rec.time, mz, theta=rec.angle, omega=omega, params=PushParams(signal="moment"))
    s = on_force.summary()
    print(f"\nreal trial ({rec.time[-1]:.1f} s): {len(on_force)} pushes, push time {s['push_time'].mean:.3f} "
          f"± {s['push_time'].sd:.3f} s, push angle {np.degrees(s['push_angle'].mean):.0f} deg, peak Mz "
          f"{s['Mz_peak'].mean:.1f} N.m, mean power {s['P_mean'].mean:.1f} W, cycle {s['cycle_time'].mean:.2f} s")
    # Two independent detections (on F_tot, and on |Mz|/r_h) find the same pushes, to one at the ends.
    assert abs(len(on_force) - len(on_moment)) <= 1 and len(on_force) >= 10
    # Work per push is the trapezoidal integral of the recorded power ω Mz from onset to end (push_metrics
    # holds each sample over its interval: the two rules differ by half a sample of power at the edges).
    power = omega * mz
    spans = [(rec.time >= on) & (rec.time <= off) for on, off in zip(on_force["t_on"], on_force["t_off"], strict=True)]
    work = [np.trapezoid(power[span], rec.time[span]) for span in spans]
    np.testing.assert_allclose(on_force["work"], work, rtol=3e-3)
    assert s["P_mean"].mean > 0 and s["Mz_peak"].mean > 0  # pushes propel
    # Onsets and cycles against the raw force crossing the onset threshold.
    onsets = onsets_by_threshold(rec.time, np.sqrt(fx**2 + fy**2 + fz**2), PushParams())
    # (the threshold finds every contact: the pushes, then the two braking contacts that end the trial)
    n = len(on_force)
    np.testing.assert_allclose(np.r_[on_force["t_on"], on_force.brakes["t_on"]], onsets, atol=1e-9)
    np.testing.assert_allclose(on_force["cycle_time"][:-1], np.diff(onsets[:n]), atol=1e-9)


def test_the_real_trials_braking_contacts_are_no_pushes(propulsion: PushrimRecording):
    # The shipped trial ends with two braking contacts (hand moment against the rolling wheel, negative work):
    # 26.8-27.8 s (mean Mz -7.4 N.m) and 30.5-31.0 s (-11.4 N.m). They are found there, and left out of the pushes.
    rec = propulsion
    fx, fy, fz = rec.forces.T
    mz = rec.moments[:, 2]
    result = push_metrics(rec.time, mz, Fx=fx, Fy=fy, Fz=fz, theta=rec.angle, omega=rec.velocity())
    np.testing.assert_allclose(result.brakes["t_on"], [26.82, 30.45], atol=0.01)
    np.testing.assert_allclose(result.brakes["t_off"], [27.77, 31.04], atol=0.01)
    np.testing.assert_allclose(result.brakes["Mz_mean"], [-7.4, -11.4], atol=0.1)
    assert np.all(result.brakes["work"] < 0) and np.all(result["work"] > 0) and np.all(result["Mz_mean"] > 0)
    assert len(result) == 12 and np.all(result["t_off"] < 26.0)
    assert result.warnings == ()


def test_offsets_left_in_a_real_trial_are_warned_about(offsets_trial: PushrimRecording):
    # The overground trial with its angle-dependent offsets in: 12 pushes merge out of 26, and a warning says why.
    raw = push_metrics(offsets_trial.time, offsets_trial.moments[:, 2], Fx=offsets_trial.forces[:, 0],
                       Fy=offsets_trial.forces[:, 1], Fz=offsets_trial.forces[:, 2])
    clean = offsets_trial.remove_offsets()
    fixed = push_metrics(clean.time, clean.moments[:, 2], Fx=clean.forces[:, 0], Fy=clean.forces[:, 1],
                         Fz=clean.forces[:, 2])
    assert len(raw.warnings) == 1 and "offsets" in raw.warnings[0]
    assert fixed.warnings == () and len(fixed) + len(fixed.brakes) > 2 * len(raw)
