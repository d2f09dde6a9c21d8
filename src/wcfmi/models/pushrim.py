"""Measurement compensation of the pushrim channels of an instrumented wheel (models.md §3).

An instrumented wheel (SmartWheel: forces Fx, Fy, Fz [N] and moments Mx, My, Mz [N·m] in the hub frame,
wheel angle θ, 240 Hz) reads offsets that follow the wheel angle: the pushrim's weight and the wheel's camber
turn with the wheel, so with nobody touching the pushrim each channel reads (Chénier, Aissaoui, Gauthier &
Gagnon 2017, Med. Eng. Phys. 40:75–86)::

    o(θ) = A sin θ + B cos θ + C                                                   (O1)

Columns of pushrim arrays follow the order of :data:`KINETICS` (models.md §4, as Kinetics Toolkit):
``[Fx, Fy, Fz, Mx, My, Mz]``. The coefficients of (O1) are a ``(3, k)`` array, rows ``[A, B, C]``, one column
per channel, found by least squares on ``[sin θ, cos θ, 1]`` over samples without hand contact: the
recovery samples of the trial itself (:func:`find_recovery`), or a whole baseline trial (the chair pushed by
an operator, nobody touching the pushrims) whose fit is then applied to the propulsion trial by angle.

Rate conversion: the wheel samples at 240 Hz, the ergometer's control loop runs faster (500 Hz–1 kHz).
Offline, :func:`to_control_rate` holds or interpolates whole arrays (linear interpolation is then zero-lag).
Online, :class:`PushrimCompensator` samples its inputs at the wheel's rate on its own clock, removes (O1) and
holds the sample or interpolates between the last two (which delays by one sensor period, 1/240 s ≈ 4.2 ms,
the price of a causal interpolation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import InputError
from wcfmi.models.base import Model, Parameters, param, signal

KINETICS: tuple[str, ...] = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
"""Names of the six pushrim channels, in the column order of every pushrim array (hub frame, §4)."""

KINETICS_UNITS: tuple[str, ...] = ("N", "N", "N", "N.m", "N.m", "N.m")
"""Units of :data:`KINETICS`."""

RATE_CONVERSIONS = ("hold", "linear")


def angle_basis(theta: ArrayLike) -> NDArray[np.float64]:
    """Regressors of (O1): the ``(n, 3)`` array ``[sin θ, cos θ, 1]`` for wheel angles θ [rad]."""
    th = np.asarray(theta, dtype=np.float64)
    return np.column_stack([np.sin(th), np.cos(th), np.ones_like(th)])


def _as_signals(theta: ArrayLike, signals: ArrayLike,
                what: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    th = np.asarray(theta, dtype=np.float64)
    values = np.asarray(signals, dtype=np.float64)
    if th.ndim != 1 or values.ndim not in (1, 2) or len(values) != len(th):
        raise InputError(f"{what}: theta must be 1-D [rad] and the signals have one row per angle; got "
                         f"shapes {th.shape} and {values.shape}")
    if not (np.all(np.isfinite(th)) and np.all(np.isfinite(values))):
        raise InputError(f"{what}: angles and signals must be finite (found NaN or inf)")
    return th, values


def fit_offsets(theta: ArrayLike, signals: ArrayLike) -> NDArray[np.float64]:
    """Least-squares coefficients of (O1) for signals recorded without hand contact (models.md §3).

    Parameters
    ----------
    theta
        Wheel angles [rad] of the samples, shape ``(n,)``; any continuous or wrapped angle.
    signals
        The channels at those angles, shape ``(n,)`` or ``(n, k)`` (e.g. ``[Fx, Fy, Fz, Mx, My, Mz]`` in N and
        N·m).

    Returns
    -------
    numpy.ndarray
        Coefficients ``[A, B, C]`` (rows) of every channel (columns): shape ``(3,)`` or ``(3, k)``, in the
        signals' units.

    Examples
    --------
    >>> theta = np.linspace(0.0, 4 * np.pi, 50)
    >>> np.round(fit_offsets(theta, 2.0 * np.sin(theta) - 0.5), 12) + 0.0
    array([ 2. ,  0. , -0.5])
    """
    th, values = _as_signals(theta, signals, "fit_offsets")
    if len(th) < 3:
        raise InputError(f"fit_offsets: needs at least 3 samples without hand contact, got {len(th)}")
    coefficients = np.linalg.lstsq(angle_basis(th), values, rcond=None)[0]
    return np.asarray(coefficients, dtype=np.float64)


def remove_offsets(theta: ArrayLike, signals: ArrayLike, coefficients: ArrayLike) -> NDArray[np.float64]:
    """Signals minus their angle-dependent offsets (O1) at angles θ [rad].

    ``coefficients`` come from :func:`fit_offsets` (of this trial's recovery samples or of a baseline trial);
    shape ``(3,)`` for 1-D signals, ``(3, k)`` for ``(n, k)`` ones. The result has the signals' shape and
    units.
    """
    th, values = _as_signals(theta, signals, "remove_offsets")
    coef = np.asarray(coefficients, dtype=np.float64)
    if coef.shape != (3, *values.shape[1:]):
        raise InputError(f"remove_offsets: coefficients must have shape {(3, *values.shape[1:])} "
                         f"(rows A, B, C; one column per signal), got {coef.shape}")
    corrected: NDArray[np.float64] = values - angle_basis(th) @ coef
    return corrected


_RECOVERY_ITERATIONS = 50
"""Cap on the fit ↔ selection alternation of :func:`find_recovery` (3 iterations on the test recordings)."""


def _check_recovery(recovery: NDArray[np.bool_], tolerance: float, margin: int) -> None:
    if np.count_nonzero(recovery) < 3:
        raise InputError(f"find_recovery: no recovery found: fewer than 3 samples of Mz lie within "
                         f"{tolerance} N.m of an offset curve A sin θ + B cos θ + C, {margin} samples away "
                         "from any contact")


def find_recovery(theta: ArrayLike, Mz: ArrayLike, *, tolerance: float = 1.0,
                  margin: int = 6) -> NDArray[np.bool_]:
    """Find the samples without hand contact (recovery) on the propulsion moment Mz (models.md §3).

    Start from the samples within ``tolerance`` of the median of Mz (recovery ones, when recovery is most of
    the trial, as Kinetics Toolkit's detection assumes), then alternate: fit (O1) to them, take every sample
    within ``tolerance`` of the fit, until the set stops changing (a few iterations). Fitting the sinusoid
    rather than a constant band keeps large angle-dependent offsets (a cambered wheel) from being taken for
    contact, and starting from the median keeps pushes that recur at the same wheel angles from being taken
    for offsets. Finally ``margin`` samples are removed on each side of every contact phase (where the hand
    touches or leaves the rim with little moment but some force).

    Parameters
    ----------
    theta
        Wheel angle [rad], shape ``(n,)``.
    Mz
        Propulsion moment [N·m] as measured (offsets still in), shape ``(n,)``.
    tolerance
        Largest distance [N·m] of a recovery sample from the offset curve: about 5 standard deviations of the
        SmartWheel's Mz noise during recovery (0.2 N·m on the test recordings), far below a push (5–30 N·m).
    margin
        Samples removed from each side of a contact phase (6 = 25 ms at 240 Hz).

    Returns
    -------
    numpy.ndarray
        Boolean mask, True for recovery samples.

    Raises
    ------
    InputError
        If fewer than 3 samples are left for recovery (e.g. Mz is noise far above ``tolerance``).
    """
    th, mz = _as_signals(theta, Mz, "find_recovery")
    if mz.ndim != 1 or not tolerance > 0.0 or margin < 0:
        raise InputError("find_recovery: Mz must be 1-D, tolerance > 0 N.m and margin >= 0 samples; got Mz "
                         f"shape {mz.shape}, tolerance {tolerance}, margin {margin}")
    basis = angle_basis(th)
    recovery = np.abs(mz - np.median(mz)) <= tolerance
    for _ in range(_RECOVERY_ITERATIONS):
        _check_recovery(recovery, tolerance, margin)
        coef = np.linalg.lstsq(basis[recovery], mz[recovery], rcond=None)[0]
        updated = np.abs(mz - basis @ coef) <= tolerance
        if np.array_equal(updated, recovery):
            break
        recovery = updated
    if margin > 0:
        recovery = np.convolve(~recovery, np.ones(2 * margin + 1), mode="same") < 0.5
    _check_recovery(recovery, tolerance, margin)
    return recovery


def to_control_rate(time: ArrayLike, signals: ArrayLike, t_control: ArrayLike, *,
                    method: Literal["hold", "linear"] = "linear") -> NDArray[np.float64]:
    """Bring signals sampled at ``time`` [s] (e.g. 240 Hz) to the control instants ``t_control`` [s].

    ``method="hold"`` gives the latest sample at or before each instant (what the controller sees of the
    wheel's stream), ``"linear"`` interpolates between the two samples around it (offline: no lag). Instants
    must lie within ``[time[0], time[-1]]``. Shape: ``(m,)`` or ``(m, k)`` for signals ``(n,)`` or ``(n, k)``.

    Examples
    --------
    >>> to_control_rate([0.0, 1.0], [0.0, 10.0], [0.0, 0.25, 1.0], method="hold")
    array([ 0.,  0., 10.])
    >>> to_control_rate([0.0, 1.0], [0.0, 10.0], [0.0, 0.25, 1.0])
    array([ 0. ,  2.5, 10. ])
    """
    t_in, values = _as_signals(time, signals, "to_control_rate")
    t_out = np.asarray(t_control, dtype=np.float64)
    if method not in RATE_CONVERSIONS:
        raise InputError(f"to_control_rate: method {method!r} must be one of {', '.join(RATE_CONVERSIONS)}")
    if len(t_in) < 2 or np.any(np.diff(t_in) <= 0.0):
        raise InputError("to_control_rate: sample times must be at least 2 and strictly increasing [s]")
    if t_out.ndim != 1 or not np.all((t_out >= t_in[0]) & (t_out <= t_in[-1])):
        raise InputError(f"to_control_rate: control instants must be a 1-D array within the samples' span "
                         f"[{t_in[0]:g}, {t_in[-1]:g}] s")
    left = np.clip(np.searchsorted(t_in, t_out, side="right") - 1, 0, len(t_in) - 2)
    weight = np.clip((t_out - t_in[left]) / (t_in[left + 1] - t_in[left]), 0.0, 1.0)
    if method == "hold":
        weight = np.floor(weight)
    if values.ndim == 2:
        weight = weight[:, np.newaxis]
    result: NDArray[np.float64] = values[left] + weight * (values[left + 1] - values[left])
    return result


@dataclass(frozen=True)
class PushrimParams(Parameters):
    """Angle-dependent offsets (O1) of the six pushrim channels and the wheel's sampling (models.md §3).

    ``A_*``, ``B_*``, ``C_*`` multiply sin θ, cos θ and 1; get them from :func:`fit_offsets` through
    :meth:`from_coefficients`.
    """

    A_Fx: float = param(0.0, "N", "offset of Fx: coefficient of sin(theta)")
    B_Fx: float = param(0.0, "N", "offset of Fx: coefficient of cos(theta)")
    C_Fx: float = param(0.0, "N", "offset of Fx: constant")
    A_Fy: float = param(0.0, "N", "offset of Fy: coefficient of sin(theta)")
    B_Fy: float = param(0.0, "N", "offset of Fy: coefficient of cos(theta)")
    C_Fy: float = param(0.0, "N", "offset of Fy: constant")
    A_Fz: float = param(0.0, "N", "offset of Fz: coefficient of sin(theta)")
    B_Fz: float = param(0.0, "N", "offset of Fz: coefficient of cos(theta)")
    C_Fz: float = param(0.0, "N", "offset of Fz: constant")
    A_Mx: float = param(0.0, "N.m", "offset of Mx: coefficient of sin(theta)")
    B_Mx: float = param(0.0, "N.m", "offset of Mx: coefficient of cos(theta)")
    C_Mx: float = param(0.0, "N.m", "offset of Mx: constant")
    A_My: float = param(0.0, "N.m", "offset of My: coefficient of sin(theta)")
    B_My: float = param(0.0, "N.m", "offset of My: coefficient of cos(theta)")
    C_My: float = param(0.0, "N.m", "offset of My: constant")
    A_Mz: float = param(0.0, "N.m", "offset of Mz: coefficient of sin(theta)")
    B_Mz: float = param(0.0, "N.m", "offset of Mz: coefficient of cos(theta)")
    C_Mz: float = param(0.0, "N.m", "offset of Mz: constant")
    f_s: float = param(240.0, "Hz", "sampling rate of the instrumented wheel", gt=0.0)
    rate_conversion: str = param("linear", "1", "from the wheel's rate to the step: hold the latest sample, "
                                 "or interpolate the last two (one sample period of delay)",
                                 choices=RATE_CONVERSIONS)

    @classmethod
    def from_coefficients(cls, coefficients: ArrayLike, **others: float | str) -> PushrimParams:
        """Build them from a ``(3, 6)`` array of :func:`fit_offsets` (rows A, B, C; columns ``KINETICS``)."""
        coef = np.asarray(coefficients, dtype=np.float64)
        if coef.shape != (3, 6):
            raise InputError(f"PushrimParams.from_coefficients: expected shape (3, 6) (rows A, B, C; columns "
                             f"{', '.join(KINETICS)}), got {coef.shape}")
        fields = {f"{row}_{name}": float(coef[i, j])
                  for i, row in enumerate("ABC") for j, name in enumerate(KINETICS)}
        return cls(**fields, **others)  # type: ignore[arg-type]

    @property
    def coefficients(self) -> NDArray[np.float64]:
        """The offsets as a ``(3, 6)`` array (rows A, B, C; columns :data:`KINETICS`)."""
        return np.array([[getattr(self, f"{row}_{name}") for name in KINETICS] for row in "ABC"])


class PushrimState(NamedTuple):
    """Time since start, samples taken, and the last two compensated samples of each channel."""

    t: float = 0.0
    n: float = 0.0
    Fx_prev: float = 0.0
    Fy_prev: float = 0.0
    Fz_prev: float = 0.0
    Mx_prev: float = 0.0
    My_prev: float = 0.0
    Mz_prev: float = 0.0
    Fx_last: float = 0.0
    Fy_last: float = 0.0
    Fz_last: float = 0.0
    Mx_last: float = 0.0
    My_last: float = 0.0
    Mz_last: float = 0.0


class PushrimInputs(NamedTuple):
    """Wheel angle and the six channels as the instrumented wheel gives them (offsets in)."""

    theta: float = signal(0.0, "rad", "wheel angle (any continuous or wrapped angle of the recording's convention)")
    Fx_raw: float = signal(0.0, "N", "pushrim force Fx as measured, hub frame (x antero-posterior)")
    Fy_raw: float = signal(0.0, "N", "pushrim force Fy as measured, hub frame (y in the wheel plane, upward)")
    Fz_raw: float = signal(0.0, "N", "pushrim force Fz as measured, hub frame (z normal to the wheel, outward)")
    Mx_raw: float = signal(0.0, "N.m", "pushrim moment Mx as measured, hub frame")
    My_raw: float = signal(0.0, "N.m", "pushrim moment My as measured, hub frame")
    Mz_raw: float = signal(0.0, "N.m", "propulsion moment Mz as measured, > 0 pushing forward")


class PushrimOutputs(NamedTuple):
    """The six channels without their angle-dependent offsets, at the step's rate."""

    Fx: float = signal(0.0, "N", "pushrim force Fx without angle-dependent offsets, hub frame")
    Fy: float = signal(0.0, "N", "pushrim force Fy without angle-dependent offsets, hub frame")
    Fz: float = signal(0.0, "N", "pushrim force Fz without angle-dependent offsets, hub frame")
    Mx: float = signal(0.0, "N.m", "pushrim moment Mx without angle-dependent offsets, hub frame")
    My: float = signal(0.0, "N.m", "pushrim moment My without angle-dependent offsets, hub frame")
    Mz: float = signal(0.0, "N.m", "propulsion moment Mz without angle-dependent offsets, > 0 pushing forward")


_SAMPLE_SLACK = 1e-3
"""Fraction of a sensor period (4 µs at 240 Hz) by which a step's end may pass a sample instant and the sample
still belong to the next step: absorbs the rounding of the accumulated time where steps and samples share a
grid (about 1 µs after an hour of 1 ms steps)."""


class PushrimCompensator(Model[PushrimParams, PushrimState, PushrimInputs, PushrimOutputs]):
    """Online measurement compensation of one instrumented wheel (models.md §3), by the contract of base.

    The wheel's sample instants are ``k / f_s`` from the start. A step over ``[t, t + h)`` takes the (held)
    inputs at every sample instant inside it, removes the offsets (O1) at the input angle θ, and keeps the
    last two samples. Outputs at ``t + h``: the latest sample (``rate_conversion="hold"``), or the line
    through the last two samples evaluated one sensor period back (``"linear"``: continuous, 1/f_s late).
    Before the first sample the outputs are zero.

    Examples
    --------
    >>> comp = PushrimCompensator(PushrimParams(C_Mz=0.5, rate_conversion="hold"))
    >>> state, out = comp.step(comp.initial_state(), PushrimInputs(Mz_raw=10.5), 0.001)
    >>> out.Mz
    10.0
    """

    State = PushrimState
    Inputs = PushrimInputs
    Outputs = PushrimOutputs

    def __init__(self, params: PushrimParams | None = None) -> None:
        super().__init__(params or PushrimParams())
        self._coefficients = self.params.coefficients
        self._linear = self.params.rate_conversion == "linear"

    def advance(self, state: PushrimState, inputs: PushrimInputs, h: float) -> PushrimState:
        """Take the samples that fall in ``[t, t + h)`` and keep the last two."""
        t_end = state.t + h
        n_end = float(math.ceil(t_end * self.params.f_s - _SAMPLE_SLACK))
        if n_end <= state.n:
            return state._replace(t=t_end)
        theta = inputs[0]  # positional: any tuple in INPUTS order
        offsets = np.array([math.sin(theta), math.cos(theta), 1.0]) @ self._coefficients
        sample = tuple((np.array(inputs[1:]) - offsets).tolist())
        previous = sample if state.n == 0.0 or n_end - state.n > 1.0 else state[8:14]
        return PushrimState(t_end, n_end, *previous, *sample)

    def outputs(self, state: PushrimState) -> PushrimOutputs:
        """Latest sample (hold), or the interpolation of the last two one sensor period back (linear)."""
        last = state[8:14]
        if not self._linear:
            return PushrimOutputs(*last)
        fraction = min(1.0, max(0.0, state.t * self.params.f_s - (state.n - 1.0)))
        return PushrimOutputs(*(p + fraction * (q - p) for p, q in zip(state[2:8], last, strict=True)))
