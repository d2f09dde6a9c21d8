"""CAN echo round trip between two nodes: the choice of the cross-process transport (wcfmi.drive.loopback).

One node sends a frame (0x100), the other answers it (0x180) at once; the round trip is from the send to the
answer's arrival, ``--frames`` times, in turn for:

- ``virtual``: python-can's in-process bus, the echo in a thread (the floor without a process boundary);
- ``udp_multicast``: python-can's, the echo in another process (hop limit 0, a group of this machine);
- ``loopback``: wcfmi's UDP unicast on 127.0.0.1, the echo in another process;
- ``tcp``: a direct TCP_NODELAY connection on 127.0.0.1 carrying the same frames, the echo in another process,
  on bare sockets (no python-can bus): the floor of any TCP design (a hub adds a hop, and a process or thread);
- ``udp``: the same on a bare UDP socket pair: ``loopback``'s floor, so ``loopback`` − ``udp`` is what the
  python-can bus adds and ``tcp`` − ``udp`` what TCP would change.

Usage: ``python bench/bench_loopback.py [--frames 2000] [--repeats 3]``; prints median and p99 [ms] per
transport, the median over the repeats, and the load average.
"""

from __future__ import annotations

import argparse
import os
import socket
import struct
import subprocess
import sys
import threading
import time
import uuid

import can
import numpy as np

from wcfmi.drive.loopback import pack, unpack

PING, PONG = 0x100, 0x180
MULTICAST_GROUP = "239.74.163.9"  # hop limit 0: this machine only; the bench only, never a default or a test


def open_bus(kind: str, channel: str) -> can.BusABC:
    if kind == "udp_multicast":
        return can.Bus(interface="udp_multicast", channel=MULTICAST_GROUP, port=int(channel), hop_limit=0,
                       ignore_config=True)
    return can.Bus(interface=kind, channel=channel, ignore_config=True)


def echo(bus: can.BusABC, frames: int) -> None:
    """Answer ``frames`` pings with pongs of the same data."""
    done = 0
    while done < frames:
        msg = bus.recv(5.0)
        if msg is None:
            return
        if msg.arbitration_id == PING:
            bus.send(can.Message(arbitration_id=PONG, data=msg.data, is_extended_id=False))
            done += 1


def ping(bus: can.BusABC, frames: int) -> np.ndarray:
    times = np.empty(frames)
    for k in range(frames):
        data = struct.pack("<I", k)
        started = time.perf_counter()
        bus.send(can.Message(arbitration_id=PING, data=data, is_extended_id=False))
        while True:
            msg = bus.recv(5.0)
            if msg is None:
                raise RuntimeError("no answer within 5 s")
            if msg.arbitration_id == PONG and bytes(msg.data) == data:
                break
        times[k] = time.perf_counter() - started
    return times


def tcp_echo(port: int, frames: int) -> None:
    with socket.create_connection(("127.0.0.1", port)) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        for _ in range(frames):
            msg = unpack(_read(sock), time.time())
            sock.sendall(_framed(pack(can.Message(arbitration_id=PONG, data=msg.data, is_extended_id=False))))


def udp_echo(port: int, frames: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.sendto(b"", ("127.0.0.1", port))  # here I am
        for _ in range(frames):
            datagram, address = sock.recvfrom(128)
            msg = unpack(datagram, time.time())
            sock.sendto(pack(can.Message(arbitration_id=PONG, data=msg.data, is_extended_id=False)), address)


def udp_ping(frames: int) -> np.ndarray:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        proc = _echo_process("udp", str(sock.getsockname()[1]), frames)
        _, peer = sock.recvfrom(128)
        times = np.empty(frames)
        for k in range(frames):
            data = struct.pack("<I", k)
            started = time.perf_counter()
            sock.sendto(pack(can.Message(arbitration_id=PING, data=data, is_extended_id=False)), peer)
            assert bytes(unpack(sock.recvfrom(128)[0], 0.0).data) == data
            times[k] = time.perf_counter() - started
    proc.wait(timeout=10)
    return times


def _framed(datagram: bytes) -> bytes:
    return bytes([len(datagram)]) + datagram


def _read(sock: socket.socket) -> bytes:
    size = sock.recv(1, socket.MSG_WAITALL)[0]
    return sock.recv(size, socket.MSG_WAITALL)


def tcp_ping(frames: int) -> np.ndarray:
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        proc = _echo_process("tcp", str(server.getsockname()[1]), frames)
        sock, _ = server.accept()
        with sock:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            times = np.empty(frames)
            for k in range(frames):
                data = struct.pack("<I", k)
                started = time.perf_counter()
                sock.sendall(_framed(pack(can.Message(arbitration_id=PING, data=data, is_extended_id=False))))
                assert bytes(unpack(_read(sock), 0.0).data) == data
                times[k] = time.perf_counter() - started
    proc.wait(timeout=10)
    return times


def _echo_process(kind: str, channel: str, frames: int) -> subprocess.Popen[str]:
    proc = subprocess.Popen([sys.executable, __file__, "--echo", kind, channel, "--frames", str(frames)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    if proc.stdout.readline().strip() != "ready":
        raise RuntimeError(f"the {kind} echo process did not start")
    return proc


def measure(kind: str, frames: int) -> np.ndarray:
    if kind in ("tcp", "udp"):
        return tcp_ping(frames) if kind == "tcp" else udp_ping(frames)
    if kind == "virtual":
        channel = f"bench-{uuid.uuid4().hex}"
        bus, other = open_bus(kind, channel), open_bus(kind, channel)
        thread = threading.Thread(target=echo, args=(other, frames), daemon=True)
        thread.start()
        try:
            return ping(bus, frames)
        finally:
            thread.join(10)
            bus.shutdown()
            other.shutdown()
    channel = str(40000 + os.getpid() % 20000)
    proc = _echo_process(kind, channel, frames)
    bus = open_bus(kind, channel)
    try:
        time.sleep(0.2)  # the echo's bus is up before the first ping
        return ping(bus, frames)
    finally:
        bus.shutdown()
        proc.wait(timeout=10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--echo", nargs=2, metavar=("KIND", "CHANNEL"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        kind, channel = args.echo
        if kind in ("tcp", "udp"):
            print("ready", flush=True)
            (tcp_echo if kind == "tcp" else udp_echo)(int(channel), args.frames)
            return
        with open_bus(kind, channel) as bus:
            print("ready", flush=True)
            echo(bus, args.frames)
        return
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(f"{'transport':<16}{'median ms':>10}{'p99 ms':>10}")
    for kind in ("virtual", "udp_multicast", "loopback", "udp", "tcp"):
        runs = [measure(kind, args.frames) for _ in range(args.repeats)]
        median = np.median([np.median(r) for r in runs]) * 1e3
        p99 = np.median([np.percentile(r, 99) for r in runs]) * 1e3
        print(f"{kind:<16}{median:>10.3f}{p99:>10.3f}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
