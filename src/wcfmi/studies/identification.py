"""Identification over many trials and starts as a sweep (thesis 4.4.1; issue 13 item 4).

Each run is one output-error fit (:func:`wcfmi.identify.output_error.fit_output_error`) of one recording with
one model from one start, so a Dask cluster fits many trials, or one trial from many starts, at once. Start 0 is
the default chair; start k > 0 is drawn uniformly within :data:`~wcfmi.identify.output_error.BOUNDS` from the
run's own seed (the sweep's ``seed``). :func:`best_fits` keeps, per recording and model, the start of least cost.

Every path is made absolute before the runs are sent (:func:`runs`): a worker of a remote scheduler resolves a
relative path in its own folder, where the recording is not.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wcfmi.identify.output_error import BOUNDS, FREE, fit_output_error
from wcfmi.identify.trial import Trial, from_recording
from wcfmi.models.wheelchair import ChairParams
from wcfmi.recordings import CALIBRATIONS, read_smartwheel


@functools.lru_cache(maxsize=8)
def trial_of(path: str, decimate: int, baseline: str = "", calibration: str = "") -> Trial:
    """The one-wheel trial of a SmartWheel file (CSV export or SD .txt), every ``decimate``-th sample (cached).

    ``baseline``: a baseline trial whose angle-dependent offsets are removed first (``""``: none);
    ``calibration``: a name of :data:`~wcfmi.recordings.CALIBRATIONS` for the raw channels (``""``: the file's own).
    """
    wheel = CALIBRATIONS[calibration] if calibration else None
    recording = read_smartwheel(path, wheel)
    if baseline:
        recording = recording.remove_offsets(baseline=read_smartwheel(baseline, wheel))
    return from_recording(recording).decimate(decimate)


def fit_run(params: Mapping[str, Any]) -> dict[str, float]:
    """One fit: ``recording`` [path], ``dynamics`` (WSL, IRE, WSC), ``start`` (0, 1, ...), ``decimate``, ``seed``.

    Returns the fitted values and their standard errors (``<name>``, ``<name>_stderr``, the parameter's unit),
    the wheel-speed error in % of the RMS speed (``rms_pct``) and the least-squares cost (``cost``, m²/s²).
    """
    trial = trial_of(str(params["recording"]), int(params.get("decimate", 4)), str(params.get("baseline", "")),
                     str(params.get("calibration", "")))
    start = ChairParams(dynamics=str(params["dynamics"]))
    names = FREE[start.dynamics]
    if int(params["start"]) > 0:
        rng = np.random.default_rng(int(params.get("seed", params["start"])))
        start = start.replace(**{n: float(rng.uniform(*BOUNDS[n])) for n in names})
    fit = fit_output_error(trial, start, starts=1)
    out = {name: float(value) for name, value in zip(fit.names, fit.values.tolist(), strict=True)}
    out.update({f"{name}_stderr": float(s) for name, s in zip(fit.names, fit.stderr.tolist(), strict=True)})
    out.update(rms_pct=100.0 * fit.relative_rms, cost=fit.cost)
    return out


def runs(recordings: Sequence[str | Path], dynamics: Sequence[str], starts: int, *, decimate: int = 4,
         baseline: str | Path | None = None, calibration: str = "") -> list[dict[str, Any]]:
    """Every (recording, model, start) as the parameters of one run of :func:`fit_run`, paths made absolute."""
    base = str(Path(baseline).resolve()) if baseline else ""
    return [{"recording": str(Path(path).resolve()), "dynamics": model, "start": k, "decimate": decimate,
             "baseline": base, "calibration": calibration}
            for path in recordings for model in dynamics for k in range(starts)]


def best_fits(table: pd.DataFrame) -> pd.DataFrame:
    """Per recording and model, the run of least cost among those that did not fail."""
    done = table[table["error"] == ""]
    if done.empty:  # every run failed: no fitted column to choose by
        return done.reset_index(drop=True)
    return done.loc[done.groupby(["recording", "dynamics"], sort=False)["cost"].idxmin()].reset_index(drop=True)
