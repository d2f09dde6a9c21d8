"""Physics of the virtual wheelchair (models.md §2, checks K1, K5–K7, K11)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wcfmi.errors import InputError, ParameterError, WcfmiError
from wcfmi.models.caster import CasterEstimator, CasterParams
from wcfmi.models.wheelchair import (
    DYNAMICS,
    ChairInputs,
    ChairParams,
    Wheelchair,
    body_velocity,
    caster_loads,
    contact_resistances,
    derivatives,
    kinetic_energy,
    power_balance,
    static_loads,
    turning_radius,
    wheel_speeds,
)

H = 1e-3
# K5/K6: Coulomb only, μ = 0.015 on every wheel, so the resistance is μ m g = 13.2435 N whatever x_G.
COULOMB = ChairParams(mu_r=0.015, mu_c=0.015, CdA=0.0)


def run(chair, t_end, M_L=0.0, M_R=0.0, state0=None, h=H):
    t = np.arange(0.0, t_end + h / 2, h)
    return chair.simulate(t, state0=state0, M_L=M_L, M_R=M_R)


def test_k1_rear_wheel_kinematics():
    # K1: ω_L = 2, ω_R = 4 rad/s -> v = 0.900 m/s, ω = 1.0714 rad/s, R = 0.840 m (digits given: ±5e-4, ±5e-5).
    v, omega = body_velocity(2.0, 4.0, 0.30, 0.28)
    assert v == pytest.approx(0.900, abs=5e-4)
    assert omega == pytest.approx(1.0714, abs=5e-5)
    assert turning_radius(v, omega) == pytest.approx(0.840, abs=5e-4)
    assert wheel_speeds(v, omega, 0.30, 0.28) == pytest.approx((2.0, 4.0), abs=1e-12)
    assert turning_radius(1.0, 0.0) == math.inf


@pytest.mark.parametrize("model", DYNAMICS)
def test_k5_coast_down_stops_in_finite_time(model):
    # K5: m_eq = 92.222 kg, a = 0.1436 m/s², from 1.5 m/s stops after 10.445 s and 7.834 m.
    chair = Wheelchair(COULOMB.replace(dynamics=model))
    assert chair.coefficients.m_v == pytest.approx(92.222, abs=5e-4)
    res = run(chair, 12.0, state0=chair.initial_state(v=1.5))
    t, v, x = res["time"], res["v"], res["x"]
    slope = np.polyfit(t[t < 10.0], v[t < 10.0], 1)[0]
    assert -slope == pytest.approx(0.1436, abs=5e-5)
    # "Stopped" = below the smooth sign's speed scale v_eps; the tail below it is a few ms of the regularisation.
    k = int(np.argmax(v < chair.params.v_eps))
    assert t[k] == pytest.approx(10.445, abs=1.5e-3)  # one step of 1 ms plus the last digit
    assert x[k] == pytest.approx(7.834, abs=5e-4)
    assert np.all(v >= 0.0), "the chair must not roll back after it stops"
    assert v[t > t[k] + 0.05].max() < 1e-9 and x[-1] - x[k] < 1e-6


@pytest.mark.parametrize("model", DYNAMICS)
def test_k6_push_from_rest(model):
    # K6: both wheels 10 N·m for 0.5 s from rest, resistance 13.24 N -> v = 0.2896 m/s for WSC, WSL and IRE.
    # Tolerance ±5e-5 (the digits given); the exact Coulomb value for μ m g = 13.2435 N is 0.289644.
    chair = Wheelchair(COULOMB.replace(dynamics=model))
    assert sum(static_loads(chair.params)) * 0.015 == pytest.approx(13.24, abs=5e-3)
    res = run(chair, 0.5, M_L=10.0, M_R=10.0)
    assert res["v"][-1] == pytest.approx(0.2896, abs=5e-5)
    assert np.all(res["omega"] == 0.0)


def test_k7_one_wheel_push_wsc_and_ire():
    # K7: right wheel only, 10 N·m, no friction, x_G = 0, J_O = 6 (from rest, accelerations exact to 1e-4).
    frictionless = ChairParams(mu_r=0.0, mu_c=0.0, CdA=0.0, x_G=0.0, J_G=6.0)
    for model, v_dot, omega_dot, left, right in (("WSC", 0.3614, 1.5117, -0.0618, None),
                                                 ("IRE", None, None, 0.0, 0.7229)):
        chair = Wheelchair(frictionless.replace(dynamics=model))
        state, out = chair.step(chair.initial_state(), ChairInputs(M_R=10.0), H)
        a_left, a_right = out.omega_L * chair.params.r / H, out.omega_R * chair.params.r / H
        if v_dot is not None:
            assert state.v / H == pytest.approx(v_dot, abs=5e-5)
            assert state.omega / H == pytest.approx(omega_dot, abs=5e-5)
        assert a_left == pytest.approx(left, abs=5e-5), "WSC: the unpushed wheel rolls back"
        if right is not None:
            assert a_right == pytest.approx(right, abs=5e-5)


def test_ire_closed_form_one_wheel_push():
    # IRE = two uncoupled wheels (m/2 + I_w/r²) v̇_i = M_i/r − f_i s(v_i), f_i = (μ_r N_r + μ_c N_c)/2.
    p = ChairParams(dynamics="IRE")  # air drag is split on the wheels too: with one wheel rolling it drags that one
    chair = Wheelchair(p)
    res = run(chair, 2.0, M_R=12.0)
    n_r, n_c = static_loads(p)
    m_i, f_i = p.m / 2 + p.I_w / p.r**2, (p.mu_r * n_r + p.mu_c * n_c) / 2
    t = res["time"]
    # v̇_R = (M/r − f_i − ½ (½ ρ C_dA) v_R²)/m_i: closed form v_R = V tanh(t/τ), V² = (M/r − f_i)/k, τ = m_i/(k V).
    k = 0.25 * p.rho * p.CdA
    terminal = math.sqrt((12.0 / p.r - f_i) / k)
    expected = terminal * np.tanh(t * k * terminal / m_i)
    assert np.allclose(res["omega_R"] * p.r, expected, atol=2e-4)  # the smooth sign's start-up: < 0.2 mm/s
    assert np.max(np.abs(res["omega_L"])) < 1e-12  # round-off of (v, ω) -> ω_L only


def test_wsc_equals_wsl_under_symmetric_pushing():
    # Symmetric pushing, casters trailing: W2 has a zero right-hand side, so WSC is WSL (models.md §2).
    t = np.arange(0.0, 5.0, H)
    M = np.clip(35.0 * np.sin(2 * np.pi * t), 0.0, None)
    wsc = Wheelchair(ChairParams(dynamics="WSC")).simulate(t, M_L=M, M_R=M)
    wsl = Wheelchair(ChairParams(dynamics="WSL")).simulate(t, M_L=M, M_R=M)
    assert np.max(np.abs(wsc["v"] - wsl["v"])) < 1e-12
    assert np.max(np.abs(wsc["omega"])) == 0.0
    assert np.max(np.abs(wsc["x"] - wsl["x"])) < 1e-11
    assert wsc["v"].max() > 0.5


def test_at_rest_with_zero_moment_no_creep():
    for model in DYNAMICS:
        chair = Wheelchair(ChairParams(dynamics=model))
        res = run(chair, 60.0, state0=chair.initial_state(), M_L=0.0, M_R=0.0)
        for name in ("v", "omega", "x", "y", "psi", "theta_L", "theta_R"):
            assert np.all(res[name] == 0.0), f"{model}: {name} crept"


def test_trailing_casters_carry_their_load_at_the_contact():
    # models.md §0 (static loads): with both casters trailing the contact is at x_s − d, so
    # N_c = m g x_G/(x_s − d) = 220.7 N with the defaults (196.2 N if it were at the swivel axis x_s).
    p = ChairParams()
    n_r, n_c = static_loads(p)
    assert n_c == pytest.approx(90 * 9.81 * 0.10 / 0.40, rel=1e-15) and n_c == pytest.approx(220.7, abs=0.05)
    assert n_r + n_c == pytest.approx(p.m * p.g, rel=1e-15)
    c = Wheelchair(p).coefficients
    rear_l, rear_r, caster_l, caster_r = contact_resistances(c, 0.0, 0.0)
    assert caster_l[0] + caster_r[0] == pytest.approx(p.mu_c * n_c, rel=1e-15)
    assert rear_l[0] + rear_r[0] == pytest.approx(p.mu_r * n_r, rel=1e-15)


@pytest.mark.parametrize("phi", [0.0, 0.7, math.pi / 2, 2.5, math.pi, -1.2])
def test_caster_load_follows_its_angle(phi):
    # As a caster swings its contact moves to x_s − d cos φ: each caster carries half the weight's moment about
    # the rear axle, so Σ N_c,i (x_s − d cos φ_i) = m g x_G (pitch balance) and N_r = m g − Σ N_c,i (vertical).
    p = ChairParams()
    weight = p.m * p.g
    n_l, n_r = caster_loads(weight * p.x_G / 2, p.x_s, p.d, math.cos(phi), 1.0)
    assert n_l == pytest.approx(weight * p.x_G / (2 * (p.x_s - p.d * math.cos(phi))), rel=1e-15)
    assert n_r == pytest.approx(static_loads(p)[1] / 2, rel=1e-15)
    assert n_l * (p.x_s - p.d * math.cos(phi)) + n_r * (p.x_s - p.d) == pytest.approx(weight * p.x_G, rel=1e-14)
    c = Wheelchair(p).coefficients
    rear_l, _, caster_l, caster_r = contact_resistances(c, phi, 0.0)
    assert caster_l[0] == pytest.approx(p.mu_c * n_l, rel=1e-15) and caster_r[0] == pytest.approx(p.mu_c * n_r)
    assert 2 * rear_l[0] == pytest.approx(p.mu_r * (weight - n_l - n_r), rel=1e-14)
    # The caster's force along its heading, applied at the contact C = S − d(cos φ, sin φ), has the moment about O
    # that its generalised direction a_ω gives (its line of action runs through S and C): the arm is unchanged.
    x_c, y_c = p.x_s - p.d * math.cos(phi), p.y_s - p.d * math.sin(phi)
    assert x_c * math.sin(phi) - y_c * math.cos(phi) == pytest.approx(caster_l[2], abs=1e-15)
    # The split at the contact loads a leading caster (φ = π) least, a trailing one most.
    assert static_loads(p)[1] / 2 >= n_l >= weight * p.x_G / (2 * (p.x_s + p.d))


def test_a_swung_caster_drags_less_in_the_stepped_model():
    # The split follows φ in the dynamics: coasting straight with both casters swung across (φ = ±π/2, rolling
    # speed 0: no caster drag) the rear wheels carry m g x_G/x_s less, and the deceleration is μ_r N_r/m_v
    # with N_r = m g (1 − x_G/x_s); trailing, it is (μ_r N_r + μ_c N_c)/m_v at the contact split.
    p = ChairParams(CdA=0.0, y_s=0.0)
    chair = Wheelchair(p)
    m_v = chair.coefficients.m_v
    across, _ = chair.step(chair.initial_state(v=1.0), ChairInputs(phi_L=math.pi / 2, phi_R=-math.pi / 2), 0.1)
    assert (1.0 - across.v) / 0.1 == pytest.approx(p.mu_r * p.m * p.g * (1 - p.x_G / p.x_s) / m_v, rel=1e-12)
    n_r, n_c = static_loads(p)
    trailing, _ = chair.step(chair.initial_state(v=1.0), ChairInputs(), 0.1)
    assert (1.0 - trailing.v) / 0.1 == pytest.approx((p.mu_r * n_r + p.mu_c * n_c) / m_v, rel=1e-12)


def test_turning_pushes_an_asymmetric_chair_to_the_left():
    chair = Wheelchair()
    res = run(chair, 3.0, M_L=5.0, M_R=15.0)
    assert res["omega"][-1] > 0 and res["y"][-1] > 0 and res["omega_R"][-1] > res["omega_L"][-1]


def _turning_run(p, t):
    """Pushes with turns, casters from the estimator: hand moments and caster angles per step."""
    steer = 0.9 * np.sin(0.8 * t)
    M_L = np.clip(30.0 * np.sin(2 * np.pi * 0.9 * t), 0.0, None) * (1.0 - steer)
    M_R = np.clip(30.0 * np.sin(2 * np.pi * 0.9 * t + 0.3), 0.0, None) * (1.0 + steer)
    chair = Wheelchair(p)
    est = CasterEstimator(CasterParams.matching(p))
    cs, es = chair.initial_state(), est.initial_state(phi_L=0.5, phi_R=-0.3)
    rows, phis = [], []
    for k in range(len(t) - 1):
        u = ChairInputs(M_L[k], M_R[k], es.phi_L, es.phi_R)
        rows.append((cs, u))
        cs, co = chair.step(cs, u, t[k + 1] - t[k])
        es, _ = est.step(es, (co.omega_L, co.omega_R, 0.0, 0.0), t[k + 1] - t[k])
        phis.append((es.phi_L, es.phi_R))
    return chair, rows, cs


def test_k11_energy_balance_of_the_continuous_equations():
    # K11: dKE/dt = Σ M_i ω_i − dissipation, on the continuous WSC with turns, caster angles varying and
    # x_G ≠ 0 (the gyroscopic terms must do no net work): integrated by solve_ivp to rtol 1e-10.
    p = ChairParams(c_s=0.02, v_eps=1e-2)  # a wider smooth sign keeps the ODE smooth for solve_ivp
    c = Wheelchair(p).coefficients

    def inputs(t):
        return ChairInputs(20 * (1 + math.sin(3 * t)), 20 * (1 + math.cos(2 * t)), 0.8 * math.sin(t), -0.5 * t)

    def rhs(t, z):
        v, omega, _ = z
        u = inputs(t)
        v_dot, omega_dot = derivatives(c, v, omega, u)
        p_in, p_lost = power_balance(c, v, omega, u)
        return [v_dot, omega_dot, p_in - p_lost]

    sol = solve_ivp(rhs, (0.0, 4.0), [0.2, 0.1, 0.0], rtol=1e-11, atol=1e-12, method="DOP853")
    v, omega, work = sol.y[:, -1]
    delta_ke = kinetic_energy(c, v, omega) - kinetic_energy(c, 0.2, 0.1)
    assert np.ptp(sol.y[1]) > 0.1 and delta_ke > 10.0
    assert delta_ke == pytest.approx(work, rel=1e-8)


def test_k11_energy_balance_along_a_stepped_run_with_turns():
    # K11 on the stepped model (backward Euler, 1 ms): the balance holds to the integrator's first-order error.
    p = ChairParams(c_s=0.02)
    t = np.arange(0.0, 8.0, H)
    chair, rows, final = _turning_run(p, t)
    c = chair.coefficients
    p_in = np.array([power_balance(c, s.v, s.omega, u)[0] for s, u in rows])
    p_lost = np.array([power_balance(c, s.v, s.omega, u)[1] for s, u in rows])
    # Rectangle rule on the held inputs, powers at the start of each step; backward Euler dissipates O(h).
    work_in, lost = np.sum(p_in) * H, np.sum(p_lost) * H
    delta_ke = kinetic_energy(c, final.v, final.omega)
    assert np.ptp([s.omega for s, _ in rows]) > 0.5, "the run must turn"
    assert delta_ke == pytest.approx(work_in - lost, rel=1e-3)  # measured 4.5e-4
    assert work_in > 100.0


def test_stepped_model_matches_solve_ivp_on_held_inputs():
    # The stepper vs the continuous equations (derivatives) integrated by solve_ivp over the same held inputs.
    p = ChairParams(v_eps=1e-2)
    chair = Wheelchair(p)
    t = np.arange(0.0, 3.0 + H / 2, 0.01)
    M_L, M_R = 20 + 10 * np.sin(2 * t), 25 + 10 * np.cos(3 * t)
    phi_L, phi_R = 0.3 * np.sin(t), -0.2 * np.cos(t)
    state = chair.initial_state(v=0.5)
    z = np.array([0.5, 0.0])
    c = chair.coefficients
    for k in range(len(t) - 1):
        u = ChairInputs(M_L[k], M_R[k], phi_L[k], phi_R[k])
        state, _ = chair.step(state, u, t[k + 1] - t[k])
        z = solve_ivp(lambda _t, q, u=u: derivatives(c, q[0], q[1], u), (t[k], t[k + 1]), z,
                      rtol=1e-10, atol=1e-12).y[:, -1]
    assert state.v == pytest.approx(z[0], rel=2e-3)
    assert state.omega == pytest.approx(z[1], rel=2e-2, abs=2e-3)


def test_result_of_larger_steps_stays_close():
    chair = Wheelchair()
    fine = run(chair, 2.0, M_L=20.0, M_R=25.0, h=1e-3)
    coarse = run(chair, 2.0, M_L=20.0, M_R=25.0, h=2e-2)
    assert coarse["v"][-1] == pytest.approx(fine["v"][-1], rel=1e-9)  # h_max sub-steps: the same arithmetic
    assert coarse["omega"][-1] == pytest.approx(fine["omega"][-1], rel=1e-6)


@pytest.mark.parametrize(("field", "value", "unit"), [
    ("m", -1.0, "kg"), ("r", 0.0, "m"), ("d", 0.0, "m"), ("J_G", math.nan, "kg.m2"), ("mu_r", -0.1, "1"),
    ("slope", 2.0, "rad"), ("v_eps", 0.0, "m/s"),
])
def test_bad_parameters_are_named(field, value, unit):
    with pytest.raises(ParameterError) as err:
        ChairParams(**{field: value})
    message = str(err.value)
    assert f"ChairParams.{field} = {value!r} {unit}" in message
    assert isinstance(err.value, WcfmiError) and isinstance(err.value, ValueError)


def test_model_selector_and_geometry_are_checked():
    with pytest.raises(ParameterError, match=r"dynamics = 'XYZ'.*WSC, WSL, IRE"):
        ChairParams(dynamics="XYZ")
    with pytest.raises(ParameterError, match=r"x_G = 0\.41 m: must be <= x_s - d = 0\.4 m"):
        ChairParams(x_G=0.41)
    with pytest.raises(ParameterError, match=r"d = 0\.45 m: must be < x_s = 0\.45 m"):
        ChairParams(d=0.45)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_are_refused(bad):
    chair = Wheelchair()
    state = chair.initial_state()
    with pytest.raises(InputError, match=r"input M_R = .* N\.m must be finite"):
        chair.step(state, ChairInputs(M_L=1.0, M_R=bad), H)


@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan, math.inf])
def test_time_going_backwards_is_refused(h):
    chair = Wheelchair()
    with pytest.raises(InputError, match=r"step h = .* s must be finite and > 0"):
        chair.step(chair.initial_state(), ChairInputs(), h)
    with pytest.raises(InputError, match="time goes backwards"):
        chair.simulate([0.0, 0.1, 0.1, 0.2])


def test_simulate_keeps_the_rows_before_a_bad_input():
    chair = Wheelchair()
    t = np.arange(0.0, 1.0, H)
    M = np.full_like(t, 10.0)
    M[500] = math.nan
    with pytest.raises(InputError, match=r"M_L = nan N\.m.*at t = 0\.5 s") as err:
        chair.simulate(t, M_L=M, M_R=M)
    partial = err.value.result
    assert len(partial) == 501 and partial["time"][-1] == pytest.approx(0.5)
    assert np.all(np.isfinite(partial["v"])) and partial["v"][-1] > 0
    assert partial.units["omega_L"] == "rad/s"


def test_simulate_result_carries_units_and_names():
    res = Wheelchair().simulate(np.arange(0.0, 0.01, H), M_L=1.0)
    assert res.names[0] == "time" and res.names[1:] == Wheelchair.Outputs._fields
    assert res.units["v"] == "m/s" and res.units["M_L" if "M_L" in res.units else "x"] == "m"
    with pytest.raises(InputError, match="unknown input"):
        Wheelchair().simulate([0.0, 0.1], M_X=1.0)
