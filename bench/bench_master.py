"""The ergometer (ssp/SystemStructure.ssd) at h = 1 ms through three masters, side by side; memory of a long run.

- ours: :mod:`wcfmi.master` (raw fmi2 calls on prepared arrays), Gauss-Seidel, with and without recording,
  and with ``in_process=True`` (the FMUs' Python slaves called without pythonfmu's binary): on the installed
  wcfmi (compiled with mypyc, unless installed with WCFMI_PURE=1) where the FMUs embed its sources, as
  ``wcfmi run --in-process`` does, and on the FMUs' own pure sources, to separate the two gains;
- ours with the native (C) FMUs (``--native``): stepped in blocks by the C loop (:mod:`wcfmi.native.loop`, the
  default for an all-native system) and, to separate the gains, one Python call per FMU and step;
- libcosimpy: the same SSP through ``CosimExecution.from_ssp_file`` (C++ master, Jacobi), ``simulate_until``, on
  the Python FMUs and on the native SSP (the same SSP with each FMU's native twin in its place);
- plain fmpy: a straightforward loop of ``FMU2Slave.setReal / doStep / getReal`` with Python lists and dicts;
- the models wired directly in Python (:func:`wcfmi.ergometer.run`), the floor below every FMU master.

Results: the native demo (``wcfmi run --native``) without and with ``--output run.csv``, side by side (median of 3);
memory: ``wcfmi run --native`` with every point streamed to a CSV file at 1 kHz, in a child process that reports
its peak RSS, for 10 and 60 simulated minutes (``--memory-minutes``).

Usage: ``python bench/bench_master.py [--seconds 10] [--memory-minutes 10 60] [--skip-memory] [--only-output]``
"""

from __future__ import annotations

import argparse
import contextlib
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from builds import installed_build

H = 1e-3
SSP = Path(__file__).resolve().parents[1] / "ssp"
NATIVE = "wcfmi.master --native, recorded, C loop"
NATIVE_PY = "wcfmi.master --native, recorded, Python loop"
COSIM_NATIVE = "libcosimpy (the native SSP)"


def ours(seconds: float, record: bool, in_process: bool = False, *, own_sources: bool = False,
         native: bool = False, c_loop: bool = True) -> float:
    """Wall time of our master.

    ``own_sources``: in-process slaves on the FMUs' own pure sources; ``native``: their native (C) twins instead;
    ``c_loop``: an all-native system stepped in C blocks (else one Python call per FMU and step).
    """
    from unittest import mock

    from wcfmi.checkout import prepare
    from wcfmi.master import Recorder, open_system, pyslave

    # The FMUs embed the installed wcfmi's sources, so in-process slaves would run the installed build:
    # without that shortcut they run the FMU's copy, as a foreign host would.
    shortcut = mock.patch.object(pyslave, "_on_installed_wcfmi", lambda *_: None) if own_sources else None
    with shortcut or contextlib.nullcontext():
        execution, _ = open_system(SSP, in_process=in_process, twins=prepare(SSP, native=True)[1] if native else None)
    with execution:
        execution.native_loop = c_loop
        execution.initialize()
        observers = [Recorder()] if record else []
        started = time.perf_counter()
        execution.run(seconds, observers=observers)
        return time.perf_counter() - started


def native_ssp(folder: Path) -> Path:
    """A copy of ``ssp/`` in ``folder`` with each FMU's native twin in its place (the twins ``--native`` runs)."""
    from wcfmi.checkout import native_twins
    from wcfmi.ssp import load

    system = load(SSP)
    twins = native_twins(system, SSP / "resources" / "native")
    copy = folder / "ssp"
    shutil.copytree(SSP, copy, ignore=shutil.ignore_patterns("native"))
    for c in system.elements:
        if c.name in twins:
            shutil.copyfile(twins[c.name], copy / system.source_path(c).relative_to(SSP.resolve()))
    return copy


def libcosim(seconds: float, ssp: Path = SSP) -> float:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssp))
    execution.step()  # initialization and the first step, outside the timing
    started = time.perf_counter()
    execution.simulate_until(round((seconds + H) * 1e9))
    return time.perf_counter() - started


def plain_fmpy(seconds: float) -> float:
    """A straightforward fmpy master: names → value references by dict, lists in and out every step."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from wcfmi import ergometer
    from wcfmi.master.parameters import component_parameters
    from wcfmi.ssp import load

    system = load(SSP)
    params = component_parameters(system)
    tmp = tempfile.mkdtemp(prefix="bench-fmpy-")
    fmus: dict[str, Any] = {}
    info: dict[str, Any] = {}
    for c in system.elements:
        path = str(system.source_path(c))
        md = read_model_description(path)
        folder = extract(path, unzipdir=f"{tmp}/{c.name}")
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=c.name)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        variables = {v.name: v for v in md.modelVariables}
        for key, value in params[c.name].items():
            v = variables[key]
            {"Real": fmu.setReal, "Integer": fmu.setInteger, "Enumeration": fmu.setInteger, "Boolean": fmu.setBoolean,
             "String": fmu.setString}[v.type]([v.valueReference], [value])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmus[c.name] = fmu
        inputs = [v for v in md.modelVariables if v.causality == "input"]
        outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        info[c.name] = (inputs, [v.valueReference for v in inputs], outputs, [v.valueReference for v in outputs])
    values = {(n, v.name): 0.0 for n, (_, _, outs, _) in info.items() for v in outs}
    sources = {(dst, inp): (src, out) for src, out, dst, inp in ergometer.CONNECTIONS}
    n = round(seconds / H)
    started = time.perf_counter()
    for k in range(n):
        for name in ergometer.ORDER:
            fmu = fmus[name]
            inputs, in_refs, outputs, out_refs = info[name]
            fmu.setReal(in_refs, [values.get(sources.get((name, v.name), ("", "")), 0.0) for v in inputs])
            fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            for v, y in zip(outputs, fmu.getReal(out_refs), strict=True):
                values[name, v.name] = y
    wall = time.perf_counter() - started
    for fmu in fmus.values():
        fmu.terminate()
        fmu.freeInstance()
    return wall


def floor(seconds: float) -> float:
    """Only the FMI calls ours makes (fmi2SetReal, fmi2DoStep, fmi2GetReal/Boolean), no data moved: the floor."""
    from wcfmi.master import open_system

    execution, _ = open_system(SSP)
    with execution:
        execution.initialize()
        components = [execution.components[n] for n in execution.order]
        steppers = [c.do_step for c in components]
        n = round(seconds / H)
        started = time.perf_counter()
        for k in range(n):
            t = k * H
            for step in steppers:
                step(t, H)
        return time.perf_counter() - started


def direct(seconds: float) -> float:
    from wcfmi import ergometer

    return ergometer.run(stop_time=seconds, step=H).wall_time


CLI_CHILD = """
import resource, sys
from pathlib import Path
from wcfmi.cli import main
code = main(sys.argv[1:])
status = Path("/proc/self/status")
hwm = [line.split()[1] for line in status.read_text().splitlines() if line.startswith("VmHWM:")] \\
    if status.is_file() else []
print(f"peak-rss-kib {hwm[0] if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}")
sys.exit(code)
"""
"""``wcfmi run ARGS`` in a child process that prints its own peak resident memory last: Linux's VmHWM, since
``ru_maxrss`` keeps the forked parent's resident size across exec (every child would show the bench's own)."""


def cli_run(*args: str) -> tuple[float, float]:
    """Run ``wcfmi run ARGS`` in a child process: (its printed run time [s], its peak RSS [MiB])."""
    done = subprocess.run([sys.executable, "-c", CLI_CHILD, "run", *args], capture_output=True, text=True,
                          check=True)
    lines = done.stdout.splitlines()
    wall = next(float(line.split()[2]) for line in lines if line.startswith("run time "))
    return wall, int(lines[-1].split()[1]) / 1024


def demo_output(repeat: int) -> None:
    """The native demo (``wcfmi run --native``, 20 s) without and with every point written to a CSV."""
    with tempfile.TemporaryDirectory(prefix="bench-out-") as folder:
        out = str(Path(folder) / "run.csv")
        walls: dict[str, list[float]] = {"no --output": [], "--output run.csv": []}
        for _ in range(repeat):  # interleaved, so that a load on the shared machine weighs on both alike
            walls["no --output"].append(cli_run("--native")[0])
            walls["--output run.csv"].append(cli_run("--native", "--output", out)[0])
        rows = Path(out).read_text().count("\n") - 1
    bare, written = (statistics.median(w) for w in walls.values())
    print(f"native demo (wcfmi run --native, 20 s at 1 kHz), run time, median of {repeat}: no --output "
          f"{bare:.3f} s ({20 / bare:.0f}x real time), --output run.csv ({rows} rows) {written:.3f} s "
          f"({20 / written:.0f}x real time): ratio {written / bare:.2f} (goal <= 1.3)")


def memory(minutes: float, suffix: str = ".csv") -> None:
    """Peak RSS of ``wcfmi run --native`` for ``minutes`` simulated minutes, every point streamed to a file."""
    with tempfile.TemporaryDirectory(prefix="bench-mem-") as folder:
        out = Path(folder) / f"all{suffix}"
        wall, rss = cli_run("--native", "--stop-time", str(60 * minutes), "--output", str(out))
        size = out.stat().st_size
    bare, bare_rss = cli_run("--native", "--stop-time", str(60 * minutes))
    print(f"memory: wcfmi run --native, {minutes:g} simulated min at 1 kHz, every point streamed to "
          f"{suffix[1:].upper()} ({size / 2**20:.0f} MiB): peak RSS {rss:.0f} MiB (goal < 300 MiB), run time "
          f"{wall:.1f} s; without --output {bare_rss:.0f} MiB, {bare:.1f} s (ratio {wall / bare:.2f}, one run each)")


def masters(args: argparse.Namespace) -> None:
    """The masters side by side (median of ``--repeat``)."""
    n = round(args.seconds / H)
    native = native_ssp(Path(tempfile.mkdtemp(prefix="bench-native-ssp-")))
    build = installed_build()
    runs: dict[str, list[float]] = {}
    cases: list[tuple[str, Any]] = [
        ("wcfmi.master, no recording", lambda: ours(args.seconds, False)),
        ("wcfmi.master, every output recorded", lambda: ours(args.seconds, True)),
        (f"wcfmi.master --in-process, recorded, {build}", lambda: ours(args.seconds, True, True)),
        ("wcfmi.master --in-process, recorded, FMUs' pure sources",
         lambda: ours(args.seconds, True, True, own_sources=True)),
        (NATIVE, lambda: ours(args.seconds, True, native=True)),
        (NATIVE_PY, lambda: ours(args.seconds, True, native=True, c_loop=False)),
        ("libcosimpy (same SSP)", lambda: libcosim(args.seconds)),
        (COSIM_NATIVE, lambda: libcosim(args.seconds, native)),
        ("plain fmpy loop", lambda: plain_fmpy(args.seconds)),
        ("FMU calls alone, no coupling (floor)", lambda: floor(args.seconds)),
        (f"models wired in Python (no FMI), {build}", lambda: direct(args.seconds)),
    ]
    for _ in range(args.repeat):  # interleaved, so that a load on the shared machine weighs on all alike
        for name, case in cases:
            try:
                runs.setdefault(name, []).append(case())
            except ImportError as err:
                print(f"{name}: skipped ({err})")
    rows = [(name, statistics.median(walls)) for name, walls in runs.items()]
    print(f"ergometer, 6 FMUs, h = 1 ms, {args.seconds:g} s simulated ({n} macro steps), median of {args.repeat} "
          "runs; FMUs through their binaries run their embedded pure-Python sources:")
    best = rows[0][1]
    for name, wall in rows:
        print(f"  {name:<58} {wall / n * 1e6:8.1f} us/step  {args.seconds / wall:6.1f}x real time  "
              f"{wall / best:5.2f}x ours")
    walls = dict(rows)
    if NATIVE in walls:
        print(f"native FMUs + C loop: {walls[cases[1][0]] / walls[NATIVE]:.1f}x the Python FMUs (recorded), "
              f"{walls[NATIVE_PY] / walls[NATIVE]:.1f}x the native FMUs stepped from Python, "
              + (f"{walls[COSIM_NATIVE] / walls[NATIVE]:.1f}x libcosimpy on the same native SSP"
                 if COSIM_NATIVE in walls else "libcosimpy not installed"))
    shutil.rmtree(native.parent, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per master (default 10)")
    parser.add_argument("--memory-minutes", type=float, nargs="+", default=[10.0, 60.0], metavar="MIN",
                        help="simulated minutes of each memory run (default 10 60)")
    parser.add_argument("--memory-format", choices=("csv", "mat"), default="csv", help="file of the memory run")
    parser.add_argument("--skip-memory", action="store_true")
    parser.add_argument("--only-output", action="store_true", help="only the --output and memory rows")
    parser.add_argument("--repeat", type=int, default=5, help="runs of each master, their median kept (default 5)")
    args = parser.parse_args()
    from wcfmi.checkout import ensure_fmus

    ensure_fmus(SSP)
    if not args.only_output:
        masters(args)
    demo_output(3)
    if not args.skip_memory:
        for minutes in args.memory_minutes:
            memory(minutes, f".{args.memory_format}")
    self_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"(this process: peak RSS {self_rss:.0f} MiB)")


if __name__ == "__main__":
    main()
