"""A recording's propulsion: its pushes and braking contacts, their table, and a biofeedback target from it.

``wcfmi pushes RECORDING`` is :func:`analyse` and its printing. The detection and the per-push metrics are those of
:func:`wcfmi.models.propulsion.push_metrics` (models.md §4); this module takes them to a recording and back to
files: the per-contact table as CSV (:func:`write_contacts_csv`), and the user's own MEF pattern over the push
angle, raised by a gain, as the biofeedback tables' parameter set (:func:`mef_target`, :func:`write_target_ssv`;
thesis ch. 6), which ``wcfmi run --parameter-set biofeedback=FILE.ssv`` loads. With a target, every push is
measured against it (:func:`against_target`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import InputError
from wcfmi.models.biofeedback import BiofeedbackTables
from wcfmi.models.propulsion.pushes import METRICS, Pushes, PushParams, push_metrics
from wcfmi.recordings.smartwheel import PushrimRecording
from wcfmi.ssp.model import Parameter, ParameterSet
from wcfmi.ssp.write import ssv_bytes

TARGET_NODES = 5
"""Nodes of the biofeedback's target table (the FMU's ``theta_T_k``, ``MEF_T_k``: models.md §4)."""


@dataclass(frozen=True)
class Analysis:
    """The contacts of one recorded wheel (:func:`analyse`).

    Attributes
    ----------
    recording
        What was analysed (offsets removed or not, as given).
    pushes
        Pushes (``table``) and braking contacts (``brakes``), with the detection's warnings.
    params
        The detection's thresholds and geometry.
    """

    recording: PushrimRecording
    pushes: Pushes
    params: PushParams

    def push_signals(self, row: NDArray[np.void]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(θ_p [rad], MEF [%]) over one contact's samples where F_tot > F_off (where MEF means something)."""
        rec, p = self.recording, self.params
        forces, Mz = _kinetics(rec)
        a, b = int(row["on"]), int(row["off"])
        F_tot = np.linalg.norm(forces[a:b], axis=1)
        keep = F_tot > p.F_off
        theta_p = rec.angle[a:b] - rec.angle[a]
        return theta_p[keep], 100.0 * (Mz[a:b][keep] / p.r_h) / F_tot[keep]


def _kinetics(rec: PushrimRecording) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if rec.forces is None or rec.moments is None:
        raise InputError(f"{rec.source}: this recording holds raw channels only: give the calibration of its "
                         "wheel (for the SmartWheel of the shipped trials: smartwheel-123) to get its forces")
    return rec.forces, rec.moments[:, 2]


def analyse(recording: PushrimRecording, params: PushParams | None = None) -> Analysis:
    """Detect the pushes and braking contacts of ``recording`` and measure them (models.md §4).

    The wheel's speed is the recording's own (:meth:`PushrimRecording.velocity`), its angle the unwrapped encoder's.
    """
    p = params or PushParams()
    forces, Mz = _kinetics(recording)
    pushes = push_metrics(recording.time, Mz, Fx=forces[:, 0], Fy=forces[:, 1], Fz=forces[:, 2],
                          theta=recording.angle, omega=recording.velocity(), params=p)
    return Analysis(recording, pushes, p)


def against_target(analysis: Analysis, tables: BiofeedbackTables) -> NDArray[np.float64]:
    """Each push against the target MEF_T(θ_p): rows (mean of MEF − MEF_T [%], share of samples at or above it [%]).

    Over the push's samples where F_tot > F_off, θ_p the wheel angle since the push's onset (the biofeedback's
    own reading, models.md §4).
    """
    rows = np.full((len(analysis.pushes), 2), math.nan)
    for i, row in enumerate(analysis.pushes.table):
        theta_p, mef = analysis.push_signals(row)
        if len(mef):
            gap = mef - np.interp(theta_p, tables.theta_T, tables.MEF_T)
            rows[i] = float(gap.mean()), 100.0 * float(np.mean(gap >= 0.0))
    return rows


def mef_target(analysis: Analysis, gain: float, *, nodes: int = TARGET_NODES,
               like: BiofeedbackTables | None = None) -> BiofeedbackTables:
    """The user's own MEF pattern over the push angle, raised by ``gain`` [%], as the biofeedback's tables.

    Breakpoints θ_T_k = k/(nodes − 1) · θ̃, θ̃ the median push angle, so that every node lies inside at least half
    of the pushes; MEF_T_k = (1 + gain/100) · (the mean over the pushes reaching θ_T_k of their MEF at θ_T_k,
    interpolated on each push's samples), capped at 100 %. The intensity table ε is that of ``like`` (default:
    the defaults). Thesis ch. 6: a later study targeted +10 %.
    """
    pushes = analysis.pushes
    if len(pushes) < 1:
        raise InputError(f"{analysis.recording.source}: no complete push found: a target needs at least one")
    if not math.isfinite(gain) or gain < 0.0:
        raise InputError(f"gain = {gain!r} %: must be a finite percentage >= 0")
    span = float(np.median(pushes["push_angle"]))
    if not span > 0.0:
        raise InputError(f"{analysis.recording.source}: median push angle {span!r} rad: the wheel must turn "
                         "during the pushes for a target over the push angle")
    theta_T = np.linspace(0.0, span, nodes)
    curves = []  # each push's MEF over its push angle, read once (θ_p never goes back where the wheel stalls)
    for row in pushes.table:
        theta_p, mef = analysis.push_signals(row)
        if len(mef):
            curves.append((np.maximum.accumulate(theta_p), mef))
    means = np.array([np.mean([np.interp(theta, x, y) for x, y in curves if x[0] <= theta <= x[-1]])
                      for theta in theta_T])
    MEF_T = ((1.0 + gain / 100.0) * means).clip(0.0, 100.0)
    base = like or BiofeedbackTables()
    return BiofeedbackTables(theta_T=tuple(theta_T), MEF_T=tuple(float(v) for v in MEF_T),
                             theta_eps=base.theta_eps, eps=base.eps)


def write_target_ssv(path: str | PathLike[str], tables: BiofeedbackTables, *, description: str = "") -> Path:
    """Write the tables to ``path`` as the ``Biofeedback`` FMU's parameter set (nodes ``theta_T_k``, ``MEF_T_k``...)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    parameters = tuple(Parameter(name, float(value), "Real", unit) for name, value, unit, *_ in tables.nodes())
    target.write_bytes(ssv_bytes(ParameterSet(target.stem, parameters, description=description or None)))
    return target


def write_contacts_csv(path: str | PathLike[str], analysis: Analysis,
                       gaps: NDArray[np.float64] | None = None) -> Path:
    """Every contact, in time order, as CSV: ``kind`` (push or brake), then each metric with its unit in brackets.

    With ``gaps`` (:func:`against_target`), two more columns: ``MEF_gap_mean [%]`` and ``on_target [%]``.
    """
    pushes = analysis.pushes
    names = [name for name, _, _ in METRICS]
    header = ["kind", *(f"{name} [{unit}]" for name, unit, _ in METRICS)]
    rows = [("push", row, i) for i, row in enumerate(pushes.table)] + [("brake", row, -1) for row in pushes.brakes]
    rows.sort(key=lambda item: float(item[1]["t_on"]))
    if gaps is not None:
        header += ["MEF_gap_mean [%]", "on_target [%]"]
    lines = [",".join(header)]
    for kind, row, i in rows:
        values = [repr(float(row[name])) for name in names]
        if gaps is not None:
            values += [repr(float(v)) for v in (gaps[i] if i >= 0 else (math.nan, math.nan))]
        lines.append(",".join([kind, *values]))
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return target
