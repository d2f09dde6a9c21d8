"""Benchmark: the ergometer demo on the native twins built by this machine's ``cc`` and by zig for glibc 2.17.

Run: ``.venv/bin/python bench/bench_portable.py [--stop S] [--repeat N]``. The twins of ``wcfmi run --native``
(``ssp/resources/native``, this machine's binary only) built two ways: by this machine's ``cc``, which binds the
glibc versions it is linked against (``hypot@GLIBC_2.35``, ``pow@GLIBC_2.29``, ...), and by ``zig cc -target
x86_64-linux-gnu.2.17`` as ``wcfmi build --native`` builds linux64 (``zig_host``), which loads on any glibc from
2.17 on and binds those functions' oldest versions, glibc's compatibility wrappers. The time to build the
native FMUs each way; then both sets run the demo (``ssp/``, Gauss-Seidel, 1 ms, the master's C loop, no output file),
interleaved so that both see the same load: the median wall time of each, and whether the two runs give the same
numbers to the bit.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from wcfmi.checkout import prepare
from wcfmi.native.build import build_native_fmu, native_scripts, plan_platforms, zig
from wcfmi.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--repeat", type=int, default=5, help="runs of each build (default 5)")
    args = parser.parse_args(argv)
    if zig() is None:
        print("ziglang is not installed: no glibc 2.17 build to compare (pip install 'wcfmi[native]')")
        return 1
    system, twins, _ = prepare(ROOT / "ssp", native=True)
    (linux,) = plan_platforms(portable=False, zig_host=True)
    with tempfile.TemporaryDirectory(prefix="wcfmi_bench_portable_") as tmp:
        builds, built = {}, {}
        for kind, zig_host in (("cc", False), ("zig 2.17", True)):
            started = time.perf_counter()
            fmus = {fmu.name: fmu for fmu in (build_native_fmu(s, Path(tmp) / kind.replace(" ", "_"), portable=False,
                                                               zig_host=zig_host) for s in native_scripts())}
            built[kind] = time.perf_counter() - started
            builds[kind] = {name: fmus[path.name] for name, path in twins.items()}
        times: dict[str, list[float]] = {kind: [] for kind in builds}
        results = {}
        for _ in range(args.repeat):
            for kind, chosen in builds.items():
                started = time.perf_counter()
                results[kind] = simulate(system, stop_time=args.stop, twins=chosen).result
                times[kind].append(time.perf_counter() - started)
    steps = round(args.stop / 1e-3)
    print(f"the demo (ssp/, Gauss-Seidel, h = 1 ms, {args.stop:g} s, the C loop), median of {args.repeat} "
          f"interleaved runs, Python {sys.version.split()[0]}")
    print(f"  linux64 built with {linux.toolchain.name if linux.toolchain else '?'} against cc")
    for kind, seconds in times.items():
        median = statistics.median(seconds)
        print(f"  {kind:<9} {median:7.3f} s = {args.stop / median:6.1f}x real time, "
              f"{median / steps * 1e6:6.2f} us/step; its {len(native_scripts())} FMUs built in {built[kind]:.1f} s")
    cc, portable = results["cc"], results["zig 2.17"]
    if cc is None or portable is None:
        return 1
    differ = [name for name in cc.names if not np.array_equal(cc[name], portable[name])]
    worst = max((float(np.max(np.abs(cc[n] - portable[n]) / np.maximum(np.abs(cc[n]), 1e-300))) for n in differ),
                default=0.0)
    ratio = statistics.median(times["zig 2.17"]) / statistics.median(times["cc"])
    print(f"  zig 2.17 / cc time: {ratio:.3f}; outputs that differ: {len(differ)} of {len(cc.names)}"
          + (f", the worst by {worst:.1e} relative ({', '.join(differ[:4])}{', ...' if len(differ) > 4 else ''})"
             if differ else ", none: the same numbers to the bit"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
