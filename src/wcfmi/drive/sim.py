"""A simulated CiA 402 drive: the :class:`~wcfmi.models.motor.MotorPlant` physics behind CANopen.

Two axes, one node each (ids 1 and 2 by default: left and right wheel), sharing one SYNC and one physics
model. Object dictionary: ``wcfmi_drive.eds`` beside this module. What it does, as a cyclic servo drive does:

- NMT: boot-up on start and on reset; PDOs only in OPERATIONAL; leaving OPERATIONAL while enabled triggers
  the abort-connection reaction 0x6007 (3: quick stop).
- The CiA 402 state machine on controlword 0x6040 (SDO at once, RPDO at SYNC), statusword 0x6041; modes
  0x6060/0x6061, CSV (9) and PV (3) as 0x6502 allows; PV ramps to the target at 0x6083.
- Synchronous PDOs, one cycle of delay: the RPDO received before SYNC k is latched at SYNC k and acts over
  the next cycle; at SYNC k the physics advances over the cycle that ends there (by the communication cycle
  period 0x1006) and the TPDOs report the state at SYNC k. This is exactly ``MotorPlant`` with
  ``delay_cycles=1`` stepped once per SYNC, so a client in lockstep sees the plant's outputs.
- Safety in the drive: heartbeat producer 0x1017, master-heartbeat consumer 0x1016 (lost → 0x6007 reaction,
  EMCY 0x8130), command deadline 0x2102 (no RPDO for that many SYNCs → reaction, EMCY 0x8250), limits
  0x607F/0x6080 on the velocity and 0x6072 on the torque, quick-stop ramp 0x6085 with option 0x605A
  (1, 2: then SWITCH ON DISABLED; 5, 6: stay in QUICK STOP ACTIVE). A stopping axis keeps its physics running
  on the drive's own clock when the SYNCs stop.
- Test-only physics input: the hand moment on the wheel, object 0x2100 (REAL32, N·m at the wheel), in an RPDO
  or through :meth:`SimulatedDrive.set_hand_moments`. A real drive has no such object: there the hand acts
  on the wheel itself.

Disabled axes hold their wheel at zero command (as a holding brake would); the physics has one torque limit
for both axes, from the lower of the two 0x6072.

Run it in its own process with ``wcfmi drive-sim`` (:mod:`wcfmi.cli.drive`; by default on the ``loopback`` bus
from port 43113 of 127.0.0.1, :mod:`wcfmi.drive.loopback`).
"""

from __future__ import annotations

import logging
import math
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import can
import canopen
from canopen import SdoAbortedError

from wcfmi.drive.cia402 import (
    HEARTBEAT_BASE,
    MODE_BITS,
    MODE_CSV,
    MODE_PV,
    NMT_COB_ID,
    STATUS_INTERNAL_LIMIT,
    STATUS_REMOTE,
    STATUS_VOLTAGE_ENABLED,
    SYNC_COB_ID,
    DriveScaling,
    Entry,
    PdoLayout,
    State,
    format_of,
    od_variable,
    transition,
    wrap_int32,
)
from wcfmi.models.motor import MotorParams, MotorPlant, MotorState

logger = logging.getLogger(__name__)

EDS_NAME = "wcfmi_drive.eds"
"""The drive's object dictionary, beside this module."""


def eds_path() -> Path:
    """The EDS file, looked up when needed in the package's folders, not once at import.

    Inside an FMU the folder this module was imported from can be gone (a host deleted an earlier FMU of the
    same build); the package's search path then holds the copies that exist
    (:func:`wcfmi.fmi.slave.refresh_package_paths`).
    """
    package = sys.modules[__name__.rpartition(".")[0]]
    for folder in getattr(package, "__path__", ()):
        if (Path(folder) / EDS_NAME).is_file():
            return Path(folder) / EDS_NAME
    return Path(__file__).with_name(EDS_NAME)
"""The object dictionary of the simulated drive (one axis)."""

PRE_OPERATIONAL, OPERATIONAL, STOPPED, INITIALISING = 127, 5, 4, 0
_STOPPING = (State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)
_VOLTAGE = (State.SWITCHED_ON, State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE)
_TARGET, _OFFSET, _CONTROL, _HAND = (0x60FF, 0), (0x60B2, 0), (0x6040, 0), (0x2100, 0)
_NO_HAND = (0.0,) * 8
"""The plant's hand impedance inputs K_h, B_h, I_h, theta_ref: the hand moment reaches the drive evaluated
(DriveClient._hands)."""


@dataclass(eq=False)
class _Axis:
    """One axis (node) of the simulated drive: its CiA 402 state and what its RPDOs last brought."""

    node: Any
    side: int
    state: State = State.SWITCH_ON_DISABLED
    nmt: int = INITIALISING
    rx: dict[Entry, float] = field(default_factory=dict)
    fresh: bool = False
    silent_syncs: int = 0
    ramp: float = 0.0
    limited: bool = False
    controlword: int = 0
    rpdos: list[PdoLayout] = field(default_factory=list)
    tpdos: list[PdoLayout] = field(default_factory=list)
    next_heartbeat: float = 0.0
    values: dict[Entry, float] = field(default_factory=dict)
    history: list[State] = field(default_factory=list)

    @property
    def id(self) -> int:
        """The axis' node id."""
        return int(self.node.id)


class SimulatedDrive:
    """Two simulated CiA 402 axes on one CAN bus (a context manager; :meth:`close` is idempotent).

    Parameters
    ----------
    bus
        An open python-can bus; the drive installs its own Notifier on it and shuts it down on close.
    node_ids
        Node ids of the left and right axes.
    params
        Physics of both sides (:class:`~wcfmi.models.motor.MotorParams`; ``delay_cycles`` is forced to 1).
    supported_modes
        Value of 0x6502 (bit 2: PV, bit 8: CSV).
    refuse_enable
        Fault injection: the axes never reach OPERATION ENABLED.
    tick
        Period of the drive's own clock [s] (heartbeats, consumer, free-running stop ramps).

    Examples
    --------
    >>> bus = can.Bus(interface="virtual", channel="doc-sim", ignore_config=True)
    >>> with SimulatedDrive(bus) as drive:
    ...     drive.state(0).name
    'SWITCH_ON_DISABLED'
    """

    def __init__(self, bus: can.BusABC, *, node_ids: Sequence[int] = (1, 2), params: MotorParams | None = None,
                 supported_modes: int = MODE_BITS[MODE_PV] | MODE_BITS[MODE_CSV], refuse_enable: bool = False,
                 tick: float = 0.005) -> None:
        self._params = (params or MotorParams()).replace(delay_cycles=1)
        self._plant = MotorPlant(self._params)
        self._pstate: MotorState = self._plant.initial_state()
        self._out = self._plant.outputs(self._pstate)
        self._scaling = DriveScaling(ratio=self._params.ratio, counts=self._params.counts)
        self._supported = supported_modes
        self._refuse_enable = refuse_enable
        self._tick = tick
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._muted = False
        self._heartbeat_muted = False
        self._consumer: tuple[int, float] | None = None
        self._master_seen: float | None = None
        self._consumer_tripped = False
        self._last_sync = time.monotonic()
        self._last_physics = self._last_sync
        self._syncs = 0
        self._closed = False
        self.network = canopen.Network(bus)
        self._axes = [self._make_axis(node_id, side) for side, node_id in enumerate(node_ids)]
        self.network.subscribe(NMT_COB_ID, self._on_nmt)
        self.network.subscribe(SYNC_COB_ID, self._on_sync)
        self.network.connect()
        for axis in self._axes:
            self._boot(axis)
        self._thread = threading.Thread(target=self._clock, name="wcfmi-sim-drive", daemon=True)
        self._thread.start()

    def _make_axis(self, node_id: int, side: int) -> _Axis:
        node: Any = canopen.LocalNode(node_id, str(eds_path()))
        self.network.add_node(node)
        # The drive runs its own NMT and heartbeat (canopen's NmtSlave sends no boot-up on reset).
        self.network.unsubscribe(NMT_COB_ID, node.nmt.on_command)
        node._write_callbacks.remove(node.nmt.on_write)
        axis = _Axis(node, side)
        node.add_read_callback(lambda index, subindex, od: self._read(axis, index, subindex))
        node.add_write_callback(lambda index, subindex, od, data: self._write(axis, index, subindex, od, data))
        return axis

    # --- context manager -----------------------------------------------------------------------------------

    def __enter__(self) -> SimulatedDrive:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Disable both axes, stop the clock and the Notifier, shut the bus down (idempotent)."""
        if self._closed:
            return
        self._closed = True
        with self._lock:
            for axis in self._axes:
                self._set_state(axis, State.SWITCH_ON_DISABLED)
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.network.disconnect()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            logger.warning("SimulatedDrive was not closed; call close() or use it as a context manager")

    # --- test controls --------------------------------------------------------------------------------------

    def state(self, side: int) -> State:
        """The CiA 402 state of axis ``side`` (0 left, 1 right)."""
        return self._axes[side].state

    def history(self, side: int) -> list[State]:
        """Every state axis ``side`` went through, in order."""
        with self._lock:
            return list(self._axes[side].history)

    @property
    def speeds(self) -> tuple[float, float]:
        """True wheel speeds of the physics (left, right) [rad/s]."""
        with self._lock:
            return self._pstate.omega_L, self._pstate.omega_R

    @property
    def syncs(self) -> int:
        """SYNCs received so far."""
        return self._syncs

    def set_hand_moments(self, M_L: float, M_R: float) -> None:
        """Hand moments on the wheels [N.m] (the test-only physics input 0x2100, held until changed)."""
        with self._lock:
            self._axes[0].rx[_HAND], self._axes[1].rx[_HAND] = M_L, M_R

    def mute(self, muted: bool = True) -> None:
        """Fault injection: stop (or resume) sending TPDOs; everything else goes on."""
        self._muted = muted

    def stop_heartbeat(self) -> None:
        """Fault injection: stop producing heartbeats; everything else goes on."""
        self._heartbeat_muted = True

    def inject_fault(self, side: int, code: int = 0x2310, register: int = 0x03) -> None:
        """Fault injection: axis ``side`` faults (default 0x2310, continuous over-current) and sends an EMCY."""
        with self._lock:
            axis = self._axes[side]
            self._set_error(axis, code, register)
            self._stop_axis(axis, State.FAULT_REACTION_ACTIVE)
            axis.node.emcy.send(code, register)

    # --- NMT ----------------------------------------------------------------------------------------------------

    def _boot(self, axis: _Axis) -> None:
        axis.nmt = INITIALISING
        self.network.send_message(HEARTBEAT_BASE + axis.id, bytes([0]))
        axis.nmt = PRE_OPERATIONAL
        axis.next_heartbeat = time.monotonic()

    def _on_nmt(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if len(data) < 2:
            return
        command, target = data[0], data[1]
        with self._lock:
            for axis in self._axes:
                if target in (0, axis.id):
                    self._nmt_command(axis, command)

    def _nmt_command(self, axis: _Axis, command: int) -> None:
        if command in (0x81, 0x82):  # reset node / reset communication
            self._set_state(axis, State.SWITCH_ON_DISABLED)
            store = axis.node.data_store
            for index in [i for i in store if command == 0x81 or i < 0x2000]:
                del store[index]
            axis.values.clear()
            self._consumer, self._master_seen, self._consumer_tripped = None, None, False
            self._boot(axis)
        elif command == 0x01:
            self._configure(axis)
            axis.nmt = OPERATIONAL
        elif command in (0x02, 0x80):
            if axis.nmt == OPERATIONAL:
                self._communication_error(axis, 0x8100, "left NMT OPERATIONAL")
            axis.nmt = STOPPED if command == 0x02 else PRE_OPERATIONAL

    def _configure(self, axis: _Axis) -> None:
        """Read the PDO maps, the cycle period and the limits from the object dictionary (NMT start)."""
        for layout in axis.rpdos:
            self.network.unsubscribe(layout.cob_id)
        axis.rpdos = self._layouts(axis, 0x1400, 0x1600)
        axis.tpdos = self._layouts(axis, 0x1800, 0x1A00)
        for layout in axis.rpdos:
            self.network.subscribe(layout.cob_id, self._rpdo_handler(axis, layout))
        rated = int(self._get(axis, 0x6076))
        self._scaling = DriveScaling(ratio=self._params.ratio, rated_torque_mNm=rated, counts=self._params.counts)
        tau_max = min(self._get(a, 0x6072) for a in self._axes) * rated * 1e-6
        if not math.isclose(tau_max, self._params.tau_max, rel_tol=1e-9) and tau_max > 0:
            self._params = self._params.replace(tau_max=tau_max)
            self._plant = MotorPlant(self._params)  # same state layout: the motion goes on
        logger.info("node %d: OPERATIONAL, cycle %.6f s, RPDOs %s, TPDOs %s", axis.id, self._period,
                    axis.rpdos, axis.tpdos)

    def _layouts(self, axis: _Axis, comm: int, mapping: int) -> list[PdoLayout]:
        layouts = []
        od = axis.node.object_dictionary
        for n in range(512):
            if comm + n not in od:
                break
            cob_id = int(self._get(axis, comm + n, 1))
            count = int(self._get(axis, mapping + n, 0))
            if cob_id & 0x80000000 or count == 0:
                continue
            entries, fmt = [], ""
            for k in range(1, count + 1):
                value = int(self._get(axis, mapping + n, k))
                index, sub = value >> 16, (value >> 8) & 0xFF
                entries.append((index, sub))
                fmt += format_of(od_variable(od, index, sub).data_type)
            layouts.append(PdoLayout(cob_id & 0x7FF, tuple(entries), fmt))
        return layouts

    def _get(self, axis: _Axis, index: int, subindex: int = 0) -> float:
        """A configuration object's value as the drive holds it (written, else the EDS default), cached."""
        value = axis.values.get((index, subindex))
        if value is None:
            var = od_variable(axis.node.object_dictionary, index, subindex)
            value = axis.values[(index, subindex)] = float(var.decode_raw(axis.node.get_data(index, subindex)))
        return value

    @property
    def _period(self) -> float:
        period = self._get(self._axes[0], 0x1006) * 1e-6
        return period if period > 0 else 1e-3

    # --- SDO access -------------------------------------------------------------------------------------------

    def _read(self, axis: _Axis, index: int, subindex: int) -> float | None:
        with self._lock:
            if index == 0x6041:
                return self._statusword(axis)
            if index == 0x6061:
                return self._get_mode(axis)
            if index in (0x606C, 0x6077, 0x6064):
                return self._feedback(axis, index)
            if index == 0x608F and subindex == 1:
                return int(self._params.counts)
            if index == 0x6502:
                return self._supported
            return None

    def _write(self, axis: _Axis, index: int, subindex: int, od: Any, data: bytes) -> None:
        value = od.decode_raw(data)
        with self._lock:
            if index == 0x6040:
                self._controlword(axis, int(value))
            elif index == 0x6060 and not (MODE_BITS.get(int(value), 0) & self._supported):
                raise SdoAbortedError(0x06090030)  # value range of parameter exceeded
            elif index == 0x1016:
                master, ms = (int(value) >> 16) & 0x7F, int(value) & 0xFFFF
                self._consumer = (master, ms * 1e-3) if ms else None
                self._master_seen, self._consumer_tripped = None, False
                if ms and not self.network.subscribers.get(HEARTBEAT_BASE + master):
                    self.network.subscribe(HEARTBEAT_BASE + master, self._on_master_heartbeat)
            elif (index, subindex) in (_TARGET, _OFFSET, _HAND):
                axis.rx[(index, subindex)] = value
            axis.values[(index, subindex)] = float(value)

    def _get_mode(self, axis: _Axis) -> int:
        return int(self._get(axis, 0x6060))

    # --- the state machine ------------------------------------------------------------------------------------

    def _set_state(self, axis: _Axis, state: State) -> None:
        if state is not axis.state:
            logger.info("node %d: %s -> %s", axis.id, axis.state.name, state.name)
            axis.state = state
            axis.history.append(state)

    def _controlword(self, axis: _Axis, controlword: int) -> None:
        old, rising_reset = axis.state, controlword & 0x80 and not axis.controlword & 0x80
        axis.controlword = controlword
        if old is State.FAULT and rising_reset:  # transition 15
            self._set_error(axis, 0, 0)
            axis.node.emcy.reset()
            self._set_state(axis, State.SWITCH_ON_DISABLED)
            return
        new = transition(old, controlword, allow_enable=not self._refuse_enable)
        if new is State.QUICK_STOP_ACTIVE and old is not new:
            self._stop_axis(axis, new)
        else:
            self._set_state(axis, new)

    def _stop_axis(self, axis: _Axis, state: State) -> None:
        """Enter QUICK STOP ACTIVE or FAULT REACTION ACTIVE, ramping from the actual speed."""
        if axis.state in (State.OPERATION_ENABLED, *_STOPPING):
            axis.ramp = self._pstate[axis.side]
            self._set_state(axis, state)
        elif state is State.FAULT_REACTION_ACTIVE:
            axis.ramp = 0.0
            self._set_state(axis, State.FAULT)
        else:
            self._set_state(axis, State.SWITCH_ON_DISABLED)

    def _set_error(self, axis: _Axis, code: int, register: int) -> None:
        """Error code 0x603F and error register 0x1001 (0, 0: no error)."""
        axis.node.data_store.setdefault(0x603F, {})[0] = code.to_bytes(2, "little")
        axis.node.data_store.setdefault(0x1001, {})[0] = bytes([register])
        axis.values[(0x603F, 0)], axis.values[(0x1001, 0)] = code, register

    def _communication_error(self, axis: _Axis, code: int, why: str) -> None:
        """The abort-connection reaction 0x6007 (1 fault, 2 disable voltage, 3 quick stop) and an EMCY."""
        if axis.state not in (State.OPERATION_ENABLED, State.SWITCHED_ON, State.READY_TO_SWITCH_ON):
            return
        option = int(self._get(axis, 0x6007))
        logger.warning("node %d: %s: abort-connection option %d", axis.id, why, option)
        if option == 1:
            self._set_error(axis, code, 0x11)
            self._stop_axis(axis, State.FAULT_REACTION_ACTIVE)
        elif option == 2:
            self._set_state(axis, State.SWITCH_ON_DISABLED)
        elif option == 3:
            self._stop_axis(axis, State.QUICK_STOP_ACTIVE)
        axis.node.emcy.send(code, 0x11)

    def _statusword(self, axis: _Axis) -> int:
        word = axis.state.value | STATUS_REMOTE
        if axis.state in _VOLTAGE:
            word |= STATUS_VOLTAGE_ENABLED
        if axis.limited or self._out[6 + axis.side]:
            word |= STATUS_INTERNAL_LIMIT
        return word

    # --- cyclic exchange ------------------------------------------------------------------------------------

    def _rpdo_handler(self, axis: _Axis, layout: PdoLayout) -> Any:
        codec, entries = layout.codec, layout.entries
        command = _TARGET in entries or _CONTROL in entries

        def on_rpdo(can_id: int, data: bytearray, timestamp: float) -> None:
            if axis.nmt != OPERATIONAL or len(data) != codec.size:
                return
            with self._lock:
                axis.rx.update(zip(entries, codec.unpack(data), strict=True))
                axis.fresh = axis.fresh or command
        return on_rpdo

    def _on_sync(self, can_id: int, data: bytearray, timestamp: float) -> None:
        with self._lock:
            self._syncs += 1
            self._last_sync = time.monotonic()
            for axis in self._axes:
                if axis.nmt != OPERATIONAL:
                    continue
                if axis.fresh:
                    axis.fresh, axis.silent_syncs = False, 0
                    self._controlword(axis, int(axis.rx.get(_CONTROL, axis.controlword)))
                else:
                    axis.silent_syncs += 1
                    deadline = int(self._get(axis, 0x2102))
                    if deadline and axis.silent_syncs == deadline:
                        self._communication_error(axis, 0x8250, f"no RPDO for {deadline} SYNCs")
            self._advance(self._period)
            if self._muted:
                return
            for axis in self._axes:
                if axis.nmt == OPERATIONAL:
                    for layout in axis.tpdos:
                        values = [self._tx_value(axis, entry) for entry in layout.entries]
                        self.network.send_message(layout.cob_id, layout.codec.pack(*values))

    def _command(self, axis: _Axis, h: float) -> tuple[float, float]:
        """Velocity command and torque feed-forward at the wheel [rad/s, N.m] the axis applies over a cycle."""
        s = self._scaling
        if axis.state is State.OPERATION_ENABLED:
            target = s.velocity_to_wheel(int(axis.rx.get(_TARGET, 0)))
            limit = min(self._get(axis, 0x607F), self._get(axis, 0x6080) * 1000.0)
            vmax = s.velocity_to_wheel(int(limit))
            velocity = min(max(target, -vmax), vmax)
            axis.limited = velocity != target
            feed_forward = s.torque_to_wheel(int(axis.rx.get(_OFFSET, 0)))  # the sum is limited by 0x6072
            if self._get_mode(axis) == MODE_PV:
                step = s.velocity_to_wheel(int(self._get(axis, 0x6083))) * h
                velocity = _towards(axis.ramp, velocity, step)
            axis.ramp = velocity
            return velocity, feed_forward
        if axis.state in _STOPPING:
            axis.ramp = _towards(axis.ramp, 0.0, s.velocity_to_wheel(int(self._get(axis, 0x6085))) * h)
            return axis.ramp, 0.0
        axis.ramp = 0.0
        return 0.0, 0.0

    def _advance(self, h: float) -> None:
        """Advance the physics by ``h`` [s] with each axis' command; finish the stop ramps that reached zero."""
        (v_L, f_L), (v_R, f_R) = (self._command(axis, h) for axis in self._axes)
        hands = [float(axis.rx.get(_HAND, 0.0)) for axis in self._axes]
        self._pstate, self._out = self._plant.step(self._pstate, (v_L, v_R, f_L, f_R, *hands, *_NO_HAND), h)
        self._last_physics = time.monotonic()
        for axis in self._axes:
            if axis.state in _STOPPING and axis.ramp == 0.0:
                if axis.state is State.FAULT_REACTION_ACTIVE:
                    self._set_state(axis, State.FAULT)
                elif int(self._get(axis, 0x605A)) in (1, 2):
                    self._set_state(axis, State.SWITCH_ON_DISABLED)

    def _feedback(self, axis: _Axis, index: int) -> int:
        s, out, side = self._scaling, self._out, axis.side
        if index == 0x606C:
            return int(s.wheel_to_velocity(out[side]))
        if index == 0x6077:
            return max(-32768, min(32767, s.wheel_to_torque(out[4 + side])))
        return wrap_int32(s.wheel_to_counts(out[2 + side]))

    def _tx_value(self, axis: _Axis, entry: Entry) -> float:
        index, subindex = entry
        if index == 0x6041:
            return self._statusword(axis)
        if index in (0x606C, 0x6077, 0x6064):
            return self._feedback(axis, index)
        if index == 0x6061:
            return self._get_mode(axis)
        return self._get(axis, index, subindex)

    # --- the drive's own clock ------------------------------------------------------------------------------

    def _on_master_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        self._master_seen = time.monotonic()
        self._consumer_tripped = False

    def _clock(self) -> None:
        while not self._stop.wait(self._tick):
            try:
                with self._lock:
                    self._clock_tick(time.monotonic())
            except can.CanError as err:  # the bus went away under us: nothing left to drive
                logger.error("simulated drive clock: %s", err)
                return

    def _clock_tick(self, now: float) -> None:
        for axis in self._axes:
            period = self._get(axis, 0x1017) * 1e-3
            if period > 0 and not self._heartbeat_muted and now >= axis.next_heartbeat:
                self.network.send_message(HEARTBEAT_BASE + axis.id, bytes([axis.nmt]))
                axis.next_heartbeat = max(axis.next_heartbeat + period, now)
        if self._consumer is not None and self._master_seen is not None and not self._consumer_tripped:
            master, timeout = self._consumer
            if now - self._master_seen > timeout:
                self._consumer_tripped = True
                for axis in self._axes:
                    self._communication_error(axis, 0x8130, f"heartbeat of node {master} lost")
        stopping = any(axis.state in _STOPPING for axis in self._axes)
        if stopping and now - self._last_sync > 3 * self._period:
            self._advance(min(now - self._last_physics, 0.05))


def _towards(value: float, target: float, step: float) -> float:
    """``value`` moved toward ``target`` by at most ``step`` (≥ 0)."""
    if value < target:
        return min(value + step, target)
    return max(value - step, target)
