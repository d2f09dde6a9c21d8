"""The summary of a run as ``wcfmi run`` prints it, computed as the run goes (the ergometer demo's, or any system's).

The ergometer demo (``wcfmi run`` with no SSP: ``ssp/SystemStructure.ssd`` through the master): a synthetic user
with a hand impedance pushes the real wheels of the ergometer and, through the biofeedback, the WSC virtual chair;
the compensator and the motor plant render the chair's wheel speeds. The run goes straight, turns left
(:func:`wcfmi.ergometer.turning_scenario`), then straight again.

:class:`Summary` is an observer (:class:`wcfmi.master.observers.Observer`) that keeps sums, extremes and the
pushes found so far, never the trajectory, so its memory does not grow with the run: the pushes are measured by
:func:`~wcfmi.models.propulsion.push_metrics` on stretches of the run cut where the detection signal has stayed
at or below its end threshold for the shortest recovery (no push is under way there and none can merge across),
so they are the pushes of the whole run at once. :func:`summarize` gives the same summary of a recorded result.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import InputError, WcfmiError
from wcfmi.models.propulsion import PushParams, push_metrics
from wcfmi.models.propulsion.pushes import METRICS, PUSH_DTYPE, Pushes
from wcfmi.results import Result

SIDES = ("L", "R")
ERGOMETER = ("user.M_L", "plant.omega_L", "chair.x", "biofeedback.M_BF_L")
"""Outputs that make a system the ergometer (its summary: pushes, tracking, biofeedback)."""
_PUSH = ("user.M_{}", "user.Fx_{}", "user.Fy_{}", "user.Fz_{}", "plant.theta_{}", "plant.omega_{}")
"""The outputs a wheel's pushes are measured on (after the time): Mz, Fx, Fy, Fz, theta, omega."""
_NEEDED = [*(p.format(s) for s in SIDES for p in _PUSH), "chair.omega_L", "chair.omega_R", "chair.v",
           "chair.psi", "chair.y", "biofeedback.M_BF_R"]
_PENDING = 256
"""Points seen one by one that are summed up at once."""
_HELD = 4096
"""Samples a wheel holds before it looks for a quiet stretch to measure the pushes before it."""
PUSH_FIELDS = (("push_time", "push time", "{:.3f} s"), ("cycle_time", "cycle", "{:.3f} s"),
               ("push_angle", "push angle", "{:.0f} deg"), ("Mz_peak", "peak Mz", "{:.1f} N.m"),
               ("P_mean", "mean power", "{:.1f} W"), ("MEF_mean", "MEF mean", "{:.0f} %"))
"""The per-push means the summary prints: field of :data:`~wcfmi.models.propulsion.pushes.METRICS`, label, format."""


@dataclass(frozen=True)
class Ergometer:
    """The ergometer's figures of a run: the chair's speed and heading, each wheel's pushes, the rendering."""

    peak_speed: float
    heading: float
    pushes: dict[str, Pushes]
    tracking: dict[str, float] | None
    biofeedback: dict[str, float]


@dataclass(frozen=True)
class RunSummary:
    """What ``wcfmi run`` prints of a run: its points, time span, the chair's distance, the ergometer's figures.

    ``distance`` is None without ``chair.x`` and ``chair.y``; ``ergometer`` is None for another system, or where
    its figures cannot be had (``failure`` says why: e.g. a non-finite sample).
    """

    points: int
    start: float
    end: float
    distance: float | None
    ergometer: Ergometer | None
    failure: str = ""


class _Wheel:
    """One wheel's pushes, measured on the stretches of the run between quiet samples (module docstring)."""

    def __init__(self, at: Sequence[int], params: PushParams) -> None:
        self._at = np.array(at, dtype=np.intp)
        self._params = params
        self._held = np.empty((0, 1 + len(at)))
        self._first = 0  # the run's index of the first held sample
        self._tables: list[NDArray[np.void]] = []

    def add(self, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        self._held = np.concatenate((self._held, np.column_stack((times, rows[:, self._at]))))
        if len(self._held) >= _HELD:
            cut = self._quiet()
            if cut is not None:
                self._measure(cut + 1)
                self._held, self._first = self._held[cut:], self._first + cut

    def _quiet(self) -> int | None:
        """The last held sample after which no push merges with one before it (None if there is none yet).

        There, the signal has been at or below ``F_off`` for ``min_recovery`` (with a margin for the rounding
        of the vectorised force).
        """
        t, quiet = self._held[:, 0], self._surely_quiet(self._held)
        index = np.arange(len(t))
        start = np.maximum.accumulate(np.where(quiet, -1, index)) + 1  # where each quiet stretch began
        ok = np.flatnonzero(quiet & (t - t[np.minimum(start, len(t) - 1)] >= self._params.min_recovery))
        return int(ok[-1]) if len(ok) and ok[-1] > 0 else None

    def _surely_quiet(self, held: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Samples whose force is below ``F_off`` (the margin: for the rounding of the vectorised magnitude)."""
        return np.asarray(np.sqrt(np.sum(held[:, 2:5] ** 2, axis=1)) < self._params.F_off * (1.0 - 1e-9))

    def _measure(self, end: int) -> None:
        """Measure the pushes of the held samples before ``end``.

        From the last quiet one before the first that is not: the quiet ones before it start no push.
        """
        loud = np.flatnonzero(~self._surely_quiet(self._held[:end]))
        if not len(loud):
            return
        begin = max(int(loud[0]) - 1, 0)
        held = self._held[begin:end]
        if len(held) < 2:
            return
        t, M, Fx, Fy, Fz, theta, omega = held.T
        table = push_metrics(t, M, Fx=Fx, Fy=Fy, Fz=Fz, theta=theta, omega=omega, params=self._params,
                              check_offsets=False).table
        table["on"] += self._first + begin
        table["off"] += self._first + begin
        self._tables.append(table)

    def pushes(self) -> Pushes:
        """Every push of the run (the held samples measured as the last stretch)."""
        self._measure(len(self._held))
        self._held = self._held[:0]
        table = np.concatenate([np.zeros(0, dtype=PUSH_DTYPE), *self._tables])
        self._tables = [table]
        table["cycle_time"], table["recovery_time"] = math.nan, math.nan
        if len(table) > 1:
            table["cycle_time"][:-1] = table["t_on"][1:] - table["t_on"][:-1]
            table["recovery_time"][:-1] = table["t_on"][1:] - table["t_off"][:-1]
        return Pushes(table, {"on": "1", "off": "1", **{name: unit for name, unit, _ in METRICS}}, "force")


class Summary:
    """An observer that sums up the run as it goes (:class:`RunSummary`, by :meth:`result`).

    It sees the points a :class:`~wcfmi.master.observers.Recorder` of the same ``decimation`` keeps (every
    ``decimation``-th, and the final one), so its figures are those of that recording.
    """

    per_step = False
    """It takes the C loop's blocks (:meth:`observe_block`)."""
    offload = True
    """Measuring the pushes takes a few ms every 4096 points: a paced run calls it on a worker thread."""

    def __init__(self, decimation: int = 1, params: PushParams | None = None) -> None:
        self.decimation = max(int(decimation), 1)
        self.params = params or PushParams()

    def start(self, names: Sequence[str], units: Sequence[str], steps: int, *, types: Sequence[str] = ()) -> None:
        """Index the outputs the summary reads."""
        index = {n: i for i, n in enumerate(names)}
        self._index = index
        self._points, self._start, self._end = 0, math.nan, math.nan
        self._path = index.get("chair.x"), index.get("chair.y")
        self._last: tuple[float, float] | None = None
        self._distance = 0.0
        self._ergometer = set(ERGOMETER) <= set(index) and set(_NEEDED) <= set(index)
        self._failure = "" if self._ergometer else "not the ergometer"
        self._wheels = {s: _Wheel([index[p.format(s)] for p in _PUSH], self.params) for s in SIDES} \
            if self._ergometer else {}
        self._sums = {s: [0.0, 0.0] for s in SIDES}  # sum (omega - omega*)^2, sum omega*^2
        self._peaks = {"chair.v": -math.inf, "biofeedback.M_BF_L": -math.inf, "biofeedback.M_BF_R": -math.inf}
        self._heading = math.nan
        self._pending = np.empty((_PENDING, 1 + len(names)))  # points seen one by one, summed up in blocks
        self._count = 0

    def observe(self, k: int, t: float, values: NDArray[np.float64], *, final: bool = False) -> None:
        """Add a point (when the recording would keep it)."""
        if k % self.decimation == 0 or final:
            self._pending[self._count, 0] = t
            self._pending[self._count, 1:] = values
            self._count += 1
            if self._count == len(self._pending):
                self._flush()

    def _flush(self) -> None:
        if self._count:
            self._add(self._pending[: self._count, 0], self._pending[: self._count, 1:])
            self._count = 0

    def observe_block(self, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        """Add the points ``k, k + 1, ...`` at ``times`` (one row each)."""
        if self.decimation > 1:
            keep = np.arange(k, k + len(times)) % self.decimation == 0
            times, rows = times[keep], rows[keep]
        self._flush()
        if len(times):
            self._add(times, rows)

    def close(self) -> None:
        """Nothing to write."""

    def _add(self, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        if not self._points:
            self._start = float(times[0])
        self._points += len(times)
        self._end = float(times[-1])
        x_at, y_at = self._path
        if x_at is not None and y_at is not None:
            x, y = rows[:, x_at], rows[:, y_at]
            if self._last is not None:
                x, y = np.concatenate(([self._last[0]], x)), np.concatenate(([self._last[1]], y))
            self._distance += float(np.sum(np.hypot(np.diff(x), np.diff(y))))
            self._last = float(x[-1]), float(y[-1])
        if not self._ergometer or self._failure:
            return
        try:
            for side, wheel in self._wheels.items():
                wheel.add(times, rows)
                omega, reference = rows[:, self._index[f"plant.omega_{side}"]], rows[:, self._index[
                    f"chair.omega_{side}"]]
                self._sums[side][0] += float(np.sum((omega - reference) ** 2))
                self._sums[side][1] += float(np.sum(reference**2))
        except WcfmiError as err:  # e.g. a non-finite sample: the pushes cannot be measured
            self._failure = str(err)
        for name in self._peaks:
            self._peaks[name] = max(self._peaks[name], float(rows[:, self._index[name]].max()))
        self._heading = float(rows[-1, self._index["chair.psi"]])

    def result(self) -> RunSummary:
        """The summary of the points seen so far."""
        self._flush()
        distance = self._distance if self._path[0] is not None and self._path[1] is not None else None
        ergometer = None
        failure = self._failure
        if not failure:
            try:
                ergometer = Ergometer(self._peaks["chair.v"], self._heading,
                                      {s: w.pushes() for s, w in self._wheels.items()},
                                      {s: _tracking(*self._sums[s]) for s in SIDES}
                                      if all(self._sums[s][1] > 0.0 for s in SIDES) else None,
                                      {s: self._peaks[f"biofeedback.M_BF_{s}"] for s in SIDES})
            except WcfmiError as err:
                failure = str(err)
        return RunSummary(self._points, self._start, self._end, distance, ergometer, failure)


def _tracking(error: float, reference: float) -> float:
    """RMS(ω − ω*)/RMS(ω*) from the sums of squares (:func:`wcfmi.models.merit.tracking_error`)."""
    if not (math.isfinite(error) and math.isfinite(reference)):
        raise InputError("tracking_error: omega_wheel and omega_ref [rad/s] must be finite")
    if reference == 0.0:
        raise InputError("tracking_error: RMS(omega_ref) = 0 rad/s; the relative error is undefined")
    return math.sqrt(error / reference)


def summarize(result: Result, params: PushParams | None = None) -> RunSummary:
    """The :class:`RunSummary` of a recorded result (its points seen at once by a :class:`Summary`)."""
    summary = Summary(params=params)
    names = result.names[1:]
    summary.start(names, [result.units.get(n, "") for n in names], len(result))
    if len(result):
        rows = np.column_stack([result[n] for n in names]) if names else np.zeros((len(result), 0))
        summary.observe_block(0, result["time"], rows)
    return summary.result()


def push_line(name: str, pushes: Pushes, stop_time: float) -> str:
    """``left pushes: 12, push time 0.412 s, ...``: the means over complete pushes, never a NaN.

    A run too short for a complete push says so; a mean no push has (the cycle time of a single push) is left out.
    """
    if not len(pushes):
        return f"{name} pushes: none complete in {stop_time:g} s (a push and its recovery take about 1 s)"
    stats = pushes.summary()
    parts = [label + " " + form.format(math.degrees(stats[field].mean) if field == "push_angle"
                                       else stats[field].mean)
             for field, label, form in PUSH_FIELDS if stats[field].n]
    return f"{name} pushes: {len(pushes)}, {', '.join(parts)}"


def summary_lines(summary: RunSummary, wall_time: float) -> Iterator[str]:
    """What happened: speed and path, pushes, how well the ergometer rendered the chair, how fast it ran.

    Another system than the ergometer: the chair's distance and mean speed, where it has a chair, and the run time.
    """
    if summary.points < 2:  # --stop-time 0 (or a stop before the first step): nothing to sum up
        yield f"initial point only (t = {summary.start:g} s): no step run"
        return
    e = summary.ergometer
    if e is None:
        if summary.failure != "not the ergometer":
            logging.getLogger(__name__).info("no full summary: %s", summary.failure)
        stop = summary.end - summary.start
        if summary.distance is not None and stop > 0:
            yield f"chair: {summary.distance:.2f} m in {stop:g} s, mean speed {summary.distance / stop:.2f} m/s"
        yield f"run time {wall_time:.2f} s, {stop / wall_time if wall_time > 0 else float('inf'):.1f}x real time"
        return
    stop_time, distance = summary.end, summary.distance or 0.0
    yield (f"virtual chair: {distance:.2f} m in {stop_time:g} s, mean speed {distance / stop_time:.2f} m/s, "
           f"peak {e.peak_speed:.2f} m/s, final heading {math.degrees(e.heading):.1f} deg")
    for side, name in (("L", "left"), ("R", "right")):
        yield push_line(name, e.pushes[side], stop_time)
    if e.tracking is not None:
        yield (f"tracking error RMS(omega_wheel - omega*)/RMS(omega*): left {e.tracking['L']:.3%}, right "
               f"{e.tracking['R']:.3%} (paper: 0.9 %)")
    else:  # relative to a speed of 0: undefined
        yield f"tracking error: none to tell, the virtual wheels did not turn in {stop_time:g} s"
    yield (f"biofeedback: peak {e.biofeedback['L']:.2f} N.m left, {e.biofeedback['R']:.2f} N.m right")
    yield f"run time {wall_time:.2f} s, {stop_time / wall_time:.1f}x real time"
