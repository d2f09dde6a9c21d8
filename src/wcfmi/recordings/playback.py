"""The recordings the ``User`` FMU plays back: SmartWheel files read into tracks, and the FMU's model chosen.

:class:`~wcfmi.models.propulsion.playback.RecordingPlayback` plays arrays; this module reads them from files
(:mod:`wcfmi.recordings.smartwheel`) and picks the synthetic user or the playback (:func:`user_model`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import ParameterError, RecordingError
from wcfmi.models.hand import HandImpedance
from wcfmi.models.propulsion.playback import PlaybackParams, RecordingPlayback, Track
from wcfmi.models.propulsion.synthetic import SyntheticUser, SyntheticUserParams
from wcfmi.recordings.smartwheel import read_smartwheel_csv, read_smartwheel_sd

BUNDLED = {"propulsion": "pushrimkinetics_propulsion.csv"}
"""The recordings that travel with this module (``data/`` beside it, inside the ``User`` FMU: a SmartWheel
propulsion trial by Félix Chénier, Kinetics Toolkit, Apache-2.0, with its ``LICENSE.txt`` and ``NOTICE.txt``), by
the name the ``User`` FMU's ``recording`` parameter gives them."""

RECORDING_CHOICES = ("files", *BUNDLED)
"""What the ``User`` FMU plays back: the files ``recording_L`` and ``recording_R`` name, or a recording it carries
on both hands (an SSP then needs neither a String parameter nor a file of its own)."""


def read_track(path: str | Path, F_contact: float) -> Track:
    """Read a SmartWheel recording (CSV export, or SD-card file with forces) as a :class:`Track`.

    Raises
    ------
    RecordingError
        The file is missing, malformed, or holds raw channels only (naming the file).
    """
    time, kinetics = read_kinetics(path)
    contact = (kinetics[:, 4] > F_contact).astype(np.float64)
    return Track(time, np.column_stack([kinetics[:, :4], contact]))


def read_kinetics(path: str | Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A SmartWheel recording's sample times [s] and columns Mz [N.m], Fx, Fy, Fz [N] and |F| [N].

    What :func:`read_track` thresholds by F_contact (the native User FMU carries this table, and compares |F|
    with its parameter F_contact as read_track does). Raises as read_track.
    """
    source = Path(path)
    if not source.is_file():
        raise RecordingError(f"{source}: no such recording file")
    recording = read_smartwheel_csv(source) if source.suffix.lower() == ".csv" else read_smartwheel_sd(source)
    if recording.forces is None or recording.moments is None:
        raise RecordingError(f"{source}: the recording holds raw channels only (no forces and moments); export "
                             "it as CSV or compute them with calculate_forces_and_moments(calibration)")
    forces, mz = np.asarray(recording.forces), np.asarray(recording.moments)[:, 2]
    columns = np.column_stack([mz, forces, np.sqrt(np.sum(forces * forces, axis=1))])
    if not np.all(np.isfinite(columns)):
        raise RecordingError(f"{source}: the recording holds NaN or infinite forces or moments")
    return np.asarray(recording.time, dtype=np.float64), columns


SOURCES = ("synthetic", "playback")
"""What drives the ``User`` FMU."""


def bundled_recording(name: str) -> Path:
    """The file ``data/<name>`` of this package, in a copy of it that exists.

    Inside an FMU the package is imported once per process, from the first FMU a host extracted, and hosts
    delete those folders: ``__file__`` may name a gone one, the package's search path (refreshed at each
    instantiation, :func:`wcfmi.fmi.slave.refresh_package_paths`) the live ones, the instantiated FMU's first.
    """
    package = sys.modules[__name__.rpartition(".")[0]]
    for folder in [*getattr(package, "__path__", []), str(Path(__file__).parent)]:
        if (Path(folder) / "data" / name).is_file():
            return Path(folder) / "data" / name
    raise RecordingError(f"data/{name}: no copy of {package.__name__} that exists holds it")


def user_model(source: str, params: SyntheticUserParams, *, hand: HandImpedance | None = None,
               playback: PlaybackParams | None = None, recording: str = "files", recording_L: str = "",
               recording_R: str = "") -> SyntheticUser | RecordingPlayback:
    """The model behind the ``User`` FMU: the synthetic user, or the playback of one recording per side.

    ``recording`` is one of :data:`RECORDING_CHOICES`: ``files`` plays the files ``recording_L``, ``recording_R``
    (paths; empty: that hand off the rim), another one the recording of :data:`BUNDLED` on both hands.

    Raises
    ------
    ParameterError
        ``source`` is not one of :data:`SOURCES`, ``recording`` not one of :data:`RECORDING_CHOICES`, or
        playback of files without any.
    RecordingError
        A recording is missing or malformed (the reader's message, naming file, line and column).
    """
    if source == "synthetic":
        return SyntheticUser(params, hand=hand)
    if source != "playback":
        raise ParameterError(f"source = {source!r}: must be one of {', '.join(SOURCES)} (what drives the user)")
    if recording != "files":
        if recording not in BUNDLED:
            raise ParameterError(f"recording = {recording!r}: must be one of {', '.join(RECORDING_CHOICES)}")
        recording_L = recording_R = str(bundled_recording(BUNDLED[recording]))
    if not recording_L and not recording_R:
        raise ParameterError("source = 'playback' needs recording_L or recording_R: the path of a SmartWheel "
                             "recording (a side without one keeps its hand off the rim)")
    play = playback or PlaybackParams()
    left = read_track(recording_L, play.F_contact) if recording_L else None
    right = read_track(recording_R, play.F_contact) if recording_R else None
    return RecordingPlayback(play, left=left, right=right)
