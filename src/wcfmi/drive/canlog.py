"""The BLF log of a drive run, written off the cycle's thread: our frames as sent, the drive's as received.

The cycle's thread and the CAN receive thread each put a frame into a pre-allocated ring (one
``struct.pack_into``, no object kept per frame) and a writer thread turns the ring into the BLF file every
:data:`PERIOD`. The bus no longer has to give our own frames back for the log (``receive_own_messages``
doubled the frames the receive thread handled, and writing the file on that thread held the GIL in the cycle's
way: 0.53 % of the steps late at 1 kHz, 0.03-0.06 % without the log; docs/performance.md, bench_realtime).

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
from collections.abc import Iterable
from pathlib import Path

import can

from wcfmi.drive.cia402 import HEARTBEAT_BASE, NMT_COB_ID, SYNC_COB_ID

__all__ = ["PERIOD", "WALL_CLOCK_INTERFACES", "BusLog", "Restamp", "own_cob_ids"]

logger = logging.getLogger(__name__)

PERIOD = 0.02
"""How often the writer thread empties the ring into the file [s]."""
CAPACITY = 1 << 15
"""Frames the ring holds: 4 s of a 1 kHz exchange of two axes (about 8 frames a cycle)."""
WALL_CLOCK_INTERFACES = frozenset({"virtual", "loopback", "socketcan", "udp_multicast"})
"""python-can interfaces whose receive timestamps are on the wall clock (``time.time()``), as our sends are."""

_RECORD = struct.Struct("<QdIBBB64s")  # index + 1 (0: never written), timestamp [s], id, flags, dlc, length, data
_EXTENDED, _REMOTE, _ERROR, _FD, _RX, _BRS, _ESI = 1, 2, 4, 8, 16, 32, 64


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
        self._writer = can.BLFWriter(str(self.path))
        self._capacity = capacity
        self._ring = bytearray(capacity * _RECORD.size)
        self._index = itertools.count()  # next() is one C call: two threads never get the same slot
        self._read = 0
        self._period = period
        self._stopping = threading.Event()
        self._stopped = False
        self._thread = threading.Thread(target=self._run, name="wcfmi-can-log", daemon=True)
        self._thread.start()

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
        while not self._stopping.wait(self._period):
            self._drain()

    def _drain(self) -> None:
        """Write every frame in the ring, in order, up to the first one not written yet."""
        ring, size, capacity, writer = self._ring, _RECORD.size, self._capacity, self._writer
        while self.error is None:
            read = self._read
            stored, stamp, arbitration_id, flags, dlc, length, data = _RECORD.unpack_from(
                ring, (read % capacity) * size)
            if stored <= read:  # its slot not filled yet (a thread between taking it and filling it)
                return
            if stored > read + 1:  # lapped: the frames from `read` up to this one's previous lap are gone
                first = stored - capacity
                self.dropped += first - read
                self._read = first
                continue
            self._read = read + 1
            frame = can.Message(timestamp=stamp, arbitration_id=arbitration_id, is_extended_id=bool(flags & _EXTENDED),
                                is_remote_frame=bool(flags & _REMOTE), is_error_frame=bool(flags & _ERROR),
                                is_fd=bool(flags & _FD), is_rx=bool(flags & _RX), bitrate_switch=bool(flags & _BRS),
                                error_state_indicator=bool(flags & _ESI), dlc=dlc, data=data[:length], check=False)
            try:
                writer.on_message_received(frame)  # channel None: BLF channel 1
            except OSError as err:
                self.error = err
                logger.error("CAN log %s: writing failed, the rest of the run is not logged: %s", self.path, err)

    def stop(self) -> None:
        """Write what is left and close the file (idempotent); report frames lost."""
        if self._stopped:
            return
        self._stopped = True
        self._stopping.set()
        self._thread.join()
        self._drain()
        try:
            self._writer.stop()
        except OSError as err:
            logger.error("CAN log %s: closing failed: %s", self.path, err)
        if self.dropped:
            logger.warning("CAN log %s: %d frame(s) lost (the writer fell %d frames behind)", self.path,
                           self.dropped, self._capacity)
