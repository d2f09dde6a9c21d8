"""The CAN proxy FMU ``CanDrive`` through fmpy: the MotorPlant's variables, the swap, faults, shutdown.

Offline: python-can's ``virtual`` bus in this process. The FMU runs in this (the host's) interpreter, so a
:class:`~wcfmi.drive.sim.SimulatedDrive` started here on a virtual channel is on the FMU's bus too: the
fault tests inject their faults through it. Deadlines are relaxed as for every in-process simulated drive
(the drive shares the GIL with the host).

Swap tolerance (open loop, the same input sequence into ``CanDrive`` with its own simulated drive and into
``MotorPlant``, 2 s at 1 ms): the same physics runs behind the CAN link, so the wheel speeds differ only by the
PDO quantisation (0.001 rpm of the motor for the speed command and feedback, 1 ‰ of the rated torque for the
feed-forward, REAL32 hand moments): max |Δω| ≤ 3e-3 rad/s, RMS ≤ 1e-3 rad/s (measured: 1.0e-3 and 5.9e-4 rad/s;
the exchange is deterministic as long as no deadline is missed).
"""

from __future__ import annotations

import gc
import math
import shutil
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import needs

needs("fmpy", "pythonfmu", "can", "canopen")

from fmpy import read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import (  # noqa: E402
    fmi2Discard,
)
from fmpy.validation import validate_fmu  # noqa: E402

from test_fmi_fmus import Host as FmuHost  # noqa: E402
from wcfmi.drive.cia402 import State, state_of  # noqa: E402
from wcfmi.drive.client import BusConfig  # noqa: E402
from wcfmi.drive.sim import SimulatedDrive  # noqa: E402

H = 1e-3
ERROR = 3  # fmi2Error, the status of the log message (pythonfmu 0.7.0 returns fmi2Discard from doStep)
RELAXED = {"feedback_timeout": 0.05, "heartbeat_timeout": 0.3}
PATIENT = {"feedback_timeout": 0.5, "heartbeat_timeout": 1.0}
"""Deadlines for the swap: a loaded machine's stall must not make a miss (whose held feedback is not CAN timing)."""
MAX_ABS, MAX_RMS = 3e-3, 1e-3


class Host(FmuHost):
    """The fmpy host of test_fmi_fmus on a plant FMU: steps its six inputs, returns its wheel speeds."""

    def __init__(self, folder: Path, name: str = "inst", start: dict[str, Any] | None = None) -> None:
        super().__init__(folder, name, start=start)
        self.inputs = [self.vars[n] for n in ("omega_cmd_L", "omega_cmd_R", "tau_ff_L", "tau_ff_R", "M_L", "M_R")]
        self.speeds = [self.vars["omega_L"].valueReference, self.vars["omega_R"].valueReference]
        self.freed = False

    def step(self, k: int, inputs: list[float]) -> list[float]:
        """Set the inputs (the hand impedance's 0 if left out), step from k h, return (omega_L, omega_R)."""
        inputs = [*inputs, *[0.0] * (len(self.inputs) - len(inputs))]
        self.fmu.setReal([v.valueReference for v in self.inputs], inputs)
        self.fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        return list(self.fmu.getReal(self.speeds))

    def errors(self) -> list[str]:
        return [m for s, m in self.messages if s == ERROR]

    def close(self) -> None:
        if not self.freed:
            self.freed = True
            super().close()


def profile(k: int) -> list[float]:
    """Speed commands, a torque feed-forward and hand moments at step k (all varying)."""
    t = k * H
    return [2.0 * math.sin(2 * math.pi * t), -1.5 * math.sin(3.0 * t), 0.5 * math.sin(5.0 * t), 0.0,
            5.0 * math.cos(3 * math.pi * t), -3.0]


@pytest.fixture
def host(drive_fmus: dict[str, Path], bus: BusConfig, sim: SimulatedDrive) -> Iterator[Host]:
    """CanDrive on the test's simulated drive (not its own), already stepping."""
    instance = Host(drive_fmus["CanDrive/"], start={"channel": bus.channel, **RELAXED})
    try:
        for k in range(20):
            instance.step(k, [1.0, -1.0, 0.0, 0.0, 0.0, 0.0])
        assert sim.state(0) is State.OPERATION_ENABLED and sim.state(1) is State.OPERATION_ENABLED
        yield instance
    finally:
        instance.close()


def assert_stopped_with(host: Host, sim: SimulatedDrive, expected: str, k0: int = 20) -> None:
    """Steps fail (Discard, logged as Error naming ``expected``), the drive was stopped, later steps refused."""
    with pytest.raises(FMICallException) as info:
        for k in range(k0, k0 + 5000):  # the heartbeat timeout is 0.3 s
            host.step(k, [1.0, -1.0, 0.0, 0.0, 0.0, 0.0])
    assert info.value.status == fmi2Discard
    errors = host.errors()
    assert errors and expected in errors[0] and "stopped" in errors[0], host.messages
    for side in (0, 1):
        assert sim.state(side) is not State.OPERATION_ENABLED
        assert {State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE} & set(sim.history(side)), sim.history(side)
    with pytest.raises(FMICallException):
        host.step(k0 + 5000, [0.0] * 6)
    assert "step refused" in host.errors()[-1] and "not re-enabled" in host.errors()[-1]


# --- the model description ------------------------------------------------------------------------------


def test_validates_with_the_motor_plant_variables(drive_fmus: dict[str, Path]) -> None:
    assert validate_fmu(str(drive_fmus["CanDrive"])) == []
    drive = read_model_description(str(drive_fmus["CanDrive"]))
    motor = read_model_description(str(drive_fmus["MotorPlant"]))
    assert not drive.coSimulation.canGetAndSetFMUstate
    seen = {v.name: v for v in drive.modelVariables}
    for v in motor.modelVariables:  # every MotorPlant variable, at the same value reference
        got = seen[v.name]
        assert (got.causality, got.type, got.unit, got.valueReference, got.description) == (
            v.causality, v.type, v.unit, v.valueReference, v.description), v.name
    extra = seen.keys() - {v.name for v in motor.modelVariables}
    assert {n for n in extra if seen[n].causality != "parameter"} == {"statusword_L", "statusword_R",
                                                                      "deadline_misses"}
    assert {"interface", "channel", "bitrate", "node_id_L", "node_id_R", "simulated_drive", "can_log"} <= extra
    assert seen["interface"].start == "virtual" and seen["node_id_R"].start == "2"
    assert seen["simulated_drive"].start == "false" and seen["simulated_drive"].variability == "fixed"


def test_the_drive_package_travels_inside(drive_fmus: dict[str, Path]) -> None:
    with zipfile.ZipFile(drive_fmus["CanDrive"]) as zf:
        names = zf.namelist()
        requirements = zf.read("resources/requirements.txt").decode().split()
    assert requirements == ["canopen", "numpy", "python-can", "scipy"]
    assert any(n.endswith("/drive/wcfmi_drive.eds") for n in names)
    assert any(n.endswith("/drive/client.py") for n in names) and any(n.endswith("/drive/sim.py") for n in names)
    assert not any("/master/" in n or n.endswith(("/drive/component.py", "/drive/plant.py")) for n in names)
    with zipfile.ZipFile(drive_fmus["MotorPlant"]) as zf:
        assert not any("/drive/" in n for n in zf.namelist())
        assert zf.read("resources/requirements.txt").decode().split() == ["numpy", "scipy"]


def test_only_the_can_drive_script_needs_the_drive_package(tmp_path: Path) -> None:
    from wcfmi.fmi.builder import FMU_SCRIPTS, BuildError, fmu_scripts, required_extras

    extras = {s.stem: required_extras(s) for s in fmu_scripts(FMU_SCRIPTS)}
    assert {"drive/client.py", "drive/sim.py", "drive/wcfmi_drive.eds", "drive/slave.py"} <= set(
        extras.pop("can_drive"))
    assert extras.pop("user") == ("recordings/__init__.py", "recordings/data/LICENSE.txt", "recordings/data/NOTICE.txt",
                                  "recordings/data/pushrimkinetics_propulsion.csv", "recordings/playback.py",
                                  "recordings/smartwheel.py")
    assert set(extras.values()) == {()}
    script = tmp_path / "bad.py"
    script.write_text("from wcfmi.drive.component import DriveComponent\n")
    with pytest.raises(BuildError, match=r"wcfmi/drive/component\.py"):
        required_extras(script)


# --- the swap: CanDrive with its simulated drive gives the MotorPlant's wheel speeds ----------------------


def test_swap_equivalence_through_fmpy(drive_fmus: dict[str, Path], tmp_path: Path) -> None:
    log = tmp_path / "can.blf"
    drive = Host(drive_fmus["CanDrive/"], "drive", {"simulated_drive": True, "can_log": str(log), **PATIENT})
    motor = Host(drive_fmus["MotorPlant/"], "motor")
    try:
        got, ref = [], []
        for k in range(2000):
            got.append(drive.step(k, profile(k)))
            ref.append(motor.step(k, profile(k)))
        misses = drive.fmu.getInteger([drive.vars["deadline_misses"].valueReference])[0]
    finally:
        drive.close()
        motor.close()
    got_a, ref_a = np.array(got), np.array(ref)
    diff = got_a - ref_a
    assert misses == 0  # else a step holds the previous feedback: not the swap's difference
    assert np.abs(ref_a).max() > 1.0  # the wheels did move
    assert np.abs(diff).max() <= MAX_ABS
    assert np.sqrt(np.mean(diff**2)) <= MAX_RMS
    assert not drive.errors(), drive.messages
    assert log.is_file() and log.stat().st_size > 0


# --- faults: an Error naming the cause, a stopped drive, no re-enable ------------------------------------


@pytest.mark.parametrize(("inject", "expected"), [
    (lambda sim: sim.mute(), "no feedback PDOs"),
    (lambda sim: sim.stop_heartbeat(), "lost: last one"),  # "heartbeat of node 1 (or 2) lost: ..."
    (lambda sim: sim.inject_fault(1), "node 2"),  # its EMCY, or its statusword in FAULT, whichever comes first
], ids=["mute", "heartbeat", "emcy"])
def test_a_drive_fault_is_an_error(host: Host, sim: SimulatedDrive, inject: Any, expected: str) -> None:
    inject(sim)
    assert_stopped_with(host, sim, expected)


def test_a_nan_input_is_an_error_naming_the_variable(host: Host, sim: SimulatedDrive) -> None:
    with pytest.raises(FMICallException) as info:
        host.step(20, [math.nan, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert info.value.status == fmi2Discard
    assert "omega_cmd_L = nan rad/s" in host.errors()[0]
    assert_stopped_with(host, sim, "omega_cmd_L", k0=21)


def test_an_over_limit_command_is_an_error(host: Host, sim: SimulatedDrive) -> None:
    with pytest.raises(FMICallException):
        host.step(20, [100.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert "over its limit" in host.errors()[0]
    assert sim.state(0) is not State.OPERATION_ENABLED


def test_a_refused_enable_is_an_error(drive_fmus: dict[str, Path], bus: BusConfig) -> None:
    with SimulatedDrive(bus.open(), refuse_enable=True):
        host = Host(drive_fmus["CanDrive/"], start={"channel": bus.channel, **RELAXED})
        try:
            with pytest.raises(FMICallException):
                host.step(0, [0.0] * 6)
            assert "refused OPERATION_ENABLED" in host.errors()[0]
        finally:
            host.close()


def test_no_drive_on_the_bus_is_an_error(drive_fmus: dict[str, Path], bus: BusConfig) -> None:
    host = Host(drive_fmus["CanDrive/"], start={"channel": bus.channel, **RELAXED})
    try:
        with pytest.raises(FMICallException):
            host.step(0, [0.0] * 6)
        assert "no heartbeat" in host.errors()[0]
    finally:
        host.close()


# --- the controlled shutdown ---------------------------------------------------------------------------


def test_terminate_stops_the_drive(host: Host, sim: SimulatedDrive) -> None:
    host.fmu.terminate()
    for side in (0, 1):
        assert sim.state(side) is not State.OPERATION_ENABLED
        assert State.QUICK_STOP_ACTIVE in sim.history(side)
    assert max(abs(w) for w in sim.speeds) < 0.05
    with pytest.raises(FMICallException):
        host.step(100, [1.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    host.freed = True
    host.fmu.freeInstance()


def test_free_instance_without_terminate_stops_the_drive(host: Host, sim: SimulatedDrive) -> None:
    host.freed = True
    host.fmu.freeInstance()
    gc.collect()
    for side in (0, 1):
        assert sim.state(side) is not State.OPERATION_ENABLED
        assert State.QUICK_STOP_ACTIVE in sim.history(side)


# --- bad parameters: an Error at initialization naming the parameter and its value ------------------------


@pytest.mark.parametrize(("start", "expected"), [
    ({"interface": "nope", "channel": "x"}, "interface = 'nope': not a python-can interface"),
    ({"channel": ""}, "channel = '': a channel is needed"),
    ({"channel": "x", "node_id_R": 1}, "node_id_L = node_id_R = 1"),
    ({"channel": "x", "node_id_L": 0}, "node_id_L"),
    ({"interface": "socketcan", "channel": "no-such-can9"}, "cannot open the CAN bus interface = 'socketcan'"),
], ids=["interface", "channel", "same-ids", "node-id", "no-adapter"])
def test_a_bad_parameter_is_an_error_at_initialization(drive_fmus: dict[str, Path], start: dict[str, Any],
                                                         expected: str) -> None:
    host = Host(drive_fmus["CanDrive/"], start=start)
    try:
        errors = host.errors()
        assert errors and "initialization failed" in errors[0] and expected in errors[0], host.messages
        with pytest.raises(FMICallException):
            host.step(0, [0.0] * 6)
        assert "step refused" in host.errors()[-1]
    finally:
        host.close()


# --- the ergometer through the master, CanDrive.fmu in the MotorPlant's place ------------------------------


def test_the_master_runs_the_ergometer_on_the_can_drive_fmu(ssp_dir: Path, ssp_copy: Path,
                                                               drive_fmus: dict[str, Path]) -> None:
    """SystemStructure.ssd with ``plant`` sourced from CanDrive.fmu (its own simulated drive) gives the speeds.

    Closed loop, so the tolerance of :mod:`test_drive_swap` (measured here: max 0.020, RMS 0.0076 rad/s, as
    with the master's in-Python swap). The master builds nothing: an out-of-date check would rebuild.
    """
    from test_drive_swap import assert_same_speeds
    from wcfmi.master import Overrides, Recorder, open_system

    folder = ssp_copy
    shutil.copyfile(drive_fmus["CanDrive"], folder / "resources" / "CanDrive.fmu")
    ssd = folder / "SystemStructure.ssd"
    text = ssd.read_text(encoding="utf-8")
    assert text.count('source="resources/MotorPlant.fmu"') == 1
    ssd.write_text(text.replace('source="resources/MotorPlant.fmu"', 'source="resources/CanDrive.fmu"'),
                   encoding="utf-8")
    results = []
    for path, values in ((ssp_dir, {}), (folder, {"plant.simulated_drive": True, **{
            f"plant.{k}": v for k, v in PATIENT.items()}})):
        execution, _ = open_system(path, overrides=Overrides([], values))
        recorder = Recorder()
        with execution:
            execution.run(2.0, observers=[recorder])
        results.append(recorder.result())
    reference, result = results
    assert "plant.statusword_L" in result.names and np.max(result["plant.deadline_misses"]) == 0
    assert_same_speeds(reference, result)


# --- another FMI host: libcosim (a C++ master, its own worker threads) -----------------------------------------

_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="plant-alone">
  <ssd:System name="plant-alone">
    <ssd:Elements>
      <ssd:Component name="plant" type="application/x-fmu-sharedlibrary" source="resources/{fmu}">
        <ssd:ParameterBindings><ssd:ParameterBinding source="resources/{ssv}"/></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""

_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0"
    name="commands"><ssv:Parameters>{}</ssv:Parameters></ssv:ParameterSet>
"""


def test_libcosim_makes_the_same_swap(drive_fmus: dict[str, Path], tmp_path: Path) -> None:
    """libcosimpy runs CanDrive (on its own simulated drive) where it runs MotorPlant: same wheel speeds.

    Each system holds the plant alone, its speed commands set by a parameter set (values of inputs, as SSP
    allows); 1 s at 1 ms from rest. The drive enables, follows, and misses no deadline under a foreign host.
    """
    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    commands = {"omega_cmd_L": ("Real", "2.0"), "omega_cmd_R": ("Real", "-1.0")}
    speeds = {}
    for name, extra in (("MotorPlant", {}), ("CanDrive", {"simulated_drive": ("Boolean", "true"),
                                                          **{k: ("Real", str(v)) for k, v in PATIENT.items()}})):
        folder = tmp_path / name
        (folder / "resources").mkdir(parents=True)
        shutil.copyfile(drive_fmus[name], folder / "resources" / f"{name}.fmu")
        values = "".join(f'<ssv:Parameter name="{k}"><ssv:{kind} value="{v}"/></ssv:Parameter>'
                         for k, (kind, v) in {**commands, **extra}.items())
        (folder / "resources" / "commands.ssv").write_text(_SSV.format(values), encoding="utf-8")
        (folder / "SystemStructure.ssd").write_text(_SSD.format(fmu=f"{name}.fmu", ssv="commands.ssv"),
                                                    encoding="utf-8")
        cosim = CosimExecution.from_ssp_file(str(folder), step_size=round(H * 1e9))
        observer = CosimObserver.create_last_value()
        cosim.add_observer(observer)
        plant = cosim.slave_index_from_instance_name("plant")
        refs = {v.name.decode(): v.reference for v in cosim.slave_variables(plant)}
        assert cosim.simulate_until(round(1.0 * 1e9))
        speeds[name] = observer.last_real_values(plant, [refs["omega_L"], refs["omega_R"]])
        if name == "CanDrive":
            status, misses = observer.last_integer_values(plant, [refs["statusword_L"], refs["deadline_misses"]])
            assert state_of(status) == State.OPERATION_ENABLED
            assert misses == 0
        del cosim  # frees the instances: CanDrive stops its drive
    assert speeds["MotorPlant"] == pytest.approx([2.0, -1.0], abs=0.02)
    assert speeds["CanDrive"] == pytest.approx(speeds["MotorPlant"], abs=3e-3)
