"""Haptic biofeedback (models.md §4, check K10): effectiveness, rim geometry, the M_BF law, bad input."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import needs
from wcfmi.errors import InputError, ParameterError
from wcfmi.models.biofeedback import (
    Biofeedback,
    BiofeedbackInputs,
    BiofeedbackParams,
    BiofeedbackTables,
    effective_force,
    fef,
    mef,
    tangential_force,
    total_force,
)
from wcfmi.models.propulsion.synthetic import SyntheticUser

finite = st.floats(-200.0, 200.0)
angle = st.floats(-math.pi, math.pi)

CONSTANT_TARGET = BiofeedbackTables(theta_T=(0.0,), MEF_T=(60.0,), theta_eps=(0.0,), eps=(0.1,))


def push_inputs(MEF: float, *, omega: float = 3.0, theta: float = 0.0, contact: float = 1.0,
                F_tot: float = 50.0) -> BiofeedbackInputs:
    """Left-wheel inputs with a given MEF [%]: force (0.6, -0.8) F_tot, Mz chosen for that MEF (r_h 0.27)."""
    return BiofeedbackInputs(Mz_L=MEF / 100.0 * F_tot * 0.27, Fx_L=0.6 * F_tot, Fy_L=-0.8 * F_tot,
                             theta_L=theta, omega_L=omega, contact_L=contact)


def evaluate(bf: Biofeedback, *inputs: BiofeedbackInputs) -> list[tuple[float, ...]]:
    """Step through the inputs (1 ms each); the outputs after each step."""
    state, out = bf.initial_state(), []
    for u in inputs:
        state, y = bf.step(state, u, 1e-3)
        out.append(y)
    return out


def test_k10_effective_force_and_mef():
    # models.md §6, K10: Mz = 8 N·m, r_h = 0.27 m, F_tot = 50 N -> Mz/r_h = 29.63 N, MEF = 59.3 %.
    assert round(effective_force(8.0, 0.27), 2) == 29.63
    assert round(mef(8.0, 50.0, 0.27), 1) == 59.3
    assert total_force(30.0, -40.0, 0.0) == pytest.approx(50.0)
    [y] = evaluate(Biofeedback(), BiofeedbackInputs(Mz_L=8.0, Fx_L=30.0, Fy_L=-40.0, omega_L=3.0,
                                                   contact_L=1.0))
    assert round(y.MEF_L, 1) == 59.3


@given(Fx=finite, Fy=finite, phi_h=angle, r_h=st.floats(0.2, 0.35))
def test_tangential_force_gives_the_moment_of_a_rim_force(Fx, Fy, phi_h, r_h):
    # models.md §0, §4: hand at r_h (sin φ, cos φ) in (x forward, y up); forward rotation is about -z
    # (z = x × y), so the moment of the force about the forward axis is -(p × F)_z = r_h F_t.
    p = r_h * np.array([math.sin(phi_h), math.cos(phi_h), 0.0])
    moment = -np.cross(p, [Fx, Fy, 0.0])[2]
    assert r_h * tangential_force(Fx, Fy, phi_h) == pytest.approx(moment, abs=1e-9)


def test_fef_of_simple_pushes():
    # Forward at top dead centre and downward at the front are fully tangential; a radial push is not.
    assert fef(tangential_force(40.0, 0.0, 0.0), 40.0) == pytest.approx(100.0)
    assert fef(tangential_force(0.0, -40.0, math.pi / 2), 40.0) == pytest.approx(100.0)
    assert fef(tangential_force(0.0, -40.0, 0.0), 40.0) == pytest.approx(0.0, abs=1e-12)


def test_no_force_gives_zero_effectiveness_and_no_biofeedback():
    assert mef(5.0, 0.0, 0.27) == 0.0
    assert fef(3.0, 0.0) == 0.0
    bf = Biofeedback(tables=CONSTANT_TARGET)
    for F_tot in (0.0, 1e-300, 4.0):  # at or below F_min = 5 N: not a push, whatever Mz says
        [y] = evaluate(bf, BiofeedbackInputs(Mz_L=2.0, Fx_L=F_tot, omega_L=3.0, contact_L=1.0))
        assert all(math.isfinite(v) for v in y)
        assert (y.MEF_L, y.FEF_L, y.M_BF_L, y.M_eff_L) == (0.0, 0.0, 0.0, 2.0)


def test_no_biofeedback_when_mef_meets_target_or_hand_is_off():
    bf = Biofeedback(tables=CONSTANT_TARGET)
    for MEF in (60.0, 75.0):
        [y] = evaluate(bf, push_inputs(MEF))
        assert y.M_BF_L == 0.0
        assert y.M_eff_L == pytest.approx(MEF / 100.0 * 50.0 * 0.27)
    [y] = evaluate(bf, push_inputs(40.0, contact=0.0))  # recovery: below target, but no contact
    assert y.M_BF_L == 0.0
    assert y.M_eff_L == push_inputs(40.0).Mz_L


def test_biofeedback_grows_with_deviation_and_intensity():
    # M_BF = ε max(0, MEF_T − MEF) s(ω) (models.md §4): proportional to the deficit and to ε.
    bf = Biofeedback(tables=CONSTANT_TARGET)
    strong = Biofeedback(tables=BiofeedbackTables(theta_T=(0.0,), MEF_T=(60.0,), theta_eps=(0.0,), eps=(0.3,)))
    m = {MEF: evaluate(bf, push_inputs(MEF))[0].M_BF_L for MEF in (55.0, 50.0, 40.0)}
    assert 0.0 < m[55.0] < m[50.0] < m[40.0]
    assert m[40.0] == pytest.approx(2.0 * m[50.0])
    assert m[50.0] == pytest.approx(0.1 * 10.0, rel=1e-9)  # ω = 3 rad/s >> ω_ε: s(ω) = 1
    stronger = evaluate(strong, push_inputs(50.0))[0].M_BF_L
    assert stronger == pytest.approx(3.0 * m[50.0])
    y = evaluate(bf, push_inputs(50.0))[0]
    assert y.M_eff_L == pytest.approx(push_inputs(50.0).Mz_L - y.M_BF_L)


def test_push_angle_since_onset_sets_the_target():
    # Target 50 % at θ_p = 0 rising to 90 % at θ_p = 1 rad: 70 % half-way.
    tables = BiofeedbackTables(theta_T=(0.0, 1.0), MEF_T=(50.0, 90.0), theta_eps=(0.0,), eps=(0.1,))
    out = evaluate(Biofeedback(tables=tables),
                   push_inputs(50.0, theta=2.0), push_inputs(50.0, theta=2.5),
                   push_inputs(50.0, theta=3.0, contact=0.0), push_inputs(50.0, theta=4.0))
    assert [y.theta_p_L for y in out] == pytest.approx([0.0, 0.5, 0.0, 0.0])
    assert [y.M_BF_L for y in out] == pytest.approx([0.0, 0.1 * 20.0, 0.0, 0.0])


@given(omega=st.floats(-20.0, 20.0), MEF=st.floats(-50.0, 100.0))
def test_biofeedback_is_a_resistance(omega, MEF):
    # ε ≥ 0 and s(ω) has the sign of ω: M_BF ω ≥ 0, never energy into the wheel; none at rest.
    [y] = evaluate(Biofeedback(tables=CONSTANT_TARGET), push_inputs(MEF, omega=omega))
    assert y.M_BF_L * omega >= 0.0
    if omega == 0.0:
        assert y.M_BF_L == 0.0


def test_sides_are_independent():
    u = push_inputs(40.0)._replace(Mz_R=0.0, Fx_R=30.0, Fy_R=-40.0, omega_R=3.0, contact_R=1.0)
    [y] = evaluate(Biofeedback(tables=CONSTANT_TARGET), u)
    assert y.M_BF_L > 0.0
    assert y.MEF_R == 0.0
    right = y.M_BF_R
    assert right == pytest.approx(0.1 * 60.0)


def test_fef_equals_mef_for_the_synthetic_user():
    # The synthetic user applies no moment of its own hand: Mz = r_h F_t, so the geometric FEF computed from
    # (Fx, Fy) and the wheel angle must equal the MEF (same φ_on), which checks both geometries at once.
    t = np.arange(0.0, 3.0, 1e-3)
    theta = 2.5 * t
    user = SyntheticUser().simulate(t, theta_L=theta, theta_R=theta, omega_L=2.5, omega_R=2.5)
    res = Biofeedback().simulate(t, Mz_L=user["M_L"], Fx_L=user["Fx_L"], Fy_L=user["Fy_L"], Fz_L=user["Fz_L"],
                                 theta_L=theta, omega_L=2.5, contact_L=user["contact_L"])
    pushing = res["theta_p_L"] > 0.0
    assert pushing.sum() > 500
    assert np.allclose(res["FEF_L"][pushing], res["MEF_L"][pushing], atol=1e-6)
    assert res["MEF_L"][pushing].max() > 60.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"r_h": 0.0}, "r_h = 0.0 m: must be > 0"),
    ({"omega_eps": -1.0}, "omega_eps = -1.0 rad/s"),
    ({"F_min": math.nan}, "F_min = nan N: must be a finite number"),
    ({"phi_on": 4.0}, "phi_on = 4.0 rad"),
])
def test_bad_parameters(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        BiofeedbackParams(**kwargs)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"theta_T": (0.0, 0.5, 0.4), "MEF_T": (50.0, 60.0, 70.0)},
     r"theta_T\[2\] \(node theta_T_2\) = 0.4 rad: .*increasing \(> theta_T_1 = 0.5 rad\)"),
    ({"theta_T": (0.0, 0.5), "MEF_T": (50.0,)}, "as many values as breakpoints"),
    ({"theta_T": (), "MEF_T": ()}, "at least one"),
    ({"MEF_T": (50.0, 70.0, 120.0, 70.0, 50.0)}, r"MEF_T\[2\] \(node MEF_T_2\) = 120.0 %: must be >= 0 and <= 100"),
    ({"theta_eps": (0.0,), "eps": (-0.1,)}, r"eps\[0\] \(node eps_0\) = -0.1 N.m/%: must be >= 0"),
    ({"theta_eps": (math.inf,), "eps": (0.1,)}, r"theta_eps\[0\] \(node theta_eps_0\) = inf rad"),
])
def test_bad_tables(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        BiofeedbackTables(**kwargs)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_input_is_refused(value):
    bf = Biofeedback()
    with pytest.raises(InputError, match=rf"input Fx_L = {value} N must be finite"):
        bf.step(bf.initial_state(), push_inputs(50.0)._replace(Fx_L=value), 1e-3)


# --- the tables through the FMU: scalar nodes -------------------------------------------------------------


def test_tables_round_trip_through_their_nodes():
    tables = BiofeedbackTables(MEF_T=(40.0, 75.0, 90.0, 75.0, 40.0), eps=(0.05, 0.1, 0.2, 0.1, 0.05))
    nodes = tables.nodes()
    assert [n[0] for n in nodes[:6]] == ["theta_T_0", "theta_T_1", "theta_T_2", "theta_T_3", "theta_T_4",
                                         "MEF_T_0"]
    assert {n[0]: n[2] for n in nodes}["MEF_T_3"] == "%" and {n[0]: n[2] for n in nodes}["eps_1"] == "N.m/%"
    assert BiofeedbackTables.from_nodes({n[0]: n[1] for n in nodes}) == tables
    assert BiofeedbackTables.from_nodes({"MEF_T_2": 85.0}).MEF_T == (50.0, 70.0, 85.0, 70.0, 50.0)


@pytest.fixture(scope="module")
def biofeedback_fmu(tmp_path_factory):
    needs("fmpy", "pythonfmu")
    from fmpy import extract

    from wcfmi.fmi.builder import FMU_SCRIPTS, build_fmu

    out = tmp_path_factory.mktemp("biofeedback")
    return Path(extract(str(build_fmu(FMU_SCRIPTS / "biofeedback.py", out)), unzipdir=str(out / "unzipped")))


def push_signals(t: np.ndarray) -> np.ndarray:
    """One push on the left rim: contact from 0.1 s, the wheel turning at 3 rad/s, MEF ≈ 59 %."""
    contact = (t >= 0.1).astype(float)
    rows = [t, 8.0 * contact, 30.0 * contact, -40.0 * contact, 3.0 * t, np.full_like(t, 3.0), contact]
    names = ["time", "Mz_L", "Fx_L", "Fy_L", "theta_L", "omega_L", "contact_L"]
    return np.array(list(zip(*rows, strict=True)), dtype=[(n, float) for n in names])


def test_a_table_node_set_through_the_fmu_changes_the_moment_as_the_model_computes(biofeedback_fmu):
    from fmpy import simulate_fmu

    t = np.arange(0.0, 0.6 + 1e-9, 1e-3)
    signals = push_signals(t)
    start = {"MEF_T_2": 95.0, "eps_2": 0.3}
    res = simulate_fmu(str(biofeedback_fmu), stop_time=0.6, step_size=1e-3, output_interval=1e-3, input=signals,
                       start_values=start, output=["M_BF_L", "theta_p_L"])
    default = simulate_fmu(str(biofeedback_fmu), stop_time=0.6, step_size=1e-3, output_interval=1e-3,
                           input=signals, output=["M_BF_L"])
    model = Biofeedback(tables=BiofeedbackTables.from_nodes(start))
    # The model stepped as fmpy steps the FMU: each step's inputs those at its start.
    state = model.initial_state_for(BiofeedbackInputs(**{n: signals[n][0] for n in signals.dtype.names[1:]}))
    expected = [model.outputs(state).M_BF_L]
    for row in signals[:-1]:
        state, y = model.step(state, BiofeedbackInputs(**{n: row[n] for n in signals.dtype.names[1:]}), 1e-3)
        expected.append(y.M_BF_L)
    assert np.allclose(res["M_BF_L"], expected[: len(res)], rtol=0, atol=1e-12)
    assert res["M_BF_L"].max() > default["M_BF_L"].max() + 1.0, "the higher target and intensity act"


@pytest.mark.parametrize(("start", "expected"), [
    ({"MEF_T_1": 130.0}, "BiofeedbackTables.MEF_T[1] (node MEF_T_1) = 130.0 %: must be >= 0 and <= 100"),
    ({"theta_T_3": 0.5}, "BiofeedbackTables.theta_T[3] (node theta_T_3) = 0.5 rad: breakpoints must be finite "
                         "and strictly increasing (> theta_T_2 = 0.8 rad)"),
])
def test_a_bad_table_node_is_an_error_naming_it(biofeedback_fmu, start, expected):
    from test_fmi_fmus import Host

    host = Host(biofeedback_fmu, start=start)
    try:
        errors = [m for s, m in host.messages if s == 3]
        assert errors and "initialization failed" in errors[0] and expected in errors[0]
        from fmpy.fmi1 import FMICallException

        with pytest.raises(FMICallException):
            host.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    finally:
        host.close()
