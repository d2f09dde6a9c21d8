"""The error tree of :mod:`wcfmi.errors`: the classes no other test names, each reached the way a user reaches it.

The FMU classes are caught inside the FMI entry points (none lets an exception escape): there the class is in
the message the FMU logs with status Error (``where: Class: message``), as a host sees it.
"""

from __future__ import annotations

import importlib.util
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import needs
from wcfmi.errors import (
    DefinitionError,
    FmuError,
    FmuTypeError,
    FolderNotEmptyError,
    MissingFileError,
    PackageFileError,
    StepError,
    Terminated,
    UnknownVariableError,
    UnsafePathError,
    WcfmiError,
)
from wcfmi.master import Component, Execution, Recorder
from wcfmi.ssp.package import open_package


def wheelchair_slave() -> Any:
    """The Wheelchair FMU's slave class of ``fmus/wheelchair.py``, instantiated as pythonfmu's binary would."""
    needs("pythonfmu")
    from wcfmi.fmi.builder import FMU_SCRIPTS

    spec = importlib.util.spec_from_file_location("wcfmi_test_errors_wheelchair", FMU_SCRIPTS / "wheelchair.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Wheelchair(instance_name="chair", resources=None)


def test_an_unknown_variable_a_wrong_type_and_a_foreign_state_are_fmu_errors() -> None:
    chair = wheelchair_slave()
    with pytest.raises(UnknownVariableError, match=r"^Wheelchair has no variable 'm_u'$") as unknown:
        chair.value("m_u")
    assert isinstance(unknown.value, FmuError) and isinstance(unknown.value, KeyError)
    m = chair._vr["m"]
    assert chair.get_integer([m]) == [0]  # the FMI entry point answers, and logs why as an Error
    assert f"get_integer: FmuTypeError: value reference(s) {m} (m: Real) are not of type Integer" in (
        chair.log_queue[-1].msg)
    assert issubclass(FmuTypeError, FmuError) and issubclass(FmuTypeError, TypeError)
    chair._set_fmu_state({"format": -1, "fmu": "Caster", "version": "0", "values": []})
    assert "set_fmu_state: FmuError: the state is of Caster 0" in chair.log_queue[-1].msg


def test_a_drive_setup_without_a_started_drive_is_a_definition_error() -> None:
    needs("can", "canopen")
    from wcfmi import ergometer

    with pytest.raises(DefinitionError, match=r"DriveErgometerSetup\.drive = None: must be a started DriveClient"):
        ergometer.DriveErgometerSetup().models()


def test_a_package_refuses_a_missing_member_a_full_folder_and_an_escaping_entry(tmp_path: Path) -> None:
    archive = tmp_path / "p.ssp"
    with zipfile.ZipFile(archive, "w") as z:
        z.writestr("SystemStructure.ssd", "<ssd/>")
    with open_package(archive) as package:
        with pytest.raises(MissingFileError, match=r"resources/Wheelchair\.fmu") as missing:
            package.read("resources/Wheelchair.fmu")
        assert isinstance(missing.value, FileNotFoundError)
        full = tmp_path / "full"
        full.mkdir()
        (full / "kept.txt").write_text("mine")
        with pytest.raises(FolderNotEmptyError, match="is not empty"):
            package.extract(full)
        assert [p.name for p in full.iterdir()] == ["kept.txt"]
        # the entries were checked when the archive was opened; extracting checks each again (an entry that
        # reaches the table some other way still cannot leave the folder)
        package._entries["../evil.txt"] = package._entries["SystemStructure.ssd"]
        with pytest.raises(UnsafePathError, match=r"would be written outside"):
            package.extract(tmp_path / "out")
    assert not (tmp_path / "evil.txt").exists()
    assert all(issubclass(c, PackageFileError) for c in (MissingFileError, FolderNotEmptyError, UnsafePathError))
    with pytest.raises(PackageFileError), open_package(archive) as package:  # one except for all three
        package.read("nothing")


class Ending(Component):
    """A component that ends the run at 0.25 s, the way an FMU does (Discard with fmi2Terminated)."""

    name = "ending"
    input_names, input_units, input_types = (), (), ()
    output_names, output_units, output_types = ("y",), ("1",), ("Real",)

    def __init__(self) -> None:
        self.inputs, self.outputs = np.zeros(0), np.zeros(1)

    def enter_initialization(self, start_time: float) -> None:
        """Nothing to set up."""

    def exit_initialization(self) -> None:
        """Nothing to take."""

    def do_step(self, time: float, step: float) -> None:
        if time + step > 0.25 + 1e-12:
            self.outputs[0] = 0.25
            raise Terminated(self.name, 0.25, "done")
        self.outputs[0] = time + step

    def close(self) -> None:
        """Nothing to release."""


def test_the_normal_end_of_a_run_is_not_an_error() -> None:
    """Terminated ends the run with its point recorded; ``except StepError`` (or WcfmiError) does not catch it."""
    assert not issubclass(Terminated, StepError) and not issubclass(Terminated, WcfmiError)
    recorder = Recorder()
    with Execution([Ending()], [], step=0.1) as execution:
        info = execution.run(1.0, observers=[recorder])
    assert info.ended_by == "ending" and info.end_time == 0.25 and info.steps == 3
    assert recorder.result()["time"].tolist() == [0.0, 0.1, 0.2, 0.25]
    component = Ending()
    with pytest.raises(Terminated, match=r"^component 'ending' ended the run at t = 0\.25 s \(fmi2Terminated\)$"):
        try:
            component.do_step(0.3, 0.1)
        except StepError:  # a caller's handler of failures: the end is not one
            pytest.fail("except StepError caught the normal end of a run")
