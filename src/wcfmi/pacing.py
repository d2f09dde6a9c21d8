"""Pacers: how fast a loop goes — as fast as possible, or real time scaled by a factor, counting the misses.

One policy for the master and the CAN drive. Deadlines are absolute, ``t_k = t0 + k h / factor`` from an integer
counter (never "sleep h after each step", which drifts). Sleeping straight to a deadline wakes ≈ 0.1 ms late
here; :class:`RealTime` sleeps to ``spin`` (200 µs) before it and spins the rest (the hybrid wait), ≈ 0.1 µs
late at the median (architecture.md, "The real drive over CAN"). The spin holds the GIL, so the CAN receive threads
(and an in-process simulated drive) wait at most ``spin`` for it.

Statistics (:class:`Lateness`) are incremental: a fixed-bin histogram of each cycle's lateness after its
deadline, so memory stays flat over any run, p99 comes from the bins and the histogram file
(:meth:`Lateness.write_csv`) is those bins. A cycle is *late* past ``threshold`` (0.2 ms by default).

Stalls: a cycle that wakes more than a whole period after its deadline is a *stall*; the deadlines it passed
are dropped (policy "drop", no catch-up): the schedule keeps its grid ``t0 + k h / factor`` and its origin,
the next cycle waits for the next deadline on it, and the dropped deadlines are counted, so simulated time is
``dropped · h`` behind the wall clock and the summary says so (:meth:`Lateness.stall_line`). Catching up would
send a drive its SYNCs back to back; its velocity loop would see a burst of cycles of zero length.

Background threads and the GIL: a Python thread that holds the GIL when the cycle wakes (or asks for it while
the cycle runs) costs the cycle up to a switch interval each time, and both wait for the other to be scheduled.
The results writer, the CAN log's writer and the summary's worker therefore take their turn while the cycle
sleeps: each waits on an :class:`IdleTurn` before a piece of work, and :meth:`RealTime.wait` gives the turns
just before it sleeps (when at least :data:`IDLE_TURN` of sleep is ahead). Outside a paced run a turn is at once.

Real-time hygiene (:func:`apply_hygiene`, ``RealTime(hygiene=True)``): SCHED_FIFO priority (the process' other
Python threads one below: they hold the GIL the cycle needs; the background ones lower still), memory locked
(mlockall), the cycle's thread pinned to one CPU, garbage collection frozen and disabled for the run, a short GIL
switch interval; each applied where the OS permits, and :attr:`Hygiene.line` says what was and why not.

Examples
--------
>>> pacer = RealTime()
>>> pacer.start(0.002)
>>> for _ in range(3):
...     _ = pacer.wait()
>>> pacer.stats().cycles
3
>>> pacer.lateness.summary_line().startswith("real time: ")
True
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import gc
import gzip
import logging
import math
import os
import queue
import re
import sys
import threading
import time
from array import array
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from wcfmi.errors import InputError

logger = logging.getLogger(__name__)

LATE_THRESHOLD = 2e-4
"""Lateness past which a cycle counts as late [s] (the summary line's default)."""

RT_PRIORITY = 80
"""SCHED_FIFO priority of the cycle's thread (cyclictest's ``-p 80``)."""

SWITCH_INTERVAL = 1e-4
"""GIL switch interval during a paced run [s]: a thread holding the GIL gives it to the waking cycle this soon
(Python's default 5 ms is five periods at 1 kHz)."""

SUMMARY_RE = re.compile(r"^real time: (?P<late>\d+) of (?P<steps>\d+) steps late by more than "
                        r"(?P<threshold>[0-9.]+) ms \((?P<percent>[0-9.]+) %\), p99 (?P<p99>[0-9.]+) ms, "
                        r"max (?P<max>[0-9.]+) ms, longest stall (?P<stall>[0-9.]+) ms$")
"""The summary line of every paced run (:meth:`Lateness.summary_line`), for scripts that read it."""

BACKGROUND_PRIORITY = 10
"""SCHED_FIFO priority of a paced run's background threads (:func:`apply_hygiene`'s ``background``)."""

IDLE_TURN = 3e-4
"""Sleep ahead of the cycle [s] past which it gives the background threads their turn (:class:`IdleTurn`)."""

_FINE, _FINE_BINS = 5e-6, 2000     # 5 µs bins up to 10 ms
_COARSE, _COARSE_BINS = 1e-3, 990  # then 1 ms bins up to 1 s, then one overflow bin
_FINE_END = _FINE * _FINE_BINS


def _bin(late: float) -> int:
    if late < _FINE_END:
        return int(late / _FINE) if late > 0.0 else 0
    return min(_FINE_BINS + int((late - _FINE_END) / _COARSE), _FINE_BINS + _COARSE_BINS)


def _edges(i: int) -> tuple[float, float]:
    """Lower and upper edge of bin ``i`` [s] (the last bin is open: upper edge inf)."""
    if i < _FINE_BINS:
        return i * _FINE, (i + 1) * _FINE
    j = i - _FINE_BINS
    return _FINE_END + j * _COARSE, (_FINE_END + (j + 1) * _COARSE if j < _COARSE_BINS else math.inf)


class Lateness:
    """Incremental lateness statistics of a paced loop: fixed bins, counts and extremes, no per-cycle list.

    Parameters
    ----------
    threshold
        Lateness past which a cycle is late [s].
    period
        The loop's period [s]: a cycle later than that is a stall.
    """

    def __init__(self, threshold: float = LATE_THRESHOLD, period: float = 1e-3) -> None:
        self.threshold, self.period = float(threshold), float(period)
        self.bins = array("Q", bytes(8 * (_FINE_BINS + _COARSE_BINS + 1)))
        self.cycles = self.late = self.stalls = self.dropped = 0
        self.max = self.longest_stall = self.total = 0.0

    def add(self, late: float) -> None:
        """Count one cycle that woke ``late`` [s] after its deadline."""
        self.bins[_bin(late)] += 1
        self.cycles += 1
        self.total += late
        if late > self.threshold:
            self.late += 1
        if late > self.max:
            self.max = late
        if late > self.period:
            self.stalls += 1
            if late > self.longest_stall:
                self.longest_stall = late

    def quantile(self, q: float) -> float:
        """The ``q`` quantile of the lateness [s]: the upper edge of the bin it falls in (5 µs below 10 ms)."""
        if not self.cycles:
            return 0.0
        rank = math.ceil(q * self.cycles)
        seen = 0
        for i, n in enumerate(self.bins):
            seen += n
            if n and seen >= rank:
                return min(_edges(i)[1], self.max)
        return self.max

    @property
    def late_fraction(self) -> float:
        """Fraction of cycles late past :attr:`threshold` [1]."""
        return self.late / self.cycles if self.cycles else 0.0

    def summary_line(self) -> str:
        """``real time: K of N steps late by more than T ms (P %), p99 X ms, max Y ms, longest stall Z ms``."""
        return (f"real time: {self.late} of {self.cycles} steps late by more than {self.threshold * 1e3:g} ms "
                f"({100 * self.late_fraction:.2f} %), p99 {self.quantile(0.99) * 1e3:.3f} ms, "
                f"max {self.max * 1e3:.3f} ms, longest stall {self.longest_stall * 1e3:.3f} ms")

    def stall_line(self) -> str | None:
        """What the stalls cost (``None`` without any): their count, the deadlines dropped, time behind."""
        if not self.stalls:
            return None
        return (f"real time: {self.stalls} stall(s) over one period ({self.period * 1e3:g} ms), longest "
                f"{self.longest_stall * 1e3:.1f} ms: {self.dropped} deadline(s) dropped (no catch-up), the run ends "
                f"{self.dropped * self.period * 1e3:.1f} ms later on the wall clock")

    def write_csv(self, path: str | Path) -> Path:
        """The histogram's non-empty bins: ``from_ms,to_ms,steps`` (the last bin open: ``to_ms`` inf)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        lines = ["from_ms,to_ms,steps"]
        for i, n in enumerate(self.bins):
            if n:
                low, high = _edges(i)
                lines.append(f"{low * 1e3:.3f},{high * 1e3:.3f},{n}")
        path.write_text("\n".join(lines) + "\n")
        return path


@dataclass(frozen=True)
class PacingStats:
    """Deadline statistics of a paced run; lateness in seconds after each cycle's deadline."""

    cycles: int
    misses: int
    lateness_median: float
    lateness_p99: float
    lateness_max: float
    stalls: int = 0
    dropped: int = 0
    longest_stall: float = 0.0

    @property
    def miss_rate(self) -> float:
        """Fraction of cycles that missed their deadline [1]."""
        return self.misses / self.cycles if self.cycles else 0.0

    def as_dict(self) -> dict[str, float]:
        """The figures for a run summary (miss rate as a fraction)."""
        return {"cycles": self.cycles, "misses": self.misses, "miss_rate": self.miss_rate,
                "lateness_median_s": self.lateness_median, "lateness_p99_s": self.lateness_p99,
                "lateness_max_s": self.lateness_max, "stalls": self.stalls, "dropped": self.dropped,
                "longest_stall_s": self.longest_stall}


class Pacer(Protocol):
    """What a paced loop calls: :meth:`prepare`, :meth:`start` before the first cycle, :meth:`wait` after each.

    :meth:`prepare` comes before the components initialize (a drive enabled there waits for the first step).
    """

    def prepare(self) -> None:
        """Get ready where it takes long, before the components initialize (:meth:`RealTime.prepare`)."""

    def start(self, step: float) -> None:
        """The schedule starts now; cycles are ``step`` [s] of simulated time."""

    def wait(self) -> float:
        """The cycle has ended: wait for the next deadline; return how late it woke [s]."""


class AsFastAsPossible:
    """No waiting at all."""

    def prepare(self) -> None:
        """Nothing to prepare."""

    def start(self, step: float) -> None:
        """Nothing to start."""

    def wait(self) -> float:
        """Return at once."""
        return 0.0


# --- background threads' turns ----------------------------------------------------------------------------------

class IdleTurn:
    """A background thread's turn at the GIL while a paced cycle sleeps (module docstring); :func:`idle_turn`."""

    def __init__(self, native_id: int | None) -> None:
        self._turns: queue.SimpleQueue[None] = queue.SimpleQueue()
        self.waiting = False
        self.native_id = native_id
        """The background thread's native id (set it once the thread has started)."""

    def wait(self, timeout: float = 0.05) -> None:
        """Return when a paced cycle next goes to sleep, at the latest after ``timeout`` [s].

        At once if no cycle slept in the last ``timeout`` (none runs: an unpaced run's writers never wait).
        """
        if time.perf_counter() - _asleep[0] > timeout:
            return
        while not self._turns.empty():  # a turn given after the last wait had timed out: stale
            self._turns.get_nowait()
        self.waiting = True
        try:
            self._turns.get(timeout=timeout)
        except queue.Empty:
            pass
        finally:
            self.waiting = False

    def give(self) -> None:
        """The cycle is going to sleep: this thread's turn, if it waits for one (one C call: no lock)."""
        if self.waiting:
            self.waiting = False
            self._turns.put(None)

    def close(self) -> None:
        """No more turns for this thread."""
        with contextlib.suppress(ValueError):
            _turns.remove(self)


_turns: list[IdleTurn] = []
_asleep = [-math.inf]  # when a paced cycle last went to sleep (time.perf_counter) [s]


def idle_turn(thread: threading.Thread) -> IdleTurn:
    """A background thread's :class:`IdleTurn`, made before it starts (close it when the thread ends).

    The thread is then one of the :func:`background_threads` (a low real-time priority in a paced run).
    """
    turn = IdleTurn(thread.native_id)
    _turns.append(turn)
    return turn


# --- real-time hygiene ---------------------------------------------------------------------------------------

_MCL_CURRENT, _MCL_FUTURE = 1, 2


@dataclass
class Hygiene:
    """What :func:`apply_hygiene` applied and what it could not (with why); :meth:`undo` puts it back."""

    applied: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)
    _undo: list[Callable[[], None]] = field(default_factory=list, repr=False)

    @property
    def line(self) -> str:
        """One line: ``real-time hygiene: applied A, B; not applied: C (why)``."""
        text = "real-time hygiene: applied " + (", ".join(self.applied) or "nothing")
        return text + ("; not applied: " + ", ".join(self.refused) if self.refused else "")

    def undo(self) -> None:
        """Undo what was applied, last first (idempotent)."""
        while self._undo:
            try:
                self._undo.pop()()
            except OSError as err:
                logger.warning("real-time hygiene: could not undo: %s", err)


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    return ctypes.CDLL(name, use_errno=True) if name else None


def _others_priority(done: Hygiene, tids: Sequence[int], priority: int) -> None:
    """SCHED_FIFO ``priority`` for the threads ``tids`` (one entry in the report for all of them)."""
    raised: list[tuple[int, int, os.sched_param]] = []
    for tid in tids:
        try:
            policy, param = os.sched_getscheduler(tid), os.sched_getparam(tid)
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as err:
            done.refused.append(f"SCHED_FIFO {priority} for thread {tid} ({err.strerror})")
            continue
        raised.append((tid, policy, param))
    if not raised:
        return
    done.applied.append(f"SCHED_FIFO {priority} for {len(raised)} other thread(s)")

    def undo() -> None:
        for tid, policy, param in raised:
            with contextlib.suppress(ProcessLookupError):  # the thread has ended
                os.sched_setscheduler(tid, policy, param)
    done._undo.append(undo)


def background_threads() -> list[int]:
    """Native ids of the threads that take :class:`IdleTurn` s (results and CAN log writers, observers' worker)."""
    return [turn.native_id for turn in _turns if turn.native_id is not None]


def other_threads() -> list[int]:
    """Native ids of this process' other Python threads but the background ones (CAN receive, live view...)."""
    this, background = threading.current_thread(), set(background_threads())
    return [t.native_id for t in threading.enumerate()
            if t is not this and t.native_id and t.native_id not in background]


def apply_hygiene(*, priority: int = RT_PRIORITY, cpu: int | None = -1, lock_memory: bool = True,
                  freeze_gc: bool = True, switch_interval: float = SWITCH_INTERVAL,
                  others: Sequence[int] = (), background: Sequence[int] = ()) -> Hygiene:
    """Prepare the calling thread for a paced loop, as far as the OS permits; report what was done.

    Parameters
    ----------
    priority
        SCHED_FIFO priority of the calling thread (0: leave the scheduler alone).
    cpu
        CPU to pin the calling thread to (-1: the last one it may run on; ``None``: no pinning).
    lock_memory
        ``mlockall(MCL_CURRENT | MCL_FUTURE)``: no page fault in the loop.
    freeze_gc
        ``gc.freeze()`` then ``gc.disable()``: no collection pause (a full one walks every object: 50 ms measured
        on a loaded 2-core machine). A paced drive run leaves no cyclic garbage (0 objects after 5 s), so
        nothing piles up while it is off.
    switch_interval
        GIL switch interval [s] for the run (:data:`SWITCH_INTERVAL`).
    others
        Native ids of the process' other Python threads (:func:`other_threads`): SCHED_FIFO ``priority - 1``.
        The cycle waits for them: for the CAN receive thread's feedback, and for the GIL whenever one of them
        holds it (a normal thread preempted by another process while holding it stalled the cycle 10-50 ms on
        a loaded machine). Their CPU is left free.
    background
        Native ids of the background threads (:func:`background_threads`): SCHED_FIFO :data:`BACKGROUND_PRIORITY`,
        above every normal process (none deschedules them while they hold the GIL) but below the cycle and the
        threads it waits for: a results writer formatting 2048 rows at the receive thread's priority kept it
        from the drive's answers for 3-5 ms (SCHED_FIFO does not preempt within a priority), 50 steps late.
    """
    done = Hygiene()
    linux = sys.platform.startswith("linux")
    if priority:
        if linux and hasattr(os, "sched_setscheduler"):
            try:
                policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
                done.applied.append(f"SCHED_FIFO {priority}")
                done._undo.append(lambda: os.sched_setscheduler(0, policy, param))
            except OSError as err:
                done.refused.append(f"SCHED_FIFO {priority} ({err.strerror}: needs CAP_SYS_NICE or an rtprio limit)")
            _others_priority(done, others, priority - 1)
            _others_priority(done, background, min(BACKGROUND_PRIORITY, priority - 1))
        else:
            done.refused.append(f"SCHED_FIFO (not on {sys.platform})")
    if lock_memory:
        libc = _libc() if linux else None
        if libc is None:
            done.refused.append(f"mlockall (not on {sys.platform})")
        elif libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            done.applied.append("mlockall")
            done._undo.append(libc.munlockall)
        else:
            done.refused.append(f"mlockall ({os.strerror(ctypes.get_errno())}: needs CAP_IPC_LOCK or a memlock "
                                "limit)")
    if cpu is not None:
        if hasattr(os, "sched_setaffinity"):
            allowed = sorted(os.sched_getaffinity(0))
            chosen = allowed[-1] if cpu == -1 else cpu
            try:
                os.sched_setaffinity(0, {chosen})
                done.applied.append(f"CPU {chosen}")
                done._undo.append(lambda: os.sched_setaffinity(0, allowed))
            except OSError as err:
                done.refused.append(f"CPU {chosen} ({err.strerror})")
        else:
            done.refused.append(f"CPU affinity (not on {sys.platform})")
    if freeze_gc:
        enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        done.applied.append("gc frozen")

        def thaw() -> None:
            gc.unfreeze()
            if enabled:
                gc.enable()
        done._undo.append(thaw)
    if switch_interval:
        previous = sys.getswitchinterval()
        sys.setswitchinterval(switch_interval)
        done.applied.append(f"GIL switch {switch_interval * 1e3:g} ms")
        done._undo.append(lambda: sys.setswitchinterval(previous))
    return done


# --- the real-time pacer ---------------------------------------------------------------------------------------

class RealTime:
    """Real time scaled by ``factor`` (2.0: twice as fast as real time) on absolute deadlines, counting misses.

    Parameters
    ----------
    factor
        Simulated seconds per wall-clock second (> 0).
    spin
        How long before a deadline to stop sleeping and start spinning [s] (0: sleep only, as cyclictest); at
        most a quarter of the period (a fast loop would otherwise spin all the time, at real-time priority,
        until the kernel throttled every real-time thread on its CPU).
    tolerance
        Lateness beyond which a cycle counts as a miss (late) [s]; default :data:`LATE_THRESHOLD`.
    hygiene
        Apply :func:`apply_hygiene` in :meth:`start` (undone by :meth:`finish`); ``False`` leaves the process
        as it is.
    clock
        Monotonic clock in seconds.
    """

    def __init__(self, factor: float = 1.0, *, spin: float = 200e-6, tolerance: float | None = None,
                 hygiene: bool = False, clock: Callable[[], float] = time.perf_counter) -> None:
        if not factor > 0.0:
            raise InputError(f"real-time factor = {factor!r}: must be > 0 (simulated seconds per wall-clock second)")
        if tolerance is not None and not tolerance > 0.0:
            raise InputError(f"late threshold = {tolerance!r} s: must be > 0 s (0.0002 for 0.2 ms)")
        self.factor, self.spin = float(factor), float(spin)
        self._spin = self.spin
        self._tolerance = tolerance
        self._hygiene = hygiene
        self._clock = clock
        self.period = 0.0
        self.tolerance = 0.0
        self._t0 = 0.0
        self._k = 0
        self.lateness = Lateness()
        self.applied: Hygiene | None = None
        """What :meth:`start` applied, both parts (kept after :meth:`finish` undid them, for the report)."""
        self._memory: Hygiene | None = None
        self._scheduling: Hygiene | None = None

    def prepare(self) -> None:
        """The memory part of the hygiene now, before the components initialize (idempotent till :meth:`finish`).

        A full garbage collection and ``mlockall`` took 100-350 ms on a loaded machine: done in :meth:`start`,
        between a drive's enable and the first step, they left the drives that long without the master's
        heartbeat, and their heartbeat consumer (100 ms) stopped them at t = 0. The scheduling part (priorities,
        CPU, switch interval) stays in :meth:`start`, for the threads the components start meanwhile (CAN
        receive, CAN log, results writer).
        """
        if self._hygiene and self._memory is None:
            self._memory = apply_hygiene(priority=0, cpu=None, switch_interval=0.0)

    def start(self, step: float) -> None:
        """Take the wall clock's origin; the period is ``step / factor`` [s]; the statistics start afresh."""
        self.period = step / self.factor
        self._spin = min(self.spin, self.period / 4)  # never a loop that only spins, at real-time priority
        self.tolerance = LATE_THRESHOLD if self._tolerance is None else self._tolerance
        self.lateness = Lateness(self.tolerance, self.period)
        if self._hygiene:
            if self._scheduling is not None:
                self._scheduling.undo()
            self.prepare()
            self._scheduling = apply_hygiene(lock_memory=False, freeze_gc=False, others=other_threads(),
                                             background=background_threads())
            parts = (self._scheduling, *([self._memory] if self._memory is not None else []))
            self.applied = Hygiene([item for part in parts for item in part.applied],
                                   [item for part in parts for item in part.refused])
            if self._spin > 0:
                self.applied.applied.append(f"hybrid wait (sleep, then spin {self._spin * 1e3:.3g} ms)")
            logger.info("%s", self.applied.line)
        self._t0 = self._clock()
        self._k = 0

    def finish(self) -> None:
        """Undo the real-time hygiene of :meth:`prepare` and :meth:`start` (idempotent; the statistics stay)."""
        for part in (self._scheduling, self._memory):
            if part is not None:
                part.undo()
        self._scheduling = self._memory = None

    def wait(self) -> float:
        """Sleep, then spin, to the next deadline; return how late it woke [s] (a miss beyond ``tolerance``).

        A wake-up past a whole period is a stall: the deadlines it passed are dropped and counted, the grid
        kept (the module's docstring).
        """
        clock = self._clock
        self._k += 1
        deadline = self._t0 + self._k * self.period
        remaining = deadline - clock()
        if remaining > self._spin:
            if remaining > self._spin + IDLE_TURN:
                _asleep[0] = time.perf_counter()
                for turn in _turns:
                    turn.give()
            time.sleep(remaining - self._spin)
        while clock() < deadline:
            pass
        late = clock() - deadline
        stats = self.lateness
        stats.add(late)
        if late > self.period:
            dropped = int(late // self.period)
            self._k += dropped
            stats.dropped += dropped
        return late

    @property
    def misses(self) -> int:
        """Cycles late beyond ``tolerance`` since :meth:`start` (cheap: read by the live view as the run goes)."""
        return self.lateness.late

    def stats(self) -> PacingStats:
        """Statistics over the cycles since :meth:`start`."""
        s = self.lateness
        return PacingStats(s.cycles, s.late, s.quantile(0.5), s.quantile(0.99), s.max, s.stalls, s.dropped,
                           s.longest_stall)

    def summary_lines(self) -> list[str]:
        """The summary line (:data:`SUMMARY_RE`), then the stalls' cost when there were any."""
        stall = self.lateness.stall_line()
        return [self.lateness.summary_line(), *([stall] if stall else [])]


_PREEMPT_CONFIG = (("CONFIG_PREEMPT_RT=y", "rt"), ("CONFIG_PREEMPT_NONE=y", "none"),
                   ("CONFIG_PREEMPT_VOLUNTARY=y", "voluntary"), ("CONFIG_PREEMPT_LAZY=y", "lazy"),
                   ("CONFIG_PREEMPT=y", "full"))


def kernel_preemption(root: Path = Path("/")) -> str | None:
    """The running Linux kernel's preemption model: ``rt``, ``full``, ``lazy``, ``voluntary`` or ``none``.

    ``None`` where it cannot be told (not Linux, no readable source). Read from, in turn: ``/sys/kernel/realtime``
    (PREEMPT_RT), the dynamic model in debugfs (``sched/preempt``, the chosen one in parentheses), ``preempt=`` on
    the kernel's command line, then the build configuration (``/proc/config.gz``, ``/boot/config-RELEASE``). Under
    ``none`` a real-time thread that wakes waits for the task on its CPU to leave kernel code (ms under I/O-heavy
    load: compilers, page faults), whatever its priority.
    """
    def read(path: str) -> str:
        try:
            return (root / path).read_text()
        except (OSError, UnicodeDecodeError):
            return ""

    if read("sys/kernel/realtime").strip() == "1":
        return "rt"
    chosen = re.search(r"\((\w+)\)", read("sys/kernel/debug/sched/preempt"))
    if chosen:
        return chosen.group(1)
    given = re.search(r"(?:^|\s)preempt=(\w+)", read("proc/cmdline"))
    if given:
        return given.group(1)
    config = read(f"boot/config-{os.uname().release}") if hasattr(os, "uname") else ""
    if not config:
        with contextlib.suppress(OSError, EOFError):
            config = gzip.decompress((root / "proc/config.gz").read_bytes()).decode(errors="replace")
    for line, model in _PREEMPT_CONFIG:
        if re.search(rf"^{line}$", config, re.MULTILINE):
            return model
    return None


def preemption_line(model: str | None) -> str:
    """What :func:`kernel_preemption` means for a paced run, in one line."""
    if model in ("rt", "full"):
        return f"kernel preemption: {model}: a real-time thread preempts kernel code at once"
    if model is None:
        return "kernel preemption: unknown (not Linux, or no kernel configuration readable)"
    return (f"kernel preemption: {model}: a real-time thread that wakes waits for the task on its CPU to leave kernel "
            "code (ms under I/O-heavy load); boot with preempt=full, or a PREEMPT_RT kernel, for a HIL rig")


def measure_wakeup(period: float = 1e-3, cycles: int = 10_000, *, spin: float = 0.0, hygiene: bool = True,
                   threshold: float = LATE_THRESHOLD) -> tuple[Lateness, Hygiene | None]:
    """The machine's wake-up latency at ``period`` [s] over ``cycles`` empty cycles (``wcfmi rt-check``).

    With ``spin = 0`` each cycle sleeps straight to its absolute deadline, as ``cyclictest -m -p 80 -i 1000``
    does (its latency is this lateness); with the pacer's spin it is what a paced run's loop gets.
    """
    if not (period > 0 and math.isfinite(period)):
        raise InputError(f"period = {period!r} s: must be a finite time > 0 s (0.001 for 1 kHz)")
    if cycles < 1:
        raise InputError(f"cycles = {cycles!r}: must be an integer >= 1")
    pacer = RealTime(spin=spin, tolerance=threshold, hygiene=hygiene)
    pacer.start(period)
    try:
        for _ in range(cycles):
            pacer.wait()
    finally:
        pacer.finish()
    return pacer.lateness, pacer.applied
