"""The velocity-prediction error of a chair model on a trial (thesis 4.6.2): one run of a sensitivity sweep.

A :class:`Trial` holds measured hand moments and wheel speeds. :func:`velocity_prediction_error` predicts the
wheel speeds from the moments with the chair's parameters and returns the RMS error. The prediction is
:func:`predict_wheel_speeds`, a stand-in to be replaced by ``wcfmi.identify.predict_wheel_speeds`` (the output-
error model of the identification) once it exists: the one place to change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import InputError
from wcfmi.models.wheelchair import ChairParams, Wheelchair
from wcfmi.recordings import PushrimRecording, wheel_velocity

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Trial:
    """Measured propulsion: time [s], hand moments M_L, M_R [N.m], wheel speeds omega_L, omega_R [rad/s]."""

    source: str
    time: FloatArray
    M_L: FloatArray
    M_R: FloatArray
    omega_L: FloatArray
    omega_R: FloatArray


def trial_from_recording(recording: PushrimRecording, *, stop_time: float | None = None) -> Trial:
    """A :class:`Trial` from one instrumented wheel, symmetric pushing assumed: both sides get its Mz and speed.

    The speed is :func:`~wcfmi.recordings.wheel_velocity` of the wheel angle; ``stop_time`` [s] keeps the
    samples up to it (None: all).
    """
    if recording.moments is None:
        raise InputError(f"{recording.source}: no moments in the recording (an SD file: compute them first)")
    keep = slice(None) if stop_time is None else recording.time <= stop_time
    omega = wheel_velocity(recording.angle, sample_rate=recording.sample_rate)[keep]
    Mz = np.asarray(recording.moments[:, 2])[keep]
    return Trial(recording.source, np.asarray(recording.time[keep]), Mz, Mz, omega, omega)


def chair_params(params: Mapping[str, Any]) -> ChairParams:
    """The :class:`~wcfmi.models.wheelchair.ChairParams` of the ``chair.field`` entries of ``params``."""
    other = sorted(k for k in params if "." in k and not k.startswith("chair."))
    if other:
        raise InputError(f"parameter {other[0]!r}: the velocity prediction takes chair.* parameters only")
    return ChairParams(**{k.removeprefix("chair."): v for k, v in params.items() if k.startswith("chair.")})


def predict_wheel_speeds(params: Mapping[str, Any], trial: Trial) -> tuple[FloatArray, FloatArray]:
    """Wheel speeds ω_L, ω_R [rad/s] of the chair (``chair.field`` entries of ``params``) from the trial's moments.

    Stand-in for ``wcfmi.identify.predict_wheel_speeds``: the :class:`~wcfmi.models.wheelchair.Wheelchair` from
    the trial's first measured speeds, the moments held over each sample.
    """
    chosen = chair_params(params)
    chair = Wheelchair(chosen.replace(v0=chosen.r * (trial.omega_L[0] + trial.omega_R[0]) / 2.0))
    result = chair.simulate(trial.time, M_L=trial.M_L, M_R=trial.M_R)
    return np.asarray(result["omega_L"]), np.asarray(result["omega_R"])


def velocity_prediction_error(params: Mapping[str, Any], *, trial: Trial) -> dict[str, float]:
    """RMS error of the predicted wheel speeds, both wheels: ``rms_error`` [m/s] (at the tyre), ``rms_error_pct``.

    ``rms_error_pct`` is RMS(e)/RMS(v_measured) [%] (models.md §2, identification). Use it in a sweep as
    ``functools.partial(velocity_prediction_error, trial=trial)``.
    """
    r = chair_params(params).r
    pred_L, pred_R = predict_wheel_speeds(params, trial)
    error = r * np.concatenate([pred_L - trial.omega_L, pred_R - trial.omega_R])
    measured = r * np.concatenate([trial.omega_L, trial.omega_R])
    rms = math.sqrt(float(np.mean(error**2)))
    return {"rms_error": rms, "rms_error_pct": 100.0 * rms / math.sqrt(float(np.mean(measured**2)))}
