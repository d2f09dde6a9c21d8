"""The live view's cost: the demo (the ergometer on its native twins, as ``make demo`` runs it) with and without a view.

Side by side in one process, alternating: the run as fast as possible, recorded in memory, without a view; the
same with the view's stream observer and server, a reader connected (a WebSocket client reading every message
in a process of its own, or with ``--browser`` the page in headless chromium) from the first step to the last. The
wall time of ``Execution.run`` only; medians of ``--repeat`` runs. Issue 14 asks for the view within 5 %.

Usage: ``python bench/bench_view.py [--seconds 10] [--repeat 5] [--browser]``
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from builds import installed_build

SSP = Path(__file__).resolve().parents[1] / "ssp"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


READER = """
import asyncio, sys, aiohttp

async def read(url):
    origin = url.rstrip("/")
    async with aiohttp.ClientSession() as session, session.ws_connect(origin + "/ws", headers={"Origin": origin}) as ws:
        print("connected", flush=True)
        count = 0
        async for _ in ws:
            count += 1
        print(count, flush=True)

asyncio.run(read(sys.argv[1]))
"""
"""A WebSocket client reading every message, in a process of its own as a browser is."""


def websocket_reader(url: str) -> Callable[[], int]:
    """Start :data:`READER` on ``url`` and wait until it is connected; the call waits for its end: messages read."""
    reader = subprocess.Popen([sys.executable, "-c", READER, url], stdout=subprocess.PIPE, text=True)
    assert reader.stdout is not None
    if reader.stdout.readline().strip() != "connected":
        raise RuntimeError(f"the WebSocket reader could not connect to {url}")

    def stop() -> int:
        out, _ = reader.communicate(timeout=30)
        return int(out.split()[-1])

    return stop


def browser_reader(url: str, context: Any) -> Callable[[], int]:
    """The page in headless chromium (it reads the WebSocket itself); the call closes it: frames it drew."""
    page = context.new_page()
    page.goto(url)
    page.wait_for_function("document.querySelector('#connection').textContent === 'live'")

    def stop() -> int:
        page.wait_for_function("document.body.dataset.ended === 'true'", timeout=10_000)
        frames = int(page.eval_on_selector("body", "e => e.dataset.frames"))
        page.close()
        return frames

    return stop


def run(seconds: float, view: bool, context: Any = None) -> tuple[float, int]:
    """Wall time of one run of the demo [s], and the messages (or page frames) the reader got."""
    from wcfmi import view as live_view
    from wcfmi.master import Recorder, open_system

    execution, _ = open_system(SSP, native=True)
    with execution:
        execution.initialize()
        observers: list[Any] = [Recorder()]
        server = stop = None
        if view:
            stream, server = live_view.live(execution.names, execution.units, title="bench")
            server.start()
            observers.append(stream)
            stop = browser_reader(server.url, context) if context is not None else websocket_reader(server.url)
        try:
            started = time.perf_counter()
            execution.run(seconds, observers=observers)
            wall = time.perf_counter() - started
        finally:
            if server is not None:
                server.close()
        return wall, stop() if stop is not None else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time per run [s]")
    parser.add_argument("--repeat", type=int, default=5, help="runs of each kind (median)")
    parser.add_argument("--browser", action="store_true", help="the page in headless chromium as the reader")
    args = parser.parse_args()
    context = play = None
    if args.browser:
        from playwright.sync_api import sync_playwright

        play = sync_playwright().start()
        context = play.chromium.launch_persistent_context(tempfile.mkdtemp(), executable_path="/usr/bin/chromium",
                                                          headless=True, args=CHROMIUM_ARGS,
                                                          bypass_csp=True)  # for its own scripts
    run(1.0, False)  # build the native twins where missing, warm the caches
    walls: dict[bool, list[float]] = {False: [], True: []}
    got = []
    try:
        for _ in range(args.repeat):
            for view in (False, True):
                wall, read = run(args.seconds, view, context)
                walls[view].append(wall)
                if view:
                    got.append(read)
    finally:
        if context is not None and play is not None:
            context.close()
            play.stop()
    plain, viewed = statistics.median(walls[False]), statistics.median(walls[True])
    reader = "chromium page" if args.browser else "WebSocket client"
    print(f"demo on native twins, {args.seconds:g} s simulated, median of {args.repeat}, wcfmi {installed_build()}:")
    print(f"  {'without view':28s} {plain:7.3f} s  {args.seconds / plain:5.1f}x real time")
    print(f"  {'--view + ' + reader:28s} {viewed:7.3f} s  {args.seconds / viewed:5.1f}x real time  "
          f"({100 * (viewed / plain - 1):+.1f} %; reader got {statistics.median(got):.0f} "
          f"{'frames' if args.browser else 'messages'})")


if __name__ == "__main__":
    main()
