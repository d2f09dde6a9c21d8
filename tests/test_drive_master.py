"""The CAN drive in the master: ``wcfmi run --plant can --simulated-drive`` and the ``RealDrive.ssd`` variant.

The simulated drive runs in-process on a ``virtual`` bus (:func:`wcfmi.drive.component.simulated_rig`); the
master's FMUs run in-process too (``--in-process``), so that every run here takes a few seconds. Swap
tolerance: the one stated in :mod:`test_drive_swap` (the same physics; only the PDO quantisation differs).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from conftest import needs

needs("lxml", "can", "canopen")

from test_drive_swap import SAFETY, assert_same_speeds  # noqa: E402
from wcfmi.cli import main  # noqa: E402
from wcfmi.cli.run import plant_params  # noqa: E402
from wcfmi.drive.client import DriveClient  # noqa: E402
from wcfmi.drive.component import DriveComponent, simulated_rig  # noqa: E402
from wcfmi.drive.feedback import read_log  # noqa: E402
from wcfmi.errors import WcfmiError  # noqa: E402
from wcfmi.master import Overrides, Recorder, open_system  # noqa: E402
from wcfmi.master.parameters import parameter_values  # noqa: E402
from wcfmi.models.motor import MotorParams  # noqa: E402
from wcfmi.pacing import RealTime  # noqa: E402
from wcfmi.results import Result  # noqa: E402
from wcfmi.ssp import load, validate  # noqa: E402
from wcfmi.ssp.vendor import can_drive_components  # noqa: E402

STOP, H = 2.0, 1e-3
REPLAYED = ("omega_L", "omega_R", "theta_L", "theta_R", "tau_m_L", "tau_m_R")


def run_cli(ssp_dir: Path, out: Path, *options: str) -> int:
    return main(["run", str(ssp_dir), "--stop-time", str(STOP), "--in-process", "--output", str(out / "res.csv"),
                 *options])


def assert_drive_run(out: Path, printed: str) -> None:
    """The summary has the drive's statistics; the BLF log named after the results replays to the plant outputs."""
    assert "feedback deadline miss(es)" in printed and "drive round trip: median" in printed
    assert f"CAN log: {out / 'res.blf'}" in printed
    recorded = Result.from_csv(out / "res.csv")
    replay = read_log(out / "res.blf")
    assert len(replay) >= len(recorded) - 2  # start-up and shutdown cycles on top; the misses printed are few
    rows = {tuple(row[name] for name in REPLAYED) for row in replay}
    held = [tuple(recorded[f"plant.{name}"][k] for name in REPLAYED) for k in range(len(recorded))]
    # each step's outputs are one cycle's decoded feedback (held over a missed deadline), a row of the replay;
    # but for the cycle after a miss, which may take a late TPDO of the cycle before (and the run's own stop)
    found = re.search(r"(\d+) feedback deadline miss", printed)
    assert found is not None
    assert sum(row not in rows for row in held) <= 2 * int(found.group(1))
    assert np.max(np.abs(recorded["plant.omega_L"])) > 1.0


def test_run_with_the_simulated_drive(ssp_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(ssp_dir, tmp_path, "--plant", "can", "--simulated-drive") == 0
    printed = capsys.readouterr().out
    assert "ergometer_simulated_plant" in printed
    assert_drive_run(tmp_path, printed)


def test_real_drive_variant_validates_and_runs_on_the_drive(ssp_dir: Path, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert validate(ssp_dir, "RealDrive") == []
    system = load(ssp_dir, "RealDrive")
    assert can_drive_components(system.annotations) == ["plant"]
    assert can_drive_components(load(ssp_dir).annotations) == []
    assert run_cli(ssp_dir, tmp_path, "--variant", "RealDrive", "--simulated-drive") == 0
    printed = capsys.readouterr().out
    assert "ergometer_real_drive" in printed
    assert_drive_run(tmp_path, printed)


def test_the_drive_needs_a_bus(ssp_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(ssp_dir, tmp_path, "--variant", "RealDrive") == 2
    assert "--can-interface and --can-channel" in capsys.readouterr().err
    assert run_cli(ssp_dir, tmp_path, "--simulated-drive") == 2
    assert "--plant can" in capsys.readouterr().err
    assert not (tmp_path / "res.blf").exists()


def run_master(ssp_dir: Path, client: DriveClient | None = None, component: type[DriveComponent] = DriveComponent,
               stop: float = STOP, pacer: RealTime | None = None) -> tuple[Result, int]:
    """The ergometer SSP for ``stop`` s, on ``client`` if given; the results and the run's deadline misses."""
    execution, _ = open_system(ssp_dir, in_process=True,
                               substitutes={"plant": component("plant", client)} if client else None)
    recorder = Recorder()
    with execution:
        execution.run(stop, observers=[recorder], pacer=pacer)
        misses = client.misses if client else 0  # before the stop ramp on close (which waits 2 h per cycle)
    return recorder.result(), misses


def test_master_on_the_simulated_drive_gives_the_fmu_speeds(ssp_dir: Path) -> None:
    reference, _ = run_master(ssp_dir)
    with simulated_rig(MotorParams()) as config:
        result, misses = run_master(ssp_dir, DriveClient(config, step=H, safety=SAFETY, physics_input=True))
    assert misses == 0
    assert_same_speeds(reference, result)


class Lockstep(DriveComponent):
    """The drive component in lockstep: each step waits for its own feedback (the exchange before issue 18)."""

    def do_step(self, time: float, step: float) -> None:
        super().do_step(time, step)
        super().collect()


@pytest.mark.parametrize("pacer", [None, RealTime()], ids=["unpaced", "paced"])
def test_the_split_exchange_gives_the_lockstep_results_to_the_bit(ssp_dir: Path, pacer: RealTime | None) -> None:
    """Sent in the plant's step, collected after the pacer's wait (docs/models.md, "The CAN exchange and the
    plant's delay"): the plant is last in the order, so every component reads what lockstep gives it."""
    runs = []
    for component in (Lockstep, DriveComponent):
        with simulated_rig(MotorParams()) as config:
            client = DriveClient(config, step=H, safety=SAFETY, physics_input=True)
            runs.append(run_master(ssp_dir, client, component, stop=0.5, pacer=pacer if component is not Lockstep
                                   else None))
    (lockstep, lockstep_misses), (split, split_misses) = runs
    assert lockstep_misses == split_misses == 0
    assert np.max(np.abs(np.asarray(split["plant.omega_L"]))) > 0.5  # the wheels moved
    assert np.array_equal(lockstep.array, split.array)


def test_the_drive_gets_the_plant_parameters(ssp_dir: Path) -> None:
    system = load(ssp_dir, "RealDrive")
    assert plant_params(parameter_values(system), "plant") == MotorParams()
    assert plant_params(parameter_values(system, Overrides([], {"plant.tau_max": "8"})), "plant").tau_max == 8.0
    with pytest.raises(WcfmiError, match="not motor parameters"):
        plant_params(parameter_values(system, Overrides([], {"plant.omega_L": "1"})), "plant")


def test_the_bus_log_takes_any_channel_name(tmp_path: Path) -> None:
    """python-can's BLF writer reads a channel name's trailing digits as a channel number and fails past 65535."""
    import can

    from wcfmi.drive.canlog import BusLog

    log = BusLog(tmp_path / "run.blf")
    log.on_message_received(can.Message(arbitration_id=0x181, data=b"\x01\x02", channel="drive-123456789"))
    log.stop()
    frames = list(can.BLFReader(str(tmp_path / "run.blf")))
    assert [(f.arbitration_id, bytes(f.data)) for f in frames] == [(0x181, b"\x01\x02")]


def test_the_bus_log_writes_what_python_can_writes(tmp_path: Path) -> None:
    """The log's batch writer gives python-can's BLFWriter's file byte for byte (classic frames both ways, remote,
    extended, error and FD frames, over several containers), and a ring that laps loses and counts the oldest."""
    import can

    from wcfmi.drive.canlog import BusLog

    t = 1.8e9 + 0.123456
    frames = [can.Message(timestamp=t + k * 1e-4, arbitration_id=0x201 + k % 3, data=bytes([k % 256] * (k % 9)),
                          is_extended_id=False, is_rx=bool(k % 2)) for k in range(6000)]
    frames += [can.Message(timestamp=t + 1, arbitration_id=0x1ABCDE, data=b"\x01", is_extended_id=True),
               can.Message(timestamp=t + 2, arbitration_id=0x181, is_remote_frame=True, dlc=8, is_extended_id=False),
               can.Message(timestamp=t + 3, arbitration_id=0, is_error_frame=True, is_extended_id=False),
               can.Message(timestamp=t + 4, arbitration_id=0x181, data=bytes(range(12)), is_fd=True,
                           bitrate_switch=True, is_extended_id=False),
               can.Message(timestamp=t + 5, arbitration_id=0x080, data=b"", is_extended_id=False, is_rx=False)]
    ours = BusLog(tmp_path / "ours.blf", period=0.001)
    theirs = can.BLFWriter(str(tmp_path / "theirs.blf"))
    for frame in frames:
        theirs.on_message_received(frame)
        if frame.is_rx:
            ours.on_message_received(frame)
        else:
            ours.sent(frame.arbitration_id, frame.data, frame.timestamp)
    ours.stop()
    theirs.stop()
    assert (tmp_path / "ours.blf").read_bytes() == (tmp_path / "theirs.blf").read_bytes()
    small = BusLog(tmp_path / "lapped.blf", capacity=16, period=60.0)
    for k in range(40):
        small.sent(0x201, bytes([k]), t + k * 1e-3)
    small.stop()
    kept = [f.data[0] for f in can.BLFReader(str(tmp_path / "lapped.blf"))]
    assert small.dropped == 24 and kept == list(range(24, 40))
