"""The calibration's uncertainty carried into a fit (issue 23 item 3): an SD-card file's moments come from its gains.

An SD-card recording holds raw channels; its moments are the calibration's gains times channel sums
(:func:`~wcfmi.recordings.smartwheel.forces_and_moments`, Mz = g5 Σ ch_odd). A gain known to a relative standard
uncertainty u (:data:`GAIN_UNCERTAINTY`, an assumption the user sets: ``wcfmi identify --gain-uncertainty``) moves
every moment the trial is fitted to, the same way on every sample: no residual shows it, and neither the
least-squares nor the bootstrap standard error includes it.

:func:`calibration_errors` propagates it to first order: for each gain, the trial is rebuilt with that gain times
(1 + u) and the chair fitted again from the fit; the change of each value is its share, and the shares of the
independent gains add in quadrature. A gain that moves none of the trial's moments (the forces' gains: the fit
uses Mz only) costs no refit. Where the moments only scale (Mz's gain, a straight WSL trial without drag),
m_eq and F scale with them: their calibration standard errors are u m_eq and u F.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import InputError
from wcfmi.identify.output_error import Fit, fit_output_error
from wcfmi.identify.report import OtherErrors, equivalent_mass, resistance
from wcfmi.identify.trial import Trial
from wcfmi.recordings.smartwheel import Calibration

Array = NDArray[np.float64]

GAIN_UNCERTAINTY = 0.01
"""Default relative standard uncertainty of each calibration gain [1]: an assumed 1 %, not a measured figure (no
calibration certificate ships with the test wheel); set it from the wheel's own calibration report."""


@dataclass(frozen=True)
class CalibrationErrors(OtherErrors):
    """Standard errors from the calibration's uncertainty: per fitted parameter (``names``), m_eq [kg], F [N].

    ``relative`` is the gains' relative standard uncertainty, ``gains`` the indices of those that moved the trial.
    """

    relative: float
    gains: tuple[int, ...]


def with_gain(calibration: Calibration, index: int, factor: float) -> Calibration:
    """``calibration`` with its gain ``index`` multiplied by ``factor``."""
    gains = list(calibration.gains)
    gains[index] *= factor
    return dataclasses.replace(calibration, gains=tuple(gains))


def calibration_errors(fit: Fit, trial_for: Callable[[Calibration], Trial], calibration: Calibration, *,
                       relative: float = GAIN_UNCERTAINTY) -> CalibrationErrors:
    """First-order propagation of each gain's relative uncertainty ``relative`` to ``fit`` (module docstring).

    ``trial_for(calibration)`` rebuilds the trial the fit was made on from the raw channels with that calibration.
    """
    if not (math.isfinite(relative) and 0.0 < relative < 1.0):
        raise InputError(f"calibration uncertainty = {relative!r}: a relative standard uncertainty in (0, 1)")
    free = tuple(n for n in fit.names if n not in fit.unidentifiable)
    nominal = trial_for(calibration)
    base = np.array([getattr(fit.params, n) for n in free] + [equivalent_mass(fit.params), resistance(fit.params)])
    shares, moved = [], []
    for index in range(len(calibration.gains)):
        trial = trial_for(with_gain(calibration, index, 1.0 + relative))
        if np.array_equal(trial.M_L, nominal.M_L) and np.array_equal(trial.M_R, nominal.M_R):
            continue
        refit = fit_output_error(trial, fit.params, free=free, starts=1, initial=fit.initial)
        p = refit.params
        shares.append(np.array([getattr(p, n) for n in free] + [equivalent_mass(p), resistance(p)]) - base)
        moved.append(index)
    total = np.sqrt(np.sum(np.square(shares), axis=0)) if shares else np.zeros(len(base))
    stderr = np.array([total[free.index(n)] if n in free else math.nan for n in fit.names])
    return CalibrationErrors(fit.names, stderr, float(total[-2]), float(total[-1]), relative, tuple(moved))


def format_calibration(fit: Fit, errors: CalibrationErrors) -> str:
    """The calibration standard errors of the identifiable parameters, m_eq and F, on one line."""
    names = [n for n in fit.names if n not in fit.unidentifiable] + ["m_eq", "F"]
    gains = ", ".join(f"g{i}" for i in errors.gains) or "none moves the trial"
    return (f"standard errors from the calibration (each gain ± {100 * errors.relative:g} %; {gains}): "
            + ", ".join(f"{n} ± {errors.error(n):.2g}" for n in names))
