"""The live view's cost: the demo (the ergometer on its native twins, as ``make demo`` runs it) with and without a view.

Side by side in one process, alternating: the run as fast as possible, recorded in memory, without a view; the
same with the view's stream observer and server, a reader connected (a WebSocket client reading every message
in a process of its own, or with ``--browser`` the page in headless chromium) from the first step to the last. The
wall time of ``Execution.run`` only, and the CPU time of the stepping thread (the stream observer's cost, whatever
else the machine runs) and of the process (the server's thread too); medians of ``--repeat`` runs. Issue 14 asks
for the view within 5 %. On a machine with fewer free cores than the run, the server and the reader take theirs
from the run, and the wall time shows it.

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


def run(seconds: float, view: bool, context: Any = None) -> tuple[float, float, float, int]:
    """One run of the demo: wall, stepping-thread CPU and process CPU time [s]; the messages (frames) read."""
    from wcfmi import view as live_view
    from wcfmi.checkout import prepare
    from wcfmi.master import Recorder, open_system

    execution, _ = open_system(SSP, twins=prepare(SSP, native=True)[1])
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
            started, thread, process = time.perf_counter(), time.thread_time(), time.process_time()
            execution.run(seconds, observers=observers)
            wall = time.perf_counter() - started
            thread, process = time.thread_time() - thread, time.process_time() - process
        finally:
            if server is not None:
                server.close()
        return wall, thread, process, stop() if stop is not None else 0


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
    times: dict[bool, list[tuple[float, float, float]]] = {False: [], True: []}
    got = []
    try:
        for _ in range(args.repeat):
            for view in (False, True):
                wall, thread, process, read = run(args.seconds, view, context)
                times[view].append((wall, thread, process))
                if view:
                    got.append(read)
    finally:
        if context is not None and play is not None:
            context.close()
            play.stop()
    median = {view: [statistics.median(column) for column in zip(*rows, strict=True)] for view, rows in times.items()}
    reader = "chromium page" if args.browser else "WebSocket client"
    print(f"demo on native twins, {args.seconds:g} s simulated, median of {args.repeat}, wcfmi {installed_build()}; "
          "wall time, CPU time of the stepping thread, of the process:")
    for view, label in ((False, "without view"), (True, f"--view + {reader}")):
        wall, thread, process = median[view]
        line = (f"  {label:28s} {wall:7.3f} s ({args.seconds / wall:4.1f}x real time)  stepping {thread:6.3f} s  "
                f"process {process:6.3f} s")
        if view:
            ratios = [100 * (a / b - 1) for a, b in zip(median[True], median[False], strict=True)]
            line += (f"   {ratios[0]:+.1f} % / {ratios[1]:+.1f} % / {ratios[2]:+.1f} %; the reader got "
                     f"{statistics.median(got):.0f} {'frames' if args.browser else 'messages'}")
        print(line)


if __name__ == "__main__":
    main()
