"""``wcfmi rt-check``: what this machine gives a paced loop, before a drive is connected; and the paced run's flags.

It runs empty cycles at the run's period under the run's real-time hygiene (:func:`wcfmi.pacing.apply_hygiene`)
twice: sleeping straight to each absolute deadline, as rt-tests' ``cyclictest -m -p 80 -i 1000`` does (the
machine's own wake-up latency), then with the pacer's hybrid wait (what ``wcfmi run --real-time`` gets). Each
prints the summary line of a paced run (:data:`wcfmi.pacing.SUMMARY_RE`).

:func:`add_pacing_arguments`, :func:`make_pacer` and :func:`report_lines` are the paced run's part of
``wcfmi run`` (``--late-threshold``, ``--no-rt-hygiene``; the lines after the run; the lateness histogram
beside ``--output``).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from wcfmi.errors import WcfmiError
from wcfmi.pacing import LATE_THRESHOLD, RealTime, kernel_preemption, measure_wakeup, preemption_line

HYGIENE_OFF = "real-time hygiene: off (--no-rt-hygiene: no SCHED_FIFO, mlockall, CPU pinning, frozen gc; sleep only)"


def lateness_path(output: str | Path) -> Path:
    """The lateness histogram beside a run's results: ``run.csv`` → ``run.lateness.csv``."""
    path = Path(output)
    return path.with_name(f"{path.stem}.lateness.csv")


def add_pacing_arguments(parser: argparse.ArgumentParser) -> None:
    """``--late-threshold`` and ``--no-rt-hygiene`` (``wcfmi run`` and ``wcfmi rt-check``)."""
    parser.add_argument("--late-threshold", type=float, default=LATE_THRESHOLD, metavar="T",
                        help=f"a step is late when it starts more than T [s] after its deadline (default "
                        f"{LATE_THRESHOLD:g})")
    parser.add_argument("--no-rt-hygiene", action="store_true", help="paced: leave the process as it is (no "
                        "SCHED_FIFO, mlockall, CPU pinning, frozen gc, short GIL switch interval) and sleep to each "
                        "deadline (no spin)")


def _check_threshold(args: argparse.Namespace) -> None:
    if not (math.isfinite(args.late_threshold) and args.late_threshold > 0):
        raise WcfmiError(f"--late-threshold {args.late_threshold:g} s: must be a finite time > 0 s (0.0002 for "
                         "0.2 ms)")


def make_pacer(args: argparse.Namespace) -> RealTime | None:
    """The pacer of ``wcfmi run`` (``None`` unpaced): the threshold and the hygiene from the flags."""
    if not args.real_time:
        return None
    _check_threshold(args)
    if args.no_rt_hygiene:  # the process as it is, and a plain sleep to each deadline
        return RealTime(args.real_time, spin=0.0, tolerance=args.late_threshold)
    return RealTime(args.real_time, tolerance=args.late_threshold, hygiene=True)


def report_lines(pacer: RealTime, output: str | None) -> Iterator[str]:
    """After a paced run: the hygiene, the summary line, the stalls, and the histogram written beside ``output``."""
    yield pacer.applied.line if pacer.applied is not None else HYGIENE_OFF
    yield from pacer.summary_lines()
    if output:
        yield f"lateness histogram: {pacer.lateness.write_csv(lateness_path(output))}"


def rt_check(args: argparse.Namespace) -> int:
    """``wcfmi rt-check``: the machine's wake-up latency, then the pacer's, at ``--period``."""
    _check_threshold(args)
    if not (math.isfinite(args.period) and args.period > 0):
        raise WcfmiError(f"--period {args.period:g} s: must be a finite time > 0 s (0.001 for 1 kHz)")
    if args.cycles < 1:
        raise WcfmiError(f"--cycles {args.cycles}: must be an integer >= 1")
    print(f"rt-check: {args.cycles} cycles of {args.period * 1e3:g} ms, twice", flush=True)
    print(preemption_line(kernel_preemption()))
    for title, spin in (("sleep to the deadline (as cyclictest -m -p 80)", 0.0),
                        ("the pacer's hybrid wait (sleep, then spin 0.2 ms)", 200e-6)):
        lateness, hygiene = measure_wakeup(args.period, args.cycles, spin=spin, hygiene=not args.no_rt_hygiene,
                                           threshold=args.late_threshold)
        print(f"{title}:")
        print(hygiene.line if hygiene is not None else HYGIENE_OFF)
        print(lateness.summary_line(), flush=True)
        if args.histogram:
            name = args.histogram + ("-spin" if spin else "")
            print(f"lateness histogram: {lateness.write_csv(lateness_path(name))}")
    return 0


def add_verbs(verbs: Any) -> None:
    """Add ``rt-check`` to the sub-parsers ``verbs`` of the ``wcfmi`` parser."""
    p = verbs.add_parser("rt-check", help="measure this machine's wake-up latency at a run's period and priority")
    p.add_argument("--period", type=float, default=1e-3, metavar="H", help="cycle period [s] (default 0.001)")
    p.add_argument("--cycles", type=int, default=10_000, metavar="N", help="cycles per measurement (default 10000)")
    p.add_argument("--histogram", metavar="NAME", help="write the lateness histograms to NAME.lateness.csv and "
                   "NAME-spin.lateness.csv")
    add_pacing_arguments(p)
    p.set_defaults(func=rt_check)
