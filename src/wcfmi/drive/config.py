"""Configuration of the CAN drive link: the bus, and the supervisor's limits and deadlines.

Examples
--------
>>> BusConfig("socketcan", "can0", bitrate=1_000_000).node_ids
(1, 2)
>>> round(bus_load([8, 8, 0, 8, 8, 4, 4], 1e-3, 1_000_000), 2)
0.78
"""

from __future__ import annotations

import errno
import queue
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import can
from can.interfaces.virtual import VirtualBus

from wcfmi.errors import DriveBusError, DriveConfigError, WcfmiError


@dataclass(frozen=True)
class BusConfig:
    """An explicit CAN bus configuration (no python-can config files are read).

    Parameters
    ----------
    interface, channel
        python-can interface (``socketcan``, ``pcan``, ``kvaser``, ``vector``, ``virtual``, ``loopback``,
        ``udp_multicast``…) and channel (``loopback``: the bus' first UDP port on 127.0.0.1).
    bitrate
        Bit rate [bit/s] where the interface takes one (two axes at 1 kHz need ≈ 55 % of 1 Mbit/s).
    node_ids
        Node ids of the left and right axes.
    master_id
        Node id of this master's heartbeat (0x700 + id).
    options
        Further keyword arguments of ``can.Bus`` (e.g. ``port`` and ``hop_limit`` for ``udp_multicast``).
    """

    interface: str
    channel: str
    bitrate: int | None = None
    node_ids: tuple[int, int] = (1, 2)
    master_id: int = 0x7F
    options: Mapping[str, Any] = field(default_factory=dict)

    def open(self) -> can.BusABC:
        """Open the bus (the client logs its own frames as it sends them: no ``receive_own_messages``)."""
        kwargs: dict[str, Any] = dict(self.options)
        if self.bitrate is not None:
            kwargs["bitrate"] = self.bitrate
        try:
            if self.interface == "virtual":  # python-can's own, its frames copied without deepcopy's machinery
                return QuickVirtualBus(channel=self.channel, **kwargs)
            return can.Bus(interface=self.interface, channel=self.channel, ignore_config=True, **kwargs)
        except (can.CanError, NotImplementedError, OSError, ImportError, ValueError) as err:
            raise DriveBusError(open_failure(self.interface, self.channel, err)) from err


def open_failure(interface: str, channel: str, err: BaseException) -> str:
    """One line on why a bus did not open, and what to do: an unknown interface, no SocketCAN, a driver missing."""
    where = f"CAN interface {interface!r}, channel {channel!r}: cannot open the bus"
    if interface not in can.VALID_INTERFACES:
        return (f"CAN interface {interface!r}: python-can has no interface of that name; give one of "
                f"{', '.join(sorted(can.VALID_INTERFACES))} (loopback: this machine, 127.0.0.1)")
    if isinstance(err, WcfmiError):  # wcfmi's own loopback interface: its message says what to do
        return f"{where}: {err}"
    why = str(err).rstrip(".")
    if isinstance(err, OSError) and err.errno == errno.EAFNOSUPPORT:
        return (f"{where} ({why}): this system has no SocketCAN (Linux with the can and can_raw kernel modules); "
                "load them (modprobe can_raw) or give another interface (loopback for the simulated drive)")
    if isinstance(err, OSError) and err.errno == errno.ENODEV:
        return f"{where} ({why}): no such network device; give an existing one (ip link show type can)"
    return (f"{where} ({why}); install the interface's driver library (python-can's documentation of the "
            "interface names it) and check the interface and channel given")


class QuickVirtualBus(VirtualBus):
    """python-can's in-process ``virtual`` bus, each frame copied by one constructor call.

    ``VirtualBus.send`` deep-copies a frame for every receiver: 20-40 µs each (``copy.deepcopy`` of the
    message, its channel and its bytearray), about 0.5 ms of each 1 ms cycle with the simulated drive in
    process. The copy here holds the same fields (its own data), and the bus shares the channels of
    ``virtual``: the two kinds talk to each other.
    """

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Put a copy of ``msg`` in every other bus's queue on the channel (and in its own, if it asked)."""
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            copy = can.Message(timestamp=timestamp, arbitration_id=msg.arbitration_id,
                               is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                               is_error_frame=msg.is_error_frame, channel=self.channel_id, dlc=msg.dlc,
                               data=bytearray(msg.data), is_fd=msg.is_fd, is_rx=bus_queue is not self.queue,
                               bitrate_switch=msg.bitrate_switch, error_state_indicator=msg.error_state_indicator)
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")


def bus_load(payloads: Sequence[int], step: float, bitrate: int) -> float:
    """Share of a classic CAN bus [1] that frames of these payload sizes [bytes] take once per ``step`` [s].

    A standard frame is 47 + 8 n bits before stuffing; stuffing adds up to ≈ 20 %, counted here in full.
    """
    bits = sum(47 + 8 * n for n in payloads) * 1.2
    return bits / step / bitrate


@dataclass(frozen=True)
class SafetyConfig:
    """Limits and deadlines of the supervisor and of the drive's own protections.

    Parameters
    ----------
    max_speed
        Largest wheel-speed command [rad/s]; the drive's 0x607F/0x6080 are set 5 %/10 % above it.
    max_feed_forward
        Largest torque feed-forward at the wheel [N.m]; default twice the plant's torque limit n τ_max (the
        drive limits the sum of its loop's torque and the feed-forward to n τ_max, 0x6072).
    on_limit
        ``"stop"``: a command over a limit is refused with a quick stop; ``"clamp"``: clamped and counted.
    quick_stop_decel
        Quick-stop ramp 0x6085 at the wheel [rad/s2].
    shutdown_decel
        Ramp to zero on a normal :meth:`DriveClient.close` [rad/s2].
    profile_accel
        PV-mode acceleration and deceleration 0x6083/0x6084 at the wheel [rad/s2].
    feedback_timeout
        Per-cycle deadline for both axes' TPDOs [s].
    max_misses
        Deadline misses in a row that stop the drive (k).
    heartbeat_period
        Heartbeat period of the drives (0x1017) and of this master [s].
    drive_heartbeat_timeout
        Largest age of a drive's last heartbeat [s].
    master_heartbeat_timeout
        The drives' consumer time for this master's heartbeat (0x1016) [s]; a master stalled longer is stopped
        by the drives themselves.
    command_deadline
        SYNCs without a command RPDO before the drive stops itself (0x2102, where the drive has it).
    max_error_frames
        Error frames tolerated before the bus counts as unhealthy.
    enable_cycles
        Cycles allowed for each state transition while enabling.
    quick_stop_option
        0x605A (6: stay in QUICK STOP ACTIVE at standstill; 2: then SWITCH ON DISABLED).
    vendor_id, product_code
        Expected identity 0x1018:1/2, or ``None`` not to check it.
    """

    max_speed: float = 20.0
    max_feed_forward: float | None = None
    on_limit: str = "stop"
    quick_stop_decel: float = 50.0
    shutdown_decel: float = 20.0
    profile_accel: float = 200.0
    feedback_timeout: float = 0.005
    max_misses: int = 3
    heartbeat_period: float = 0.01
    drive_heartbeat_timeout: float = 0.1
    master_heartbeat_timeout: float = 0.1
    command_deadline: int = 3
    max_error_frames: int = 10
    enable_cycles: int = 50
    quick_stop_option: int = 6
    vendor_id: int | None = None
    product_code: int | None = None

    def __post_init__(self) -> None:
        if self.on_limit not in ("stop", "clamp"):
            raise DriveConfigError(f"SafetyConfig.on_limit = {self.on_limit!r}: must be 'stop' or 'clamp'")
