"""Sensitivity and stability map (issue 13 item 3), in this process (the engine's Dask paths: test_studies_sweep).

Acceptance (issue 13, What to build 3): "S_p = (Δe/e)/(Δp/p) for ±10 % of every parameter, on the
velocity-prediction error and on the ergometer's rendered feel (tracking error, stability margin); and a
stability map: the haptic loop's stability over a grid of simulated mass × yaw inertia (the K8/K9 boundary,
with the minimal values located), plotted."
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import PROPULSION_CSV, needs

needs("pandas")

import pandas as pd  # noqa: E402

from wcfmi.cli import main  # noqa: E402
from wcfmi.errors import InputError, ParameterError  # noqa: E402
from wcfmi.models import merit  # noqa: E402
from wcfmi.models.wheelchair import ChairParams, Wheelchair  # noqa: E402
from wcfmi.recordings import read_smartwheel_csv  # noqa: E402
from wcfmi.studies import feel, sensitivity, stability  # noqa: E402
from wcfmi.studies.prediction import Trial, trial_from_recording, velocity_prediction_error  # noqa: E402
from wcfmi.studies.sweep import sweep  # noqa: E402

B = ChairParams().b


# --- sensitivity ------------------------------------------------------------------------------------------------

def test_runs_are_the_base_and_plus_minus_ten_percent_of_each() -> None:
    base = {"chair.m": 90.0, "chair.mu_r": 0.01}
    runs = sensitivity.runs(base, ["chair.m", "chair.mu_r"], fixed={"stop_time": 1.0})
    assert [(r["parameter"], r["change"]) for r in runs] == [("", 0.0), ("chair.m", -0.1), ("chair.m", 0.1),
                                                             ("chair.mu_r", -0.1), ("chair.mu_r", 0.1)]
    assert [r["chair.m"] for r in runs] == pytest.approx([90.0, 81.0, 99.0, 90.0, 90.0])
    assert all(r["stop_time"] == 1.0 for r in runs)
    with pytest.raises(InputError, match=r"chair\.slope = 0"):
        sensitivity.runs({"chair.slope": 0.0}, ["chair.slope"])
    with pytest.raises(InputError, match=r"no base value for chair\.b"):
        sensitivity.runs(base, ["chair.b"])
    with pytest.raises(InputError, match="step"):
        sensitivity.runs(base, ["chair.m"], step=1.5)


def test_feel_sensitivity_of_the_stability_margin_has_its_closed_form() -> None:
    # margin = min(m/m_c, J_O/J_c), J_O = J_G + m x_G²; at the default chair the yaw side is the smaller
    # (13.1 against 15.8) and m_c, J_c do not depend on m, J_G, x_G, μ_r, so S follows from J_O alone:
    # S(J_G) = J_G/J_O, S(m) = m x_G²/J_O, S(x_G) = 2 m x_G²/J_O (central, exact for a quadratic), S(μ_r) = 0.
    # The virtual chair's handrim radius enters nothing on the ergometer (the hand holds the real rim).
    c = ChairParams()
    names = ["chair.m", "chair.J_G", "chair.x_G", "chair.mu_r", "chair.r_h"]
    base = {f"chair.{n}": float(getattr(c, n)) for n in ("m", "J_G", "x_G", "mu_r", "r_h")}
    table = sweep(feel.rendered_feel, sensitivity.runs(base, names, fixed={"stop_time": 0.5}))
    assert (table["error"] == "").all()
    result = sensitivity.sensitivities(table, ["tracking_error", "stability_margin"]).set_index(["parameter",
                                                                                                   "output"])
    J_O = c.J_G + c.m * c.x_G**2
    margin = result.xs("stability_margin", level="output")
    expected = {"chair.J_G": c.J_G / J_O, "chair.m": c.m * c.x_G**2 / J_O, "chair.x_G": 2 * c.m * c.x_G**2 / J_O,
                "chair.mu_r": 0.0, "chair.r_h": 0.0}
    for name, S in expected.items():
        assert margin.loc[name, "S"] == pytest.approx(S, rel=1e-9, abs=1e-12), name
    # J_O is linear in J_G and m: both one-sided estimates equal the central one
    assert margin.loc["chair.J_G", "S_minus"] == pytest.approx(margin.loc["chair.J_G", "S_plus"], rel=1e-9)
    # the margin itself against merit's boundary (bisected independently, at merit's defaults)
    assert margin.loc["chair.m", "e0"] == pytest.approx(J_O / merit.critical_yaw_inertia(), rel=1e-3)
    # the tracking error: defined, and moved by every parameter but by less than 5 × its change
    tracking = result.xs("tracking_error", level="output")
    assert tracking.loc["chair.r_h", ["S_minus", "S_plus"]].tolist() == [0.0, 0.0]
    assert 0.0 < tracking["e0"].iloc[0] < 0.05
    assert tracking["S"].abs().max() < 5.0 and np.isfinite(tracking[["S_minus", "S_plus"]].to_numpy()).all()


def test_a_bad_parameter_fails_its_run_only() -> None:
    table = sweep(feel.rendered_feel, [{"chair.m": -5.0, "stop_time": 0.5}, {"chair.m": 90.0, "stop_time": 0.5}])
    assert table["error"].iloc[0].startswith("ParameterError: ChairParams.m = -5.0 kg: must be > 0")
    assert table["error"].iloc[1] == "" and table["tracking_error"].iloc[1] > 0
    with pytest.raises(InputError, match="unknown component 'seat'"):
        feel.setup({"seat.m": 1.0})
    with pytest.raises(InputError, match=r"chair\.mass: ChairParams has no such field"):
        feel.setup({"chair.mass": 1.0})
    with pytest.raises(ParameterError):
        feel.setup({"hand.m_h": -1.0})


def pushes(t: np.ndarray, peak: float = 15.0, cadence: float = 1.0, duty: float = 0.35) -> np.ndarray:
    phase = (t * cadence) % 1.0
    return np.where(phase < duty, peak * np.sin(np.pi * phase / duty), 0.0)


def test_prediction_sensitivity_on_a_straight_synthetic_trial() -> None:
    # Both hands alike on a straight line: the yaw parameters do nothing (S = 0 to rounding); the error is 0 at the
    # truth, and the mass's sensitivity says which way the truth lies (m = 80 kg, base 90 kg).
    t = np.arange(0.0, 6.0, 1.0 / 240.0)
    M = pushes(t)
    truth = Wheelchair(ChairParams(m=80.0)).simulate(t, M_L=M, M_R=M)
    trial = Trial("synthetic", t, M, M, np.asarray(truth["omega_L"]), np.asarray(truth["omega_R"]))
    error = functools.partial(velocity_prediction_error, trial=trial)
    assert error({"chair.m": 80.0}) == {"rms_error": 0.0, "rms_error_pct": 0.0}
    names = ["chair.m", "chair.mu_r", "chair.J_G", "chair.y_s"]
    c = ChairParams()
    base = {n: float(getattr(c, n.removeprefix("chair."))) for n in names}
    result = sensitivity.sensitivities(sweep(error, sensitivity.runs(base, names)), ["rms_error"]).set_index(
        "parameter")
    assert abs(result.loc["chair.J_G", "S"]) < 1e-9 and abs(result.loc["chair.y_s", "S"]) < 1e-9
    m = result.loc["chair.m"]
    assert m["e_minus"] < m["e0"] < m["e_plus"] and m["S_minus"] > 0 and m["S"] > 0
    assert np.isfinite(result.loc["chair.mu_r", ["S_minus", "S_plus"]].to_numpy(dtype=float)).all()
    with pytest.raises(InputError, match=r"chair\.\* parameters only"):
        error({"hand.m_h": 1.0})


def test_prediction_on_the_real_trial_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sens.csv"
    assert main(["study", "sensitivity", "--error", "prediction", "--recording", str(PROPULSION_CSV),
                 "--stop-time", "12", "--param", "chair.m", "--in-process",
                 "--output", str(out)]) == 0
    printed = capsys.readouterr()
    assert "3 runs" in printed.out and "3/3 runs" in printed.err
    table = pd.read_csv(out)
    assert table[["parameter", "output"]].values.tolist() == [["chair.m", "rms_error"], ["chair.m", "rms_error_pct"]]
    assert np.isfinite(table["S"]).all()
    trial = trial_from_recording(read_smartwheel_csv(PROPULSION_CSV), stop_time=12.0)
    direct = velocity_prediction_error({}, trial=trial)
    assert table["e0"].iloc[0] == pytest.approx(direct["rms_error"], rel=1e-12)


# --- stability map ----------------------------------------------------------------------------------------------

def test_stability_map_locates_the_minimal_inertias() -> None:
    # 21 × 21 log grid, m 1-100 kg, J 0.05-10 kg·m²: the located minima are the first stable grid values above
    # merit's bisected boundary; at that corner the two terms of K8's (1/m + b²/J)⁻¹, m and J/b², are equal
    # within a grid step (the modes decouple at the same per-wheel virtual inertia: J_c = b² m_c); the
    # paper's minimum (18 kg, 1 kg·m², models.md §3) lies inside the stable set.
    ms, Js = np.geomspace(1.0, 100.0, 21), np.geomspace(0.05, 10.0, 21)
    table = sweep(stability.stability_point, stability.grid(ms, Js))
    m_min, J_min = stability.minimal_inertias(table)
    m_c, J_c = merit.critical_mass(), merit.critical_yaw_inertia()
    step_m, step_J = ms[1] / ms[0], Js[1] / Js[0]
    assert m_c <= m_min < m_c * step_m and J_c <= J_min < J_c * step_J
    assert J_min / B**2 == pytest.approx(m_min, rel=max(step_m, step_J) - 1.0)
    assert m_min < stability.PAPER_LIMITS[0] and J_min < stability.PAPER_LIMITS[1]
    stable = table.assign(stable=table["radius"] < 1.0)
    assert np.array_equal(stable["stable"].to_numpy(), [(m >= m_min) and (J_min <= J) for m in ms for J in Js])
    assert merit.spectral_radius(*stability.PAPER_LIMITS) < 1.0


def test_stability_map_cli_draws_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    needs("matplotlib")
    png = tmp_path / "map.png"
    assert main(["study", "stability-map", "--masses", "1:100:6", "--yaw-inertias", "0.05:10:6", "--in-process",
                 "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "stable for m ≥" in capsys.readouterr().out
    assert main(["study", "stability-map", "--masses", "1:100", "--in-process"]) == 2
    assert "--masses = '1:100': expected LO:HI:N" in capsys.readouterr().err
    assert main(["study", "sensitivity", "--set", "chair.m", "--in-process"]) == 2
    assert "--set 'chair.m': expected component.field=number" in capsys.readouterr().err
    assert main(["study", "stability-map", "--yaw-inertias", "1:inf:5", "--in-process"]) == 2
    assert "--yaw-inertias = '1:inf:5' kg.m2: needs 0 < LO < HI < inf" in capsys.readouterr().err
    unstable = sweep(stability.stability_point, stability.grid([1.0, 2.0], [0.05, 0.1]))
    with pytest.raises(InputError, match="unstable at the largest"):
        stability.minimal_inertias(unstable)
    assert math.isfinite(unstable["radius"].max())


# --- identification over many trials and starts -----------------------------------------------------------------

def test_identification_sweep_fits_each_start_as_the_direct_fit_and_reports_a_missing_trial(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from wcfmi.identify.output_error import fit_output_error
    from wcfmi.studies import identification

    missing = tmp_path / "missing.csv"
    table = sweep(identification.fit_run, identification.runs([PROPULSION_CSV, missing], ["WSL"], 2, decimate=8),
                  seed=3)
    assert table["error"].tolist()[:2] == ["", ""] and all("missing.csv: no such recording" in e
                                                           for e in table["error"].tolist()[2:])
    # Start 0 is the default chair: the same numbers as the identification's own fit from it.
    direct = fit_output_error(identification.trial_of(str(PROPULSION_CSV), 8), ChairParams(dynamics="WSL"), starts=1)
    first = table.iloc[0]
    assert [first["m"], first["mu_r"], first["cost"]] == [*direct.values.tolist(), direct.cost]
    best = identification.best_fits(table)
    assert len(best) == 1 and best["cost"].iloc[0] == table["cost"].iloc[:2].min()
    assert 60.0 < best["m"].iloc[0] < 160.0 and best["m_stderr"].iloc[0] < 10.0  # a person and a chair
    # The verb: the best of each recording printed; a recording that cannot be read fails the run (exit 1).
    assert main(["study", "identify", str(PROPULSION_CSV), "--starts", "2", "--decimate", "8", "--seed", "3",
                 "--in-process", "--output", str(tmp_path / "best.csv")]) == 0
    out = capsys.readouterr().out
    assert f"m = {best['m'].iloc[0]:.4g} ±" in out and "symmetric pushing assumed" in out
    assert pd.read_csv(tmp_path / "best.csv")["m"].iloc[0] == pytest.approx(best["m"].iloc[0], rel=1e-12)
    bad = tmp_path / "bad.csv"  # there, but no recording: its runs fail (a missing file is a mistake: exit 2)
    bad.write_text("not a recording\n")
    assert main(["study", "identify", str(bad), "--starts", "1", "--in-process"]) == 1
    assert "bad.csv" in capsys.readouterr().err
    assert main(["study", "identify", str(missing), "--starts", "1", "--in-process"]) == 2
    assert capsys.readouterr().err == f"wcfmi: error: {missing}: no such recording\n"


def test_study_identify_and_the_prediction_sensitivity_take_a_baseline_and_a_fitted_chair(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from conftest import SMARTWHEEL
    from wcfmi.identify.output_error import fit_output_error
    from wcfmi.identify.paramset import write_chair_ssv
    from wcfmi.studies import identification

    trial = SMARTWHEEL / "pushrimkinetics_offsets_propulsion.csv"
    baseline = SMARTWHEEL / "pushrimkinetics_offsets_baseline.csv"
    best = tmp_path / "best.csv"
    assert main(["study", "identify", str(trial), "--baseline", str(baseline), "--starts", "1", "--decimate", "16",
                 "--in-process", "--output", str(best)]) == 0
    fitted = pd.read_csv(best).iloc[0]
    cleaned = identification.trial_of(str(trial.resolve()), 16, str(baseline.resolve()))
    direct = fit_output_error(cleaned, ChairParams(dynamics="WSL"), starts=1)
    assert [fitted["m"], fitted["mu_r"]] == pytest.approx(direct.values.tolist(), rel=1e-12)
    raw = identification.trial_of(str(trial.resolve()), 16)
    assert np.abs(raw.M_L - cleaned.M_L).max() > 0.1  # the baseline's offsets (N.m) were removed before the fit
    # the prediction's sensitivities at that fitted chair, not at the default one
    chair = ChairParams(dynamics="WSL", m=float(fitted["m"]), mu_r=float(fitted["mu_r"]))
    ssv = write_chair_ssv(tmp_path / "fitted.ssv", chair)
    out = tmp_path / "sens.csv"
    common = ["study", "sensitivity", "--error", "prediction", "--recording", str(trial), "--baseline", str(baseline),
              "--stop-time", "12", "--param", "chair.m", "--in-process"]
    assert main([*common, "--chair", str(ssv), "--output", str(out)]) == 0
    at_fit = pd.read_csv(out)["e0"].iloc[0]
    assert main([*common, "--output", str(out)]) == 0
    at_default = pd.read_csv(out)["e0"].iloc[0]
    recording = read_smartwheel_csv(trial).remove_offsets(baseline=read_smartwheel_csv(baseline))
    expected = velocity_prediction_error({f"chair.{n}": getattr(chair, n) for n in ("dynamics", "m", "mu_r")},
                                         trial=trial_from_recording(recording, stop_time=12.0))
    assert at_fit == pytest.approx(expected["rms_error"], rel=1e-12) and at_fit < 0.5 * at_default
