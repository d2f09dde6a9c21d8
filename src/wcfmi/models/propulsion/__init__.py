"""Hand-moment sources (synthetic user, playback of recorded kinetics) and per-push analysis.

The recorded files themselves are read by :mod:`wcfmi.recordings`.
"""

from wcfmi.models.propulsion.pushes import Pushes, PushParams, detect_pushes, push_metrics
from wcfmi.models.propulsion.synthetic import SyntheticUser, SyntheticUserParams

__all__ = [
    "PushParams",
    "Pushes",
    "SyntheticUser",
    "SyntheticUserParams",
    "detect_pushes",
    "push_metrics",
]
