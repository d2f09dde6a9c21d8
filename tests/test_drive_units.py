"""CiA 402 vocabulary, unit scaling and pacing: no bus needed."""

from __future__ import annotations

import math
import signal

import pytest

from conftest import needs

needs("can", "canopen")

from wcfmi.drive.cia402 import (  # noqa: E402
    Command,
    DriveScaling,
    PdoLayout,
    State,
    describe,
    mapping_value,
    state_of,
    transition,
    wrap_int32,
)
from wcfmi.drive.client import SafetyConfig, bus_load, stop_on_signals  # noqa: E402
from wcfmi.errors import DriveConfigError, DriveError, DriveTimeoutError, WcfmiError  # noqa: E402
from wcfmi.pacing import RealTime  # noqa: E402


@pytest.mark.parametrize("state", list(State))
def test_statusword_round_trip(state: State) -> None:
    assert state_of(state.value | 0x0210) is state  # remote and voltage bits do not change the state
    assert state.name in describe(state.value)


def test_undefined_statusword() -> None:
    assert state_of(0x0001) is None
    assert "undefined" in describe(0x0001)


@pytest.mark.parametrize("state, command, expected", [
    (State.SWITCH_ON_DISABLED, Command.SHUTDOWN, State.READY_TO_SWITCH_ON),
    (State.READY_TO_SWITCH_ON, Command.SWITCH_ON, State.SWITCHED_ON),
    (State.SWITCHED_ON, Command.ENABLE_OPERATION, State.OPERATION_ENABLED),
    (State.OPERATION_ENABLED, Command.SWITCH_ON, State.SWITCHED_ON),
    (State.OPERATION_ENABLED, Command.SHUTDOWN, State.READY_TO_SWITCH_ON),
    (State.OPERATION_ENABLED, Command.QUICK_STOP, State.QUICK_STOP_ACTIVE),
    (State.OPERATION_ENABLED, Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED),
    (State.SWITCHED_ON, Command.QUICK_STOP, State.SWITCH_ON_DISABLED),
    (State.QUICK_STOP_ACTIVE, Command.ENABLE_OPERATION, State.QUICK_STOP_ACTIVE),  # no transition 16
    (State.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED),
    (State.SWITCH_ON_DISABLED, Command.ENABLE_OPERATION, State.SWITCH_ON_DISABLED),
    (State.FAULT, Command.ENABLE_OPERATION, State.FAULT),
])
def test_transitions(state: State, command: int, expected: State) -> None:
    assert transition(state, command) is expected


def test_refused_enable() -> None:
    assert transition(State.SWITCHED_ON, Command.ENABLE_OPERATION, allow_enable=False) is State.SWITCHED_ON


def test_scaling_round_trips() -> None:
    s = DriveScaling(ratio=6.0, rated_torque_mNm=1000, counts=2**24)
    assert s.wheel_to_velocity(2 * math.pi / 6) == 60_000  # one motor turn per second = 60 rpm
    assert s.velocity_to_wheel(s.wheel_to_velocity(1.234)) == pytest.approx(1.234, abs=1e-5)
    assert s.wheel_to_torque(6.0) == 1000  # 6 N.m at the wheel = 1 N.m at the shaft = rated
    assert s.torque_to_wheel(s.wheel_to_torque(-12.3)) == pytest.approx(-12.3, abs=3e-3)
    assert s.counts_to_wheel(s.wheel_to_counts(5 * s.angle_quantum)) == pytest.approx(5 * s.angle_quantum)
    assert wrap_int32(2**31) == -(2**31) and wrap_int32(-1) == -1


def test_pdo_layout_json() -> None:
    layout = PdoLayout(0x181, ((0x6041, 0), (0x606C, 0)), "Hi")
    assert PdoLayout.from_json(layout.to_json()) == layout
    assert layout.codec.size == 6
    assert mapping_value(0x606C, 0, 32) == 0x606C0020


def test_errors_inherit_builtins() -> None:
    assert issubclass(DriveTimeoutError, TimeoutError) and issubclass(DriveTimeoutError, DriveError)
    assert issubclass(DriveConfigError, ValueError) and issubclass(DriveError, WcfmiError)
    with pytest.raises(DriveConfigError, match="on_limit"):
        SafetyConfig(on_limit="ignore")


def test_pacer_keeps_absolute_deadlines() -> None:
    now = [0.0]

    def clock() -> float:
        now[0] += 1e-4  # every reading advances the fake clock by 0.1 ms
        return now[0]

    pacer = RealTime(spin=2e-3, tolerance=3e-4, clock=clock)
    pacer.start(1e-3)
    for _ in range(50):
        pacer.wait()
    stats = pacer.stats()
    assert stats.cycles == 50 and stats.misses == 0
    assert stats.lateness_max < 3e-4  # does not accumulate over 50 cycles


def test_pacer_counts_misses_and_drops_the_passed_deadlines() -> None:
    now = [0.0]
    pacer = RealTime(spin=1.0, clock=lambda: now[0])
    pacer.start(1e-3)
    now[0] = 5.5e-3  # the loop stalled for five periods
    assert pacer.wait() == pytest.approx(4.5e-3)
    now[0] = 6.0e-3
    late = pacer.wait()  # the deadlines it passed were dropped: the next one is 6 ms, on the grid
    assert late == pytest.approx(0.0, abs=1e-9)
    assert pacer.stats().misses == 1 and pacer.stats().miss_rate == pytest.approx(1 / 2)


def test_sigterm_becomes_keyboard_interrupt() -> None:
    with pytest.raises(KeyboardInterrupt), stop_on_signals():
        signal.raise_signal(signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_bus_load() -> None:
    """Two axes at 1 kHz: RPDO 8 B ×2, SYNC, TPDOs 8 B + 4 B ×2 — too much for 500 kbit/s."""
    payloads = [8, 8, 0, 8, 8, 4, 4]
    assert 0.6 < bus_load(payloads, 1e-3, 1_000_000) < 0.8
    assert bus_load(payloads, 1e-3, 500_000) > 1.0


def test_wcfmi_drive_sim_takes_the_drives_own_options(capsys) -> None:
    """``wcfmi drive-sim --interface ...`` as README gives it (the verb hands every option to the drive)."""
    needs("lxml")  # the wcfmi command imports the SSP verbs' modules even to run drive-sim
    from wcfmi.cli import main

    assert main(["drive-sim", "--interface", "virtual", "--channel", "cli-drive-sim", "--duration", "0.1"]) == 0
    assert capsys.readouterr().out.strip() == "ready"
