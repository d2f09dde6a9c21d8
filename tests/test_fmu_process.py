"""Any sequence and mix of wcfmi FMUs in one host process (issue: a second FMU failed to instantiate).

A notebook's habit, ``simulate_fmu("CasterEstimator.fmu")`` then ``simulate_fmu("Wheelchair.fmu")``, ended in
``[ctor] findClass`` / ``No module named 'wcfmi_<version>_<hash>.models.wheelchair'``: the first FMU's embedded
package stayed imported from a folder that fmpy had deleted. Each scenario runs in a fresh interpreter
(``tests/data/fmi/share_process.py``), since this test process may hold wcfmi packages of its own.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import needs

needs("fmpy", "pythonfmu", "can")  # every FMU, the CAN drive too

SCRIPT = Path(__file__).parent / "data" / "fmi" / "share_process.py"
TIMED = {"CanDrive"}
"""FMUs whose numbers depend on threads and timing (the simulated drive): compared loosely."""


def run_in_one_process(folder: Path) -> dict[str, dict[str, list[float]]]:
    done = subprocess.run([sys.executable, str(SCRIPT), str(folder)], capture_output=True, text=True, timeout=300,
                          check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    report: dict[str, dict[str, list[float]]] = json.loads(done.stdout.splitlines()[-1])
    return report


def test_every_fmu_in_turn_alive_at_once_and_reloaded_in_one_process(ssp_dir: Path, tmp_path: Path) -> None:
    fmus = sorted((ssp_dir / "resources").glob("*.fmu"))
    assert {f.stem for f in fmus} >= {"Wheelchair", "CasterEstimator", "MotorPlant", "Compensator", "Biofeedback",
                                      "User", "PushrimCompensator", "CanDrive"}
    report = run_in_one_process(ssp_dir / "resources")
    for phase in ("sequence", "reverse", "alive"):
        assert set(report[phase]) == {f.stem for f in fmus}, phase
    for name, first in report["sequence"].items():
        assert all(math.isfinite(x) for x in first) and any(x != 0.0 for x in first), name
        if name in TIMED:
            assert report["alive"][name] == pytest.approx(first, abs=0.05), name
            continue
        # Each FMU's own model ran, whatever was loaded before: the same numbers, bit for bit.
        assert report["reverse"][name] == first, name
        assert report["alive"][name] == first, name
    (reloaded, numbers), = report["reload"].items()
    assert numbers == report["sequence"][reloaded]
