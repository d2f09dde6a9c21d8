"""Recorded SmartWheel files: readers, raw channels → forces and moments, wheel velocity (models.md §3, §4).

The SmartWheel is an instrumented wheelchair wheel: six strain-gauge channels (12-bit, centred on 2048) and an
angle encoder (4096 ticks per revolution), sampled at 240 Hz. Two file formats are read:

* the CSV export (:func:`read_smartwheel_csv`): no header, ``,`` or ``;`` between fields (detected), blank
  lines tolerated before and after the data; 0-based fields: 1 sample index, 3 wheel angle [deg] (wrapped to
  [0, 360), unwrapped here), 6–11 raw channels, 18–20 forces Fx Fy Fz [N], 21–23 moments Mx My Mz [N·m];
* the SD-card binary file (:func:`read_smartwheel_sd`, a ``.txt``): 26-byte little-endian records, 2 bytes
  skipped, six int16 channels (12 low bits kept), an int32 angle in encoder ticks, 8 bytes skipped. The first
  record is dropped: the CSV export starts at the second one (on the test recordings, the channels of every
  CSV row equal those of the next record; the SD card goes on for 26 records after the CSV ends).

Forces and moments are in the hub frame: x antero-posterior, y in the wheel plane (upward for an uncambered
wheel), z normal to the wheel plane, outward; Mz is the propulsion moment. The CSV angle (0.01° resolution)
and the binary angle (whole ticks, counted since the wheel was switched on) differ by whole turns plus the
CSV's rounding (5·10⁻⁵ rad rms).

Malformed or truncated files raise :class:`~wcfmi.errors.RecordingError` naming the file, the line and the
column; a bad row is refused, never patched.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import InputError, MissingFileError, ParameterError, RecordingError
from wcfmi.models import pushrim
from wcfmi.results import Result

SAMPLE_RATE = 240.0
"""Sampling rate of the SmartWheel [Hz]."""

TICKS_PER_REVOLUTION = 4096
"""Resolution of the SmartWheel's angle encoder."""

CHANNEL_CENTRE = 2048
"""Raw value of an unloaded channel (12-bit, centred)."""

_CHANNEL_MAX = 4095

_CSV_INDEX, _CSV_ANGLE = 1, 3
_CSV_CHANNELS, _CSV_FORCES, _CSV_MOMENTS = slice(6, 12), slice(18, 21), slice(21, 24)
_CSV_FIELDS = 24
_CSV_NAMES = {_CSV_INDEX: "sample index", _CSV_ANGLE: "wheel angle [deg]",
              **{6 + j: f"raw channel {j + 1}" for j in range(6)},
              **{18 + j: f"{name} [{unit}]" for j, (name, unit) in
                 enumerate(zip(pushrim.KINETICS, pushrim.KINETICS_UNITS, strict=True))}}

_SD_RECORD = np.dtype([("head", "V2"), ("channels", "<i2", (6,)), ("ticks", "<i4"), ("tail", "V8")])

_VELOCITY_WINDOW = 21
_VELOCITY_ORDER = 2


def _error(path: str, line: int, column: int, what: str) -> RecordingError:
    return RecordingError(f"{path}, line {line}, column {column}: {what}")


@dataclass(frozen=True)
class Calibration:
    """Gains and offsets that turn a SmartWheel's raw channels into forces and moments.

    Attributes
    ----------
    gains
        ``[g0 … g5]`` of the equations of :func:`forces_and_moments`, in N and N·m per raw count.
    offsets
        Added to ``[Fx, Fy, Fz, Mx, My, Mz]`` [N, N·m]; ``(0, 10, 0, 0, 0, 0)`` for the SmartWheel.
    """

    gains: tuple[float, ...]
    offsets: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("gains", "offsets"):
            values = getattr(self, name)
            if len(values) != 6 or not all(math.isfinite(v) for v in values):
                raise ParameterError(f"Calibration.{name} = {values!r}: must be 6 finite numbers, one per "
                                     f"channel {', '.join(pushrim.KINETICS)}")


SMARTWHEEL_123 = Calibration(gains=(-0.106, 0.106, 0.094, 0.022, -0.022, 0.0234999),
                             offsets=(0.0, 10.0, 0.0, 0.0, 0.0, 0.0))
"""Calibration of SmartWheel 123, the wheel of the Kinetics Toolkit recordings (their README)."""

CALIBRATIONS: Mapping[str, Calibration] = MappingProxyType({"smartwheel-123": SMARTWHEEL_123})
"""The calibrations known by name (the command line's ``--calibration NAME``)."""


def forces_and_moments(channels: ArrayLike, angle: ArrayLike, calibration: Calibration, *,
                       frame: Literal["hub", "wheel"] = "hub") -> NDArray[np.float64]:
    """Compute forces [N] and moments [N·m] ``[Fx, Fy, Fz, Mx, My, Mz]`` from a SmartWheel's raw channels.

    With ``ch_i = raw_i − 2048`` (channels 1–6), gains ``g`` and offsets ``o`` of ``calibration``, and
    ``θ_k = θ + 2πk/3`` for k = 0, 1, 2::

        Fx = g0 Σ ch_{2k+1} sin θ_k     Mx = g3 Σ ch_{2k+2} sin θ_k
        Fy = g1 Σ ch_{2k+1} cos θ_k     My = g4 Σ ch_{2k+2} cos θ_k
        Fz = g2 Σ ch_{2k+2}             Mz = g5 Σ ch_{2k+1}            (plus o)

    θ is the wheel angle in the hub frame (x antero-posterior, y up the wheel plane, z outward), 0 in the
    wheel frame (axes turning with the wheel).

    Parameters
    ----------
    channels
        Raw channels 1–6, shape ``(n, 6)``.
    angle
        Wheel angle [rad], shape ``(n,)``.
    calibration
        The wheel's gains and offsets (e.g. :data:`SMARTWHEEL_123`).
    frame
        ``"hub"`` or ``"wheel"``.

    Returns
    -------
    numpy.ndarray
        Shape ``(n, 6)``, columns :data:`wcfmi.models.pushrim.KINETICS`.
    """
    ch = np.asarray(channels, dtype=np.float64) - CHANNEL_CENTRE
    theta = np.asarray(angle, dtype=np.float64)
    if ch.ndim != 2 or ch.shape[1] != 6 or theta.shape != (len(ch),):
        raise InputError(f"forces_and_moments: channels must have shape (n, 6) and the angle (n,); got "
                         f"{ch.shape} and {theta.shape}")
    if frame not in ("hub", "wheel"):
        raise InputError(f"forces_and_moments: frame {frame!r} must be 'hub' or 'wheel'")
    if frame == "wheel":
        theta = np.zeros_like(theta)
    phase = theta[:, np.newaxis] + (2.0 * np.pi / 3.0) * np.arange(3)
    sin, cos = np.sin(phase), np.cos(phase)
    odd, even = ch[:, 0::2], ch[:, 1::2]
    g = calibration.gains
    values = np.column_stack([g[0] * np.sum(odd * sin, axis=1), g[1] * np.sum(odd * cos, axis=1),
                              g[2] * np.sum(even, axis=1), g[3] * np.sum(even * sin, axis=1),
                              g[4] * np.sum(even * cos, axis=1), g[5] * np.sum(odd, axis=1)])
    result: NDArray[np.float64] = values + np.asarray(calibration.offsets)
    return result


def velocity_window(sample_rate: float) -> int:
    """Samples of :func:`wheel_velocity`'s window at ``sample_rate``: the odd count nearest its 87.5 ms, >= 3.

    21 at 240 Hz; 5 at 60 Hz, where a decimated trial's prediction goes through the filter its speeds went through.
    """
    return max(3, 2 * round((_VELOCITY_WINDOW * sample_rate / SAMPLE_RATE - 1.0) / 2.0) + 1)


def wheel_velocity(angle: ArrayLike, *, sample_rate: float = SAMPLE_RATE) -> NDArray[np.float64]:
    """Wheel angular velocity [rad/s] from the unwrapped wheel angle [rad] (offline, zero lag).

    First derivative of a Savitzky-Golay filter, quadratic over 21 samples (87.5 ms at 240 Hz), the filter
    Kinetics Toolkit's ``calculate_velocity`` uses (validated there for the best signal-to-noise ratio on
    SmartWheel data). Why it suits 240 Hz, 4096-tick data: one tick is 1.53 mrad, so a central difference
    carries 0.075 rad/s rms of quantisation noise; the 21-sample fit brings it to 0.0038 rad/s, while passing
    the propulsion band (gain 0.99 at 1.2 Hz, −3 dB at 6.6 Hz, about the push frequency and its first
    harmonics). The window is symmetric, so there is no lag; its ends use the polynomial fitted on the first
    and last 21 samples (scipy's ``mode="interp"``). At another rate the window spans the same time
    (:func:`velocity_window`).

    Raises
    ------
    InputError
        If the angle is not 1-D or has fewer samples than the window (21 at 240 Hz).
    """
    theta = np.asarray(angle, dtype=np.float64)
    if not sample_rate > 0.0:
        raise InputError(f"wheel_velocity: the sample rate must be > 0 Hz, got {sample_rate}")
    window = velocity_window(sample_rate)
    if theta.ndim != 1 or len(theta) < window:
        raise InputError(f"wheel_velocity: needs a 1-D angle of at least {window} samples at {sample_rate:g} Hz; "
                         f"got shape {theta.shape}")
    from scipy.signal import savgol_filter  # here: importing scipy.signal takes 1-2 s (the User FMU's start-up)

    velocity: NDArray[np.float64] = savgol_filter(theta, window, _VELOCITY_ORDER, deriv=1,
                                                  delta=1.0 / sample_rate, mode="interp")
    return velocity


@dataclass(frozen=True, eq=False)
class PushrimRecording:
    """One instrumented-wheel recording, sampled at ``sample_rate``; arrays are read-only.

    Attributes
    ----------
    source
        The file it was read from.
    time
        Time [s] from the first sample, ``k / sample_rate``.
    angle
        Wheel angle [rad], unwrapped (continuous).
    channels
        Raw channels 1–6 (12-bit counts, centred on 2048), shape ``(n, 6)``.
    forces, moments
        ``[Fx, Fy, Fz]`` [N] and ``[Mx, My, Mz]`` [N·m], hub frame, shape ``(n, 3)``; None where the file
        holds none (SD-card files: see :meth:`calculate_forces_and_moments`).
    sample_rate
        [Hz].
    """

    units: ClassVar[Mapping[str, str]] = MappingProxyType(
        {"time": "s", "angle": "rad", "channels": "1", "forces": "N", "moments": "N.m", "sample_rate": "Hz"})

    source: str
    time: NDArray[np.float64]
    angle: NDArray[np.float64]
    channels: NDArray[np.int64]
    forces: NDArray[np.float64] | None
    moments: NDArray[np.float64] | None
    sample_rate: float = SAMPLE_RATE

    def __post_init__(self) -> None:
        n = len(self.time)
        for name, width in (("time", None), ("angle", None), ("channels", 6), ("forces", 3), ("moments", 3)):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.array(value)
            if array.shape != ((n,) if width is None else (n, width)):
                raise InputError(f"PushrimRecording {self.source}: {name} has shape {array.shape}, expected "
                                 f"{(n,) if width is None else (n, width)} (one row per sample)")
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return len(self.time)

    @property
    def kinetics(self) -> NDArray[np.float64]:
        """``[Fx, Fy, Fz, Mx, My, Mz]`` [N, N·m], shape ``(n, 6)``."""
        if self.forces is None or self.moments is None:
            raise InputError(f"{self.source}: this recording holds raw channels only; get forces and moments "
                             "with calculate_forces_and_moments(calibration)")
        return np.hstack([self.forces, self.moments])

    def _with_kinetics(self, kinetics: NDArray[np.float64]) -> PushrimRecording:
        return dataclasses.replace(self, forces=np.array(kinetics[:, :3]), moments=np.array(kinetics[:, 3:]))

    def calculate_forces_and_moments(self, calibration: Calibration, *,
                                     frame: Literal["hub", "wheel"] = "hub") -> PushrimRecording:
        """Return a copy with forces and moments from the raw channels (:func:`forces_and_moments`)."""
        return self._with_kinetics(forces_and_moments(self.channels, self.angle, calibration, frame=frame))

    def velocity(self) -> NDArray[np.float64]:
        """Wheel angular velocity [rad/s] (:func:`wheel_velocity`)."""
        return wheel_velocity(self.angle, sample_rate=self.sample_rate)

    def offset_coefficients(self, *, baseline: PushrimRecording | None = None,
                            recovery: ArrayLike | None = None) -> NDArray[np.float64]:
        """Coefficients (O1) of the angle-dependent offsets, shape ``(3, 6)`` (:mod:`wcfmi.models.pushrim`).

        Fitted on the whole ``baseline`` trial when given (nobody touching the pushrims), else on this trial's
        recovery samples: the boolean mask ``recovery`` when given, else
        :func:`~wcfmi.models.pushrim.find_recovery` on Mz.
        """
        if baseline is not None:
            if recovery is not None:
                raise InputError("offset_coefficients: give a baseline trial or recovery samples, not both")
            return pushrim.fit_offsets(baseline.angle, baseline.kinetics)
        kinetics = self.kinetics
        if recovery is None:
            mask = pushrim.find_recovery(self.angle, kinetics[:, 5])
        else:
            mask = np.asarray(recovery)
            if mask.dtype != np.bool_ or mask.shape != self.angle.shape:
                raise InputError(f"offset_coefficients: recovery must be a boolean mask of shape "
                                 f"{self.angle.shape}, got {mask.dtype} {mask.shape}")
        return pushrim.fit_offsets(self.angle[mask], kinetics[mask])

    def remove_offsets(self, *, baseline: PushrimRecording | None = None,
                       recovery: ArrayLike | None = None) -> PushrimRecording:
        """Return a copy without the angle-dependent offsets (O1); see :meth:`offset_coefficients` (§3).

        Forces and moments are corrected; the raw channels are kept as read.
        """
        coefficients = self.offset_coefficients(baseline=baseline, recovery=recovery)
        return self._with_kinetics(pushrim.remove_offsets(self.angle, self.kinetics, coefficients))

    def to_result(self) -> Result:
        """Return it as a :class:`~wcfmi.results.Result`: ``theta``, ``ch1``…``ch6``, then ``Fx``…``Mz``."""
        names = ["theta", *(f"ch{j}" for j in range(1, 7))]
        units = ["rad", *("1",) * 6]
        descriptions = ["wheel angle, unwrapped", *(f"raw channel {j} (12-bit counts)" for j in range(1, 7))]
        columns = [self.angle[:, np.newaxis], self.channels]
        if self.forces is not None and self.moments is not None:
            names += list(pushrim.KINETICS)
            units += list(pushrim.KINETICS_UNITS)
            descriptions += [f"{name}, hub frame" for name in pushrim.KINETICS]
            columns += [self.forces, self.moments]
        return Result.from_rows(self.time, names, np.hstack(columns), units, descriptions)


def _time(n: int) -> NDArray[np.float64]:
    return np.arange(n) / SAMPLE_RATE


def _data_lines(path: str, text: str) -> list[tuple[int, str]]:
    """(line number, line) of the data block: blank lines before and after it dropped, none allowed inside."""
    lines = [line.rstrip("\r") for line in text.split("\n")]
    filled = [k for k, line in enumerate(lines) if line.strip()]
    if not filled:
        raise _error(path, 1, 1, f"empty file: no data line (expected rows of at least {_CSV_FIELDS} fields "
                                 "separated by ',' or ';')")
    block = range(filled[0], filled[-1] + 1)
    for k in block:
        if not lines[k].strip():
            raise _error(path, k + 1, 1, "empty line inside the data")
    return [(k + 1, lines[k]) for k in block]


def _separator(path: str, line: int, text: str) -> str:
    for sep in (";", ","):
        if sep in text:
            return sep
    raise _error(path, line, 1, "no field separator: expected ',' or ';' between fields")


def _column(fields: Sequence[str], j: int) -> int:
    """1-based character column where field ``j`` starts (one-character separator)."""
    return 1 + sum(len(f) for f in fields[:j]) + j


def _field_name(j: int) -> str:
    """Field ``j`` (0-based, as in the layout) and its meaning where the layout gives one."""
    return f"field {j}, {_CSV_NAMES[j]}" if j in _CSV_NAMES else f"field {j}"


def _float_or_nan(field: str) -> float:
    try:
        return float(field)
    except ValueError:
        return math.nan


def _csv_table(path: str, lines: list[tuple[int, str]]) -> tuple[NDArray[np.float64], list[list[str]]]:
    sep = _separator(path, *lines[0])
    rows = [text.split(sep) for _, text in lines]
    width = len(rows[0])
    if width < _CSV_FIELDS:
        raise _error(path, lines[0][0], len(lines[0][1]) + 1,
                     f"{width} fields, expected at least {_CSV_FIELDS} (separator {sep!r})")
    counts = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
    wrong = np.flatnonzero(counts != width)
    if len(wrong):
        i = int(wrong[0])
        column = _column(rows[i], width) if counts[i] > width else len(lines[i][1]) + 1
        raise _error(path, lines[i][0], column, f"{counts[i]} fields, expected {width} as on line "
                                                f"{lines[0][0]} (separator {sep!r})")
    table = np.array([row[:_CSV_FIELDS] for row in rows])
    try:
        values = table.astype(np.float64)
    except ValueError:
        values = np.vectorize(_float_or_nan, otypes=[np.float64])(table)
    bad = np.argwhere(~np.isfinite(values))
    if len(bad):
        i, j = (int(v) for v in bad[0])
        raise _error(path, lines[i][0], _column(rows[i], j),
                     f"{rows[i][j]!r} is not a finite number ({_field_name(j)})")
    return values, rows


def _check_csv(path: str, lines: list[tuple[int, str]], rows: list[list[str]],
               values: NDArray[np.float64]) -> None:
    channels = values[:, _CSV_CHANNELS]
    bad = np.argwhere((channels != np.round(channels)) | (channels < 0) | (channels > _CHANNEL_MAX))
    if len(bad):
        i, j = int(bad[0][0]), int(bad[0][1]) + _CSV_CHANNELS.start
        raise _error(path, lines[i][0], _column(rows[i], j),
                     f"{_field_name(j)} = {rows[i][j]!r}: expected a whole 12-bit count, 0 to {_CHANNEL_MAX}")
    steps = np.diff(values[:, _CSV_INDEX])
    jumps = np.flatnonzero(steps != 1.0)
    if len(jumps):
        i = int(jumps[0]) + 1
        raise _error(path, lines[i][0], _column(rows[i], _CSV_INDEX),
                     f"{_field_name(_CSV_INDEX)} = {rows[i][_CSV_INDEX]!r} follows "
                     f"{rows[i - 1][_CSV_INDEX]!r}: expected one more (samples missing, repeated or out of "
                     "order)")


def read_smartwheel_csv(path: str | PathLike[str]) -> PushrimRecording:
    """Read a SmartWheel CSV export (layout in the module docstring; models.md §4).

    Parameters
    ----------
    path
        The CSV file: ``,`` or ``;`` separated (detected on the first data line), no header, any further
        fields past the 24 of the layout ignored but counted (every row must have as many as the first).

    Returns
    -------
    PushrimRecording
        Time from 0 at 240 Hz, unwrapped angle [rad], raw channels, forces and moments as in the file.

    Raises
    ------
    RecordingError
        Naming the file, line and column (1-based characters) of the first problem: empty file, no separator,
        a row with another number of fields, a field that is not a finite number, a raw channel that is not a
        12-bit count, a sample index that does not follow the previous one.

    Examples
    --------
    >>> rec = read_smartwheel_csv("trial.csv")  # doctest: +SKIP
    >>> Mz = rec.remove_offsets().moments[:, 2]  # propulsion moment [N.m], offsets removed  # doctest: +SKIP
    """
    name = str(path)
    lines = _data_lines(name, Path(path).read_bytes().decode("latin-1"))
    values, rows = _csv_table(name, lines)
    _check_csv(name, lines, rows, values)
    return PushrimRecording(
        source=name,
        time=_time(len(values)),
        angle=np.unwrap(np.deg2rad(values[:, _CSV_ANGLE])),
        channels=values[:, _CSV_CHANNELS].astype(np.int64),
        forces=np.array(values[:, _CSV_FORCES]),
        moments=np.array(values[:, _CSV_MOMENTS]),
    )


def read_smartwheel_sd(path: str | PathLike[str]) -> PushrimRecording:
    """Read a SmartWheel SD-card binary file (``.txt``; record layout in the module docstring).

    The first record is dropped so that sample k matches row k of the CSV export of the same trial. The file
    holds no forces: get them with :meth:`PushrimRecording.calculate_forces_and_moments`.

    Raises
    ------
    RecordingError
        For an empty file, a single record, or a truncated last record. Binary files have no lines: the
        message's line is the record number and its column the byte within the record (both from 1).
    """
    name = str(path)
    data = Path(path).read_bytes()
    size = _SD_RECORD.itemsize
    complete, extra = divmod(len(data), size)
    if extra:
        raise _error(name, complete + 1, extra + 1,
                     f"truncated SD-card record: {extra} of {size} bytes (file of {len(data)} bytes; line = "
                     "record number, column = byte within the record)")
    if complete < 2:
        raise _error(name, complete + 1, 1,
                     f"{'empty file' if complete == 0 else 'a single record'}: the first record is dropped, "
                     "so at least 2 are needed (line = record number, column = byte within the record)")
    records = np.frombuffer(data, dtype=_SD_RECORD)[1:]
    return PushrimRecording(
        source=name,
        time=_time(len(records)),
        angle=records["ticks"] * (2.0 * np.pi / TICKS_PER_REVOLUTION),
        channels=records["channels"].astype(np.int64) & _CHANNEL_MAX,
        forces=None,
        moments=None,
    )


def read_smartwheel(path: str | PathLike[str], calibration: Calibration | None = None) -> PushrimRecording:
    """Read a SmartWheel file by its suffix: ``.txt`` the SD-card file, anything else the CSV export.

    With ``calibration``, forces and moments are computed from the raw channels (the SD-card file holds no other;
    a CSV's own are replaced); without it, an SD-card file is refused, naming what to give.
    """
    name = str(path)
    if not Path(path).is_file():
        raise MissingFileError(f"{name}: no such recording")
    sd = name.lower().endswith(".txt")
    recording = read_smartwheel_sd(path) if sd else read_smartwheel_csv(path)
    if calibration is not None:
        return recording.calculate_forces_and_moments(calibration)
    if sd:
        known = ", ".join(CALIBRATIONS)
        raise InputError(f"{name}: an SD-card file holds raw channels only: give the calibration of its wheel "
                         f"(known: {known}) to compute its forces and moments")
    return recording
