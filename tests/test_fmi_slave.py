"""Tier (b): the FMU classes in-process (no binary): variable tables, XML, exception safety, state, playback."""

from __future__ import annotations

import importlib.util
import json
import math
from types import ModuleType
from typing import Any
from xml.etree.ElementTree import Element, SubElement

import numpy as np
import pytest

from conftest import PROPULSION_CSV, needs

needs("pythonfmu")

from pythonfmu.enums import Fmi2Status  # noqa: E402

from wcfmi.errors import ParameterError, RecordingError  # noqa: E402
from wcfmi.fmi.builder import FMU_SCRIPTS, runtime_sources  # noqa: E402
from wcfmi.fmi.description import Variable, complete, guid, unit_definitions  # noqa: E402
from wcfmi.fmi.embedding import rewrite_imports  # noqa: E402
from wcfmi.models.propulsion.playback import PlaybackParams, RecordingPlayback, Track  # noqa: E402
from wcfmi.models.propulsion.synthetic import SyntheticUser, SyntheticUserParams, UserInputs  # noqa: E402
from wcfmi.models.wheelchair import ChairParams, Wheelchair  # noqa: E402
from wcfmi.recordings.playback import read_track, user_model  # noqa: E402


def _script(stem: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"wcfmi_test_script_{stem}", FMU_SCRIPTS / f"{stem}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def chair_class() -> Any:
    return _script("wheelchair").Wheelchair


@pytest.fixture
def chair(chair_class: Any) -> Any:
    return chair_class(instance_name="t", resources=None)


def _vr(slave: Any, name: str) -> int:
    return int(slave._vr[name])


def _statuses(slave: Any) -> list[int]:
    return [int(m.status) for m in slave.log_queue]


def test_variables_come_from_the_model_tables(chair: Any) -> None:
    table = chair.variable_table()
    inputs = [v for v in table if v.causality == "input"]
    outputs = [v for v in table if v.causality == "output"]
    assert [(v.name, v.unit, v.description) for v in inputs] == [tuple(s) for s in Wheelchair.INPUTS]
    assert [(v.name, v.unit, v.description) for v in outputs] == [tuple(s) for s in Wheelchair.OUTPUTS]
    params = {v.name: v for v in table if v.causality == "parameter"}
    assert params["m"].unit == "kg" and params["m"].min == 0.0 and params["m"].max is None
    assert params["slope"].min == pytest.approx(-math.pi / 2) and params["slope"].display_unit == "deg"
    assert params["dynamics"].type == "Enumeration" and params["dynamics"].items == ("WSC", "WSL", "IRE")
    assert params["dynamics"].start == 1  # WSC, the first item


def test_output_starts_are_the_outputs_at_rest(chair: Any) -> None:
    model = Wheelchair(ChairParams())
    expected = model.outputs(model.initial_state())
    assert [v.start for v in chair._table if v.causality == "output"] == list(expected)


def test_guid_and_description_are_deterministic(chair_class: Any) -> None:
    a = chair_class(instance_name="a").to_xml()
    b = chair_class(instance_name="b").to_xml()
    assert a.get("guid") == b.get("guid") == str(guid("Wheelchair", "0.1.0"))
    assert a.get("generationDateAndTime") == "2026-01-01T00:00:00Z"
    real = a.find("ModelVariables/ScalarVariable[@name='J_G']/Real")
    assert real is not None and real.get("unit") == "kg.m2" and real.get("start") == "5.0"


def test_unit_definitions_hold_exponents_and_display_units() -> None:
    root = unit_definitions(["rad/s", "N.m", "rad/s"])
    assert [u.get("name") for u in root] == ["N.m", "rad/s"]
    speed = root[1]
    assert speed[0].attrib == {"rad": "1", "s": "-1"}
    assert [d.get("name") for d in speed.findall("DisplayUnit")] == ["rpm", "deg/s"]


def test_complete_refuses_a_table_that_does_not_match() -> None:
    root = Element("fmiModelDescription")
    SubElement(root, "CoSimulation")
    SubElement(SubElement(root, "ModelVariables"), "ScalarVariable", name="a")
    with pytest.raises(ValueError, match="disagree"):
        complete(root, [Variable("b", "input", "Real", "1", "b", 0.0)])


def test_a_step_steps_the_model(chair: Any) -> None:
    chair.setup_experiment(0.0)
    chair.enter_initialization_mode()
    chair.exit_initialization_mode()
    chair.set_real([_vr(chair, "M_L"), _vr(chair, "M_R")], [10.0, 10.0])
    assert chair.do_step(0.0, 1e-3) is True
    model = Wheelchair(ChairParams())
    _, y = model.step(model.initial_state(), (10.0, 10.0, 0.0, 0.0), 1e-3)
    assert chair.get_real([_vr(chair, "v")]) == [y.v]
    assert chair.log_queue == []


@pytest.mark.parametrize("call", [
    lambda s: s.get_real([999]),
    lambda s: s.get_real([0]),  # the Enumeration parameter "dynamics"
    lambda s: s.get_integer([1]),
    lambda s: s.get_boolean([1]),
    lambda s: s.get_string([5, 999]),
    lambda s: s.set_real([999], [1.0]),
    lambda s: s.set_real([1, 2], [1.0]),
    lambda s: s.set_real([s._vr["v"]], [1.0]),  # an output
    lambda s: s.set_integer([1], [3]),
    lambda s: s.set_boolean([1], [True]),
    lambda s: s.set_string([1], ["x"]),
    lambda s: s.setup_experiment("not a time"),
    lambda s: s._set_fmu_state({"format": 99}),
    lambda s: s._set_fmu_state("garbage"),
    lambda s: s._set_fmu_state(s._fmu_state_from_bytes(b"\xff not json")),
])
def test_no_exception_escapes_an_entry_point(chair: Any, call: Any) -> None:
    result = call(chair)  # must not raise
    if isinstance(result, list):
        assert len(result) in (1, 2)
    assert Fmi2Status.error in _statuses(chair)
    assert chair.do_step(0.0, 1e-3) is False  # the instance is now in the error state
    assert "step refused" in chair.log_queue[-1].msg


def test_wrong_length_results_keep_their_length(chair: Any) -> None:
    assert len(chair.get_real([999, 998, 997])) == 3
    assert all(math.isnan(x) for x in chair.get_real([999, 998]))


def test_serialization_never_raises(chair: Any) -> None:
    assert json.loads(chair._fmu_state_to_bytes({"x": object()}))["error"].startswith("the state could not")
    assert chair._fmu_state_from_bytes(b"[1, 2]") == {"error": "the serialized state is not a JSON object"}


def test_fixed_parameters_cannot_change_after_initialization(chair: Any) -> None:
    chair.exit_initialization_mode()
    chair.set_real([_vr(chair, "m")], [50.0])
    assert "fixed" in chair.log_queue[-1].msg and chair.log_queue[-1].status == Fmi2Status.error


def test_an_invalid_parameter_names_the_variable_and_value(chair: Any) -> None:
    chair.set_real([_vr(chair, "r")], [-0.3])
    chair.exit_initialization_mode()
    message = chair.log_queue[-1].msg
    assert chair.log_queue[-1].status == Fmi2Status.error
    assert "initialization failed" in message and "ChairParams.r = -0.3 m: must be > 0" in message


def test_a_nan_input_is_a_discard_and_keeps_the_state(chair: Any) -> None:
    chair.exit_initialization_mode()
    chair.set_real([_vr(chair, "M_R")], [math.nan])
    assert chair.do_step(0.0, 1e-3) is False
    assert chair.log_queue[-1].status == Fmi2Status.discard and "M_R = nan N.m" in chair.log_queue[-1].msg
    chair.set_real([_vr(chair, "M_R")], [1.0])
    assert chair.do_step(0.0, 1e-3) is True


def test_percent_signs_are_escaped_for_printf_hosts() -> None:
    bio = _script("biofeedback").Biofeedback(instance_name="b")
    bio._report(Fmi2Status.warning, "MEF = 50 %")
    assert bio.log_queue[-1].msg.endswith("MEF = 50 %%")


def test_state_is_restored_in_a_fresh_instance(chair_class: Any) -> None:
    a = chair_class(instance_name="a")
    a.exit_initialization_mode()
    a.set_real([_vr(a, "M_L")], [5.0])
    for k in range(10):
        a.do_step(k * 1e-3, 1e-3)
    blob = a._fmu_state_to_bytes(a._get_fmu_state())
    b = chair_class(instance_name="b")
    b._set_fmu_state(b._fmu_state_from_bytes(blob))
    assert b.get_real(list(b._outputs)) == a.get_real(list(a._outputs))
    a.do_step(0.01, 1e-3)
    b.do_step(0.01, 1e-3)
    assert b.get_real(list(b._outputs)) == a.get_real(list(a._outputs)) and b.log_queue == []


def test_a_state_of_other_parameters_rebuilds_the_model(chair_class: Any) -> None:
    a = chair_class(instance_name="a")
    a.set_integer([_vr(a, "dynamics")], [2])
    a.exit_initialization_mode()
    b = chair_class(instance_name="b")
    b.exit_initialization_mode()
    b._set_fmu_state(a._get_fmu_state())
    assert b._model.params.dynamics == "WSL" and b.log_queue == []


def test_a_state_of_another_fmu_is_refused(chair: Any) -> None:
    bio = _script("biofeedback").Biofeedback(instance_name="b")
    chair._set_fmu_state(bio._get_fmu_state())
    assert "not of Wheelchair" in chair.log_queue[-1].msg


# --- the User FMU and the playback ---------------------------------------------------------------------


def test_playback_interpolates_and_is_zero_outside_the_recording() -> None:
    track = Track(np.array([0.0, 0.1, 0.2]), np.array([[0.0, 0, 0, 0, 0], [4.0, 2, 0, 0, 1], [8.0, 4, 0, 0, 1]]))
    play = RecordingPlayback(PlaybackParams(t_offset=0.05), right=track)
    state = play.initial_state()
    values = []
    for k in range(30):
        state, y = play.step(state, UserInputs(), 0.01, k * 0.01)
        values.append((y.M_L, y.M_R, y.Fx_R, y.contact_R))
    assert values[4] == pytest.approx((0.0, 0.0, 0.0, 0.0))  # t = 0.05 s: the recording starts
    assert values[9][1] == pytest.approx(2.0) and values[9][3] == 1.0  # t = 0.10 s
    assert values[24] == (0.0, 8.0, 4.0, 1.0)  # t = 0.25 s: last sample
    assert values[29] == (0.0, 0.0, 0.0, 0.0)  # after the end: hands off


def test_read_track_from_the_test_recording() -> None:
    track = read_track(PROPULSION_CSV, 5.0)
    assert track.columns.shape == (len(track.time), 5) and track.columns[:, 4].any()


def test_user_model_choices_and_errors() -> None:
    params = SyntheticUserParams()
    assert isinstance(user_model("synthetic", params), SyntheticUser)
    assert isinstance(user_model("playback", params, recording_R=str(PROPULSION_CSV)), RecordingPlayback)
    with pytest.raises(ParameterError, match="source = 'other'"):
        user_model("other", params)
    with pytest.raises(ParameterError, match="needs recording_L or recording_R"):
        user_model("playback", params)
    with pytest.raises(RecordingError, match="no such recording"):
        user_model("playback", params, recording_L="/nonexistent.csv")
    with pytest.raises(ParameterError, match="recording = 'other': must be one of files, propulsion"):
        user_model("playback", params, recording="other")


def test_user_fmu_declares_its_extra_parameters() -> None:
    user = _script("user").User(instance_name="u")
    names = [v.name for v in user._table if v.causality == "parameter"]
    assert {"source", "recording_L", "recording_R", "hand_impedance", "m_h", "F_contact"} <= set(names)
    user.set_integer([_vr(user, "source")], [2])  # playback
    user.set_string([_vr(user, "recording_L")], [str(PROPULSION_CSV)])
    user.exit_initialization_mode()
    assert isinstance(user._model, RecordingPlayback) and user.log_queue == []


def test_user_fmu_plays_the_recording_it_carries_on_both_hands() -> None:
    # Issue 11 item 5: the recording inside the FMU that plays it, picked by an Enumeration (no String, no file
    # under the SSP's resources/): the same track as the test copy of the trial, on both hands.
    user = _script("user").User(instance_name="u")
    user.set_integer([_vr(user, "source"), _vr(user, "recording")], [2, 2])  # playback, propulsion
    user.exit_initialization_mode()
    model, expected = user._model, read_track(PROPULSION_CSV, 5.0)
    assert isinstance(model, RecordingPlayback) and user.log_queue == []
    for track in model.tracks:
        assert np.array_equal(track.time, expected.time) and np.array_equal(track.columns, expected.columns)


def test_an_enumeration_is_an_integer_to_the_binary_and_an_item_to_the_model(chair_class: Any) -> None:
    # Issue 11 item 5: a model selector is an Enumeration (FMI 2.0 TypeDefinitions), set through fmi2SetInteger.
    root = chair_class(instance_name="x").to_xml()
    items = [(i.get("name"), i.get("value")) for i in root.findall("TypeDefinitions/SimpleType[@name='dynamics']"
                                                                     "/Enumeration/Item")]
    assert items == [("WSC", "1"), ("WSL", "2"), ("IRE", "3")]
    variable = root.find("ModelVariables/ScalarVariable[@name='dynamics']")
    assert variable is not None and variable.find("Integer") is None and variable.get("variability") == "fixed"
    assert variable.find("Enumeration").attrib == {"declaredType": "dynamics", "start": "1"}
    chair = chair_class(instance_name="ire")
    assert chair.get_integer([_vr(chair, "dynamics")]) == [1]
    chair.set_integer([_vr(chair, "dynamics")], [3])
    chair.exit_initialization_mode()
    assert chair._model.params.dynamics == "IRE" and chair.log_queue == []
    bad = chair_class(instance_name="bad")
    bad.set_integer([_vr(bad, "dynamics")], [4])
    bad.exit_initialization_mode()
    assert _statuses(bad) == [int(Fmi2Status.error)]
    assert "ChairParams.dynamics = 4: must be one of 1 (WSC), 2 (WSL), 3 (IRE) (dynamic model:" in \
        bad.log_queue[0].msg


# --- builder pieces -----------------------------------------------------------------------------------


def test_imports_are_rewritten_to_the_embedded_package() -> None:
    source = "import wcfmi\nfrom wcfmi.models import x\n    import wcfmi.units as u\nimport wcfmix\n# wcfmi.units"
    assert rewrite_imports(source, "wcfmi_1_2") == (
        "import wcfmi_1_2\nfrom wcfmi_1_2.models import x\n    import wcfmi_1_2.units as u\nimport wcfmix\n"
        "# wcfmi.units")


def test_the_builder_stays_out_of_the_fmus() -> None:
    paths = [path for path, _ in runtime_sources()]
    assert "fmi/slave.py" in paths and "models/wheelchair.py" in paths
    assert not any(p.startswith(("fmi/builder", "cli")) for p in paths)
