"""Moving-block bootstrap of an output-error fit: standard errors from the residuals' own structure (issue 23 item 3).

The least-squares standard errors (:func:`~wcfmi.identify.output_error.fit_output_error`) scale the white-noise
formula by the residuals' correlation time; the bootstrap makes no such model of the residuals. Each replicate
resamples the fit's residuals e (predicted minus measured ground speed, both wheels at once) in blocks of
``block`` consecutive samples drawn with replacement (Künsch 1989), so what correlates within a block (the velocity
filter's smoothing of the encoder ticks, the moment noise integrated by the chair, a slow model error) stays
correlated; the measured speeds become the fitted prediction minus the resampled residuals, and the chair is fitted
again, warm-started from the fit. The spread of the refitted values over the replicates is the bootstrap standard
error, reported beside the least-squares one; m_eq and F come from each replicate's chair.

Block length rule (:func:`~wcfmi.identify.output_error.block_length`): 4 times the lag at which the residuals'
autocorrelation first falls below 1/e, at least one sample, at most a tenth of the trial: the window over which the
least-squares standard errors count the residuals' correlation too (a moving-block bootstrap estimates what a
Bartlett-weighted sandwich of that bandwidth does), so that the two differ where the residuals are not what the
sandwich assumes (stationary; a model error that changes along the trial).

Neither standard error sees a bias the model carries on every sample: the held-out prediction error
(:func:`~wcfmi.identify.velocity.prediction_errors` on a part the fit has not seen) is what shows model error, and
``wcfmi identify`` prints it beside both.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import InputError
from wcfmi.identify.output_error import Fit, block_length, fit_output_error
from wcfmi.identify.predict import speed_error
from wcfmi.identify.report import OtherErrors, equivalent_mass, resistance
from wcfmi.identify.trial import Trial

Array = NDArray[np.float64]

REFIT_EVALUATIONS = 20
"""Function evaluations of each replicate's refit (warm-started at the fit: a few Gauss-Newton steps)."""


@dataclass(frozen=True)
class BootstrapFit(OtherErrors):
    """The bootstrap standard errors of a fit's identifiable parameters (NaN for the others), of m_eq and of F.

    ``values`` holds each replicate's refitted parameters (one row each; columns: the identifiable ``names``, in
    order); ``block`` the block length [samples]; ``seed`` the generator's seed.
    """

    values: Array
    block: int
    seed: int

    @property
    def replicates(self) -> int:
        """How many refits the standard errors come from."""
        return len(self.values)


def resample(n: int, block: int, rng: np.random.Generator) -> NDArray[np.intp]:
    """Sample indices, ``n`` of them: blocks of ``block`` consecutive indices from uniform starts (moving blocks)."""
    count = -(-n // block)
    starts = rng.integers(0, n - block + 1, size=count)
    return (starts[:, None] + np.arange(block)[None, :]).ravel()[:n]


def bootstrap(fit: Fit, trial: Trial, *, replicates: int = 50, seed: int = 0, block: int | None = None) -> BootstrapFit:
    """The moving-block bootstrap of ``fit`` (fitted on ``trial``): ``replicates`` refits, seeded.

    The unidentifiable parameters stay held; each refit starts from the fit (and its fitted initial speeds).
    """
    if replicates < 2:
        raise InputError(f"bootstrap: replicates = {replicates!r}: needs at least 2 refits for a spread")
    free = tuple(n for n in fit.names if n not in fit.unidentifiable)
    if not free:
        raise InputError(f"bootstrap: no identifiable parameter in the fit of {', '.join(fit.names)}")
    fitted = trial if fit.initial is None else dataclasses.replace(trial, start=fit.initial)
    error = speed_error(fit.params, fitted)  # r (predicted - measured) [m/s], one row per measured wheel
    error = error - error.mean(axis=1, keepdims=True)
    predicted = trial.measured_speeds() + error / fit.params.r
    n = len(trial)
    if block is None:
        block = block_length(error)
    if not 1 <= block <= n:
        raise InputError(f"bootstrap: block = {block!r} samples: must be within 1 to the trial's {n} samples")
    rng = np.random.default_rng(seed)
    values, derived = [], []
    for _ in range(replicates):
        measured = predicted - error[:, resample(n, block, rng)] / fit.params.r
        speeds = {f"omega_{side}": row for side, row in zip(trial.measured, measured, strict=True)}
        if trial.measured == ("R",):  # one wheel, symmetric pushing: both sides carry its speed
            speeds["omega_L"] = speeds["omega_R"]
        replicate = fit_output_error(dataclasses.replace(trial, **speeds), fit.params, free=free, starts=1,
                                     initial=fit.initial, max_nfev=REFIT_EVALUATIONS)
        values.append([getattr(replicate.params, name) for name in free])
        derived.append((equivalent_mass(replicate.params), resistance(replicate.params)))
    table = np.array(values, dtype=float)
    spread = table.std(axis=0, ddof=1)
    stderr = np.array([spread[free.index(name)] if name in free else math.nan for name in fit.names])
    m_eq, force = np.array(derived).std(axis=0, ddof=1).tolist()
    return BootstrapFit(fit.names, stderr, float(m_eq), float(force), table, block, seed)


def format_bootstrap(fit: Fit, boot: BootstrapFit, derived: dict[str, tuple[float, float]]) -> str:
    """Both standard errors of each identifiable parameter, m_eq and F: ``m ± 1.7 (least squares) ± 2.1 (bootstrap)``.

    ``derived`` is :func:`~wcfmi.identify.report.derived` of ``fit`` (the least-squares m_eq and F).
    """
    pairs = [(name, float(se), boot.error(name)) for name, se in zip(fit.names, fit.stderr.tolist(), strict=True)
             if name not in fit.unidentifiable]
    pairs += [(name, derived[name][1], boot.error(name)) for name in ("m_eq", "F")]
    terms = ", ".join(f"{name} ± {ls:.2g} / ± {bs:.2g}" for name, ls, bs in pairs)
    return (f"standard errors, least squares / block bootstrap ({boot.replicates} refits, blocks of {boot.block} "
            f"samples, seed {boot.seed}): {terms}")
