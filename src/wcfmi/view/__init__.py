"""A live view of the virtual environment in the browser: ``wcfmi run --view`` and ``wcfmi view RESULT``.

:func:`live` gives the :class:`~wcfmi.master.observers.Stream` observer to hand to the run and the
:class:`~wcfmi.view.server.ViewServer` that serves it; :func:`replay` serves a recorded result. The page
(``static/``: vanilla JavaScript and canvas, nothing downloaded) draws the chair top-down at its pose with its
rear wheels and casters, its path, a floor grid in metres and the course (:func:`wcfmi.view.scene.read_course`),
strips of wheel speeds, moments and tracking error, and the run's state. Needs the ``view`` extra (aiohttp).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from wcfmi.master.observers import Stream
from wcfmi.results import Result
from wcfmi.view.scene import geometry, read_course, roles
from wcfmi.view.server import LiveFeed, Status, ViewServer, finite

__all__ = ["REPLAY_ROWS", "LiveFeed", "Status", "ViewServer", "geometry", "live", "read_course", "replay", "roles"]

REPLAY_ROWS = 100_000
"""Most rows of a recording sent to the page for replay (a longer one is decimated to fit)."""


def _hello(mode: str, found: Mapping[str, str], units: Mapping[str, str], title: str,
           chair: Mapping[str, Any] | None, course: Mapping[str, Any] | None) -> dict[str, Any]:
    return {"type": "hello", "mode": mode, "title": title, "columns": list(found), "names": dict(found),
            "units": {role: units.get(name, "") for role, name in found.items()}, "geometry": geometry(chair),
            "course": course}


def live(names: Sequence[str], units: Sequence[str], *, title: str = "", chair: Mapping[str, Any] | None = None,
         course: Mapping[str, Any] | None = None, status: Sequence[Status] = (), host: str = "127.0.0.1",
         port: int = 0) -> tuple[Stream, ViewServer]:
    """The stream observer of a run with outputs ``names`` (``units``) and the server of its view, not started.

    ``chair``: the chair component's parameter values (its dimensions); ``course`` as :func:`read_course` gives.
    """
    found = roles(names)
    stream = Stream([found[role] for role in found])
    hello = _hello("live", found, dict(zip(names, units, strict=True)), title, chair, course)
    return stream, ViewServer(hello, feed=LiveFeed(stream, list(found), status), host=host, port=port)


def replay(result: Result, *, title: str = "", speed: float = 1.0, course: Mapping[str, Any] | None = None,
           chair: Mapping[str, Any] | None = None, host: str = "127.0.0.1", port: int = 0) -> ViewServer:
    """The server of a page that replays ``result`` (at most :data:`REPLAY_ROWS` rows), not started."""
    found = roles(result.names[1:])
    stride = max(1, -(-len(result) // REPLAY_ROWS))
    hello = _hello("replay", found, result.units, title, chair, course)
    hello["speed"] = float(speed)
    hello["recording"] = {"t": result["time"][::stride].tolist(),
                          "cols": [finite(result[found[role]][::stride].tolist()) for role in found]}
    return ViewServer(hello, host=host, port=port)
