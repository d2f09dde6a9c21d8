"""CiA 402 vocabulary shared by the simulated drive, the client and the log decoder.

The power state machine (statusword 0x6041 / controlword 0x6040), the modes of operation, the PDO layouts
(mapping entries ↔ ``struct`` formats) and the one place where drive units meet wheel units
(:class:`DriveScaling`).

Examples
--------
>>> state_of(0x0027) is State.OPERATION_ENABLED
True
>>> scaling = DriveScaling(ratio=6.0)
>>> scaling.wheel_to_velocity(1.0)  # 1 rad/s at the wheel, in 0.001 rpm of the motor
57296
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from wcfmi.errors import RecordingError

SYNC_COB_ID = 0x080
NMT_COB_ID = 0x000
HEARTBEAT_BASE = 0x700
EMCY_BASE = 0x080

MODE_PV = 3
"""Profile velocity mode (0x6060 value)."""
MODE_CSV = 9
"""Cyclic synchronous velocity mode (0x6060 value)."""
MODE_BITS = {MODE_PV: 1 << 2, MODE_CSV: 1 << 8}
"""Bit of each mode in the supported drive modes 0x6502."""


class State(IntEnum):
    """CiA 402 power states, valued by their statusword bit pattern."""

    NOT_READY_TO_SWITCH_ON = 0x0000
    SWITCH_ON_DISABLED = 0x0040
    READY_TO_SWITCH_ON = 0x0021
    SWITCHED_ON = 0x0023
    OPERATION_ENABLED = 0x0027
    QUICK_STOP_ACTIVE = 0x0007
    FAULT_REACTION_ACTIVE = 0x000F
    FAULT = 0x0008


class Command(IntEnum):
    """Controlword values of the device-control commands (fault reset is bit 7)."""

    DISABLE_VOLTAGE = 0x0000
    QUICK_STOP = 0x0002
    SHUTDOWN = 0x0006
    SWITCH_ON = 0x0007
    ENABLE_OPERATION = 0x000F
    FAULT_RESET = 0x0080


STATUS_VOLTAGE_ENABLED = 1 << 4
STATUS_REMOTE = 1 << 9
STATUS_INTERNAL_LIMIT = 1 << 11
STATUS_FAULT = 1 << 3


def state_of(statusword: int) -> State | None:
    """The power state a statusword shows, or ``None`` for a pattern CiA 402 does not define."""
    low = statusword & 0x4F
    for state in (State.NOT_READY_TO_SWITCH_ON, State.SWITCH_ON_DISABLED, State.FAULT_REACTION_ACTIVE, State.FAULT):
        if low == state.value:
            return state
    masked = statusword & 0x6F
    for state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
        if masked == state.value:
            return state
    return None


def describe(statusword: int) -> str:
    """``0x0027 (OPERATION_ENABLED)``: a statusword for messages."""
    state = state_of(statusword)
    return f"0x{statusword:04X} ({state.name if state is not None else 'undefined state'})"


def transition(state: State, controlword: int, *, allow_enable: bool = True) -> State:
    """The state after ``controlword`` in ``state`` (CiA 402 transitions 2–12; 15 is the caller's, on an edge).

    No transition 16 (quick stop active → operation enabled): a stopped drive is never re-enabled by the
    command that was running before the stop. ``allow_enable=False`` makes the drive refuse transition 4.
    """
    if state in (State.FAULT, State.FAULT_REACTION_ACTIVE, State.NOT_READY_TO_SWITCH_ON):
        return state
    enabled = (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE)
    if not controlword & 0x02:  # disable voltage: transitions 7, 9, 10, 12
        return State.SWITCH_ON_DISABLED if state in enabled else state
    if not controlword & 0x04:  # quick stop: transitions 7, 10, 11
        if state is State.OPERATION_ENABLED:
            return State.QUICK_STOP_ACTIVE
        return State.SWITCH_ON_DISABLED if state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON) else state
    if state is State.QUICK_STOP_ACTIVE:
        return state
    if not controlword & 0x01:  # shutdown: transitions 2, 6, 8
        return State.READY_TO_SWITCH_ON
    if not controlword & 0x08:  # switch on: transitions 3, 5
        return State.SWITCHED_ON if state is not State.SWITCH_ON_DISABLED else state
    if state is State.SWITCHED_ON and allow_enable:  # enable operation: transition 4
        return State.OPERATION_ENABLED
    return state


# --- PDO layouts -------------------------------------------------------------------------------------------

_FORMATS = {0x0002: "b", 0x0003: "h", 0x0004: "i", 0x0005: "B", 0x0006: "H", 0x0007: "I", 0x0008: "f"}
"""``struct`` format of each CANopen basic data type (DS301 table 44)."""

Entry = tuple[int, int]
"""An object dictionary entry: (index, subindex)."""


def format_of(data_type: int) -> str:
    """The ``struct`` format character of a CANopen data type code; ``KeyError`` for a type PDOs here lack."""
    return _FORMATS[data_type]


def od_variable(od: Any, index: int, subindex: int) -> Any:
    """The variable at ``index:subindex`` of a canopen object dictionary (a plain variable ignores the sub)."""
    obj = od[index]
    return obj[subindex] if hasattr(obj, "subindices") else obj


def mapping_value(index: int, subindex: int, bits: int) -> int:
    """A PDO mapping entry (0x16xx/0x1Axx sub-index value): index << 16 | subindex << 8 | length in bits."""
    return index << 16 | subindex << 8 | bits


@dataclass(frozen=True)
class PdoLayout:
    """One PDO: its COB-ID, the entries it maps and their ``struct`` format (little-endian)."""

    cob_id: int
    entries: tuple[Entry, ...]
    fmt: str

    @property
    def codec(self) -> struct.Struct:
        """The compiled ``struct`` for packing and unpacking the PDO's data."""
        return struct.Struct("<" + self.fmt)

    def to_json(self) -> dict[str, object]:
        """A JSON-ready description (for the BLF log's sidecar)."""
        return {"cob_id": self.cob_id, "entries": [list(e) for e in self.entries], "fmt": self.fmt}

    @classmethod
    def from_json(cls, data: dict[str, object]) -> PdoLayout:
        """Inverse of :meth:`to_json`."""
        entries = data["entries"]
        if not isinstance(entries, list):
            raise RecordingError(f"PDO layout entries = {entries!r}: expected a list of [index, subindex]")
        return cls(int(str(data["cob_id"])), tuple((int(i), int(s)) for i, s in entries), str(data["fmt"]))


# --- units ---------------------------------------------------------------------------------------------------

_INT32 = 2**32


def wrap_int32(value: int) -> int:
    """``value`` modulo 2³² as a signed 32-bit integer (how an INTEGER32 position counter wraps)."""
    return (value + 2**31) % _INT32 - 2**31


@dataclass(frozen=True)
class DriveScaling:
    """The one place where drive units meet wheel units.

    Drive units: velocity in 0.001 rpm of the motor (0x606C, 0x60FF, 0x607F; accelerations per second), torque
    in ‰ of the motor rated torque 0x6076 (0x6077, 0x60B2, 0x6072), position in encoder counts (0x6064, with
    0x608F counts per motor revolution). Wheel units: rad/s, N·m at the wheel, rad. The motor turns
    ``ratio`` = n = r / r_roll times per wheel turn (:attr:`wcfmi.models.motor.MotorParams.ratio`).

    Parameters
    ----------
    ratio
        Motor turns per wheel turn n [1].
    rated_torque_mNm
        Motor rated torque 0x6076 [mN.m at the shaft].
    counts
        Encoder counts per motor revolution (0x608F:1 / 0x608F:2) [1].
    """

    ratio: float
    rated_torque_mNm: int = 1000
    counts: int = 2**24

    @property
    def _velocity_unit(self) -> float:
        """One drive velocity unit in wheel rad/s: 0.001 rpm of the motor / n."""
        return 2.0 * math.pi / 60.0 / 1000.0 / self.ratio

    def wheel_to_velocity(self, omega: float) -> int:
        """Wheel speed [rad/s] → drive velocity [0.001 rpm of the motor], rounded."""
        return round(omega / self._velocity_unit)

    def velocity_to_wheel(self, velocity: int) -> float:
        """Drive velocity [0.001 rpm of the motor] → wheel speed [rad/s]."""
        return velocity * self._velocity_unit

    def wheel_to_torque(self, tau: float) -> int:
        """Torque at the wheel [N.m] → drive torque [‰ of rated], rounded."""
        return round(tau / self.ratio * 1e6 / self.rated_torque_mNm)

    def torque_to_wheel(self, torque: int) -> float:
        """Drive torque [‰ of rated] → torque at the wheel [N.m]."""
        return torque * self.rated_torque_mNm * 1e-6 * self.ratio

    @property
    def angle_quantum(self) -> float:
        """One encoder count at the wheel [rad]."""
        return 2.0 * math.pi / (self.counts * self.ratio)

    def counts_to_wheel(self, counts: int) -> float:
        """Encoder counts → wheel angle [rad]."""
        return counts * self.angle_quantum

    def wheel_to_counts(self, theta: float) -> int:
        """Wheel angle [rad] (a whole number of counts, as the plant reports it) → encoder counts."""
        return round(theta / self.angle_quantum)
