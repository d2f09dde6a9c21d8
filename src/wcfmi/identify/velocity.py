"""Velocity estimation (thesis 4.4.3, 4.6.2): each model fitted on one trial predicts the wheel speeds of others.

The error is reported per model, trial and wheel as RMS(e) [m/s] of the ground speed r ω, and in % of the
measured wheel's RMS speed and of its mean |ω| (models.md §2, identification), as the paper's table.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wcfmi.identify.output_error import Fit, fit_output_error
from wcfmi.identify.predict import predict_wheel_speeds, speed_error
from wcfmi.identify.trial import Trial
from wcfmi.models.wheelchair import DYNAMICS, ChairParams


@dataclass(frozen=True)
class PredictionError:
    """One cell of the table: a model's wheel-speed error on one wheel of one trial."""

    model: str
    trial: str
    wheel: str
    rms: float
    percent_rms: float
    percent_mean: float
    mean: float
    """The mean error [m/s], predicted minus measured: a bias the fit carries over (model error)."""


def prediction_errors(params: ChairParams, trial: Trial) -> list[PredictionError]:
    """The model ``params`` driven by the trial's moments against its measured wheel speeds, per wheel."""
    error = speed_error(params, trial)
    rows = []
    for e, side, measured in zip(error, trial.measured, trial.measured_speeds(), strict=True):
        speed = params.r * measured
        rms = float(np.sqrt(np.mean(e**2)))
        rows.append(PredictionError(params.dynamics, trial.name, side, rms,
                                    100.0 * rms / float(np.sqrt(np.mean(speed**2))),
                                    100.0 * rms / float(np.mean(np.abs(speed))), float(np.mean(e))))
    return rows


def held_out(fit_on: Trial, check_on: Sequence[Trial], start: ChairParams, *, models: Sequence[str] = DYNAMICS,
             starts: int = 3, seed: int = 0) -> tuple[dict[str, Fit], list[PredictionError]]:
    """Fit every model on ``fit_on`` (output error, from ``start`` with its model replaced), check on the others."""
    fits = {model: fit_output_error(fit_on, start.replace(dynamics=model, omega0=0.0), starts=starts, seed=seed)
            for model in models}
    rows = [row for model in models for trial in check_on for row in prediction_errors(fits[model].params, trial)]
    return fits, rows


def format_table(rows: Sequence[PredictionError]) -> str:
    """The rows as the paper's table: model, trial, wheel, RMS error in m/s, % of RMS speed, % of mean |speed|."""
    lines = [f"{'model':<5} {'trial':<36} {'wheel':<5} {'RMS [m/s]':>9} {'% RMS':>7} {'% mean':>7}"]
    lines += [f"{r.model:<5} {r.trial[-36:]:<36} {r.wheel:<5} {r.rms:9.4f} {r.percent_rms:7.2f} {r.percent_mean:7.2f}"
              for r in rows]
    return "\n".join(lines)


def plot(fits: dict[str, Fit], trial: Trial, path: str) -> None:
    """Measured vs predicted wheel speeds of every fitted model on ``trial``, one panel per measured wheel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(trial.measured), 1, sharex=True, figsize=(10, 3.2 * len(trial.measured)),
                             squeeze=False)
    predictions = {model: predict_wheel_speeds(fit.params, trial) for model, fit in fits.items()}
    for ax, side, measured in zip(axes[:, 0], trial.measured, trial.measured_speeds(), strict=True):
        ax.plot(trial.time, measured, "k", lw=1.2, label="measured")
        for model, (omega_l, omega_r) in predictions.items():
            ax.plot(trial.time, omega_l if side == "L" else omega_r, lw=0.9, label=model)
        ax.set_ylabel(f"ω_{side} [rad/s]")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"velocity estimation: {trial.name}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
