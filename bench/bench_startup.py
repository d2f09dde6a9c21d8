"""Start-up of ``wcfmi run`` on the default ergometer: from launching the process to its first step.

Each sample launches ``python -m wcfmi.cli run --progress --stop-time 0.1`` (the repository's ``ssp/``, its
six FMUs through their binaries, as ``make demo`` runs them, or ``--in-process``) and times the first byte of the
progress bar on stderr: the bar is drawn at 0 % right before the first step (``Execution.run``). A warm-up run
first builds the FMUs if they are missing or out of date; it is not counted. The goal is a median under 1 s.

Usage: ``python bench/bench_startup.py [--runs 7] [--in-process]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOAL = 1.0
"""Launch to first step [s]."""


def time_to_first_step(extra: list[str]) -> float:
    """Seconds from launching ``wcfmi run`` to the first character of its progress bar on stderr."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT / "src"), os.environ.get("PYTHONPATH")]))}
    command = [sys.executable, "-m", "wcfmi.cli", "run", "--progress", "--stop-time", "0.1", *extra]
    started = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=ROOT)
    assert process.stderr is not None
    while (char := process.stderr.read(1)) and char != b"\r":  # build messages or warnings come first
        pass
    elapsed = time.perf_counter() - started
    rest = process.stderr.read()
    if process.wait() != 0 or not char:
        raise SystemExit(f"wcfmi run failed ({process.returncode}): {rest.decode(errors='replace')}")
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="samples (median reported)")
    parser.add_argument("--in-process", action="store_true", help="run the FMUs' Python slaves in-process")
    args = parser.parse_args()
    extra = ["--in-process"] if args.in_process else []
    time_to_first_step(extra)  # warm-up: builds the FMUs if needed, fills the OS caches
    samples = sorted(time_to_first_step(extra) for _ in range(args.runs))
    median = statistics.median(samples)
    mode = "in-process" if args.in_process else "FMU binaries"
    print(f"wcfmi run start-up ({mode}), launch to first step: median {median:.3f} s of {args.runs} "
          f"(min {samples[0]:.3f} s, max {samples[-1]:.3f} s); goal < {GOAL:g} s: "
          f"{'met' if median < GOAL else 'NOT met'}")


if __name__ == "__main__":
    main()
