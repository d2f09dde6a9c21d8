"""The ``loopback`` CAN bus (wcfmi.drive.loopback): a bus between processes on 127.0.0.1 only.

A bus as CAN is one: every frame reaches every other node, in order, never the sender (unless it asks); nodes
come and go. Then the CiA 402 exchange with the simulated drive in its own process (``wcfmi drive-sim``, whose
default bus is this one), and the same physics to the bit as the drive in this process.
"""

from __future__ import annotations

import sys
import threading
import time

import pytest

from conftest import free_channel, needs

needs("can", "canopen")

import can  # noqa: E402

from wcfmi.cli.drive import DEFAULT_CHANNEL, bus_config, parser  # noqa: E402
from wcfmi.drive.loopback import HOST, LoopbackBus  # noqa: E402


def frame(can_id: int, data: bytes = b"") -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False)


def received(bus: can.BusABC, timeout: float = 0.2) -> list[tuple[int, bytes]]:
    """Every frame ``bus`` has, until none comes for ``timeout``."""
    got = []
    while (msg := bus.recv(timeout)) is not None:
        got.append((msg.arbitration_id, bytes(msg.data)))
    return got


def open_loopback(channel: int, **kwargs: object) -> can.BusABC:
    return can.Bus(interface="loopback", channel=channel, ignore_config=True, join_timeout=0.1, **kwargs)


def settle(*buses: can.BusABC) -> None:
    """Let each node take its greetings: a node learns of the others as it receives (a Notifier always does)."""
    for bus in buses:
        assert received(bus, 0.1) == []


def test_registered_through_the_entry_point() -> None:
    with open_loopback(free_channel()) as bus:
        assert isinstance(bus, LoopbackBus)
        assert "loopback" in can.VALID_INTERFACES


def test_every_frame_reaches_every_other_node_in_order() -> None:
    channel = free_channel()
    with open_loopback(channel) as a, open_loopback(channel) as b, \
            open_loopback(channel, receive_own_messages=True) as c:
        settle(a, b, c)
        sent = [(0x080, b""), (0x201, bytes(range(8))), (0x181, b"\x01\x02"), (0x701, b"\x05")]
        for can_id, data in sent:
            a.send(frame(can_id, data))
        assert received(b) == sent
        assert received(c) == sent
        assert received(a) == []  # not the sender
        c.send(frame(0x123, b"c"))
        assert received(a) == received(b) == received(c) == [(0x123, b"c")]  # c asked for its own


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="kernel receive timestamps: Linux only")
def test_a_frame_keeps_its_arrival_time() -> None:
    """A frame read 50 ms after it came is stamped when it came (the kernel's timestamp, as a CAN controller's):
    the drive client tells a late TPDO that waited in the socket from the answer to the SYNC it just sent."""
    channel = free_channel()
    with open_loopback(channel) as a, open_loopback(channel) as b:
        settle(a, b)
        before = time.time()
        a.send(frame(0x181, b"\x01"))
        time.sleep(0.05)
        msg = b.recv(1.0)
        assert msg is not None and before <= msg.timestamp < before + 0.025 < time.time() - 0.025


def test_nodes_come_and_go() -> None:
    channel = free_channel()
    a = open_loopback(channel)
    with open_loopback(channel) as b:
        settle(a)
        b.shutdown()  # gone: a keeps sending without an error
        settle(a)
        a.send(frame(0x100))
    with open_loopback(channel) as late:  # a node that joins later hears from then on
        settle(a)
        a.send(frame(0x101))
        assert received(late) == [(0x101, b"")]
    a.shutdown()


def test_buses_on_overlapping_ports_stay_apart() -> None:
    channel = free_channel()
    with open_loopback(channel) as a, open_loopback(channel) as b, open_loopback(channel + 1) as other:
        settle(a, b, other)
        a.send(frame(0x100))
        other.send(frame(0x200))
        assert received(b) == [(0x100, b"")]
        assert received(other) == []


def test_refuses_a_channel_that_is_not_a_port() -> None:
    with pytest.raises(ValueError, match="not a UDP port number"):
        LoopbackBus("239.74.163.2")
    with pytest.raises(ValueError, match="give a port from 1024"):
        LoopbackBus(80)


def test_drive_sim_defaults_to_loopback() -> None:
    """``wcfmi drive-sim`` with no options: the loopback bus on 127.0.0.1, nothing else."""
    config = bus_config(parser().parse_args([]))
    assert (config.interface, config.channel, dict(config.options)) == ("loopback", DEFAULT_CHANNEL, {})
    assert HOST == "127.0.0.1"


def test_a_receive_waiting_when_the_bus_shuts_down_ends_quietly() -> None:
    """A Notifier thread may still wait in recv when its bus is shut down: it gets nothing, not an exception."""
    bus = open_loopback(free_channel())
    got: list[object] = []
    waiting = threading.Thread(target=lambda: got.append(bus.recv(1.0)))
    waiting.start()
    time.sleep(0.2)
    bus.shutdown()
    waiting.join(5.0)
    assert got == [None]
    assert bus.recv(0.0) is None
