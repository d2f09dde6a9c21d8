"""A pure simulation needs only the ``fmi`` extra: without python-can and canopen, ``wcfmi build`` and
``wcfmi run`` build and run everything but the CanDrive FMU, and say in one line what to install for it.

Reported: with only the ``fmi`` extra both verbs stopped with ``No module named 'can'``. The tests run the
console entry point in a fresh interpreter in which ``can`` and ``canopen`` cannot be imported.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from conftest import needs

needs("fmpy", "pythonfmu", "can")  # can: the full build, against which this one is told apart

REPO = Path(__file__).resolve().parents[1]
WITHOUT_CAN = ("import sys; sys.modules.update(can=None, canopen=None)  # as if the can extra were not installed\n"
               "from wcfmi.cli import main; sys.exit(main(sys.argv[1:]))")
HINT = "pip install 'wcfmi[can]'"


def wcfmi_without_can(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", WITHOUT_CAN, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=600, check=False)


def test_build_leaves_out_the_can_drive_and_says_what_to_install(tmp_path: Path) -> None:
    done = wcfmi_without_can("build", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    built = sorted(p.stem for p in tmp_path.glob("*.fmu"))
    assert built == ["Biofeedback", "CasterEstimator", "Compensator", "MotorPlant", "PushrimCompensator", "User",
                     "Wheelchair"]
    about = [line for line in done.stderr.splitlines() if "can_drive" in line or "python-can" in line]
    assert len(about) == 1 and "can_drive.py" in about[0] and "python-can" in about[0] and HINT in about[0], about
    assert "(7/7)" in done.stderr and "/8)" not in done.stderr  # the progress counts what is built
    assert "Traceback" not in done.stderr


def test_asking_for_the_can_drive_by_name_fails_with_the_same_hint(tmp_path: Path) -> None:
    done = wcfmi_without_can("build", "--out", str(tmp_path), str(REPO / "fmus" / "can_drive.py"))
    assert done.returncode == 2
    assert "cannot build can_drive.py" in done.stderr and HINT in done.stderr and "Traceback" not in done.stderr
    assert not list(tmp_path.glob("*.fmu"))


def test_run_builds_what_it_needs_and_simulates(tmp_path: Path) -> None:
    folder = tmp_path / "ssp"
    shutil.copytree(REPO / "ssp", folder, ignore=shutil.ignore_patterns("*.fmu", "__pycache__", "*.part"))
    out = tmp_path / "run.csv"
    done = wcfmi_without_can("run", str(folder), "--stop-time", "0.2", "--output", str(out))
    assert done.returncode == 0, done.stderr
    assert out.is_file() and len(out.read_text().splitlines()) > 100
    assert not (folder / "resources" / "CanDrive.fmu").exists()
    assert (folder / "resources" / "Wheelchair.fmu").is_file()
