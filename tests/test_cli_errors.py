"""Everyday bad input to the command line: one line ``wcfmi: error: ...`` on stderr, exit 2, no traceback.

Each case of issue 11 that ended in a raw traceback, a silent surprise or a message naming the wrong component:
bad FMU files, unwritable outputs (checked before the run), malformed scenario files, a missing CAN driver,
a reader leaving a pipe early, numeric flags no run can use, and bad ``--param`` values. Nothing is written
where the run could not start. Cases that depend on logging run the CLI in a subprocess, as a user would.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from wcfmi import cli
from wcfmi.results import Result

REPO = Path(__file__).resolve().parents[1]


def one_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """Run ``wcfmi argv`` in-process: exit 2 and exactly one line on stderr, returned."""
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wcfmi: error: "), err
    return lines[0]


def wcfmi(*argv: str, **options: object) -> subprocess.CompletedProcess[str]:
    """``python -m wcfmi.cli argv`` in a subprocess (this checkout's sources)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO / "src"), os.environ.get("PYTHONPATH")]))}
    return subprocess.run([sys.executable, "-m", "wcfmi.cli", *argv], capture_output=True, text=True, env=env,
                          timeout=300, check=False, **options)  # type: ignore[call-overload]


def assert_one_error(process: subprocess.CompletedProcess[str]) -> str:
    assert process.returncode == 2, process.stderr
    lines = process.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wcfmi: error: "), process.stderr
    return lines[0]


# --- FMU files ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("verb", ["info", "validate"])
@pytest.mark.parametrize("kind", ["truncated", "text"])
def test_a_broken_fmu_file_is_one_line(ssp_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], verb: str,
                                       kind: str) -> None:
    fmu = tmp_path / "Broken.fmu"
    if kind == "truncated":
        fmu.write_bytes((ssp_dir / "resources" / "User.fmu").read_bytes()[:5000])
    else:
        fmu.write_text("not an archive\n")
    line = one_error(capsys, [verb, str(fmu)])
    assert str(fmu) in line and "not a zip archive" in line and "again" in line


def test_a_reader_leaving_early_is_no_error(ssp_dir: Path) -> None:
    """``wcfmi info X.fmu | head -1``: the pipe closes before wcfmi writes; was a BrokenPipeError traceback."""
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    process = subprocess.Popen([sys.executable, "-m", "wcfmi.cli", "info", str(ssp_dir / "resources" / "User.fmu")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    assert process.stdout is not None and process.stderr is not None
    process.stdout.close()  # before the first line: every write of wcfmi meets a closed pipe
    err = process.stderr.read().decode()
    assert process.wait(timeout=120) == 141
    assert err == ""


# --- outputs, checked before the run -------------------------------------------------------------------------

@pytest.mark.parametrize("flag", ["--output", "--plot"])
def test_an_unwritable_output_is_refused_before_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                        flag: str) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    name = "run.csv" if flag == "--output" else "run.png"
    for target in (a_file / name, Path("/proc/wcfmi") / name, tmp_path):
        line = one_error(capsys, ["run", flag, str(target)])
        assert f"{flag} {target}" in line and ("choose another path" in line or "give a file name" in line)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
    assert "--output run.txt: results are written as .csv or .mat" in one_error(capsys, ["run", "--output", "run.txt"])


def test_a_run_that_cannot_start_leaves_no_output(ssp_dir: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out" / "run.csv"
    line = one_error(capsys, ["run", str(ssp_dir), "--stop-time", "0.01", "--param", "chair.m=-5", "--output",
                              str(out)])
    assert "'chair'" in line
    assert not out.exists() and not out.with_name("run.units.csv").exists()


# --- scenario files ---------------------------------------------------------------------------------------

@pytest.mark.parametrize(("name", "data", "expected"), [
    ("bad.json", b'{"user.steer": [[0, 0.1], [1 0.2]]}', "bad.json:1:30: invalid JSON: Expecting ',' delimiter"),
    ("shape.json", b'{"user.steer": [0, 0.1]}', 'shape.json: \'user.steer\': expected {"component.input"'),
    ("empty.csv", b"", "empty.csv: empty; expected a header"),
    ("latin.csv", b"time,user.steer\n0,0.1\n1,\xe9\n", "latin.csv:3: not UTF-8 text (byte 0xe9)"),
    ("ragged.csv", b"time,user.steer\n0,0.1\n1,0.2,3\n", "ragged.csv:3: 3 values for the 2 columns"),
    ("word.csv", b"time,user.steer\n# a comment\n0,left\n", "word.csv:3: user.steer = 'left' is not a number"),
    ("back.csv", b"time,user.steer\n1,0\n0,1\n", "back.csv: scenario: times must be a 1-D increasing"),
])
def test_a_malformed_scenario_is_one_line_naming_file_and_line(ssp_dir: Path, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str], name: str,
                                                               data: bytes, expected: str) -> None:
    scenario = tmp_path / name
    scenario.write_bytes(data)
    out = tmp_path / "run.csv"
    line = one_error(capsys, ["run", str(ssp_dir), "--scenario", str(scenario), "--output", str(out)])
    assert f"{tmp_path}{os.sep}{expected}" in line
    assert not out.exists()


# --- the CAN driver --------------------------------------------------------------------------------------------

def test_a_missing_can_driver_is_one_line_naming_the_interface(ssp_dir: Path, tmp_path: Path) -> None:
    """python-can's pcan interface without PEAK's library: was ``OSError: pcanbasic library not found``."""
    out = tmp_path / "run.csv"
    process = wcfmi("run", str(ssp_dir), "--plant", "can", "--can-interface", "pcan", "--can-channel",
                    "PCAN_USBBUS1", "--output", str(out))
    line = assert_one_error(process)
    assert "CAN interface 'pcan', channel 'PCAN_USBBUS1': cannot open the bus" in line
    assert "install the interface's driver library" in line
    assert list(tmp_path.iterdir()) == []


# --- numeric flags ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("flags", "expected"), [
    (["--stop-time", "inf"], "--stop-time inf s: must be a finite time >= 0 s"),
    (["--stop-time", "-1"], "--stop-time -1 s: must be a finite time >= 0 s"),
    (["--real-time", "-1"], "--real-time -1: the factor must be > 0"),
    (["--real-time", "0"], "--real-time 0: the factor must be > 0"),
    (["--step", "0"], "--step 0 s: must be a finite step > 0 s"),
    (["--decimation", "0"], "--decimation 0: must be an integer >= 1"),
])
def test_numeric_flags_no_run_can_use_are_refused_at_once(capsys: pytest.CaptureFixture[str], flags: list[str],
                                                          expected: str) -> None:
    assert expected in one_error(capsys, ["run", *flags])
    assert capsys.readouterr().out == ""


def test_a_stop_time_whose_recording_cannot_fit_is_refused(ssp_dir: Path, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    """The plot needs the whole run in memory (the summary and the output are summed up and streamed)."""
    out = tmp_path / "run.csv"
    line = one_error(capsys, ["run", str(ssp_dir), "--stop-time", "1e12", "--output", str(out), "--plot",
                              str(tmp_path / "run.png")])
    assert "--stop-time 1e+12 s: 1e+15 steps of 0.001 s" in line and "--decimation N" in line
    assert "for --plot" in line and not out.exists()


def test_stop_time_zero_records_the_initial_point_only(ssp_dir: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """Was a 20 s run, silently."""
    out = tmp_path / "run.csv"
    assert cli.main(["run", str(ssp_dir), "--stop-time", "0", "--output", str(out), "--progress"]) == 0
    assert "initial point only (t = 0 s): no step run" in capsys.readouterr().out
    assert len(Result.from_csv(out)) == 1


def test_a_step_past_the_stability_limit_is_warned_of(ssp_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["run", str(ssp_dir), "--stop-time", "0.06", "--step", "0.006"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("wcfmi: warning: step 6 ms is past the 5 ms up to which the hand impedance of user")
    assert cli.main(["run", str(ssp_dir), "--stop-time", "0.01", "--step", "0.002"]) == 0  # stable since (P4)
    assert capsys.readouterr().err == ""


# --- parameters ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("value", "expected"), [
    ("chair.m=-5", "component 'chair' failed at t = 0 s with status Error (variable 'm'): exiting initialization: "
                   "Wheelchair 'chair': initialization failed: ParameterError: ChairParams.m = -5.0 kg: must be > 0"),
    ("chair.dynamics=XYZ", "parameter chair.dynamics is an Enumeration: 'XYZ' is none of its items WSC (1), WSL (2), "
                           "IRE (3)"),
    ("chair.dynamics=4", "(variable 'dynamics'): exiting initialization: Wheelchair 'chair': initialization failed: "
                         "ParameterError: ChairParams.dynamics = 4: must be one of 1 (WSC), 2 (WSL), 3 (IRE)"),
    ("chair.nosuch=1", "parameter chair.nosuch: the FMU Wheelchair.fmu has no variable 'nosuch' (wcfmi info"),
])
def test_a_bad_param_names_its_component_variable_and_value(ssp_dir: Path, value: str, expected: str) -> None:
    """Was reported under the plant's logger, then ``status Discard (no variable named)``."""
    line = assert_one_error(wcfmi("run", str(ssp_dir), "--stop-time", "0.01", "--param", value))
    assert expected in line


# --- which scenario applies ------------------------------------------------------------------------------------

def test_wcfmi_run_and_wcfmi_run_of_the_same_folder_run_the_same(ssp_dir: Path, monkeypatch: pytest.MonkeyPatch,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """The demo's turn applied only without a path: now to the repository's ``ssp/`` either way, and said."""
    from wcfmi.master import system

    monkeypatch.setattr(system, "REPO_SSP", ssp_dir)
    monkeypatch.chdir(ssp_dir.parent)
    said = "scenario: the demo's left turn (user.steer 0.3 from 0.01 to 0.02 s; --scenario FILE for another)"
    for argv in (["run"], ["run", "ssp"], ["run", str(ssp_dir / "SystemStructure.ssd")]):
        assert cli.main([*argv, "--stop-time", "0.03"]) == 0
        assert said in capsys.readouterr().out.splitlines()
