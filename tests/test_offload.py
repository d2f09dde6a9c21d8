"""Work off a paced cycle's thread (issue 18): observers on a worker, background threads' turns and priority.

On a quiet machine the run summary's push measurement, every 4096 points on the cycle's thread, stalled the 1 kHz
cycle 4-7 ms each time; a results writer formatting a block at the CAN receive thread's priority kept the drive's
answers from the cycle for 3-5 ms. These tests hold the structure that removes both (no test here is timed).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Sequence

import numpy as np
import pytest
from numpy.typing import NDArray

import wcfmi.pacing as pacing
from wcfmi import ergometer
from wcfmi.demo import Summary
from wcfmi.errors import RecordingError
from wcfmi.master import Execution
from wcfmi.master.component import Component
from wcfmi.master.observers import Offloaded, Recorder, offloaded
from wcfmi.models.biofeedback import fef, mef, tangential_force, total_force
from wcfmi.models.propulsion.pushes import _percent, _tangential_force, _total_force
from wcfmi.pacing import RealTime, apply_hygiene, background_threads, idle_turn


class Seen:
    """An observer that keeps every point it is shown, the final flag and the threads it was called on."""

    per_step, offload = False, True

    def __init__(self, fail_at: int | None = None) -> None:
        self.points: list[tuple[int, float, tuple[float, ...], bool]] = []
        self.threads: set[int] = set()
        self.closed = False
        self.fail_at = fail_at

    def start(self, names: Sequence[str], units: Sequence[str], steps: int, *, types: Sequence[str] = ()) -> None:
        self.names = list(names)

    def observe(self, k: int, t: float, values: NDArray[np.float64], *, final: bool = False) -> None:
        self.threads.add(threading.get_ident())
        if k == self.fail_at:
            raise RuntimeError(f"observer failed at point {k}")
        self.points.append((k, t, tuple(values.tolist()), final))

    def observe_block(self, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        for i, t in enumerate(times.tolist()):
            self.observe(k + i, t, rows[i])

    def close(self) -> None:
        self.closed = True


class Ramp(Component):
    """y = t at the end of each step."""

    name, input_names, input_units, input_types = "ramp", (), (), ()
    output_names, output_units, output_types = ("y",), ("s",), ("Real",)

    def __init__(self) -> None:
        self.inputs, self.outputs = np.zeros(0), np.zeros(1)

    def enter_initialization(self, start_time: float) -> None:
        self.outputs[0] = start_time

    def exit_initialization(self) -> None:
        """Nothing to do."""

    def do_step(self, time: float, step: float) -> None:
        self.outputs[0] = time + step

    def close(self) -> None:
        """Nothing to close."""


def test_offloaded_observers_see_every_point_a_direct_one_sees_on_another_thread() -> None:
    direct, handed = Seen(), Seen()
    off = Offloaded([handed], block=7)
    names = ["a", "b"]
    for o in (direct, off):
        o.start(names, ["1", "1"], 40)
    for k in range(30):
        for o in (direct, off):
            o.observe(k, 0.1 * k, np.array([k, -k], dtype=float))
    rows = np.arange(20, dtype=float).reshape(10, 2)
    for o in (direct, off):
        o.observe_block(30, 0.1 * np.arange(30, 40), rows)  # a block after single points
        o.observe(40, 3.95, np.array([1.0, 2.0]), final=True)
        o.close()
    assert handed.points == direct.points and handed.points[-1] == (40, 3.95, (1.0, 2.0), True)
    assert handed.closed
    assert len(handed.threads) == 2 and threading.get_ident() in handed.threads  # the worker's, the final point's


def test_an_error_on_the_worker_fails_the_run_and_every_observer_is_still_closed() -> None:
    failing, other = Seen(fail_at=3), Seen()
    off = Offloaded([failing, other], block=4)
    off.start(["a"], ["1"], 1000)
    with pytest.raises(RecordingError, match="observer failed on the observers' worker thread: observer failed at"
                                             " point 3"):
        try:
            for k in range(1000):  # a later hand-over raises it, as a failed results file does
                off.observe(k, float(k), np.array([float(k)]))
        finally:
            off.close()
    assert failing.closed and other.closed


def test_a_paced_run_hands_the_marked_observers_to_a_worker_and_keeps_the_rest_inline() -> None:
    seen, recorder = Seen(), Recorder()
    assert [type(o) for o in offloaded([recorder, seen])] == [Recorder, Offloaded]
    with Execution([Ramp()], [], step=0.01) as execution:
        execution.run(0.2, observers=[seen, recorder], pacer=RealTime(factor=50.0))
    assert threading.get_ident() not in seen.threads
    assert [k for k, *_ in seen.points] == list(range(21))
    assert np.array_equal(recorder.result()["ramp.y"], [p[2][0] for p in seen.points])


def test_the_summary_of_a_paced_run_is_the_unpaced_ones() -> None:
    """The ergometer's summary measured on the worker equals the one measured inline, push for push."""
    run = ergometer.run(stop_time=6.0)
    names = [n for n in run.result.names if n != "time"]
    rows = np.column_stack([run.result[n] for n in names])
    inline, handed = Summary(), Summary()
    off = Offloaded([handed], block=256)
    for o in (inline, off):
        o.start(names, [""] * len(names), len(rows) - 1)
    for k, row in enumerate(rows):
        for o in (inline, off):
            o.observe(k, float(run.result["time"][k]), row)
    off.close()
    a, b = inline.result(), handed.result()
    assert a.ergometer is not None and b.ergometer is not None
    for side in ("L", "R"):
        table = a.ergometer.pushes[side].table
        assert len(table) >= 5 and table.tobytes() == b.ergometer.pushes[side].table.tobytes()
    assert a.distance == b.distance and a.points == b.points


def test_a_turn_is_at_once_without_a_paced_cycle_and_in_the_cycles_sleep_with_one() -> None:
    thread = threading.current_thread()
    turn = idle_turn(thread)
    try:
        pacing._asleep[0] = -float("inf")
        started = time.perf_counter()
        turn.wait(timeout=5.0)
        assert time.perf_counter() - started < 1.0  # no cycle: the writers never wait
        assert thread.native_id in background_threads()

        given: list[float] = []
        stop = threading.Event()

        def cycle() -> None:
            pacer = RealTime(spin=0.0)  # 5 ms cycles that sleep almost all of it
            pacer.start(0.005)
            while not stop.is_set():
                pacer.wait()
                given.append(time.perf_counter())

        runner = threading.Thread(target=cycle)
        runner.start()
        try:
            while not given:
                time.sleep(0.001)
            started = time.perf_counter()
            turn.wait(timeout=5.0)
            assert time.perf_counter() - started < 1.0 and not turn.waiting
        finally:
            stop.set()
            runner.join()
    finally:
        turn.close()
    assert thread.native_id not in background_threads()


def test_background_threads_get_a_priority_below_the_threads_the_cycle_waits_for() -> None:
    worker = threading.Thread(target=time.sleep, args=(0.5,))
    worker.start()
    done = apply_hygiene(priority=3, cpu=None, lock_memory=False, freeze_gc=False, switch_interval=0.0,
                         others=[], background=[worker.native_id])
    try:
        if any(item.startswith("SCHED_FIFO 3") and "thread" not in item for item in done.refused):
            pytest.skip(f"no real-time scheduling here: {done.line}")
        assert "SCHED_FIFO 2 for 1 other thread(s)" in done.applied  # min(BACKGROUND_PRIORITY, priority - 1)
        assert os.sched_getscheduler(worker.native_id) == os.SCHED_FIFO
        assert os.sched_getparam(worker.native_id).sched_priority == 2
    finally:
        done.undo()
        worker.join()


def test_the_vectorised_push_figures_are_the_models_scalar_ones() -> None:
    """F_tot, MEF and FEF's ratio to the bit; F_t with numpy's cos and sin, within rounding."""
    rng = np.random.default_rng(18)
    Fx, Fy, Fz, M = (rng.normal(0.0, 40.0, 2000) for _ in range(4))
    F = _total_force(Fx, Fy, Fz)
    assert F.tolist() == [total_force(x, y, z) for x, y, z in zip(Fx.tolist(), Fy.tolist(), Fz.tolist(),
                                                                  strict=True)]
    r_h = 0.27
    assert _percent(M / r_h, F).tolist() == [mef(m, f, r_h) for m, f in zip(M.tolist(), F.tolist(), strict=True)]
    assert _percent(Fx, F).tolist() == [fef(x, f) for x, f in zip(Fx.tolist(), F.tolist(), strict=True)]
    phi = rng.uniform(-4.0, 4.0, 2000)
    scalar = [tangential_force(x, y, a) for x, y, a in zip(Fx.tolist(), Fy.tolist(), phi.tolist(), strict=True)]
    assert np.allclose(_tangential_force(Fx, Fy, phi), scalar, rtol=0.0, atol=1e-12 * np.abs(Fx).max())
