"""Pacers: how fast a loop goes — as fast as possible, or real time scaled by a factor, counting the misses.

One policy for the master and the CAN drive. Deadlines are absolute, ``t_k = t0 + k h / factor`` from an integer
counter (never "sleep h after each step", which drifts). Sleeping straight to a deadline wakes ≈ 0.1 ms late
here; :class:`RealTime` sleeps to ``spin`` (200 µs) before it and spins the rest, ≈ 0.1 µs late at the median
(DESIGN.md, "The real drive over CAN"). A cycle that wakes more than ``tolerance`` after its deadline is a
*miss*; one more than a whole period late re-anchors the schedule, so a stall is not followed by a burst of
cycles (a drive must not get its SYNCs back to back). These machines stall for milliseconds now and then:
misses are counted (:meth:`RealTime.stats`), never assumed impossible. The spin holds the GIL, so the CAN
receive threads (and an in-process simulated drive) wait at most ``spin`` for it; yielding with
``time.sleep(0)`` instead costs ≈ 40 µs of lateness at the median here.

Examples
--------
>>> pacer = RealTime()
>>> pacer.start(0.002)
>>> for _ in range(3):
...     _ = pacer.wait()
>>> pacer.stats().cycles
3
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from wcfmi.errors import InputError


@dataclass(frozen=True)
class PacingStats:
    """Deadline statistics of a paced run; lateness in seconds after each cycle's deadline."""

    cycles: int
    misses: int
    lateness_median: float
    lateness_p99: float
    lateness_max: float

    @property
    def miss_rate(self) -> float:
        """Fraction of cycles that missed their deadline [1]."""
        return self.misses / self.cycles if self.cycles else 0.0

    def as_dict(self) -> dict[str, float]:
        """The figures for a run summary (miss rate as a fraction)."""
        return {"cycles": self.cycles, "misses": self.misses, "miss_rate": self.miss_rate,
                "lateness_median_s": self.lateness_median, "lateness_p99_s": self.lateness_p99,
                "lateness_max_s": self.lateness_max}


class Pacer(Protocol):
    """What a paced loop calls: :meth:`start` before the first cycle, :meth:`wait` after each."""

    def start(self, step: float) -> None:
        """The schedule starts now; cycles are ``step`` [s] of simulated time."""

    def wait(self) -> float:
        """The cycle has ended: wait for the next deadline; return how late it woke [s]."""


class AsFastAsPossible:
    """No waiting at all."""

    def start(self, step: float) -> None:
        """Nothing to prepare."""

    def wait(self) -> float:
        """Return at once."""
        return 0.0


class RealTime:
    """Real time scaled by ``factor`` (2.0: twice as fast as real time) on absolute deadlines, counting misses.

    Parameters
    ----------
    factor
        Simulated seconds per wall-clock second (> 0).
    spin
        How long before a deadline to stop sleeping and start spinning [s].
    tolerance
        Lateness beyond which a cycle counts as a miss [s]; default a tenth of the period.
    clock
        Monotonic clock in seconds.
    """

    def __init__(self, factor: float = 1.0, *, spin: float = 200e-6, tolerance: float | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        if not factor > 0.0:
            raise InputError(f"real-time factor = {factor!r}: must be > 0 (simulated seconds per wall-clock second)")
        self.factor, self.spin = float(factor), float(spin)
        self._tolerance = tolerance
        self._clock = clock
        self.period = 0.0
        self.tolerance = 0.0
        self._t0 = 0.0
        self._k = 0
        self._lateness: list[float] = []
        self._misses = 0

    def start(self, step: float) -> None:
        """Take the wall clock's origin; the period is ``step / factor`` [s]; the statistics start afresh."""
        self.period = step / self.factor
        self.tolerance = self.period / 10 if self._tolerance is None else self._tolerance
        self._t0 = self._clock()
        self._k = 0
        self._lateness = []
        self._misses = 0

    def wait(self) -> float:
        """Sleep, then spin, to the next deadline; return how late it woke [s] (a miss beyond ``tolerance``)."""
        clock = self._clock
        self._k += 1
        deadline = self._t0 + self._k * self.period
        remaining = deadline - clock()
        if remaining > self.spin:
            time.sleep(remaining - self.spin)
        while clock() < deadline:
            pass
        late = clock() - deadline
        self._lateness.append(late)
        if late > self.tolerance:
            self._misses += 1
        if late > self.period:
            self._t0 += (late // self.period) * self.period
        return late

    @property
    def misses(self) -> int:
        """Cycles late beyond ``tolerance`` since :meth:`start` (cheap: read by the live view as the run goes)."""
        return self._misses

    def stats(self) -> PacingStats:
        """Statistics over the cycles since :meth:`start`."""
        late = np.asarray(self._lateness) if self._lateness else np.zeros(1)
        return PacingStats(len(self._lateness), self._misses, float(np.median(late)),
                           float(np.percentile(late, 99)), float(late.max()))
