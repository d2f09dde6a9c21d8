"""Uncertainties that cover the truth (issue 23 item 3): coverage, block bootstrap, held-out error, calibration.

The coverage test fits 50 seeded synthetic trials (WSL, the cheapest model, with the parameters it fits, m and
μ_r): 4 s of straight pushing recorded by one SmartWheel at 240 Hz (symmetric pushing assumed), fitted at 60 Hz as
``wcfmi identify`` does by default, the initial speed unknown as in a recording. It asks of the least-squares
standard errors what a reader does: the 95 % intervals hold the truth at least 90 % of the time, and
z = (fit − truth)/SE spreads like a unit normal, neither too wide nor too narrow.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from wcfmi import cli
from wcfmi.errors import InputError
from wcfmi.identify.bootstrap import bootstrap, resample
from wcfmi.identify.output_error import Fit, block_length, decay_lag, fit_output_error
from wcfmi.identify.predict import predict_wheel_speeds
from wcfmi.identify.report import derived, equivalent_mass, resistance
from wcfmi.identify.trial import Trial, smartwheel_like
from wcfmi.identify.velocity import prediction_errors
from wcfmi.models.wheelchair import ChairParams

RATE = 240.0
TRUTH = ChairParams(dynamics="WSL", m=80.0, mu_r=0.012, CdA=0.0, h_max=1 / RATE)
START = ChairParams(dynamics="WSL", CdA=0.0, h_max=1 / RATE)  # m 90, mu_r 0.010: the defaults
SEEDS = 50


def _trial(seed: int, seconds: float = 4.0, truth: ChairParams = TRUTH) -> Trial:
    """Straight pushes at 0.9 Hz recorded by one SmartWheel at 240 Hz (symmetric pushing), at 60 Hz, start unknown."""
    t = np.arange(0.0, seconds, 1 / RATE)
    push = np.clip(25.0 * np.sin(2 * np.pi * 0.9 * t), 0.0, None)
    zeros = np.zeros_like(t)
    omega_l, omega_r = predict_wheel_speeds(truth, Trial("moments", t, push, push, zeros, zeros))
    recorded = smartwheel_like(Trial(f"straight {seed}", t, push, push, omega_l, omega_r), seed=seed)
    one = dataclasses.replace(recorded, M_L=recorded.M_R, omega_L=recorded.omega_R, measured=("R",), start=None)
    return one.decimate(4)


@cache
def _fits() -> tuple[tuple[Trial, Fit], ...]:
    return tuple((trial, fit_output_error(trial, START, starts=1)) for trial in map(_trial, range(SEEDS)))


@pytest.mark.coverage
def test_95_percent_intervals_cover_the_truth_over_50_seeded_trials():
    # Measured: 95 % intervals hold the truth 96 % (m) and 98 % (mu_r) of the time, z spread 0.96 and 0.87, 68 %
    # intervals 66 % and 78 %. With the white-noise formula inflated by the residuals' positive correlation time
    # (the velocity filter's negative lobe not counted) the spread was 0.83 and 0.66 and the 68 % intervals held
    # it 74 % and 88 %: too wide.
    fits = [fit for _, fit in _fits()]
    truth = np.array([TRUTH.m, TRUTH.mu_r])
    assert all(fit.names == ("m", "mu_r") and fit.unidentifiable == () for fit in fits)
    z = np.array([(fit.values - truth) / fit.stderr for fit in fits])
    cover95 = np.mean(np.abs(z) <= 1.96, axis=0)
    cover68 = np.mean(np.abs(z) <= 1.0, axis=0)
    spread = z.std(axis=0, ddof=1)
    assert np.all(cover95 >= 0.9), cover95
    assert np.all((spread > 0.75) & (spread < 1.3)), spread
    assert np.all((cover68 > 0.55) & (cover68 < 0.85)), cover68
    # m_eq and F, the pair a reader compares, by the delta method: their intervals cover too
    pairs = [derived(fit) for fit in fits]
    for name, value in (("m_eq", equivalent_mass(TRUTH)), ("F", resistance(TRUTH))):
        z_pair = np.array([(pair[name][0] - value) / pair[name][1] for pair in pairs])
        assert np.mean(np.abs(z_pair) <= 1.96) >= 0.9, (name, z_pair)


def test_block_length_from_the_residuals_autocorrelation():
    # White noise decorrelates at lag 1; a moving average over 9 samples falls below 1/e at lag 6 (its
    # autocorrelation is the triangle 1 - k/9). The block is 4 decay lags, at most a tenth of the trial.
    rng = np.random.default_rng(0)
    white = rng.standard_normal((2, 4000))
    assert decay_lag(white) == 1 and block_length(white) == 4
    smooth = np.convolve(white[0], np.ones(9) / 9, mode="valid")
    assert decay_lag(smooth) == math.ceil(9 * (1 - math.exp(-1)))
    assert block_length(smooth) == 4 * decay_lag(smooth)
    assert block_length(smooth[:100]) == 10
    index = resample(103, 10, np.random.default_rng(1))
    assert len(index) == 103 and index.min() >= 0 and index.max() < 103
    assert np.all(np.diff(index.reshape(-1)[:100].reshape(10, 10), axis=1) == 1)  # blocks of consecutive samples


def test_bootstrap_standard_errors_match_the_spread_over_seeds():
    # The block bootstrap of one trial's residuals gives standard errors of the size of the true spread of the fits
    # over the 50 seeds (measured on the first 6 trials: 0.63 to 0.85 of it for m, 0.82 to 1.11 for mu_r, with 20
    # refits; the sandwich's 0.73 to 1.17 and 0.90 to 1.27). Seeded: the same seed gives the same refits.
    trials = _fits()
    spread = np.array([fit.values for _, fit in trials]).std(axis=0, ddof=1)
    trial, fit = trials[0]
    boot = bootstrap(fit, trial, replicates=20, seed=3)
    assert boot.replicates == 20 and boot.block >= 4
    assert np.all((boot.stderr > 0.5 * spread) & (boot.stderr < 2.0 * spread)), (boot.stderr, spread)
    assert 0.5 < boot.error("m_eq") / derived(fit)["m_eq"][1] < 2.0
    again = bootstrap(fit, trial, replicates=3, seed=3)
    assert np.array_equal(again.values, boot.values[:3])
    with pytest.raises(InputError, match="at least 2 refits"):
        bootstrap(fit, trial, replicates=1)


def test_model_error_shows_in_the_held_out_prediction_not_in_the_standard_errors():
    # A truth with air drag (C_dA 0.4 m2, up to 4 m/s) fitted on its first 4 s with C_dA held at 0: the residuals
    # absorb the missing drag, both standard errors of m_eq grow with them (measured: 0.041 to 0.30 kg; bootstrap
    # 0.039 to 0.12-0.25 kg) and m_eq's interval still holds the truth, but the last 4 s are over-predicted
    # (measured: RMS 0.048 m/s, mean +0.038 m/s; with the right model 0.0014 m/s, as on its fit part). The held-out
    # error is what tells a model error from noise.
    drag = TRUTH.replace(CdA=0.4)
    trial = _trial(7, seconds=8.0, truth=drag)
    fit_on, check_on = trial.window(-math.inf, 4.0, "fit part"), trial.window(4.0, math.inf, "check part")
    held_out, fitted, stderr, boot = {}, {}, {}, {}
    for label, start in (("right", START.replace(CdA=0.4)), ("wrong", START)):
        fit = fit_output_error(fit_on, start, starts=1)
        [fitted[label]] = prediction_errors(fit.params, fit_on)
        [held_out[label]] = prediction_errors(fit.params, check_on)
        boot[label] = bootstrap(fit, fit_on, replicates=5, seed=1).error("m_eq")
        value, stderr[label] = derived(fit)["m_eq"]
        assert abs(value - equivalent_mass(drag)) < 2.0 * stderr[label]
    assert stderr["wrong"] > 4.0 * stderr["right"] and boot["wrong"] > 2.0 * boot["right"]
    assert held_out["right"].rms < 2.0 * fitted["right"].rms
    assert held_out["wrong"].rms > 5.0 * fitted["wrong"].rms and held_out["wrong"].mean > 0.02
    assert held_out["wrong"].rms > 10.0 * held_out["right"].rms


def test_wcfmi_identify_bootstrap_prints_both_standard_errors_and_the_held_out_error(capsys):
    data = Path(__file__).parent / "data" / "smartwheel"
    args = ["identify", str(data / "pushrimkinetics_offsets_propulsion.csv"), "--baseline",
            str(data / "pushrimkinetics_offsets_baseline.csv"), "--model", "WSL", "--starts", "1", "--decimate", "8"]
    assert cli.main([*args, "--bootstrap", "3", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    [line] = [text for text in out.splitlines() if "block bootstrap" in text]
    assert "(3 refits, blocks of " in line and "seed 2" in line
    for name in ("m", "mu_r", "m_eq", "F"):
        assert f" {name} ± " in line
    [held] = [text for text in out.splitlines() if "held-out" in text]
    assert "R RMS error " in held and "mean error " in held and "(fit part " in held
    assert cli.main([*args, "--bootstrap", "1"]) == cli.USAGE_ERROR
    assert "--bootstrap = 1: give at least 2 refits" in capsys.readouterr().err


def test_the_calibration_uncertainty_of_an_sd_file_is_carried_into_the_fit(capsys):
    # An SD-card file's moments are Mz = g5 x channel sums: each gain raised by 2 %, only g5 moves the trial, and the
    # fitted m_eq and F scale with the moments (W1: the chair sees M/(r m_eq) and F/m_eq): their calibration
    # standard errors are 2 % of themselves (F within 15 %: the held air drag does not scale).
    data = Path(__file__).parent / "data" / "smartwheel"
    args = ["identify", str(data / "pushrimkinetics_propulsion.txt"), "--calibration", "smartwheel-123", "--model",
            "WSL", "--starts", "1", "--decimate", "8"]
    assert cli.main([*args, "--gain-uncertainty", "0.02"]) == 0
    out = capsys.readouterr().out
    [line] = [text for text in out.splitlines() if "from the calibration" in text]
    assert "(each gain ± 2 %; g5)" in line
    errors = {part.split(" ± ")[0].strip(): float(part.split(" ± ")[1]) for part in line.split("): ")[1].split(", ")}
    pair = out.split("m_eq = ")[1]
    m_eq, force = float(pair.split()[0]), float(pair.split("F = ")[1].split()[0])
    assert errors["m_eq"] == pytest.approx(0.02 * m_eq, rel=0.1)
    assert errors["F"] == pytest.approx(0.02 * force, rel=0.15)
    assert cli.main([*args, "--gain-uncertainty", "0"]) == cli.USAGE_ERROR
    assert "--gain-uncertainty = 0.0: a relative standard uncertainty in (0, 1)" in capsys.readouterr().err
