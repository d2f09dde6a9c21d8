"""The swap: the ergometer with the simulated drive over CAN in the plant's place gives the MotorPlant's speeds.

Tolerance: the same physics runs behind the CAN link; what differs is the PDO quantisation (0.001 rpm of the
motor for speeds, 1 ‰ of the 1 N·m rated torque for the feed-forward), which the demo's closed loop (hand
impedance, biofeedback, compensator) amplifies into its own step-to-step chatter of a few 0.01 rad/s. Stated
tolerance over a 2 s run at 1 kHz (peak wheel speed ≈ 3.5 rad/s, the cruising user's start-up pushes reaching
3 M_peak): max |Δω| ≤ 0.05 rad/s, RMS ≤ 0.015 rad/s (measured: RMS 0.0101 rad/s; 0.0076 with the unregulated
user's 1.1 rad/s peak; the exchange is deterministic, so these do not vary from run to run as long as no
feedback deadline is missed, which the test asserts). The drive in its own process (``wcfmi drive-sim`` on the
``loopback`` bus) gives the in-process drive's results to the bit: the exchange is deterministic, and deadlines
no loaded machine misses keep it so.
"""

from __future__ import annotations

import os
import select
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_every_frame_both_ways, free_channel, needs

needs("lxml", "can", "canopen")

from wcfmi import ergometer  # noqa: E402
from wcfmi.drive.client import BusConfig, DriveClient, SafetyConfig  # noqa: E402
from wcfmi.drive.component import DriveComponent, simulated_rig  # noqa: E402
from wcfmi.drive.sim import SimulatedDrive  # noqa: E402
from wcfmi.ergometer import DriveErgometerSetup  # noqa: E402
from wcfmi.results import Result  # noqa: E402

STOP, H = 2.0, 1e-3
MAX_ABS, MAX_RMS = 0.05, 0.015
SAFETY = SafetyConfig(feedback_timeout=0.05, drive_heartbeat_timeout=0.3, master_heartbeat_timeout=0.3)
SLACK = SafetyConfig(feedback_timeout=2.0, drive_heartbeat_timeout=5.0, master_heartbeat_timeout=5.0)
"""Deadlines no loaded machine misses: a missed one holds the last feedback, and the results would differ."""


@pytest.fixture(scope="module")
def reference() -> Result:
    return ergometer.run(ergometer.ErgometerSetup(), stop_time=STOP, step=H).result


def assert_same_speeds(reference: Result, result: Result) -> None:
    for name in ("plant.omega_L", "plant.omega_R"):
        ref, got = np.asarray(reference[name]), np.asarray(result[name])
        assert len(ref) == len(got)
        diff = got - ref
        assert np.max(np.abs(ref)) > 1.0  # the wheels did move
        assert np.max(np.abs(diff)) <= MAX_ABS, name
        assert np.sqrt(np.mean(diff**2)) <= MAX_RMS, name


def run_over_can(config: BusConfig, safety: SafetyConfig = SLACK, log: Path | None = None) -> Result:
    setup = ergometer.ErgometerSetup()
    with DriveClient(config, params=setup.plant, step=H, safety=safety, physics_input=True, log_path=log) as drive:
        result = ergometer.run(DriveErgometerSetup(drive=drive), stop_time=STOP, step=H).result
        assert drive.misses == 0
    if log is not None:
        assert_every_frame_both_ways(log, drive.samples())
    return result


@pytest.fixture(scope="module")
def in_process() -> Result:
    """The run with the simulated drive in this process (``virtual`` bus)."""
    config = BusConfig("virtual", f"swap-{uuid.uuid4().hex}")
    with SimulatedDrive(config.open(), params=ergometer.ErgometerSetup().plant):
        return run_over_can(config)


def test_swap_in_process(reference: Result, in_process: Result) -> None:
    assert_same_speeds(reference, in_process)


@pytest.fixture
def drive_process() -> Iterator[BusConfig]:
    """The simulated drive in its own process (``wcfmi drive-sim``) on a ``loopback`` bus of its own."""
    channel = str(free_channel())
    proc = subprocess.Popen([sys.executable, "-m", "wcfmi.cli", "drive-sim", "--channel", channel,
                             "--duration", "300"],
                            stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], 60.0)  # a loaded machine imports slowly
        assert ready and proc.stdout.readline().strip() == "ready"
        yield BusConfig("loopback", channel, options={"join_timeout": 1.0})
    finally:
        proc.terminate()
        assert proc.wait(timeout=20) == 0  # SIGTERM: a clean shutdown


def test_swap_in_another_process(reference: Result, in_process: Result, drive_process: BusConfig,
                                 tmp_path: Path) -> None:
    """The CiA 402 exchange (boot-up, SDO configuration, enable, PDOs at every SYNC) between two processes over
    the loopback bus; unpaced, the same results as the drive in this process, to the bit, with the run's BLF log
    holding every frame both ways (the bus gives none of ours back)."""
    there = run_over_can(drive_process, log=tmp_path / "run.blf")
    assert_same_speeds(reference, there)
    assert in_process.names == there.names
    for name in ("time", *there.names):
        assert np.array_equal(np.asarray(in_process[name]), np.asarray(there[name])), name


def test_master_component_interface() -> None:
    """The drive behind the master's component interface, with the simulated rig."""
    with simulated_rig() as config:
        plant = DriveComponent("plant", DriveClient(config, step=H, safety=SAFETY, physics_input=True))
        assert plant.output_names[:2] == ("omega_L", "omega_R")
        plant.enter_initialization(0.0)
        plant.exit_initialization()
        plant.inputs[:6] = (1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
        started = time.perf_counter()
        for k in range(200):
            plant.do_step(k * H, H)  # the commands out: the outputs are the previous step's until collect()
            plant.collect()
        assert time.perf_counter() - started < 10.0
        assert plant.outputs[0] == pytest.approx(1.0, abs=2e-3)
        plant.close()
        plant.close()
