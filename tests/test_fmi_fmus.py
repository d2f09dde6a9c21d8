"""Tier (c): the built FMUs, validated and simulated through fmpy and libcosimpy (built once per session)."""

from __future__ import annotations

import ctypes
import math
import subprocess
import sys
import textwrap
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import PROPULSION_CSV, needs

needs("fmpy", "pythonfmu")

import fmpy  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Discard,
)
from fmpy.validation import validate_fmu  # noqa: E402

from wcfmi.fmi.builder import FMU_SCRIPTS, build_all, build_fmu, fmu_scripts  # noqa: E402
from wcfmi.models.biofeedback import Biofeedback  # noqa: E402
from wcfmi.models.caster import CasterEstimator, CasterParams  # noqa: E402
from wcfmi.models.compensator import Compensator  # noqa: E402
from wcfmi.models.motor import MotorPlant  # noqa: E402
from wcfmi.models.propulsion.synthetic import SyntheticUser  # noqa: E402
from wcfmi.models.pushrim import PushrimCompensator  # noqa: E402
from wcfmi.models.wheelchair import ChairParams, Wheelchair  # noqa: E402

H = 1e-3

# The model each FMU wraps, called directly: (factory, initial state from the first inputs).
REFERENCES: dict[str, tuple[Callable[[], Any], Callable[[Any, Any], Any]]] = {
    "Wheelchair": (lambda: Wheelchair(ChairParams()), lambda m, u: m.initial_state()),
    "CasterEstimator": (lambda: CasterEstimator(CasterParams()), lambda m, u: m.initial_state()),
    "PushrimCompensator": (lambda: PushrimCompensator(), lambda m, u: m.initial_state()),
    "MotorPlant": (lambda: MotorPlant(), lambda m, u: m.initial_state()),
    "Compensator": (lambda: Compensator(), lambda m, u: m.initial_state()),
    "Biofeedback": (lambda: Biofeedback(), lambda m, u: m.initial_state_for(u)),
    "User": (lambda: SyntheticUser(), lambda m, u: m.initial_state()),
}

FAULTY_SCRIPT = '''
"""Test FMU whose model raises inside its step when the input ``fail`` is 1."""

from dataclasses import dataclass
from typing import NamedTuple

from wcfmi.fmi import ModelSlave
from wcfmi.models.base import Model, Parameters, param, signal


@dataclass(frozen=True)
class FaultyParams(Parameters):
    gain: float = param(1.0, "1", "gain", gt=0.0)


class FaultyState(NamedTuple):
    x: float = 0.0


class FaultyInputs(NamedTuple):
    u: float = signal(0.0, "1", "input")
    fail: float = signal(0.0, "1", "1: the step raises")


class FaultyOutputs(NamedTuple):
    x: float = signal(0.0, "1", "integral of u")


class FaultyModel(Model[FaultyParams, FaultyState, FaultyInputs, FaultyOutputs]):
    State, Inputs, Outputs = FaultyState, FaultyInputs, FaultyOutputs

    def advance(self, state, inputs, h):
        if inputs.fail > 0.5:
            return FaultyState(1.0 / 0.0)
        return FaultyState(state.x + self.params.gain * inputs.u * h)

    def outputs(self, state):
        return FaultyOutputs(state.x)


class Faulty(ModelSlave):
    model = FaultyModel
    parameters = FaultyParams
'''


# --- fixtures: build once, extract once ---------------------------------------------------------------


@pytest.fixture(scope="module")
def built(built_fmus: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The session's FMUs and one whose model fails on purpose (``Faulty``)."""
    script = tmp_path_factory.mktemp("faulty") / "faulty.py"
    script.write_text(FAULTY_SCRIPT)
    return {**built_fmus, "Faulty": build_fmu(script, script.parent)}


@pytest.fixture(scope="module")
def unzipped(built: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("unzipped")
    return {name: Path(extract(str(path), unzipdir=str(root / name))) for name, path in built.items()}


MODEL_FMUS = sorted(REFERENCES)


# --- an fmpy host that records the FMU's log ----------------------------------------------------------


class Host:
    """One FMU instance through fmpy's low-level API, with its log messages kept as (status, text)."""

    def __init__(self, folder: Path, name: str = "inst", *, start: dict[str, Any] | None = None) -> None:
        self.md = read_model_description(str(folder / "modelDescription.xml"))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages: list[tuple[int, str]] = []

        def logger(env: object, instance: bytes, status: int, category: bytes, message: bytes) -> None:
            self.messages.append((status, message.decode("utf-8", "replace")))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(callbacks))
        self._callbacks = callbacks
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(folder),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for key, value in (start or {}).items():
            self.set(key, value)
        self.fmu.exitInitializationMode()
        self.inputs = [v for v in self.md.modelVariables if v.causality == "input"]
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]
        self.t = 0.0

    def set(self, name: str, value: Any) -> None:
        v = self.vars[name]
        if v.type == "Enumeration" and isinstance(value, str):  # by its item's name
            value = next(int(i.value) for i in v.declaredType.items if i.name == value)
        setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
                  "String": self.fmu.setString, "Enumeration": self.fmu.setInteger}[v.type]
        setter([v.valueReference], [value])

    def read(self) -> list[float]:
        """All outputs, Booleans as 0.0/1.0, in model-description order."""
        reals = [v.valueReference for v in self.outputs if v.type == "Real"]
        bools = [v.valueReference for v in self.outputs if v.type == "Boolean"]
        values = dict(zip(reals, self.fmu.getReal(reals), strict=True)) if reals else {}
        if bools:
            values.update(zip(bools, map(float, self.fmu.getBoolean(bools)), strict=True))
        return [values[v.valueReference] for v in self.outputs]

    def step(self, k: int, inputs: list[float]) -> list[float]:
        self.fmu.setReal([v.valueReference for v in self.inputs], inputs)
        self.fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        return self.read()

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()

    def text(self) -> str:
        return "\n".join(m for _, m in self.messages)


def signal(name: str, unit: str, t: float, k: int) -> float:
    """A deterministic, varied test input for an input of this name and unit."""
    phase, freq = 0.7 * k, 0.6 + 0.37 * k
    if name.startswith("contact"):
        return 1.0 if math.sin(2 * math.pi * 0.7 * t + phase) > 0 else 0.0
    if name.startswith("theta"):
        return 2.0 * t + 0.3 * math.sin(2 * math.pi * freq * t + phase)
    if name[:3] in ("K_h", "B_h", "I_h"):  # a hand impedance (>= 0), on and off the rim
        return {"K_h": 21.9, "B_h": 1.46, "I_h": 0.109}[name[:3]] if math.sin(2 * math.pi * 0.7 * t) > 0 else 0.0
    amplitude = {"N.m": 8.0, "N": 30.0, "rad": 0.8, "rad/s": 3.0, "1": 0.5}.get(unit, 1.0)
    return amplitude * math.sin(2 * math.pi * freq * t + phase) + 0.2 * amplitude


def input_rows(model_cls: Any, n: int) -> list[list[float]]:
    return [[signal(s.name, s.unit, k * H, j) for j, s in enumerate(model_cls.INPUTS)] for k in range(n)]


def reference(name: str, n: int) -> tuple[list[list[float]], np.ndarray]:
    """Inputs of n steps and the outputs of the model called directly (row k: after step k)."""
    factory, initial = REFERENCES[name]
    model = factory()
    rows = input_rows(type(model), n)
    state = initial(model, model.Inputs())
    out = []
    for k in range(n):
        state, y = model.step(state, model.Inputs._make(rows[k]), H, k * H)
        out.append([float(v) for v in y])
    return rows, np.array(out)


# --- validation and metadata --------------------------------------------------------------------------


def test_every_script_is_built(built: dict[str, Path]) -> None:
    assert {p.stem for p in fmu_scripts(FMU_SCRIPTS)} == {"biofeedback", "caster_estimator", "compensator",
                                                         "motor_plant", "pushrim_compensator", "user",
                                                         "wheelchair", "can_drive"}
    assert set(built) == {*REFERENCES, "Faulty", "CanDrive"}


@pytest.mark.parametrize("name", [*MODEL_FMUS, "Faulty"])
def test_fmpy_validation_finds_no_problem(built: dict[str, Path], name: str) -> None:
    assert validate_fmu(str(built[name])) == []


@pytest.mark.parametrize("name", MODEL_FMUS)
def test_model_description_is_complete(built: dict[str, Path], name: str) -> None:
    md = read_model_description(str(built[name]))
    units = {u.name: u for u in md.unitDefinitions}
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
        if v.causality == "output":
            assert v.initial == "exact" and v.start is not None, v.name
            assert v.variability == ("continuous" if v.type == "Real" else "discrete"), v.name
        if v.unit == "rad":
            assert v.displayUnit == "deg", v.name
    with zipfile.ZipFile(built[name]) as zf:
        names = zf.namelist()
        requirements = zf.read("resources/requirements.txt").decode().split()
    module = [n for n in names if n.startswith("resources/wcfmi_fmu_") and n.endswith(".py")]
    assert len(module) == 1 and "numpy" in requirements
    assert not any(n.startswith("resources/wcfmi/") for n in names)  # the embedded package has its own name


def test_display_units_and_booleans(built: dict[str, Path]) -> None:
    motor = {v.name: v for v in read_model_description(str(built["MotorPlant"])).modelVariables}
    assert motor["omega_L"].displayUnit == "rpm" and motor["theta_L"].displayUnit == "deg"
    assert motor["sat_L"].type == "Boolean" and motor["sat_L"].variability == "discrete"
    chair = {v.name: v for v in read_model_description(str(built["Wheelchair"])).modelVariables}
    assert chair["m"].unit == "kg" and chair["m"].min == "0.0" and chair["dynamics"].type == "Enumeration"
    assert [(i.name, i.value) for i in chair["dynamics"].declaredType.items] == [("WSC", "1"), ("WSL", "2"),
                                                                                  ("IRE", "3")]
    units = {u.name: u for u in read_model_description(str(built["Wheelchair"])).unitDefinitions}
    assert (units["N.m"].baseUnit.kg, units["N.m"].baseUnit.m, units["N.m"].baseUnit.s) == (1, 2, -2)


def test_two_builds_are_identical(built: dict[str, Path], tmp_path: Path) -> None:
    again = build_all(tmp_path)
    for path in again:
        with zipfile.ZipFile(path) as a, zipfile.ZipFile(built[path.stem]) as b:
            assert a.read("modelDescription.xml") == b.read("modelDescription.xml")
        assert path.read_bytes() == built[path.stem].read_bytes()


def test_a_build_ignores_the_same_package_loaded_from_another_fmu(tmp_path: Path) -> None:
    """An FMU loaded before (pythonfmu imports its package by name) may have left that name in sys.modules,
    pointing at a folder since removed; building an FMU embedding the same package must not import from it."""
    import types

    from wcfmi.fmi.builder import vendored_for

    script = FMU_SCRIPTS / "pushrim_compensator.py"
    name = vendored_for(script).name
    gone = types.ModuleType(name)
    gone.__path__ = [str(tmp_path / "removed" / name)]  # a package whose folder is gone
    sys.modules[name] = gone
    try:
        assert build_fmu(script, tmp_path).name == "PushrimCompensator.fmu"
        assert sys.modules[name] is gone  # the host's modules are left as they were
    finally:
        del sys.modules[name]


# --- each FMU alone gives its model's trajectory ------------------------------------------------------


@pytest.mark.parametrize("name", MODEL_FMUS)
def test_trajectory_equals_the_model_called_directly(unzipped: dict[str, Path], name: str) -> None:
    rows, expected = reference(name, 1500)
    host = Host(unzipped[name])
    try:
        got = np.array([host.step(k, row) for k, row in enumerate(rows)])
    finally:
        host.close()
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)
    assert np.ptp(expected, axis=0).max() > 0.0  # the inputs really drive the model


# --- state: save, restore, serialize, restore in a fresh instance --------------------------------------

STATE_CASES: list[tuple[str, dict[str, Any]]] = [(name, {}) for name in MODEL_FMUS] + [("User", {"source": "playback",
                                                               "recording_L": str(PROPULSION_CSV)})]


def _run(host: Host, rows: list[list[float]], k0: int, k1: int) -> np.ndarray:
    return np.array([host.step(k, rows[k]) for k in range(k0, k1)])


@pytest.mark.parametrize(("name", "start"), STATE_CASES, ids=[c[0] + ("-playback" if c[1] else "")
                                                              for c in STATE_CASES])
def test_state_restores_exactly(unzipped: dict[str, Path], name: str, start: dict[str, Any]) -> None:
    factory, _ = REFERENCES[name]
    rows = input_rows(type(factory()), 2000)
    host = Host(unzipped[name], start=start)
    fresh = None
    try:
        _run(host, rows, 0, 1000)
        saved = host.fmu.getFMUstate()
        first = _run(host, rows, 1000, 2000)
        host.fmu.setFMUstate(saved)
        again = _run(host, rows, 1000, 2000)
        np.testing.assert_array_equal(again, first)
        blob = host.fmu.serializeFMUstate(saved)
        host.fmu.setFMUstate(host.fmu.deSerializeFMUstate(blob))
        np.testing.assert_array_equal(_run(host, rows, 1000, 2000), first)
        host.fmu.freeFMUstate(saved)
        fresh = Host(unzipped[name], "fresh")
        fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(blob))
        np.testing.assert_array_equal(_run(fresh, rows, 1000, 2000), first)
        assert not [m for s, m in host.messages + fresh.messages if s >= 2]
    finally:
        host.close()
        if fresh is not None:
            fresh.close()


# --- bad inputs, bad parameters, exceptions -----------------------------------------------------------


def test_nan_input_is_a_discard_naming_the_variable(unzipped: dict[str, Path]) -> None:
    host = Host(unzipped["Wheelchair"])
    try:
        host.step(0, [10.0, 10.0, 0.0, 0.0])
        before = host.read()
        with pytest.raises(FMICallException) as info:
            host.step(1, [math.nan, 10.0, 0.0, 0.0])
        assert info.value.status == fmi2Discard
        assert "M_L = nan N.m" in host.text() and "discarded" in host.text()
        assert host.read() == before  # the state is kept: the host may retry
        host.step(1, [10.0, 10.0, 0.0, 0.0])  # and the instance goes on
    finally:
        host.close()


@pytest.mark.parametrize(("name", "start", "expected"), [
    ("Wheelchair", {"m": -1.0}, "ChairParams.m = -1.0 kg: must be > 0"),
    ("Wheelchair", {"dynamics": 4}, "ChairParams.dynamics = 4: must be one of 1 (WSC), 2 (WSL), 3 (IRE)"),
    ("CasterEstimator", {"feed": 0}, "CasterParams.feed = 0: must be one of 1 (speed), 2 (angle)"),
    ("User", {"source": "playback", "recording_L": "/no/such/file.csv"}, "/no/such/file.csv: no such recording"),
    ("User", {"source": "playback", "recording_L": str(PROPULSION_CSV.with_name("README.md"))}, "RecordingError"),
])
def test_invalid_parameter_is_an_error_at_initialization(unzipped: dict[str, Path], name: str,
                                                          start: dict[str, Any], expected: str) -> None:
    host = Host(unzipped[name], start=start)
    try:
        errors = [m for s, m in host.messages if s == 3]
        assert errors and "initialization failed" in errors[0] and expected in errors[0]
        with pytest.raises(FMICallException):  # every step is refused, the reason repeated
            host.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=H)
        assert "step refused" in host.messages[-1][1] and expected in host.messages[-1][1]
    finally:
        host.close()


HOST_SURVIVES = textwrap.dedent('''
    import gc, sys
    sys.path.insert(0, {tests!r})
    from test_fmi_fmus import Host
    from pathlib import Path
    faulty, chair = Path({faulty!r}), Path({chair!r})
    for round in range(3):
        host = Host(faulty, f"faulty{{round}}")
        host.step(0, [1.0, 0.0])
        try:
            host.step(1, [1.0, 1.0])
            raise SystemExit("the exception in the model was not reported")
        except Exception as err:
            assert err.status == 2, err
        try:
            host.step(2, [1.0, 0.0])
            raise SystemExit("the instance stepped on after an error")
        except Exception as err:
            assert err.status == 2, err
        errors = [m for s, m in host.messages if s == 3]
        assert "ZeroDivisionError" in errors[0] and "step refused" in errors[-1], host.messages
        host.close()
        gc.collect()
        other = Host(chair, f"chair{{round}}")
        for k in range(200):
            out = other.step(k, [10.0, 10.0, 0.0, 0.0])
        other.close()
        gc.collect()
    print("survived", out[4])
''')


def test_exception_in_a_model_is_an_error_and_the_host_survives(unzipped: dict[str, Path]) -> None:
    code = HOST_SURVIVES.format(tests=str(Path(__file__).parent), faulty=str(unzipped["Faulty"]),
                                chair=str(unzipped["Wheelchair"]))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:] + done.stdout[-2000:]
    assert done.stdout.startswith("survived ")


# --- several instances and several FMUs in one process -------------------------------------------------


def test_two_instances_of_one_fmu_are_independent(unzipped: dict[str, Path]) -> None:
    rows, expected = reference("Wheelchair", 600)
    a, b = Host(unzipped["Wheelchair"], "a"), Host(unzipped["Wheelchair"], "b", start={"dynamics": "IRE"})
    ire = Wheelchair(ChairParams(dynamics="IRE"))
    state = ire.initial_state()
    try:
        for k, row in enumerate(rows):
            ya = a.step(k, row)
            yb = b.step(k, [-x for x in row])
            state, y = ire.step(state, tuple(-x for x in row), H)
            np.testing.assert_allclose(ya, expected[k], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(yb, y, rtol=1e-12, atol=1e-12)
    finally:
        a.close()
        b.close()


def test_all_fmus_in_one_process_run_independently(unzipped: dict[str, Path]) -> None:
    n = 400
    cases = {name: reference(name, n) for name in MODEL_FMUS}
    hosts = {name: Host(unzipped[name], name) for name in MODEL_FMUS}
    try:
        for k in range(n):
            for name, host in hosts.items():
                rows, expected = cases[name]
                np.testing.assert_allclose(host.step(k, rows[k]), expected[k], rtol=1e-12, atol=1e-12)
    finally:
        for host in hosts.values():
            host.close()


# --- libcosimpy ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def libcosim() -> Iterator[Any]:
    needs("libcosimpy")
    import libcosimpy
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    yield libcosimpy


@pytest.mark.parametrize("name", MODEL_FMUS)
def test_libcosimpy_steps_every_fmu_like_fmpy(built: dict[str, Path], unzipped: dict[str, Path],
                                              libcosim: Any, name: str) -> None:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    n = 300
    rows, expected = reference(name, n)
    execution = CosimExecution.from_step_size(step_size=round(H * 1e9))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(built[name]), instance_name=name))
    observer, manipulator = CosimObserver.create_last_value(), CosimManipulator.create_override()
    execution.add_observer(observer)
    execution.add_manipulator(manipulator)
    md = read_model_description(str(built[name]))
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    got = []
    for k in range(n):
        manipulator.slave_real_values(index, inputs, rows[k])
        assert execution.step()
        reals = dict(zip([v.valueReference for v in outputs if v.type == "Real"], observer.last_real_values(
            index, [v.valueReference for v in outputs if v.type == "Real"]), strict=True))
        bools = [v.valueReference for v in outputs if v.type == "Boolean"]
        if bools:
            reals.update(zip(bools, map(float, observer.last_boolean_values(index, bools)), strict=True))
        got.append([reals[v.valueReference] for v in outputs])
    host = Host(unzipped[name])
    try:
        through_fmpy = np.array([host.step(k, row) for k, row in enumerate(rows)])
    finally:
        host.close()
    # libcosim hands over steps from integer nanoseconds: they may differ from 1e-3 s by an ulp.
    np.testing.assert_allclose(np.array(got), through_fmpy, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.array(got), expected, rtol=1e-12, atol=1e-12)


# --- a non-Python host (C), started as the README says ------------------------------------------------

C_HOST = r"""
/* A minimal non-Python FMI 2.0 co-simulation master: dlopen the FMU binary, step it, print one output. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...) {
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s %d] ", name, status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

typedef fmi2Component (*instantiate_t)(const char *, int, const char *, const char *, const fmi2CallbackFunctions *,
                                       int, int);
typedef fmi2Status (*setup_t)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*mode_t_)(fmi2Component);
typedef fmi2Status (*set_real_t)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
typedef fmi2Status (*get_real_t)(fmi2Component, const fmi2ValueReference *, size_t, double *);
typedef fmi2Status (*do_step_t)(fmi2Component, double, double, int);
typedef void (*free_t)(fmi2Component);

static void *load(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "no %s\n", name); exit(2); }
    return f;
}

int main(int argc, char **argv) {
    /* argv: binary, resources URI, GUID, input vr, output vr, steps */
    if (argc != 7) { fprintf(stderr, "usage: host BINARY RESOURCE_URI GUID IN_VR OUT_VR STEPS\n"); return 2; }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    instantiate_t fmi2Instantiate = (instantiate_t)load(lib, "fmi2Instantiate");
    setup_t fmi2SetupExperiment = (setup_t)load(lib, "fmi2SetupExperiment");
    mode_t_ fmi2EnterInitializationMode = (mode_t_)load(lib, "fmi2EnterInitializationMode");
    mode_t_ fmi2ExitInitializationMode = (mode_t_)load(lib, "fmi2ExitInitializationMode");
    mode_t_ fmi2Terminate = (mode_t_)load(lib, "fmi2Terminate");
    set_real_t fmi2SetReal = (set_real_t)load(lib, "fmi2SetReal");
    get_real_t fmi2GetReal = (get_real_t)load(lib, "fmi2GetReal");
    do_step_t fmi2DoStep = (do_step_t)load(lib, "fmi2DoStep");
    free_t fmi2FreeInstance = (free_t)load(lib, "fmi2FreeInstance");
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("c_host", 1, argv[3], argv[2], &callbacks, 0, 1);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 4; }
    fmi2ValueReference in = (fmi2ValueReference)atoi(argv[4]), out = (fmi2ValueReference)atoi(argv[5]);
    int steps = atoi(argv[6]);
    double u = 10.0, y = 0.0;
    if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) || fmi2EnterInitializationMode(c) || fmi2ExitInitializationMode(c))
        return 5;
    for (int k = 0; k < steps; k++) {
        if (fmi2SetReal(c, &in, 1, &u) || fmi2DoStep(c, k * 1e-3, 1e-3, 1)) {
            fprintf(stderr, "step %d failed\n", k);
            return 6;
        }
    }
    fmi2GetReal(c, &out, 1, &y);
    printf("%.17g\n", y);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    dlclose(lib);
    fflush(stdout);
    _exit(0); /* skip the exit handlers: numpy's libgfortran finalizer aborts after pythonfmu's interpreter */
}
"""


def test_a_c_host_runs_an_fmu_with_libpython_preloaded(unzipped: dict[str, Path], tmp_path: Path) -> None:
    import os
    import shutil
    import site
    import sysconfig

    libpython = Path(str(sysconfig.get_config_var("LIBDIR"))) / str(sysconfig.get_config_var("INSTSONAME"))
    if shutil.which("gcc") is None or not libpython.is_file():
        pytest.skip("needs gcc and a shared libpython")
    (tmp_path / "host.c").write_text(C_HOST)
    subprocess.run(["gcc", "-O1", "-o", str(tmp_path / "host"), str(tmp_path / "host.c"), "-ldl"], check=True)
    folder = unzipped["Wheelchair"]
    md = read_model_description(str(folder / "modelDescription.xml"))
    vr = {v.name: str(v.valueReference) for v in md.modelVariables}
    argv = [str(tmp_path / "host"), str(folder / "binaries" / "linux64" / "Wheelchair.so"),
            (folder / "resources").as_uri(), md.guid, vr["M_L"], vr["v"], "1000"]
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME")}
    alone = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=120)
    assert alone.returncode != 0 and "undefined symbol" in alone.stderr  # the binary needs libpython
    env.update(LD_PRELOAD=str(libpython), PYTHONPATH=os.pathsep.join(site.getsitepackages()))
    done = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    chair = Wheelchair(ChairParams())
    state = chair.initial_state()
    for _ in range(1000):
        state, y = chair.step(state, (10.0, 0.0, 0.0, 0.0), H)
    assert float(done.stdout) == y.v
