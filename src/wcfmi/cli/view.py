"""The live view on the command line: ``wcfmi run --view`` (the flags and the run's hook) and ``wcfmi view RESULT``.

``run --view`` serves the page (:mod:`wcfmi.view`) while the run goes and stops with it, so it needs ``--real-time``
(:func:`check_run_flags`); ``view RESULT`` replays a recorded CSV or MAT file until Ctrl-C or SIGTERM. Both print
the page's address.
"""

from __future__ import annotations

import argparse
import math
import textwrap
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wcfmi.errors import WcfmiError
from wcfmi.results import Result

if TYPE_CHECKING:
    from wcfmi.master.observers import Stream
    from wcfmi.view.server import ViewServer

# wcfmi --help imports every verb's module: wcfmi.view (aiohttp) is imported by the verbs; wcfmi.cli.run, which
# imports this module, by view()

INSTALL = "the live view needs aiohttp: pip install 'wcfmi[view]'"


def _port(text: str) -> int:
    port = int(text)
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port}: a TCP port is 0 (any free one) to 65535")
    return port


def add_server_arguments(group: Any) -> None:
    """``--view-host``, ``--view-port`` and ``--course``, shared by ``run --view`` and ``view``."""
    group.add_argument("--view-host", default="127.0.0.1", metavar="HOST", help="address to serve the page on "
                       "(default 127.0.0.1, this machine only; 0.0.0.0 opens it to the network)")
    group.add_argument("--view-port", type=_port, default=0, metavar="PORT", help="port (default 0: a free one; "
                       "the address is printed)")
    group.add_argument("--course", metavar="FILE.json", help="course markers on the floor: target path and cones "
                       "(README, 'Live view'; e.g. examples/slalom.json)")


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``run`` flag group: ``--view`` and the server's flags."""
    group = parser.add_argument_group("live view", "the chair, strips and run state in a browser, as the run goes")
    group.add_argument("--view", action="store_true", help="serve a live view of the run, paced by --real-time "
                       "(needed: a run as fast as it can ends before a page opens; wcfmi view replays a run)")
    add_server_arguments(group)


def check_run_flags(args: argparse.Namespace) -> None:
    """Refuse ``--view`` without ``--real-time``: the run would be over before a browser opened its address."""
    if args.view and not args.real_time:
        raise WcfmiError("--view without --real-time: the run goes as fast as it can (the 20 s demo in about 1 s) "
                         "and its page closes with it, before a browser opens it; add --real-time [FACTOR], or "
                         "record it (--output run.csv) and replay it with wcfmi view run.csv")


def _course(args: argparse.Namespace) -> dict[str, Any] | None:
    from wcfmi.view.scene import read_course

    return read_course(args.course) if args.course else None


def _check_installed() -> None:
    import importlib.util

    if importlib.util.find_spec("aiohttp") is None:
        raise WcfmiError(INSTALL)


def open_run_view(args: argparse.Namespace, names: Sequence[str], units: Sequence[str], *, title: str,
                  parameters: Mapping[str, Mapping[str, Any]], pacer: Any,
                  components: Iterable[Any]) -> tuple[Stream, ViewServer]:
    """Start the view of a run (``--view``) and print its address; the stream to observe the run with.

    ``parameters``: every component's parameter values (the chair's dimensions are drawn). The page shows the
    ``pacer``'s overruns (a real-time one) and the ``live_status()`` of any of the ``components`` that has one
    (the CAN drive's supervisor).
    """
    _check_installed()
    from wcfmi import view

    status = [c.live_status for c in components if hasattr(c, "live_status")]
    if pacer is not None:
        status.insert(0, lambda: {"overruns": pacer.misses})
    chair = view.roles(names).get("x", "").rpartition(".")[0]
    stream, server = view.live(names, units, title=title, chair=parameters.get(chair), course=_course(args),
                               status=status,
                               host=args.view_host, port=args.view_port)
    server.start()
    print(f"view: {server.url}", flush=True)
    return stream, server


def view(args: argparse.Namespace) -> int:
    """``wcfmi view RESULT``: serve a page that replays a recorded run, until Ctrl-C or SIGTERM (exit code 0)."""
    from wcfmi.cli.run import StopSignals

    if not (math.isfinite(args.speed) and args.speed > 0):
        raise WcfmiError(f"--speed {args.speed:g}: must be a finite factor > 0 (1: real time)")
    path = Path(args.result)
    if path.suffix.lower() not in (".csv", ".mat"):
        raise WcfmiError(f"{path}: a recorded run is a .csv or .mat file (wcfmi run --output)")
    if not path.is_file():
        raise WcfmiError(f"{path}: no such file")
    _check_installed()
    from wcfmi import view as live_view

    result = read_result(path)
    if not len(result):
        raise WcfmiError(f"{path}: no rows to replay (a run that could not start, or a file cut short)")
    found = live_view.roles(result.names[1:])
    if not {"x", "y", "psi"} <= set(found):
        raise WcfmiError(f"{path}: no chair pose to draw (no component with x, y and psi among its columns)")
    server = live_view.replay(result, title=path.name, speed=args.speed, course=_course(args),
                              host=args.view_host, port=args.view_port)
    with StopSignals() as signals:
        server.start()
        print(f"view: {server.url} (replay of {path}, {float(result['time'][-1]):g} s; Ctrl-C ends it)", flush=True)
        try:
            while not signals.event.wait(0.2):
                pass
        finally:
            server.close()
    return 0


def read_result(path: Path) -> Result:
    """The recorded run in ``path`` (.csv or .mat); a file wcfmi did not write is one line saying so."""
    try:
        return Result.from_csv(path) if path.suffix.lower() == ".csv" else Result.from_mat(path)
    except WcfmiError:
        raise
    except (ValueError, KeyError, IndexError, TypeError, OSError) as err:  # csv, numpy and scipy.io say it so
        reason = textwrap.shorten(str(err), 80, placeholder="...")
        raise WcfmiError(f"{path}: not a results file of wcfmi run ({type(err).__name__}: {reason}); give the "
                         "--output of a run (time, then one column per variable)") from err


def add_verbs(verbs: Any) -> None:
    """Add ``view`` to the sub-parsers ``verbs`` of the ``wcfmi`` parser."""
    p_view = verbs.add_parser("view", help="replay a recorded run (CSV or MAT) in the browser")
    p_view.add_argument("result", metavar="RESULT", help="a results file of wcfmi run --output (.csv or .mat)")
    p_view.add_argument("--speed", type=float, default=1.0, metavar="FACTOR", help="replay speed at the start "
                        "(the page changes it; default 1: real time)")
    add_server_arguments(p_view)
    p_view.set_defaults(func=view)
