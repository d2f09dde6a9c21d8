"""``wcfmi run --native``: an SSP with the native twin of every FMU that has one, against the all-Python run
(issue 12: the ergometer all-native equals the all-Python run to 1e-9 over 20 s; issue 21: every FMU that steps a
model has a twin, and the Estimator, the recording played, equals it to the bit)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import needs
from wcfmi.cli import main
from wcfmi.results import Result

needs("fmpy", "pythonfmu")

from wcfmi.drive.slave import DriveSlave  # noqa: E402
from wcfmi.fmi.builder import fmu_scripts  # noqa: E402
from wcfmi.fmi.slave import ModelSlave  # noqa: E402
from wcfmi.native.build import native_scripts  # noqa: E402
from wcfmi.native.layout import fmu_class  # noqa: E402


def test_the_native_ergometer_equals_the_python_one_over_20_s(ssp_dir: Path, tmp_path: Path) -> None:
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


def test_every_fmu_with_a_model_has_a_native_twin() -> None:
    """Issue 21: a complete native twin. The CAN drive FMU has none: its step is the bus exchange with a drive
    (the MotorPlant's variables, the drive's dynamics), not a model's step."""
    classes = {p: fmu_class(p) for p in fmu_scripts()}
    stepping_a_model = [p for p, c in classes.items() if issubclass(c, ModelSlave) and not issubclass(c, DriveSlave)]
    assert native_scripts() == stepping_a_model
    assert [c.__name__ for p, c in classes.items() if p not in stepping_a_model] == ["CanDrive"]


def test_the_native_estimator_plays_the_recording_as_the_python_one_to_the_bit(ssp_dir: Path, tmp_path: Path) -> None:
    """Issue 21: the native User played no recordings (``source = playback: the native User FMU plays no
    recordings; use the Python FMU``); it plays the one it carries, and every FMU of the system is native."""
    python, native = tmp_path / "python.csv", tmp_path / "native.csv"
    system = str(ssp_dir / "Estimator.ssd")
    assert main(["run", system, "--stop-time", "34", "--output", str(python)]) == 0
    assert main(["run", system, "--stop-time", "34", "--output", str(native), "--native"]) == 0
    twins = {p.stem for p in (ssp_dir / "resources" / "native").glob("*.fmu")}
    assert {"User", "Wheelchair", "CasterEstimator"} <= twins
    a, b = Result.from_csv(python), Result.from_csv(native)
    assert a.names == b.names and len(a) == len(b) == 34001
    for name in a.names:
        assert np.array_equal(b[name], a[name]), f"{name}: first difference at row " \
            f"{int(np.argmax(b[name] != a[name]))}"
    moment = a["user.M_L"]
    assert np.ptp(moment) > 10.0 and np.all(moment[-1000:] == 0.0)  # the recording played, to its end
    assert np.ptp(a["chair.v"]) > 0.5  # and drove the chair


@pytest.mark.parametrize(("value", "expected"), [
    ("chair.m=-5", "component 'chair' failed at t = 0 s with status Error (variable 'm'): exiting initialization: "
                   "Wheelchair 'chair': initialization failed: ParameterError: ChairParams.m = -5.0 kg: must be > 0"),
    ("user.recording=files", "component 'user' failed at t = 0 s with status Error (variable 'recording'): exiting "
                             "initialization: User 'user': initialization failed: ParameterError: recording = files: "
                             "the native User FMU plays only the recordings it carries (propulsion)"),
])
def test_a_native_parameter_error_says_initialization_failed_once(ssp_dir: Path, value: str, expected: str,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 21: ``exiting initialization failed: User 'user': initialization failed: ...`` on every native
    parameter error; the native message is now the Python FMU's (tests/test_cli_errors.py)."""
    capsys.readouterr()
    assert main(["run", str(ssp_dir / "Estimator.ssd"), "--stop-time", "0.01", "--native", "--param", value]) == 2
    line = capsys.readouterr().err.strip()
    assert line.startswith("wcfmi: error: ") and expected in line, line
    assert line.count("initialization failed") == 1, line
