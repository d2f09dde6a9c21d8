"""``loopback``: a CAN bus between processes of this machine, over UDP on 127.0.0.1 only.

A python-can interface (registered as ``loopback`` through python-can's ``can.interface`` entry point in
pyproject.toml): ``can.Bus(interface="loopback", channel=43113)``. The channel is a UDP port: the bus is the
``slots`` ports from it (default 8, so up to 8 nodes), each node binding the first one free on 127.0.0.1.
It behaves as a CAN bus does: every frame one node sends reaches every other node, in the order sent, and not
the sender (unless ``receive_own_messages``). No node owns the bus, so any may start, stop or crash first. One
difference: frames of two senders sent at the same instant may reach two receivers in different orders, where
CAN's arbitration gives every node one order (a CANopen exchange, one SYNC and its PDOs at a time, never sees it).

Membership: a node opening the bus greets every other slot and waits ``join_timeout`` for the answers; every
node learns a peer from its greeting or answer as it receives (python-can's Notifier receives all the time),
and forgets it at its goodbye. A frame is then one datagram to each peer (a crashed peer costs a dropped
datagram, no error). Datagrams without this bus' mark and first port are ignored, so a foreign program on a
slot's port is neither fed frames (it never answers) nor heard, and buses on overlapping ports stay apart.

Why this design (``bench/bench_loopback.py``, its output in docs/performance.md: a CAN echo between two nodes,
2 000 frames, median of 3 runs, load average 8.4-9.0 on 2 cores, where every p99 is 3-8 ms of scheduling):
round-trip median ``virtual`` (one process) 0.065 ms, ``udp_multicast`` across processes 0.147 ms, ``loopback``
across processes 0.075 ms; bare sockets across processes, UDP 0.042 ms and TCP_NODELAY 0.042 ms. TCP is no
faster than UDP, and a TCP hub would add a hop and a process to its figure; unicast to the peers needs neither
a hub nor a multicast group, and the traffic never leaves 127.0.0.1.

Examples
--------
>>> a = can.Bus(interface="loopback", channel=47311, ignore_config=True)  # doctest: +SKIP
>>> b = can.Bus(interface="loopback", channel=47311, ignore_config=True)  # doctest: +SKIP
>>> a.send(can.Message(arbitration_id=0x80, data=b"", is_extended_id=False))  # doctest: +SKIP
>>> b.recv(1.0).arbitration_id  # doctest: +SKIP
128
"""

from __future__ import annotations

import contextlib
import errno
import select
import socket
import struct
import sys
import time
from collections import deque
from typing import Any

import can

from wcfmi.errors import DriveConfigError

HOST = "127.0.0.1"
"""The only address the bus uses."""
SLOTS = 8
"""Ports of one bus, from its channel: the most nodes it takes."""
MARK = b"wC"
"""The first two bytes of every datagram of a loopback bus; the bus' first port follows (2 bytes)."""
_FRAME, _HELLO, _HERE, _BYE = b"F", b"H", b"A", b"B"
_HEADER = struct.Struct("<IBB")  # arbitration id, flags, dlc
_EXTENDED, _REMOTE, _ERROR, _FD, _BRS, _ESI = 1, 2, 4, 8, 16, 32
_BODY = len(MARK) + 3  # mark, first port, kind: where a frame's body starts
_RCVBUF = 1 << 20
_SO_TIMESTAMPNS = 35  # Linux: each datagram's arrival time (CLOCK_REALTIME) in a control message
_TIMESPEC = struct.Struct("@qq")


def pack(msg: can.Message) -> bytes:
    """A frame as the body of a datagram (after the bus' prefix and kind)."""
    flags = (_EXTENDED * msg.is_extended_id | _REMOTE * msg.is_remote_frame | _ERROR * msg.is_error_frame
             | _FD * msg.is_fd | _BRS * msg.bitrate_switch | _ESI * msg.error_state_indicator)
    return _HEADER.pack(msg.arbitration_id, flags, msg.dlc) + bytes(msg.data)


def unpack(body: bytes, timestamp: float, offset: int = 0) -> can.Message:
    """The frame :func:`pack` made, from ``offset`` in ``body``."""
    arbitration_id, flags, dlc = _HEADER.unpack_from(body, offset)
    return can.Message(timestamp=timestamp, arbitration_id=arbitration_id, data=body[offset + _HEADER.size:],
                       dlc=dlc, is_extended_id=bool(flags & _EXTENDED), is_remote_frame=bool(flags & _REMOTE),
                       is_error_frame=bool(flags & _ERROR), is_fd=bool(flags & _FD),
                       bitrate_switch=bool(flags & _BRS), error_state_indicator=bool(flags & _ESI), check=False)


class LoopbackBus(can.BusABC):
    """One node on a ``loopback`` bus (see the module).

    Parameters
    ----------
    channel
        The bus' first UDP port (an integer, or its text), 1024–65535.
    receive_own_messages
        Whether this node receives its own frames as well (as the others see them, in order).
    slots
        Ports of the bus from ``channel`` (every node of one bus must give the same).
    join_timeout
        How long opening waits for the nodes already there to answer [s].
    """

    def __init__(self, channel: Any, can_filters: Any = None, *, receive_own_messages: bool = False,
                 slots: int = SLOTS, join_timeout: float = 0.05, **kwargs: Any) -> None:
        try:
            port = int(channel)
        except (TypeError, ValueError):
            raise DriveConfigError(f"loopback channel {channel!r}: not a UDP port number; give the bus' first "
                                   "port (e.g. 43113)") from None
        if not 1024 <= port <= 65536 - slots:
            raise DriveConfigError(f"loopback channel {port}: the bus takes ports {port}..{port + slots - 1}; "
                                   f"give a port from 1024 to {65536 - slots}")
        self._ports = range(port, port + slots)
        self._prefix = MARK + port.to_bytes(2, "little")  # two buses whose port ranges overlap stay apart
        self._socket = self._bind()
        self._own = self._socket.getsockname()[1]
        self._peers: tuple[tuple[str, int], ...] = ()
        self._echo = ((HOST, self._own),) if receive_own_messages else ()
        self._pending: deque[tuple[bytes, float]] = deque()  # frames that came while joining, and when
        self.channel_info = f"loopback {HOST}:{port} (node on port {self._own})"
        super().__init__(channel=port, can_filters=can_filters, **kwargs)
        self._join(join_timeout)

    def _bind(self) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _RCVBUF)
        self._stamped = False
        if sys.platform.startswith("linux"):
            try:
                sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
                self._stamped = True
            except OSError:  # no kernel timestamps: stamped when read
                pass
        for port in self._ports:
            try:
                sock.bind((HOST, port))
                return sock
            except OSError as err:
                if err.errno != errno.EADDRINUSE:
                    sock.close()
                    raise
        sock.close()
        raise can.CanInitializationError(f"loopback bus {self._ports.start}: its {len(self._ports)} ports "
                                         f"{self._ports.start}..{self._ports.stop - 1} are all taken")

    def _join(self, timeout: float) -> None:
        """Greet every other slot, then take the answers that come within ``timeout`` (frames kept for recv)."""
        for port in self._ports:
            if port != self._own:
                self._socket.sendto(self._prefix + _HELLO, (HOST, port))
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0 and select.select([self._socket], [], [], left)[0]:
            datagram, address = self._socket.recvfrom(128)
            if self._control(datagram, address):
                self._pending.append((datagram, time.time()))

    def _control(self, datagram: bytes, address: Any) -> bool:
        """Handle a greeting, answer or goodbye; whether ``datagram`` is a frame of this bus instead."""
        if not datagram.startswith(self._prefix) or len(datagram) < _BODY:
            return False
        kind = datagram[_BODY - 1:_BODY]
        if kind == _FRAME:
            return len(datagram) >= _BODY + _HEADER.size
        if address[0] == HOST and address[1] in self._ports and address[1] != self._own:
            if kind == _HELLO:
                self._socket.sendto(self._prefix + _HERE, address)
            if kind in (_HELLO, _HERE) and address not in self._peers:
                self._peers = (*self._peers, address)
            elif kind == _BYE:
                self._peers = tuple(peer for peer in self._peers if peer != address)
        return False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send ``msg`` to every other node (and to this one with ``receive_own_messages``)."""
        datagram = self._prefix + _FRAME + pack(msg)
        for peer in (*self._peers, *self._echo):
            try:
                self._socket.sendto(datagram, peer)
            except OSError as err:
                if err.errno != errno.ECONNREFUSED:  # a peer gone: as a node off the bus, no error
                    raise can.CanOperationError(f"loopback send: {err}", err.errno) from err

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            if self._pending:
                datagram, stamp = self._pending.popleft()
                return unpack(datagram, stamp, _BODY), False
            left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            try:
                if not select.select([self._socket], [], [], left)[0]:
                    return None, False
                datagram, stamp, address = self._receive()
            except ConnectionRefusedError:  # an ICMP echo of a send to a peer just gone
                continue
            except (OSError, ValueError) as err:  # ValueError: select on a socket closed meanwhile
                if self._is_shutdown:  # shut down under a receive thread that was still waiting: nothing more
                    return None, False
                raise can.CanOperationError(f"loopback receive: {err}") from err
            if self._control(datagram, address):
                return unpack(datagram, stamp, _BODY), False
            if deadline is not None and time.monotonic() >= deadline:
                return None, False

    def _receive(self) -> tuple[bytes, float, Any]:
        """One datagram, when it reached this node, and its sender.

        The arrival time is the kernel's timestamp (as a CAN controller's; else now): a frame that waited in the
        socket while the receive thread was busy keeps it, and the drive client tells a late TPDO of an earlier
        SYNC from the answer to the SYNC just sent by it (docs/models.md, "The CAN exchange and the plant's delay").
        """
        if not self._stamped:
            datagram, address = self._socket.recvfrom(128)
            return datagram, time.time(), address
        datagram, ancillary, _, address = self._socket.recvmsg(128, socket.CMSG_SPACE(_TIMESPEC.size))
        for level, kind, data in ancillary:
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(data) >= _TIMESPEC.size:
                seconds, nanoseconds = _TIMESPEC.unpack_from(data)
                return datagram, seconds + nanoseconds * 1e-9, address
        return datagram, time.time(), address

    def fileno(self) -> int:
        """The UDP socket's descriptor (readable when a datagram waits)."""
        return self._socket.fileno()

    def shutdown(self) -> None:
        """Say goodbye to the peers and close the socket (idempotent)."""
        if self._is_shutdown:
            return
        super().shutdown()
        for peer in self._peers:
            with contextlib.suppress(OSError):  # a peer gone meanwhile
                self._socket.sendto(self._prefix + _BYE, peer)
        self._socket.close()
