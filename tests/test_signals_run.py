"""SIGINT and SIGTERM sent to a running ``wcfmi run`` at random moments: the run ends between two steps.

Each case launches ``python -m wcfmi.cli run`` on the ergometer (its FMUs through their pythonfmu binaries, or
with the simulated CAN drive as the plant), waits for the line it prints just before initializing, then sends
the signal after a random delay (seeded). A KeyboardInterrupt inside a pythonfmu binary's doStep was a Fatal
error there and crashed the process (issue 11: 4 segfaults in 8 Ctrl-C); now the handler only sets a flag.
"""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wcfmi.results import Result

REPO = Path(__file__).resolve().parents[1]
H = 1e-3
CASES = [(signal.SIGINT if k % 2 == 0 else signal.SIGTERM, k % 5 == 4) for k in range(20)]
"""20 signals, alternating SIGINT and SIGTERM; every fifth run with the simulated drive as the plant."""
STOPPED = re.compile(r"^stopped by (SIGINT|SIGTERM) at t = (\S+) s \((\d+) steps\); results in (.+)$", re.M)


def test_the_handler_sets_the_stop_event_and_raises_nothing() -> None:
    """In-process: SIGINT and SIGTERM set the event (no KeyboardInterrupt); the handlers are put back after."""
    from wcfmi.cli.run import StopSignals

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    for signum in (signal.SIGINT, signal.SIGTERM):
        with StopSignals() as signals:
            os.kill(os.getpid(), signum)
            assert signals.event.wait(5.0)
            assert signals.exit_code == 128 + signum and signals.name == signal.Signals(signum).name
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_a_stop_event_ends_the_run_between_two_steps_with_the_point_reached_recorded() -> None:
    """The loop checks the event once per step; here a manipulator sets it during step 37."""
    import threading

    from wcfmi.master import Execution, ModelComponent, Recorder
    from wcfmi.models.motor import MotorPlant

    stop = threading.Event()

    class SetAt:
        ahead = False  # asked at each step, as it comes

        def names(self) -> tuple[str, ...]:
            return ()

        def values(self, k: int, t: float) -> dict[str, float]:
            if k == 37:
                stop.set()
            return {}

    recorder = Recorder()
    with Execution([ModelComponent("plant", MotorPlant())], [], step=H) as execution:
        info = execution.run(1.0, observers=[recorder], manipulators=[SetAt()], stop=stop)
    assert info.steps == 38 and info.end_time == pytest.approx(38 * H)
    np.testing.assert_allclose(recorder.result()["time"], np.arange(39) * H, rtol=0, atol=1e-12)


def _run_and_signal(ssp_dir: Path, out: Path, signum: int, drive: bool, delay: float,
                    tmp: Path) -> tuple[int, str, str]:
    env = {**os.environ, "TMPDIR": str(tmp),  # the run's temporary folders go there: checked empty after
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO / "src"), os.environ.get("PYTHONPATH")]))}
    command = [sys.executable, "-m", "wcfmi.cli", "run", str(ssp_dir), "--stop-time", "120", "--output", str(out)]
    if drive:
        command += ["--plant", "can", "--simulated-drive"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    assert process.stdout is not None
    header = process.stdout.readline()  # printed once the system is open, right before the first step
    assert header.startswith("ergometer"), header
    try:
        process.wait(timeout=delay)
    except subprocess.TimeoutExpired:
        process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=60)
    return process.returncode, header + stdout, stderr


def _check(ssp_dir: Path, folder: Path, case: int, signum: int, drive: bool) -> None:
    """One case: launch, signal after a seeded random delay, check the exit, stderr and every recorded row."""
    delay = random.Random(11 + case).uniform(0.0, 0.8)
    out, tmp = folder / "run.csv", folder / "tmp"
    tmp.mkdir(parents=True)
    code, _, stderr = _run_and_signal(ssp_dir, out, signum, drive, delay, tmp)
    where = f"case {case} ({signal.Signals(signum).name}{', drive' if drive else ''}, {delay:.3f} s): {stderr}"
    assert code == 128 + signum, (code, where)
    assert "Traceback" not in stderr and "Segmentation" not in stderr and "Fatal" not in stderr, where
    stopped = STOPPED.search(stderr)
    assert stopped is not None, where
    assert stopped.group(1) == signal.Signals(signum).name and stopped.group(4) == str(out), where
    steps = int(stopped.group(3))
    result = Result.from_csv(out)
    np.testing.assert_allclose(result["time"], np.arange(steps + 1) * H, rtol=0, atol=1e-12, err_msg=where)
    assert float(stopped.group(2)) == pytest.approx(steps * H, abs=1e-9), where
    assert np.isfinite(result["chair.x"]).all(), where
    assert list(tmp.iterdir()) == [], where


def test_signals_at_random_moments_end_the_runs_cleanly_with_every_row_kept(ssp_dir: Path, tmp_path: Path) -> None:
    """The 20 cases, two at a time (each mostly waits for its process), so that the test takes under 90 s."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = [pool.submit(_check, ssp_dir, tmp_path / str(k), k, signum, drive)
                   for k, (signum, drive) in enumerate(CASES)]
        for future in futures:
            future.result()
