"""Shared helpers and fixtures: optional dependencies, and the FMUs built once per session.

Optional dependencies: a test module that needs an extra calls :func:`needs` before importing it (a single
test calls it in its body), ``from conftest import needs``. Without the extra the module (or the test) is
skipped, saying which extra to install; in CI (``CI`` set), which installs every extra, it fails instead: a
skip there would hide a broken install.
"""

from __future__ import annotations

import importlib
import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SSP = REPO / "ssp"

EXTRAS = {"fmpy": "fmi", "pythonfmu": "fmi", "lxml": "fmi", "can": "can", "canopen": "can", "matplotlib": "plot",
          "libcosimpy": "test"}
"""The extra of pyproject.toml that installs each optional dependency the tests import."""


def in_ci() -> bool:
    """Whether the tests run in CI (the ``CI`` environment variable, ``true`` there)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def needs(*modules: str) -> None:
    """Skip the calling test module or test unless every one of ``modules`` imports; fail instead in CI.

    Called at a module's top level it skips the whole module, in a test or fixture that test alone. Only an
    absent module counts: one that is installed but fails to import raises, as any broken import does.
    """
    missing = []
    for name in modules:
        if name not in EXTRAS:
            raise ValueError(f"needs({name!r}): not an optional dependency of wcfmi; known: {sorted(EXTRAS)}")
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name != name:
                raise
            missing.append(name)
    if not missing:
        return
    extras = sorted({EXTRAS[name] for name in missing})
    reason = (f"install the {' and '.join(extras)} extra{'s' if len(extras) > 1 else ''} "
              f"(pip install -e '.[{','.join(extras)}]'): {', '.join(missing)} not installed")
    if in_ci():
        pytest.fail(f"CI installs every extra, yet: {reason}", pytrace=False)
    pytest.skip(reason, allow_module_level=True)


# --- FMUs and SSP packages --------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def ssp_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of ``ssp/`` (SSD, SSV and recording files as committed) whose FMUs are built from this checkout.

    Tests never depend on, nor write into, ``ssp/resources/*.fmu`` of the working tree.
    """
    needs("fmpy", "pythonfmu")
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
    needs("fmpy", "pythonfmu")
    from fmpy import extract

    from wcfmi.fmi.builder import FMU_SCRIPTS, build_fmu

    out = tmp_path_factory.mktemp("drive_fmus")
    found: dict[str, Path] = {}
    for script in ("can_drive.py", "motor_plant.py"):
        fmu = build_fmu(FMU_SCRIPTS / script, out)
        found[fmu.stem] = fmu
        found[f"{fmu.stem}/"] = Path(extract(str(fmu), unzipdir=str(out / fmu.stem)))
    return found
