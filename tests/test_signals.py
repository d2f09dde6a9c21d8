"""Each model signal is declared once, as a NamedTuple field with its default, unit and description."""

from typing import NamedTuple

import pytest

from wcfmi.models.base import Model, Signal, signal
from wcfmi.models.biofeedback import Biofeedback
from wcfmi.models.caster import CasterEstimator
from wcfmi.models.compensator import Compensator
from wcfmi.models.motor import MotorPlant
from wcfmi.models.propulsion.playback import RecordingPlayback
from wcfmi.models.propulsion.synthetic import SyntheticUser
from wcfmi.models.pushrim import PushrimCompensator
from wcfmi.models.wheelchair import ChairInputs, Wheelchair

MODELS = (Biofeedback, CasterEstimator, Compensator, MotorPlant, RecordingPlayback, SyntheticUser,
          PushrimCompensator, Wheelchair)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.__name__)
def test_signal_tables_follow_the_fields(model):
    for table, fields in ((model.INPUTS, model.Inputs), (model.OUTPUTS, model.Outputs)):
        assert tuple(s.name for s in table) == fields._fields
        assert all(isinstance(s, Signal) and s.unit and s.description for s in table)
        # The defaults are plain floats again once the table is read: nothing but a float on the hot path.
        assert all(type(d) is float for d in fields._field_defaults.values())
        assert all(type(v) is float for v in fields())


def test_a_field_declares_its_default_unit_and_description():
    assert Wheelchair.INPUTS[2] == Signal("phi_L", "rad", "left caster angle, CCW from body x, 0 trailing "
                                                         "straight (WSC only)")
    assert ChairInputs() == (0.0, 0.0, 0.0, 0.0)
    assert ChairInputs(1.0).M_L == 1.0


def test_a_field_without_declaration_is_refused_naming_it():
    class Bare(NamedTuple):
        u: float = signal(0.0, "1", "declared")
        w: float = 0.0

    with pytest.raises(TypeError, match=r"Bare\.w: declare it as w: float = signal\(default, unit, description\)"):
        class _Broken(Model):  # type: ignore[type-arg]
            State = Inputs = Outputs = Bare

            def advance(self, state, inputs, h):
                return state

            def outputs(self, state):
                return state


def test_a_signal_with_an_unknown_unit_is_refused():
    with pytest.raises(KeyError, match=r"unit .furlong. is not in wcfmi\.units\.UNITS"):
        signal(0.0, "furlong", "no such unit")
