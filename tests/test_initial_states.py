"""Initial states as parameters: the estimator's caster angles, the chair's speeds and pose (models.md §1, §2, K5)."""

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, simulate_fmu

from wcfmi.errors import ParameterError
from wcfmi.fmi.builder import FMU_SCRIPTS, build_all
from wcfmi.models.caster import FEEDS, CasterEstimator, CasterInputs, CasterParams
from wcfmi.models.wheelchair import DYNAMICS, ChairInputs, ChairParams, Wheelchair

H = 1e-3
EVERY = 4
"""The estimator under test reads the wheel angles every 4 chair steps (250 Hz, an instrumented wheel's rate)."""
SWUNG = (2.8, -2.8)
"""Casters swung nearly forward, as a reverse leaves them [rad]."""


def pivot_spin(phi_true0: tuple[float, float], phi_est0: tuple[float, float], T: float = 2.0) -> np.ndarray:
    """Errors [deg] of the angle-fed estimator against the WSC chair's caster angles in a pivot spin.

    The chair spins (hand moments −6 / +6 N.m; O drifts a little, the centre of mass being ahead of it) with
    its casters at ``phi_true0``; their true angles (the WSC chair's caster inputs) follow (C1) exactly from the
    chair's wheel speeds at every 1 ms step. The estimator under test starts at ``phi_est0`` and sees only the
    wheel angles, at 250 Hz.
    """
    chair = Wheelchair(ChairParams(dynamics="WSC"))
    truth = CasterEstimator(CasterParams.matching(chair.params, phi_L0=phi_true0[0], phi_R0=phi_true0[1]))
    est = CasterEstimator(CasterParams.matching(chair.params, "angle", phi_L0=phi_est0[0], phi_R0=phi_est0[1]))
    c_state, t_state, e_state = chair.initial_state(), truth.initial_state(), est.initial_state()
    phi = truth.outputs(t_state)
    errors = []
    for k in range(round(T / H)):
        c_state, wheels = chair.step(c_state, ChairInputs(-6.0, 6.0, phi.phi_L, phi.phi_R), H)
        t_state, phi = truth.step(t_state, CasterInputs(wheels.omega_L, wheels.omega_R), H)
        if (k + 1) % EVERY == 0:
            e_state, y = est.step(e_state, CasterInputs(theta_L=wheels.theta_L, theta_R=wheels.theta_R), EVERY * H)
            errors.append([math.remainder(y.phi_L - phi.phi_L, 2 * math.pi),
                           math.remainder(y.phi_R - phi.phi_R, 2 * math.pi)])
    assert c_state.theta_L < 0.0 < c_state.theta_R and c_state.psi > 2.0, "wheels turning in opposite directions"
    return np.degrees(np.array(errors))


def rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(errors**2)))


def test_estimator_started_at_the_true_caster_angles_tracks_a_pivot_spin():
    started_right, started_at_zero = pivot_spin(SWUNG, SWUNG), pivot_spin(SWUNG, (0.0, 0.0))
    assert rms(started_right) < 1.0
    # From φ = 0 the estimate is far off (≈ 40° RMS) until the spin has dragged both casters round.
    assert rms(started_at_zero) > 20.0
    assert np.abs(started_at_zero[: len(started_at_zero) // 4]).max() > 90.0


def test_estimator_starts_at_its_parameters_in_both_feeds():
    for feed in ("speed", "angle"):
        est = CasterEstimator(CasterParams(feed=feed, phi_L0=1.2, phi_R0=-0.4))
        y = est.outputs(est.initial_state())
        assert (y.phi_L, y.phi_R) == (1.2, -0.4)
    # The angle feed's first difference starts from the first sample's wheel angles, not from 0.
    est = CasterEstimator(CasterParams(feed="angle", phi_L0=0.3, phi_R0=0.3))
    res = est.simulate([0.0, 0.01], theta_L=[50.0, 50.0], theta_R=[50.0, 50.0])
    assert res["phi_L"].tolist() == [0.3, 0.3]


def test_caster_start_angle_out_of_range_is_rejected_naming_it():
    with pytest.raises(ParameterError, match=r"CasterParams\.phi_L0 = 4\.0 rad: must be >= -3\.14159"):
        CasterParams(phi_L0=4.0)


@pytest.mark.parametrize("model", DYNAMICS)
def test_chair_started_at_v0_coasts_down_per_k5(model):
    # K5: Coulomb only, μ = 0.015 everywhere: a = μ m g / m_eq = 13.2435 N / 92.222 kg = 0.1436 m/s².
    chair = Wheelchair(ChairParams(dynamics=model, mu_r=0.015, mu_c=0.015, CdA=0.0, v0=1.2))
    a = 0.015 * 90.0 * 9.81 / chair.coefficients.m_v
    assert a == pytest.approx(0.1436, abs=5e-5)
    t = np.arange(0.0, 9.0 + H / 2, H)
    res = chair.simulate(t)
    moving = t < 1.2 / a - 0.05
    assert res["v"][0] == 1.2
    np.testing.assert_allclose(res["v"][moving], 1.2 - a * t[moving], atol=1e-9)
    np.testing.assert_allclose(res["x"][moving], 1.2 * t[moving] - a * t[moving] ** 2 / 2, atol=1e-9)
    assert res["x"][-1] == pytest.approx(1.2**2 / (2 * a), abs=1e-6)
    assert res["v"][-1] == pytest.approx(0.0, abs=1e-9)


def test_pose_offsets_are_a_rigid_motion_of_the_path():
    base = dict(dynamics="WSC", v0=0.8, omega0=0.4)
    x0, y0, psi0 = 2.5, -1.25, 0.7
    t = np.arange(0.0, 3.0 + H / 2, H)
    pushes = dict(M_L=np.where(t % 1.0 < 0.4, 6.0, 0.0), M_R=np.where(t % 1.0 < 0.4, 9.0, 0.0), phi_L=0.3,
                  phi_R=0.2)
    ref = Wheelchair(ChairParams(**base)).simulate(t, **pushes)
    moved = Wheelchair(ChairParams(**base, x0=x0, y0=y0, psi0=psi0)).simulate(t, **pushes)
    c, s = math.cos(psi0), math.sin(psi0)
    assert np.ptp(ref["psi"]) > 0.4 and np.hypot(ref["x"][-1], ref["y"][-1]) > 2.0, "a curved path"
    np.testing.assert_allclose(moved["x"], x0 + c * ref["x"] - s * ref["y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved["y"], y0 + s * ref["x"] + c * ref["y"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved["psi"], psi0 + ref["psi"], rtol=0, atol=1e-12)
    for name in ("v", "omega", "omega_L", "omega_R", "theta_L", "theta_R"):
        np.testing.assert_array_equal(moved[name], ref[name])


def test_straight_line_chair_refuses_a_yaw_rate():
    with pytest.raises(ParameterError, match=r"ChairParams\.omega0 = 0\.5 rad/s: must be 0 with dynamics = WSL"):
        ChairParams(dynamics="WSL", omega0=0.5)


# --- the FMUs honour them (built, run by fmpy) --------------------------------------------------------


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The two FMUs, built and extracted once: the FMUs of one build share their embedded package, which must
    stay where the first one loaded it (simulate_fmu would delete its own extraction)."""
    out = tmp_path_factory.mktemp("initial")
    scripts = [FMU_SCRIPTS / "wheelchair.py", FMU_SCRIPTS / "caster_estimator.py"]
    return {p.stem: Path(extract(str(p), unzipdir=str(out / p.stem))) for p in build_all(out, scripts)}


def test_wheelchair_fmu_starts_from_its_initial_state_parameters(fmus):
    start = {"dynamics": "IRE", "mu_r": 0.015, "mu_c": 0.015, "CdA": 0.0, "v0": 1.2, "x0": 2.0, "y0": -1.0,
             "psi0": 0.5}
    res = simulate_fmu(str(fmus["Wheelchair"]), start_time=0.0, stop_time=2.0, output_interval=0.01,
                       start_values={**start, "dynamics": DYNAMICS.index("IRE") + 1},  # the item's value
                       output=["v", "x", "y", "psi"])
    params = ChairParams(**start)
    chair = Wheelchair(params)
    a = 0.015 * 90.0 * 9.81 / chair.coefficients.m_v
    t = res["time"]
    assert (res["v"][0], res["x"][0], res["y"][0], res["psi"][0]) == (1.2, 2.0, -1.0, 0.5)
    np.testing.assert_allclose(res["v"], 1.2 - a * t, atol=1e-9)
    travelled = 1.2 * t - a * t**2 / 2
    np.testing.assert_allclose(res["x"], 2.0 + travelled * math.cos(0.5), atol=1e-9)
    np.testing.assert_allclose(res["y"], -1.0 + travelled * math.sin(0.5), atol=1e-9)


def test_caster_fmu_starts_from_its_initial_angles(fmus):
    # Angle feed, wheels turning in opposite directions from 10 rad: a pivot spin read by the wheel angles.
    t_in = np.arange(0.0, 1.0 + 0.002, 0.004)
    theta = 10.0 + 2.0 * t_in
    signals = np.array(list(zip(t_in, theta[::-1] - theta[-1] + 10.0, theta, strict=True)),
                       dtype=[("time", float), ("theta_L", float), ("theta_R", float)])
    start = {"feed": "angle", "phi_L0": SWUNG[0], "phi_R0": SWUNG[1]}
    res = simulate_fmu(str(fmus["CasterEstimator"]), start_time=0.0, stop_time=1.0, output_interval=0.004,
                       step_size=0.004, start_values={**start, "feed": FEEDS.index("angle") + 1}, input=signals,
                       output=["phi_L", "phi_R"])
    est = CasterEstimator(CasterParams(**start))
    ref = est.simulate(t_in, theta_L=signals["theta_L"], theta_R=signals["theta_R"])
    assert (res["phi_L"][0], res["phi_R"][0]) == SWUNG
    # fmpy sets each step's inputs at its start, the angle feed reads them as the angles at its end: one sample
    # late. The first step's difference is 0 (not 10 rad / 4 ms): the FMU took the angles set at initialization.
    assert (res["phi_L"][1], res["phi_R"][1]) == SWUNG
    np.testing.assert_allclose(res["phi_L"][1:], ref["phi_L"][: len(res) - 1], atol=1e-9)
    np.testing.assert_allclose(res["phi_R"][1:], ref["phi_R"][: len(res) - 1], atol=1e-9)


def test_estimator_system_carries_the_initial_caster_angles():
    # Estimator.ssd binds the angle-fed caster set, which carries phi_L0, phi_R0 [rad] (ssp/generate.py).
    import xml.etree.ElementTree as ET

    ssp = Path(__file__).resolve().parents[1] / "ssp"
    system = ET.parse(ssp / "Estimator.ssd").getroot()
    caster = next(c for c in system.iter("{http://ssp-standard.org/SSP1/SystemStructureDescription}Component")
                  if c.get("name") == "caster")
    sources = [b.get("source") for b in caster.iter() if b.tag.endswith("ParameterBinding")]
    assert sources == ["resources/everyday_chair_casters_angle.ssv"]
    values = ET.parse(ssp / sources[0]).getroot()
    found = {p.get("name"): p[0].attrib for p in values.iter() if p.tag.endswith("}Parameter")}
    assert found["phi_L0"] == {"value": "0.0", "unit": "rad"} and found["phi_R0"] == {"value": "0.0", "unit": "rad"}
    assert found["feed"] == {"value": str(FEEDS.index("angle") + 1)}  # an ssv:Integer: the item's value
