"""Observers: what the execution records — in memory, streamed to a CSV or MAT file, or to a live view.

An observer is told the names and units of every output (``component.variable``) once, then sees the whole
output vector at every communication point ``k`` (time ``t_k``), and is closed at the end of the run, also
when the run fails — so a streamed file holds every sample up to the failure.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import MasterError
from wcfmi.results import Blocks, CsvWriter, MatWriter, Result


class Observer(Protocol):
    """Sees the outputs at each communication point (every method but :meth:`observe_block` is its own)."""

    per_step: bool = False
    """Whether it must be called between two steps, as they happen (a run then steps in Python, not in blocks of
    steps in C: :mod:`wcfmi.master.execution`); none here needs it."""

    offload: bool = False
    """Whether its work would stall a paced cycle (a few ms at once: the run summary measures its pushes every
    4096 points): a paced run then hands it the points on a worker thread (:class:`Offloaded`)."""

    def start(self, names: Sequence[str], units: Sequence[str], steps: int, *, types: Sequence[str] = ()) -> None:
        """The run records ``names`` (units and FMI types beside) and has ``steps`` steps (``steps + 1`` points).

        ``types`` as :data:`wcfmi.master.component.TYPES` (all Real if empty); String values are codes of
        :data:`wcfmi.results.STRINGS`.
        """

    def observe(self, k: int, t: float, values: NDArray[np.float64], *, final: bool = False) -> None:
        """The outputs at point ``k``, time ``t`` [s] (the array is reused: copy what you keep).

        ``final``: the point at which a component ended the run (:class:`~wcfmi.errors.Terminated`), at its own
        time; record it whatever the decimation, as fmpy does.
        """

    def observe_block(self, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        """The points ``k, k + 1, ...`` at ``times`` (one row of outputs each): as :meth:`observe` of each."""
        for i, t in enumerate(times.tolist()):
            self.observe(k + i, t, rows[i])

    def close(self) -> None:
        """The run has ended (or failed): write out what is left."""


class _Selecting(Observer):
    """Decimation and an optional selection of variables, shared by the recorders."""

    def __init__(self, decimation: int = 1, variables: Sequence[str] | None = None) -> None:
        if decimation < 1:
            raise MasterError(f"decimation = {decimation!r}: must be an integer >= 1")
        self.decimation = int(decimation)
        self.variables = None if variables is None else tuple(variables)
        self.names: tuple[str, ...] = ()
        self.units: tuple[str, ...] = ()
        self.types: tuple[str, ...] = ()
        self._take: NDArray[np.intp] | None = None

    def _select(self, names: Sequence[str], units: Sequence[str], types: Sequence[str]) -> None:
        types = tuple(types) or ("Real",) * len(names)
        if self.variables is None:
            self.names, self.units, self.types, self._take = tuple(names), tuple(units), types, None
            return
        index = {n: i for i, n in enumerate(names)}
        unknown = [v for v in self.variables if v not in index]
        if unknown:
            raise MasterError(f"cannot record {unknown}: the system's outputs are {list(names)}")
        self._take = np.array([index[v] for v in self.variables], dtype=np.intp)
        self.names, self.units = self.variables, tuple(units[index[v]] for v in self.variables)
        self.types = tuple(types[index[v]] for v in self.variables)

    def _row(self, t: float, values: NDArray[np.float64]) -> NDArray[np.float64]:
        picked = values if self._take is None else values[self._take]
        return np.concatenate(((t,), picked))


class Recorder(_Selecting):
    """Keep every ``decimation``-th point (``k % decimation == 0``) in memory; :meth:`result` gives them."""

    def start(self, names: Sequence[str], units: Sequence[str], steps: int, *, types: Sequence[str] = ()) -> None:
        """Allocate room for every recorded point."""
        self._select(names, units, types)
        self._rows = np.empty((steps // self.decimation + 2, len(self.names) + 1))  # + the point of an early end
        self._count = 0

    def observe(self, k: int, t: float, values: NDArray[np.float64], *, final: bool = False) -> None:
        """Copy the row of a recorded point."""
        if k % self.decimation == 0 or final:
            row = self._rows[self._count]
            row[0] = t
            row[1:] = values if self._take is None else values[self._take]
            self._count += 1

    def observe_block(self, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        """The points ``k, k + 1, ...`` at ``times`` (one row each), as :meth:`observe` of each."""
        keep = np.arange(k, k + len(times)) % self.decimation == 0
        picked = rows[keep] if self._take is None else rows[keep][:, self._take]
        n = len(picked)
        self._rows[self._count:self._count + n, 0] = times[keep]
        self._rows[self._count:self._count + n, 1:] = picked
        self._count += n

    def close(self) -> None:
        """Nothing to write."""

    def result(self) -> Result:
        """The points recorded so far."""
        rows = self._rows[: self._count]
        return Result.from_rows(rows[:, 0], self.names, rows[:, 1:], self.units, types=self.types)


class FileRecorder(_Selecting):
    """Stream every ``decimation``-th point to ``path`` (``.csv``, or ``.mat`` in the dsres layout) as the run goes.

    The rows are formatted and written in blocks of ``block`` rows on a writer thread
    (:class:`wcfmi.results.CsvWriter`, :class:`wcfmi.results.MatWriter`), so the stepping loop does no I/O and the
    memory held does not grow with the run. Each block wakes the writer, which then takes the GIL a few times from
    the stepping loop: 2048 rows (2 s at 1 kHz) keep those hand-overs to a few a second.
    """

    def __init__(self, path: str | Path, *, decimation: int = 1, variables: Sequence[str] | None = None,
                 block: int = 2048) -> None:
        super().__init__(decimation, variables)
        self.path = Path(path)
        if self.path.suffix.lower() not in (".csv", ".mat"):
            raise MasterError(f"{self.path}: results are written as .csv or .mat")
        self.block = block
        self._writer: CsvWriter | MatWriter | None = None

    def start(self, names: Sequence[str], units: Sequence[str], steps: int, *, types: Sequence[str] = ()) -> None:
        """Open the file and write its header."""
        self._select(names, units, types)
        kind = CsvWriter if self.path.suffix.lower() == ".csv" else MatWriter
        self._writer = kind(self.path, ("time", *self.names), ("s", *self.units), block=self.block,
                            types=("Real", *self.types))

    def observe(self, k: int, t: float, values: NDArray[np.float64], *, final: bool = False) -> None:
        """Append the row of a recorded point."""
        if (k % self.decimation == 0 or final) and self._writer is not None:
            self._writer.append(self._row(t, values))

    def observe_block(self, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        """The points ``k, k + 1, ...`` at ``times`` (one row each), as :meth:`observe` of each."""
        if self._writer is None:
            return
        if self.decimation > 1:
            keep = np.arange(k, k + len(times)) % self.decimation == 0
            times, rows = times[keep], rows[keep]
        picked = rows if self._take is None else rows[:, self._take]
        self._writer.append_rows(times, picked)

    def close(self) -> None:
        """Write the rest and close the file."""
        if self._writer is not None:
            self._writer.close()


class Stream(_Selecting):
    """Every point into a bounded ring that another thread drains (:meth:`take`): the live view's feed.

    The stepping loop never waits: :meth:`observe` copies the selected values and appends them (a C loop's
    block at once: :meth:`observe_block`); a full ring drops its oldest entries (:attr:`dropped`), so a reader
    that falls behind loses points of the stream, never of the other observers. ``deque.append`` and
    ``popleft`` are atomic under the GIL, so no lock.
    """

    def __init__(self, variables: Sequence[str] | None = None, *, capacity: int = 1 << 16) -> None:
        super().__init__(1, variables)
        self._ring: deque[tuple[float | NDArray[np.float64], NDArray[np.float64]]] = deque(maxlen=capacity)
        self.appended = 0
        self.taken = 0
        self.closed = False

    def start(self, names: Sequence[str], units: Sequence[str], steps: int, *, types: Sequence[str] = ()) -> None:
        """Select the variables (the names and units are then :attr:`names`, :attr:`units`)."""
        self._select(names, units, types)

    def observe(self, k: int, t: float, values: NDArray[np.float64], *, final: bool = False) -> None:
        """Append a copy of the point."""
        self._ring.append((t, values.copy() if self._take is None else values[self._take]))
        self.appended += 1

    def observe_block(self, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        """Append a copy of the points ``k``, ``k + 1``, ... (one row each) at once."""
        self._ring.append((times.copy(), rows.copy() if self._take is None else rows[:, self._take]))
        self.appended += len(times)

    def close(self) -> None:
        """Mark the stream ended (what is in the ring stays there to be taken)."""
        self.closed = True

    def take(self) -> NDArray[np.float64]:
        """Every point appended since the last call, oldest first, one row each: time, then the variables.

        Called from the reader's thread.
        """
        parts: list[NDArray[np.float64]] = []
        single: list[tuple[float, NDArray[np.float64]]] = []
        ring = self._ring
        while True:
            try:
                t, values = ring.popleft()
            except IndexError:
                break
            if values.ndim == 1:
                single.append((float(t), values))
                continue
            if single:
                parts.append(_rows(single))
                single = []
            parts.append(np.column_stack((t, values)))
        if single:
            parts.append(_rows(single))
        rows = np.concatenate(parts) if parts else np.empty((0, 1 + len(self.names)))
        self.taken += len(rows)
        return rows

    @property
    def dropped(self) -> int:
        """Points the ring let go before they were taken (entries still in the ring counted as one point)."""
        return max(0, self.appended - self.taken - len(self._ring))


class Offloaded(Observer):
    """Observers that see the points on a worker thread, in blocks of ``block`` rows: off a paced cycle's thread.

    The cycle copies each point into a block (:class:`wcfmi.results.Blocks`: buffers reused, the point's index
    beside its time); a full block goes to a worker thread, which waits for the cycle's sleep
    (:class:`wcfmi.pacing.IdleTurn`) and gives it to each observer's :meth:`~Observer.observe_block`. The run
    summary's push measurement (4 ms every 4096 points) stalled the 1 kHz cycle 4-7 ms each time it ran on the
    cycle's thread (issue 18). A final point is seen on the run's thread once the worker is done;
    :meth:`close` then closes the observers in their order and raises the first error one of them raised.
    """

    def __init__(self, observers: Sequence[Observer], *, block: int = 256) -> None:
        self.observers = list(observers)
        self.block = block
        self._blocks: _Handed | None = None

    def start(self, names: Sequence[str], units: Sequence[str], steps: int, *, types: Sequence[str] = ()) -> None:
        """Start the observers (on this thread: errors in their set-up come at once), then the worker."""
        for observer in self.observers:
            observer.start(names, units, steps, types=types)
        self._blocks = _Handed(self.observers, 2 + len(names), self.block)
        self._row = np.empty(2 + len(names))
        self._next = -1  # the index the next point must have to join the block

    def observe(self, k: int, t: float, values: NDArray[np.float64], *, final: bool = False) -> None:
        """Copy the point into the block (a final point is seen once the worker has seen every point before it)."""
        blocks = self._blocks
        if blocks is None:
            return
        if final:
            blocks.flush()
            for observer in self.observers:
                observer.observe(k, t, values, final=True)
            return
        if k != self._next:
            blocks.hand()  # a block's points have consecutive indices
        row = self._row
        row[0], row[1] = k, t
        row[2:] = values
        blocks.append(row)
        self._next = k + 1

    def observe_block(self, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        """The points ``k, k + 1, ...`` at ``times`` (one row each), as :meth:`observe` of each."""
        if self._blocks is None or not len(times):
            return
        if k != self._next:
            self._blocks.hand()
        indices = np.arange(k, k + len(times), dtype=np.float64)
        self._blocks.append_rows(indices, np.column_stack((times, rows)))
        self._next = k + len(times)

    def close(self) -> None:
        """Hand over the rest, wait for the worker, close the observers; raise a worker's error."""
        try:
            if self._blocks is not None:
                self._blocks.close()
        finally:
            for observer in self.observers:
                observer.close()


class _Handed(Blocks):
    """:class:`Offloaded`'s blocks: rows of index, time, outputs, seen by the observers on the worker."""

    def __init__(self, observers: Sequence[Observer], columns: int, block: int) -> None:
        self.observers = observers
        super().__init__(columns, block, "observers", failed="an observer failed on the observers' worker thread")

    def _write(self, block: NDArray[np.float64]) -> None:
        k, times, rows = int(block[0, 0]), block[:, 1], block[:, 2:]
        for observer in self.observers:
            observer.observe_block(k, times, rows)


def offloaded(observers: Sequence[Observer]) -> list[Observer]:
    """``observers`` with those marked :attr:`~Observer.offload` gathered into one :class:`Offloaded`.

    It takes the place of the first of them.
    """
    heavy = [o for o in observers if getattr(o, "offload", False)]
    if not heavy:
        return list(observers)
    at = observers.index(heavy[0])
    rest = [o for o in observers if o not in heavy]
    return [*rest[:at], Offloaded(heavy), *rest[at:]]


def _rows(points: list[tuple[float, NDArray[np.float64]]]) -> NDArray[np.float64]:
    rows = np.empty((len(points), 1 + len(points[0][1])))
    rows[:, 0] = [t for t, _ in points]
    rows[:, 1:] = np.stack([v for _, v in points])
    return rows


class CouplingWatch(Observer):
    """Warn, one line each, when a coupling diverges instead of letting the run end quietly.

    Parameters
    ----------
    limits
        ``component.variable`` -> largest magnitude [its unit] a sound run reaches; the first time one is passed,
        a warning names the variable, its value, unit and time, and the limit.
    tracking
        ``(follower, reference)`` -> largest tracking error RMS(follower − reference)/RMS(reference) [1] over the
        run (models.md §3); checked when the run ends, if RMS(reference) reached ``floor``.
    floor
        RMS of a reference [its unit] below which its tracking error is not judged (a run too short to have
        left its start-up transient).

    Variables the system does not have are left out, so one watch serves every variant. :attr:`warnings` keeps
    the lines (also logged at WARNING).
    """

    offload = True
    """Per point it is a few Python float operations: a paced run does them on the worker, in blocks."""

    def __init__(self, limits: Mapping[str, float] | None = None,
                 tracking: Mapping[tuple[str, str], float] | None = None, *, floor: float = 0.0) -> None:
        self.limits = dict(limits or {})
        self.floor = floor
        self.tracking = dict(tracking or {})
        self.warnings: list[str] = []

    def start(self, names: Sequence[str], units: Sequence[str], steps: int, *, types: Sequence[str] = ()) -> None:
        """Index the watched variables among the system's outputs."""
        index = {n: i for i, n in enumerate(names)}
        self._units = {n: units[index[n]] for n in self.limits if n in index}
        watched = [n for n in self.limits if n in index]
        self._names = watched
        self._at = [index[n] for n in watched]
        self._bound = [self.limits[n] for n in watched]  # inf once warned: each variable warns once
        self._pairs = [(a, b, index[a], index[b], limit) for (a, b), limit in self.tracking.items()
                       if a in index and b in index]
        self._sums = [[0.0, 0.0] for _ in self._pairs]
        self._count = 0
        self._span = [0.0, 0.0]

    def observe(self, k: int, t: float, values: NDArray[np.float64], *, final: bool = False) -> None:
        """Check the limits; add to the tracking sums (in Python floats: a few array elements, every step)."""
        if k == 0:
            self._span[0] = t
        self._span[1] = t
        for i, at in enumerate(self._at):
            if abs(values.item(at)) > self._bound[i]:
                self._past_limit(i, t, values.item(at))
        self._count += 1
        for sums, (_, _, a, b, _) in zip(self._sums, self._pairs, strict=True):
            follower, reference = values.item(a), values.item(b)
            sums[0] += (follower - reference) ** 2
            sums[1] += reference**2

    def observe_block(self, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        """The points ``k``, ``k + 1``, ... at once (the C loop's blocks), as :meth:`observe` one by one."""
        if not len(times):
            return
        if k == 0:
            self._span[0] = float(times[0])
        self._span[1] = float(times[-1])
        if self._at:
            past = np.abs(rows[:, self._at]) > np.array(self._bound)
            for i in np.flatnonzero(past.any(axis=0)).tolist():
                first = int(np.argmax(past[:, i]))
                self._past_limit(i, float(times[first]), float(rows[first, self._at[i]]))
        self._count += len(rows)
        for sums, (_, _, a, b, _) in zip(self._sums, self._pairs, strict=True):
            sums[0] += float(np.sum((rows[:, a] - rows[:, b]) ** 2))
            sums[1] += float(np.sum(rows[:, b] ** 2))

    def close(self) -> None:
        """Warn of every tracking error past its limit."""
        for (a, b, _, _, limit), (error, reference) in zip(self._pairs, self._sums, strict=True):
            if reference <= 0.0 or math.sqrt(reference / self._count) < self.floor:
                continue
            ratio = math.sqrt(error / reference)
            if ratio > limit:
                self._warn(f"coupling: {a} follows {b} with a tracking error of {ratio:.3%} over t = "
                           f"{self._span[0]:g}-{self._span[1]:g} s, past its limit {limit:.3%}: the coupling "
                           "diverges (the step or the coupling does not suit it)")

    def _past_limit(self, i: int, t: float, value: float) -> None:
        """Warn that watched variable ``i`` is past its limit at ``t``; it warns no more."""
        name, unit = self._names[i], self._units[self._names[i]]
        self._warn(f"coupling: {name} = {value:.6g} {unit} at t = {t:.6g} s is past its limit "
                   f"{self._bound[i]:g} {unit}: the coupling diverges")
        self._bound[i] = math.inf

    def _warn(self, line: str) -> None:
        self.warnings.append(line)
        logging.getLogger(__name__).warning("%s", line)
