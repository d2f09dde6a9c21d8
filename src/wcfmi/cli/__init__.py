"""The ``wcfmi`` command line: ``wcfmi <verb> [PATH] --kebab-case-flags``.

Verbs, one module each: ``run [SSP]`` (default: the ergometer demo; :mod:`wcfmi.cli.run`), ``validate [SSP|FMU]``,
``info [SSP|FMU]`` and ``pack [SSP] -o X.ssp`` (:mod:`wcfmi.cli.ssp`), ``build`` (:mod:`wcfmi.cli.fmu`),
``drive-sim`` (the simulated CiA 402 drive; :mod:`wcfmi.cli.drive`), ``identify RECORDING`` and ``coastdown
RECORDING`` (fit the chair models; :mod:`wcfmi.cli.identify`), ``pushes RECORDING`` (its pushes, braking contacts
and a biofeedback target; :mod:`wcfmi.cli.pushes`), ``view RESULT`` (replay in the browser; :mod:`wcfmi.cli.view`),
``rt-check`` (the machine's wake-up latency; :mod:`wcfmi.cli.rtcheck`), and ``study sensitivity`` /
``study stability-map``
(parameter studies, on Dask; :mod:`wcfmi.cli.study`).

A mistake is one line ``wcfmi: error: ...`` on stderr and exit :data:`USAGE_ERROR` (``validate``: :data:`INVALID`);
log records are lines of the same form (:class:`LineFormatter`); ``-v`` is taken before or after any verb.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Iterator, Sequence
from typing import NoReturn

from wcfmi import __version__
from wcfmi.cli import drive, fmu, identify, pushes, rtcheck, run, ssp, study, view
from wcfmi.errors import SspError, WcfmiError

USAGE_ERROR = 2
"""Exit code of a mistake in the command line or its input (one line ``wcfmi: error: ...`` on stderr)."""

INVALID = 1
"""Exit code of ``wcfmi validate`` when what it was given is not valid (unreadable included)."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose mistakes are one line: what was wrong, and where the help is."""

    def error(self, message: str) -> NoReturn:
        """Print ``wcfmi: error: MESSAGE (see wcfmi VERB --help)`` and exit 2 (argparse prints its usage too)."""
        self.exit(USAGE_ERROR, f"wcfmi: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every verb; ``-v`` is taken before or after the verb."""
    parser = Parser(prog="wcfmi", description="FMI co-simulation of a haptic wheelchair ergometer")
    parser.add_argument("--version", action="version", version=f"wcfmi {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at DEBUG level")
    verbs = parser.add_subparsers(dest="verb", required=True)
    for group in (run, ssp, fmu, drive, identify, pushes, view, study, rtcheck):
        group.add_verbs(verbs)
    for sub in _subparsers(parser):
        if sub.add_help:  # drive-sim parses its own options (its -v, if any, is its own)
            sub.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                             help="log at DEBUG level")
    return parser


def _subparsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """Every parser below ``parser`` (the verbs, and ``study``'s own verbs), each once."""
    for action in parser._actions:  # argparse has no public walk of its sub-parsers
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                yield sub
                yield from _subparsers(sub)


def _verb_parser(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The parser of the verb ``args`` are for (``study``'s own verb too), whose help lists its options."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction) and getattr(args, action.dest, None) in action.choices:
            return _verb_parser(action.choices[getattr(args, action.dest)], args)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wcfmi`` console script."""
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if args.verb == "drive-sim":  # its options are the drive's own (argparse.REMAINDER drops leading --flags)
        args.drive_args = rest
    elif rest:
        _verb_parser(parser, args).error(f"unrecognized arguments: {' '.join(rest)}")
    ours = logging.StreamHandler()  # a host that set up logging keeps its own (basicConfig leaves it alone)
    ours.setFormatter(LineFormatter(verbose=args.verbose))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING, handlers=[ours])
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
        for line in _error_lines(err):
            print(f"wcfmi: error: {line}", file=sys.stderr)
        return INVALID if args.verb == "validate" else USAGE_ERROR
    except BrokenPipeError:  # the reader left early (wcfmi info ... | head -1): not an error of ours
        _silence_stdout()
        return 141
    except KeyboardInterrupt:  # outside a run (whose StopSignals ends it between steps)
        print("wcfmi: interrupted", file=sys.stderr)
        return 130
    finally:
        for handler in quieted:
            handler.removeFilter(_fmu_errors_raised)


def _error_lines(err: WcfmiError) -> list[str]:
    """One line per mistake: an SSP system's every problem (file and line), else the error's message."""
    if isinstance(err, SspError):
        return [str(problem) for problem in err.problems]
    return [str(err)]


class LineFormatter(logging.Formatter):
    """Log records as the command line's own lines: ``wcfmi: warning: ...`` (with ``-v``, the logger's name too)."""

    def __init__(self, *, verbose: bool = False) -> None:
        super().__init__()
        self.verbose = verbose

    def format(self, record: logging.LogRecord) -> str:
        """``wcfmi: LEVEL: [logger] message`` (the logger's name with ``-v`` only)."""
        where = f"[{record.name}] " if self.verbose else ""
        return f"wcfmi: {record.levelname.lower()}: {where}{super().format(record)}"


def _fmu_errors_raised(record: logging.LogRecord) -> bool:
    return not (record.name.startswith("wcfmi.master.fmu.") and record.levelno >= logging.ERROR)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again (Python docs, SIGPIPE)."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
