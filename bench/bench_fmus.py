"""Benchmark of the FMUs: per-step cost of each FMU through fmpy against its model called directly.

Run: ``.venv/bin/python bench/bench_fmus.py`` (builds the FMUs into a temporary folder first). For each FMU, one
step through fmpy is ``setReal`` (all inputs) + ``doStep`` + ``getReal``/``getBoolean`` (all outputs), the way a
master exchanges every step; directly, it is ``model.step(state, inputs, h)``, once on the installed build
(compiled with mypyc unless installed with WCFMI_PURE=1) and once on the pure sources that the FMU itself runs,
so that the FMU's overhead is measured against the same code. Another column calls the same FMI functions on
buffers prepared once (raw ctypes), the floor for a master. All run the same varied inputs, side by side in this
one run; the figures are medians over repeats, in µs per step.
"""

from __future__ import annotations

import ctypes
import math
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from builds import installed_build, pure_module, pure_package
from wcfmi.fmi.builder import build_all
from wcfmi.models.biofeedback import Biofeedback
from wcfmi.models.caster import CasterEstimator
from wcfmi.models.compensator import Compensator
from wcfmi.models.motor import MotorPlant
from wcfmi.models.propulsion.synthetic import SyntheticUser
from wcfmi.models.pushrim import PushrimCompensator
from wcfmi.models.wheelchair import Wheelchair

H, STEPS, REPEATS = 1e-3, 2000, 7

MODELS: dict[str, Callable[[], Any]] = {
    "Wheelchair": Wheelchair, "CasterEstimator": CasterEstimator, "PushrimCompensator": PushrimCompensator,
    "MotorPlant": MotorPlant, "Compensator": Compensator, "Biofeedback": Biofeedback, "User": SyntheticUser,
}
SOURCES = {"Wheelchair": "wheelchair", "CasterEstimator": "caster", "PushrimCompensator": "pushrim",
           "MotorPlant": "motor", "Compensator": "compensator", "Biofeedback": "biofeedback",
           "User": "propulsion.synthetic"}
"""The module of each model, for its pure copy."""


IMPEDANCE = {"N.m/rad": 27.0, "N.m.s/rad": 1.8, "kg.m2": 0.14}
"""Scale of the plant's hand impedance inputs by unit: about the default hand's K_h, B_h, I_h at the axle."""


def inputs_of(model: Any) -> list[tuple[float, ...]]:
    """Varied inputs: sines scaled by unit, contact as a square wave, angles growing."""
    rows = []
    for k in range(STEPS):
        t, row = k * H, []
        for j, s in enumerate(model.INPUTS):
            wave = math.sin(2 * math.pi * (0.6 + 0.37 * j) * t + 0.7 * j)
            if s.name.startswith("contact"):
                row.append(1.0 if wave > 0 else 0.0)
            elif s.name.startswith("theta"):
                row.append(2.0 * t + 0.3 * wave)
            elif s.unit in IMPEDANCE:  # the hand's impedance (P4): on the rim or off it, as a contact switches
                row.append(IMPEDANCE[s.unit] if wave > 0 else 0.0)
            else:
                row.append({"N.m": 8.0, "N": 30.0, "rad": 0.8, "rad/s": 3.0, "1": 0.5}.get(s.unit, 1.0) * wave)
        rows.append(tuple(row))
    return rows


def direct(model: Any, rows: list[tuple[float, ...]]) -> float:
    """Seconds per step of the model called directly."""
    step, state = model.step, model.initial_state()
    started = time.perf_counter()
    for k, row in enumerate(rows):  # t = k h, as the master gives it (the user's pushes read it)
        state, _ = step(state, row, H, k * H)
    return (time.perf_counter() - started) / len(rows)


def through_fmpy(folder: Path, rows: list[tuple[float, ...]], instance: int, *, raw: bool = False) -> float:
    """Seconds per step through fmpy (set inputs, doStep, get outputs) of a freshly initialized instance.

    ``raw``: the FMI functions of fmpy's loaded library called on arrays prepared once (the floor a master that
    prepares its buffers reaches), instead of fmpy's methods (which build ctypes arrays and check every call).
    """
    md = read_model_description(str(folder / "modelDescription.xml"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=f"bench{instance}")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    u = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    y_real = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    y_bool = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Boolean"]
    if raw:
        per_step = _raw_loop(fmu, u, y_real, y_bool, rows)
    else:
        set_real, do_step, get_real, get_boolean = fmu.setReal, fmu.doStep, fmu.getReal, fmu.getBoolean
        started = time.perf_counter()
        for k, row in enumerate(rows):
            set_real(u, row)
            do_step(k * H, H)
            get_real(y_real)
            if y_bool:
                get_boolean(y_bool)
        per_step = (time.perf_counter() - started) / len(rows)
    fmu.terminate()
    fmu.freeInstance()
    return per_step


def _raw_loop(fmu: Any, u: list[int], y_real: list[int], y_bool: list[int], rows: list[tuple[float, ...]]) -> float:
    dll, c = fmu.dll, fmu.component
    u_vr, u_val = (ctypes.c_uint * len(u))(*u), (ctypes.c_double * len(u))()
    y_vr, y_val = (ctypes.c_uint * len(y_real))(*y_real), (ctypes.c_double * len(y_real))()
    b_vr, b_val = (ctypes.c_uint * len(y_bool))(*y_bool), (ctypes.c_int * len(y_bool))()
    set_real, do_step, get_real, get_boolean = dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal, dll.fmi2GetBoolean
    n_u, n_y, n_b = len(u), len(y_real), len(y_bool)
    started = time.perf_counter()
    for k, row in enumerate(rows):
        u_val[:] = list(row)
        status = set_real(c, u_vr, n_u, u_val) | do_step(c, k * H, H, 1) | get_real(c, y_vr, n_y, y_val)
        if n_b:
            status |= get_boolean(c, b_vr, n_b, b_val)
        if status:
            raise RuntimeError(f"FMI status {status} at step {k}")
    return (time.perf_counter() - started) / len(rows)


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="wcfmi_bench_") as tmp:
        built = {p.stem: p for p in build_all(Path(tmp) / "fmus")}
        package = pure_package(Path(tmp) / "pure")
        print(f"per-step cost, median of {REPEATS} runs of {STEPS} steps (h = {H} s), Python {sys.version.split()[0]}")
        print(f"direct: the installed models, {installed_build()}; pure: the same sources as plain Python, which the"
              " FMUs run (through pythonfmu's binary); ratios to pure")
        print(f"{'FMU':<20}{'direct [µs]':>12}{'pure [µs]':>11}{'fmpy [µs]':>11}{'ratio':>7}{'overhead [µs]':>15}"
              f"{'raw ctypes [µs]':>17}{'ratio':>7}")
        for name, make in MODELS.items():
            folder = Path(extract(str(built[name]), unzipdir=str(Path(tmp) / name)))
            make_pure = getattr(pure_module(package, SOURCES[name]), make.__name__)
            rows = [make().Inputs._make(row) for row in inputs_of(make())]
            d, p, f, raw = [], [], [], []
            for r in range(REPEATS):  # interleaved, so that all see the same machine load
                d.append(direct(make(), rows))
                p.append(direct(make_pure(), [tuple(row) for row in rows]))
                f.append(through_fmpy(folder, rows, 2 * r))
                raw.append(through_fmpy(folder, rows, 2 * r + 1, raw=True))
            md, mp, mf, mr = (statistics.median(x) * 1e6 for x in (d, p, f, raw))
            print(f"{name:<20}{md:>12.2f}{mp:>11.2f}{mf:>11.2f}{mf / mp:>7.2f}{mf - mp:>15.2f}{mr:>17.2f}"
                  f"{mr / mp:>7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
