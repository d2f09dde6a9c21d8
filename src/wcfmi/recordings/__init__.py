"""Recorded files read into arrays: the instrumented-wheel (SmartWheel) readers and the tracks the ``User`` plays back.

The I/O lives here so that :mod:`wcfmi.models` stays pure physics: the models take arrays, this package makes
them from files.
"""

from wcfmi.recordings.smartwheel import (
    CALIBRATIONS,
    SMARTWHEEL_123,
    Calibration,
    PushrimRecording,
    read_smartwheel,
    read_smartwheel_csv,
    read_smartwheel_sd,
    wheel_velocity,
)

__all__ = [
    "CALIBRATIONS",
    "SMARTWHEEL_123",
    "Calibration",
    "PushrimRecording",
    "read_smartwheel",
    "read_smartwheel_csv",
    "read_smartwheel_sd",
    "wheel_velocity",
]
