"""Playback of recorded pushrim kinetics as a hand-moment source, with the connectors of the synthetic user.

The ``User`` FMU is either the synthetic user (:class:`~wcfmi.models.propulsion.synthetic.SyntheticUser`) or
this playback of instrumented-wheel recordings (one per side), so that a system connects one ``User`` whatever
drives it. No physics here: the recorded samples are interpolated linearly in time at the end of each step;
before the first and after the last sample the hand is off the rim (all zero). No files either: the tracks are
arrays, which :mod:`wcfmi.recordings.playback` reads from the recordings.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wcfmi.models.base import Model, Parameters, param, step_end
from wcfmi.models.propulsion.synthetic import UserInputs, UserOutputs

_new = tuple.__new__


@dataclass(frozen=True)
class PlaybackParams(Parameters):
    """How recorded kinetics become the user's outputs."""

    F_contact: float = param(5.0, "N", "total hand force above which a recorded hand counts as on the rim "
                             "(playback)", ge=0.0)
    t_offset: float = param(0.0, "s", "simulation time at which the recordings start (playback)")


class Track(NamedTuple):
    """One side's recording: sample times [s] and columns Mz [N.m], Fx, Fy, Fz [N], contact [1]."""

    time: NDArray[np.float64]
    columns: NDArray[np.float64]


class PlaybackState(NamedTuple):
    """The outputs at the current time (time is the master's ``t``): a pure source, M_free = M, no impedance.

    K_h is 0, and so is its rest angle θ_ref.
    """

    M_L: float = 0.0
    M_R: float = 0.0
    Fx_L: float = 0.0
    Fx_R: float = 0.0
    Fy_L: float = 0.0
    Fy_R: float = 0.0
    Fz_L: float = 0.0
    Fz_R: float = 0.0
    contact_L: float = 0.0
    contact_R: float = 0.0
    M_free_L: float = 0.0
    M_free_R: float = 0.0
    K_h_L: float = 0.0
    K_h_R: float = 0.0
    B_h_L: float = 0.0
    B_h_R: float = 0.0
    I_h_L: float = 0.0
    I_h_R: float = 0.0
    theta_ref_L: float = 0.0
    theta_ref_R: float = 0.0


class RecordingPlayback(Model[PlaybackParams, PlaybackState, UserInputs, UserOutputs]):
    """Recorded hand kinetics played back on the connectors of the synthetic user (inputs are ignored).

    Parameters
    ----------
    params
        Contact threshold and start time.
    left, right
        The recordings of each side (:func:`wcfmi.recordings.playback.read_track`); None: that hand stays
        off the rim.

    Examples
    --------
    >>> import numpy as np
    >>> track = Track(np.array([0.0, 1.0]), np.array([[0.0, 0, 0, 0, 0], [10.0, 0, 0, 0, 1]]))
    >>> play = RecordingPlayback(PlaybackParams(), left=track)
    >>> state, y = play.step(play.initial_state(), UserInputs(), 0.5)
    >>> y.M_L, y.M_R
    (5.0, 0.0)
    """

    State = PlaybackState
    Inputs = UserInputs
    Outputs = UserOutputs

    def __init__(self, params: PlaybackParams | None = None, *, left: Track | None = None,
                 right: Track | None = None) -> None:
        super().__init__(params or PlaybackParams())
        self.tracks = (left, right)

    def _sample(self, track: Track | None, t: float) -> tuple[float, ...]:
        """One side's (Mz, Fx, Fy, Fz, contact) at recording time t: linear in time, contact of the nearest sample."""
        if track is None or not track.time[0] <= t <= track.time[-1]:
            return (0.0,) * 5
        time, columns = track.time, track.columns
        if len(time) == 1:
            return tuple(columns[0].tolist())
        k = min(max(int(np.searchsorted(time, t, side="right")) - 1, 0), len(time) - 2)
        w = (t - time[k]) / (time[k + 1] - time[k])
        values = (columns[k] + w * (columns[k + 1] - columns[k])).tolist()
        values[4] = float(columns[k if w < 0.5 else k + 1, 4])
        return tuple(values)

    def advance_at(self, state: PlaybackState, inputs: UserInputs, t: float, h: float) -> PlaybackState:
        """Sample both recordings at the step's end (:func:`~wcfmi.models.base.step_end` of the master's t)."""
        t = step_end(t, h) - self.params.t_offset
        m_l, fx_l, fy_l, fz_l, c_l = self._sample(self.tracks[0], t)
        m_r, fx_r, fy_r, fz_r, c_r = self._sample(self.tracks[1], t)
        return _new(PlaybackState, (m_l, m_r, fx_l, fx_r, fy_l, fy_r, fz_l, fz_r, c_l, c_r, m_l, m_r,
                                    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))

    def outputs(self, state: PlaybackState) -> UserOutputs:
        """The sampled values kept in the state."""
        return _new(UserOutputs, state)

    def initial_state(self, **values: float) -> PlaybackState:
        """At the start: the recordings sampled at t = 0 (unless overridden by keyword)."""
        m_l, fx_l, fy_l, fz_l, c_l = self._sample(self.tracks[0], -self.params.t_offset)
        m_r, fx_r, fy_r, fz_r, c_r = self._sample(self.tracks[1], -self.params.t_offset)
        start = {"M_L": m_l, "M_R": m_r, "Fx_L": fx_l, "Fx_R": fx_r, "Fy_L": fy_l, "Fy_R": fy_r,
                 "Fz_L": fz_l, "Fz_R": fz_r, "contact_L": c_l, "contact_R": c_r, "M_free_L": m_l, "M_free_R": m_r}
        state: PlaybackState = super().initial_state(**{**start, **values})
        return state
