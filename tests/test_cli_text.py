"""What the command line tells a newcomer: the first FMU build as it goes, and help texts in plain words."""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import PROPULSION_CSV, REPO
from wcfmi import cli
from wcfmi.fmi.builder import fmu_scripts

SPHINX_MARKUP = ("``", ":func:", ":class:", ":mod:", ":meth:", ":data:", ":attr:")


@pytest.mark.parametrize("verb", [[], ["run"], ["build"], ["info"], ["validate"], ["drive-sim"], ["study"],
                                  ["study", "sensitivity"], ["study", "stability-map"]])
def test_help_texts_are_plain_text_without_sphinx_markup(verb: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main([*verb, "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: wcfmi {' '.join(verb)}".rstrip()), text[:80]
    found = [markup for markup in SPHINX_MARKUP if markup in text]
    assert not found, f"{found} in the help of wcfmi {' '.join(verb)}:\n{text}"


def test_the_first_run_says_which_fmu_it_builds_and_how_long_it_took(ssp_dir: Path, tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "fresh"
    shutil.copytree(ssp_dir, folder, ignore=shutil.ignore_patterns("*.fmu"))
    argv = ["run", str(folder / "Overground.ssd"), "--stop-time", "0.01", "--in-process"]
    assert cli.main(argv) == 0
    out, err = capsys.readouterr()
    line = re.compile(r"building (\w+\.py) \((\d+)/(\d+)\)… (\w+\.fmu), \d+\.\d s")
    steps = [line.fullmatch(text) for text in err.splitlines() if text.startswith("building ")]
    assert steps and all(steps), err
    total = len(fmu_scripts())
    assert [int(m[2]) for m in steps if m] == list(range(1, total + 1))
    assert {int(m[3]) for m in steps if m} == {total}
    assert {"wheelchair.py", "Wheelchair.fmu"} <= {m[1] for m in steps if m} | {m[4] for m in steps if m}
    assert re.search(r"FMUs built into \S*resources in \d+\.\d s", err), err
    assert "building" not in out  # progress goes to stderr: stdout stays the run's summary
    assert cli.main(argv) == 0
    assert "building" not in capsys.readouterr().err  # built once, reused after


# --- one convention per quantity and option, across verbs (issue 22) -------------------------------------------

def test_warnings_have_one_format_whoever_gives_them(tmp_path: Path) -> None:
    """A logged warning (the coupling watch's) came as ``WARNING wcfmi.master.observers: ...``; the CLI's own as
    ``wcfmi: warning: ...``."""
    code = ("import logging, sys\nfrom wcfmi import cli\nfrom wcfmi.cli import ssp\n"
            "ssp.info = lambda args: logging.getLogger('wcfmi.master.observers').warning('coupling: %s', 'x') or 0\n"
            "sys.exit(cli.main(sys.argv[1:]))\n")
    for argv, expected in ((["info"], "wcfmi: warning: coupling: x\n"),
                           (["info", "-v"], "wcfmi: warning: [wcfmi.master.observers] coupling: x\n")):
        process = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=120,
                                 check=False, env={**os.environ, "PYTHONPATH": str(REPO / "src")})
        assert process.returncode == 0 and process.stderr == expected, process.stderr


def test_options_are_taken_before_or_after_the_verb(ssp_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    fmu = str(ssp_dir / "resources" / "User.fmu")
    for argv in (["-v", "info", fmu], ["info", "-v", fmu], ["info", fmu, "--verbose"]):
        assert cli.main(argv) == 0, capsys.readouterr().err
    assert cli.build_parser().parse_args(["study", "sensitivity", "-v"]).verbose
    assert not cli.build_parser().parse_args(["study", "sensitivity"]).verbose


def test_info_and_validate_take_ssp_as_run_does(ssp_dir: Path, monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    from wcfmi import checkout

    monkeypatch.setattr(checkout, "REPO_SSP", ssp_dir)
    assert cli.main(["validate"]) == 0
    assert capsys.readouterr().out.startswith(f"{ssp_dir}: valid (")
    assert cli.main(["info"]) == 0
    assert "Gauss-Seidel order" in capsys.readouterr().out


def test_identify_and_study_identify_start_alike() -> None:
    parser = cli.build_parser()
    one, many = (parser.parse_args(argv).starts for argv in (["identify", "r.csv"], ["study", "identify", "r.csv"]))
    assert one == many


def test_a_parameter_the_trial_cannot_identify_reads_alike_in_both_verbs(monkeypatch: pytest.MonkeyPatch,
                                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """``study identify`` printed ``± inf`` where ``identify`` prints "(not identifiable)"."""
    import pandas as pd

    from wcfmi.cli import identify, study
    from wcfmi.studies import identification

    row = {"recording": "trial.csv", "dynamics": "WSL", "m": 81.25, "m_stderr": math.inf, "mu_r": 0.0125,
           "mu_r_stderr": 0.001, "rms_pct": 7.5, "error": ""}
    monkeypatch.setattr(study, "run_sweep", lambda args, fn, runs: pd.DataFrame([row]))
    monkeypatch.setattr(identification, "best_fits", lambda table: table)
    assert cli.main(["study", "identify", str(PROPULSION_CSV), "--in-process", "--starts", "1"]) == 0
    out = capsys.readouterr().out
    assert f"{identify.estimate('m', 81.25, math.inf)}, {identify.estimate('mu_r', 0.0125, 0.001)};" in out
    assert "m = 81.25 kg (not identifiable), mu_r = 0.0125 ± 0.001;" in out and "inf" not in out


def test_a_run_too_short_for_a_push_says_so_and_prints_no_nan(ssp_dir: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    """Was ``push time nan s, cycle nan s, ... MEF mean nan %``."""
    assert cli.main(["run", str(ssp_dir), "--native", "--stop-time", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "left pushes: none complete in 0.3 s" in out and "right pushes: none complete in 0.3 s" in out
    assert "nan" not in out.lower()


def test_the_demo_turns_at_its_own_times_whatever_the_stop_time(ssp_copy: Path, tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    """The turn was the middle third of --stop-time (0.033 to 0.067 s of a 0.1 s run), silently; then the CLI's,
    for the repository's ssp/ only. It is the system's own now (the User's turn_* parameters): any copy turns."""
    from wcfmi.results import Result

    out = tmp_path / "run.csv"
    assert cli.main(["run", str(ssp_copy), "--native", "--stop-time", "8", "--output", str(out)]) == 0
    assert ("scenario: the system's own turn (user.turn_steer 0.3 from 6.667 to 13.33 s)"
            in capsys.readouterr().out.splitlines())
    result = Result.from_csv(out)
    t, omega = result["time"], result["chair.omega"]  # the yaw rate: none before the turn, the chair turns in it
    assert abs(omega[t < 6.6]).max() < 1e-9 and omega[t > 6.7].max() > 0.01
    straight = tmp_path / "straight.csv"
    assert cli.main(["run", str(ssp_copy), "--native", "--stop-time", "8", "--output", str(straight),
                     "--param", "user.turn_steer=0"]) == 0
    assert "scenario" not in capsys.readouterr().out
    assert abs(Result.from_csv(straight)["chair.omega"]).max() < 1e-9


def test_a_single_push_prints_its_means_and_leaves_out_the_cycle_it_has_none_of() -> None:
    """One push has no cycle time: the summary printed ``cycle nan s``."""
    import numpy as np

    from wcfmi.demo import push_line
    from wcfmi.models.propulsion import push_metrics

    t = np.arange(0.0, 2.0, 1.0 / 240)
    on = ((t >= 0.5) & (t < 1.25)).astype(float)  # 8 N.m at 3 rad/s for 0.75 s (models.md §6, K10)
    pushes = push_metrics(t, 8.0 * on, Fx=30.0 * on, Fy=-40.0 * on, Fz=0.0 * on, omega=np.full(t.size, 3.0))
    line = push_line("left", pushes, 2.0)
    assert line.startswith("left pushes: 1, push time 0.75") and "MEF mean 59 %" in line
    assert "cycle" not in line and "nan" not in line
    assert push_line("right", pushes.__class__(pushes.table[:0], pushes.units, pushes.signal), 0.3) == (
        "right pushes: none complete in 0.3 s (a push and its recovery take about 1 s)")
