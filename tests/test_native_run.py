"""``wcfmi run --native``: the ergometer SSP with the native twin of every FMU that has one, against the
all-Python run (issue 12: the whole SSP all-native equals the all-Python run to 1e-9 over 20 s)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from conftest import needs
from wcfmi.cli import main
from wcfmi.results import Result

needs("fmpy", "pythonfmu")


def test_the_native_ergometer_equals_the_python_one_over_20_s(ssp_dir: Path, tmp_path: Path) -> None:
    from wcfmi.native.build import native_scripts

    python, native = tmp_path / "python.csv", tmp_path / "native.csv"
    assert main(["run", str(ssp_dir), "--stop-time", "20", "--output", str(python)]) == 0
    assert main(["run", str(ssp_dir), "--stop-time", "20", "--output", str(native), "--native"]) == 0
    twins = sorted(p.stem for p in (ssp_dir / "resources" / "native").glob("*.fmu"))
    # every component of the ergometer ran native: each of its FMUs has a twin
    assert twins == ["Biofeedback", "CasterEstimator", "Compensator", "MotorPlant", "User", "Wheelchair"]
    assert len(native_scripts()) == 7  # those and the PushrimCompensator, which the ergometer does not use
    a, b = Result.from_csv(python), Result.from_csv(native)
    assert a.names == b.names and len(a) == len(b) == 20001
    for name in a.names:
        np.testing.assert_allclose(b[name], a[name], rtol=1e-9, atol=1e-9, err_msg=name)
    assert np.ptp(a["chair.v"]) > 1.0  # the chair moved: the comparison saw pushing, turning and cruising
