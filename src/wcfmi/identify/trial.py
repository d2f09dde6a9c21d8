"""A trial to fit: hand moments and measured wheel speeds on one time base (models.md §0 conventions)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import InputError
from wcfmi.recordings.smartwheel import SAMPLE_RATE, TICKS_PER_REVOLUTION, PushrimRecording, wheel_velocity

Array = NDArray[np.float64]

MZ_RESOLUTION = 0.0234999
"""Mz per raw count of the SmartWheel used in the test data [N.m] (its gain g5, recordings README)."""


@dataclass(frozen=True)
class Trial:
    """Hand moments [N.m] (held over each sample), measured wheel speeds [rad/s], on ``time`` [s].

    ``measured`` names the wheels whose speed was measured (``("L", "R")``, or one side with symmetric pushing
    assumed: both wheels then carry that side's moment and speed). ``phi_L0``, ``phi_R0`` [rad] are the casters'
    angles at the start (WSC; 0: trailing). ``filtered``: the speeds are the SmartWheel's estimate from the
    wheel angle at 240 Hz (:func:`~wcfmi.recordings.smartwheel.wheel_velocity`), which a prediction must go
    through too before it is compared (:func:`as_measured`): its smoothing of the pushes' harmonics would
    otherwise bias the fit (yaw inertia by 0.6 %, μ_c by 2 %). ``start`` = (ω_L, ω_R) [rad/s] at time[0]
    where known (a simulation's), else the first measured sample's speeds (a filtered estimate near rest is
    off by a few mm/s, enough to start a Coulomb chair rolling the wrong way): output error then fits them
    (:func:`~wcfmi.identify.output_error.fit_output_error`).
    """

    name: str
    time: Array
    M_L: Array
    M_R: Array
    omega_L: Array
    omega_R: Array
    measured: tuple[str, ...] = ("L", "R")
    phi_L0: float = 0.0
    phi_R0: float = 0.0
    filtered: bool = False
    start: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        n = len(self.time)
        for name in ("M_L", "M_R", "omega_L", "omega_R"):
            values = getattr(self, name)
            if len(values) != n or not np.all(np.isfinite(values)):
                raise InputError(f"trial {self.name}: {name} must be {n} finite samples, like time")
        if n < 3 or not np.all(np.diff(self.time) > 0.0):
            raise InputError(f"trial {self.name}: time must hold at least 3 increasing samples [s]")

    def __len__(self) -> int:
        return len(self.time)

    @property
    def rate(self) -> float:
        """Sampling rate [Hz] (from the mean step)."""
        return float((len(self.time) - 1) / (self.time[-1] - self.time[0]))

    def window(self, start: float, stop: float, name: str | None = None) -> Trial:
        """The samples with start <= t < stop [s], time kept."""
        keep = (self.time >= start) & (self.time < stop)
        first = self.start if keep[0] else None
        return replace(self, name=name or f"{self.name}[{start:g}, {stop:g}) s", time=self.time[keep],
                       M_L=self.M_L[keep], M_R=self.M_R[keep], omega_L=self.omega_L[keep],
                       omega_R=self.omega_R[keep], start=first)

    def decimate(self, k: int) -> Trial:
        """Every k-th sample: speeds sampled, moments averaged over the k samples each holds (same impulse).

        A filtered trial stays so: its prediction then goes through the velocity filter of the same time span at
        the lower rate (:func:`~wcfmi.recordings.smartwheel.velocity_window`: 5 samples at 60 Hz). Compared
        unfiltered, a straight synthetic truth at 60 Hz came back with m +0.47 % and μ_r −3.7 %; through it,
        +0.03 % and −0.26 %.
        """
        n = (len(self) - 1) // k * k + 1
        def mean(x: Array) -> Array:
            return np.append(x[: n - 1].reshape(-1, k).mean(axis=1), x[n - 1])
        return replace(self, time=self.time[:n:k], M_L=mean(self.M_L), M_R=mean(self.M_R),
                       omega_L=self.omega_L[:n:k], omega_R=self.omega_R[:n:k], filtered=self.filtered)

    def initial_speeds(self) -> tuple[float, float]:
        """(ω_L, ω_R) [rad/s] at time[0]: ``start``, else the first measured sample's."""
        return self.start if self.start is not None else (float(self.omega_L[0]), float(self.omega_R[0]))

    def measured_speeds(self) -> Array:
        """The measured wheel speeds [rad/s], one row per measured wheel."""
        return np.array([self.omega_L if side == "L" else self.omega_R for side in self.measured])


def from_recording(recording: PushrimRecording, *, name: str | None = None) -> Trial:
    """A one-wheel SmartWheel trial, symmetric pushing assumed: both wheels get its Mz and its wheel speed.

    The speed is the recording's own (:meth:`PushrimRecording.velocity`, Savitzky–Golay of the unwrapped
    angle). Remove the pushrim offsets first where the recording has them (:meth:`PushrimRecording.remove_offsets`).
    """
    if recording.moments is None:
        raise InputError(f"{recording.source}: no moments (calculate_forces_and_moments first)")
    mz, omega = recording.moments[:, 2].astype(float), recording.velocity()
    return Trial(name or recording.source, recording.time.astype(float), mz, mz.copy(), omega, omega.copy(),
                 measured=("R",), filtered=True)



def from_recordings(left: PushrimRecording, right: PushrimRecording, *, name: str | None = None) -> Trial:
    """A two-wheel trial: each side's own moment and speed (no symmetry assumed), on the left file's time base.

    The two recordings must have the same rate and length (two SmartWheels started together, or one file per side
    of the same trial cut to the same samples).
    """
    if left.moments is None or right.moments is None:
        missing = left if left.moments is None else right
        raise InputError(f"{missing.source}: no moments: give the calibration of its wheel to compute them")
    if len(left) != len(right) or left.sample_rate != right.sample_rate:
        raise InputError(f"{left.source} ({len(left)} samples at {left.sample_rate:g} Hz) and {right.source} "
                         f"({len(right)} samples at {right.sample_rate:g} Hz): the left and right recordings of a "
                         "trial need the same samples")
    m_l, m_r = left.moments[:, 2].astype(float), right.moments[:, 2].astype(float)
    return Trial(name or f"{left.source} + {right.source}", left.time.astype(float), m_l, m_r, left.velocity(),
                 right.velocity(), measured=("L", "R"), filtered=True)


def wheel_angle(omega: Array, h: float) -> Array:
    """The wheel angle [rad] from 0, trapezoidal rule of the speeds [rad/s] at step h [s] (as the chair's)."""
    return np.concatenate(([0.0], np.cumsum(0.5 * h * (omega[1:] + omega[:-1]))))


def as_measured(omega: Array, trial: Trial) -> Array:
    """Wheel speeds [rad/s] as the trial measured them: through the SmartWheel's estimate where ``filtered``."""
    if not trial.filtered:
        return omega
    return wheel_velocity(wheel_angle(omega, 1.0 / trial.rate), sample_rate=trial.rate)


def smartwheel_like(trial: Trial, *, seed: int = 0, moment_noise: float = MZ_RESOLUTION) -> Trial:
    """What a pair of SmartWheels would record of a (simulated) trial at 240 Hz (models.md §3).

    The wheel angles (integrated from the speeds, each from its own encoder phase: a wheel stops anywhere within a
    tick) are quantised to the encoder's 4096 ticks per turn and differentiated as the recordings are
    (:func:`~wcfmi.recordings.smartwheel.wheel_velocity`); the moments get Gaussian noise of ``moment_noise``
    [N.m] rms and are quantised to one raw count (0.0235 N.m). Seeded. The phase is what makes the quantisation
    error a draw of its own per seed: with the angle always starting on a tick, the trials of one motion shared
    their speed noise (its largest part), and the spread of the fits over seeds was a quarter to a third of their
    standard errors (straight two-wheel trials at 240 Hz: z spread 0.22 for m, 0.29 for μ_r).
    """
    if abs(trial.rate - SAMPLE_RATE) > 1e-6 * SAMPLE_RATE:
        raise InputError(f"trial {trial.name}: rate = {trial.rate!r} Hz, a SmartWheel records at {SAMPLE_RATE} Hz")
    rng = np.random.default_rng(seed)
    tick = 2.0 * math.pi / TICKS_PER_REVOLUTION
    h = 1.0 / SAMPLE_RATE

    def speed(omega: Array) -> Array:
        return wheel_velocity(np.round((wheel_angle(omega, h) + rng.uniform(0.0, tick)) / tick) * tick)

    def moment(m: Array) -> Array:
        return np.round((m + moment_noise * rng.standard_normal(len(m))) / MZ_RESOLUTION) * MZ_RESOLUTION

    return replace(trial, M_L=moment(trial.M_L), M_R=moment(trial.M_R), omega_L=speed(trial.omega_L),
                   omega_R=speed(trial.omega_R), filtered=True, start=trial.initial_speeds())
