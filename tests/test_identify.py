"""Identification from recordings (issue 13 items 1, 2; models.md §2 identification, K5).

Acceptance (issue 13): synthetic truth (known parameters, SmartWheel-like quantisation, 240 Hz) identified back
by output error within 2 % with standard errors covering the truth, the non-identifiable flagged; the real
overground trial (one wheel, symmetric pushing assumed) fitted by WSL with a wheel-speed RMS error <= 7 % of the
RMS speed and a plausible mass, the equation-error fit beside it with its conditioning; K5 (from 1.5 m/s stops
after 10.445 s over 7.834 m) recovered from simulated coast-downs, with and without viscous and quadratic terms.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from wcfmi import cli
from wcfmi.identify.coastdown import CoastDown, digiovine, fit_coastdown
from wcfmi.identify.equation_error import fit_equation_error
from wcfmi.identify.output_error import fit_output_error
from wcfmi.identify.paramset import write_chair_ssv
from wcfmi.identify.predict import predict_wheel_speeds
from wcfmi.identify.trial import Trial, from_recording, smartwheel_like
from wcfmi.identify.velocity import format_table, held_out
from wcfmi.models.wheelchair import DYNAMICS, ChairParams, Wheelchair, static_loads
from wcfmi.recordings.smartwheel import TICKS_PER_REVOLUTION

RATE = 240.0
TICK = 2 * math.pi / TICKS_PER_REVOLUTION
TRUTH = ChairParams(dynamics="WSC", m=80.0, J_G=4.0, mu_r=0.012, mu_c=0.025, h_max=1 / RATE)
START = ChairParams(dynamics="WSC", h_max=1 / RATE)  # the defaults: m 90, J_G 5, mu_r 0.010, mu_c 0.020


def _simulated(truth: ChairParams, seed: int, seconds: float = 10.0, steer: float = 0.6) -> Trial:
    """Pushes at 0.9 Hz steered left and right, the truth's wheel speeds as two SmartWheels record them."""
    t = np.arange(0.0, seconds, 1 / RATE)
    turn = steer * np.sin(2 * np.pi * 1.5 * t / seconds + seed)
    push = np.clip(25.0 * np.sin(2 * np.pi * 0.9 * t), 0.0, None)
    m_l, m_r = push * (1 - turn), push * (1 + turn)
    zeros = np.zeros_like(t)
    omega_l, omega_r = predict_wheel_speeds(truth, Trial("moments", t, m_l, m_r, zeros, zeros))
    return smartwheel_like(Trial(f"curve {seed}", t, m_l, m_r, omega_l, omega_r), seed=seed)


@pytest.fixture(scope="module")
def curves() -> list[Trial]:
    return [_simulated(TRUTH, seed) for seed in (1, 2)]


@pytest.fixture(scope="module")
def overground(offsets_trial, baseline) -> Trial:
    return from_recording(offsets_trial.remove_offsets(baseline=baseline), name="overground").decimate(4)


# --- coast-down -------------------------------------------------------------------------------------------------

def _coast(p: ChairParams) -> tuple[np.ndarray, np.ndarray, float, float]:
    """A WSL coast-down from 1.5 m/s: time, encoder-quantised wheel angle, the model's stop time and distance."""
    chair = Wheelchair(p)
    t = np.arange(0.0, 12.0, 1 / RATE)
    res = chair.simulate(t, state0=chair.initial_state(v=1.5))
    k = int(np.argmax(res["v"] < p.v_eps))
    return t, np.round(res["theta_R"] / TICK) * TICK, float(t[k]), float(res["x"][k])


def test_k5_recovered_from_a_simulated_coast_down():
    # K5: Coulomb only, μ = 0.015, m_eq = 92.222 kg: a = 0.1436 m/s², from 1.5 m/s stops after 10.445 s, 7.834 m.
    t, theta, _, _ = _coast(ChairParams(dynamics="WSL", mu_r=0.015, mu_c=0.015, CdA=0.0))
    for fit in (digiovine(t, theta, 0.30), fit_coastdown(t, theta, 0.30)):
        assert fit.a0 == pytest.approx(0.1436, abs=5e-5)
        assert fit.v0 == pytest.approx(1.5, abs=1e-4)
        assert fit.stop_time == pytest.approx(10.445, abs=2e-3)
        assert fit.distance == pytest.approx(7.834, abs=1e-3)
        assert fit.a0 * 92.222 == pytest.approx(0.015 * 90 * 9.81, rel=1e-3)  # the ratio to the inertia: μ m g


def test_coast_down_with_air_drag_direct_fit_beats_the_polynomial():
    # K5's chair with air drag (½ ρ C_dA v², C_dA 0.4 m²): a₂ = ½ ρ C_dA/m_eq = 0.002602 1/m. The polynomial's
    # constant deceleration is biased (measured 1.2 %); the direct fit of the stop recovers a₀, a₂ and the stop.
    p = ChairParams(dynamics="WSL", mu_r=0.015, mu_c=0.015, CdA=0.4)
    t, theta, stop, distance = _coast(p)
    m_eq = Wheelchair(p).coefficients.m_v
    direct, poly = fit_coastdown(t, theta, p.r, quadratic=True), digiovine(t, theta, p.r)
    assert direct.a0 == pytest.approx(0.1436, rel=2e-3)
    assert direct.a2 == pytest.approx(0.5 * 1.2 * 0.4 / m_eq, rel=2e-2)
    assert direct.stop_time == pytest.approx(stop, abs=5e-3) and direct.distance == pytest.approx(distance, abs=2e-3)
    assert abs(poly.a0 / 0.1436 - 1) > 5e-3 and abs(poly.stop_time - stop) > 0.02


def test_coast_down_with_a_viscous_term():
    # An independent law v̇ = −(a₀ + a₁ v) from 1.5 m/s, its angle quantised to encoder ticks: a₁ comes back.
    truth = CoastDown(1.5, 0.10, 0.04)
    t = np.arange(0.0, 14.0, 1 / RATE)
    theta = np.round(truth.path(t) / 0.30 / TICK) * TICK
    fit = fit_coastdown(t, theta, 0.30, viscous=True)
    assert fit.a0 == pytest.approx(0.10, rel=5e-3) and fit.a1 == pytest.approx(0.04, rel=2e-2)
    # closed form of the stop: t = ln(1 + a₁ v₀/a₀)/a₁
    assert fit.stop_time == pytest.approx(math.log(1 + 0.04 * 1.5 / 0.10) / 0.04, abs=5e-3)


# --- prediction and output error --------------------------------------------------------------------------------

def test_predict_is_pure_picklable_and_the_model():
    trial = _simulated(TRUTH.replace(dynamics="WSL"), 3, seconds=2.0, steer=0.0)
    again = pickle.loads(pickle.dumps(predict_wheel_speeds))
    wsl = TRUTH.replace(dynamics="WSL")
    first, second = predict_wheel_speeds(wsl, trial), again(wsl, trial)
    assert all(np.array_equal(a, b) for a, b in zip(first, second, strict=True))
    assert trial.initial_speeds() == (0.0, 0.0)  # the simulation's, not the filtered estimate's (-2 mrad/s)
    chair = Wheelchair(TRUTH.replace(dynamics="WSL"))
    direct = chair.simulate(trial.time, M_L=trial.M_L, M_R=trial.M_R)
    assert np.array_equal(first[1], direct["omega_R"])


def test_synthetic_truth_identified_back_within_2_percent(curves, caplog):
    # Output error, WSC form, on a curved trial at 240 Hz with SmartWheel quantisation: every parameter within 2 %
    # of the truth and within 2.5 standard errors of it (measured: m 0.01 %, J_G 0.03 %, μ_r 0.1 %, μ_c 0.3 %,
    # each within 0.8 standard errors).
    fit = fit_output_error(curves[0], START, starts=1)
    truth = np.array([getattr(TRUTH, n) for n in fit.names])
    assert fit.names == ("m", "J_G", "mu_r", "mu_c") and fit.unidentifiable == ()
    assert np.all(np.abs(fit.values / truth - 1) <= 0.02), dict(zip(fit.names, fit.values, strict=True))
    assert np.all(np.abs(fit.values - truth) <= 2.5 * fit.stderr)
    assert np.all(fit.stderr < 0.02 * truth) and fit.relative_rms < 0.005
    assert np.allclose(np.diag(fit.correlation), 1.0) and np.all(np.abs(fit.correlation) <= 1.0 + 1e-9)


def test_yaw_inertia_from_a_straight_line_is_flagged(caplog):
    # Symmetric pushing, casters trailing: ω ≡ 0, so J_G has no effect and μ_c's column equals μ_r's. Both are
    # flagged (a warning names them), held at their start values, with infinite standard errors; m still fits.
    straight = _simulated(TRUTH, 4, seconds=4.0, steer=0.0)
    with caplog.at_level(logging.WARNING, logger="wcfmi.identify"):
        fit = fit_output_error(straight, START, starts=1)
    assert set(fit.unidentifiable) == {"J_G", "mu_c"}
    assert "J_G is not identifiable" in caplog.text
    assert fit.params.J_G == START.J_G and math.isinf(fit.stderr[fit.names.index("J_G")])
    # what μ_r takes: the whole resistance μ_r N_r + μ_c N_c of the truth, at the start's μ_c
    n_r, n_c = static_loads(TRUTH)
    assert fit.params.mu_r * n_r + START.mu_c * n_c == pytest.approx(TRUTH.mu_r * n_r + TRUTH.mu_c * n_c, rel=0.02)
    assert fit.params.m == pytest.approx(TRUTH.m, rel=0.02)


def test_real_overground_trial_wsl_fit_and_equation_error_beside(overground):
    # One instrumented wheel, symmetric pushing assumed: WSL output error fits m and μ_r (μ_c held) with an RMS
    # wheel-speed error <= 7 % of the RMS speed (measured 6.5 %) and a mass of person + chair (measured 97.6 ± 1.7 kg).
    fit = fit_output_error(overground, ChairParams(dynamics="WSL", h_max=1 / overground.rate), starts=2)
    assert fit.relative_rms <= 0.07
    m, se = fit.values[0], fit.stderr[0]
    assert 60.0 <= m <= 140.0 and 0.0 < se < 0.1 * m and 0.0 < fit.values[1] < 0.05
    # Equation error on the same data: two columns (m_eq and the lumped resistance), well conditioned, but the
    # acceleration regressor is noisy (the raw one 65 % of its RMS, 4 Hz filtered still biased): m_eq attenuated.
    eq = fit_equation_error(overground, fit.params)
    assert eq.kept == ("m_eq", "muN_r") and 1.0 <= eq.condition < 10.0
    assert eq.acceleration_noise > 0.3 and eq.value("m_eq") < 0.7 * fit.params.m


def test_equation_error_on_synthetic_curves_and_its_failure_on_noisy_acceleration(curves):
    # (W1), (W2) with the caster angles from the estimator: the inertias within 1.5 %, the resistances' sum 3 %.
    n_r, n_c = static_loads(TRUTH)
    eq = fit_equation_error(curves[0], TRUTH)
    assert eq.kept == ("m_eq", "m_xG", "muN_r", "muN_c", "J_eff") and eq.condition > 1.0
    assert eq.value("m_eq") == pytest.approx(80.0 + 2 * 0.1 / 0.09, rel=0.015)
    assert eq.value("J_eff") == pytest.approx(4.0 + 80.0 * 0.01 + 2 * 0.1 * 0.28**2 / 0.09, rel=0.015)
    assert eq.value("muN_r") + eq.value("muN_c") == pytest.approx(TRUTH.mu_r * n_r + TRUTH.mu_c * n_c, rel=0.03)
    # Speed noise 0.1 rad/s rms, differentiated without a real filter (cutoff 100 Hz): errors in the regressor
    # v̇ shrink m_eq (attenuation); the zero-lag 4 Hz filter keeps it within 3 %.
    rng = np.random.default_rng(5)
    noisy = replace(curves[0], omega_L=curves[0].omega_L + 0.1 * rng.standard_normal(len(curves[0])),
                    omega_R=curves[0].omega_R + 0.1 * rng.standard_normal(len(curves[0])))
    assert fit_equation_error(noisy, TRUTH, cutoff=100.0).value("m_eq") < 0.8 * 82.222
    assert fit_equation_error(noisy, TRUTH, cutoff=4.0).value("m_eq") == pytest.approx(82.222, rel=0.03)


# --- velocity estimation and the fitted parameter set -----------------------------------------------------------

def test_velocity_estimation_on_a_held_out_trial(curves):
    # Fit on one curved trial, check on another: WSC predicts both wheels within 1 % of their RMS speed; WSL
    # (no yaw) and IRE (yaw inertia m b², casters missing) do worse on curves, as in the paper (IRE 13/21 % vs
    # WSC 8/11 %).
    fits, rows = held_out(curves[0], curves[1:], START, starts=1)
    error = {(r.model, r.wheel): r.percent_rms for r in rows}
    assert error["WSC", "L"] < 1.0 and error["WSC", "R"] < 1.0
    for wheel in "LR":
        assert error["IRE", wheel] > 3 * error["WSC", wheel] and error["WSL", wheel] > 3 * error["WSC", wheel]
    table = format_table(rows)
    assert table.splitlines()[0].split() == ["model", "trial", "wheel", "RMS", "[m/s]", "%", "RMS", "%", "mean"]
    assert len(table.splitlines()) == 1 + 3 * 2 and fits["WSC"].unidentifiable == ()


def test_fitted_parameter_set_runs_in_the_overground_system(ssp_dir: Path, tmp_path: Path, capsys):
    # wcfmi identify writes the fit as an .ssv; the SSP's chair runs with it at once (--parameter-set chair=...).
    # The same first push (1 s, from rest) on a chair of 150 kg instead of 90: the speed scales as 1/m_eq
    # (resistances ∝ m too, so the ratio is exact up to the biofeedback's and caster's small share: 5 %).
    from wcfmi import cli
    from wcfmi.master.parameters import read_parameter_set
    from wcfmi.results import Result

    heavy = write_chair_ssv(tmp_path / "fitted.ssv", START.replace(m=150.0, J_G=8.0, dynamics="WSL"))
    read = {p.name: p.value for p in read_parameter_set(heavy).parameters}
    assert read["m"] == 150.0 and read["dynamics"] == DYNAMICS.index("WSL") + 1 and "v0" not in read
    speeds = {}
    for name, extra in (("default", []), ("fitted", ["--parameter-set", f"chair={heavy}"])):
        out = tmp_path / f"{name}.csv"
        assert cli.main(["run", str(ssp_dir), "--variant", "Overground", "--stop-time", "1", *extra,
                         "--output", str(out)]) == 0
        speeds[name] = Result.from_csv(out)["chair.v"][-1]
    capsys.readouterr()
    m_eq = {"default": 90.0 + 2 * 0.1 / 0.09, "fitted": 150.0 + 2 * 0.1 / 0.09}
    assert speeds["fitted"] / speeds["default"] == pytest.approx(m_eq["default"] / m_eq["fitted"], rel=0.05)


def test_wcfmi_identify_prints_the_tables(tmp_path: Path, capsys):
    from wcfmi import cli

    data = Path(__file__).parent / "data" / "smartwheel"
    ssv = tmp_path / "fitted.ssv"
    assert cli.main(["identify", str(data / "pushrimkinetics_offsets_propulsion.csv"), "--baseline",
                     str(data / "pushrimkinetics_offsets_baseline.csv"), "--model", "WSL", "--starts", "1",
                     "--ssv", str(ssv)]) == 0
    text = capsys.readouterr().out
    assert "symmetric pushing assumed" in text and "WSL: m = " in text and "condition number" in text
    assert "WSL   check part" in text and ssv.exists()
    assert cli.main(["identify", str(tmp_path / "missing.csv")]) == 2
    assert capsys.readouterr().err.strip() == f"wcfmi: error: {tmp_path / 'missing.csv'}: no such recording"


# --- coast-down: noise-robust stop, uncertainties, the command line --------------------------------------------

COAST = CoastDown(1.5, 0.1436)  # K5's chair: Coulomb only, from 1.5 m/s, stops after 10.445 s


def _noisy_coast(seed: int, sigma: float = 2e-3) -> tuple[np.ndarray, np.ndarray]:
    """14 s of K5's coast-down at 240 Hz, the angle with white noise of ``sigma`` [rad], then encoder ticks."""
    t = np.arange(0.0, 14.0, 1 / RATE)
    rng = np.random.default_rng(seed)
    return t, np.round((COAST.path(t) / 0.30 + rng.normal(0.0, sigma, t.size)) / TICK) * TICK


def test_the_stop_is_found_through_encoder_noise():
    # With 2 mrad of angle noise the stopped wheel's angle flickers: a stop found where the angle stops rising by
    # a tick kept the stopped samples in DiGiovine's polynomial (-9.5 % on a0). Found in the noise band, it is not.
    t, theta = _noisy_coast(1)
    poly = digiovine(t, theta, 0.30)
    assert poly.a0 == pytest.approx(COAST.a0, rel=1e-3) and poly.v0 == pytest.approx(1.5, rel=1e-3)
    assert COAST.stop_time - 0.5 < poly.rolling / RATE < COAST.stop_time
    rolling = fit_coastdown(t[t < 8.0], theta[t < 8.0], 0.30)  # cut before the stop: rolls throughout
    assert rolling.rolling == int(np.sum(t < 8.0)) and rolling.a0 == pytest.approx(COAST.a0, rel=5e-3)


def test_coast_down_standard_errors_cover_the_truth():
    # 40 seeded noisy coasts: the direct fit's 95 % intervals of a0 hold the truth at least 90 % of the time, and
    # its standard error is the spread of the estimates (within 30 %).
    fits = [fit_coastdown(*_noisy_coast(seed), 0.30) for seed in range(40)]
    a0 = np.array([f.a0 for f in fits])
    se = np.array([f.error("a0") for f in fits])
    assert np.mean(np.abs(a0 - COAST.a0) <= 1.96 * se) >= 0.9
    assert np.median(se) == pytest.approx(a0.std(ddof=1), rel=0.3)
    assert fits[0].resistance(92.222) == pytest.approx(92.222 * fits[0].a0)


def _smartwheel_csv(path: Path, t: np.ndarray, theta: np.ndarray, Mz: np.ndarray) -> Path:
    """A SmartWheel CSV export (layout: wcfmi.recordings.smartwheel) of the wheel angle and moment Mz given."""
    rows = []
    for k, (angle, m) in enumerate(zip(theta.tolist(), Mz.tolist(), strict=True)):
        ticks = round(angle / TICK)
        fields = [k + 1, k + 1, ticks, f"{math.degrees(ticks * TICK) % 360.0:.2f}", 0, 0, *[2048] * 6, *[0] * 6,
                  0, 0, 0, 0, 0, f"{m:.3f}", 0]
        rows.append(";".join(map(str, fields)))
    path.write_text("\n".join(rows) + "\n")
    return path


def test_the_coastdown_verb_starts_after_the_last_push(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    # 1 s of pushing at 5 rad/s (Mz 10 N.m), then the hands off: K5's coast from 1.5 m/s.
    t = np.arange(0.0, 15.0, 1 / RATE)
    release = int(RATE)
    theta = np.where(t < 1.0, 5.0 * t, 5.0 + COAST.path(np.maximum(t - t[release], 0.0)) / 0.30)
    recording = _smartwheel_csv(tmp_path / "coast.csv", t, theta, np.where(t < 1.0, 10.0, 0.0))
    assert cli.main(["coastdown", str(recording), "--m-eq", "92.222"]) == 0
    out = capsys.readouterr().out
    assert "coast from 1.000 s (the end of the hands' last contact)" in out
    direct = out.splitlines()[-1]
    assert "direct fit of the stop: v0 = 1.5000" in direct and "a0 = 0.1436" in direct
    force = float(direct.split("F = m_eq a0 = ")[1].split()[0])
    assert force == pytest.approx(0.015 * 90 * 9.81, rel=2e-3)  # K5: μ m g
    assert cli.main(["coastdown", str(recording), "--radius", "-1"]) == cli.USAGE_ERROR


# --- every assumption visible: held parameters, m_eq and F, warnings; two-wheel trials ---------------------------

DRAG_FREE = ChairParams(dynamics="WSL", m=80.0, mu_r=0.012, CdA=0.0, h_max=1 / RATE)


def test_a_held_parameter_is_listed_and_set_and_a_wrong_one_biases_the_fit():
    # A drag-free truth: holding the default C_dA = 0.4 m2 biases m_eq; the report says it was held at its
    # default, and with C_dA = 0 given the fit comes back to the truth, the report saying "given".
    from wcfmi.identify import report

    straight = _simulated(DRAG_FREE, 5, seconds=8.0, steer=0.0)
    start = ChairParams(dynamics="WSL", h_max=1 / RATE)
    biased = fit_output_error(straight, start, starts=1)
    fixed = fit_output_error(straight, start.replace(CdA=0.0), starts=1)
    truth = report.derived(fit_output_error(straight, DRAG_FREE, starts=1))
    m_eq = report.equivalent_mass(DRAG_FREE)
    assert abs(report.derived(biased)["m_eq"][0] / m_eq - 1) > 5e-3
    for fit in (fixed,):
        value, se = report.derived(fit)["m_eq"]
        assert value == pytest.approx(m_eq, rel=2e-3) and 0 < se < 0.02 * m_eq
        assert report.derived(fit)["F"][0] == pytest.approx(report.resistance(DRAG_FREE), rel=5e-3)
    assert truth["m_eq"][0] == pytest.approx(m_eq, rel=2e-3)
    held = {e.name: e for e in report.estimates(biased)}
    assert str(held["CdA"]) == "CdA = 0.4 m2 (held: default)" and str(held["I_w"]).endswith("(held: default)")
    assert held["m"].fitted and str(held["m"]).startswith("m = ") and " ± " in str(held["m"])
    assert str(held["J_G"]).endswith("(held: not in the model)")  # WSL has no yaw
    given = {e.name: e for e in report.estimates(fixed, {"CdA": 0.0})}
    assert str(given["CdA"]) == "CdA = 0 m2 (held: given)"
    physical = {f.name for f in dataclasses.fields(ChairParams)} - set(report.NOT_PHYSICAL)
    assert set(held) == physical  # every assumption is in the report


def test_the_report_warns_of_a_bound_and_of_parameters_it_cannot_tell_apart():
    from wcfmi.identify import report

    straight = _simulated(DRAG_FREE, 6, seconds=6.0, steer=0.0)
    fit = fit_output_error(straight, ChairParams(dynamics="WSL", CdA=0.0, h_max=1 / RATE), starts=1)
    rho = fit.correlation[0, 1]
    assert rho < -0.9  # m and μ_r on a straight trial
    [correlated] = [w for w in report.warnings(fit) if "correlate" in w]
    assert f"m and mu_r correlate at {rho:+.3f}" in correlated and "ill-conditioned" in correlated
    at_bound = dataclasses.replace(fit, values=np.array([300.0, fit.values[1]]))  # the search ended on m's bound
    [bound] = [w for w in report.warnings(at_bound) if "bound" in w]
    assert bound.startswith("m = 300 is at the upper bound of its search (20 to 300)")
    assert report.correlation_lines(fit)[1].split()[0] == "m"


def test_two_wheel_recordings_identify_the_curvilinear_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    # The truth's curve recorded by two SmartWheels, one file per side: WSC's m, J_G, mu_r, mu_c within 2 %.
    from wcfmi.identify.trial import wheel_angle

    trial = _simulated(TRUTH, 1, seconds=10.0)
    zeros = np.zeros_like(trial.time)
    exact = predict_wheel_speeds(TRUTH, Trial("moments", trial.time, trial.M_L, trial.M_R, zeros, zeros))
    files = [_smartwheel_csv(tmp_path / f"{side}.csv", trial.time, wheel_angle(omega, 1 / RATE), moment)
             for side, omega, moment in (("left", exact[0], trial.M_L), ("right", exact[1], trial.M_R))]
    assert cli.main(["identify", *map(str, files), "--model", "WSC", "--starts", "1", "--decimate", "1",
                     "--set", "CdA=0.4"]) == 0
    out = capsys.readouterr().out
    assert "two instrumented wheels (each side its own moment and speed)" in out
    line = next(text for text in out.splitlines() if text.strip().startswith("WSC: m = "))
    values = {part.split(" = ")[0].strip(" WSC:"): float(part.split(" = ")[1].split()[0])
              for part in line.split(";")[0].split(", ")}
    for name in ("m", "J_G", "mu_r", "mu_c"):
        assert values[name] == pytest.approx(getattr(TRUTH, name), rel=0.02), (name, values)
    table = out.split("velocity estimation")[1]
    assert "left.csv" in out and " L " in table and " R " in table  # each wheel checked on its own


def test_a_decimated_trial_is_fitted_through_the_same_velocity_filter():
    # At 60 Hz (decimate 4) the prediction was compared unfiltered with speeds filtered at 240 Hz: a straight
    # synthetic truth came back with m +0.47 % and mu_r -3.7 % (mean of 8 seeds). Through the filter of the same
    # time span (5 samples at 60 Hz): within 0.2 % and 1 %.
    from wcfmi.recordings.smartwheel import velocity_window

    assert [velocity_window(rate) for rate in (240.0, 120.0, 80.0, 60.0, 30.0)] == [21, 11, 7, 5, 3]
    start = ChairParams(dynamics="WSL", CdA=0.0, h_max=1 / RATE)
    errors = []
    for seed in range(4):
        trial = _simulated(DRAG_FREE, seed, seconds=6.0, steer=0.0).decimate(4)
        assert trial.filtered and trial.rate == pytest.approx(60.0)
        fit = fit_output_error(trial, start, starts=1)
        errors.append(fit.values / np.array([DRAG_FREE.m, DRAG_FREE.mu_r]) - 1.0)
    bias = np.mean(errors, axis=0)
    assert abs(bias[0]) < 2e-3 and abs(bias[1]) < 1e-2, bias


# --- the synthetic two-wheel suite (issue 23 item 1): straight, slalom, spin; each held parameter varied -----------

def _two_wheel(truth: ChairParams, kind: str, seed: int, seconds: float = 6.0) -> Trial:
    """Two SmartWheels on the truth: ``straight`` (both alike), ``slalom`` (4 steering cycles), ``spin`` (opposed)."""
    t = np.arange(0.0, seconds, 1 / RATE)
    push = np.clip(20.0 * np.sin(2 * np.pi * 0.9 * t), 0.0, None)
    turn = {"straight": 0.0 * t, "slalom": 0.6 * np.sin(2 * np.pi * 4 * t / seconds)}.get(kind)
    m_l, m_r = (-0.75 * push, 0.75 * push) if turn is None else (push * (1 - turn), push * (1 + turn))
    zeros = np.zeros_like(t)
    omega_l, omega_r = predict_wheel_speeds(truth, Trial("moments", t, m_l, m_r, zeros, zeros))
    return smartwheel_like(Trial(f"{kind} {seed}", t, m_l, m_r, omega_l, omega_r), seed=seed)


@pytest.mark.parametrize("kind", ["slalom", "spin"])
def test_slalom_and_spin_identify_the_whole_wsc_set(kind: str):
    # Beside the curves above: a slalom and a spin on the spot (the moments opposed; the casters swivel, so the
    # rear and caster resistances act on different arms) give m, J_G, mu_r, mu_c back within 2 % (measured: within
    # 0.1 %). The slalom separates all four; the spin barely tells mu_c from m and mu_r, and the report names both
    # pairs (measured rho -0.98 and -0.97).
    from wcfmi.identify import report

    fit = fit_output_error(_two_wheel(TRUTH, kind, 3), START, starts=1)
    truth = np.array([getattr(TRUTH, n) for n in fit.names])
    found = [w.split(" correlate at ")[0] for w in report.warnings(fit)]
    assert fit.unidentifiable == () and found == ([] if kind == "slalom" else ["m and mu_c", "mu_r and mu_c"])
    assert np.all(np.abs(fit.values / truth - 1) <= 0.02), dict(zip(fit.names, fit.values, strict=True))


def test_a_straight_two_wheel_trial_names_the_pair_it_cannot_separate():
    # Both wheels alike, casters trailing: J_G has no effect (no yaw), and mu_c's column is mu_r's: the report says
    # so, naming the pair, and m with the lumped resistance still comes back within 2 %.
    from wcfmi.identify import report

    fit = fit_output_error(_two_wheel(TRUTH, "straight", 5), START, starts=1)
    assert fit.partners == {"J_G": (), "mu_c": ("mu_r",)}
    found = report.warnings(fit)
    assert "J_G is not identifiable: J_G has no effect on the wheel speeds; held at 5" in found
    assert ("mu_c is not identifiable: the trial cannot separate mu_c and mu_r: only their combination moves the "
            "speeds; held at 0.02") in found
    assert fit.params.m == pytest.approx(TRUTH.m, rel=0.02)


SCRUB = pytest.mark.xfail(strict=True, reason="with the yaw scrub arm c_s = 0.02 m held at the truth, the slalom "
                          "fit ends at mu_r -2.1 %, J_G -1.9 %, m +0.5 % (measured; not yet understood)")


@pytest.mark.parametrize(("name", "value"), [("x_G", 0.05), ("I_w", 0.15), ("CdA", 0.8), ("b", 0.3),
                                             pytest.param("c_s", 0.02, marks=SCRUB)])
def test_each_held_parameter_varied_in_turn_the_fitted_ones_come_back(name: str, value: float):
    # A truth with one held parameter changed, held at that value by the fit (as --set does): the fitted four come
    # back within 2 % on the slalom (c_s: not yet, see SCRUB).
    truth = TRUTH.replace(**{name: value})
    fit = fit_output_error(_two_wheel(truth, "slalom", 2), START.replace(**{name: value}), starts=1)
    expected = np.array([getattr(truth, n) for n in fit.names])
    assert fit.unidentifiable == ()
    assert np.all(np.abs(fit.values / expected - 1) <= 0.02), dict(zip(fit.names, fit.values, strict=True))
