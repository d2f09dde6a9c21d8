"""The ``wcfmi`` command line: ``wcfmi <verb> [PATH] --kebab-case-flags``.

Verbs, one module each: ``run [SSP]`` (default: the ergometer demo; :mod:`wcfmi.cli.run`), ``validate SSP|FMU``
and ``info SSP|FMU`` (:mod:`wcfmi.cli.ssp`), ``build`` (:mod:`wcfmi.cli.fmu`), ``drive-sim`` (the simulated
CiA 402 drive; :mod:`wcfmi.cli.drive`), ``identify RECORDING`` (fit the chair models; :mod:`wcfmi.cli.identify`),
``view RESULT`` (replay in the browser; :mod:`wcfmi.cli.view`), ``rt-check`` (the machine's wake-up latency;
:mod:`wcfmi.cli.rtcheck`), and ``study sensitivity`` / ``study stability-map``
(parameter studies, on Dask; :mod:`wcfmi.cli.study`).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from wcfmi import __version__
from wcfmi.cli import drive, fmu, identify, rtcheck, run, ssp, study, view
from wcfmi.errors import WcfmiError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every verb."""
    parser = argparse.ArgumentParser(prog="wcfmi", description="FMI co-simulation of a haptic wheelchair ergometer")
    parser.add_argument("--version", action="version", version=f"wcfmi {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at DEBUG level")
    verbs = parser.add_subparsers(dest="verb", required=True)
    for group in (run, ssp, fmu, drive, identify, view, study, rtcheck):
        group.add_verbs(verbs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wcfmi`` console script."""
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if args.verb == "drive-sim":  # its options are the drive's own (argparse.REMAINDER drops leading --flags)
        args.drive_args = rest
    elif rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    # the master raises with an FMU's error message: the one line printed below says it (for this call only: a
    # host that calls main keeps its handlers as they were)
    quieted = [] if args.verbose else list(logging.getLogger().handlers)
    for handler in quieted:
        handler.addFilter(_fmu_errors_raised)
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # a reader gone shows here, not in the interpreter's own flush at exit
        return code
    except WcfmiError as err:
        print(f"wcfmi: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader left early (wcfmi info ... | head -1): not an error of ours
        _silence_stdout()
        return 141
    except KeyboardInterrupt:  # outside a run (whose StopSignals ends it between steps)
        print("wcfmi: interrupted", file=sys.stderr)
        return 130
    finally:
        for handler in quieted:
            handler.removeFilter(_fmu_errors_raised)


def _fmu_errors_raised(record: logging.LogRecord) -> bool:
    return not (record.name.startswith("wcfmi.master.fmu.") and record.levelno >= logging.ERROR)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again (Python docs, SIGPIPE)."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
