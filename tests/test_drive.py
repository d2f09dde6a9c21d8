"""The CAN drive client against the simulated CiA 402 drive on python-can's virtual bus: start-up, faults, log."""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from time import sleep

import numpy as np
import pytest

from conftest import assert_every_frame_both_ways, needs

needs("can", "canopen")

import can  # noqa: E402

from wcfmi.drive.cia402 import MODE_BITS, MODE_CSV, MODE_PV, State  # noqa: E402
from wcfmi.drive.client import BusConfig, DriveClient, SafetyConfig  # noqa: E402
from wcfmi.drive.component import DriveComponent  # noqa: E402
from wcfmi.drive.feedback import read_log  # noqa: E402
from wcfmi.drive.sim import SimulatedDrive  # noqa: E402
from wcfmi.errors import (  # noqa: E402
    DriveBusError,
    DriveCommandError,
    DriveConfigError,
    DriveError,
    DriveFaultError,
    DriveStateError,
    DriveTimeoutError,
    StepError,
)
from wcfmi.master import Execution, Recorder  # noqa: E402
from wcfmi.master.component import Component  # noqa: E402
from wcfmi.models.motor import MotorParams, MotorPlant  # noqa: E402
from wcfmi.pacing import SUMMARY_RE, RealTime  # noqa: E402

H = 2e-3
SAFETY = SafetyConfig(feedback_timeout=0.05, drive_heartbeat_timeout=0.3, master_heartbeat_timeout=0.3)
MOVE = (2.0, -1.0, 0.0, 0.0, 0.0, 0.0)


def relaxed(**changes: object) -> SafetyConfig:
    """SAFETY with some fields changed: the test's limits, the relaxed deadlines of an in-process drive."""
    return dataclasses.replace(SAFETY, **changes)  # type: ignore[arg-type]


def client(bus: BusConfig, **kwargs: object) -> DriveClient:
    options: dict[str, object] = {"step": H, "safety": SAFETY, "physics_input": True, **kwargs}
    return DriveClient(bus, **options)  # type: ignore[arg-type]


def run_until_error(drive: DriveClient, inputs: tuple[float, ...] = MOVE, cycles: int = 500) -> DriveError:
    with pytest.raises(DriveError) as info:
        for _ in range(cycles):
            drive.step(inputs, H)
    return info.value


def assert_stopped(sim: SimulatedDrive, err: DriveError, drive: DriveClient) -> None:
    """The error came with every sample, both axes went through a stop, and the client refuses to go on."""
    samples = err.samples
    assert isinstance(samples, np.ndarray) and len(samples) > 3
    assert (drive.samples()[: len(samples)] == samples).all()
    for side in (0, 1):
        assert {State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE} & set(sim.history(side)), sim.history(side)
    with pytest.raises(DriveStateError, match="not re-enabled"):
        drive.step(MOVE, H)


def test_the_drive_reports_the_plant_outputs_as_the_plant_declares_them() -> None:
    """Issue 19: DriveOutputs copied MotorOutputs' declarations; it now takes them from there, in their order."""
    from wcfmi.drive.feedback import DriveOutputs
    from wcfmi.models.base import signals
    from wcfmi.models.motor import MotorOutputs

    plant, drive = signals(MotorOutputs), signals(DriveOutputs)
    assert drive[:len(plant)] == plant
    assert [s.name for s in drive[len(plant):]] == ["statusword_L", "statusword_R"]
    assert DriveOutputs()._asdict() == dict.fromkeys(DriveOutputs._fields, 0.0)


def test_start_up_configures_and_enables_at_zero(bus: BusConfig, sim: SimulatedDrive) -> None:
    with client(bus) as drive:
        assert drive.mode == MODE_CSV
        assert drive.identity[1][1] == 0x57434649
        assert sim.state(0) is State.OPERATION_ENABLED and sim.state(1) is State.OPERATION_ENABLED
        assert drive.feedback.omega_L == 0.0 and drive.feedback.theta_R == 0.0
        for _ in range(300):
            y = drive.step(MOVE, H)
        assert y.omega_L == pytest.approx(2.0, abs=2e-3) and y.omega_R == pytest.approx(-1.0, abs=2e-3)
        assert y.statusword_L == y.statusword_R
    # the controlled shutdown: ramp to zero, quick stop, disable
    assert sim.history(0)[-2:] == [State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED]
    assert max(abs(w) for w in sim.speeds) < 0.05


def test_open_loop_matches_motor_plant(bus: BusConfig, sim: SimulatedDrive) -> None:
    """The same physics: a command sequence gives the MotorPlant's outputs up to the PDO quantisation."""
    t = np.arange(400) * H
    command = 2.0 * np.sin(2 * math.pi * t)
    moment = 5.0 * np.cos(3 * math.pi * t)
    plant = MotorPlant(MotorParams())
    state = plant.initial_state()
    with client(bus) as drive:
        for w, m in zip(command, moment, strict=True):
            state, ref = plant.step(state, (w, -w, 0.1, 0.0, m, -m) + (0.0,) * 6, H)
            got = drive.step((w, -w, 0.1, 0.0, m, -m), H)
            assert got.omega_L == pytest.approx(ref.omega_L, abs=2e-3)
            assert got.omega_R == pytest.approx(ref.omega_R, abs=2e-3)
            assert got.theta_L == pytest.approx(ref.theta_L, abs=1e-4)
            assert got.tau_m_L == pytest.approx(ref.tau_m_L, abs=0.01)


def test_profile_velocity_fallback(bus: BusConfig) -> None:
    with SimulatedDrive(bus.open(), supported_modes=MODE_BITS[MODE_PV]), client(bus) as drive:
        assert drive.mode == MODE_PV
        speeds = [drive.step((4.0, 4.0, 0.0, 0.0, 0.0, 0.0), H).omega_L for _ in range(40)]
        assert speeds[5] < 2.0 < speeds[-1]  # ramps at 200 rad/s2 instead of stepping


def test_identity_checked(bus: BusConfig, sim: SimulatedDrive) -> None:
    with pytest.raises(DriveConfigError, match="product code"):
        client(bus, safety=relaxed(product_code=0x1234)).start()
    assert sim.state(0) is State.SWITCH_ON_DISABLED


def test_step_must_be_whole_microseconds(bus: BusConfig, sim: SimulatedDrive) -> None:
    with pytest.raises(DriveConfigError, match="microseconds"):
        client(bus, step=1.00005e-3).start()


def test_drive_heartbeat_lost(bus: BusConfig, sim: SimulatedDrive) -> None:
    with client(bus) as drive:
        drive.step(MOVE, H)
        sim.stop_heartbeat()
        err = run_until_error(drive, cycles=2000)
        assert isinstance(err, DriveTimeoutError) and "heartbeat of node" in str(err)
        assert_stopped(sim, err, drive)


def test_drive_mute(bus: BusConfig, sim: SimulatedDrive) -> None:
    with client(bus) as drive:
        drive.step(MOVE, H)
        sim.mute()
        err = run_until_error(drive, cycles=10)
        assert isinstance(err, DriveTimeoutError) and "3 cycles in a row" in str(err)
        assert isinstance(err.samples, np.ndarray) and err.samples["missed"][-5:-2].tolist() == [1, 1, 1]
        assert_stopped(sim, err, drive)


def test_master_stall_stops_the_drive_by_itself(bus: BusConfig, sim: SimulatedDrive) -> None:
    with client(bus) as drive:
        for _ in range(100):
            drive.step(MOVE, H)
        assert sim.speeds[0] > 1.9
        time.sleep(0.8)  # the master stalls: no SYNC, no RPDO, no heartbeat
        assert sim.state(0) is State.QUICK_STOP_ACTIVE and sim.state(1) is State.QUICK_STOP_ACTIVE
        assert max(abs(w) for w in sim.speeds) < 0.05  # ramped down on the drive's own clock
        err = run_until_error(drive, cycles=1)
        assert isinstance(err, DriveTimeoutError) and "stalled" in str(err)
        assert_stopped(sim, err, drive)


class Stalling(Component):
    """A master component whose step ``at`` takes ``pause`` [s] of wall-clock time (an injected stall)."""

    name = "stalling"
    input_names: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()
    input_types: tuple[str, ...] = ()
    output_names = ("k",)
    output_units = ("1",)
    output_types = ("Real",)

    def __init__(self, at: int, pause: float) -> None:
        self.at, self.pause = at, pause
        self.inputs, self.outputs = np.zeros(0), np.zeros(1)

    def enter_initialization(self, start_time: float) -> None:
        pass

    def exit_initialization(self) -> None:
        pass

    def do_step(self, time: float, step: float) -> None:
        if self.outputs[0] == self.at:
            sleep(self.pause)
        self.outputs[0] += 1

    def close(self) -> None:
        pass


def test_an_injected_stall_is_counted_reported_and_stops_the_drive(bus: BusConfig, sim: SimulatedDrive) -> None:
    """150 ms without a step in a paced run: the pacer counts and reports it, the supervisor stops the drive (its
    heartbeat consumer 100 ms, as a real drive's), every point up to the failure is kept."""
    pacer, recorder = RealTime(tolerance=2e-4), Recorder()
    drive = client(bus, safety=relaxed(master_heartbeat_timeout=0.1))
    plant = DriveComponent("plant", drive)
    plant.inputs[:2] = MOVE[:2]  # unconnected: their start values
    execution = Execution([plant, Stalling(at=100, pause=0.15)], [], step=H)
    try:
        with pytest.raises(StepError, match=r"the master stalled 1[5-9][0-9] ms between steps") as info:
            execution.run(1.0, pacer=pacer, observers=[recorder])
    finally:
        plant.close()
    stats = pacer.lateness
    assert stats.stalls >= 1 and stats.longest_stall >= 0.148 and stats.dropped >= 70
    line = stats.summary_line()
    match = SUMMARY_RE.match(line)
    assert match is not None and float(match["stall"]) >= 148.0, line
    assert "deadline(s) dropped" in pacer.summary_lines()[1]
    result = recorder.result()
    assert len(result["stalling.k"]) == 102 and result["stalling.k"][-1] == 101  # every point kept
    assert abs(result["plant.omega_L"][100]) > 1.5  # the drive was moving before the stall
    cause = info.value.__cause__
    assert isinstance(cause, DriveTimeoutError)
    assert_stopped(sim, cause, drive)


def test_emcy_from_the_drive(bus: BusConfig, sim: SimulatedDrive) -> None:
    with client(bus) as drive:
        drive.step(MOVE, H)
        sim.inject_fault(0, 0x2310)
        err = run_until_error(drive, cycles=50)
        assert isinstance(err, DriveFaultError)
        assert "EMCY from node 1: code 0x2310" in str(err) or "node 1 (left): fault" in str(err)
        assert_stopped(sim, err, drive)
    assert sim.state(0) is State.FAULT  # no automatic fault reset


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")  # the injected error
def test_bus_error_kills_the_notifier(bus: BusConfig, sim: SimulatedDrive) -> None:
    with client(bus) as drive:
        drive.step(MOVE, H)

        def broken(timeout: float | None = None) -> can.Message:
            raise can.CanOperationError("injected receive error")

        drive._network.bus.recv = broken
        err = run_until_error(drive, cycles=50)
        assert isinstance(err, DriveBusError | DriveTimeoutError)
        assert "Notifier" in str(err) or "no feedback" in str(err)
        assert drive._network.notifier.exception is not None
        assert_stopped(sim, err, drive)


def test_drive_refusing_operation_enabled(bus: BusConfig) -> None:
    with SimulatedDrive(bus.open(), refuse_enable=True) as sim:
        with pytest.raises(DriveStateError, match="refused OPERATION_ENABLED") as info:
            client(bus, safety=relaxed(enable_cycles=10)).start()
        assert isinstance(info.value.samples, np.ndarray) and len(info.value.samples) >= 10
        assert sim.state(0) is State.SWITCH_ON_DISABLED


@pytest.mark.parametrize("inputs, match", [
    ((math.nan, 0.0, 0.0, 0.0, 0.0, 0.0), "omega_cmd_L = nan rad/s: must be finite"),
    ((0.0, 0.0, 0.0, 0.0, 0.0, math.inf), "M_R = inf"),
    ((0.0, 25.0, 0.0, 0.0, 0.0, 0.0), "omega_cmd_R = 25 rad/s is over its limit ±20 rad/s"),
])
def test_bad_commands_stop(bus: BusConfig, sim: SimulatedDrive, inputs: tuple[float, ...], match: str) -> None:
    with client(bus) as drive:
        drive.step(MOVE, H)
        with pytest.raises(DriveCommandError, match=match) as info:
            drive.step(inputs, H)
        assert_stopped(sim, info.value, drive)


def test_clamping_commands(bus: BusConfig, sim: SimulatedDrive) -> None:
    with client(bus, safety=relaxed(max_speed=3.0, on_limit="clamp")) as drive:
        for _ in range(200):
            y = drive.step((5.0, -5.0, 0.0, 0.0, 0.0, 0.0), H)
        assert drive.clamped == 400
        assert y.omega_L == pytest.approx(3.0, abs=2e-3) and y.omega_R == pytest.approx(-3.0, abs=2e-3)


def test_drive_limits_the_speed_itself(bus: BusConfig, sim: SimulatedDrive) -> None:
    """0x607F is set 5 % over the client's limit; the drive clamps there and flags its internal limit."""
    with client(bus, safety=relaxed(max_speed=3.0)) as drive:
        sim._axes[0].rx[(0x60FF, 0)] = 0  # nothing in flight
        for _ in range(5):
            drive.step((3.0, 0.0, 0.0, 0.0, 0.0, 0.0), H)
        drive._cycle(0x0F, (10.0, 0.0), (0.0, 0.0), (0.0, 0.0))
        for _ in range(200):
            y = drive._cycle(0x0F, (10.0, 0.0), (0.0, 0.0), (0.0, 0.0))
        assert y is not None and y.omega_L == pytest.approx(3.15, abs=3e-3) and y.sat_L == 1.0


def test_blf_log_replays_to_the_same_feedback(bus: BusConfig, sim: SimulatedDrive, tmp_path: object) -> None:
    from pathlib import Path

    log = Path(str(tmp_path)) / "run.blf"
    with client(bus, log_path=log) as drive:
        for k in range(300):
            drive.step((2.0 * math.sin(k * H * 6), 1.0, 0.5, 0.0, 1.0, 0.0), H)
    samples = drive.samples()
    rows = read_log(log)
    kept = samples[samples["missed"] == 0]
    by_sync: dict[int, np.void] = {}
    for r in rows:  # a missed cycle's late answer then its successor's own: the client takes the first, as the log
        by_sync.setdefault(int(r["sync"]), r)
    assert len(kept) > 300 and set(kept["sync"].tolist()) <= set(by_sync)
    for sample in kept:
        row = by_sync[int(sample["sync"])]
        for name in ("omega_L", "omega_R", "theta_L", "theta_R", "tau_m_L", "tau_m_R", "statusword_L"):
            assert row[name] == sample[name], name


def test_the_log_holds_every_frame_both_ways_without_the_echo(bus: BusConfig, sim: SimulatedDrive,
                                                               tmp_path: Path) -> None:
    log = tmp_path / "run.blf"
    with client(bus, log_path=log) as drive:
        assert not drive._network.bus.receive_own_messages  # the bus does not give our frames back
        for k in range(200):
            drive.step((2.0 * math.sin(k * H * 6), 1.0, 0.5, 0.0, 1.0, 0.0), H)
    assert_every_frame_both_ways(log, drive.samples())
    assert len(read_log(log)) >= 200


def test_a_tpdo_stamped_before_the_sync_is_not_its_answer(bus: BusConfig, sim: SimulatedDrive,
                                                          tmp_path: Path) -> None:
    """A late TPDO of an earlier SYNC, handled after this one went out, is not taken, by the client nor the log."""
    with client(bus) as drive:
        drive.step(MOVE, H)
        drive._link.event.wait(1.0)
        since = drive._link.since
        with drive._link.lock:
            drive._link.waiting.update(drive._cob_ids)
        stale = drive.stale
        drive._on_tpdo(0x181, bytearray(8), since - 1e-4)
        assert 0x181 in drive._link.waiting and drive.stale == stale + 1
        drive._on_tpdo(0x181, bytearray(8), since)
        assert 0x181 not in drive._link.waiting
    from wcfmi.drive.canlog import BusLog
    from wcfmi.drive.feedback import sidecar

    log = tmp_path / "late.blf"
    sidecar(log).write_text(json.dumps({**drive._decoder.to_json()}))  # type: ignore[union-attr]
    writer, t = BusLog(log), time.time()
    writer.sent(0x080, b"", t)
    for stamp, cob_ids in ((t - 1e-4, (0x181, 0x281)), (t + 1e-4, (0x182, 0x282, 0x181, 0x281))):
        for cob_id in cob_ids:
            writer.on_message_received(can.Message(timestamp=stamp, arbitration_id=cob_id, data=bytes(8 if
                                                   cob_id < 0x200 else 4), is_extended_id=False))
    writer.stop()
    rows = read_log(log)
    assert len(rows) == 1 and rows["sync"][0] == 0  # complete only with the TPDOs stamped after the SYNC


def test_close_is_idempotent_and_del_warns(bus: BusConfig, sim: SimulatedDrive,
                                            caplog: pytest.LogCaptureFixture) -> None:
    drive = client(bus).start()
    drive.close()
    drive.close()
    other = client(bus).start()
    other.__del__()
    assert "was not closed" in caplog.text
    other.close()


def test_command_deadline_in_the_drive(bus: BusConfig, sim: SimulatedDrive) -> None:
    """SYNCs go on but the command RPDOs stop: after 0x2102 = 3 SYNCs the drive stops itself (EMCY 0x8250)."""
    with client(bus) as drive:
        drive.step(MOVE, H)
        for _ in range(4):
            drive._send(0x080, b"")
        time.sleep(0.05)
        assert sim.state(0) is State.QUICK_STOP_ACTIVE and sim.state(1) is State.QUICK_STOP_ACTIVE
        err = run_until_error(drive, cycles=20)
        assert isinstance(err, DriveFaultError | DriveStateError)
        assert "0x8250" in str(err) or "QUICK_STOP_ACTIVE" in str(err)


def test_error_frames_stop_the_drive(bus: BusConfig, sim: SimulatedDrive) -> None:
    with client(bus, safety=relaxed(max_error_frames=5)) as drive:
        drive.step(MOVE, H)
        wire = sim.network.bus
        assert wire is not None
        for _ in range(6):
            wire.send(can.Message(is_error_frame=True, arbitration_id=0, is_extended_id=False))
        err = run_until_error(drive, cycles=50)
        assert isinstance(err, DriveBusError) and "6 error frames" in str(err)
        assert_stopped(sim, err, drive)
