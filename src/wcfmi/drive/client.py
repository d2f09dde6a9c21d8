"""The CAN drive component: a CiA 402 drive pair in the motor plant's place, under a safety supervisor.

Layering (architecture.md, "The real drive over CAN"): a python-can bus from an explicit :class:`BusConfig` →
canopen for NMT, SDO configuration with read-back, PDO maps, EMCY and heartbeats → our own cyclic exchange
and safety supervisor → the connectors of :class:`~wcfmi.models.motor.MotorPlant`.

The cyclic exchange (docs/models.md, "The CAN exchange and the plant's delay"): per step the command RPDO of
each axis, one SYNC, then both axes' TPDOs, the wait for them armed before anything is sent. The drive latches
the commands at SYNC k and reports its state at SYNC k: exactly ``MotorPlant`` with ``delay_cycles=1``. A step
is two halves, :meth:`DriveClient.send` (checks, commands, SYNC out) and :meth:`DriveClient.collect` (the
TPDOs of that SYNC); :meth:`DriveClient.step` is both at once (lockstep: it waits a bus round trip). The
master's :class:`~wcfmi.drive.component.DriveComponent` sends in its step and collects after the pacer's wait,
before any component reads its outputs: the same numbers, and the round trip is hidden in the wait.

The hot path packs into pre-built frames (``struct.pack_into`` on each frame's own bytearray, no canopen
object walk), and the record of the cycles is a flat ``array`` of floats (no object per cycle that lives on
for the garbage collector's full collections to walk: their pauses grew with the run, to 100 ms).

Start-up interlocks: boot-up of both nodes, identity 0x1018 and device profile 402, mode chosen from 0x6502
(CSV, else PV), every configuration object written and read back, limits included, then both axes taken to
OPERATION ENABLED through the cyclic exchange at zero command. Every cycle: notifier alive, error frames,
EMCY, drive heartbeat age, the master's own stall, command NaN/limit, feedback deadline (k misses in a row),
statusword. Any failure: quick stop at once, then the error (with every sample recorded) is raised; the
client never re-enables by itself. :meth:`DriveClient.close` (also on ``with`` exit and after a failure) ramps
to zero when it can, quick-stops, disables and leaves the nodes PRE-OPERATIONAL, then closes the BLF log.

A missed deadline holds the last feedback for that step, and ``max_misses`` misses in a row stop the drive.
The BLF log (:class:`~wcfmi.drive.canlog.BusLog`) records every frame of the run: ours as we send them, the
drive's as received, written off the cycle's thread; the bus need not give our frames back. A cycle takes
only the TPDOs stamped at or after its SYNC's send time (the rule :func:`~wcfmi.drive.feedback.read_log`
replays by, so the log and the client give the same numbers): a missed cycle's late TPDOs that reached us
before the next SYNC went out are not taken for its answer, though the receive thread handles them after. A
drive's late answer sent after that SYNC is taken by it (one sample one cycle old), as on a CAN bus.

The hand moments ``M_L``/``M_R`` are physical: a real drive never receives them. With
``physics_input=True`` (the simulated drive only) they go out in a second RPDO to the drive's test-only
object 0x2100.

Examples
--------
>>> config = BusConfig("virtual", "doc-client")
>>> with SimulatedDrive(config.open()), DriveClient(config, step=2e-3) as drive:  # doctest: +SKIP
...     drive.step((1.0, 1.0, 0.0, 0.0, 0.0, 0.0), 2e-3).omega_L
"""

from __future__ import annotations

import json
import logging
import math
import signal
import struct
import threading
import time
from array import array
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import can
import canopen
import numpy as np
from numpy.typing import NDArray

from wcfmi.drive.canlog import WALL_CLOCK_INTERFACES, BusLog, Restamp, own_cob_ids
from wcfmi.drive.cia402 import (
    HEARTBEAT_BASE,
    MODE_BITS,
    MODE_CSV,
    MODE_PV,
    NMT_COB_ID,
    STATUS_FAULT,
    SYNC_COB_ID,
    Command,
    DriveScaling,
    Entry,
    PdoLayout,
    State,
    describe,
    format_of,
    mapping_value,
    od_variable,
    state_of,
)
from wcfmi.drive.config import BusConfig, SafetyConfig, bus_load
from wcfmi.drive.feedback import FEEDBACK_DTYPE, DriveOutputs, FeedbackDecoder, sidecar
from wcfmi.drive.sim import eds_path
from wcfmi.errors import (
    DriveBusError,
    DriveCommandError,
    DriveConfigError,
    DriveError,
    DriveFaultError,
    DriveStateError,
    DriveTimeoutError,
)
from wcfmi.models.motor import MotorParams, hand_moment
from wcfmi.pacing import Pacer

__all__ = ["BusConfig", "DriveClient", "SafetyConfig", "bus_load", "stop_on_signals"]

logger = logging.getLogger(__name__)

SIDES = ("left", "right")
_RPDO1: tuple[Entry, ...] = ((0x6040, 0), (0x60FF, 0), (0x60B2, 0))
_RPDO2: tuple[Entry, ...] = ((0x2100, 0),)
_TPDO1: tuple[Entry, ...] = ((0x6041, 0), (0x606C, 0), (0x6077, 0))
_TPDO2: tuple[Entry, ...] = ((0x6064, 0),)
_SAMPLE_DTYPE = np.dtype([*((name, FEEDBACK_DTYPE[name]) for name in FEEDBACK_DTYPE.names or ()),
                          ("missed", "u1"), ("round_trip", "f8")])


@dataclass
class _Link:
    """What the receive thread reports to the loop: the current cycle's TPDOs, heartbeats, EMCYs, errors."""

    event: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)
    since: float = math.inf  # when this cycle's SYNC went out (wall clock): the TPDOs stamped after it answer it
    stale: int = 0  # TPDOs set aside while waiting: stamped before the SYNC (late answers to an earlier one)
    waiting: set[int] = field(default_factory=set)
    rx: dict[int, bytes] = field(default_factory=dict)
    heartbeat: dict[int, tuple[float, int]] = field(default_factory=dict)
    emcy: list[tuple[int, Any]] = field(default_factory=list)
    error_frames: int = 0
    arrived: float = 0.0


class _Health(can.Listener):
    """Counts error frames on the bus."""

    def __init__(self, link: _Link) -> None:
        self.link = link

    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_error_frame:
            self.link.error_frames += 1


class _Network(canopen.Network):
    """canopen's network, whose own frames (SDO requests, NMT) go into the run's log as they are sent."""

    log: BusLog | None = None

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        log = self.log
        if log is not None:
            with self.send_lock:
                log.sent(can_id, bytes(data), time.time(), remote=remote)
        super().send_message(can_id, data, remote)


class DriveClient:
    """Two CiA 402 axes over CAN with the connectors of ``MotorPlant`` (a context manager).

    Parameters
    ----------
    bus
        The bus configuration.
    params
        The plant the drives move (gear ratio n, torque limit); default :class:`MotorParams`.
    step
        Communication step h [s]: one SYNC per step, the drives' cycle period 0x1006.
    safety
        Supervisor limits and deadlines.
    eds
        Object dictionary of the drives (default: the simulated drive's EDS).
    physics_input
        Send the hand moments to the simulated drive's object 0x2100 (test-only; never for a real drive).
    log_path
        BLF file for every frame of the run (with a JSON sidecar for :func:`~wcfmi.drive.feedback.read_log`).
    pacer
        Pace each step in real time (:class:`wcfmi.pacing.RealTime`; ``None``: as fast as the drive answers).
    """

    def __init__(self, bus: BusConfig, *, params: MotorParams | None = None, step: float = 2e-3,
                 safety: SafetyConfig | None = None, eds: str | Path | None = None, physics_input: bool = False,
                 log_path: str | Path | None = None, pacer: Pacer | None = None) -> None:
        self.config = bus
        self.params = params or MotorParams()
        self.h = step
        self.safety = safety or SafetyConfig()
        self.eds = str(eds or eds_path())
        self.physics_input = physics_input
        self.log_path = Path(log_path) if log_path is not None else None
        self.pacer = pacer
        self.mode: int | None = None
        self.identity: dict[int, tuple[int, int, int, int]] = {}
        self.scaling = DriveScaling(ratio=self.params.ratio)
        self.feedback = DriveOutputs()
        self._max_feed_forward = self.safety.max_feed_forward or 2.0 * self.params.tau_lim
        self.clamped = 0
        self._link = _Link()
        self._network: Any = None
        self._nodes: list[Any] = []
        self._rpdos: list[list[PdoLayout]] = []
        self._decoder: FeedbackDecoder | None = None
        self._samples = array("d")
        self._frames: list[tuple[can.Message, struct.Struct, can.Message | None, struct.Struct | None]] = []
        self._sync = can.Message(arbitration_id=SYNC_COB_ID, data=b"", is_extended_id=False)
        self._heartbeat = can.Message(arbitration_id=HEARTBEAT_BASE + bus.master_id, data=bytes([5]),
                                      is_extended_id=False)
        self._pending: tuple[int, float] | None = None  # (SYNC number, when sent) of the exchange out
        self._cob_ids: frozenset[int] = frozenset()
        self._log: BusLog | None = None
        self.waits = 0
        """Steps whose feedback was not in yet when collected (every step of a lockstep run; a paced run's are late)."""
        self._misses_at_close: int | None = None
        self._syncs = 0
        self._misses = 0
        self._total_misses = 0
        self._command = (0.0, 0.0)
        self._next_heartbeat = 0.0
        self._last_cycle: float | None = None
        self._failure: DriveError | None = None
        self._started = False
        self._closed = False

    # --- life cycle -----------------------------------------------------------------------------------------

    def __enter__(self) -> DriveClient:
        self.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_started", False) and not getattr(self, "_closed", True):
            logger.warning("DriveClient was not closed: call close() or use it as a context manager")

    def start(self) -> DriveClient:
        """Connect, configure with read-back and enable both axes at zero command (the start-up interlocks)."""
        if self._started:
            return self
        self._started = True
        try:
            if self.pacer is not None:
                self.pacer.prepare()  # before the enable: its slow part would leave the drives without heartbeat
            self._connect()
            self._boot()
            for side, node in enumerate(self._nodes):
                self._configure(side, node)
            self._decoder = FeedbackDecoder([self._tpdo_layouts(node) for node in self._nodes], self.scaling)
            self._frames = [_frames(layouts) for layouts in self._rpdos]
            self._cob_ids = self._decoder.cob_ids
            for cob_id in self._decoder.cob_ids:
                self._network.subscribe(cob_id, self._on_tpdo)
            self._write_sidecar()
            self._check_bus_load()
            self._operational()
            self._enable()
            if self.pacer is not None:
                self.pacer.start(self.h)  # the first exchange one step after the enable
        except DriveError as err:
            self._fail(err)
            self.close()
            raise
        except BaseException:
            self.close()
            raise
        return self

    def _connect(self) -> None:
        bus = self.config.open()
        network = _Network(bus)
        listeners: list[Any] = network.listeners
        if self.config.interface not in WALL_CLOCK_INTERFACES:
            listeners.insert(0, Restamp())  # the TPDOs are matched to the SYNC's send time: one clock
        listeners.append(_Health(self._link))
        if self.log_path is not None:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            echoed = (own_cob_ids(self.config.node_ids, self.config.master_id)
                      if self.config.interface == "udp_multicast" else frozenset())
            self._log = network.log = BusLog(self.log_path, echoed=echoed)
            listeners.append(self._log)  # stopped with the Notifier, or in _release
        network.connect()
        self._network = network
        for node_id in self.config.node_ids:
            node = canopen.RemoteNode(node_id, self.eds)
            network.add_node(node)
            node.emcy.add_callback(self._emcy_handler(node_id))
            network.subscribe(HEARTBEAT_BASE + node_id, self._on_heartbeat)
            self._nodes.append(node)

    def _emcy_handler(self, node_id: int) -> Any:
        def on_emcy(entry: Any) -> None:
            if entry.code & 0xFF00:  # 0x00xx: "error reset / no error"
                self._link.emcy.append((node_id, entry))
        return on_emcy

    def _on_heartbeat(self, can_id: int, data: bytearray, timestamp: float) -> None:
        if data:
            self._link.heartbeat[can_id - HEARTBEAT_BASE] = (time.monotonic(), data[0])

    def _await_heartbeats(self, state: int, send: Any, timeout: float) -> None:
        """Send ``send()`` and wait until every node's heartbeat (or boot-up) shows NMT ``state``."""
        ids = self.config.node_ids
        since = time.monotonic()
        send()
        deadline = since + timeout
        while time.monotonic() < deadline:
            seen = self._link.heartbeat
            if all(i in seen and seen[i][0] >= since and seen[i][1] == state for i in ids):
                return
            time.sleep(0.001)
        raise DriveTimeoutError(f"nodes {list(ids)}: no heartbeat in NMT state {state} within {timeout} s "
                                f"(last heard: {self._link.heartbeat})")

    def _boot(self) -> None:
        self._await_heartbeats(0, lambda: self._send(NMT_COB_ID, bytes([0x82, 0])), 2.0)

    def _operational(self) -> None:
        self._await_heartbeats(5, lambda: self._send(NMT_COB_ID, bytes([0x01, 0])),
                               max(1.0, 10 * self.safety.heartbeat_period))

    # --- configuration with read-back -------------------------------------------------------------------------

    def _sdo(self, node: Any, index: int, subindex: int) -> Any:
        obj = node.sdo[index]
        return obj[subindex] if hasattr(obj, "__getitem__") and not hasattr(obj, "raw") else obj

    def _read(self, node: Any, index: int, subindex: int = 0) -> int:
        try:
            return int(self._sdo(node, index, subindex).raw)
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise DriveConfigError(f"node {node.id}: cannot read 0x{index:04X}:{subindex}: {err}") from err

    def _write(self, node: Any, index: int, subindex: int, value: int) -> None:
        """Write an object and read it back; a refusal or a different read-back is a DriveConfigError."""
        try:
            self._sdo(node, index, subindex).raw = value
        except (canopen.SdoCommunicationError, canopen.SdoAbortedError) as err:
            raise DriveConfigError(f"node {node.id}: writing {value} to 0x{index:04X}:{subindex} failed: {err}"
                                   ) from err
        got = self._read(node, index, subindex)
        if got != value:
            raise DriveConfigError(f"node {node.id}: 0x{index:04X}:{subindex} reads back {got}, "
                                   f"expected {value}")

    def _configure(self, side: int, node: Any) -> None:
        s = safety = self.safety
        device = self._read(node, 0x1000)
        if device & 0xFFFF != 402:
            raise DriveConfigError(f"node {node.id}: device type 0x{device:08X} is not a CiA 402 drive")
        self.identity[node.id] = tuple(self._read(node, 0x1018, k) for k in range(1, 5))  # type: ignore[assignment]
        for k, want, what in ((0, s.vendor_id, "vendor id"), (1, s.product_code, "product code")):
            if want is not None and self.identity[node.id][k] != want:
                raise DriveConfigError(f"node {node.id}: {what} 0x{self.identity[node.id][k]:08X}, "
                                       f"expected 0x{want:08X}")
        supported = self._read(node, 0x6502)
        mode = MODE_CSV if supported & MODE_BITS[MODE_CSV] else MODE_PV if supported & MODE_BITS[MODE_PV] else 0
        if not mode:
            raise DriveConfigError(f"node {node.id}: supports neither CSV nor PV (0x6502 = 0x{supported:08X})")
        if self.mode not in (None, mode):
            raise DriveConfigError(f"node {node.id}: mode {mode}, the other axis runs mode {self.mode}")
        self.mode = mode
        rated = self._read(node, 0x6076)
        counts = self._read(node, 0x608F, 1) // max(1, self._read(node, 0x608F, 2))
        self.scaling = DriveScaling(ratio=self.params.ratio, rated_torque_mNm=rated, counts=counts)
        period_us = self.h * 1e6
        if abs(period_us - round(period_us)) > 1e-6 or period_us < 1:
            raise DriveConfigError(f"step h = {self.h!r} s: must be a whole number of microseconds (0x1006)")
        n, per_rev = self.params.ratio, 60.0 / (2.0 * math.pi)
        objects = [
            (0x1006, 0, round(period_us)),
            (0x1017, 0, round(safety.heartbeat_period * 1000)),
            (0x1016, 1, self.config.master_id << 16 | round(safety.master_heartbeat_timeout * 1000)),
            (0x6007, 0, 3),
            (0x605A, 0, safety.quick_stop_option),
            (0x6072, 0, round(self.params.tau_max * 1e6 / rated)),
            (0x607F, 0, self.scaling.wheel_to_velocity(1.05 * safety.max_speed)),
            (0x6080, 0, math.ceil(1.10 * safety.max_speed * n * per_rev)),
            (0x6085, 0, self.scaling.wheel_to_velocity(safety.quick_stop_decel)),
            (0x6083, 0, self.scaling.wheel_to_velocity(safety.profile_accel)),
            (0x6084, 0, self.scaling.wheel_to_velocity(safety.profile_accel)),
            (0x60FF, 0, 0), (0x60B2, 0, 0),
        ]
        if 0x2102 in node.object_dictionary:
            objects.append((0x2102, 0, safety.command_deadline))
        for index, subindex, value in objects:
            self._write(node, index, subindex, value)
        self._map(node, 0x1400, 0x1600, 0x200 + node.id, _RPDO1)
        if self.physics_input:
            self._map(node, 0x1401, 0x1601, 0x300 + node.id, _RPDO2)
        elif 0x1401 in node.object_dictionary:
            self._write(node, 0x1401, 1, 0x80000000 | (0x300 + node.id))
        self._map(node, 0x1800, 0x1A00, 0x180 + node.id, _TPDO1)
        self._map(node, 0x1801, 0x1A01, 0x280 + node.id, _TPDO2)
        self._rpdos.append([self._layout(node, 0x200 + node.id, _RPDO1)]
                           + ([self._layout(node, 0x300 + node.id, _RPDO2)] if self.physics_input else []))
        self._write(node, 0x6060, 0, mode)
        shown = self._read(node, 0x6061)  # the canopen op_mode setter swallows failures: read 0x6061 back
        if shown != mode:
            raise DriveConfigError(f"node {node.id}: modes of operation display 0x6061 = {shown}, asked {mode}")
        logger.info("node %d (%s): identity %s, mode %d, %s", node.id, SIDES[side], self.identity[node.id],
                    mode, self.scaling)

    def _var(self, node: Any, entry: Entry) -> Any:
        return od_variable(node.object_dictionary, *entry)

    def _layout(self, node: Any, cob_id: int, entries: Sequence[Entry]) -> PdoLayout:
        return PdoLayout(cob_id, tuple(entries), "".join(format_of(self._var(node, e).data_type) for e in entries))

    def _map(self, node: Any, comm: int, mapping: int, cob_id: int, entries: Sequence[Entry]) -> None:
        """Map a synchronous PDO (transmission type 1) through SDO, with read-back (CiA 301 procedure)."""
        self._write(node, comm, 1, 0x80000000 | cob_id)
        self._write(node, comm, 2, 1)
        self._write(node, mapping, 0, 0)
        for k, entry in enumerate(entries, start=1):
            self._write(node, mapping, k, mapping_value(*entry, len(self._var(node, entry))))
        self._write(node, mapping, 0, len(entries))
        self._write(node, comm, 1, cob_id)

    def _tpdo_layouts(self, node: Any) -> list[PdoLayout]:
        return [self._layout(node, 0x180 + node.id, _TPDO1), self._layout(node, 0x280 + node.id, _TPDO2)]

    def _write_sidecar(self) -> None:
        if self.log_path is not None and self._decoder is not None:
            meta = {**self._decoder.to_json(), "node_ids": list(self.config.node_ids), "step": self.h,
                    "mode": self.mode}
            sidecar(self.log_path).write_text(json.dumps(meta, indent=1))

    def _check_bus_load(self) -> None:
        """Log the bus load of the cyclic exchange; warn above 70 % (two axes at 1 kHz need a 1 Mbit/s bus)."""
        if self.config.bitrate is None:
            return
        payloads = [layout.codec.size for side in self._rpdos for layout in side] + [0]
        payloads += [layout.codec.size for side in self._decoder.tpdos for layout in side] if self._decoder else []
        load = bus_load(payloads, self.h, self.config.bitrate)
        log = logger.warning if load > 0.7 else logger.info
        log("cyclic exchange: %d frames per %g s step, %.0f %% of %d bit/s", len(payloads), self.h, 100 * load,
            self.config.bitrate)

    def _enable(self) -> None:
        """SHUTDOWN → SWITCH ON → ENABLE OPERATION through the cyclic exchange, at zero command."""
        for command, wanted in ((Command.SHUTDOWN, State.READY_TO_SWITCH_ON),
                                (Command.SWITCH_ON, State.SWITCHED_ON),
                                (Command.ENABLE_OPERATION, State.OPERATION_ENABLED)):
            words: list[int] = []
            for _ in range(self.safety.enable_cycles):
                feedback = self._cycle(command, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
                if feedback is None:
                    continue
                words = [int(feedback.statusword_L), int(feedback.statusword_R)]
                for side, word in enumerate(words):
                    if word & STATUS_FAULT:
                        raise DriveFaultError(f"node {self.config.node_ids[side]} ({SIDES[side]}): in fault while "
                                              f"enabling, statusword {describe(word)}; clear the cause and reset "
                                              "the fault by hand (no automatic fault reset)")
                if all(state_of(w) is wanted for w in words):
                    break
            else:
                shown = ", ".join(f"node {i}: {describe(w)}" for i, w in zip(self.config.node_ids, words,
                                                                              strict=False)) or "no feedback"
                raise DriveStateError(f"the drive refused {wanted.name}: after {self.safety.enable_cycles} "
                                      f"cycles of controlword 0x{command:04X}, {shown}")
        self._misses = 0
        self._last_cycle = time.perf_counter()
        logger.info("both axes OPERATION ENABLED at zero command (mode %d, step %g s)", self.mode, self.h)

    # --- the cycle ------------------------------------------------------------------------------------------

    def _send(self, cob_id: int, payload: bytes) -> None:
        """Send one frame (not through canopen's ``send_message``, which raises once the Notifier died)."""
        self._transmit(can.Message(arbitration_id=cob_id, data=payload, is_extended_id=False))

    def _transmit(self, message: can.Message) -> None:
        """Send one frame, logged first (stamped with the wall clock, the bus' receive timestamps' clock)."""
        network, log = self._network, self._log
        with network.send_lock:
            if log is not None:
                log.sent(message.arbitration_id, message.data, time.time())
            network.bus.send(message)

    def _send_sync(self) -> None:
        """Send the SYNC; from then on the TPDOs stamped at or after its send time answer it."""
        network, log = self._network, self._log
        with network.send_lock:
            self._link.since = stamp = time.time()
            if log is not None:
                log.sent(SYNC_COB_ID, b"", stamp)
            network.bus.send(self._sync)

    def _on_tpdo(self, can_id: int, data: bytearray, timestamp: float) -> None:
        link = self._link
        with link.lock:  # the loop arms the next cycle under it: a TPDO is this cycle's or ignored, never half
            waiting = link.waiting
            if waiting and can_id in self._cob_ids:
                if timestamp < link.since:
                    link.stale += 1
                    return
                link.rx[can_id] = bytes(data)  # till complete, the newest of each (read_log)
                waiting.discard(can_id)
                if not waiting:
                    link.arrived = time.perf_counter()
                    link.event.set()

    def _send_cycle(self, controlword: int, velocity: tuple[float, float], feed_forward: tuple[float, float],
                    hands: tuple[float, float]) -> None:
        """Arm the feedback, pack and send the RPDOs of both axes and one SYNC; the exchange is then pending.

        An exchange still pending (sent, never collected) is collected first: every SYNC gets its record.
        """
        if self._pending is not None:
            self._collect_cycle(min(self.safety.feedback_timeout, 2 * self.h))
        link = self._link
        now = time.perf_counter()
        if now >= self._next_heartbeat:
            self._transmit(self._heartbeat)
            self._next_heartbeat = now + self.safety.heartbeat_period
        s = self.scaling
        with link.lock:  # a TPDO of an earlier SYNC arriving now is not this one's
            link.event.clear()
            link.rx.clear()
            link.waiting.clear()
            link.waiting.update(self._cob_ids)  # armed before anything is sent
            link.since = math.inf
        started = time.perf_counter()
        for side, (command, codec, hand, hand_codec) in enumerate(self._frames):
            codec.pack_into(command.data, 0, controlword, s.wheel_to_velocity(velocity[side]),
                            s.wheel_to_torque(feed_forward[side]))
            self._transmit(command)
            if hand is not None and hand_codec is not None:
                hand_codec.pack_into(hand.data, 0, hands[side])
                self._transmit(hand)
        self._send_sync()
        self._pending = (self._syncs, started)
        self._syncs += 1

    def _collect_cycle(self, timeout: float | None = None) -> DriveOutputs | None:
        """The feedback of the pending SYNC (``None`` on a miss, or with nothing pending), recorded either way.

        It waits at most ``timeout`` (default: the feedback deadline) for TPDOs not yet in, and counts the wait.
        """
        if self._pending is None:
            return None
        (sync, started), self._pending = self._pending, None
        link = self._link
        answered = link.event.is_set()
        if not answered:
            self.waits += 1
            answered = link.event.wait(self.safety.feedback_timeout if timeout is None else timeout)
        if not answered:
            self._total_misses += 1
            self._samples.extend((sync, *self.feedback, 1, time.perf_counter() - started))
            return None
        if self._decoder is None:
            raise DriveStateError("no exchange before the start-up has configured the feedback PDOs (start() first)")
        self.feedback = self._decoder.decode(link.rx)
        self._samples.extend((sync, *self.feedback, 0, link.arrived - started))
        return self.feedback

    def _cycle(self, controlword: int, velocity: tuple[float, float], feed_forward: tuple[float, float],
               hands: tuple[float, float], timeout: float | None = None) -> DriveOutputs | None:
        """One lockstep exchange: RPDOs of both axes, one SYNC, wait for every TPDO; ``None`` on a miss."""
        if self._decoder is None:
            raise DriveStateError("no exchange before the start-up has configured the feedback PDOs (start() first)")
        self._send_cycle(controlword, velocity, feed_forward, hands)
        return self._collect_cycle(timeout)

    def step(self, inputs: Sequence[float], h: float) -> DriveOutputs:
        """One communication step, lockstep: :meth:`send`, then :meth:`collect` (the ``MotorPlant`` connectors).

        Parameters
        ----------
        inputs
            ``(omega_cmd_L, omega_cmd_R, tau_ff_L, tau_ff_R, M_L, M_R)`` [rad/s, rad/s, N.m, N.m, N.m, N.m].
        h
            Step [s]; must be the step the drives were configured with.

        Raises
        ------
        DriveError
            After a quick stop, for every failure the supervisor detects; ``err.samples`` keeps the record.
        """
        self.send(inputs, h)
        return self.collect()

    def send(self, inputs: Sequence[float], h: float) -> None:
        """The first half of a step: the supervisor's checks, then the commands and the SYNC out (no wait).

        The drive latches the commands at this SYNC and samples its feedback there (one cycle of delay): the
        TPDOs come back while the master does the rest of the step and waits for the next deadline, and
        :meth:`collect` takes them.

        Raises
        ------
        DriveError
            As :meth:`step`.
        """
        if self._failure is not None:
            raise DriveStateError(f"the drive was stopped ({self._failure}); it is not re-enabled automatically"
                                  ": close this client and start a new one")
        if not self._started or self._closed:
            raise DriveStateError("the drive client is not started (use it as a context manager)")
        try:
            if self.pacer is not None:
                self.pacer.wait()
            self._supervise(h)
            velocity, feed_forward = self._commands(inputs)
            self._send_cycle(Command.ENABLE_OPERATION, velocity, feed_forward, self._hands(inputs))
            self._command = velocity
            self._last_cycle = time.perf_counter()
        except DriveError as err:
            self._fail(err)
            raise

    def collect(self) -> DriveOutputs:
        """The second half of a step: the feedback of the SYNC :meth:`send` sent (else the last feedback).

        It waits for TPDOs not yet in at most the feedback deadline. A miss holds the last feedback;
        ``max_misses`` in a row stop the drive.

        Raises
        ------
        DriveError
            As :meth:`step`.
        """
        if self._pending is None or self._failure is not None:
            return self.feedback
        try:
            feedback = self._collect_cycle()
            if feedback is None:
                self._misses += 1
                if self._misses >= self.safety.max_misses:
                    raise DriveTimeoutError(f"no feedback PDOs from the drive in {self._misses} cycles in a row "
                                            f"(deadline {self.safety.feedback_timeout * 1e3:g} ms each; "
                                            f"{self._link.stale} late TPDO(s) of earlier SYNCs set aside)")
                return self.feedback
            self._misses = 0
            self._check_status(feedback)
            return feedback
        except DriveError as err:
            self._fail(err)
            raise

    def _hands(self, inputs: Sequence[float]) -> tuple[float, float]:
        """The hand moments for the simulated drive: a hand impedance's affine form (P4) at the last feedback.

        Its inertia term is left out: read explicitly, one step late, a hand heavier than the wheel diverges (the
        loop the MotorPlant closes inside itself); the stiffness and damping are slow enough to be read late.
        """
        if len(inputs) < 12:
            return float(inputs[4]), float(inputs[5])
        fb, u = self.feedback, [float(v) for v in inputs]
        return (hand_moment(u[4], u[6], u[8], 0.0, fb.theta_L, fb.omega_L, 0.0),
                hand_moment(u[5], u[7], u[9], 0.0, fb.theta_R, fb.omega_R, 0.0))

    def _supervise(self, h: float) -> None:
        """The checks before each cycle: step, bus health, EMCY, heartbeats, the master's own stall."""
        if abs(h - self.h) > 1e-12:
            raise DriveCommandError(f"step h = {h!r} s: the drives were configured for {self.h!r} s (0x1006)")
        if self._last_cycle is not None:
            stalled = time.perf_counter() - self._last_cycle
            if stalled > self.safety.master_heartbeat_timeout:
                raise DriveTimeoutError(f"the master stalled {stalled * 1e3:.0f} ms between steps; the drives' "
                                        f"heartbeat consumer ({self.safety.master_heartbeat_timeout * 1e3:g} ms) "
                                        "has stopped them")
        link, network = self._link, self._network
        if network.notifier is None or network.notifier.exception is not None:
            error = network.notifier.exception if network.notifier is not None else None
            raise DriveBusError(f"the CAN receive thread (Notifier) died: {error!r}")
        if link.error_frames > self.safety.max_error_frames:
            raise DriveBusError(f"{link.error_frames} error frames on the bus (limit {self.safety.max_error_frames})")
        if link.emcy:
            node_id, entry = link.emcy[0]
            raise DriveFaultError(f"EMCY from node {node_id}: code 0x{entry.code:04X} ({entry.get_desc()}), "
                                  f"error register 0x{entry.register:02X}")
        now = time.monotonic()
        for node_id in self.config.node_ids:
            seen = link.heartbeat.get(node_id)
            age = math.inf if seen is None else now - seen[0]
            if age > self.safety.drive_heartbeat_timeout:
                raise DriveTimeoutError(f"heartbeat of node {node_id} lost: last one {age * 1e3:.0f} ms ago "
                                        f"(limit {self.safety.drive_heartbeat_timeout * 1e3:g} ms)")

    def _commands(self, inputs: Sequence[float]) -> tuple[tuple[float, float], tuple[float, float]]:
        """Velocity and feed-forward commands, NaN refused, limits enforced (stop or clamp)."""
        names = (("omega_cmd_L", "rad/s", self.safety.max_speed), ("omega_cmd_R", "rad/s", self.safety.max_speed),
                 ("tau_ff_L", "N.m", self._max_feed_forward), ("tau_ff_R", "N.m", self._max_feed_forward))
        values = []
        for (name, unit, limit), value in zip(names, inputs[:4], strict=True):
            value = float(value)
            if not math.isfinite(value):
                raise DriveCommandError(f"command {name} = {value!r} {unit}: must be finite")
            if abs(value) > limit:
                if self.safety.on_limit == "stop":
                    raise DriveCommandError(f"command {name} = {value:g} {unit} is over its limit ±{limit:g} {unit}")
                self.clamped += 1
                value = math.copysign(limit, value)
            values.append(value)
        for name, value in zip(("M_L", "M_R"), inputs[4:6], strict=True):
            if not math.isfinite(float(value)):
                raise DriveCommandError(f"input {name} = {value!r} N.m: must be finite")
        return (values[0], values[1]), (values[2], values[3])

    def _check_status(self, feedback: DriveOutputs) -> None:
        for side, word in enumerate((int(feedback.statusword_L), int(feedback.statusword_R))):
            state = state_of(word)
            if state is State.OPERATION_ENABLED:
                continue
            where = f"node {self.config.node_ids[side]} ({SIDES[side]})"
            if word & STATUS_FAULT:
                raise DriveFaultError(f"{where}: fault, statusword {describe(word)}")
            raise DriveStateError(f"{where}: expected OPERATION_ENABLED, statusword {describe(word)}")

    # --- stopping ---------------------------------------------------------------------------------------------

    def _fail(self, err: DriveError) -> None:
        """Quick stop at once (frames only: works with a dead receive thread), keep the samples, remember why."""
        if self._failure is None:
            self._failure = err
            logger.error("drive stopped: %s", err)
            self._quick_stop_frames()
        err.samples = self.samples()

    def _quick_stop_frames(self) -> None:
        if self._decoder is None:  # failed before the PDOs were mapped: nothing was enabled
            return
        try:
            timeout = min(self.safety.feedback_timeout, 2 * self.h)
            for _ in range(2):
                self._cycle(Command.QUICK_STOP, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), timeout=timeout)
        except (can.CanError, OSError) as err:
            logger.error("could not send the quick stop: %r", err)

    def close(self) -> None:
        """Make the drives safe and release everything (idempotent).

        Ramp to zero (when no failure), quick stop until standstill, disable voltage, NMT PRE-OPERATIONAL; then
        stop the receive thread, close the BLF log and shut the bus down.
        """
        if self._closed:
            return
        self._closed = True
        self._misses_at_close = self._total_misses
        if self._network is None:
            return
        try:
            if self._decoder is not None:
                self._safe_stop()
        finally:
            self._release()

    def _safe_stop(self) -> None:
        h, safety = self.h, self.safety
        try:
            if self._failure is None:
                self._ramp_to_zero()
            stop_cycles = math.ceil((safety.max_speed / safety.quick_stop_decel + 0.2) / h)
            healthy = self._network.notifier is not None and self._network.notifier.exception is None
            for _ in range(stop_cycles):
                feedback = self._cycle(Command.QUICK_STOP, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
                                       timeout=2 * h if healthy else 0.0)
                if feedback is not None and max(abs(feedback.omega_L), abs(feedback.omega_R)) < 0.05:
                    break
                if not healthy:
                    time.sleep(h)
            for _ in range(3):
                self._cycle(Command.DISABLE_VOLTAGE, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), timeout=2 * h)
            self._send(NMT_COB_ID, bytes([0x80, 0]))
        except (can.CanError, OSError) as err:
            logger.error("shutdown of the drive incomplete: %r", err)

    def _ramp_to_zero(self) -> None:
        step = self.safety.shutdown_decel * self.h
        velocity = self._command
        while velocity != (0.0, 0.0):
            velocity = tuple(math.copysign(max(abs(v) - step, 0.0), v) for v in velocity)  # type: ignore[assignment]
            feedback = self._cycle(Command.ENABLE_OPERATION, velocity, (0.0, 0.0), (0.0, 0.0), timeout=2 * self.h)
            if feedback is None or any(state_of(int(w)) is not State.OPERATION_ENABLED
                                       for w in (feedback.statusword_L, feedback.statusword_R)):
                return

    def _release(self) -> None:
        network = self._network
        try:
            if network.notifier is not None:
                network.notifier.stop(1.0)  # stops its listeners too: the BLF log is closed here
        finally:
            if self._log is not None:
                self._log.stop()  # idempotent: a log whose Notifier never started
            if network.bus is not None:
                network.bus.shutdown()

    # --- records --------------------------------------------------------------------------------------------

    def samples(self) -> NDArray[np.void]:
        """Every cycle so far (start-up and stop included): SYNC number, feedback, missed flag, round trip [s]."""
        flat = np.frombuffer(self._samples, dtype=np.float64).reshape(-1, len(_SAMPLE_DTYPE.names or ()))
        return np.array([tuple(row) for row in flat.tolist()], dtype=_SAMPLE_DTYPE)

    @property
    def stale(self) -> int:
        """TPDOs set aside so far: stamped before the SYNC they came after (late answers to an earlier SYNC)."""
        return self._link.stale

    @property
    def misses(self) -> int:
        """Feedback deadlines missed in total."""
        return self._total_misses

    @property
    def run_misses(self) -> int:
        """Feedback deadlines missed before :meth:`close` (its stop sequence waits only 2 h per cycle)."""
        return self._total_misses if self._misses_at_close is None else self._misses_at_close


def _frames(layouts: Sequence[PdoLayout]) -> tuple[can.Message, struct.Struct, can.Message | None,
                                                  struct.Struct | None]:
    """One axis' pre-built command frame and its codec, and the hand-moment frame's (``None`` if unmapped)."""
    built = [(can.Message(arbitration_id=layout.cob_id, data=bytearray(layout.codec.size), is_extended_id=False),
              layout.codec) for layout in layouts[:2]]
    command, hand = built[0], (built[1] if len(built) > 1 else (None, None))
    return command[0], command[1], hand[0], hand[1]


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """Turn SIGTERM into ``KeyboardInterrupt`` (as SIGINT already is) so ``with`` blocks make the drives safe.

    Use it around a real-drive run in the main thread (the CLI path)::

        with stop_on_signals(), DriveClient(config) as drive:
            ...
    """
    def on_signal(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, on_signal)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
