"""Every native FMU, from any host: fmpy validates and simulates it as its Python twin, its status semantics and
FMU state hold, and a plain C host (no Python in the process) and a sanitizer build run it without a finding.

The native FMUs are built once for the module (``native_fmus``), the Python ones once per session
(``built_fmus``); every test is
parametrized over the models that have a kernel, so a kernel that lands is covered without a change here.
"""

from __future__ import annotations

import ctypes
import math
import re
import shutil
import subprocess
import zipfile
from functools import partial
from pathlib import Path
from typing import Any
from xml.etree.ElementTree import Element, fromstring, tostring

import numpy as np
import pytest

from conftest import needs

needs("fmpy")

from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from native_slave import Slave  # noqa: E402
from wcfmi.native.build import (  # noqa: E402
    FMU_CFLAGS,
    SANITIZE,
    build_all_native,
    build_native_fmu,
    fmi_headers,
    native_scripts,
    plan_platforms,
)
from wcfmi.native.layout import fmu_class, header, layout_of_fmu  # noqa: E402

NAMES = [fmu_class(script).__name__ for script in native_scripts()]
HOST = Path(__file__).parent / "data" / "native" / "host.c"
PLAYBACK_HOST = HOST.with_name("playback_host.c")
DISCARD, ERROR, FATAL = 2, 3, 4


@pytest.fixture(scope="module")
def native_fmus(portable_native_fmus: dict[str, Path]) -> dict[str, Path]:
    """Every native FMU (each model with a kernel), built once from this checkout, by model name."""
    return portable_native_fmus


@pytest.fixture(scope="module")
def native_twins(built_fmus: dict[str, Path]) -> dict[str, Path]:
    """The Python FMU of every model that has a native FMU (the session's), by model name."""
    return {name: built_fmus[name] for name in NAMES}


@pytest.fixture(scope="module")
def unzipped(native_fmus: dict[str, Path], native_twins: dict[str, Path],
             tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every native FMU extracted (key: name), and its Python twin (key: ``python/<name>``)."""
    out = tmp_path_factory.mktemp("native_unzipped")
    found = {name: Path(extract(str(fmu), unzipdir=str(out / name))) for name, fmu in native_fmus.items()}
    found.update({f"python/{name}": Path(extract(str(fmu), unzipdir=str(out / "python" / name)))
                  for name, fmu in native_twins.items()})
    return found


IMPEDANCE = ("K_h_", "B_h_", "I_h_")
"""The plant's hand impedance inputs, which are >= 0 (docs/models.md §3, (P4)): tests drive them by magnitude."""


def signals(slave: Slave, steps: int, h: float = 1e-3) -> np.ndarray[Any, Any]:
    """Smooth inputs of every step: input i is 0.5 sin(2 (i + 1) t) (the C host's), its magnitude for an impedance."""
    t = h * np.arange(steps)
    names = [v.name for v in slave.md.modelVariables if v.causality == "input"]
    return np.column_stack([(np.abs if n.startswith(IMPEDANCE) else np.asarray)(0.5 * np.sin(2.0 * (i + 1) * t))
                            for i, n in enumerate(names)] or [np.zeros(steps)])[:, :len(slave.inputs)]


def run(slave: Slave, inputs: np.ndarray[Any, Any], t0: float = 0.0, h: float = 1e-3) -> np.ndarray[Any, Any]:
    """The outputs after every step of an initialized instance."""
    return np.array([slave.step(t0 + h * k, h, u) for k, u in enumerate(inputs)])


def statuses(slave: Slave) -> list[int]:
    return [status for status, _ in slave.log]


# --- fmpy: validation, the interface of the Python twin, simulation ------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validates(native_fmus: dict[str, Path], name: str) -> None:
    assert validate_fmu(str(native_fmus[name])) == []


def _strip(root: Element) -> Element:
    """The model description without what a native FMU changes (GUID, generation tool, <CoSimulation>)."""
    for key in ("guid", "generationTool"):
        root.attrib.pop(key)
    cosim = root.find("CoSimulation")
    assert cosim is not None
    root.remove(cosim)
    return root


@pytest.mark.parametrize("name", NAMES)
def test_same_interface_as_the_python_fmu(native_fmus: dict[str, Path], native_twins: dict[str, Path],
                                          name: str) -> None:
    """Variables, units, starts, ranges, structure byte for byte the Python FMU's; sources listed and present."""
    with zipfile.ZipFile(native_fmus[name]) as zf:
        native = fromstring(zf.read("modelDescription.xml"))
        names = set(zf.namelist())
    with zipfile.ZipFile(native_twins[name]) as zf:
        python = fromstring(zf.read("modelDescription.xml"))
    assert native.get("guid") != python.get("guid")
    cosim = native.find("CoSimulation")
    assert cosim is not None and cosim.get("needsExecutionTool") == "false"
    assert cosim.get("canBeInstantiatedOnlyOncePerProcess") == "false"
    assert cosim.get("canGetAndSetFMUstate") == cosim.get("canSerializeFMUstate") == "true"
    sources = [f.get("name") for f in cosim.findall("SourceFiles/File")]
    assert sources and all(f"sources/{s}" in names for s in sources)
    assert f"binaries/linux64/{name}.so" in names
    assert {n for n in names if n.startswith("binaries/")} == {
        f"binaries/{plan.platform.folder}/{name}{plan.platform.suffix}" for plan in plan_platforms() if plan.toolchain}
    assert tostring(_strip(native)) == tostring(_strip(python))


@pytest.mark.parametrize("name", NAMES)
def test_simulate_equals_the_python_fmu(native_fmus: dict[str, Path], native_twins: dict[str, Path],
                                        name: str) -> None:
    md = read_model_description(str(native_fmus[name]))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    t = np.arange(0.0, 1.0, 1e-3)
    signal = np.zeros(len(t), dtype=[("time", float), *((n, float) for n in inputs)])
    signal["time"] = t
    for i, n in enumerate(inputs):
        signal[n] = 0.5 * np.sin(2.0 * (i + 1) * t) + (i % 3) * np.sign(np.sin(7.0 * t))
        if n.startswith(IMPEDANCE):
            signal[n] = np.abs(signal[n])
    results = [simulate_fmu(str(fmu), input=signal, output=outputs, step_size=1e-3, stop_time=1.0)
               for fmu in (native_fmus[name], native_twins[name])]
    assert len(results[0]) == len(results[1]) == len(t) + 1
    for n in outputs:
        a, b = results[0][n].astype(float), results[1][n].astype(float)
        assert np.all(np.abs(a - b) <= np.maximum(1e-12 * np.abs(b), 1e-12)), n


@pytest.mark.parametrize("kind", ["native", "python"])
@pytest.mark.parametrize("name", NAMES)
def test_a_last_step_clipped_by_a_summed_time_gives_the_same_last_point(unzipped: dict[str, Path], name: str,
                                                                        kind: str) -> None:
    """Reported: OMSimulator sums its time and clips its last step to land on the stop time; after 20 s of 1 ms
    steps that step is h = 1e-3 − 1.46e-12 s, outside the 1e-9 h snap, and only the last point differed from this
    master's (2.6e-10 on compensator.tau_ff_L). The FMUs take it on the grid (models.base.grid_step): the point
    after it equals, to the bit, the point after the grid's own step from t = 19.999 s."""
    h, steps = 1e-3, 20_000
    slave = Slave(unzipped[name if kind == "native" else f"python/{name}"])
    slave.start()
    inputs = signals(slave, steps, h)
    run(slave, inputs[:-1], h=h)
    summed = 0.0
    for _ in range(steps - 1):
        summed += h
    clipped = 20.0 - summed
    assert clipped == pytest.approx(h - 1.46e-12, abs=1e-14)  # the step OMSimulator gives
    state = slave.fmu.getFMUState()
    on_grid = slave.step(h * (steps - 1), h, inputs[-1])
    slave.fmu.setFMUState(state)
    assert slave.step(summed, clipped, inputs[-1]) == on_grid
    assert slave.log == [] or all(status == 0 for status in statuses(slave))


# --- status semantics ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_nan_input_is_discarded_and_the_state_kept(unzipped: dict[str, Path], name: str) -> None:
    """A NaN input: fmi2Discard naming it; the redone step and all after it equal a run without the NaN."""
    reference, tested = Slave(unzipped[name], "reference"), Slave(unzipped[name], "tested")
    reference.start()
    tested.start()
    inputs = signals(tested, 40)
    expected = run(reference, inputs)
    first = run(tested, inputs[:20])
    bad = inputs[20].copy()
    bad[-1] = math.nan
    with pytest.raises(FMICallException) as failed:
        tested.step(0.02, 1e-3, bad)
    assert failed.value.status == DISCARD
    variable = tested.md.modelVariables[tested.inputs[-1]]
    assert statuses(tested) == [DISCARD]
    assert f"input {variable.name} = nan {variable.unit or '1'} must be finite" in tested.log[0][1]
    rest = run(tested, inputs[20:], t0=0.02)
    assert np.array_equal(np.vstack([first, rest]), expected)
    for h in (0.0, -1e-3, math.inf):
        with pytest.raises(FMICallException) as failed:
            tested.step(0.06, h, inputs[0])
        assert failed.value.status == DISCARD
    reference.unload()
    tested.unload()


@pytest.mark.parametrize("name", NAMES)
def test_bad_parameter_is_an_error_naming_it(unzipped: dict[str, Path], name: str) -> None:
    """A parameter below its range: fmi2Error at the end of initialization, with name, value and unit logged;
    then every step is an Error, never Fatal, and a reset with good values runs again."""
    slave = Slave(unzipped[name])
    param = next(v for v in slave.md.modelVariables
                 if v.causality == "parameter" and v.type == "Real" and v.min is not None)
    value = float(param.min) - 1.0
    slave.fmu.setupExperiment(startTime=0.0)
    slave.fmu.enterInitializationMode()
    slave.set({param.name: value})
    with pytest.raises(FMICallException) as failed:
        slave.fmu.exitInitializationMode()
    assert failed.value.status == ERROR
    assert statuses(slave) == [ERROR]
    assert f"{param.name} = {value!r} {param.unit}: must be >" in slave.log[0][1]
    with pytest.raises(FMICallException) as failed:
        slave.step(0.0, 1e-3, signals(slave, 1)[0])
    assert failed.value.status == ERROR
    slave.fmu.reset()
    slave.start()
    assert np.isfinite(run(slave, signals(slave, 5))).all()
    slave.unload()


SELECTORS = ("CasterEstimator", "PushrimCompensator", "User", "Wheelchair")
"""The native FMUs with an Enumeration parameter (a model selector: feed, rate_conversion, source, dynamics)."""


@pytest.mark.parametrize("name", NAMES)
def test_unknown_item_is_an_error_naming_the_items(unzipped: dict[str, Path], name: str) -> None:
    # An Enumeration's value that names no item: an Error listing them, as the Python FMU words it.
    slave = Slave(unzipped[name])
    choice = next((v for v in slave.md.modelVariables if v.causality == "parameter" and v.type == "Enumeration"),
                  None)
    assert (choice is not None) == (name in SELECTORS), f"{name}: its Enumeration parameters changed"
    if choice is None:
        return
    items = ", ".join(f"{i.value} ({i.name})" for i in choice.declaredType.items)
    with pytest.raises(FMICallException) as failed:
        slave.start({choice.name: len(choice.declaredType.items) + 1})
    assert failed.value.status == ERROR
    assert f"{choice.name} = {len(choice.declaredType.items) + 1}: must be one of {items} (" in slave.log[0][1]
    slave.unload()


@pytest.mark.parametrize("name", NAMES)
def test_what_may_not_be_set_is_an_error(unzipped: dict[str, Path], name: str) -> None:
    """A parameter after initialization, an output, a wrong type or reference: fmi2Error logged, never Fatal."""
    slave = Slave(unzipped[name])
    slave.start()
    param = next(v for v in slave.md.modelVariables if v.causality == "parameter" and v.type == "Real")
    output = slave.md.modelVariables[(slave.real_outputs or slave.boolean_outputs)[0]]
    calls = [lambda: slave.set({param.name: float(param.start)}),
             lambda: slave.set({output.name: float(output.start) if output.type == "Real" else False}),
             lambda: slave.fmu.getInteger([param.valueReference]),
             lambda: slave.fmu.getReal([len(slave.md.modelVariables)]),
             slave.fmu.exitInitializationMode]
    for call in calls:
        with pytest.raises(FMICallException) as failed:
            call()
        assert failed.value.status == ERROR
    assert "cannot be set after initialization" in slave.log[0][1]
    assert "is an output and cannot be set" in slave.log[1][1]
    assert FATAL not in statuses(slave)
    slave.unload()


@pytest.fixture()
def compensator(unzipped: dict[str, Path]) -> Slave:
    if "Compensator" not in unzipped:
        pytest.skip("no native Compensator")
    return Slave(unzipped["Compensator"])


def error_state_after(slave: Slave, good: list[float], bad: list[float]) -> str:
    """Step on ``good``, then on ``bad``: an fmi2Error with the last good outputs kept, then every step refused
    with an Error (the instance's error state); the logged message of the refusal."""
    kept = slave.step(0.0, 1e-3, good)
    with pytest.raises(FMICallException) as failed:
        slave.step(1e-3, 1e-3, bad)
    assert failed.value.status == ERROR
    message = slave.log[-1][1]
    assert slave.outputs() == kept
    with pytest.raises(FMICallException) as failed:
        slave.step(1e-3, 1e-3, good)
    assert failed.value.status == ERROR
    return message


def test_compensator_non_finite_state_is_an_error(compensator: Slave) -> None:
    """An input of 1e308 overflows the lead filter's state (the command is clipped, the filter state is not):
    fmi2Error naming the step, the outputs of the last good step kept, then every step refused with an Error."""
    compensator.start()
    message = error_state_after(compensator, [1.0, 1.0, 0.0, 0.0], [1e308, 0.0, 0.0, 0.0])
    assert "state became non-finite" in message and "(y_L = inf)" in message
    assert FATAL not in statuses(compensator)
    compensator.unload()


def test_kernel_refusals_discard_a_step_or_error_the_instance(unzipped: dict[str, Path]) -> None:
    """Issue 12, item 3: "Discard for a NaN input with the state kept, fmi2Error with a logged message naming the
    variable, value and unit for a bad parameter or a non-finite state, never Fatal" - also where the kernel
    itself refuses a step: a step too long for the motor's sub-steps is a Discard (the next step runs as if it
    had not been asked), a caster turning beyond any count of pieces an Error (every later step refused)."""
    if "MotorPlant" not in unzipped or "CasterEstimator" not in unzipped:
        pytest.skip("no native MotorPlant or CasterEstimator")
    motor, reference = Slave(unzipped["MotorPlant"], "motor"), Slave(unzipped["MotorPlant"], "reference")
    motor.start()
    reference.start()
    inputs = signals(motor, 20)
    first = run(motor, inputs[:10])
    with pytest.raises(FMICallException) as failed:
        motor.step(0.01, 1e10, inputs[10])
    assert failed.value.status == DISCARD
    assert "needs more than 1e12 sub-steps of h_max = 0.001 s" in motor.log[-1][1]
    assert np.array_equal(np.vstack([first, run(motor, inputs[10:], t0=0.01)]), run(reference, inputs))
    caster = Slave(unzipped["CasterEstimator"], "caster")
    caster.start()
    message = error_state_after(caster, [1.0, 1.0, 0.0, 0.0], [1e200, 0.0, 0.0, 0.0])
    assert "far outside the model's range" in message and "omega = " in message
    assert FATAL not in statuses(caster) + statuses(motor)
    for slave in (motor, reference, caster):
        slave.unload()


# --- the state machine: each function's legal states (FMI 2.0, 4.2.4) ------------------------------------------

STATES = ("instantiated", "initialization mode", "step complete", "terminated", "error")
GETTING = {"initialization mode", "step complete", "terminated", "error"}
SETTING = {"instantiated", "initialization mode", "step complete"}
LEGAL_IN: dict[str, set[str]] = {
    "fmi2SetupExperiment": {"instantiated"},
    "fmi2EnterInitializationMode": {"instantiated"},
    "fmi2ExitInitializationMode": {"initialization mode"},
    "fmi2Terminate": {"step complete"},
    "fmi2DoStep": {"step complete"},
    **{f"fmi2Get{kind}": GETTING for kind in ("Real", "Integer", "Boolean", "String")},
    **{f"fmi2Set{kind}": SETTING for kind in ("Real", "Integer", "Boolean", "String")},
    "fmi2SetRealInputDerivatives": SETTING,
    "fmi2GetRealOutputDerivatives": {"step complete", "terminated", "error"},
    "fmi2GetRealStatus": {"step complete", "terminated"},
    "fmi2GetBooleanStatus": {"step complete", "terminated"},
    "fmi2SetDebugLogging": set(STATES),
    "fmi2GetFMUstate": set(STATES),
    "fmi2Reset": set(STATES),
}
"""Where each function may be called on a Co-Simulation instance: the FMI 2.0 state machine as the Reference FMUs'
masks (``MASK_fmi2*`` in their fmi2Functions.c) write it, their stepComplete, stepFailed and stepCanceled being the
one "step complete" of an FMU whose doStep is synchronous and whose Discard keeps the state. Written out here, not
read from the C, so the wrapper's masks are checked against the standard."""


def in_state(unzipdir: Path, state: str) -> Slave:
    """A fresh instance brought to ``state`` by the standard's calls (the error state: a parameter out of range)."""
    slave = Slave(unzipdir, state)
    if state in ("initialization mode", "error"):
        slave.fmu.setupExperiment(startTime=0.0)
        slave.fmu.enterInitializationMode()
    if state == "error":
        param = next(v for v in slave.md.modelVariables
                     if v.causality == "parameter" and v.type == "Real" and v.min is not None)
        slave.set({param.name: float(param.min) - 1.0})
        with pytest.raises(FMICallException):
            slave.fmu.exitInitializationMode()
    elif state in ("step complete", "terminated"):
        slave.start()
    if state == "terminated":
        slave.fmu.terminate()
    slave.log.clear()
    return slave


def call(slave: Slave, function: str) -> int:
    """``function`` on ``slave`` with arguments valid in a legal state (no variables: the state alone decides);
    its status."""
    fmu, c = slave.fmu, slave.fmu.component
    calls = {
        "fmi2SetupExperiment": lambda: fmu.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
        "fmi2EnterInitializationMode": lambda: fmu.fmi2EnterInitializationMode(c),
        "fmi2ExitInitializationMode": lambda: fmu.fmi2ExitInitializationMode(c),
        "fmi2Terminate": lambda: fmu.fmi2Terminate(c),
        "fmi2DoStep": lambda: fmu.fmi2DoStep(c, 0.0, 1e-3, 1),
        "fmi2SetRealInputDerivatives": lambda: fmu.fmi2SetRealInputDerivatives(c, None, 0, None, None),
        "fmi2GetRealOutputDerivatives": lambda: fmu.fmi2GetRealOutputDerivatives(c, None, 0, None, None),
        "fmi2GetRealStatus": lambda: fmu.fmi2GetRealStatus(c, 2, ctypes.byref(ctypes.c_double())),
        "fmi2GetBooleanStatus": lambda: fmu.fmi2GetBooleanStatus(c, 3, ctypes.byref(ctypes.c_int())),
        "fmi2SetDebugLogging": lambda: fmu.fmi2SetDebugLogging(c, 0, 0, None),
        "fmi2GetFMUstate": lambda: fmu.fmi2GetFMUstate(c, ctypes.byref(ctypes.c_void_p())),
        "fmi2Reset": lambda: fmu.fmi2Reset(c),
    }
    for kind in ("Real", "Integer", "Boolean", "String"):
        calls[f"fmi2Get{kind}"] = partial(getattr(fmu, f"get{kind}"), [])
        calls[f"fmi2Set{kind}"] = partial(getattr(fmu, f"set{kind}"), [], [])
    try:
        calls[function]()
    except FMICallException as refused:
        return int(refused.status)
    return 0


@pytest.mark.parametrize("state", STATES)
def test_each_function_is_refused_outside_its_states(unzipped: dict[str, Path], state: str) -> None:
    """Issue 19, item 5: a call in a state the standard does not allow it in is an fmi2Error logging the function
    and the state (getters before initialization, a step before it ends or after an error, setters after
    termination); every legal call is still OK."""
    for function, legal in LEGAL_IN.items():
        slave = in_state(unzipped[NAMES[0]], state)
        status = call(slave, function)
        if state in legal:
            assert status == 0, f"{function} in {state}: {slave.log}"
            assert slave.log == []
        else:
            assert status == ERROR, f"{function} in {state}: status {status}"
            assert len(slave.log) == 1 and slave.log[0][0] == ERROR
            assert f"{function} is not allowed in the state {state} (FMI 2.0: only in " in slave.log[0][1]
        slave.free()


def test_a_saved_error_state_is_restored_as_one_until_a_reset(unzipped: dict[str, Path]) -> None:
    """The error state is part of a saved FMU state: restored into a stepping instance, its steps are refused
    (naming the state) until a reset, after which it runs as a fresh instance does."""
    failed, slave, fresh = (in_state(unzipped[NAMES[0]], s) for s in ("error", "step complete", "step complete"))
    saved = failed.fmu.getFMUstate()
    slave.fmu.setFMUstate(saved)
    failed.fmu.freeFMUstate(saved)
    assert call(slave, "fmi2DoStep") == ERROR
    assert "fmi2DoStep is not allowed in the state error" in slave.log[-1][1]
    slave.fmu.reset()
    slave.start()
    inputs = signals(slave, 5)
    assert run(slave, inputs).tolist() == run(fresh, inputs).tolist()
    for instance in (failed, slave, fresh):
        instance.free()


def test_outputs_copied_from_the_state_only_where_every_output_is_a_state_field() -> None:
    """The layout generates the copy of the outputs from the state for a model whose outputs are all its state's
    fields of the same names (Biofeedback, User), and for no other: a computed output of a state field's name
    (the motor's quantized omega_L) is never taken from that field."""
    copying = []
    for script in native_scripts():
        layout = layout_of_fmu(fmu_class(script))
        copies = re.findall(r"\(y\)->(\w+) = \(x\)->(\w+);", header(layout))
        if all(v.name in layout.state for v in layout.outputs):
            assert copies == [(v.name, v.name) for v in layout.outputs]
            copying.append(layout.name)
        else:
            assert copies == [], layout.name
    assert {"Biofeedback", "User"} <= set(copying) and "MotorPlant" not in copying


# --- FMU state, instances, libraries ------------------------------------------------------------------------

@pytest.mark.parametrize("name", NAMES)
def test_state_restores_also_into_a_fresh_instance(unzipped: dict[str, Path], name: str) -> None:
    slave = Slave(unzipped[name], "original")
    slave.start()
    inputs = signals(slave, 100)
    run(slave, inputs[:50])
    saved = slave.fmu.getFMUstate()
    data = slave.fmu.serializeFMUstate(saved)
    expected = run(slave, inputs[50:], t0=0.05)
    slave.fmu.setFMUstate(saved)
    assert np.array_equal(run(slave, inputs[50:], t0=0.05), expected)
    slave.fmu.freeFMUstate(saved)
    fresh = Slave(unzipped[name], "fresh")  # instantiated only: the state brings parameters and phase
    state = fresh.fmu.deSerializeFMUstate(data)
    fresh.fmu.setFMUstate(state)
    fresh.fmu.freeFMUstate(state)
    assert np.array_equal(run(fresh, inputs[50:], t0=0.05), expected)
    with pytest.raises(FMICallException) as failed:  # a truncated copy is refused
        fresh.fmu.deSerializeFMUstate(data[:-1])
    assert failed.value.status == ERROR
    slave.free()
    fresh.unload()


def test_a_playback_state_restores_into_a_fresh_instance(unzipped: dict[str, Path]) -> None:
    """The User's recording is no part of its state: a fresh instance reads it from its resources."""
    slave = Slave(unzipped["User"], "original")
    slave.start({"source": "playback", "recording": "propulsion"})
    idle = np.zeros((6000, len(slave.inputs)))
    run(slave, idle[:3000])
    saved = slave.fmu.getFMUstate()
    data = slave.fmu.serializeFMUstate(saved)
    slave.fmu.freeFMUstate(saved)
    expected = run(slave, idle[3000:], t0=3.0)
    assert np.ptp(expected, axis=0).max() > 10.0  # pushes of the recording
    fresh = Slave(unzipped["User"], "fresh")
    state = fresh.fmu.deSerializeFMUstate(data)
    fresh.fmu.setFMUstate(state)
    fresh.fmu.freeFMUstate(state)
    assert np.array_equal(run(fresh, idle[3000:], t0=3.0), expected)
    slave.free()
    fresh.unload()


@pytest.mark.parametrize("name", NAMES)
def test_two_instances_at_once(unzipped: dict[str, Path], name: str) -> None:
    """Two instances stepped in turn with different inputs each give what it gives alone."""
    a, b = Slave(unzipped[name], "a"), Slave(unzipped[name], "b")
    a.start()
    b.start()
    inputs = signals(a, 50)
    together = [(a.step(1e-3 * k, 1e-3, u), b.step(1e-3 * k, 1e-3, 1.5 * u)) for k, u in enumerate(inputs)]
    a.fmu.reset()
    a.start()
    alone = run(a, 1.5 * inputs)  # other inputs (of the same signs: the hand impedance's are >= 0)
    assert np.array_equal(np.array([y for _, y in together]), alone)
    a.free()
    b.unload()


def test_two_different_native_fmus_at_once(unzipped: dict[str, Path]) -> None:
    if len(NAMES) < 2:
        pytest.skip(f"only one native FMU so far ({NAMES})")
    slaves = [Slave(unzipped[name]) for name in NAMES]
    for slave in slaves:
        slave.start()
    for k in range(20):
        for slave in slaves:
            assert np.isfinite(slave.step(1e-3 * k, 1e-3, signals(slave, 20)[k])).all()
    for slave in slaves:
        slave.unload()


@pytest.mark.parametrize("name", NAMES)
def test_load_free_reload(unzipped: dict[str, Path], name: str) -> None:
    results = []
    for _ in range(3):
        slave = Slave(unzipped[name])
        slave.start()
        results.append(run(slave, signals(slave, 20)))
        slave.unload()
    assert np.array_equal(results[0], results[1]) and np.array_equal(results[0], results[2])


@pytest.mark.parametrize("name", NAMES)
def test_only_fmi2_functions_are_exported(unzipped: dict[str, Path], name: str) -> None:
    """Nothing else of an FMU (kernel, variable table) is visible to the host or to another FMU; the DLL, when
    built, exports the same and needs only Windows' own libraries."""
    if shutil.which("nm") is None:
        pytest.skip("no nm")
    so = unzipped[name] / "binaries" / "linux64" / f"{name}.so"
    listed = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True)
    symbols = {line.split()[-1] for line in listed.stdout.splitlines() if line.strip()}
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2SerializeFMUstate"} <= symbols
    assert {s for s in symbols if not s.startswith("fmi2")} == set()
    dll = unzipped[name] / "binaries" / "win64" / f"{name}.dll"
    if dll.is_file() and shutil.which("x86_64-w64-mingw32-objdump"):
        table = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(dll)], capture_output=True, text=True,
                               check=True).stdout
        exported = set(re.findall(r"^\s*\[\s*\d+\]\s+(\w+)$", table, flags=re.MULTILINE))
        assert exported == symbols
        assert all(dll in {"KERNEL32.dll", "msvcrt.dll"} or dll.startswith("api-ms-win-crt-")  # zig's: the UCRT
                   for dll in re.findall(r"DLL Name: (\S+)", table))


def test_builds_are_reproducible(native_fmus: dict[str, Path], tmp_path: Path) -> None:
    script = native_scripts()[0]
    again = build_native_fmu(script, tmp_path)
    assert again.read_bytes() == native_fmus[again.stem].read_bytes()


def test_a_model_without_kernel_is_named(tmp_path: Path) -> None:
    from wcfmi.fmi.builder import fmu_scripts
    from wcfmi.native.layout import NativeBuildError

    missing = [script for script in fmu_scripts() if script not in native_scripts()]
    if not missing:
        pytest.skip("every model has a kernel")
    with pytest.raises(NativeBuildError, match="no native kernel"):
        build_all_native(tmp_path, scripts=missing[:1])


def test_fmpy_builds_the_sources(native_fmus: dict[str, Path], tmp_path: Path) -> None:
    """The source-code FMU compiles with fmpy's build (CMake, fmpy's headers) into a binary that simulates."""
    if shutil.which("cmake") is None:
        pytest.skip("no cmake")
    from fmpy.build import build_platform_binary

    name = NAMES[0]
    folder = Path(extract(str(native_fmus[name]), unzipdir=str(tmp_path / name)))
    (folder / "binaries" / "linux64" / f"{name}.so").unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(folder, build_dir=tmp_path / "cmake")
    slave = Slave(folder)
    slave.start()
    assert np.isfinite(run(slave, signals(slave, 10))).all()
    slave.unload()


@pytest.mark.parametrize("name", NAMES)
def test_libcosimpy_steps_it_as_fmpy(native_fmus: dict[str, Path], unzipped: dict[str, Path], name: str) -> None:
    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    slave = Slave(unzipped[name])
    slave.start()
    inputs = signals(slave, 300)
    expected = run(slave, inputs)
    slave.unload()
    execution = CosimExecution.from_step_size(step_size=1_000_000)
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(native_fmus[name]), instance_name=name))
    observer, manipulator = CosimObserver.create_last_value(), CosimManipulator.create_override()
    execution.add_observer(observer)
    execution.add_manipulator(manipulator)
    got = []
    for row in inputs:
        manipulator.slave_real_values(index, slave.inputs, list(map(float, row)))
        assert execution.step()
        flags = observer.last_boolean_values(index, slave.boolean_outputs) if slave.boolean_outputs else []
        got.append([*observer.last_real_values(index, slave.real_outputs), *map(float, flags)])
    # libcosim hands over steps from integer nanoseconds: they may differ from 1e-3 s by an ulp.
    np.testing.assert_allclose(np.array(got), expected, rtol=1e-12, atol=1e-12)


# --- any host: a plain C program, and the sanitizers --------------------------------------------------------

def host_arguments(folder: Path) -> list[str]:
    """The C host's arguments for every native FMU extracted in ``folder``: library, GUID, Real ins and outs."""
    args = []
    for name in NAMES:
        md = read_model_description(str(folder / name))
        ins = [str(v.valueReference) for v in md.modelVariables if v.causality == "input"]
        outs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        args += [str(folder / name / "binaries" / "linux64" / f"{name}.so"), md.guid, ",".join(ins) or "-",
                 ",".join(outs) or "-"]
    return args


def compile_host(target: Path, flags: list[str], source: Path = HOST) -> Path:
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", *flags, f"-I{fmi_headers()}", str(source),
                    "-o", str(target), "-ldl", "-lm"], check=True, capture_output=True, text=True)
    return target


def test_plain_c_host(unzipped: dict[str, Path], tmp_path: Path) -> None:
    """Every native FMU loaded at once, two instances each, 1000 steps, state copied, freed, one reloaded;
    no libpython mapped in the process."""
    host = compile_host(tmp_path / "host", ["-O2"])
    folder = next(iter(unzipped.values())).parent
    done = subprocess.run([str(host), "1000", *host_arguments(folder)], capture_output=True, text=True,
                          timeout=60)
    assert (done.returncode, done.stderr) == (0, "")
    assert "libpython" not in subprocess.run(["ldd", str(host)], capture_output=True, text=True).stdout


def test_sanitizers(tmp_path: Path) -> None:
    """The FMUs and the C hosts built with AddressSanitizer and UndefinedBehaviorSanitizer: no finding (the
    User playing its recording too, from its resources)."""
    built = build_all_native(tmp_path / "fmus", flags=(*FMU_CFLAGS, *SANITIZE), portable=False)
    for fmu in built:
        extract(str(fmu), unzipdir=str(tmp_path / fmu.stem))
    host = compile_host(tmp_path / "host", list(SANITIZE))
    assert "libasan" in subprocess.run(["ldd", str(host)], capture_output=True, text=True).stdout
    done = subprocess.run([str(host), "1000", *host_arguments(tmp_path)], capture_output=True, text=True,
                          timeout=120)
    assert (done.returncode, done.stderr) == (0, "")
    # the User's recording read from its resources and played over its whole length and past it
    player = compile_host(tmp_path / "playback_host", list(SANITIZE), PLAYBACK_HOST)
    user = tmp_path / "User"
    md = read_model_description(str(user))
    vr = {v.name: str(v.valueReference) for v in md.modelVariables}
    done = subprocess.run([str(player), str(user / "binaries" / "linux64" / "User.so"), md.guid,
                           (user / "resources").as_uri(), vr["source"], vr["recording"], vr["M_L"], "34000"],
                          capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stderr) == (0, "")


def test_a_non_finite_initial_state_is_an_error(unzipped: dict[str, Path]) -> None:
    """The angle-fed estimator starts from the wheel angles set during initialization: a NaN one is refused when
    initialization ends, as the Python FMU's initial_state refuses it, and no step runs on it."""
    if "CasterEstimator" not in unzipped:
        pytest.skip("no native CasterEstimator")
    slave = Slave(unzipped["CasterEstimator"])
    with pytest.raises(FMICallException) as failed:
        slave.start({"feed": "angle", "theta_L": math.nan})
    assert failed.value.status == ERROR
    assert "initial state theta_L = nan must be finite" in slave.log[-1][1]
    slave.unload()
