"""The synthetic user: push timing and moments, force split and MEF, steering, hand impedance closed loop."""

import math

import numpy as np
import pytest

from wcfmi.errors import InputError, ParameterError
from wcfmi.models.biofeedback import mef, total_force
from wcfmi.models.hand import HandImpedance
from wcfmi.models.propulsion.pushes import push_metrics
from wcfmi.models.propulsion.synthetic import (
    SyntheticUser,
    SyntheticUserParams,
    UserInputs,
    UserOutputs,
    push_scale,
    time_in_push,
)
from wcfmi.models.wheelchair import ChairInputs, ChairParams, Wheelchair

H = 1e-3
P = SyntheticUserParams(v_target=0.0)
"""Pushes at M_peak, unregulated: the push mechanics these tests check (the cruising regulator: test_cruising)."""
T_P = P.duty / P.cadence


def time_since_onset(t: np.ndarray, p: SyntheticUserParams = P) -> np.ndarray:
    """τ of each time in a push (NaN in recovery), from the schedule of the module docstring."""
    cycles = (t - p.t_start) * p.cadence
    phase = cycles - np.floor(cycles + 1e-9)
    return np.where((cycles > -1e-9) & (phase < p.duty), np.maximum(phase, 0.0) / p.cadence, np.nan)


def couple(user: SyntheticUser, inertia: float, seconds: float, *, M_ext: float = 0.0
           ) -> tuple[np.ndarray, ...]:
    """Step the user with a pure-inertia wheel on each side (test double), Jacobi at h = 1 ms.

    Over each step the wheel is driven by the user's moment at the step's start plus ``M_ext`` and
    integrated exactly (I θ̈ constant), the user reads the wheel at the step's start: one step of delay
    each way, as a co-simulation master gives it. Returns the time, the user's left moment and forces
    Fx, Fy, Fz, and the wheel's angle and speed (both sides behave alike here).
    """
    n = round(seconds / H)
    state = user.initial_state()
    y = user.outputs(state)
    theta = omega = 0.0
    rows = np.empty((n + 1, 6))
    for k in range(n + 1):
        rows[k] = y.M_L, y.Fx_L, y.Fy_L, y.Fz_L, theta, omega
        if k == n:
            break
        state, y_next = user.step(state, UserInputs(theta, theta, omega, omega), H, k * H)
        accel = (y.M_L + M_ext) / inertia
        theta += omega * H + 0.5 * accel * H * H
        omega += accel * H
        y = y_next
    return (np.arange(n + 1) * H, *rows.T)


def test_pure_source_follows_the_half_sine_schedule():
    t = np.arange(0.0, 4.0, H)
    res = SyntheticUser(P).simulate(t)
    tau = time_since_onset(t)
    pushing = ~np.isnan(tau)
    assert np.array_equal(res["contact_L"], pushing.astype(float))
    assert np.array_equal(res["contact_R"], res["contact_L"])
    expected = P.M_peak_L * np.sin(np.pi * np.nan_to_num(tau) / T_P) * pushing
    assert np.allclose(res["M_L"], expected, atol=1e-9)
    assert np.allclose(res["M_R"], expected, atol=1e-9)
    recovery = ~pushing
    for name in ("M_L", "Fx_L", "Fy_L", "Fz_L", "Fx_R"):
        assert np.all(res[name][recovery] == 0.0)
    assert res["M_L"].max() == pytest.approx(P.M_peak_L, rel=1e-4)


@pytest.mark.parametrize(("cadence", "t_start"), [(1.1, 0.3), (1.25, 0.2)])
def test_onsets_do_not_drift_over_a_long_run(cadence, t_start):
    # Time is the t the caller gives (here arange's), switches within 1e-6 h: after 60 s of 1 ms steps the onsets
    # are on their samples, also where (n h − t_start) f rounds just below a whole cycle (1.25 Hz: n = 3400, 8200, ...).
    p = SyntheticUserParams(cadence=cadence, duty=0.4, t_start=t_start)
    t = np.arange(0.0, 60.0, H)
    contact = SyntheticUser(p).simulate(t)["contact_L"]
    onsets = np.flatnonzero(np.diff(contact) > 0.5) + 1
    expected = np.ceil((p.t_start + np.arange(len(onsets)) / p.cadence) / H - 1e-6)
    assert len(onsets) == math.floor((60.0 - p.t_start) * p.cadence) + 1
    assert np.array_equal(onsets, expected)
    assert time_in_push(p.t_start - 1e-6, 1e-9, p.t_start, p.cadence, p.duty) == -1.0


def test_force_split_gives_a_realistic_mef():
    # MEF = F_t / √(F_t² + F_n²), F_n = F_grip + κ_n |F_t| (models.md §4): 0 at the ends, 60–80 % mid-push.
    t = np.arange(0.0, 2.0, H)
    res = SyntheticUser(P).simulate(t, theta_L=1.7 * t, omega_L=1.7)
    tau = time_since_onset(t)
    F_tot = np.array([total_force(*f) for f in zip(res["Fx_L"], res["Fy_L"], res["Fz_L"], strict=True)])
    MEF = np.array([mef(m, f, P.r_h) for m, f in zip(res["M_L"], F_tot, strict=True)])
    mid = np.abs(tau - T_P / 2) < 0.02
    ends = (tau < 0.01 * T_P) | (tau > 0.99 * T_P)
    assert 60.0 < MEF[mid].min() <= MEF[mid].max() < 80.0
    assert MEF[ends].max() < 10.0
    assert np.all(MEF[tau == 0.0] == 0.0)
    assert F_tot[~np.isnan(tau)].min() == pytest.approx(P.F_grip)  # the grip alone at contact
    # The force direction turns with the hand on the rim, its magnitude does not depend on the angle.
    still = SyntheticUser(P).simulate(t)
    assert np.allclose(np.hypot(np.hypot(still["Fx_L"], still["Fy_L"]), still["Fz_L"]), F_tot)
    assert not np.allclose(still["Fx_L"], res["Fx_L"])


def test_steering_scales_the_sides():
    t = np.arange(0.0, 1.0, H)
    res = SyntheticUser(P).simulate(t, steer=0.25)
    assert res["M_L"].max() == pytest.approx(0.75 * P.M_peak_L, rel=1e-4)
    assert res["M_R"].max() == pytest.approx(1.25 * P.M_peak_R, rel=1e-4)
    clipped = SyntheticUser(P).simulate(t, steer=3.0)
    assert clipped["M_L"].max() == 0.0
    assert clipped["M_R"].max() == pytest.approx(2.0 * P.M_peak_R, rel=1e-4)


def test_pure_source_ignores_the_wheel_motion():
    t = np.arange(0.0, 2.0, H)
    rng = np.random.default_rng(1)
    still = SyntheticUser(P).simulate(t)
    shaken = SyntheticUser(P).simulate(t, theta_L=rng.normal(size=t.size), omega_L=rng.normal(size=t.size) * 5)
    assert np.array_equal(still["M_L"], shaken["M_L"])


def test_hand_moment_follows_the_wheel_against_the_plan():
    # models.md §3 hand impedance about a planned motion: a wheel that moves as the user plans (inertia
    # I_plan) gets the intended moment; one that runs ahead of the hand (driven, or lighter) gets less, one
    # that lags (braked, or heavier) more; with no impedance the moment ignores the wheel.
    one_push = P.t_start + T_P

    def mean_moment(hand, inertia, M_ext=0.0):
        t, M, *_ = couple(SyntheticUser(P, hand=hand), inertia, one_push, M_ext=M_ext)
        return M[t >= P.t_start].mean()

    source = mean_moment(None, P.I_plan)
    as_planned = mean_moment(HandImpedance(), P.I_plan)
    assert as_planned == pytest.approx(source, rel=1e-2)
    assert mean_moment(HandImpedance(), P.I_plan, M_ext=20.0) < as_planned < mean_moment(
        HandImpedance(), P.I_plan, M_ext=-20.0)
    assert mean_moment(HandImpedance(), P.I_plan / 2) < as_planned < mean_moment(HandImpedance(), 2 * P.I_plan)
    assert mean_moment(None, P.I_plan, M_ext=20.0) == pytest.approx(source)


def test_closed_loop_energy_matches_the_work_of_the_pushes():
    # The wheel's kinetic energy after four pushes equals the work the user's moment did on it, ∫ M ω dt,
    # summed push by push by push_metrics (rectangle rule, which the exact integrator beats by O(h)).
    inertia = 4.0
    t, M, Fx, Fy, Fz, theta, omega = couple(SyntheticUser(P, hand=HandImpedance()), inertia,
                                            P.t_start + 3.9 / P.cadence)
    pushes = push_metrics(t, M, Fx=Fx, Fy=Fy, Fz=Fz, theta=theta, omega=omega)
    assert len(pushes) == 4
    assert pushes["work"].sum() == pytest.approx(0.5 * inertia * omega[-1] ** 2, rel=2e-3)
    assert np.all(pushes["work"] > 0.0)


@pytest.mark.parametrize(("ratio", "stable"), [(0.5, False), (2.0, True)])
def test_hand_mass_sets_a_stability_boundary(ratio, stable):
    # models.md §3: the explicitly coupled loop goes unstable when the wheel's inertia falls below the
    # hand's mass at the rim, I_h = m_h r_h²: the step-to-step jitter of ω grows instead of dying out.
    hand = HandImpedance()
    inertia = ratio * hand.m_h * P.r_h**2
    *_, omega = couple(SyntheticUser(P, hand=hand), inertia, P.t_start + 0.08)
    jitter = np.abs(np.diff(omega, 2))[round(P.t_start / H):]
    growth = jitter[-10:].max() / jitter[:10].max()
    assert (growth < 1.0) if stable else (growth > 1e3)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"cadence": 0.0}, "cadence = 0.0 Hz: must be > 0"),
    ({"duty": 1.0}, "duty = 1.0 1: must be > 0 and < 1"),
    ({"M_peak_R": -1.0}, "M_peak_R = -1.0 N.m: must be >= 0"),
    ({"t_start": 0.0}, "t_start = 0.0 s: must be > 0"),
    ({"F_grip": math.inf}, "F_grip = inf N: must be a finite number"),
])
def test_bad_parameters(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        SyntheticUserParams(**kwargs)


def test_bad_hand_impedance():
    with pytest.raises(ParameterError, match=r"k_h = -300\.0 N/m: must be >= 0"):
        SyntheticUser(P, hand=HandImpedance(k_h=-300.0))


@pytest.mark.parametrize(("name", "unit"), [("steer", "1"), ("omega_R", "rad/s"), ("theta_L", "rad")])
def test_non_finite_input_is_refused(name, unit):
    user = SyntheticUser(P)
    with pytest.raises(InputError, match=rf"input {name} = nan {unit} must be finite"):
        user.step(user.initial_state(), UserInputs()._replace(**{name: math.nan}), H)


def drive_chair(user: SyntheticUser, chair_params, seconds: float, steer: float = 0.0):
    """The user's hands on the lead's virtual wheelchair, both read at the step's start (Jacobi, 1 ms)."""
    chair = Wheelchair(chair_params)
    u_state, c_state = user.initial_state(), chair.initial_state()
    y, c = user.outputs(u_state), chair.outputs(c_state)
    rows = []
    for k in range(round(seconds / H)):
        rows.append((*y, c.omega_L, c.omega_R, c.v, c.omega))
        u_state, y_next = user.step(u_state, UserInputs(c.theta_L, c.theta_R, c.omega_L, c.omega_R, steer), H,
                                    k * H)
        c_state, c = chair.step(c_state, ChairInputs(M_L=y.M_L, M_R=y.M_R), H)
        y = y_next
    rows.append((*y, c.omega_L, c.omega_R, c.v, c.omega))
    return np.arange(len(rows)) * H, np.array(rows)


def test_user_with_hand_impedance_drives_the_virtual_wheelchair():
    # Frictionless straight-line chair (models.md §2, WSL): its kinetic energy ½ (m + 2 I_w/r²) v² is the
    # work of both hands, ∫ (M_L ω_L + M_R ω_R) dt, summed over the pushes.
    chair = ChairParams(dynamics="WSL", mu_r=0.0, mu_c=0.0, CdA=0.0)
    t, rows = drive_chair(SyntheticUser(P, hand=HandImpedance()), chair, P.t_start + 2.9 / P.cadence)
    M_L, M_R, Fx_L, Fx_R, Fy_L, Fy_R, Fz_L, Fz_R, *_, w_L, w_R, v, _ = rows.T
    work = sum(push_metrics(t, M, Fx=Fx, Fy=Fy, Fz=Fz, omega=w)["work"].sum()
               for M, Fx, Fy, Fz, w in ((M_L, Fx_L, Fy_L, Fz_L, w_L), (M_R, Fx_R, Fy_R, Fz_R, w_R)))
    m_v = chair.m + 2.0 * chair.I_w / chair.r**2
    assert work == pytest.approx(0.5 * m_v * v[-1] ** 2, rel=2e-3)
    assert np.all(np.diff(v) >= -1e-12)  # no resistance: the pushes only ever speed the chair up


def test_steering_turns_the_virtual_wheelchair_left():
    # steer > 0 pushes harder on the right: yaw rate ω > 0, turning left (models.md §0).
    _, straight = drive_chair(SyntheticUser(P), ChairParams(), 2.0)
    _, turning = drive_chair(SyntheticUser(P), ChairParams(), 2.0, steer=0.3)
    assert np.abs(straight[:, -1]).max() < 1e-9
    assert turning[-1, -1] > 0.1
    assert straight[-1, -2] > 0.1


def test_the_users_own_turn_is_the_demo_scenario_on_the_steer_input_to_the_bit():
    # Issue 21 item 2: the demo's turn carried by the User's parameters (ergometer.demo_turn) runs as the demo's
    # scenario on the steer input did (ergometer.turning_scenario), step for step, the wheels moving.
    from wcfmi import ergometer

    stop, h = 3.0, H
    own = SyntheticUser(SyntheticUserParams(**ergometer.demo_turn(stop)), hand=HandImpedance())
    fed = SyntheticUser(SyntheticUserParams(), hand=HandImpedance())
    scenario = ergometer.turning_scenario(stop)
    a, b = own.initial_state(), fed.initial_state()
    steered = 0
    for k in range(round(stop / h)):
        t = k * h
        wheels = (1.5 * t + 0.1 * math.sin(7 * t), 1.4 * t, 1.5 + 0.7 * math.cos(7 * t), 1.4)
        a, out_a = own.step(a, UserInputs(*wheels, 0.0), h, t)
        b, out_b = fed.step(b, UserInputs(*wheels, scenario(t)["user.steer"]), h, t)
        assert a == b and out_a == out_b, f"step {k} (t = {t:g} s)"
        steered += out_a.M_R != out_a.M_L
    assert steered > 0.2 * stop / h  # it turned: the two hands differ in the middle third's pushes


def test_no_own_turn_outside_its_window_nor_when_it_ends_before_it_starts():
    t = np.arange(0.0, 2.0, H)
    plain = SyntheticUser(P).simulate(t)
    late = SyntheticUser(SyntheticUserParams(v_target=0.0, turn_steer=0.5, turn_start=5.0, turn_stop=9.0)).simulate(t)
    backwards = SyntheticUser(SyntheticUserParams(v_target=0.0, turn_steer=0.5, turn_start=1.0, turn_stop=0.5))
    for other in (late, backwards.simulate(t)):
        assert np.array_equal(other["M_L"], plain["M_L"]) and np.array_equal(other["M_R"], plain["M_R"])


# --- cruising: the speed regulator ------------------------------------------------------------------------


def cycle_means(v: np.ndarray, t: np.ndarray, p: SyntheticUserParams) -> np.ndarray:
    """Mean speed over each push cycle [m/s] (onset to onset)."""
    onsets = np.arange(p.t_start, t[-1] - 1.0 / p.cadence, 1.0 / p.cadence)
    return np.array([v[(t >= t0) & (t < t0 + 1.0 / p.cadence)].mean() for t0 in onsets])


@pytest.mark.parametrize("v_target", [0.9, 1.3])
@pytest.mark.parametrize("hand", [None, HandImpedance()], ids=["source", "hand impedance"])
def test_cruising_user_holds_its_target_speed_overground(v_target, hand):
    # The user pushing the default chair (WSC) and reading its wheels: after the start-up, the mean speed of
    # every cycle of the last 10 s is within 10 % of the target (measured: < 2 %).
    params = SyntheticUserParams(M_peak_L=12.0, M_peak_R=12.0, v_target=v_target)
    t, rows = drive_chair(SyntheticUser(params, hand=hand), ChairParams(), 25.0)
    means = cycle_means(rows[:, -2], t, params)
    assert np.all(np.abs(means[-10:] / v_target - 1.0) < 0.10)
    assert np.abs(means[-5:] / v_target - 1.0).max() < 0.03
    assert means.max() < 1.15 * v_target, "settles without a large overshoot"


def test_cruising_user_holds_its_target_speed_on_the_ergometer():
    # The Python-wired ergometer (the demo's setup, hand impedance, M_peak 15 N.m) for two targets.
    from wcfmi import ergometer

    for v_target in (0.9, 1.25):
        user = SyntheticUserParams(M_peak_L=15.0, M_peak_R=15.0, v_target=v_target)
        r = ergometer.run(ergometer.ErgometerSetup(user=user), stop_time=16.0).result
        means = cycle_means(r["chair.v"], r["time"], user)
        assert np.all(np.abs(means[-10:] / v_target - 1.0) < 0.10), means


def test_regulator_scales_the_pushes_not_their_shape():
    # A chair rolling at 1.1 m/s, 0.1 below the target: the first push corrects k_p of that error, planned
    # with the gain r M_peak T_p (2/π) / I_plan (the integral starts at 0), and it is still a half-sine.
    params = SyntheticUserParams(v_target=1.2)
    t = np.arange(0.0, 1.0, H)
    omega = 1.1 / params.r
    res = SyntheticUser(params).simulate(t, theta_L=omega * t, theta_R=omega * t, omega_L=omega, omega_R=omega)
    gain = params.r * params.M_peak_L * T_P * (2 / np.pi) / params.I_plan
    peak = params.M_peak_L * params.k_p * 0.1 / gain
    assert 0.0 < peak < params.M_peak_L
    tau = time_since_onset(t, params)
    expected = peak * np.sin(np.pi * np.nan_to_num(tau) / T_P) * ~np.isnan(tau)
    assert np.allclose(res["M_L"], expected, atol=1e-9) and res["M_L"].max() == pytest.approx(peak, rel=1e-4)
    # From rest the first push is the strongest one, s_max M_peak.
    assert SyntheticUser(params).simulate(t)["M_L"].max() == pytest.approx(params.s_max * params.M_peak_L)


def test_push_scale_corrects_a_fraction_of_the_error_and_does_not_wind_up():
    assert push_scale(1.2, 1.2, 1.2, 0.7, 0.16, 0.8, 0.1, 3.0) == (0.7, 0.7)
    scale, s_int = push_scale(1.0, 1.1, 1.2, 0.7, 0.16, 0.8, 0.1, 3.0)
    assert scale == pytest.approx(0.7 + 0.8 * 0.2 / 0.16) and s_int == pytest.approx(0.7 + 0.1 * 0.1 / 0.16)
    assert push_scale(0.0, 0.0, 1.2, 0.0, 0.16, 0.8, 0.1, 3.0) == (3.0, 0.0)  # clipped: integral held
    assert push_scale(2.0, 2.0, 1.2, 0.2, 0.16, 0.8, 0.1, 3.0) == (0.0, 0.2)  # too fast: the hands rest


# --- the master's time (issue 11, item 3) ------------------------------------------------------------------------

def master_times(kind: str, n: int, h: float) -> list[float]:
    """The communication points t_k a master gives: k h (ours), a running sum t += h (OMSimulator), or integer
    nanoseconds k round(h 1e9) 1e-9 (libcosim)."""
    if kind == "k h":
        return [k * h for k in range(n)]
    if kind == "sum":
        t, times = 0.0, []
        for _ in range(n):
            times.append(t)
            t += h
        return times
    return [k * round(h * 1e9) * 1e-9 for k in range(n)]


@pytest.mark.parametrize("h", [1e-3, 1.25e-3, 2e-3])
def test_every_master_switches_on_the_same_step(h):
    # Issue 11: "a master that accumulates t += h and one that computes n h switch on the same step": the push
    # clock reads the master's t and an event at t_e fires on the step whose end is within 1e-6 h of/after it.
    # 20 s of a user on a driven wheel, pushes starting and ending on step ends (t_start, 1/f, duty/f whole steps).
    p = SyntheticUserParams(cadence=1.0 / (400 * h), duty=0.35, t_start=200 * h)
    n = round(20.0 / h)
    runs = []
    for kind in ("k h", "sum", "ns"):
        user = SyntheticUser(p, hand=HandImpedance())
        state, rows = user.initial_state(), []
        for k, t in enumerate(master_times(kind, n, h)):
            w = 2.0 + math.sin(k * h)
            state, y = user.step(state, UserInputs(2.0 * k * h, 2.0 * k * h, w, w), h, t)
            rows.append(y)
        runs.append(np.array(rows))
    contact = [r[:, UserOutputs._fields.index("contact_L")] for r in runs]
    assert np.sum(np.diff(contact[0]) > 0.5) == round(20.0 * p.cadence)  # every push (none lost at the end)
    for other in runs[1:]:
        assert np.array_equal(other[:, 8:10], runs[0][:, 8:10])  # contact, step by step
    # libcosim's t is k h to an ulp; the running sum drifts from k h by up to 3e-11 s over 20 s, and the moments
    # and forces differ by that drift times their rates (< 1e-6), never by a step.
    np.testing.assert_allclose(runs[2], runs[0], rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(runs[1], runs[0], rtol=0.0, atol=1e-6)


def test_an_event_on_a_step_end_fires_there_whatever_the_rounding():
    # t_e = t_start + duty/f lies on a step's end; times an ulp or 1e-7 h either side of it reach it (the
    # tolerance), a time 1e-5 h short does not.
    p = SyntheticUserParams()
    end = p.t_start + p.duty / p.cadence
    for t in (end, np.nextafter(end, 0.0), np.nextafter(end, 1.0), end - 1e-7 * H):
        assert time_in_push(t, 1e-6 * H, p.t_start, p.cadence, p.duty) == -1.0
    assert time_in_push(end - 1e-5 * H, 1e-6 * H, p.t_start, p.cadence, p.duty) > 0.0
    onset = p.t_start + 3.0 / p.cadence
    assert time_in_push(onset - 1e-7 * H, 1e-6 * H, p.t_start, p.cadence, p.duty) == 0.0


def test_affine_form_evaluated_at_the_wheel_read_is_the_hand_moment():
    # M = M_free − K_h (θ − θ_ref) − B_h ω − I_h ω̇ at the wheel motion the user read: the affine form the plant
    # applies with its own state is the user's own moment (docs/models.md §3, (P4)).
    user = SyntheticUser(P, hand=HandImpedance())
    state, prev = user.initial_state(), 0.0
    seen = 0
    for k in range(800):
        theta, omega = 0.3 * k * H, 1.0 + 0.5 * math.sin(8.0 * k * H)
        state, y = user.step(state, UserInputs(theta, theta, omega, omega), H, k * H)
        if y.contact_L:
            seen += 1
            affine = y.M_free_L - y.K_h_L * (theta - y.theta_ref_L) - y.B_h_L * omega - y.I_h_L * (omega - prev) / H
            assert affine == pytest.approx(y.M_L, abs=1e-9)
            r2 = P.r_h**2
            assert (y.K_h_L, y.B_h_L, y.I_h_L) == (300.0 * r2, 20.0 * r2, 1.5 * r2)
            assert abs(y.theta_ref_L - theta) < 0.5         # the hand's planned angle, near the wheel's
        else:
            assert (y.M_free_L, y.K_h_L, y.B_h_L, y.I_h_L, y.theta_ref_L) == (0.0, 0.0, 0.0, 0.0, 0.0)
        prev = omega
    assert seen > 100


def test_the_affine_forms_free_term_is_bounded_however_far_the_wheel_turned():
    # The spring referred to the hand's planned angle (P4), the free term does not carry the wheel's total angle: a
    # wheel 10⁴ rad further on (≈ 50 min of cruising at 1.2 m/s) gives the same M and the same M_free to rounding,
    # within the peak moment and the damping's share; referred to θ = 0, M_free + K_h θ_ref, it was K_h 10⁴ ≈ 2·10⁵
    # N·m.
    far = 1e4
    user = SyntheticUser(P, hand=HandImpedance())
    near_state, far_state = user.initial_state(), user.initial_state()
    peak = free = prev = 0.0
    seen = 0
    for k in range(3000):
        theta, omega = 4.0 * k * H + 0.3 * math.sin(5.0 * k * H), 4.0 + 1.5 * math.cos(5.0 * k * H)
        near_state, near = user.step(near_state, UserInputs(theta, theta, omega, omega), H, k * H)
        far_state, y = user.step(far_state, UserInputs(theta + far, theta + far, omega, omega), H, k * H)
        assert pytest.approx(near.M_L, rel=1e-9, abs=1e-9) == y.M_L
        assert y.M_free_L == pytest.approx(near.M_free_L, rel=1e-9, abs=1e-9)
        if y.contact_L:
            seen += 1
            assert y.theta_ref_L - near.theta_ref_L == pytest.approx(far, rel=1e-12)
            affine = y.M_free_L - y.K_h_L * (theta + far - y.theta_ref_L) - y.B_h_L * omega
            assert affine - y.I_h_L * (omega - prev) / H == pytest.approx(y.M_L, abs=1e-9)
            assert abs(y.M_free_L + y.K_h_L * y.theta_ref_L) > 1e5
        peak, free, prev = max(peak, abs(y.M_L)), max(free, abs(y.M_free_L)), omega
    assert seen > 500
    assert peak > 5.0 and free < 1.5 * peak
