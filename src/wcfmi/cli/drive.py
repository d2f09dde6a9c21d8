"""``wcfmi drive-sim``: the simulated CiA 402 drive pair on a CAN bus, in a process of its own.

The options are the drive's own (``wcfmi drive-sim --help``): :func:`wcfmi.cli.main` hands every argument after
the verb to :func:`drive_sim`. The drive is :class:`wcfmi.drive.sim.SimulatedDrive`; python-can is imported only
when the verb runs. The default bus is ``loopback`` on 127.0.0.1 (a client joins it with ``--can-interface
loopback --can-channel 43113``); a bad interface, channel or node id is one line (exit 2).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from collections.abc import Sequence
from contextlib import ExitStack
from types import FrameType
from typing import TYPE_CHECKING, Any

from wcfmi.drive.cia402 import MODE_BITS, MODE_CSV, MODE_PV
from wcfmi.errors import DriveConfigError
from wcfmi.pacing import apply_hygiene

if TYPE_CHECKING:
    from wcfmi.drive.config import BusConfig

# wcfmi --help imports every verb's module: python-can (wcfmi.drive.config, wcfmi.drive.sim) is imported by the verb

DESCRIPTION = "A simulated CiA 402 drive: the MotorPlant physics behind CANopen."
"""What ``wcfmi drive-sim --help`` says it runs."""
DEFAULT_CHANNEL = "43113"
"""The default bus: ``loopback`` from UDP port 43113 of 127.0.0.1 (:mod:`wcfmi.drive.loopback`)."""


def bus_config(args: argparse.Namespace) -> BusConfig:
    """The bus of ``--interface/--channel/--bitrate/--port/--hop-limit/--node-ids`` (no config files read)."""
    from wcfmi.drive.config import BusConfig

    options: dict[str, Any] = {}
    if args.interface == "udp_multicast":
        options = {"port": args.port, "hop_limit": args.hop_limit}
    return BusConfig(args.interface, args.channel, bitrate=args.bitrate, node_ids=node_ids(args.node_ids),
                     options=options)


def node_ids(text: str) -> tuple[int, int]:
    """``--node-ids L,R``: two distinct CANopen node ids (1..127) of the left and right axes."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) == 2 and all(part.isdigit() for part in parts):
        left, right = int(parts[0]), int(parts[1])
        if left != right and all(1 <= n <= 127 for n in (left, right)):
            return left, right
    raise DriveConfigError(f"--node-ids {text!r}: not two node ids; give the left and right axes' CANopen node ids, "
                           "two different integers from 1 to 127 (e.g. --node-ids 1,2)")


def parser() -> argparse.ArgumentParser:
    """The options of ``wcfmi drive-sim``."""
    options = argparse.ArgumentParser(prog="wcfmi drive-sim", description=DESCRIPTION)
    options.add_argument("--interface", default="loopback",
                         help="python-can interface (default loopback: UDP on 127.0.0.1, wcfmi.drive.loopback)")
    options.add_argument("--channel", default=DEFAULT_CHANNEL,
                         help=f"channel (loopback: the bus' first UDP port, default {DEFAULT_CHANNEL}; "
                         "udp_multicast: its group)")
    options.add_argument("--port", type=int, default=43113, help="UDP port (udp_multicast)")
    options.add_argument("--hop-limit", type=int, default=0, help="multicast hop limit (0: this machine only)")
    options.add_argument("--bitrate", type=int, default=None, help="bit rate [bit/s] (hardware interfaces)")
    options.add_argument("--node-ids", default="1,2", help="node ids of the left and right axes")
    options.add_argument("--pv-only", action="store_true", help="advertise PV only in 0x6502 (no CSV)")
    options.add_argument("--duration", type=float, default=None, help="exit after this many seconds")
    options.add_argument("--no-rt-hygiene", action="store_true", help="leave the process as it is (by default its "
                         "threads run SCHED_FIFO on the first CPU, memory locked, gc frozen, where the OS permits: "
                         "the drive's own hardware, as wcfmi run takes the last CPU)")
    options.add_argument("--log-level", default="WARNING")
    return options


def drive_sim(argv: Sequence[str] | None = None) -> int:
    """Run the simulated drive until SIGINT/SIGTERM (or ``--duration``); prints ``ready`` once it listens."""
    from wcfmi.drive.sim import SimulatedDrive

    args = parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    config = bus_config(args)
    with ExitStack() as stack:
        bus = stack.enter_context(config.open())  # a bad interface or channel: one line, nothing changed yet
        if not args.no_rt_hygiene:  # before the drive's threads start: they inherit the policy and the CPU
            first = min(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
            hygiene = apply_hygiene(cpu=first)
            stack.callback(hygiene.undo)  # drive_sim called in a process that goes on gets it back as it was
            print(f"wcfmi drive-sim: {hygiene.line}", file=sys.stderr, flush=True)
        stop = threading.Event()

        def on_signal(signum: int, frame: FrameType | None) -> None:
            stop.set()

        signal.signal(signal.SIGTERM, on_signal)
        signal.signal(signal.SIGINT, on_signal)
        modes = MODE_BITS[MODE_PV] | (0 if args.pv_only else MODE_BITS[MODE_CSV])
        with SimulatedDrive(bus, node_ids=config.node_ids, supported_modes=modes):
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
