"""Output error: the chair's parameters that make its simulated wheel speeds match the measured ones (thesis 4.4).

The model is simulated from the measured hand moments (:func:`~wcfmi.identify.predict.predict_wheel_speeds`) and the
wheel-speed error minimised by ``scipy.optimize.least_squares`` within bounds, from several starts. Standard errors
and correlations come from the Jacobian at the optimum and the residuals' correlation over a window (a Newey-West
sandwich: the filtered, simulated speeds are not white; :func:`block_length`). A parameter whose Jacobian column is
(nearly) zero or a combination of the others is *not identifiable from the trial*: it is flagged, logged as a
warning, kept at its start value and given an infinite standard error (yaw inertia from a straight line).

A recorded trial's initial wheel speeds are not known (:attr:`Trial.start` None): the velocity filter's estimate
at a record's first samples reads a few cm/s where a push starts from rest, enough to bias μ_c by 2 %. They are
then fitted with the chair (one speed for a one-wheel trial, two for a two-wheel one), their uncertainty carried
into the chair parameters' standard errors, and reported as :attr:`Fit.initial`.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import OptimizeResult, least_squares

from wcfmi.errors import InputError
from wcfmi.identify.predict import speed_error
from wcfmi.identify.trial import Trial
from wcfmi.models.wheelchair import ChairParams

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

FREE: dict[str, tuple[str, ...]] = {"WSL": ("m", "mu_r"), "IRE": ("m", "mu_r"), "WSC": ("m", "J_G", "mu_r", "mu_c")}
"""Parameters fitted by default per model. WSL and IRE see the rear and caster resistance as one sum: μ_c is held
(at its start value) and μ_r takes what the sum leaves."""

BOUNDS: dict[str, tuple[float, float]] = {"m": (20.0, 300.0), "J_G": (0.3, 40.0), "mu_r": (0.0, 0.1),
                                          "mu_c": (0.0, 0.2), "x_G": (0.0, 0.3), "CdA": (0.0, 2.0), "c_s": (0.0, 0.3)}
"""Search bounds [the parameter's unit]: wide around every real chair and user."""

_SPEED_BOUND = 50.0
"""Bound of a fitted initial wheel speed [rad/s] (15 m/s on a 0.3 m wheel)."""

_IDENTIFIABLE = 1e-6
"""A column whose share of the Jacobian's spectrum (singular value / largest, columns scaled) is below this."""


@dataclass(frozen=True)
class Fit:
    """An output-error fit: values, standard errors, correlations, and how well the speeds match."""

    params: ChairParams
    names: tuple[str, ...]
    values: Array
    stderr: Array
    correlation: Array
    rms: float
    rms_speed: float
    unidentifiable: tuple[str, ...]
    starts: int
    cost: float
    least_squares: OptimizeResult = field(repr=False, compare=False)
    initial: tuple[float, float] | None = None
    """The fitted initial wheel speeds (ω_L, ω_R) [rad/s] where the trial's were unknown, else None."""
    partners: dict[str, tuple[str, ...]] = field(default_factory=dict, compare=False)
    """For each unidentifiable parameter, those the trial cannot tell it from (none where its effect is nil)."""

    @property
    def relative_rms(self) -> float:
        """RMS(e)/RMS(measured ground speed) [1]."""
        return self.rms / self.rms_speed


def fit_output_error(trial: Trial, start: ChairParams, *, free: tuple[str, ...] | None = None, starts: int = 3,
                     seed: int = 0, initial: tuple[float, float] | None = None, max_nfev: int | None = None) -> Fit:
    """Fit ``free`` parameters of ``start`` (default :data:`FREE` of its model) to the trial's wheel speeds.

    The first start is ``start`` itself, the others are drawn uniformly within :data:`BOUNDS` (seeded); the
    lowest cost wins. Residuals are the speed errors r Δω [m/s] of the measured wheels at every sample.
    ``initial`` is where the search for unknown initial wheel speeds starts (default: the first measured sample's);
    ``max_nfev`` caps each search's evaluations (a bootstrap's warm-started refits).
    """
    if starts < 1:
        raise InputError(f"fit_output_error: starts = {starts!r}: must be >= 1")
    names = tuple(free if free is not None else FREE[start.dynamics])
    extra = 0 if trial.start is not None else len(trial.measured)  # the initial speeds, where unknown
    guess_start = initial if initial is not None and trial.start is None else trial.initial_speeds()
    low = np.array([BOUNDS[n][0] for n in names] + [-_SPEED_BOUND] * extra)
    high = np.array([BOUNDS[n][1] for n in names] + [_SPEED_BOUND] * extra)
    scale = np.array([max(abs(getattr(start, n)), 0.1 * (BOUNDS[n][1] - BOUNDS[n][0])) for n in names]
                     + [1.0] * extra)
    p = len(names)

    def chair_and_trial(z: Array) -> tuple[ChairParams, Trial]:
        x = z * scale
        params = start.replace(**dict(zip(names, x[:p].tolist(), strict=True)))
        if not extra:
            return params, trial
        speeds = x[p:].tolist()
        return params, dataclasses.replace(trial, start=(speeds[0], speeds[-1]))

    def residuals(z: Array) -> Array:
        return speed_error(*chair_and_trial(z)).ravel()

    rng = np.random.default_rng(seed)
    at_start = [guess_start[0] if side == "L" else guess_start[1] for side in trial.measured][:extra]
    first = np.clip([getattr(start, n) for n in names] + at_start, low, high)
    guesses = [first] + [np.append(rng.uniform(low[:p], high[:p]), at_start) for _ in range(starts - 1)]
    results = [least_squares(residuals, guess / scale, bounds=(low / scale, high / scale), x_scale="jac",
                             xtol=1e-10, ftol=1e-10, diff_step=1e-6, max_nfev=max_nfev) for guess in guesses]
    best = min(results, key=lambda result: float(result.cost))
    all_names = names + tuple(f"omega_{side}0" for side in trial.measured[:extra])
    _, _, flagged, found = _uncertainty(best.jac / scale, best.fun, all_names, len(trial.measured))
    flagged = tuple(n for n in flagged if n in names)
    partners = {n: found[n] for n in flagged}
    fitted_trial = chair_and_trial(best.x)[1]
    if flagged:  # held at their start values, the others fitted again from where the search ended
        for name in flagged:
            log.warning("%s: %s is not identifiable from trial %s (%s); held at %g", start.dynamics, name,
                        trial.name, confusion(name, partners[name]), getattr(start, name))
        kept = [i for i, n in enumerate(names) if n not in flagged]
        held = start.replace(**{n: v for n, v in zip(names, (best.x[:p] * scale[:p]).tolist(), strict=True)
                                if n not in flagged})
        if kept:
            inner = fit_output_error(trial, held, free=tuple(names[i] for i in kept), starts=1, initial=initial,
                                     max_nfev=max_nfev)
            best = inner.least_squares
            if inner.initial is not None:
                fitted_trial = dataclasses.replace(trial, start=inner.initial)
        values = np.array([getattr(start, n) for n in names], dtype=float)
        stderr, correlation = np.full(p, np.inf), np.full((p, p), np.nan)
        if kept:
            values[kept] = inner.values
            stderr[kept] = inner.stderr
            correlation[np.ix_(kept, kept)] = inner.correlation
            flagged = tuple(n for n in names if n in flagged or n in inner.unidentifiable)
            partners.update(inner.partners)
    else:
        values = best.x[:p] * scale[:p]
        stderr_all, correlation_all, _, _ = _uncertainty(best.jac / scale, best.fun, all_names, len(trial.measured))
        stderr, correlation = stderr_all[:p], correlation_all[:p, :p]
    params = start.replace(**dict(zip(names, values.tolist(), strict=True)))
    error = speed_error(params, fitted_trial)
    speeds = params.r * trial.measured_speeds()
    return Fit(params, names, values, stderr, correlation, float(np.sqrt(np.mean(error**2))),
               float(np.sqrt(np.mean(speeds**2))), flagged, len(guesses), float(best.cost), best,
               fitted_trial.start if extra else None, {n: partners[n] for n in flagged})


def confusion(name: str, partners: tuple[str, ...]) -> str:
    """Why ``name`` is not identifiable: ``the trial cannot separate mu_c and mu_r``, or its effect is nil."""
    if not partners:
        return f"{name} has no effect on the wheel speeds"
    return f"the trial cannot separate {name} and {' and '.join(partners)}: only their combination moves the speeds"


BLOCKS_PER_DECAY = 4
"""The correlation window (the bootstrap's block, the sandwich's bandwidth) over the residuals' 1/e decay lag."""


def decay_lag(residual: Array) -> int:
    """The first lag [samples] at which the autocorrelation of ``residual`` (one row per wheel, pooled) is < 1/e."""
    rows = np.atleast_2d(residual)
    n = rows.shape[1]
    acf = np.zeros(n)
    for row in rows:
        r = row - row.mean()
        spectrum = np.fft.rfft(r, 2 * n)
        acf += np.fft.irfft(spectrum * np.conj(spectrum))[:n]
    if acf[0] <= 0.0:
        return 1
    below = np.flatnonzero(acf / acf[0] < np.exp(-1.0))
    return int(below[0]) if len(below) else n


def block_length(residual: Array) -> int:
    """The residuals' correlation window [samples]: :data:`BLOCKS_PER_DECAY` × :func:`decay_lag`, in [1, n/10].

    It must span the positive lobe of the residuals' autocorrelation and the negative one the velocity filter leaves
    after it (a derivative filter passes no constant: the two cancel where the Jacobian's columns vary slowly), and
    stay short beside the trial: at the optimum the residuals are orthogonal to the columns, so a window as long as
    the trial would see no variance at all.
    """
    n = np.atleast_2d(residual).shape[1]
    return int(min(max(1, BLOCKS_PER_DECAY * decay_lag(residual)), max(1, n // 10)))


def _sandwich(jac: Array, residual: Array, series: int) -> tuple[Array, int]:
    """The scores' long-run covariance S = Σ_|k|≤L (1 − |k|/(L+1)) Σ_t g_t g_{t+k}ᵀ and the window L [samples].

    g_t = Σ_wheels J_t e_t is the score at time t, both wheels together (their residuals correlate: on a straight
    line the encoders' quantisation errors of one motion do); Bartlett weights keep S positive semi-definite
    (Newey and West 1987), L is :func:`block_length`.
    """
    rows = residual.reshape(series, -1)
    scores = (jac.reshape(series, rows.shape[1], -1) * rows[..., None]).sum(axis=0)
    window = block_length(rows)
    s = scores.T @ scores
    for k in range(1, window + 1):
        lagged = scores[k:].T @ scores[:-k]
        s += (1.0 - k / (window + 1.0)) * (lagged + lagged.T)
    return s, window


def _uncertainty(jac: Array, residual: Array, names: tuple[str, ...],
                 series: int = 1) -> tuple[Array, Array, tuple[str, ...], dict[str, tuple[str, ...]]]:
    """Standard errors, correlations, the unidentifiable parameters and the ones each cannot be told from.

    A column dropped as a combination of the others is confounded with those that carry that combination (a share
    of the null vector of at least a fifth of the largest); a column that is nil, with none.

    cov = A S A n/(n − p) over the identifiable columns, A = (JᵀJ)⁻¹ and S the scores' long-run covariance over
    the residuals' correlation window (:func:`_sandwich`; ``series`` wheels, their rows one after the other). The
    white-noise formula s² (JᵀJ)⁻¹ with s² inflated by the residuals' positive correlation time, as before, counted
    the velocity filter's positive lobe and not the negative one after it: over 50 seeded one-wheel trials at 60 Hz
    its intervals were 1.2 to 1.5 times too wide (z spread 0.83 for m, 0.66 for μ_r); now 0.97 and 0.88.
    """
    n, p = jac.shape
    norms = np.linalg.norm(jac, axis=0)
    flagged = [i for i in range(p) if norms[i] <= _IDENTIFIABLE * max(norms.max(), 1e-300)]
    partners: dict[str, tuple[str, ...]] = {names[i]: () for i in flagged}
    keep = [i for i in range(p) if i not in flagged]
    while keep:  # drop the column that the others explain best while the scaled Jacobian is rank-deficient
        scaled = jac[:, keep] / norms[keep]
        sv = np.linalg.svd(scaled, compute_uv=False)
        if sv[-1] > _IDENTIFIABLE * 1e3 * sv[0]:
            break
        _, _, vt = np.linalg.svd(scaled)
        null = np.abs(vt[-1])  # the combination that does nothing: of those in it, the last parameter yields
        worst = keep[int(np.nonzero(null >= 0.5 * null.max())[0][-1])]
        partners[names[worst]] = tuple(names[keep[i]] for i in np.nonzero(null >= 0.2 * null.max())[0].tolist()
                                       if keep[i] != worst)
        flagged.append(worst)
        keep.remove(worst)
    stderr = np.full(p, np.inf)
    correlation = np.full((p, p), np.nan)
    if keep:
        inverse = np.linalg.inv(jac[:, keep].T @ jac[:, keep])
        cov = inverse @ _sandwich(jac[:, keep], residual, series)[0] @ inverse * n / max(n - len(keep), 1)
        se = np.sqrt(np.diag(cov))
        stderr[keep] = se
        correlation[np.ix_(keep, keep)] = cov / np.outer(se, se)
    return stderr, correlation, tuple(names[i] for i in sorted(flagged)), partners
