"""A recording's propulsion analysis (wcfmi.analysis, ``wcfmi pushes``) and the biofeedback target built from it.

The target's law is checked through the ergometer: built from the shipped trial, loaded by ``--parameter-set``
into the Biofeedback FMU, it sets M_BF = ε(θ_p) · max(0, MEF_T(θ_p) − MEF) · s(ω) on the recorded pushes
(models.md §4), computed here from the FMU's own θ_p and MEF outputs and the new tables.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import needs
from wcfmi import analysis, cli
from wcfmi.errors import InputError
from wcfmi.master.parameters import read_parameter_set
from wcfmi.models.biofeedback import BiofeedbackParams, BiofeedbackTables
from wcfmi.models.propulsion import PushParams
from wcfmi.recordings import PushrimRecording, read_smartwheel


def synthetic_trial(mef_of_theta, pushes: int = 6) -> PushrimRecording:
    """Pushes of 0.6 s at 3 rad/s, MEF(θ_p) given, F_tot 60 N during each push and 0 between (240 Hz)."""
    rate, period = 240.0, 1.5
    t = np.arange(0.0, pushes * period + 0.5, 1.0 / rate)
    omega = 3.0
    angle = omega * t
    phase = (t - 0.3) % period
    on = (t >= 0.3) & (t < 0.3 + pushes * period) & (phase < 0.6)
    theta_p = omega * phase
    F_tot = np.where(on, 60.0, 0.0)
    Mz = np.where(on, mef_of_theta(theta_p) / 100.0 * F_tot * 0.27, 0.0)
    forces = np.column_stack([F_tot, np.zeros_like(t), np.zeros_like(t)])
    moments = np.column_stack([np.zeros_like(t), np.zeros_like(t), Mz])
    return PushrimRecording("synthetic", t, angle, np.full((len(t), 6), 2048), forces, moments)


def test_the_target_is_the_users_own_pattern_raised_by_the_gain():
    pattern = lambda theta: 40.0 + 20.0 * theta  # noqa: E731  # MEF rising 20 % per rad over the push
    result = analysis.analyse(synthetic_trial(pattern))
    assert len(result.pushes) == 6 and len(result.pushes.brakes) == 0
    tables = analysis.mef_target(result, 10.0)
    span = float(np.median(result.pushes["push_angle"]))
    np.testing.assert_allclose(tables.theta_T, np.linspace(0.0, span, 5), rtol=0, atol=1e-12)
    np.testing.assert_allclose(tables.MEF_T, 1.10 * pattern(np.array(tables.theta_T)), rtol=1e-9)
    assert tables.eps == BiofeedbackTables().eps  # the intensity is left as it was
    # against its own target without the raise, every push is on it; against the raised one, 10 % short
    gaps = analysis.against_target(result, analysis.mef_target(result, 0.0))
    np.testing.assert_allclose(gaps[:, 0], 0.0, atol=1e-9)
    raised = analysis.against_target(result, tables)
    assert np.all(raised[:, 0] < 0) and np.all(raised[:, 1] <= 100.0 / 144 + 1e-9)  # only θ_p = 0 reaches it


def test_the_target_is_capped_at_100_percent_and_needs_pushes():
    result = analysis.analyse(synthetic_trial(lambda theta: 95.0 + 0.0 * theta))
    assert max(analysis.mef_target(result, 10.0).MEF_T) == 100.0
    with pytest.raises(InputError, match=r"gain = -5\.0 %"):
        analysis.mef_target(result, -5.0)
    quiet = analysis.analyse(synthetic_trial(lambda theta: 50.0 + 0.0 * theta, pushes=0))
    with pytest.raises(InputError, match="no complete push"):
        analysis.mef_target(quiet, 10.0)


def test_an_sd_card_file_needs_its_calibration(tmp_path: Path):
    sd = Path(__file__).parent / "data" / "smartwheel" / "pushrimkinetics_propulsion.txt"
    with pytest.raises(InputError, match="raw channels only: give the calibration of its wheel"):
        read_smartwheel(sd)
    assert cli.main(["pushes", str(sd)]) == cli.USAGE_ERROR
    assert cli.main(["pushes", str(sd), "--calibration", "smartwheel-123", "--output", str(tmp_path / "c.csv")]) == 0
    assert (tmp_path / "c.csv").read_text().count("\nbrake,") == 2


def test_the_verb_writes_every_contact_the_plot_and_a_target(propulsion: PushrimRecording, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]):
    out, plot, target = tmp_path / "contacts.csv", tmp_path / "pushes.png", tmp_path / "target.ssv"
    assert cli.main(["pushes", propulsion.source, "--output", str(out), "--plot", str(plot),
                     "--write-target", str(target), "--gain", "10"]) == 0
    text = capsys.readouterr().out
    assert "12 pushes, 2 braking contacts" in text and "brake 26.82-27.77 s: mean Mz -7.45 N.m" in text
    lines = out.read_text().splitlines()
    assert lines[0].startswith("kind,t_on [s],t_off [s]") and len(lines) == 1 + 14
    kinds = [line.split(",")[0] for line in lines[1:]]
    assert kinds.count("brake") == 2 and kinds[-2:] == ["brake", "brake"]  # in time order: they end the trial
    assert plot.stat().st_size > 10_000
    nodes = {p.name: float(p.value) for p in read_parameter_set(target).parameters}
    expected = analysis.mef_target(analysis.analyse(propulsion), 10.0)
    assert BiofeedbackTables.from_nodes(nodes) == expected
    assert cli.main(["pushes", propulsion.source, "--target", str(target), "--output", str(out)]) == 0
    assert "against the target" in capsys.readouterr().out
    assert out.read_text().splitlines()[0].endswith("MEF_gap_mean [%],on_target [%]")


def test_bad_detection_settings_are_one_line(propulsion: PushrimRecording, capsys: pytest.CaptureFixture[str]):
    assert cli.main(["pushes", propulsion.source, "--F-off", "20"]) == cli.USAGE_ERROR
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "F_off = 20.0 N: must be <= F_on = 10.0 N" in err[0]
    assert cli.main(["pushes", propulsion.source, "--calibration", "nope"]) == cli.USAGE_ERROR
    assert "unknown wheel (known: smartwheel-123)" in capsys.readouterr().err


def test_a_target_from_the_shipped_trial_sets_the_ergometers_biofeedback_by_its_law(
        ssp_dir: Path, propulsion: PushrimRecording, tmp_path: Path):
    needs("lxml", "fmpy", "pythonfmu")
    from wcfmi.simulation import simulate

    tables = analysis.mef_target(analysis.analyse(propulsion, PushParams()), 10.0)
    ssv = analysis.write_target_ssv(tmp_path / "target.ssv", tables)
    recorded = ssp_dir / "resources" / "recorded_user.ssv"
    # 3 s from 9.6 s into the trial: its first two pushes (9.75-10.81 s and 11.47-12.09 s)
    run = dict(stop_time=3.0, parameters={"user.t_offset": -9.6})
    default = simulate(ssp_dir, parameter_sets=[("user", recorded)], **run).result
    targeted = simulate(ssp_dir, parameter_sets=[("user", recorded), ("biofeedback", ssv)], **run).result
    theta_p, mef = targeted["biofeedback.theta_p_L"], targeted["biofeedback.MEF_L"]
    omega = targeted["plant.omega_L"]
    # s(ω) = tanh(ω / 0.01 rad/s) is 1 to the bit past 0.2 rad/s, on the step's ω and the one before
    rolling = np.r_[False, (omega[1:] > 0.2) & (omega[:-1] > 0.2)]
    F_tot = np.linalg.norm([targeted[f"user.F{axis}_L"] for axis in "xyz"], axis=0)
    pushing = rolling & (targeted["user.contact_L"] > 0.5) & (F_tot > BiofeedbackParams().F_min)
    assert pushing.sum() > 1000
    law = (np.interp(theta_p, tables.theta_eps, tables.eps)
           * np.maximum(0.0, np.interp(theta_p, tables.theta_T, tables.MEF_T) - mef))
    m_bf = targeted["biofeedback.M_BF_L"]
    np.testing.assert_allclose(m_bf[pushing], law[pushing], rtol=1e-12, atol=1e-12)
    assert np.all(m_bf[rolling & (targeted["user.contact_L"] < 0.5)] == 0.0)
    assert m_bf.max() > 0.5  # the target is above the recorded pattern somewhere: it resists
    assert np.abs(m_bf - default["biofeedback.M_BF_L"]).max() > 0.5  # and it is not the default's moment
