"""Benchmark of the sweep engine: a 200-run sensitivity sweep in this process, on 1 and on 2 Dask workers.

Run: ``.venv/bin/python bench/bench_sweep.py [--runs 200] [--repeat 3] [--stop-time 1]``. The sweep is the ±10 %
runs of the 15 physical chair parameters (:func:`wcfmi.studies.feel.rendered_feel`: an ergometer
co-simulation of ``--stop-time`` s and the stability margin) at base masses 60-120 kg, the first ``--runs`` of
them. Printed side by side, medians over ``--repeat``: the sweep's wall time in this process, on a
LocalCluster of 1 and of 2 worker processes (the ratio 1/2), the cluster's start, one run's own time, and
Dask's overhead per run (a sweep of runs that do nothing, on 1 worker). The cluster's start (with the
workers' imports) is not in the sweep's time. The tables of every path are checked equal.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import wcfmi.models.base
from builds import build_of
from wcfmi.models.wheelchair import ChairParams
from wcfmi.studies import sensitivity
from wcfmi.studies.feel import CHAIR_PARAMETERS, critical_inertias, rendered_feel
from wcfmi.studies.sweep import open_client, sweep


def nothing(params: Mapping[str, Any]) -> dict[str, float]:
    """A run that does nothing: what is left of a sweep's time is the engine's."""
    return {}


def warm() -> None:
    """Run on every worker before the clock starts: unpickling it imports this module, wcfmi and its models."""


def runs(n: int, stop_time: float) -> list[dict[str, Any]]:
    chair = ChairParams()
    names = [f"chair.{p}" for p in CHAIR_PARAMETERS]
    out: list[dict[str, Any]] = []
    for m in np.linspace(60.0, 120.0, 7):
        base = {name: float(getattr(chair, name.removeprefix("chair."))) for name in names} | {"chair.m": m}
        out += sensitivity.runs(base, names, fixed={"stop_time": stop_time})
    return out[:n]


def timed(fn: Any, sweep_runs: list[dict[str, Any]], client: Any) -> tuple[float, Any]:
    started = time.perf_counter()
    table = sweep(fn, sweep_runs, client=client)
    return time.perf_counter() - started, table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--stop-time", type=float, default=1.0)
    args = parser.parse_args()
    # the workers import this file's `nothing` and `builds`, and this checkout's wcfmi
    os.environ["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parent), *sys.path])
    sweep_runs = runs(args.runs, args.stop_time)
    empty: list[dict[str, Any]] = [{"i": i} for i in range(args.runs)]
    walls: dict[str, list[float]] = {"in process": [], "1 worker": [], "2 workers": [], "start 1": [],
                                     "start 2": [], "overhead": []}
    oracle = None
    for _ in range(args.repeat):
        critical_inertias.cache_clear()  # every path starts cold, as a new worker does
        wall, table = timed(rendered_feel, sweep_runs, None)
        walls["in process"].append(wall)
        oracle = table if oracle is None else oracle
        assert table.equals(oracle)
        for workers in (1, 2):
            started = time.perf_counter()
            with open_client(workers=workers) as client:
                client.wait_for_workers(workers)
                client.run(warm)
                walls[f"start {workers}"].append(time.perf_counter() - started)
                wall, table = timed(rendered_feel, sweep_runs, client)
                assert table.equals(oracle), "a Dask table differs from the in-process one"
                walls[f"{workers} worker{'s' if workers > 1 else ''}"].append(wall)
                if workers == 1:
                    walls["overhead"].append(timed(nothing, empty, client)[0] / args.runs)
    med = {k: statistics.median(v) for k, v in walls.items()}
    n, build = args.runs, build_of(wcfmi.models.base)
    print(f"sweep of {n} runs (rendered feel, {args.stop_time:g} s each; {build}; median of {args.repeat}; "
          f"{os.cpu_count()} cores)")
    print(f"  in process:      {med['in process']:7.2f} s   ({1e3 * med['in process'] / n:.1f} ms per run: the run "
          "itself)")
    print(f"  Dask, 1 worker:  {med['1 worker']:7.2f} s   (cluster start {med['start 1']:.2f} s, not included)")
    print(f"  Dask, 2 workers: {med['2 workers']:7.2f} s   (cluster start {med['start 2']:.2f} s, not included)")
    print(f"  speed-up 1 -> 2 workers: {med['1 worker'] / med['2 workers']:.2f}x")
    print(f"  Dask's overhead per run (runs doing nothing, 1 worker): {1e3 * med['overhead']:.2f} ms, against "
          f"{1e3 * med['in process'] / n:.1f} ms for the run")


if __name__ == "__main__":
    main()
