"""Start-up of ``wcfmi run`` on the default ergometer: from launching the process to its first step.

Each sample launches ``python -m wcfmi.cli run --progress --stop-time 0.1`` (the repository's ``ssp/``, its
six FMUs through their binaries, as ``make demo`` runs them, or ``--in-process``) and times the first byte of the
progress bar on stderr: the bar is drawn at 0 % right before the first step (``Execution.run``). Beside that
wall-clock time, the CPU time the process had used by then (Linux: ``/proc/PID/stat``), which a machine shared
with other work does not inflate. A warm-up run first builds the FMUs if they are missing or out of date; it is
not counted. The goal is a median under 1 s.

Usage: ``python bench/bench_startup.py [--runs 7] [--in-process]``
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOAL = 1.0
"""Launch to first step [s]."""


def time_to_first_step(extra: list[str]) -> tuple[float, float]:
    """Seconds from launching ``wcfmi run`` to its progress bar on stderr: wall clock, and the process's CPU time."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")]))}
    command = [sys.executable, "-m", "wcfmi.cli", "run", "--progress", "--stop-time", "0.1", *extra]
    started = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=ROOT)
    assert process.stderr is not None
    while (char := process.stderr.read(1)) and char != b"\r":  # build messages or warnings come first
        pass
    elapsed = time.perf_counter() - started
    cpu = _cpu_time(process.pid)
    rest = process.stderr.read()
    if process.wait() != 0 or not char:
        raise SystemExit(f"wcfmi run failed ({process.returncode}): {rest.decode(errors='replace')}")
    return elapsed, cpu


def _cpu_time(pid: int) -> float:
    """User + system CPU time of a running process [s] (NaN where /proc is not there)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return math.nan
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="samples (median reported)")
    parser.add_argument("--in-process", action="store_true", help="run the FMUs' Python slaves in-process")
    args = parser.parse_args()
    extra = ["--in-process"] if args.in_process else []
    time_to_first_step(extra)  # warm-up: builds the FMUs if needed, fills the OS caches
    walls, cpus = zip(*(time_to_first_step(extra) for _ in range(args.runs)), strict=True)
    median = statistics.median(walls)
    mode = "in-process" if args.in_process else "FMU binaries"
    print(f"wcfmi run start-up ({mode}), launch to first step: median {median:.3f} s of {args.runs} "
          f"(min {min(walls):.3f} s, max {max(walls):.3f} s), CPU time by then median {statistics.median(cpus):.3f} s; "
          f"goal < {GOAL:g} s: {'met' if median < GOAL else 'NOT met'} (load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} CPUs)")


if __name__ == "__main__":
    main()
