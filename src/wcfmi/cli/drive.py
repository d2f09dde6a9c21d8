"""``wcfmi drive-sim``: the simulated CiA 402 drive pair on a CAN bus, in a process of its own.

The options are the drive's own (``wcfmi drive-sim --help``): :func:`wcfmi.cli.main` hands every argument after
the verb to :func:`drive_sim`. The drive is :class:`wcfmi.drive.sim.SimulatedDrive`; python-can is imported only
when the verb runs.
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
from collections.abc import Sequence
from types import FrameType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import can

DESCRIPTION = "A simulated CiA 402 drive: the MotorPlant physics behind CANopen."
"""What ``wcfmi drive-sim --help`` says it runs."""


def bus_from_args(args: argparse.Namespace) -> can.BusABC:
    """A python-can bus from ``--interface/--channel/--bitrate/--port/--hop-limit`` (no config files read)."""
    import can

    options: dict[str, Any] = {}
    if args.interface == "udp_multicast":
        options = {"port": args.port, "hop_limit": args.hop_limit}
    elif args.bitrate:
        options = {"bitrate": args.bitrate}
    return can.Bus(interface=args.interface, channel=args.channel, ignore_config=True, **options)


def drive_sim(argv: Sequence[str] | None = None) -> int:
    """Run the simulated drive until SIGINT/SIGTERM (or ``--duration``); prints ``ready`` once it listens."""
    from wcfmi.drive.cia402 import MODE_BITS, MODE_CSV, MODE_PV
    from wcfmi.drive.sim import SimulatedDrive

    parser = argparse.ArgumentParser(prog="wcfmi drive-sim", description=DESCRIPTION)
    parser.add_argument("--interface", default="udp_multicast", help="python-can interface (default udp_multicast)")
    parser.add_argument("--channel", default="239.74.163.2", help="channel (multicast group for udp_multicast)")
    parser.add_argument("--port", type=int, default=43113, help="UDP port (udp_multicast)")
    parser.add_argument("--hop-limit", type=int, default=0, help="multicast hop limit (0: this machine only)")
    parser.add_argument("--bitrate", type=int, default=None, help="bit rate [bit/s] (hardware interfaces)")
    parser.add_argument("--node-ids", default="1,2", help="node ids of the left and right axes")
    parser.add_argument("--pv-only", action="store_true", help="advertise PV only in 0x6502 (no CSV)")
    parser.add_argument("--duration", type=float, default=None, help="exit after this many seconds")
    parser.add_argument("--log-level", default="WARNING")
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    modes = MODE_BITS[MODE_PV] | (0 if args.pv_only else MODE_BITS[MODE_CSV])
    node_ids = [int(n) for n in args.node_ids.split(",")]
    with SimulatedDrive(bus_from_args(args), node_ids=node_ids, supported_modes=modes):
        print("ready", flush=True)
        stop.wait(args.duration)
    return 0


def _drive_sim(args: argparse.Namespace) -> int:
    return drive_sim(args.drive_args)


def add_verbs(verbs: Any) -> None:
    """Add ``drive-sim`` to the sub-parsers ``verbs``; its options are parsed by :func:`drive_sim`."""
    drive = verbs.add_parser("drive-sim", add_help=False,
                             help="run the simulated CiA 402 drive on a CAN bus (wcfmi drive-sim --help)")
    drive.set_defaults(func=_drive_sim, drive_args=[])
