"""The BLF log of a drive run, written off the cycle's thread: our frames as sent, the drive's as received.

The cycle's thread and the CAN receive thread each put a frame into a pre-allocated ring (one
``struct.pack_into``, no object kept per frame), and a writer thread turns the ring into the BLF file every
:data:`PERIOD`, a batch at a time in numpy: no ``can.Message`` per frame (python-can's writer took 10-30 µs a
frame under the GIL on a loaded machine, a quarter of a CPU at 8 000 frames a second), and the zlib compression
releases the GIL. In a paced run the writer takes its turn while the cycle sleeps (:class:`wcfmi.pacing.IdleTurn`).
The bus no longer has to give our own frames back for the log: ``receive_own_messages``
doubled the frames the receive thread handled, and writing the file on that thread held the GIL in the cycle's
way (0.53 % of the steps late at 1 kHz, 0.03-0.06 % without the log; docs/performance.md, bench_realtime).

Order and timestamps: a frame we send is put in the ring just before it goes out, stamped with the wall clock
(``time.time()``), under the network's send lock; a received frame when the receive thread takes it, stamped by
the bus (the wall clock too: :data:`WALL_CLOCK_INTERFACES`, otherwise restamped on receipt by :class:`Restamp`).
The log's order is the ring's; every frame is on BLF channel 1, ours flagged Tx.

Examples
--------
>>> log = BusLog("out/run.blf")  # doctest: +SKIP
>>> log.sent(0x80, b"", time.time())  # doctest: +SKIP
>>> log.stop()  # doctest: +SKIP
"""

from __future__ import annotations

import itertools
import logging
import struct
import threading
import time
import zlib
from collections.abc import Iterable
from pathlib import Path

import can
import numpy as np
from can.io import blf
from can.util import len2dlc
from numpy.typing import NDArray

from wcfmi.drive.cia402 import HEARTBEAT_BASE, NMT_COB_ID, SYNC_COB_ID
from wcfmi.pacing import idle_turn

__all__ = ["PERIOD", "WALL_CLOCK_INTERFACES", "BusLog", "Restamp", "own_cob_ids"]

logger = logging.getLogger(__name__)

PERIOD = 0.02
"""How often the writer thread empties the ring into the file [s]."""
CAPACITY = 1 << 15
"""Frames the ring holds: 4 s of a 1 kHz exchange of two axes (about 8 frames a cycle)."""
WALL_CLOCK_INTERFACES = frozenset({"virtual", "loopback", "socketcan", "udp_multicast"})
"""python-can interfaces whose receive timestamps are on the wall clock (``time.time()``), as our sends are."""

_RECORD = struct.Struct("<QdIBBB64s")  # index + 1 (0: never written), timestamp [s], id, flags, dlc, length, data
_RING = np.dtype([("index", "<u8"), ("stamp", "<f8"), ("id", "<u4"), ("flags", "u1"), ("dlc", "u1"),
                  ("length", "u1"), ("data", "u1", (64,))])
_EXTENDED, _REMOTE, _ERROR, _FD, _RX, _BRS, _ESI = 1, 2, 4, 8, 16, 32, 64
_OBJECT = np.dtype([("signature", "S4"), ("header_size", "<u2"), ("header_version", "<u2"), ("size", "<u4"),
                    ("type", "<u4"), ("time_flags", "<u4"), ("client", "<u2"), ("version", "<u2"), ("time", "<u8"),
                    ("channel", "<u2"), ("flags", "u1"), ("dlc", "u1"), ("id", "<u4"), ("data", "u1", (8,))])
"""A BLF CAN_MESSAGE object: base and v1 headers (time in ns), then the frame (python-can's BLFWriter layout)."""
_HEADER_SIZE = blf.OBJ_HEADER_BASE_STRUCT.size + blf.OBJ_HEADER_V1_STRUCT.size
_CONTAINER = 128 * 1024  # uncompressed bytes per LOG_CONTAINER, as python-can writes them
_CHANNEL = 1


def own_cob_ids(node_ids: Iterable[int], master_id: int) -> frozenset[int]:
    """The COB-IDs the master sends: NMT, SYNC, its heartbeat, SDO requests and RPDOs 1-2 of each node."""
    ids = {NMT_COB_ID, SYNC_COB_ID, HEARTBEAT_BASE + master_id}
    for node in node_ids:
        ids.update((0x600 + node, 0x200 + node, 0x300 + node))
    return frozenset(ids)


class Restamp(can.Listener):
    """Stamps every received frame with the wall clock on receipt.

    The first listener, for an interface whose own timestamps are on another clock (a device's counter).
    """

    def on_message_received(self, msg: can.Message) -> None:
        """Set ``msg.timestamp`` to now."""
        msg.timestamp = time.time()


class _BlfFile:
    """A BLF file written a batch of frames at a time, as python-can's ``BLFWriter`` writes it frame by frame."""

    def __init__(self, path: Path) -> None:
        self._file = path.open("wb")
        self._file.write(bytes(blf.FILE_HEADER_SIZE))  # the header, written at the end
        self._buffer = bytearray()
        self.objects = 0
        self._uncompressed = blf.FILE_HEADER_SIZE
        self.start: float | None = None
        self.stop_time: float | None = None

    def add(self, records: NDArray[np.void]) -> None:
        """Append frames (ring records, in order): classic ones a batch at a time, error and FD frames one by one."""
        if not len(records):
            return
        if self.start is None:
            self.start = int(float(records["stamp"][0]) * 1000) / 1000  # BLF keeps the start to the millisecond
        self.stop_time = float(records["stamp"][-1])
        rare = np.flatnonzero(records["flags"] & (_ERROR | _FD))
        done = 0
        for at in (*rare.tolist(), len(records)):
            self._classic(records[done:at])
            if at < len(records):
                self._rare(records[at])
            done = at + 1
        self.objects += len(records)
        while len(self._buffer) >= _CONTAINER:
            self._container(_CONTAINER)

    def _times(self, stamps: NDArray[np.float64]) -> NDArray[np.int64]:
        start = self.start if self.start is not None else 0.0
        return np.maximum(((stamps - start) * 1e9).astype(np.int64), 0)

    def _classic(self, records: NDArray[np.void]) -> None:
        if not len(records):
            return
        flags = records["flags"]
        objects = np.zeros(len(records), dtype=_OBJECT)
        objects["signature"], objects["header_size"], objects["header_version"] = b"LOBJ", _HEADER_SIZE, 1
        objects["size"], objects["type"], objects["time_flags"] = _OBJECT.itemsize, blf.CAN_MESSAGE, blf.TIME_ONE_NANS
        objects["time"] = self._times(records["stamp"])
        objects["channel"], objects["dlc"] = _CHANNEL, records["dlc"]
        objects["flags"] = np.where(flags & _RX, 0, blf.DIR) | np.where(flags & _REMOTE, blf.REMOTE_FLAG, 0)
        objects["id"] = records["id"] | np.where(flags & _EXTENDED, np.uint32(blf.CAN_MSG_EXT), np.uint32(0))
        objects["data"] = records["data"][:, :8]
        self._buffer += objects.tobytes()

    def _rare(self, record: np.void) -> None:
        flags, length = int(record["flags"]), int(record["length"])
        arbitration_id = int(record["id"]) | (blf.CAN_MSG_EXT if flags & _EXTENDED else 0)
        data = bytes(record["data"][:length])
        if flags & _ERROR:
            kind = blf.CAN_ERROR_EXT
            body = blf.CAN_ERROR_EXT_STRUCT.pack(_CHANNEL, 0, 0, 0, 0, len2dlc(int(record["dlc"])), 0, arbitration_id,
                                                 0, data)
        else:
            kind = blf.CAN_FD_MESSAGE
            fd = blf.EDL | (blf.BRS if flags & _BRS else 0) | (blf.ESI if flags & _ESI else 0)
            direction = 0 if flags & _RX else blf.DIR
            body = blf.CAN_FD_MSG_STRUCT.pack(_CHANNEL, direction | (blf.REMOTE_FLAG if flags & _REMOTE else 0),
                                              len2dlc(int(record["dlc"])), arbitration_id, 0, 0, fd, length, data)
        size = _HEADER_SIZE + len(body)
        self._buffer += blf.OBJ_HEADER_BASE_STRUCT.pack(b"LOBJ", _HEADER_SIZE, 1, size, kind)
        self._buffer += blf.OBJ_HEADER_V1_STRUCT.pack(blf.TIME_ONE_NANS, 0, 0,
                                                      int(self._times(np.array([record["stamp"]]))[0]))
        self._buffer += body + bytes(len(body) % 4)

    def _container(self, size: int) -> None:
        """Compress the first ``size`` bytes of the buffer into a LOG_CONTAINER object (zlib releases the GIL)."""
        chunk = bytes(self._buffer[:size])
        del self._buffer[:size]
        data = zlib.compress(chunk, -1)
        total = blf.OBJ_HEADER_BASE_STRUCT.size + blf.LOG_CONTAINER_STRUCT.size + len(data)
        self._file.write(blf.OBJ_HEADER_BASE_STRUCT.pack(b"LOBJ", blf.OBJ_HEADER_BASE_STRUCT.size, 1, total,
                                                         blf.LOG_CONTAINER))
        self._file.write(blf.LOG_CONTAINER_STRUCT.pack(blf.ZLIB_DEFLATE, len(chunk)))
        self._file.write(data + bytes(total % 4))
        self._uncompressed += blf.OBJ_HEADER_BASE_STRUCT.size + blf.LOG_CONTAINER_STRUCT.size + len(chunk)

    def close(self) -> None:
        """The last container, then the header (sizes, object count, start and stop times), then close."""
        try:
            if self._buffer:
                self._container(len(self._buffer))
            size = self._file.tell()
            self._file.seek(0)
            header = [b"LOGG", blf.FILE_HEADER_SIZE, 5, 0, 0, 0, 2, 6, 8, 1, size, self._uncompressed, self.objects, 0,
                      *blf.timestamp_to_systemtime(self.start), *blf.timestamp_to_systemtime(self.stop_time)]
            self._file.write(blf.FILE_HEADER_STRUCT.pack(*header))
        finally:
            self._file.close()


class BusLog(can.Listener):
    """The BLF log of one bus: a listener for the frames received, :meth:`sent` for ours.

    Parameters
    ----------
    path
        The BLF file (replaced).
    echoed
        COB-IDs the bus gives back to us although we log them as sent (``udp_multicast`` loops every frame
        back): their received copies are left out, so each frame is in the log once.
    capacity
        Frames the ring holds; a writer that falls that far behind loses the oldest (counted in
        :attr:`dropped`, reported when the log stops).
    period
        How often the writer thread empties the ring [s].
    """

    def __init__(self, path: str | Path, *, echoed: frozenset[int] = frozenset(), capacity: int = CAPACITY,
                 period: float = PERIOD) -> None:
        self.path = Path(path)
        self.echoed = echoed
        self.dropped = 0
        self.error: OSError | None = None
        self._file = _BlfFile(self.path)
        self._capacity = capacity
        self._ring = bytearray(capacity * _RECORD.size)
        self._records = np.frombuffer(self._ring, dtype=_RING)
        self._index = itertools.count()  # next() is one C call: two threads never get the same slot
        self._read = 0
        self._period = period
        self._stopping = threading.Event()
        self._stopped = False
        self._thread = threading.Thread(target=self._run, name="wcfmi-can-log", daemon=True)
        self._turn = idle_turn(self._thread)
        self._thread.start()
        self._turn.native_id = self._thread.native_id

    def sent(self, arbitration_id: int, data: bytes | bytearray, timestamp: float, *, remote: bool = False) -> None:
        """Log a classic frame we are sending now (call it before the frame goes out)."""
        index = next(self._index)
        _RECORD.pack_into(self._ring, (index % self._capacity) * _RECORD.size, index + 1, timestamp, arbitration_id,
                          _REMOTE * remote | _EXTENDED * (arbitration_id > 0x7FF), len(data), len(data), data)

    def on_message_received(self, msg: can.Message) -> None:
        """Log a frame the receive thread took from the bus."""
        if msg.arbitration_id in self.echoed and not msg.is_error_frame:
            return
        flags = (_EXTENDED * msg.is_extended_id | _REMOTE * msg.is_remote_frame | _ERROR * msg.is_error_frame
                 | _FD * msg.is_fd | _RX | _BRS * msg.bitrate_switch | _ESI * msg.error_state_indicator)
        index = next(self._index)
        _RECORD.pack_into(self._ring, (index % self._capacity) * _RECORD.size, index + 1, msg.timestamp,
                          msg.arbitration_id, flags, msg.dlc, len(msg.data), msg.data)

    def _run(self) -> None:
        turn = self._turn
        try:
            while not self._stopping.wait(self._period):
                turn.wait()  # in a paced run, while the cycle sleeps: the GIL is free (wcfmi.pacing)
                self._drain()
        finally:
            turn.close()

    def _drain(self) -> None:
        """Write every frame in the ring, in order, up to the first one not written yet."""
        capacity = self._capacity
        while self.error is None:
            read = self._read
            taken = int(self._index.__reduce__()[1][0])  # the slots taken so far (count's state, not consumed)
            window = min(taken - read, capacity)
            if window <= 0:
                return
            order = (np.arange(window) + read) % capacity
            stored = self._records["index"][order]  # each slot's own index + 1, where the frames go in order
            wanted = np.arange(read + 1, read + 1 + window, dtype=np.uint64)
            off = np.flatnonzero(stored != wanted)
            ready = int(off[0]) if len(off) else window  # then a slot not filled yet, or filled on a later lap
            if ready:
                records = self._records[order[:ready]]
                self._read = read + ready
                try:
                    self._file.add(records)
                except OSError as err:
                    self.error = err
                    logger.error("CAN log %s: writing failed, the rest of the run is not logged: %s", self.path, err)
            if ready == window or stored[ready] <= wanted[ready]:
                if ready < window or window < capacity:
                    return
                continue  # a full ring's worth written: more may be ready
            first = int(stored[ready]) - capacity  # lapped: the frames before that slot's previous lap are gone
            self.dropped += first - self._read
            self._read = first

    def stop(self) -> None:
        """Write what is left and close the file (idempotent); report frames lost."""
        if self._stopped:
            return
        self._stopped = True
        self._stopping.set()
        self._thread.join()
        self._drain()
        try:
            self._file.close()
        except OSError as err:
            logger.error("CAN log %s: closing failed: %s", self.path, err)
        if self.dropped:
            logger.warning("CAN log %s: %d frame(s) lost (the writer fell %d frames behind)", self.path,
                           self.dropped, self._capacity)
