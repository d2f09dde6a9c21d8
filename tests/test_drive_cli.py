"""The drive's command lines: their mistakes are one line each, and a run's CAN log is named after its results.

``wcfmi drive-sim`` runs as a user runs it, in a subprocess; ``wcfmi run`` in this process. Each mistake: exit 2,
one line on stderr saying what, which value, why and what to do, no traceback (issue 22).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import needs

needs("lxml", "can", "canopen")

from wcfmi.cli import main  # noqa: E402
from wcfmi.drive.feedback import log_path_for, read_log, sidecar  # noqa: E402


def drive_sim(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "wcfmi.cli", "drive-sim", "--duration", "0", *argv],
                          capture_output=True, text=True, timeout=120, check=False,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})


def one_line(code: int, err: str) -> str:
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("wcfmi: error: "), err
    return lines[0]


@pytest.mark.parametrize(("argv", "said"), [
    (["--node-ids", "abc"], ["--node-ids 'abc'", "two different integers from 1 to 127", "--node-ids 1,2"]),
    (["--node-ids", "1,1"], ["--node-ids '1,1'", "two different integers"]),
    (["--node-ids", "1,2,3"], ["--node-ids '1,2,3'"]),
    (["--interface", "nosuch"], ["CAN interface 'nosuch'", "no interface of that name", "loopback", "socketcan"]),
    (["--channel", "not-a-port"], ["CAN interface 'loopback'", "not a UDP port number"]),
])
def test_drive_sim_mistakes_are_one_line(argv: list[str], said: list[str]) -> None:
    done = drive_sim(*argv)
    line = one_line(done.returncode, done.stderr)
    assert "Traceback" not in done.stderr and done.stdout == ""
    for words in said:
        assert words in line


def test_socketcan_missing_says_what_to_do() -> None:
    """Where the kernel has no SocketCAN (errno 97, EAFNOSUPPORT), the line says so and what to do."""
    done = drive_sim("--interface", "socketcan", "--channel", "wcfmi-nosuch0")
    line = one_line(done.returncode, done.stderr)
    assert "Traceback" not in done.stderr and "CAN interface 'socketcan', channel 'wcfmi-nosuch0'" in line
    assert ("has no SocketCAN" in line and "modprobe can_raw" in line) or "no such network device" in line


def run_on_drive(ssp_dir: Path, *options: str) -> int:
    return main(["run", str(ssp_dir), "--plant", "can", "--in-process", "--stop-time", "0.2", *options])


def test_run_with_an_unknown_interface_is_one_line(ssp_dir: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    code = run_on_drive(ssp_dir, "--can-interface", "nosuch", "--can-channel", "x",
                        "--output", str(tmp_path / "run.csv"))
    line = one_line(code, capsys.readouterr().err)
    assert "CAN interface 'nosuch'" in line and "give one of" in line
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_log_path_follows_the_results() -> None:
    assert log_path_for("out/day1/run.csv") == Path("out/day1/run.blf")
    assert log_path_for(Path("trial.mat")) == Path("trial.blf")
    assert log_path_for(None) == Path("out/run.blf")


def test_two_runs_keep_their_own_logs(ssp_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two outputs in one folder, two logs; the same output again replaces its log, and says so."""
    for name in ("first", "second"):
        assert run_on_drive(ssp_dir, "--simulated-drive", "--output", str(tmp_path / f"{name}.csv")) == 0
        printed = capsys.readouterr().out
        assert f"CAN log: {tmp_path / f'{name}.blf'}\n" in printed
    first = (tmp_path / "first.blf").read_bytes()
    assert len(read_log(tmp_path / "first.blf")) > 0 and len(read_log(tmp_path / "second.blf")) > 0
    assert sidecar(tmp_path / "first.blf").is_file() and sidecar(tmp_path / "second.blf").is_file()
    assert run_on_drive(ssp_dir, "--simulated-drive", "--output", str(tmp_path / "first.csv")) == 0
    assert f"CAN log: {tmp_path / 'first.blf'} (replaced)\n" in capsys.readouterr().out
    assert len(read_log(tmp_path / "first.blf")) > 0 and (tmp_path / "first.blf").read_bytes() != first
    assert sorted(p.name for p in tmp_path.glob("*.blf")) == ["first.blf", "second.blf"]
    assert run_on_drive(ssp_dir, "--simulated-drive", "--no-can-log", "--output", str(tmp_path / "third.csv")) == 0
    assert "CAN log" not in capsys.readouterr().out and not (tmp_path / "third.blf").exists()
