"""The summary of the ergometer demo (``wcfmi run`` with no SSP: ``ssp/SystemStructure.ssd`` through the master).

A synthetic user with a hand impedance pushes the real wheels of the ergometer and, through the biofeedback, the
WSC virtual chair; the compensator and the motor plant render the chair's wheel speeds. The run goes straight,
turns left (:func:`wcfmi.ergometer.turning_scenario`), then straight again.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from wcfmi import ergometer
from wcfmi.models.merit import tracking_error
from wcfmi.models.propulsion import Pushes, push_metrics

PUSH_FIELDS = (("push_time", "push time", "{:.3f} s"), ("cycle_time", "cycle", "{:.3f} s"),
               ("push_angle", "push angle", "{:.0f} deg"), ("Mz_peak", "peak Mz", "{:.1f} N.m"),
               ("P_mean", "mean power", "{:.1f} W"), ("MEF_mean", "MEF mean", "{:.0f} %"))
"""The per-push means the summary prints: field of :data:`~wcfmi.models.propulsion.pushes.METRICS`, label, format."""


def push_line(name: str, pushes: Pushes, stop_time: float) -> str:
    """``left pushes: 12, push time 0.412 s, ...``: the means over complete pushes, never a NaN.

    A run too short for a complete push says so; a mean no push has (the cycle time of a single push) is left out.
    """
    if not len(pushes):
        return f"{name} pushes: none complete in {stop_time:g} s (a push and its recovery take about 1 s)"
    stats = pushes.summary()
    parts = [label + " " + form.format(math.degrees(stats[field].mean) if field == "push_angle"
                                       else stats[field].mean)
             for field, label, form in PUSH_FIELDS if stats[field].n]
    return f"{name} pushes: {len(pushes)}, {', '.join(parts)}"


def summary_lines(run: ergometer.Run) -> Iterator[str]:
    """What happened: speed and path, pushes, how well the ergometer rendered the chair, how fast it ran."""
    r = run.result
    t, x, y = r["time"], r["chair.x"], r["chair.y"]
    stop_time = float(t[-1])
    distance = float(np.sum(np.hypot(np.diff(x), np.diff(y))))
    yield (f"virtual chair: {distance:.2f} m in {stop_time:g} s, mean speed {distance / stop_time:.2f} m/s, "
           f"peak {r['chair.v'].max():.2f} m/s, final heading {math.degrees(r['chair.psi'][-1]):.1f} deg")
    for side, name in (("L", "left"), ("R", "right")):
        pushes = push_metrics(t, r[f"user.M_{side}"], Fx=r[f"user.Fx_{side}"], Fy=r[f"user.Fy_{side}"],
                              Fz=r[f"user.Fz_{side}"], theta=r[f"plant.theta_{side}"],
                              omega=r[f"plant.omega_{side}"])
        yield push_line(name, pushes, stop_time)
    if all(np.any(r[f"chair.omega_{s}"]) for s in ("L", "R")):
        errors = [tracking_error(r[f"plant.omega_{s}"], r[f"chair.omega_{s}"]) for s in ("L", "R")]
        yield (f"tracking error RMS(omega_wheel - omega*)/RMS(omega*): left {errors[0]:.3%}, right "
               f"{errors[1]:.3%} (paper: 0.9 %)")
    else:  # relative to a speed of 0: undefined
        yield f"tracking error: none to tell, the virtual wheels did not turn in {stop_time:g} s"
    yield (f"biofeedback: peak {r['biofeedback.M_BF_L'].max():.2f} N.m left, {r['biofeedback.M_BF_R'].max():.2f}"
           " N.m right")
    yield f"run time {run.wall_time:.2f} s, {stop_time / run.wall_time:.1f}x real time"
