"""Benchmark of the paced 1 kHz cycle (issue 18), side by side in one run, quiet and under CPU burners.

Rows, each run ``--runs`` times for ``--duration`` s (a fresh process each; the table gives the medians):

1. the machine's own latency (``wcfmi rt-check``: empty cycles sleeping to each absolute deadline, as
   ``cyclictest -m -p 80 -i 1000`` does; then with the pacer's hybrid wait), each for half the duration;
2. native FMUs alone (``wcfmi run --native --real-time``);
3. native FMUs with the simulated drive in its own process (``wcfmi drive-sim``) over the ``loopback`` CAN bus
   (UDP on 127.0.0.1; a free channel for each run, or ``--drive-interface``/``--drive-channel``), with the run's
   BLF log of every frame (the default), then without it (``--no-can-log``): what the log costs, side by side;
4. native FMUs with the simulated drive in this process (``--plant can --simulated-drive``: it shares the GIL);
5. Python FMUs (``wcfmi run --real-time``).

For each: steps, % late by more than the threshold (0.2 ms), p99 and max lateness, longest stall (all read
from the summary line, :data:`wcfmi.pacing.SUMMARY_RE`), heartbeat stops (runs the drive supervisor or the
drive's heartbeat consumer stopped; any other failure is printed and counted as ``failed``). Loaded: two
``stress-ng --cpu`` burners (a Python burner per CPU without stress-ng) run for the whole condition.

Goals (issue 18; a benchmark, never a timed test): quiet, native with the drive in its own process, ≤ 0.1 %
late, p99 within 2x the machine's own p99, no stall over 5 ms, no heartbeat stop; under load ≤ 1 % late and
never a heartbeat stop. The table marks each goal met or not.

Then a soak: the drive in its own process for ``--soak`` s (default 600, the issue's 10 minutes), once.

Usage: ``python bench/bench_realtime.py [--runs 3] [--duration 60] [--conditions quiet,loaded|none] [--soak 600]``
(``bench/report.py`` runs the quiet rows, the loaded rows and the soak as three sections, ``bench_realtime``,
``bench_realtime_loaded`` and ``bench_realtime_soak``);
say the load average printed beside the table when quoting it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import random
import re
import select
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from wcfmi.pacing import SUMMARY_RE

WCFMI = [sys.executable, "-m", "wcfmi.cli"]
CHANNEL = "{channel}"
"""Stands for the drive's channel in a row's command until a run picks one."""
REPO_SSP = Path(__file__).resolve().parents[1] / "ssp"
STOPPED = re.compile(r"heartbeat|stalled \d+ ms|QUICK_STOP_ACTIVE|code 0x8130")
"""A heartbeat stop: the client's own checks (the master's stall, a drive's heartbeat lost), or the drive's heartbeat
consumer (EMCY 0x8130, its axes found in quick stop)."""


@dataclass(frozen=True)
class Figures:
    """One run's figures (lateness in ms); ``failure`` is the last line of a run that did not finish."""

    steps: int
    late_percent: float
    p99: float
    max: float
    stall: float
    stopped: bool = False
    failure: str = ""


def figures(output: str, returncode: int, which: int = 0) -> Figures:
    """The ``which``-th summary line of a run's output, and how the run ended."""
    lines = [m for m in (SUMMARY_RE.match(line) for line in output.splitlines()) if m]
    stopped = returncode != 0 and bool(STOPPED.search(output))
    failure = "" if returncode == 0 or stopped else (output.strip().splitlines() or ["no output"])[-1]
    if len(lines) <= which:
        return Figures(0, float("nan"), float("nan"), float("nan"), float("nan"), stopped, failure or "no summary")
    m = lines[which]
    return Figures(int(m["steps"]), float(m["percent"]), float(m["p99"]), float(m["max"]), float(m["stall"]),
                   stopped, failure)


def run(argv: Sequence[str], timeout: float) -> tuple[str, int]:
    done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, check=False)
    return done.stdout + done.stderr, done.returncode


@contextmanager
def drive_process(interface: str, channel: str) -> Iterator[None]:
    """``wcfmi drive-sim`` on ``interface``/``channel`` in its own process, for as long as the block runs."""
    proc = subprocess.Popen([*WCFMI, "drive-sim", "--interface", interface, "--channel", channel],
                            stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], 30.0)
        if not ready or proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"wcfmi drive-sim --interface {interface} did not start")
        yield
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@contextmanager
def burners(count: int) -> Iterator[str]:
    """``count`` CPU burners for as long as the block runs; what they are."""
    if count <= 0:
        yield "quiet"
        return
    stress = shutil.which("stress-ng")
    argvs = ([[stress, "--cpu", str(count), "--quiet"]] if stress
             else [[sys.executable, "-c", "while True: pass"]] * count)
    procs = [subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
             for argv in argvs]
    try:
        yield f"{count} CPU burners ({'stress-ng --cpu' if stress else 'Python'})"
    finally:
        for proc in procs:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)


def rows(args: argparse.Namespace, out: Path) -> Iterator[tuple[str, list[str], int, str | None]]:
    """(title, command, which summary line, why skipped) of each row, in the table's order."""
    paced = ["--real-time", "1", "--step", str(args.period), "--stop-time", str(args.duration),
             "--late-threshold", str(args.threshold)]
    ssp = [str(REPO_SSP)]
    cycles = str(max(1, round(args.duration / args.period / 2)))
    check = [*WCFMI, "rt-check", "--period", str(args.period), "--cycles", cycles, "--late-threshold",
             str(args.threshold)]
    yield "machine: sleep to deadline (cyclictest)", check, 0, None
    yield "machine: hybrid wait", check, 1, None
    yield "native FMUs alone", [*WCFMI, "run", *ssp, "--native", *paced, "--output", str(out / "n.csv")], 0, None
    drive = [*WCFMI, "run", *ssp, "--variant", "RealDrive", "--native", "--can-interface", args.drive_interface,
             "--can-channel", CHANNEL, *paced, "--output", str(out / "d.csv")]
    yield "native FMUs + drive in its own process", drive, 0, None
    yield "  the same without the CAN log", [*drive, "--no-can-log"], 0, None
    yield ("native FMUs + drive in this process", [*WCFMI, "run", *ssp, "--native", "--plant", "can",
                                                   "--simulated-drive", *paced, "--output", str(out / "s.csv")], 0,
           None)
    yield "Python FMUs", [*WCFMI, "run", *ssp, *paced, "--output", str(out / "p.csv")], 0, None


def free_channel(slots: int = 8) -> str:
    """A loopback bus' first port whose ``slots`` ports are all free on 127.0.0.1 now."""
    for _ in range(100):
        first = random.randrange(20000, 60000)
        with contextlib.ExitStack() as stack:
            try:
                for port in range(first, first + slots):
                    sock = stack.enter_context(socket.socket(socket.AF_INET, socket.SOCK_DGRAM))
                    sock.bind(("127.0.0.1", port))
            except OSError:
                continue
        return str(first)
    raise RuntimeError("no free loopback ports")


def measure(args: argparse.Namespace, title: str, argv: list[str], which: int) -> list[Figures]:
    runs = []
    for _ in range(args.runs):
        if CHANNEL in argv:  # the drive in its own process, on a channel of its own
            channel = args.drive_channel or free_channel()
            argv = [channel if a == CHANNEL else a for a in argv]
            with drive_process(args.drive_interface, channel):
                output, code = run(argv, timeout=args.duration * 3 + 120)
            argv = [CHANNEL if a == channel else a for a in argv]
        else:
            output, code = run(argv, timeout=args.duration * 3 + 120)
        result = figures(output, code, which)
        if result.failure:
            print(f"  {title}: {result.failure}", file=sys.stderr)
        runs.append(result)
    return runs


def median(values: Sequence[float]) -> float:
    return statistics.median(values) if values else float("nan")


def table(title: str, measured: list[tuple[str, list[Figures] | str]], threshold: float) -> list[str]:
    head = (f"{'':42} {'steps':>7} {f'late>{threshold * 1e3:g}ms':>11} {'p99 ms':>8} {'max ms':>8} "
            f"{'stall ms':>9} {'hb stops':>8}")
    lines = [title, head]
    for name, runs in measured:
        if isinstance(runs, str):
            lines.append(f"{name:42} skipped: {runs}")
            continue
        done = [r for r in runs if r.steps]
        stops = sum(r.stopped for r in runs)
        failed = sum(bool(r.failure) for r in runs)
        lines.append(f"{name:42} {median([r.steps for r in done]):7.0f} "
                     f"{median([r.late_percent for r in done]):10.3f}% {median([r.p99 for r in done]):8.3f} "
                     f"{median([r.max for r in done]):8.3f} {median([r.stall for r in done]):9.3f} "
                     f"{stops:>5}/{len(runs)}" + (f"  ({failed} failed)" if failed else ""))
    return lines


def goals(measured: dict[str, list[Figures] | str], loaded: bool) -> list[str]:
    """The issue's goals for the drive in its own process, met or not."""
    drive, machine = measured.get("native FMUs + drive in its own process"), measured.get(
        "machine: sleep to deadline (cyclictest)")
    if not isinstance(drive, list) or not isinstance(machine, list):
        return ["goals: not measured (no drive in its own process)"]
    late = median([r.late_percent for r in drive if r.steps])
    stops = sum(r.stopped for r in drive)
    if loaded:
        return [f"goal under load: <= 1 % late: {late:.3f} % {'met' if late <= 1 else 'NOT met'}; "
                f"no heartbeat stop: {stops} {'met' if not stops else 'NOT met'}"]
    p99, own = median([r.p99 for r in drive if r.steps]), median([r.p99 for r in machine if r.steps])
    stall = max((r.stall for r in drive if r.steps), default=float("nan"))
    return [f"goal quiet: <= 0.1 % late: {late:.3f} % {'met' if late <= 0.1 else 'NOT met'}; p99 <= 2x the "
            f"machine's ({2 * own:.3f} ms): {p99:.3f} ms {'met' if p99 <= 2 * own else 'NOT met'}; no stall over "
            f"5 ms: {stall:.3f} ms {'met' if stall <= 5 else 'NOT met'}; no heartbeat stop: {stops} "
            f"{'met' if not stops else 'NOT met'}"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs per row and condition (default 3; the median)")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per run (default 60)")
    parser.add_argument("--period", type=float, default=1e-3, help="the cycle's period [s] (default 0.001)")
    parser.add_argument("--threshold", type=float, default=2e-4, help="late threshold [s] (default 0.0002)")
    parser.add_argument("--conditions", default="quiet,loaded", help="quiet, loaded, both (default) or none "
                        "(the soak alone)")
    parser.add_argument("--burners", type=int, default=2, help="CPU burners when loaded (default 2)")
    parser.add_argument("--drive-interface", default="loopback", help="python-can interface between this process "
                        "and the drive's (default loopback: UDP on 127.0.0.1, wcfmi.drive.loopback)")
    parser.add_argument("--drive-channel", default="", help="its channel (default: a free loopback port for each run)")
    parser.add_argument("--soak", type=float, default=600.0, help="then the drive in its own process for this "
                        "many seconds, quiet, once (default 600: the issue's 10 minutes; 0: no soak)")
    parser.add_argument("--only", default="", help="rows whose title contains this (default all)")
    args = parser.parse_args(argv)
    report: list[str] = []
    with tempfile.TemporaryDirectory(prefix="bench-rt-") as tmp:
        for condition in [] if args.conditions == "none" else args.conditions.split(","):
            loaded = condition.strip() == "loaded"
            with burners(args.burners if loaded else 0) as load:
                measured: dict[str, list[Figures] | str] = {}
                for title, command, which, skipped in rows(args, Path(tmp)):
                    if args.only and args.only not in title:
                        continue
                    print(f"{condition}: {title} ...", file=sys.stderr, flush=True)
                    measured[title] = skipped or measure(args, title, command, which)
                average = os.getloadavg()
            report += table(f"{condition} ({load}; load average {average[0]:.2f} {average[1]:.2f}): median of "
                            f"{args.runs} run(s) of {args.duration:g} s at {1 / args.period:g} Hz",
                            list(measured.items()), args.threshold)
            report += [*goals(measured, loaded), ""]
        if args.soak > 0:
            soak = argparse.Namespace(**{**vars(args), "duration": args.soak, "runs": 1})
            title, command, which, _ = next(r for r in rows(soak, Path(tmp)) if "own process" in r[0])
            print(f"soak: {title}, {args.soak:g} s ...", file=sys.stderr, flush=True)
            result = measure(soak, title, command, which)
            report += table(f"soak (quiet; load average {os.getloadavg()[0]:.2f}): one run of {args.soak:g} s",
                            [(title, result)], args.threshold)
            report.append(f"goal: {args.soak:g} s without a heartbeat stop: "
                          f"{'met' if not result[0].stopped and not result[0].failure else 'NOT met'}")
    print("\n".join(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
