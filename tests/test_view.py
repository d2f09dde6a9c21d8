"""The live view (issue 14): the stream observer, the course file, the server's safety rules, a browser that stops
reading, and the page in a real headless browser, live (``wcfmi run --view``) and in replay (``wcfmi view``).

Issue 14's acceptance criteria quoted where they are checked: "with a browser that stops reading, the run
completes with all samples recorded"; "Tests for the safety rules (a request outside the served folder, a
WebSocket from another origin)"; "start wcfmi run --view on the ergometer for a few seconds, load the page, see
the chair move (its drawn pose changes and matches the run's recorded pose at the displayed time), take a
screenshot; the same for replay".
"""

from __future__ import annotations

import base64
import json
import logging
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from conftest import REPO, in_ci, needs
from wcfmi.errors import InputError
from wcfmi.master.observers import Recorder, Stream
from wcfmi.results import Result
from wcfmi.view import live, read_course, replay, roles

ERGOMETER_NAMES = ["user.M_L", "user.M_R", "biofeedback.M_BF_L", "biofeedback.M_BF_R", "chair.omega_L",
                   "chair.omega_R", "chair.x", "chair.y", "chair.psi", "caster.phi_L", "caster.phi_R",
                   "plant.omega_L", "plant.omega_R", "plant.tau_m_L", "plant.tau_m_R"]
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


# --- the stream observer and what the page shows ---------------------------------------------------------------


def test_stream_keeps_every_point_in_order_and_counts_what_a_full_ring_drops() -> None:
    stream = Stream(["b"], capacity=4)
    stream.start(["a", "b"], ["1", "m"], 10)
    assert stream.units == ("m",)
    values = np.zeros(2)
    for k in range(3):
        values[:] = (k, 10 * k)
        stream.observe(k, 0.1 * k, values)  # the array is reused by the master: the stream must copy
    assert stream.take().tolist() == [[0.0, 0.0], [0.1, 10.0], [0.2, 20.0]]
    for k in range(3, 10):
        values[:] = (k, 10 * k)
        stream.observe(k, 0.1 * k, values)
    assert stream.take()[:, 1].tolist() == [60.0, 70.0, 80.0, 90.0]  # the newest four
    assert stream.dropped == 3 and stream.take().shape == (0, 2)
    stream.close()
    assert stream.closed


def test_stream_takes_a_c_loops_blocks_between_single_points_in_order() -> None:
    stream = Stream(["b"])
    stream.start(["a", "b"], ["1", "m"], 10)
    stream.observe(0, 0.0, np.array([0.0, 0.5]))
    block = np.array([[1.0, 1.5], [2.0, 2.5], [3.0, 3.5]])
    stream.observe_block(1, np.array([0.1, 0.2, 0.3]), block)
    block[:] = -1  # the C loop reuses its rows: the stream must copy
    stream.observe(4, 0.4, np.array([4.0, 4.5]))
    assert stream.take().tolist() == [[0.0, 0.5], [0.1, 1.5], [0.2, 2.5], [0.3, 3.5], [0.4, 4.5]]
    assert stream.appended == stream.taken == 5 and stream.dropped == 0


def test_a_frame_carries_every_point_up_to_its_cap_then_every_kth_and_the_newest() -> None:
    from wcfmi.view.server import FRAME_ROWS, LiveFeed

    def unpack(frame: bytes) -> tuple[dict[str, object], np.ndarray]:
        (size,) = struct.unpack("<I", frame[:4])
        return json.loads(frame[4:4 + size]), np.frombuffer(frame[4 + size:]).reshape(-1, 2)

    stream = Stream(["b"])
    stream.start(["a", "b"], ["1", "m"], 10)
    feed = LiveFeed(stream, ["x"])
    for n in (FRAME_ROWS, 3 * FRAME_ROWS + 7):
        t = np.arange(n) * 1e-3
        stream.observe_block(0, t, np.column_stack([t, 10 * t]))
        frame = feed.frame()
        assert frame is not None
        header, rows = unpack(frame)
        assert header["points"] == n and header["rows"] == len(rows) <= FRAME_ROWS
        assert rows[-1].tolist() == [t[-1], 10 * t[-1]]  # the newest point always
        stride = -(-n // FRAME_ROWS)
        assert rows[:, 0].tolist() == t[::-1][::stride][::-1].tolist()  # every point at real time, else every k-th


def test_roles_find_the_ergometer_variables_whatever_else_is_there() -> None:
    found = roles([*ERGOMETER_NAMES, "compensator.omega_cmd_L", "chair.v"])
    assert found["x"] == "chair.x" and found["psi"] == "chair.psi"
    assert found["omega_ref_L"] == "chair.omega_L" and found["omega_L"] == "plant.omega_L"
    assert found["phi_R"] == "caster.phi_R" and found["M_BF_L"] == "biofeedback.M_BF_L"
    assert found["M_L"] == "user.M_L"
    assert roles(["car.x", "car.y", "car.psi"]) == {"x": "car.x", "y": "car.y", "psi": "car.psi"}
    assert "x" not in roles(["a.x", "b.y", "b.psi"])  # a pose is one component's


def test_the_example_slalom_reads_and_malformed_courses_are_one_line(tmp_path: Path) -> None:
    course = read_course(REPO / "examples" / "slalom.json")
    assert len(course["cones"]) == 5 and course["cone_radius"] == 0.12
    cones = np.array(course["cones"])
    path = np.array(course["path"])
    for cx, _ in cones:  # the target path passes each cone on alternate sides, 0.6 m off
        assert abs(np.interp(cx, path[:, 0], path[:, 1])) == pytest.approx(0.6, abs=1e-3)
    bad = tmp_path / "bad.json"
    for text, words in (("{", "not a JSON file"), ('{"format": "other"}', "'format' = 'other'"),
                        ('{"format": "wcfmi-course/1", "cones": [[1, "a"]]}', "cones[0] = [1, 'a']"),
                        ('{"format": "wcfmi-course/1", "cone_radius": -1}', "cone_radius = -1"),
                        ('{"format": "wcfmi-course/1", "gates": []}', "unknown keys ['gates']")):
        bad.write_text(text)
        with pytest.raises(InputError, match=r"bad\.json") as err:
            read_course(bad)
        assert words in str(err.value) and "\n" not in str(err.value)


# --- the server: safety rules -------------------------------------------------------------------------------


def _small_result() -> Result:
    t = np.arange(0.0, 1.0, 0.01)
    return Result.from_rows(t, ["chair.x", "chair.y", "chair.psi"], np.column_stack([t, 0 * t, 0.1 * t]),
                            ["m", "m", "rad"])


@pytest.fixture
def server() -> Iterator[object]:
    needs("aiohttp")
    with replay(_small_result(), title="small") as served:
        yield served


def _raw(port: int, request: bytes) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(request)
        chunks = []
        while chunk := sock.recv(65536):
            chunks.append(chunk)
            if b"\r\n\r\n" in b"".join(chunks) and request.startswith(b"GET /ws"):
                break  # a WebSocket stays open: its status line is enough
        return b"".join(chunks)


def _get(port: int, path: str, host: str | None = None) -> tuple[int, bytes]:
    host = host or f"127.0.0.1:{port}"
    answer = _raw(port, f"GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n".encode())
    head, _, body = answer.partition(b"\r\n\r\n")
    return int(head.split()[1]), body


def _handshake(port: int, origin: str | None, host: str | None = None) -> bytes:
    key = base64.b64encode(os.urandom(16)).decode()
    lines = ["GET /ws HTTP/1.1", f"Host: {host or f'127.0.0.1:{port}'}", "Upgrade: websocket",
             "Connection: Upgrade", f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13"]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    return _raw(port, ("\r\n".join(lines) + "\r\n\r\n").encode())


def test_the_server_serves_its_page_and_nothing_outside_its_folder(server: object) -> None:
    port = server.port  # type: ignore[attr-defined]
    assert server.host == "127.0.0.1"  # type: ignore[attr-defined]  # safe by default: this machine only
    status, body = _get(port, "/")
    assert status == 200 and b"/static/view.js" in body
    assert _get(port, "/static/view.js")[0] == 200
    secret = Path(tempfile.gettempdir()) / "wcfmi-view-secret.txt"  # a file beside, outside the folder
    secret.write_text("secret")
    try:
        for path in ("/static/../../../../../../etc/passwd", "/static/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
                     "/static/..%2f..%2f..%2f..%2f..%2fetc%2fpasswd", "/static/%252e%252e/etc/passwd",
                     "/../../../../etc/passwd", "/static/..\\..\\..\\etc\\passwd", "/etc/passwd",
                     f"/static/{'../' * 12}{secret.relative_to('/')}", "/static/", "/static", "/ws/../etc/passwd",
                     "//etc/passwd", "/static//etc/passwd"):
            status, body = _get(port, path)
            assert status in (400, 403, 404), (path, status)
            assert b"root:" not in body and b"secret" not in body, path
    finally:
        secret.unlink()


def test_a_websocket_from_another_origin_or_host_is_refused(server: object) -> None:
    port = server.port  # type: ignore[attr-defined]
    same = _handshake(port, f"http://127.0.0.1:{port}")
    assert same.startswith(b"HTTP/1.1 101"), same[:80]
    for origin in ("http://evil.example", f"http://localhost.evil.example:{port}", f"https://127.0.0.1:{port}",
                   "null", None):
        answer = _handshake(port, origin)
        assert answer.startswith(b"HTTP/1.1 403"), (origin, answer[:80])
    # DNS rebinding: a page of evil.example resolved to 127.0.0.1 is same-origin with itself, not with us
    rebound = _handshake(port, f"http://evil.example:{port}", host=f"evil.example:{port}")
    assert rebound.startswith(b"HTTP/1.1 403")
    assert _get(port, "/", host=f"evil.example:{port}")[0] == 403


def test_a_port_in_use_is_one_line() -> None:
    needs("aiohttp")
    from wcfmi.errors import ViewError

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ViewError, match=f"--view-port {port}: cannot listen there"):
            replay(_small_result(), port=port).start()


# --- a browser that stops reading ------------------------------------------------------------------------------


def test_a_client_that_stops_reading_loses_frames_never_a_recorded_sample() -> None:
    """Issue 14: "with a browser that stops reading, the run completes with all samples recorded"."""
    needs("aiohttp")
    names = ERGOMETER_NAMES
    stream, server = live(names, ["1"] * len(names))
    server.start()
    recorder = Recorder()
    steps = 400_000  # at most: the loop goes on until the browser has lost frames (a full socket, a full queue)
    recorder.start(names, ["1"] * len(names), steps)
    stream.start(names, ["1"] * len(names), steps)
    port = server.port
    with socket.socket() as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # a small window, then never read
        sock.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        sock.sendall((f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nOrigin: http://127.0.0.1:{port}\r\n"
                      f"Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                      "Sec-WebSocket-Version: 13\r\n\r\n").encode())
        assert sock.recv(12) == b"HTTP/1.1 101"
        values = np.zeros(len(names))
        digits = np.arange(len(names)) * 0.123456789
        k = 0
        while k <= steps and not (k > 50_000 and server.frames_dropped > 0):
            values[:] = k + digits  # a run's loop: the observers, then a step (here: 20 µs of "work")
            recorder.observe(k, k * 1e-3, values)
            stream.observe(k, k * 1e-3, values)
            until = time.perf_counter() + 20e-6
            while time.perf_counter() < until:
                pass
            k += 1
        stream.close()
        closing = time.perf_counter()
        server.close()
        closed = time.perf_counter() - closing
    result = recorder.result()
    assert len(result) == k and np.array_equal(result["chair.x"], np.arange(float(k)) + digits[names.index("chair.x")])
    assert server.frames_dropped > 0  # the browser lost frames ...
    assert stream.dropped == 0  # ... the stream (drained by the server, not the browser) lost nothing
    assert closed < 5.0  # stopping does not wait for the browser


# --- in a real browser ---------------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _wcfmi(*args: str, cache: Path) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"), WCFMI_CACHE=str(cache), PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "wcfmi.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)


def _url(process: subprocess.Popen[str], lines: list[str]) -> str:
    assert process.stdout is not None
    for line in process.stdout:
        lines.append(line)
        if line.startswith("view: "):
            threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True).start()  # type: ignore[arg-type]
            return line.split()[1]
    raise AssertionError(f"no view address in: {''.join(lines)}")


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    needs("aiohttp", "playwright")
    if not CHROMIUM.is_file():
        if in_ci():
            pytest.fail(f"CI installs Debian's chromium (.ci/run), yet {CHROMIUM} is missing", pytrace=False)
        pytest.skip(f"no {CHROMIUM} (Debian: apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as play, tempfile.TemporaryDirectory() as profile:
        context = play.chromium.launch_persistent_context(profile, executable_path=str(CHROMIUM), headless=True,
                                                          args=CHROMIUM_ARGS, viewport={"width": 1200, "height": 700},
                                                          bypass_csp=True)  # for the test's own scripts
        yield context
        context.close()


RATE = """async () => {
    const read = () => [performance.now(), Number(document.querySelector('#pose').dataset.t)];
    const a = read();
    await new Promise((done) => setTimeout(done, 800));
    const b = read();
    return (b[1] - a[1]) / ((b[0] - a[0]) / 1000);
}"""
"""The replay's speed as the page measures it: simulated seconds shown per second of its own clock."""


def _pose(page: object) -> dict[str, float]:
    data = page.eval_on_selector("#pose", "e => ({...e.dataset})")  # type: ignore[attr-defined]
    return {k: float(v) for k, v in data.items() if v != ""}


def _matches(pose: dict[str, float], recorded: Result) -> int:
    """The recorded row at the drawn time; the drawn pose must be that row's."""
    i = int(np.argmin(np.abs(recorded["time"] - pose["t"])))
    assert recorded["time"][i] == pytest.approx(pose["t"], abs=1e-9)
    for axis in ("x", "y", "psi"):
        assert pose[axis] == pytest.approx(recorded[f"chair.{axis}"][i], rel=1e-12, abs=1e-12), axis
    return i


@pytest.fixture(scope="module")
def live_run(browser: object, ssp_dir: Path, fmu_cache: Path, tmp_path_factory: pytest.TempPathFactory
             ) -> tuple[Path, Path]:
    """``wcfmi run --view`` on the ergometer for 4 s in real time, watched by the browser: the results file."""
    folder = tmp_path_factory.mktemp("live")
    out = folder / "run.csv"
    process = _wcfmi("run", str(ssp_dir), "--in-process", "--stop-time", "4", "--real-time", "1", "--view",
                     "--output", str(out), "--course", str(REPO / "examples" / "slalom.json"), cache=fmu_cache)
    lines: list[str] = []
    try:
        url = _url(process, lines)
        page = browser.new_page()  # type: ignore[attr-defined]
        errors: list[str] = []
        page.on("pageerror", lambda err: errors.append(str(err)))
        page.goto(url)
        page.wait_for_function("document.querySelector('#pose').dataset.t !== ''", timeout=20_000)
        first = _pose(page)
        page.wait_for_function(f"Number(document.querySelector('#pose').dataset.t) > {first['t'] + 0.5}",
                               timeout=20_000)
        second = _pose(page)
        page.screenshot(path=str(folder / "live.png"))
        assert process.wait(60) == 0, "".join(lines)
        page.wait_for_function("document.body.dataset.ended === 'true'", timeout=10_000)
        last = _pose(page)
        state = page.inner_text("#state")
        page.close()
    finally:
        process.kill()
        process.wait()
    assert not errors
    recorded = Result.from_csv(out)
    assert second["x"] > first["x"] + 0.1  # the chair moves on the page ...
    _matches(first, recorded)  # ... at the run's recorded pose, at the time the page shows
    _matches(second, recorded)
    assert _matches(last, recorded) == len(recorded) - 1  # the last frame is the run's last point
    assert "real-time factor" in state and "overruns" in state
    assert (folder / "live.png").stat().st_size > 10_000
    return out, folder


def test_the_page_shows_the_chair_move_at_the_recorded_pose_during_a_run(live_run: tuple[Path, Path]) -> None:
    """Issue 14: "start wcfmi run --view on the ergometer ..., see the chair move ..., take a screenshot"."""
    out, folder = live_run
    assert out.is_file() and (folder / "live.png").is_file()


def test_the_replay_plays_and_seeks_at_the_recorded_pose(browser: object, live_run: tuple[Path, Path],
                                                         fmu_cache: Path) -> None:
    """Issue 14: "... the same for replay" (1×, faster or slower, a time slider)."""
    out, folder = live_run
    recorded = Result.from_csv(out)
    process = _wcfmi("view", str(out), "--speed", "0.5", cache=fmu_cache)
    lines: list[str] = []
    try:
        page = browser.new_page()  # type: ignore[attr-defined]
        page.goto(_url(process, lines))
        page.wait_for_function("Number(document.querySelector('#pose').dataset.t) > 0.2", timeout=20_000)
        _matches(_pose(page), recorded)
        assert page.evaluate(RATE) == pytest.approx(0.5, rel=0.25)  # slower than real time, as asked
        _matches(_pose(page), recorded)
        assert page.inner_text("#play") == "pause"  # playing (the end is 6 s of wall clock away)
        page.click("#play")  # pause, then seek with the slider to row 1234
        page.eval_on_selector("#slider", "e => { e.value = '1234'; e.dispatchEvent(new Event('input')); }")
        at = repr(float(recorded["time"][1234]))  # JavaScript's String and Python's repr: the same shortest digits
        page.wait_for_function(f"document.querySelector('#pose').dataset.t === '{at}'", timeout=10_000)
        assert _matches(_pose(page), recorded) == 1234
        time.sleep(0.3)
        assert _pose(page)["t"] == float(at)  # paused
        page.select_option("#speed", "2")
        page.click("#play")
        assert page.evaluate(RATE) == pytest.approx(2.0, rel=0.25)  # faster
        _matches(_pose(page), recorded)
        page.screenshot(path=str(folder / "replay.png"))
        page.close()
        process.send_signal(signal.SIGINT)  # the replay serves until Ctrl-C
        assert process.wait(20) == 0, "".join(lines)
    finally:
        process.kill()
        process.wait()
    assert (folder / "replay.png").stat().st_size > 10_000


def test_the_view_stops_with_a_run_ended_by_sigterm(ssp_dir: Path, fmu_cache: Path) -> None:
    """Issue 14: "stops with the run" (here a run stopped by SIGTERM, between two steps)."""
    needs("aiohttp")
    process = _wcfmi("run", str(ssp_dir), "--in-process", "--stop-time", "60", "--real-time", "1", "--view",
                     cache=fmu_cache)
    lines: list[str] = []
    try:
        url = _url(process, lines)
        port = int(url.rsplit(":", 1)[1].strip("/"))
        assert _get(port, "/")[0] == 200
        time.sleep(1.0)
        process.send_signal(signal.SIGTERM)
        assert process.wait(30) == 143, "".join(lines)
    finally:
        process.kill()
        process.wait()
    with pytest.raises(OSError):  # nothing listens there any more
        socket.create_connection(("127.0.0.1", port), timeout=2).close()


def test_run_view_errors_are_one_line(ssp_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    needs("aiohttp")
    from wcfmi import cli

    bad = tmp_path / "course.json"
    bad.write_text(json.dumps({"format": "wcfmi-course/1", "path": [[0, 1, 2]]}))
    out = tmp_path / "run.csv"
    assert cli.main(["run", str(ssp_dir), "--in-process", "--stop-time", "0.01", "--real-time", "--view", "--course",
                     str(bad), "--output", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "course.json: 'path' must be a list of [x, y] points" in err[0]
    assert not out.exists()  # nothing written
    assert cli.main(["view", str(tmp_path / "missing.csv")]) == 2
    assert "missing.csv: no such file" in capsys.readouterr().err


def test_the_drive_supervisor_state_the_page_shows() -> None:
    needs("can", "canopen")
    from types import SimpleNamespace

    from wcfmi.drive.component import DriveComponent
    from wcfmi.drive.feedback import DriveOutputs

    client = SimpleNamespace(feedback=DriveOutputs(statusword_L=0x0027, statusword_R=0x0008), misses=3, clamped=1)
    status = DriveComponent("plant", client).live_status()  # type: ignore[arg-type]
    assert status == {"drive": "OPERATION_ENABLED / FAULT", "deadline misses": 3, "clamped": 1}


def test_a_page_that_leaves_while_connecting_is_no_error(caplog: pytest.LogCaptureFixture) -> None:
    """Was ``ERROR aiohttp.server: Error handling request ... ClientConnectionResetError: Cannot write to closing
    transport`` in the terminal whenever a page disconnected while connecting (a reload, a closed tab)."""
    needs("aiohttp")
    t = np.arange(0.0, 200.0, 0.001)  # a long replay: its hello takes a while to write
    big = Result.from_rows(t, ["chair.x", "chair.y", "chair.psi"], np.column_stack([t, 0 * t, 0.1 * t]),
                           ["m", "m", "rad"])
    caplog.set_level(logging.DEBUG)
    with replay(big, title="big") as served:
        port = served.port
        for k in range(20):
            sock = socket.create_connection(("127.0.0.1", port), timeout=5)
            key = base64.b64encode(os.urandom(16)).decode()
            sock.sendall((f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nOrigin: http://127.0.0.1:{port}\r\n"
                          f"Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                          "Sec-WebSocket-Version: 13\r\n\r\n").encode())
            if k % 2:  # a reset; else a plain close: a browser leaving before the upgrade is answered
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            sock.close()
        time.sleep(0.5)
        assert _get(port, "/")[0] == 200  # it serves on
    loud = [f"{r.name}: {r.getMessage()}" for r in caplog.records if r.levelno >= logging.WARNING]
    assert not loud, loud


def test_the_page_draws_the_tracking_error_with_the_sign_and_name_of_the_plot() -> None:
    """ω_wheel − ω* in the plot, the summary and the study; the page drew ω* − ω."""
    import re
    import shutil

    from wcfmi.view.server import STATIC

    assert 'data-title="tracking error ω_wheel − ω* [rad/s]"' in (STATIC / "index.html").read_text(encoding="utf-8")
    node = shutil.which("node")
    if node is None:
        pytest.skip("the page's script is run by node, which is not installed")
    source = (STATIC / "view.js").read_text(encoding="utf-8")
    functions = [re.search(rf"^function {name}\(.*?^}}$", source, re.M | re.S) for name in ("value", "series")]
    script = ("const view = {index: {omega_ref_L: 0, omega_L: 1}, cols: [[2.0, 3.0], [2.25, 2.5]]};\n"
              + "\n".join(f[0] for f in functions if f)
              + "\nconsole.log(JSON.stringify([series('error_L', 0), series('error_L', 1), series('error_R', 0)]));")
    out = subprocess.run([node, "-e", script], capture_output=True, text=True, timeout=30, check=True).stdout
    assert json.loads(out) == [2.25 - 2.0, 2.5 - 3.0, None]  # the plant's ω (omega_L) minus the chair's ω*
