"""The live view's web server: one page, its static files and a WebSocket, on aiohttp in a background thread.

The server runs its own asyncio loop in a daemon thread, so the stepping loop only ever appends to a
:class:`~wcfmi.master.observers.Stream`. Every ``1 / fps`` s the thread drains the stream into one *frame*
(every point since the last frame, for the strips; the last one is the pose the scene draws) and puts it in
each browser's bounded queue: a browser that does not keep up loses frames (counted), never the run's samples.
In a paced run the thread is a background one (:func:`wcfmi.pacing.idle_turn`): each frame is built while the
cycle sleeps, at a real-time priority below the threads the cycle waits for.

Messages: ``hello`` first (JSON: mode, columns and their names and units, the chair's geometry, the course, the
trail so far; in replay the whole ``recording``), then binary frames (:func:`pack`: ``t``, ``state`` and the
rows) and ``end`` (JSON).

Safe by default: it listens on 127.0.0.1; a WebSocket whose ``Origin`` is not the page's own is refused (403);
on a loopback address a request whose ``Host`` is not that address is refused too (DNS rebinding); it serves
``static/`` (no folder listing, no symbolic links out) and nothing else; it stops with the run.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import json
import logging
import math
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import ViewError
from wcfmi.master.observers import Stream
from wcfmi.pacing import idle_turn

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "static"
"""The only folder the server serves files from."""

FPS = 30.0
"""Frames per second sent to the page (the scene's rate; the strips get every point, in batches)."""

QUEUE_FRAMES = 30
"""Frames a browser may be behind before its newest ones are dropped (1 s at :data:`FPS`)."""

FRAME_ROWS = 1000
"""Points a frame carries at most: up to 30× real time at 1 kHz every point reaches the strips; a faster run
sends every k-th one (its newest always), which is all a strip of 10 s can draw (the results keep them all)."""

TRAIL = 20_000
"""Points of the path kept for a browser that connects during the run (one per frame)."""

Status = Callable[[], Mapping[str, Any]]
"""A source of run-state entries shown on the page (e.g. the pacer's overruns, the drive's state)."""


def pack(header: Mapping[str, Any], rows: NDArray[np.float64]) -> bytes:
    """A binary frame of ``header`` and ``rows`` (time, then one column per role).

    The header's length (uint32, little-endian), the header as JSON padded with spaces to a multiple of 8
    bytes, then the rows as little-endian float64, row by row. Binary, not JSON: formatting every sample as
    decimal text cost the server's thread 0.4 s of CPU per 10 000 rows; the array's bytes cost next to nothing
    and keep every value exact.
    """
    text = json.dumps(header).encode()
    text += b" " * (-(4 + len(text)) % 8)
    return struct.pack("<I", len(text)) + text + np.ascontiguousarray(rows, dtype="<f8").tobytes()


def finite(values: list[Any]) -> list[Any]:
    """JSON has no NaN: non-finite values as ``null``."""
    return [v if isinstance(v, str) or math.isfinite(v) else None for v in values]


class LiveFeed:
    """Frames of a running :class:`Stream` (called in the server's thread).

    Parameters
    ----------
    stream
        The run's stream observer, selecting the variables of ``columns``.
    columns
        Role of each streamed variable (:data:`wcfmi.view.scene.ROLES`), in the stream's order.
    status
        Run-state sources, called at every frame.
    """

    def __init__(self, stream: Stream, columns: Sequence[str], status: Sequence[Status] = ()) -> None:
        self.stream = stream
        self.columns = tuple(columns)
        self.status = tuple(status)
        self.trail: deque[tuple[float, float, float]] = deque(maxlen=TRAIL)
        self._pose = [self.columns.index(c) if c in self.columns else None for c in ("x", "y")]
        self._clock: deque[tuple[float, float]] = deque()
        self.ended = False

    def frame(self) -> bytes | None:
        """The frame of every point since the last call (:func:`pack`), or ``None`` if none came."""
        closed = self.stream.closed  # read first: a point appended after it is still taken below
        rows = self.stream.take()
        if not len(rows):
            self.ended = closed
            return None
        points = len(rows)
        if points > FRAME_ROWS:
            rows = rows[::-1][:: -(-points // FRAME_ROWS)][::-1]
        last = rows[-1]
        ix, iy = self._pose
        if ix is not None and iy is not None:
            self.trail.append((float(last[0]), float(last[1 + ix]), float(last[1 + iy])))
        return pack({"type": "frame", "t": float(last[0]), "rows": len(rows), "points": points,
                     "state": self.state(float(last[0]))}, rows)

    def state(self, t: float) -> dict[str, Any]:
        """Simulated time, real-time factor over the last second, samples dropped, and the status sources."""
        now = time.perf_counter()
        clock = self._clock
        clock.append((now, t))
        while len(clock) > 2 and now - clock[1][0] >= 1.0:
            clock.popleft()
        wall = now - clock[0][0]
        state: dict[str, Any] = {"time": t, "real-time factor": (t - clock[0][1]) / wall if wall > 0 else None,
                                 "samples dropped": self.stream.dropped}
        for source in self.status:
            state.update(source())
        return state


class ViewServer:
    """The page and its WebSocket, served from a background thread (a context manager; :meth:`close` stops it).

    Parameters
    ----------
    hello
        The first message to every browser (module docstring); ``trail`` is added for a live feed.
    feed
        The live run's frames; ``None`` for a replay (everything is in ``hello``).
    host, port
        Where to listen (port 0: a free port; :attr:`url` says which).
    fps
        Frames per second.
    """

    def __init__(self, hello: Mapping[str, Any], *, feed: LiveFeed | None = None, host: str = "127.0.0.1",
                 port: int = 0, fps: float = FPS) -> None:
        self.hello = dict(hello)
        self.feed = feed
        self.host, self.port, self.fps = host, int(port), float(fps)
        self.frames_dropped = 0
        self._clients: dict[Any, asyncio.Queue[str | bytes | None]] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._runner: Any = None
        self._pump: asyncio.Task[None] | None = None
        self._hosts: set[str] = set()

    # --- life cycle, called from the caller's thread -------------------------------------------------------

    def __enter__(self) -> ViewServer:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.close()

    @property
    def url(self) -> str:
        """The page's address."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def start(self) -> ViewServer:
        """Listen, and serve from a daemon thread; raise :class:`~wcfmi.errors.ViewError` if it cannot listen."""
        loop = asyncio.new_event_loop()
        started: list[BaseException | None] = []
        ready = threading.Event()

        def serve() -> None:
            asyncio.set_event_loop(loop)
            try:
                loop.run_until_complete(self._open())
                started.append(None)
            except BaseException as err:  # reported in the caller's thread
                started.append(err)
            ready.set()
            if started[0] is None:
                loop.run_forever()
            loop.run_until_complete(loop.shutdown_asyncgens())
            loop.close()

        self._loop = loop
        self._thread = threading.Thread(target=serve, name="wcfmi-view", daemon=True)
        self._turn = idle_turn(self._thread)
        self._thread.start()
        self._turn.native_id = self._thread.native_id
        ready.wait()
        if started[0] is not None:
            self._thread.join()
            self._loop = None
            err = started[0]
            if not isinstance(err, OSError):
                raise err
            reason = err.strerror or str(err)
            raise ViewError(f"--view-host {self.host} --view-port {self.port}: cannot listen there ({reason}); "
                            "give another port (0: any free one)") from err
        return self

    def close(self, timeout: float = 3.0) -> None:
        """Send what the run left in the stream and ``end``, close every connection and stop (idempotent)."""
        loop, self._loop = self._loop, None
        if loop is None or self._thread is None:
            return
        try:
            asyncio.run_coroutine_threadsafe(self._shutdown(timeout), loop).result(timeout + 2.0)
        except Exception as err:  # the server must never fail the run; say why it did not stop cleanly
            log.warning("live view: stopped uncleanly: %r", err)
        loop.call_soon_threadsafe(loop.stop)
        self._thread.join(timeout)
        self._turn.close()

    # --- inside the server's loop ---------------------------------------------------------------------------

    async def _open(self) -> None:
        from aiohttp import web

        @web.middleware
        async def guard(request: Any, handler: Any) -> Any:
            return await self._guard(request, handler)

        app = web.Application(middlewares=[guard])
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._websocket)
        app.router.add_static("/static/", STATIC, follow_symlinks=False, show_index=False)
        app.on_response_prepare.append(self._headers)
        self._runner = web.AppRunner(app, handle_signals=False, access_log=None, shutdown_timeout=1.0)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        await site.start()
        self.port = int(self._runner.addresses[0][1])
        host = f"[{self.host}]" if ":" in self.host else self.host
        self._hosts = {f"{host}:{self.port}"}
        if _loopback(self.host):
            self._hosts |= {f"{h}:{self.port}" for h in ("localhost", "127.0.0.1", "[::1]")}
        elif _wildcard(self.host):
            self._hosts = set()  # any name of this machine: only same-origin is checked
        if self.feed is not None:
            self._pump = asyncio.get_running_loop().create_task(self._frames(self.feed))

    @staticmethod
    async def _headers(request: Any, response: Any) -> None:
        response.headers["Content-Security-Policy"] = ("default-src 'self'; connect-src 'self'; img-src 'self' "
                                                       "data:; frame-ancestors 'none'")
        response.headers["X-Content-Type-Options"] = "nosniff"
        response.headers["Cache-Control"] = "no-store"

    async def _guard(self, request: Any, handler: Any) -> Any:
        from aiohttp import web

        if self._hosts and request.host not in self._hosts:
            raise web.HTTPForbidden(text=f"Host {request.host!r} is not this server's ({sorted(self._hosts)})\n")
        return await handler(request)

    async def _index(self, request: Any) -> Any:
        from aiohttp import web

        return web.FileResponse(STATIC / "index.html")

    async def _websocket(self, request: Any) -> Any:
        from aiohttp import web

        origin = request.headers.get("Origin")
        if origin != f"http://{request.host}":
            raise web.HTTPForbidden(text=f"Origin {origin!r} is not this page's (http://{request.host}): refused\n")
        ws = web.WebSocketResponse(max_msg_size=1 << 16)
        hello = dict(self.hello)
        if self.feed is not None:
            hello["trail"] = list(self.feed.trail)
        queue: asyncio.Queue[str | bytes | None] = asyncio.Queue(maxsize=QUEUE_FRAMES)
        try:
            await ws.prepare(request)
            await ws.send_str(json.dumps(hello))
        except ConnectionError:  # the page left while connecting (reloaded, closed): nothing to report
            log.debug("live view: a page left while connecting")
            return ws if ws.prepared else web.Response(status=499)  # nginx's "client closed request"; unsent
        self._clients[ws] = queue
        sender = asyncio.get_running_loop().create_task(self._send(ws, queue))
        try:
            async for _ in ws:  # the page sends nothing the server needs; reading sees it close
                pass
        finally:
            self._clients.pop(ws, None)
            sender.cancel()
        return ws

    @staticmethod
    async def _send(ws: Any, queue: asyncio.Queue[str | bytes | None]) -> None:
        try:
            while (message := await queue.get()) is not None:
                await (ws.send_bytes(message) if isinstance(message, bytes) else ws.send_str(message))
            await ws.close()
        except ConnectionError:  # the page left: its reader in _websocket ends too
            log.debug("live view: a page left")

    def _broadcast(self, message: Mapping[str, Any] | bytes | None) -> None:
        text = message if message is None or isinstance(message, bytes) else json.dumps(message)
        for queue in self._clients.values():
            try:
                queue.put_nowait(text)
            except asyncio.QueueFull:
                if text is None:  # the end must get through: make room
                    queue.get_nowait()
                    queue.put_nowait(None)
                else:
                    self.frames_dropped += 1

    async def _frames(self, feed: LiveFeed) -> None:
        while not feed.ended:
            self._turn.wait()  # a paced run's sleep: the frame is built while the cycle does not need the GIL
            frame = feed.frame()
            if frame is not None:
                self._broadcast(frame)
            await asyncio.sleep(1.0 / self.fps)
        self._broadcast({"type": "end", "state": feed.state(feed.trail[-1][0] if feed.trail else 0.0)})

    async def _shutdown(self, timeout: float) -> None:
        if self._pump is not None:
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(asyncio.shield(self._pump), timeout / 3)
            self._pump.cancel()
        self._broadcast(None)  # each sender sends what it holds, then closes
        deadline = time.monotonic() + timeout / 3
        while self._clients and time.monotonic() < deadline:
            await asyncio.sleep(0.02)
        if self._runner is not None:
            await self._runner.cleanup()  # closes what is left (a browser that stopped reading)


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _wildcard(host: str) -> bool:
    return host in ("", "0.0.0.0", "::")
