"""Shared fixtures: the repository's SSP systems with freshly built FMUs, once per test session."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SSP = REPO / "ssp"


@pytest.fixture(scope="session", autouse=True)
def fmu_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The extracted-FMU cache of :func:`wcfmi.master.system.fmu_cache` in the session's temporary folder."""
    folder = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("WCFMI_CACHE", str(folder))
        yield folder


@pytest.fixture(scope="session")
def ssp_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of ``ssp/`` (SSD, SSV and recording files as committed) whose FMUs are built from this checkout.

    Tests never depend on, nor write into, ``ssp/resources/*.fmu`` of the working tree.
    """
    pytest.importorskip("fmpy")
    pytest.importorskip("pythonfmu")
    from wcfmi.fmi.builder import build_all

    folder = tmp_path_factory.mktemp("ssp") / "ssp"
    shutil.copytree(SSP, folder, ignore=shutil.ignore_patterns("*.fmu", "__pycache__", "*.part"))
    build_all(folder / "resources")
    return folder


@pytest.fixture(scope="session")
def drive_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``CanDrive.fmu`` and ``MotorPlant.fmu`` built from this checkout, by name, with their extracted folders.

    Keys ``CanDrive`` and ``MotorPlant`` give the ``.fmu`` files; ``CanDrive/`` and ``MotorPlant/`` the folders.
    """
    pytest.importorskip("fmpy")
    pytest.importorskip("pythonfmu")
    from fmpy import extract

    from wcfmi.fmi.builder import FMU_SCRIPTS, build_fmu

    out = tmp_path_factory.mktemp("drive_fmus")
    found: dict[str, Path] = {}
    for script in ("can_drive.py", "motor_plant.py"):
        fmu = build_fmu(FMU_SCRIPTS / script, out)
        found[fmu.stem] = fmu
        found[f"{fmu.stem}/"] = Path(extract(str(fmu), unzipdir=str(out / fmu.stem)))
    return found
