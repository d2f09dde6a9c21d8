"""Per-push metrics of wheelchair propulsion from sampled signals, as Kinetics Toolkit and worklab compute them.

Physics reference: models.md §4 (per-push metrics) and check K10.

Push detection (a dual-threshold, or hysteresis, detector as ``kineticstoolkit.cycles.detect_cycles``): a push
starts at the first sample where the detection signal reaches ``F_on`` after it has been at or below
``F_off``, and ends at the first later sample at or below ``F_off``. The signal is the total force F_tot
(``signal="force"``; the default ``"auto"`` takes it when the three force components are given) or the
effective force |Mz| / r_h (``"moment"``, where only moments exist), so the thresholds are in N either way.
Then pushes separated by less than ``min_recovery`` merge into one (a brief dip of force inside a push), and
contacts shorter than ``min_push`` or whose detection signal peaks below ``min_peak`` are dropped (a touch of
the rim). A contact that is under way at the first sample, or not over at the last, is incomplete and left out.

Pushes and braking contacts: a hand on the rim either propels or brakes. A contact whose work ∫ ω Mz dt is
negative (the hand moment against the wheel's motion; without the wheel's motion, a negative mean Mz) is a
braking contact: it is listed apart (``Pushes.brakes``) and left out of the push metrics, cycles included.

Offsets: off the rim F_tot reads about 0. Where its median between contacts exceeds F_off / 2, angle-dependent
offsets are still in the forces (models.md §3): they hold the signal above F_off between pushes, which then merge
(on the shipped overground trial, 12 pushes found instead of 26). ``Pushes.warnings`` says so.

Metrics of push n, on its samples k ∈ [on_n, off_n), each weighted by its interval Δt_k = t_{k+1} − t_k (the
signals are held over the interval, as a co-simulation gives them; on a uniform grid the weighted mean is the
plain mean of the push's samples):

- push time t_off − t_on, recovery time t_on(n+1) − t_off(n), cycle time t_on(n+1) − t_on(n) (NaN for the
  last push: its cycle is not over);
- push angle θ(t_off) − θ(t_on) and mean wheel speed;
- peak and mean Mz; power P = ω Mz, its mean and peak; work Σ P_k Δt_k = mean power × push time;
- peak and mean of F_tot, MEF = (Mz / r_h) / F_tot and the geometric FEF = F_t / F_tot, the latter with the hand
  at φ_on + θ_p on the rim (the geometry of :mod:`wcfmi.models.biofeedback`), over the samples with
  F_tot > F_off (where the ratios mean something).

Where a signal is missing the metrics that need it are NaN: without forces MEF, FEF and F_tot; without the wheel
angle or speed the push angle, speed, power and work (one of the two is enough: the other is derived).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.ma  # np.median imports it on its first call (50-160 ms): here, not inside a paced run
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import InputError, ParameterError
from wcfmi.models.base import Parameters, param

SIGNALS = ("auto", "force", "moment")


@dataclass(frozen=True)
class PushParams(Parameters):
    """How pushes are detected and measured (defaults: models.md §4)."""

    signal: str = param("auto", "1", "detection signal: force (F_tot), moment (|Mz|/r_h), or auto (force "
                        "when Fx, Fy, Fz are all given)", choices=SIGNALS)
    F_on: float = param(10.0, "N", "push onset threshold of the detection signal", gt=0.0)
    F_off: float = param(5.0, "N", "push end threshold of the detection signal (<= F_on)", ge=0.0)
    min_push: float = param(0.2, "s", "shortest push kept", ge=0.0)
    min_recovery: float = param(0.1, "s", "shortest recovery: two pushes closer than this are one", ge=0.0)
    r_h: float = param(0.27, "m", "handrim radius (models.md §0)", gt=0.0)
    phi_on: float = param(-1.0, "rad", "hand angle on the rim at push onset, from top dead centre, "
                          "> 0 forward (FEF geometry)", ge=-math.pi, le=math.pi)
    min_peak: float = param(15.0, "N", "smallest peak of the detection signal for a contact to count (a "
                            "lighter touch of the rim is left out)", ge=0.0)

    def check(self) -> None:
        """The end threshold must not exceed the onset threshold (hysteresis)."""
        if self.F_off > self.F_on:
            raise ParameterError(f"PushParams.F_off = {self.F_off!r} N: must be <= F_on = {self.F_on!r} N "
                                 "(hysteresis: a push ends below the level at which it started)")


METRICS: tuple[tuple[str, str, str], ...] = (
    ("t_on", "s", "push onset time"),
    ("t_off", "s", "push end time (first sample after the push)"),
    ("push_time", "s", "push duration"),
    ("recovery_time", "s", "time from push end to the next onset (NaN for the last push)"),
    ("cycle_time", "s", "time from push onset to the next onset (NaN for the last push)"),
    ("push_angle", "rad", "wheel angle turned during the push"),
    ("omega_mean", "rad/s", "mean wheel speed during the push"),
    ("Mz_peak", "N.m", "peak hand moment"),
    ("Mz_mean", "N.m", "mean hand moment"),
    ("P_peak", "W", "peak power ω Mz"),
    ("P_mean", "W", "mean power ω Mz"),
    ("work", "J", "work of the hand moment over the push, ∫ ω Mz dt"),
    ("F_tot_peak", "N", "peak total force"),
    ("F_tot_mean", "N", "mean total force"),
    ("MEF_peak", "%", "peak moment effectiveness (Mz/r_h)/F_tot"),
    ("MEF_mean", "%", "mean moment effectiveness"),
    ("FEF_peak", "%", "peak geometric force effectiveness F_t/F_tot"),
    ("FEF_mean", "%", "mean geometric force effectiveness"),
)
"""The float fields of a push table after ``on`` and ``off`` (sample indices): name, unit, description."""

PUSH_DTYPE = np.dtype([("on", np.int64), ("off", np.int64)] + [(name, np.float64) for name, _, _ in METRICS])


class Stat(NamedTuple):
    """Mean, sample standard deviation (NaN for fewer than 2 values) and count of the non-NaN values."""

    mean: float
    sd: float
    n: int


@dataclass(frozen=True)
class Pushes:
    """Per-push metrics: one row per push of a structured array (fields and units: :data:`METRICS`).

    Attributes
    ----------
    table
        Structured array of dtype :data:`PUSH_DTYPE`: ``on``, ``off`` (sample indices of onset and of the first
        sample after the push), then the metrics.
    units
        Unit of every field by name (``"1"`` for the indices).
    signal
        The detection signal used: ``"force"`` or ``"moment"``.
    brakes
        The braking contacts (negative work), same dtype, their cycle and recovery times NaN.
    warnings
        What makes the detection doubtful (offsets left in the forces), one sentence each.
    """

    table: NDArray[np.void]
    units: dict[str, str]
    signal: str
    brakes: NDArray[np.void] = field(default_factory=lambda: np.zeros(0, dtype=PUSH_DTYPE))
    warnings: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.table)

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        """Column ``name`` as a float array."""
        return np.asarray(self.table[name], dtype=np.float64)

    def summary(self) -> dict[str, Stat]:
        """Mean, standard deviation and count of each metric over the pushes, NaN values left out."""
        stats = {}
        for name, _, _ in METRICS:
            values = self[name][~np.isnan(self[name])]
            n = len(values)
            stats[name] = Stat(float(values.mean()) if n else math.nan,
                               float(values.std(ddof=1)) if n > 1 else math.nan, n)
        return stats


# --- detection ------------------------------------------------------------------------------------------------


def detect_pushes(
    t: NDArray[np.float64], signal: NDArray[np.float64], *, on: float, off: float, min_push: float,
    min_recovery: float,
) -> NDArray[np.int64]:
    """Pushes in ``signal`` by hysteresis (module docstring): an (n, 2) array of [onset, end) sample indices.

    Parameters
    ----------
    t
        Sample times [s], increasing.
    signal
        Detection signal (F_tot or |Mz|/r_h [N]), same length.
    on, off
        Onset and end thresholds, ``off <= on``, same unit as ``signal``.
    min_push, min_recovery
        Shortest push kept and shortest recovery between two pushes [s].
    """
    ons = np.flatnonzero(signal >= on)
    offs = np.flatnonzero(signal <= off)
    pushes: list[list[int]] = []
    if len(offs):
        i = int(offs[0])
        while True:
            k = int(np.searchsorted(ons, i))
            if k == len(ons):
                break
            i_on = int(ons[k])
            j = int(np.searchsorted(offs, i_on))
            if j == len(offs):
                break
            i = int(offs[j])
            if pushes and t[i_on] - t[pushes[-1][1]] < min_recovery:
                pushes[-1][1] = i
            else:
                pushes.append([i_on, i])
    kept = [p for p in pushes if t[p[1]] - t[p[0]] >= min_push]
    return np.array(kept, dtype=np.int64).reshape(len(kept), 2)


# --- metrics --------------------------------------------------------------------------------------------------


def _series(name: str, unit: str, values: ArrayLike, n: int | None) -> NDArray[np.float64]:
    """``values`` as a 1-D float array of ``n`` samples, all finite, else an InputError naming them."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1 or (n is not None and len(x) != n):
        shape = "a 1-D array" + ("" if n is None else f" of {n} samples (as t)")
        raise InputError(f"push_metrics: {name} must be {shape}, got shape {x.shape}")
    bad = np.flatnonzero(~np.isfinite(x))
    if len(bad):
        raise InputError(f"push_metrics: {name}[{bad[0]}] = {float(x[bad[0]])!r} {unit} must be finite "
                         f"({len(bad)} non-finite sample(s))")
    return x


def _tangential_force(Fx: NDArray[np.float64], Fy: NDArray[np.float64],
                      phi_h: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`~wcfmi.models.biofeedback.tangential_force` of each sample (numpy's cos and sin: within an ulp)."""
    return Fx * np.cos(phi_h) - Fy * np.sin(phi_h)


def _total_force(Fx: NDArray[np.float64], Fy: NDArray[np.float64], Fz: NDArray[np.float64]) -> NDArray[np.float64]:
    """:func:`~wcfmi.models.biofeedback.total_force` of each sample: its operations in its order, so its bits."""
    return np.sqrt(Fx * Fx + Fy * Fy + Fz * Fz)


def _percent(F: NDArray[np.float64], F_tot: NDArray[np.float64]) -> NDArray[np.float64]:
    """100 F / F_tot of each sample, as :func:`~wcfmi.models.biofeedback.mef` and ``fef`` give it for F_tot > 0."""
    return 100.0 * F / F_tot


def _peak_and_mean(x: NDArray[np.float64], weights: NDArray[np.float64]) -> tuple[float, float]:
    """(peak, weighted mean) of x, NaN if it is empty."""
    if not len(x):
        return math.nan, math.nan
    return float(x.max()), float(np.dot(x, weights) / weights.sum())


Forces = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


def push_metrics(
    t: ArrayLike, Mz: ArrayLike, *, Fx: ArrayLike | None = None, Fy: ArrayLike | None = None,
    Fz: ArrayLike | None = None, theta: ArrayLike | None = None, omega: ArrayLike | None = None,
    params: PushParams | None = None, check_offsets: bool = True,
) -> Pushes:
    """Detect the pushes of one wheel and compute their metrics (module docstring; models.md §4).

    Parameters
    ----------
    t
        Sample times [s], strictly increasing (any sampling: 240 Hz SmartWheel records, co-simulation steps).
    Mz
        Hand moment about the axle [N.m], > 0 pushing forward.
    Fx, Fy, Fz
        Force components on the pushrim [N] (frame of :mod:`wcfmi.models.biofeedback`); all three or none.
    theta
        Wheel angle [rad], > 0 rolling forward, continuous (unwrapped).
    omega
        Wheel speed [rad/s]; derived from ``theta`` (``numpy.gradient``) if not given, and ``theta`` from it
        (trapezoidal integral) if only it is given.
    params
        Detection thresholds, durations and geometry (defaults: :class:`PushParams`).
    check_offsets
        Look for offsets left in the forces (``Pushes.warnings``): a second detection and a median over the whole
        record, which a run's summary, measuring a paced run's pushes a few seconds at a time, leaves out.

    Returns
    -------
    Pushes
        One row per complete push; ``summary()`` gives the mean and spread of each metric.

    Examples
    --------
    One 0.5 s push of 8 N·m with F_tot = 50 N at 3 rad/s (check K10):

    >>> t = np.arange(0, 1.5, 0.01)
    >>> pushing = (t >= 0.5) & (t < 1.0)
    >>> res = push_metrics(t, 8.0 * pushing, Fx=30.0 * pushing, Fy=-40.0 * pushing, Fz=0.0 * t,
    ...                    omega=3.0 + 0.0 * t)
    >>> row = res.table[0]
    >>> [round(float(row[k]), 1) for k in ("push_time", "MEF_mean", "P_mean", "work")]
    [0.5, 59.3, 24.0, 12.0]
    """
    p = params or PushParams()
    time = _series("t", "s", t, None)
    n = len(time)
    if n < 2 or np.any(np.diff(time) <= 0.0):
        raise InputError("push_metrics: t must hold at least 2 strictly increasing times [s]")
    M = _series("Mz", "N.m", Mz, n)
    given = [f is not None for f in (Fx, Fy, Fz)]
    if any(given) and not all(given):
        raise InputError("push_metrics: give all three force components Fx, Fy, Fz [N] or none")
    forces: Forces | None = None
    if Fx is not None and Fy is not None and Fz is not None:
        forces = (_series("Fx", "N", Fx, n), _series("Fy", "N", Fy, n), _series("Fz", "N", Fz, n))
    signal = p.signal if p.signal != "auto" else ("force" if forces else "moment")
    th = None if theta is None else _series("theta", "rad", theta, n)
    w = None if omega is None else _series("omega", "rad/s", omega, n)
    if th is not None and w is None:
        w = np.gradient(th, time)
    elif w is not None and th is None:
        th = np.concatenate(([0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(time))))

    F_tot = None if forces is None else _total_force(*forces)
    if signal == "force":
        if F_tot is None:
            raise InputError("push_metrics: signal='force' needs Fx, Fy and Fz [N]")
        detect = F_tot
    else:
        detect = np.abs(M) / p.r_h
    found = detect_pushes(time, detect, on=p.F_on, off=p.F_off, min_push=p.min_push,
                          min_recovery=p.min_recovery)
    found = found[[float(detect[a:b].max()) >= p.min_peak for a, b in found.tolist()]].reshape(-1, 2)

    table = np.zeros(len(found), dtype=PUSH_DTYPE)
    for name, _, _ in METRICS:
        table[name] = math.nan
    dt = np.diff(time)
    for i, (a, b) in enumerate(found.tolist()):
        row = table[i]
        row["on"], row["off"] = a, b
        row["t_on"], row["t_off"], row["push_time"] = time[a], time[b], time[b] - time[a]
        weights = dt[a:b]
        row["Mz_peak"], row["Mz_mean"] = _peak_and_mean(M[a:b], weights)
        if th is not None and w is not None:
            row["push_angle"] = th[b] - th[a]
            row["omega_mean"] = _peak_and_mean(w[a:b], weights)[1]
            power = w[a:b] * M[a:b]
            row["P_peak"], row["P_mean"] = _peak_and_mean(power, weights)
            row["work"] = float(np.dot(power, weights))
        if forces is not None and F_tot is not None:
            row["F_tot_peak"], row["F_tot_mean"] = _peak_and_mean(F_tot[a:b], weights)
            keep = F_tot[a:b] > p.F_off
            F, wk = F_tot[a:b][keep], weights[keep]
            row["MEF_peak"], row["MEF_mean"] = _peak_and_mean(_percent(M[a:b][keep] / p.r_h, F), wk)
            if th is not None:
                F_t = _tangential_force(forces[0][a:b][keep], forces[1][a:b][keep], p.phi_on + th[a:b][keep] - th[a])
                row["FEF_peak"], row["FEF_mean"] = _peak_and_mean(_percent(F_t, F), wk)
    braking = table["work"] < 0.0 if w is not None else table["Mz_mean"] < 0.0
    pushes, brakes = table[~braking], table[braking]
    if len(pushes) > 1:
        pushes["cycle_time"][:-1] = pushes["t_on"][1:] - pushes["t_on"][:-1]
        pushes["recovery_time"][:-1] = pushes["t_on"][1:] - pushes["t_off"][:-1]
    units = {"on": "1", "off": "1", **{name: unit for name, unit, _ in METRICS}}
    return Pushes(pushes, units, signal, brakes, offsets_warning(time, detect, p, signal) if check_offsets else ())


def off_rim_level(t: NDArray[np.float64], detect: NDArray[np.float64], p: PushParams) -> float:
    """Median of the detection signal [N] outside every contact (each stretch from F_on up to F_off down)."""
    contacts = detect_pushes(t, detect, on=p.F_on, off=p.F_off, min_push=0.0, min_recovery=0.0)
    off = np.ones(len(t), dtype=np.bool_)
    for a, b in contacts.tolist():
        off[a:b] = False
    return float(np.median(detect[off])) if off.any() else math.nan


def offsets_warning(t: NDArray[np.float64], detect: NDArray[np.float64], p: PushParams,
                    signal: str) -> tuple[str, ...]:
    """A warning where the signal off the rim stays above F_off / 2 (offsets left in: module docstring)."""
    level = off_rim_level(t, detect, p)
    if not level > 0.5 * p.F_off:
        return ()
    name = "F_tot" if signal == "force" else "|Mz|/r_h"
    return (f"{name} reads {level:.3g} N off the rim (median between contacts), more than F_off / 2 = "
            f"{0.5 * p.F_off:g} N: offsets are left in the forces, so pushes merge and their edges shift; "
            "remove the angle-dependent offsets first (models.md §3)",)
