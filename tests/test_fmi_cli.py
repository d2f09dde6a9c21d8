"""The FMU verbs of the command line: build, info, validate."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from conftest import needs

needs("fmpy", "pythonfmu")

from wcfmi.cli import main  # noqa: E402
from wcfmi.fmi.builder import FMU_SCRIPTS  # noqa: E402


@pytest.fixture(scope="module")
def chair_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli")
    assert main(["build", "--out", str(out), str(FMU_SCRIPTS / "wheelchair.py")]) == 0
    return out / "Wheelchair.fmu"


def test_build_writes_one_fmu_per_script(chair_fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert chair_fmu.is_file()


def test_info_lists_variables_with_causality_start_unit(chair_fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", str(chair_fmu)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Wheelchair 0.1.0")
    line = next(x for x in out.splitlines() if x.startswith("M_L "))
    assert "input" in line and "N.m" in line and "hand moment on the left wheel" in line
    assert any(x.startswith("theta_L ") and "rad [deg]" in x for x in out.splitlines())
    dynamics = next(x for x in out.splitlines() if x.startswith("dynamics "))  # an Enumeration: its items
    assert "Enumeration  1 (WSC)" in dynamics and dynamics.endswith("[1 WSC, 2 WSL, 3 IRE]")


def test_validate_passes_a_good_fmu(chair_fmu: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(chair_fmu)]) == 0
    assert "valid" in capsys.readouterr().out


def test_validate_lists_every_problem_and_fails(chair_fmu: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(chair_fmu) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b' unit="N.m"', b' unit="lbf.ft"').replace(b' initial="exact"', b"", 1)
            dst.writestr(item, data)
    assert main(["validate", str(broken)]) == 1
    out = capsys.readouterr().out
    assert 'The unit "lbf.ft"' in out and out.count("\n  - ") >= 2


def test_validate_a_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(tmp_path / "none.fmu")]) == 1
    err = capsys.readouterr().err
    assert err == f"wcfmi: error: {tmp_path / 'none.fmu'}: no such SSP archive, folder, .ssd or .fmu file\n"
