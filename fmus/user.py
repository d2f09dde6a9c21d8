"""FMU ``User``: the hand-moment source, a synthetic user or the playback of SmartWheel recordings."""

from typing import Any

from wcfmi.fmi import ModelSlave, Variable
from wcfmi.fmi.slave import parameter_variables
from wcfmi.models.hand import HandImpedance
from wcfmi.models.propulsion.playback import PlaybackParams
from wcfmi.models.propulsion.synthetic import SyntheticUser, SyntheticUserParams
from wcfmi.recordings.playback import RECORDING_CHOICES, SOURCES, user_model


class User(ModelSlave):
    """Wheel motion in; hand moments, forces and contact of both hands out (synthetic or played back)."""

    model = SyntheticUser
    parameters = SyntheticUserParams
    description = "Wheelchair user: synthetic periodic pushes (optionally with hand impedance) or recorded pushes"

    @classmethod
    def extra_variables(cls) -> tuple[Variable, ...]:
        """Source selector, recordings, hand impedance and playback settings."""
        return (
            Variable("source", "parameter", "Enumeration", None, "what drives the user", 1, items=SOURCES),
            Variable("recording", "parameter", "Enumeration", None, "playback: the files recording_L and "
                     "recording_R, or the SmartWheel propulsion trial the FMU carries, on both hands", 1,
                     items=RECORDING_CHOICES),
            Variable("recording_L", "parameter", "String", None, "playback: path of the left wheel's SmartWheel "
                     "recording (CSV export); empty: left hand off the rim", ""),
            Variable("recording_R", "parameter", "String", None, "playback: path of the right wheel's SmartWheel "
                     "recording (CSV export); empty: right hand off the rim", ""),
            Variable("hand_impedance", "parameter", "Boolean", None, "synthetic: couple the hands to the rims by "
                     "the impedance m_h, b_h, k_h (closed loop on the wheel motion)", False),
            *parameter_variables(HandImpedance),
            *parameter_variables(PlaybackParams),
        )

    def make_model(self, params: Any) -> Any:
        """The synthetic user, or the playback of the recordings (read here, when initialization ends)."""
        hand = HandImpedance(**{k: float(self.value(k)) for k in ("m_h", "b_h", "k_h")})
        playback = PlaybackParams(**{k: float(self.value(k)) for k in ("F_contact", "t_offset")})
        return user_model(self.item("source"), params,
                          hand=hand if self.value("hand_impedance") else None, playback=playback,
                          recording=self.item("recording"), recording_L=str(self.value("recording_L")),
                          recording_R=str(self.value("recording_R")))
