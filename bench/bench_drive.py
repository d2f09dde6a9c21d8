"""Benchmark of the CAN drive link against the simulated CiA 402 drive, printed as one table.

1. Lockstep cycle (RPDOs of both axes + SYNC → all four TPDOs), as fast as possible: median and p99 round trip,
   with the drive in this process (``virtual`` bus) and in another process (``loopback`` bus on 127.0.0.1).
   Aims (issue 6): ≤ 0.3 ms median and ≤ 0.7 ms p99 in-process.
2. Paced runs at 500 Hz and 1 kHz, in-process and in another process (sleep to 200 µs before each absolute
   deadline, then spin): deadline-miss rate (a cycle starting more than a tenth of a period late; aim
   < 0.1 %) and feedback misses (TPDOs not back within half a period). The supervisor's k-in-a-row stop is
   disabled here so that the figures cover the whole run; in a real run three feedback misses in a row stop
   the drive. A row with the pacer alone (no work in the loop) shows the machine's own share of the misses.

Usage: ``python bench/bench_drive.py [--seconds 10] [--full] [--cycles 5000]`` (``--full``: 60 s per paced run).
"""

from __future__ import annotations

import argparse
import math
import os
import select
import socket
import subprocess
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from wcfmi.drive.client import BusConfig, DriveClient, SafetyConfig
from wcfmi.drive.sim import SimulatedDrive
from wcfmi.pacing import RealTime


@contextmanager
def in_process() -> Iterator[BusConfig]:
    config = BusConfig("virtual", f"bench-{uuid.uuid4().hex}")
    with SimulatedDrive(config.open()):
        yield config


@contextmanager
def other_process() -> Iterator[BusConfig]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        channel = str(sock.getsockname()[1])
    proc = subprocess.Popen([sys.executable, "-m", "wcfmi.cli", "drive-sim", "--channel", channel],
                            stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], 20.0)
        if not ready or proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the simulated drive process did not start")
        yield BusConfig("loopback", channel)
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def longest_run(flags: np.ndarray) -> int:
    best = run = 0
    for flag in flags.tolist():
        run = run + 1 if flag else 0
        best = max(best, run)
    return best


def measure(config: BusConfig, step: float, cycles: int, paced: bool) -> dict[str, float]:
    safety = SafetyConfig(feedback_timeout=step / 2 if paced else 0.05, max_misses=10**9)
    pacer = RealTime() if paced else None
    with DriveClient(config, step=step, safety=safety, physics_input=True, pacer=pacer) as drive:
        first = len(drive.samples())
        for k in range(cycles):
            w = 2.0 * math.sin(2 * math.pi * k * step)
            drive.step((w, -w, 0.0, 0.0, 0.0, 0.0), step)
        samples = drive.samples()[first:]
    rtt = samples["round_trip"][samples["missed"] == 0] * 1e3
    row = {"cycles": cycles, "median": float(np.median(rtt)), "p99": float(np.percentile(rtt, 99)),
           "feedback_misses": int(samples["missed"].sum()), "in_a_row": longest_run(samples["missed"])}
    if pacer is not None:
        stats = pacer.stats()
        row |= {"deadline_misses": stats.misses, "miss_rate": 100 * stats.miss_rate,
                "late_p99": stats.lateness_p99 * 1e3}
    return row


def pacer_alone(step: float, cycles: int) -> dict[str, float]:
    """The machine's own share: the same pacing with no work in the loop."""
    pacer = RealTime()
    pacer.start(step)
    for _ in range(cycles):
        pacer.wait()
    stats = pacer.stats()
    return {"cycles": cycles, "median": math.nan, "p99": math.nan, "feedback_misses": 0, "in_a_row": 0,
            "deadline_misses": stats.misses, "miss_rate": 100 * stats.miss_rate, "late_p99": stats.lateness_p99 * 1e3}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each paced run [s]")
    parser.add_argument("--full", action="store_true", help="paced runs of 60 s")
    parser.add_argument("--cycles", type=int, default=5000, help="lockstep cycles as fast as possible")
    args = parser.parse_args()
    seconds = 60.0 if args.full else args.seconds
    rows = []
    with in_process() as config:
        rows.append(("lockstep, in-process (virtual)", measure(config, 2e-3, args.cycles, paced=False)))
    with other_process() as config:
        rows.append(("lockstep, other process (loopback)", measure(config, 2e-3, args.cycles, paced=False)))
    for rate in (500, 1000):
        rows.append((f"pacer alone {rate} Hz, {seconds:g} s (no CAN)", pacer_alone(1.0 / rate, round(seconds * rate))))
        for where, rig in (("in-process", in_process), ("other process", other_process)):
            with rig() as config:
                rows.append((f"paced {rate} Hz, {seconds:g} s, {where}",
                             measure(config, 1.0 / rate, round(seconds * rate), paced=True)))
    header = (f"{'run':44s} {'cycles':>7s} {'rtt med ms':>10s} {'rtt p99 ms':>10s} {'fb miss':>7s} "
              f"{'in row':>6s} {'dl miss':>7s} {'miss %':>7s} {'late p99 ms':>11s}")
    print(header)
    print("-" * len(header))
    for name, r in rows:
        paced = "deadline_misses" in r
        tail = (f"{r['deadline_misses']:7d} {r['miss_rate']:7.3f} {r['late_p99']:11.3f}" if paced
                else f"{'-':>7s} {'-':>7s} {'-':>11s}")
        rtt = (f"{r['median']:10.3f} {r['p99']:10.3f}" if not math.isnan(r["median"]) else f"{'-':>10s} {'-':>10s}")
        print(f"{name:44s} {r['cycles']:7d} {rtt} {r['feedback_misses']:7d} {r['in_a_row']:6d} {tail}")


if __name__ == "__main__":
    main()
