"""Benchmark of the native FMUs against the Python FMUs of the same models, side by side in one run.

Run: ``.venv/bin/python bench/bench_native.py`` (builds both kinds into a temporary folder first). For each model
with a native kernel, one step is ``setReal`` (all inputs) + ``doStep`` + ``getReal``/``getBoolean`` (all
outputs) through fmpy's methods, and the same FMI functions called on buffers prepared once (raw ctypes, the floor
of a master that calls them from Python), on the same varied inputs as ``bench_fmus.py``; and the native FMU
alone in our master's C loop (:mod:`wcfmi.native.loop`: the same calls made from C, in blocks of steps, its
inputs held at the first row's). Medians over interleaved repeats, µs per step. The target (issue 12) is a
native FMU's step through fmpy <= 3 µs.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract

from bench_fmus import MODELS, REPEATS, STEPS, H, inputs_of, through_fmpy
from wcfmi.fmi.builder import build_fmu
from wcfmi.master import Execution
from wcfmi.master.component import FmuComponent
from wcfmi.native.build import build_all_native, native_scripts


def c_loop(folder: Path, row: tuple[float, ...], instance: int) -> float:
    """Seconds per step of the FMU alone in the master's C loop, its inputs held at ``row``."""
    component = FmuComponent(f"bench{instance}", folder)
    component.inputs[:] = row
    execution = Execution([component], [], step=H)
    with execution:
        execution.initialize()
        started = time.perf_counter()
        execution.run(STEPS * H)
        return (time.perf_counter() - started) / STEPS


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="wcfmi_bench_native_") as tmp:
        native = {p.stem: p for p in build_all_native(Path(tmp) / "native", portable=False)}
        python = {p.stem: p for p in (build_fmu(s, Path(tmp) / "python") for s in native_scripts())}
        print(f"per-step cost, median of {REPEATS} runs of {STEPS} steps (h = {H} s), Python {sys.version.split()[0]}")
        print(f"{'FMU':<20}{'Python fmpy [µs]':>18}{'native fmpy [µs]':>18}{'speed-up':>10}{'Python raw [µs]':>17}"
              f"{'native raw [µs]':>17}{'speed-up':>10}{'native C loop [µs]':>20}")
        for name in sorted(native):
            folders = [Path(extract(str(fmu), unzipdir=str(Path(tmp) / kind / name)))
                       for kind, fmu in (("py", python[name]), ("c", native[name]))]
            make = MODELS[name]
            rows = [make().Inputs._make(row) for row in inputs_of(make())]
            times: list[list[float]] = [[], [], [], [], []]
            for r in range(REPEATS):  # interleaved, so that all see the same machine load
                for i, (folder, raw) in enumerate(((folders[0], False), (folders[1], False), (folders[0], True),
                                                   (folders[1], True))):
                    times[i].append(through_fmpy(folder, rows, 5 * r + i, raw=raw))
                times[4].append(c_loop(folders[1], tuple(rows[0]), 5 * r + 4))
            pf, nf, pr, nr, nc = (statistics.median(t) * 1e6 for t in times)
            print(f"{name:<20}{pf:>18.2f}{nf:>18.2f}{pf / nf:>10.1f}{pr:>17.2f}{nr:>17.2f}{pr / nr:>10.1f}"
                  f"{nc:>20.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
