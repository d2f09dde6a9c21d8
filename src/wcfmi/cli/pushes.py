"""``wcfmi pushes RECORDING``: a recorded wheel's pushes and braking contacts, their table, plot and biofeedback target.

Parse, call :mod:`wcfmi.analysis`, print. The detection is models.md §4's (:class:`~wcfmi.models.propulsion.PushParams`
for the thresholds).
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import Any

from wcfmi.models.propulsion import PushParams

DEFAULTS = PushParams()


def add_verbs(verbs: Any) -> None:
    """Add ``pushes`` to the sub-parsers ``verbs``."""
    p = verbs.add_parser("pushes", help="a SmartWheel recording's pushes and braking contacts: table, plot, and a "
                         "biofeedback target from it")
    p.add_argument("recording", metavar="RECORDING", help="SmartWheel CSV export or SD-card .txt (one wheel)")
    p.add_argument("--calibration", metavar="NAME", help="compute forces and moments from the raw channels with "
                   "this wheel's calibration (needed for an SD-card file; known: smartwheel-123)")
    offsets = p.add_mutually_exclusive_group()
    offsets.add_argument("--remove-offsets", action="store_true", help="remove the angle-dependent offsets fitted "
                         "on the recording's own recovery phases first")
    offsets.add_argument("--baseline", metavar="FILE", help="remove the offsets fitted on a baseline trial (nobody "
                         "on the pushrims) first")
    p.add_argument("--signal", choices=("auto", "force", "moment"), default="auto", help="detection signal "
                   "(default auto: F_tot where forces exist)")
    p.add_argument("--F-on", type=float, default=DEFAULTS.F_on, metavar="N", help=f"onset threshold [N] "
                   f"(default {DEFAULTS.F_on:g})")
    p.add_argument("--F-off", type=float, default=DEFAULTS.F_off, metavar="N", help=f"end threshold [N] "
                   f"(default {DEFAULTS.F_off:g})")
    p.add_argument("--min-peak", type=float, default=DEFAULTS.min_peak, metavar="N", help="smallest peak of a "
                   f"contact [N] (default {DEFAULTS.min_peak:g})")
    p.add_argument("--min-push", type=float, default=DEFAULTS.min_push, metavar="S", help="shortest contact [s] "
                   f"(default {DEFAULTS.min_push:g})")
    p.add_argument("--output", metavar="FILE.csv", help="write every contact (push or brake) and its metrics")
    p.add_argument("--plot", metavar="FILE.png", help="draw the contacts over time and each push's MEF over its "
                   "push angle")
    p.add_argument("--target", metavar="FILE.ssv", help="measure every push against this biofeedback target "
                   "(the Biofeedback FMU's tables, as --write-target writes them)")
    p.add_argument("--write-target", metavar="FILE.ssv", help="write the recording's own MEF pattern over the "
                   "push angle, raised by --gain, as the biofeedback's tables (wcfmi run --parameter-set "
                   "biofeedback=FILE.ssv)")
    p.add_argument("--gain", type=float, default=10.0, metavar="PCT", help="raise of the target over the "
                   "recorded pattern [%%] (default 10: MEF_T = 1.10 x the recorded MEF)")
    p.set_defaults(func=pushes)


def pushes(args: argparse.Namespace) -> int:
    """Analyse the recording and print its contacts."""
    from wcfmi import analysis
    from wcfmi.cli.run import check_writable
    from wcfmi.errors import InputError
    from wcfmi.master.parameters import read_parameter_set
    from wcfmi.models.biofeedback import BiofeedbackTables
    from wcfmi.recordings import CALIBRATIONS, read_smartwheel

    for flag, path in (("--output", args.output), ("--plot", args.plot), ("--write-target", args.write_target)):
        if path:  # before the analysis: a path that cannot be written would fail after it
            check_writable(Path(path), flag)
    calibration = None
    if args.calibration is not None:
        if args.calibration not in CALIBRATIONS:
            raise InputError(f"--calibration {args.calibration}: unknown wheel (known: {', '.join(CALIBRATIONS)})")
        calibration = CALIBRATIONS[args.calibration]
    target = None
    if args.target:
        found = read_parameter_set(args.target)
        target = BiofeedbackTables.from_nodes({p.name: float(p.value) for p in found.parameters})
    params = PushParams(signal=args.signal, F_on=args.F_on, F_off=args.F_off, min_peak=args.min_peak,
                        min_push=args.min_push)
    recording = read_smartwheel(args.recording, calibration)
    if args.baseline:
        recording = recording.remove_offsets(baseline=read_smartwheel(args.baseline, calibration))
    elif args.remove_offsets:
        recording = recording.remove_offsets()
    result = analysis.analyse(recording, params)
    found_pushes = result.pushes
    n, rate = len(recording), recording.sample_rate
    offsets = ("offsets removed (baseline " + args.baseline + ")" if args.baseline else
               "offsets removed (fitted on its recovery phases)" if args.remove_offsets else "offsets as recorded")
    print(f"{args.recording}: {n} samples at {rate:g} Hz ({recording.time[-1]:.1f} s, no sample missing), "
          f"{offsets}; detection on {'F_tot' if found_pushes.signal == 'force' else '|Mz|/r_h'}: on "
          f"{params.F_on:g} N, off {params.F_off:g} N, peak >= {params.min_peak:g} N, push >= {params.min_push:g} s")
    for warning in found_pushes.warnings:
        logging.getLogger(__name__).warning(warning)
    print(f"{len(found_pushes)} pushes, {len(found_pushes.brakes)} braking contacts (left out of the push metrics)")
    for row in found_pushes.brakes:
        print(f"  brake {row['t_on']:.2f}-{row['t_off']:.2f} s: mean Mz {row['Mz_mean']:.2f} N.m, work "
              f"{row['work']:.2f} J")
    if len(found_pushes):
        print(_summary(found_pushes.summary()))
    else:
        print("no complete push: no push metrics")
    gaps = None
    if target is not None and len(found_pushes):
        gaps = analysis.against_target(result, target)
        print(f"against the target ({args.target}): MEF - MEF_T {_mean_sd(gaps[:, 0])} %, at or above the target "
              f"on {_mean_sd(gaps[:, 1])} % of each push's samples")
    if args.output:
        print(f"contacts: {analysis.write_contacts_csv(args.output, result, gaps)}")
    if args.write_target:
        tables = analysis.mef_target(result, args.gain)
        path = analysis.write_target_ssv(args.write_target, tables, description=(
            f"biofeedback target: the MEF pattern of {Path(args.recording).name} over the push angle, "
            f"+{args.gain:g} % (wcfmi pushes --write-target)"))
        nodes = ", ".join(f"{x:.2f} rad: {y:.1f} %" for x, y in zip(tables.theta_T, tables.MEF_T, strict=True))
        print(f"target MEF_T ({nodes}) written to {path} (wcfmi run --parameter-set biofeedback={path})")
    if args.plot:
        from wcfmi.plot import plot_pushes

        print(f"plot: {plot_pushes(result, args.plot, target)}")
    return 0


def _mean_sd(values: Any) -> str:
    import numpy as np

    finite = values[np.isfinite(values)]
    if not len(finite):
        return "n/a"
    spread = f" ± {float(finite.std(ddof=1)):.1f}" if len(finite) > 1 else ""
    return f"{float(finite.mean()):.1f}{spread}"


def _summary(stats: Any) -> str:
    """Push time, cycle, push angle, peak moment, power, work and MEF: mean ± sd over the pushes."""
    def stat(name: str, unit: str, digits: int) -> str:
        s = stats[name]
        if s.n == 0 or not math.isfinite(s.mean):
            return f"{name} n/a"
        spread = f" ± {s.sd:.{digits}f}" if s.n > 1 else ""
        return f"{name} {s.mean:.{digits}f}{spread} {unit}"

    parts = [stat("push_time", "s", 3), stat("cycle_time", "s", 2), stat("push_angle", "rad", 2),
             stat("Mz_peak", "N.m", 1), stat("P_mean", "W", 1), stat("work", "J", 1), stat("MEF_mean", "%", 1)]
    return "pushes: " + ", ".join(parts)
