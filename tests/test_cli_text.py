"""What the command line tells a newcomer: the first FMU build as it goes, and help texts in plain words."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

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
