"""The velocity-prediction error of a chair model on a trial (thesis 4.6.2): one run of a sensitivity sweep.

The prediction is the identification's output-error model (:func:`wcfmi.identify.predict.speed_error`: the
chair driven by the trial's measured hand moments, compared through the trial's speed measurement), so a
sensitivity and a fit judge the same error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from wcfmi.errors import InputError
from wcfmi.identify.predict import speed_error
from wcfmi.identify.trial import Trial, from_recording
from wcfmi.models.wheelchair import ChairParams
from wcfmi.recordings import PushrimRecording

__all__ = ["Trial", "chair_params", "trial_from_recording", "velocity_prediction_error"]


def trial_from_recording(recording: PushrimRecording, *, stop_time: float | None = None) -> Trial:
    """A one-wheel :class:`~wcfmi.identify.trial.Trial`, symmetric pushing assumed, up to ``stop_time`` [s]."""
    trial = from_recording(recording)
    return trial if stop_time is None else trial.window(float(trial.time[0]), stop_time, name=trial.name)


def chair_params(params: Mapping[str, Any]) -> ChairParams:
    """The :class:`~wcfmi.models.wheelchair.ChairParams` of the ``chair.field`` entries of ``params``."""
    other = sorted(k for k in params if "." in k and not k.startswith("chair."))
    if other:
        raise InputError(f"parameter {other[0]!r}: the velocity prediction takes chair.* parameters only")
    return ChairParams(**{k.removeprefix("chair."): v for k, v in params.items() if k.startswith("chair.")})


def velocity_prediction_error(params: Mapping[str, Any], *, trial: Trial) -> dict[str, float]:
    """RMS error of the predicted ground speed of the measured wheels: ``rms_error`` [m/s], ``rms_error_pct``.

    ``rms_error_pct`` is RMS(e)/RMS(v_measured) [%] (models.md §2, identification). Use it in a sweep as
    ``functools.partial(velocity_prediction_error, trial=trial)``.
    """
    chosen = chair_params(params)
    error = speed_error(chosen, trial)
    measured = chosen.r * trial.measured_speeds()
    rms = math.sqrt(float(np.mean(error**2)))
    return {"rms_error": rms, "rms_error_pct": 100.0 * rms / math.sqrt(float(np.mean(measured**2)))}
