"""Everyday bad input to the command line: one line ``wcfmi: error: ...`` on stderr, exit 2 (``validate``: 1), no
traceback.

Each case of issue 11 that ended in a raw traceback, a silent surprise or a message naming the wrong component:
bad FMU files, unwritable outputs (checked before the run), malformed scenario files, a missing CAN driver,
a reader leaving a pipe early, numeric flags no run can use, and bad ``--param`` values. Nothing is written
where the run could not start. Cases that depend on logging run the CLI in a subprocess, as a user would.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import PROPULSION_CSV
from wcfmi import cli
from wcfmi.results import Result

REPO = Path(__file__).resolve().parents[1]


def one_error(capsys: pytest.CaptureFixture[str], argv: list[str], code: int = 2) -> str:
    """Run ``wcfmi argv`` in-process: exit ``code`` and exactly one line on stderr, returned."""
    assert cli.main(argv) == code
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
    line = one_error(capsys, [verb, str(fmu)], 1 if verb == "validate" else 2)  # README: validate exits 1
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
    out = tmp_path / "run.csv"
    line = one_error(capsys, ["run", str(ssp_dir), "--stop-time", "1e12", "--output", str(out), "--plot",
                              str(tmp_path / "run.png")])  # only the plot needs the points in memory
    assert "stop time 1e+12 s: 1e+15 steps of 0.001 s" in line and "(decimation N)" in line
    assert not out.exists()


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

def test_wcfmi_run_and_wcfmi_run_of_the_same_folder_run_the_same(ssp_dir: Path, tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """The demo's turn applied only without a path, then only to the repository's ``ssp/``: now it is the system's
    own (its User's turn_* parameters), so every path to it turns, a copy too, and says so."""
    from wcfmi import checkout

    monkeypatch.setattr(checkout, "REPO_SSP", ssp_dir)
    monkeypatch.chdir(ssp_dir.parent)
    copy = tmp_path / "copy"
    shutil.copytree(ssp_dir, copy, ignore=shutil.ignore_patterns("native"))
    said = "scenario: the system's own turn (user.turn_steer 0.3 from 6.667 to 13.33 s)"
    for argv in (["run"], ["run", "ssp"], ["run", str(ssp_dir / "SystemStructure.ssd")], ["run", str(copy)]):
        assert cli.main([*argv, "--stop-time", "0.03"]) == 0
        assert said in capsys.readouterr().out.splitlines()


# --- every verb: each mistake one line, the exit code README lists, no traceback --------------------------------

def a_mistake(capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture, argv: list[str],
              code: int) -> str:
    """Run ``wcfmi argv`` in-process: exit ``code``, one line ``wcfmi: error: ...`` on stderr, nothing logged."""
    caplog.set_level(logging.WARNING)
    try:
        returned = cli.main(argv)
    except SystemExit as exit_:  # argparse's own mistakes
        returned = exit_.code
    out, err = capsys.readouterr()
    assert returned == code, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("wcfmi: error: "), err
    assert "Traceback" not in out + err and not caplog.records, caplog.text
    return lines[0]


MISTAKES = [  # (argv, exit code, words of the line); {tmp} holds the files of bad_files, {ssp} the built ssp/
    # run
    (["run", "{tmp}/nosuch.ssd"], 2, "nosuch.ssd"),
    (["run", "{tmp}/notes.txt"], 2, "notes.txt: not a system: give an SSP package (.ssp archive or folder), an "
                                    ".ssd file of one, or an .fmu"),
    (["run", "--param", "chair.m"], 2, "argument --param: 'chair.m': expected component.variable=value"),
    (["run", "--stop-time", "abc"], 2, "argument --stop-time: invalid float value: 'abc' (see wcfmi run --help)"),
    (["run", "--decimation", "2.5"], 2, "argument --decimation: invalid int value: '2.5'"),
    (["run", "--algorithm", "euler"], 2, "argument --algorithm: invalid choice: 'euler'"),
    (["run", "--bogus"], 2, "unrecognized arguments: --bogus (see wcfmi run --help)"),
    (["run", "--view"], 2, "--view without --real-time: the run goes as fast as it can"),
    (["run", "{ssp}", "--parameter-set", "chair={tmp}/nosuch.ssv"], 2, "nosuch.ssv"),
    (["run", "{ssp}", "--variant", "Nosuch", "--stop-time", "0.01"], 2, "Nosuch"),
    (["run", "{ssp}", "--stop-time", "0.01", "--param", "chair.m=heavy"], 2, "parameter chair.m is Real: could not "
                                                                            "convert string to float: 'heavy'"),
    (["run", "{ssp}", "--stop-time", "0.01", "--param", "chair.nosuch=1"], 2, "the FMU Wheelchair.fmu has no "
                                                                             "variable 'nosuch'"),
    (["run", "{ssp}", "--stop-time", "0.01", "--param", "seat.m=1"], 2, "parameter 'seat.m': expected "
                                                                       "component.variable with a component of"),
    (["run", "{ssp}", "--stop-time", "0.01", "--scenario", "{tmp}/nosuch.csv"], 2, "nosuch.csv"),
    # view
    (["view", "{recording}"], 2, "pushrimkinetics_propulsion.csv: not a results file of wcfmi run (ValueError: "
                                 "could not convert string to float"),
    (["view", "{tmp}/nosuch.csv"], 2, "nosuch.csv: no such file"),
    (["view", "{tmp}/notes.txt"], 2, "notes.txt: a recorded run is a .csv or .mat file"),
    (["view", "{tmp}/header.csv"], 2, "header.csv: no rows to replay"),
    (["view", "{tmp}/broken.mat"], 2, "broken.mat: not a results file of wcfmi run"),
    (["view", "{tmp}/header.csv", "--speed", "fast"], 2, "argument --speed: invalid float value: 'fast'"),
    (["view", "{tmp}/header.csv", "--speed", "0"], 2, "--speed 0: must be a finite factor > 0"),
    (["view", "{tmp}/header.csv", "--view-port", "70000"], 2, "argument --view-port: 70000: a TCP port is 0"),
    # validate: 1 for what is not valid, readable or not (README)
    (["validate", "{tmp}/broken.fmu"], 1, "broken.fmu: not an FMU: not a zip archive"),
    (["validate", "{tmp}/nosuch.fmu"], 1, "nosuch.fmu: no such SSP archive, folder, .ssd or .fmu file"),
    (["validate", "{tmp}/nosuch.ssd"], 1, "nosuch.ssd"),
    (["validate", "{tmp}", "--bogus"], 2, "unrecognized arguments: --bogus (see wcfmi validate --help)"),
    (["study", "sensitivity", "--bogus"], 2, "unrecognized arguments: --bogus (see wcfmi study sensitivity --help)"),
    # info
    (["info", "{tmp}/broken.fmu"], 2, "broken.fmu: not an FMU: not a zip archive"),
    (["info", "{tmp}/nosuch.fmu"], 2, "nosuch.fmu: no such file"),
    (["info", "{tmp}/nosuch.ssd"], 2, "nosuch.ssd"),
    (["info", "{tmp}/notes.txt"], 2, "notes.txt: not a system"),
    (["info", "{ssp}", "--variant", "Nosuch"], 2, "Nosuch"),
    # build
    (["build", "{tmp}/nosuch.py"], 2, "nosuch.py: no such FMU script"),
    (["build", "{tmp}/notes.txt"], 2, "notes.txt: an FMU script is a .py file"),
    (["build", "{tmp}/notes.py"], 2, "notes.py:1: not valid Python (invalid syntax)"),
    (["build", "--out", "{tmp}/notes.txt/fmus", "{tmp}/notes.py"], 2, "notes.py:1: not valid Python"),
    (["build", "--out", "{tmp}/notes.txt/fmus", "fmus/user.py"], 2, "--out {tmp}/notes.txt/fmus: cannot make the "
                                                                    "folder there (Not a directory)"),
    # identify
    (["identify", "{recording}", "--ssv", "{tmp}/notes.txt/chair.ssv"], 2, "--ssv {tmp}/notes.txt/chair.ssv: "
                                                                          "{tmp}/notes.txt is a file, not a folder"),
    (["identify", "{recording}", "--plot", "{tmp}"], 2, "--plot {tmp}: is a folder; give a file name in it"),
    (["identify", "{tmp}/nosuch.csv"], 2, "nosuch.csv: no such recording"),
    (["identify", "{tmp}/header.csv"], 2, "header.csv"),
    (["identify", "{recording}", "--starts", "0"], 2, "--starts = 0: both must be >= 1"),
    (["identify", "{recording}", "--starts", "many"], 2, "argument --starts: invalid int value: 'many'"),
    (["identify", "{recording}", "--model", "XYZ"], 2, "argument --model: invalid choice: 'XYZ'"),
    (["identify", "{recording}", "--split", "1e9"], 2, "--split 1e+09 s: must be inside the trial, 0 to"),
    # rt-check
    (["rt-check", "--period", "0"], 2, "--period 0 s: must be a finite time > 0 s"),
    (["rt-check", "--cycles", "ten"], 2, "argument --cycles: invalid int value: 'ten'"),
    # study
    (["study"], 2, "the following arguments are required: study"),
    (["study", "sensitivity", "--in-process", "--set", "chair.m"], 2, "--set 'chair.m': expected "
                                                                     "component.field=number"),
    (["study", "sensitivity", "--in-process", "--param", "chair.nosuch"], 2, "--param 'chair.nosuch': no such "
                                                                            "ergometer parameter"),
    (["study", "sensitivity", "--in-process", "--error", "prediction"], 2, "needs --recording FILE.csv"),
    (["study", "sensitivity", "--in-process", "--step", "abc"], 2, "argument --step: invalid float value"),
    (["study", "stability-map", "--in-process", "--masses", "1:2"], 2, "--masses"),
    (["study", "stability-map", "--in-process", "--plot", "{tmp}/notes.txt/map.png"], 2, "--plot "
                                                                                        "{tmp}/notes.txt/map.png"),
    (["study", "sensitivity", "--in-process", "--runs", "{tmp}"], 2, "--runs {tmp}: is a folder"),
    (["study", "identify", "{tmp}/nosuch.csv", "--in-process"], 2, "nosuch.csv: no such recording"),
    (["study", "identify", "{recording}", "--in-process", "--starts", "0"], 2, "--starts = 0"),
]


@pytest.fixture
def bad_files(tmp_path: Path, ssp_dir: Path) -> dict[str, str]:
    """The files of :data:`MISTAKES`: a truncated FMU, a note, a header-only results file, a MAT file cut short."""
    (tmp_path / "broken.fmu").write_bytes((ssp_dir / "resources" / "User.fmu").read_bytes()[:5000])
    (tmp_path / "notes.txt").write_text("not a system\n")
    (tmp_path / "notes.py").write_text("not a system\n")
    (tmp_path / "header.csv").write_text("time,chair.x,chair.y,chair.psi\n")
    (tmp_path / "broken.mat").write_bytes(b"MATLAB 5.0 MAT-file" + b"\0" * 40)
    return {"tmp": str(tmp_path), "ssp": str(ssp_dir), "recording": str(PROPULSION_CSV)}


@pytest.mark.parametrize(("argv", "code", "words"), MISTAKES, ids=[" ".join(m[0]) for m in MISTAKES])
def test_every_verb_says_each_mistake_in_one_line(bad_files: dict[str, str], capsys: pytest.CaptureFixture[str],
                                                  caplog: pytest.LogCaptureFixture, argv: list[str], code: int,
                                                  words: str) -> None:
    line = a_mistake(capsys, caplog, [a.format(**bad_files) for a in argv], code)
    assert words.format(**bad_files) in line


def test_the_reported_mistakes_are_one_line_in_a_terminal_too(ssp_dir: Path, tmp_path: Path) -> None:
    """As a user types them (logging as the console script sets it up): was a traceback, or exit 2 for 1."""
    broken = tmp_path / "broken.fmu"
    broken.write_bytes((ssp_dir / "resources" / "User.fmu").read_bytes()[:5000])
    for argv, code in ((["view", str(PROPULSION_CSV)], 2), (["validate", str(broken)], 1),
                       (["run", str(ssp_dir), "--view", "--stop-time", "0.01"], 2)):
        process = wcfmi(*argv)
        assert process.returncode == code, process.stderr
        assert len(process.stderr.splitlines()) == 1 and process.stderr.startswith("wcfmi: error: "), process.stderr


def test_validate_reports_a_file_that_is_no_package_and_exits_1(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    notes = tmp_path / "notes.txt"
    notes.write_text("not a system\n")
    assert cli.main(["validate", str(notes)]) == 1
    out, err = capsys.readouterr()
    assert out == f"{notes}: 1 problem(s)\n  - {notes}: not a readable zip archive: File is not a zip file\n"
    assert err == ""
