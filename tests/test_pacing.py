"""The paced loop's statistics and policy (wcfmi.pacing): the summary line, stalls, the histogram, the hygiene.

The clock is a fake one: each test sets when every cycle wakes, so the figures are exact and no test is timed.
"""

from __future__ import annotations

import gc
from collections.abc import Sequence
from pathlib import Path

import pytest

from wcfmi.errors import InputError
from wcfmi.pacing import SUMMARY_RE, Lateness, RealTime, apply_hygiene

PERIOD = 1e-3


def paced(lateness: Sequence[float], **options: float) -> RealTime:
    """A pacer whose cycles woke ``lateness`` [s] after their deadlines (the drop policy's grid kept)."""
    now = [0.0]
    pacer = RealTime(spin=1.0, clock=lambda: now[0], **options)  # spin > period: never sleeps, the clock is fake
    pacer.start(PERIOD)
    k = 0
    for late in lateness:
        k += 1
        now[0] = k * PERIOD + late
        assert pacer.wait() == pytest.approx(late, abs=1e-12)
        k += int(late // PERIOD)  # the deadlines a stall passed are dropped
    return pacer


def test_the_summary_line_in_its_exact_form() -> None:
    pacer = paced([50e-6] * 96 + [302e-6] * 3 + [2.5e-3])
    line = pacer.lateness.summary_line()
    assert line == ("real time: 4 of 100 steps late by more than 0.2 ms (4.00 %), p99 0.305 ms, max 2.500 ms, "
                    "longest stall 2.500 ms")  # p99: the upper edge of its 5 µs bin
    match = SUMMARY_RE.match(line)
    assert match is not None and match["late"] == "4" and match["steps"] == "100" and match["stall"] == "2.500"


def test_the_threshold_is_settable_and_checked() -> None:
    line = paced([0.3e-3, 0.6e-3], tolerance=0.5e-3).lateness.summary_line()
    assert line.startswith("real time: 1 of 2 steps late by more than 0.5 ms (50.00 %)") and SUMMARY_RE.match(line)
    with pytest.raises(InputError, match=r"late threshold = 0\.0 s"):
        RealTime(tolerance=0.0)


def test_a_stall_is_counted_and_its_deadlines_dropped_not_re_anchored() -> None:
    now = [0.0]
    pacer = RealTime(spin=1.0, clock=lambda: now[0])
    pacer.start(PERIOD)
    now[0] = 5.5e-3  # the first cycle (deadline 1 ms) woke 4.5 ms late: deadlines 2..5 ms passed
    assert pacer.wait() == pytest.approx(4.5e-3)
    now[0] = 6.2e-3  # the grid is kept: the next deadline is 6 ms, not 6.5 ms (5.5 + one period)
    assert pacer.wait() == pytest.approx(0.2e-3)
    stats = pacer.lateness
    assert (stats.cycles, stats.stalls, stats.dropped) == (2, 1, 4)
    assert stats.longest_stall == pytest.approx(4.5e-3)
    assert pacer.summary_lines()[1] == ("real time: 1 stall(s) over one period (1 ms), longest 4.5 ms: 4 deadline(s) "
                                        "dropped (no catch-up), the run ends 4.0 ms later on the wall clock")


def test_no_stall_no_stall_line() -> None:
    pacer = paced([10e-6] * 10)
    assert pacer.summary_lines() == [pacer.lateness.summary_line()] and pacer.lateness.longest_stall == 0.0


def test_the_histogram_counts_every_step_in_its_bin(tmp_path: Path) -> None:
    lateness = [12e-6] * 7 + [0.312e-3] * 2 + [40.2e-3]
    path = paced(lateness).lateness.write_csv(tmp_path / "run.lateness.csv")
    rows = [line.split(",") for line in path.read_text().splitlines()]
    assert rows[0] == ["from_ms", "to_ms", "steps"]
    assert rows[1:] == [["0.010", "0.015", "7"], ["0.310", "0.315", "2"], ["40.000", "41.000", "1"]]


def test_quantiles_of_the_bins_against_the_sorted_sample() -> None:
    stats = Lateness()
    sample = [i * 1.7e-6 for i in range(1000)]  # 0 .. 1.7 ms
    for late in sample:
        stats.add(late)
    for q in (0.5, 0.9, 0.99):
        exact = sorted(sample)[int(q * 1000) - 1]
        assert exact <= stats.quantile(q) <= exact + 5e-6  # one 5 µs bin above at most


def test_hygiene_reports_each_item_and_undoes_it() -> None:
    enabled = gc.isenabled()
    done = apply_hygiene(priority=0, cpu=None, lock_memory=False, switch_interval=0.0)
    try:
        assert done.applied == ["gc frozen"] and not gc.isenabled()
        assert done.line == "real-time hygiene: applied gc frozen"
    finally:
        done.undo()
    assert gc.isenabled() == enabled and gc.get_freeze_count() == 0


def test_without_hygiene_the_pacer_leaves_the_process_alone() -> None:
    pacer = RealTime(hygiene=False)
    pacer.start(PERIOD)
    pacer.finish()
    assert pacer.applied is None


def test_rt_check_prints_the_machines_latency_as_a_summary_line(capsys: pytest.CaptureFixture[str],
                                                                tmp_path: Path) -> None:
    from wcfmi.cli import main

    assert main(["rt-check", "--cycles", "20", "--no-rt-hygiene", "--histogram", str(tmp_path / "m")]) == 0
    out = capsys.readouterr().out
    lines = [m for m in map(SUMMARY_RE.match, out.splitlines()) if m]
    assert [m["steps"] for m in lines] == ["20", "20"]  # sleeping to each deadline, then the hybrid wait
    assert "real-time hygiene: off" in out and (tmp_path / "m.lateness.csv").is_file()
    assert main(["rt-check", "--period", "0"]) == 2
    assert "--period 0 s: must be a finite time > 0 s" in capsys.readouterr().err


def test_the_slow_hygiene_comes_before_the_components_initialize(monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 18: the full collection and mlockall (100-350 ms loaded) in the pacer's start left a drive enabled in
    initialization that long without the master's heartbeat (stopped at t = 0). Now the memory part runs in
    prepare(), before initialization; start() applies the scheduling part (for the threads started meanwhile)."""
    import numpy as np

    import wcfmi.pacing as pacing
    from wcfmi.master import Execution
    from wcfmi.master.component import Component

    calls: list[str] = []

    def fake(**options: object) -> pacing.Hygiene:
        part = "memory" if options.get("lock_memory", True) else "scheduling"
        calls.append(part)
        assert options.get("freeze_gc", True) is (part == "memory")
        return pacing.Hygiene([part])

    class Probe(Component):
        name, input_names, input_units, input_types = "probe", (), (), ()
        output_names, output_units, output_types = ("y",), ("1",), ("Real",)

        def __init__(self) -> None:
            self.inputs, self.outputs = np.zeros(0), np.zeros(1)

        def enter_initialization(self, start_time: float) -> None:
            calls.append("initialize")

        def exit_initialization(self) -> None:
            """Nothing to do."""

        def do_step(self, time: float, step: float) -> None:
            """Nothing to do."""

        def close(self) -> None:
            """Nothing to close."""

    monkeypatch.setattr(pacing, "apply_hygiene", fake)
    pacer = RealTime(factor=1000.0, hygiene=True)
    with Execution([Probe()], [], step=0.01) as execution:
        execution.run(0.05, pacer=pacer)
    pacer.finish()
    assert calls == ["memory", "initialize", "scheduling"]
    assert pacer.applied is not None and pacer.applied.applied[:2] == ["scheduling", "memory"]


def test_the_kernels_preemption_model_from_each_source(tmp_path: Path) -> None:
    """rt-check says why an idle-quiet machine still stalls a real-time thread under I/O load (issue 18: this VM
    runs PREEMPT_DYNAMIC in mode none, and a compile beside the loop delays its wake-ups by 1-8 ms)."""
    import gzip

    from wcfmi.pacing import kernel_preemption, preemption_line

    assert kernel_preemption(tmp_path) is None
    (tmp_path / "proc").mkdir()
    (tmp_path / "proc/config.gz").write_bytes(gzip.compress(b"CONFIG_HZ=250\nCONFIG_PREEMPT_NONE=y\n"
                                                            b"CONFIG_PREEMPT_DYNAMIC=y\n"))
    assert kernel_preemption(tmp_path) == "none"
    assert "boot with preempt=full" in preemption_line("none")
    (tmp_path / "proc/cmdline").write_text("console=ttyS0 preempt=full quiet\n")
    assert kernel_preemption(tmp_path) == "full"
    (tmp_path / "sys/kernel/debug/sched").mkdir(parents=True)
    (tmp_path / "sys/kernel/debug/sched/preempt").write_text("none (voluntary) full lazy\n")
    assert kernel_preemption(tmp_path) == "voluntary"
    (tmp_path / "sys/kernel/realtime").write_text("1\n")
    assert kernel_preemption(tmp_path) == "rt"
    assert preemption_line("rt").startswith("kernel preemption: rt: ")
