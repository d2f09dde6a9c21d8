"""``wcfmi identify RECORDING``: fit the chair models to a SmartWheel trial and print the velocity-estimation table.

One instrumented wheel, symmetric pushing assumed (both wheels get its moment and speed). The trial is cut in
two at ``--split``: every model is fitted (output error) on the first part and checked on the second; the
equation-error fit of the first part is printed beside the output-error one, with its conditioning.
"""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import Any

STARTS = 3
"""Starts of the output-error search, the default of ``identify`` and ``study identify`` alike."""

UNITS = {"m": "kg", "J_G": "kg.m2", "mu_r": "", "mu_c": "", "x_G": "m", "CdA": "m2"}
"""Units of the fitted chair parameters, as printed."""


def estimate(name: str, value: float, stderr: float) -> str:
    """``m = 114.5 ± 4.1 kg``, or ``m = 114.5 kg (not identifiable)`` where the trial leaves it undetermined."""
    unit = f" {UNITS[name]}" if UNITS.get(name) else ""
    if math.isfinite(stderr):
        return f"{name} = {value:.4g} ± {stderr:.2g}{unit}"
    return f"{name} = {value:.4g}{unit} (not identifiable)"


def add_recording_options(p: argparse.ArgumentParser) -> None:
    """``--baseline FILE`` and ``--calibration NAME``: how a recording's forces and moments are made."""
    p.add_argument("--baseline", metavar="FILE", help="baseline trial (nobody on the pushrims) whose angle-"
                   "dependent offsets are removed from the recording first")
    p.add_argument("--calibration", metavar="NAME", help="compute forces and moments from the raw channels with "
                   "this wheel's calibration (needed for an SD-card .txt; known: smartwheel-123)")


def calibration_name(name: str | None) -> str:
    """The ``--calibration`` given, checked against the known wheels (``""`` where none is given)."""
    from wcfmi.errors import InputError
    from wcfmi.recordings import CALIBRATIONS

    if name is not None and name not in CALIBRATIONS:
        raise InputError(f"--calibration {name}: unknown wheel (known: {', '.join(CALIBRATIONS)})")
    return name or ""


def add_verbs(verbs: Any) -> None:
    """Add ``identify`` to the sub-parsers ``verbs``."""
    p = verbs.add_parser("identify", help="fit WSL / IRE / WSC to a SmartWheel recording; velocity-estimation table")
    p.add_argument("recording", metavar="RECORDING", help="SmartWheel CSV export or SD-card .txt (one wheel)")
    add_recording_options(p)
    p.add_argument("--model", action="append", choices=("WSL", "IRE", "WSC"), help="models to fit "
                   "(repeatable; default all three; the first one is written by --ssv)")
    p.add_argument("--split", type=float, metavar="T", help="fit on t < T, check on t >= T [s] (default: the "
                   "middle)")
    p.add_argument("--starts", type=int, default=STARTS, metavar="N", help="starts of the output-error search "
                   f"(default {STARTS})")
    p.add_argument("--decimate", type=int, default=4, metavar="K", help="keep every K-th sample (moments averaged; "
                   "default 4: 60 Hz)")
    p.add_argument("--ssv", metavar="FILE.ssv", help="write the fitted chair as a parameter set for the SSP's chair")
    p.add_argument("--plot", metavar="FILE.png", help="draw measured vs predicted wheel speeds on the check part")
    p.set_defaults(func=identify)

    c = verbs.add_parser("coastdown", help="the rolling resistance over the inertia from a coast-down recording "
                         "(DiGiovine's polynomial and the direct fit of the stop, with standard errors)")
    c.add_argument("recording", metavar="RECORDING", help="SmartWheel CSV export or SD-card .txt: the chair "
                   "released, rolling freely to its stop")
    c.add_argument("--calibration", metavar="NAME", help="calibration of the wheel (an SD-card .txt needs it to "
                   "find the hands' last contact; known: smartwheel-123)")
    c.add_argument("--start", type=float, metavar="T", help="the coast's start [s] (default: the end of the last "
                   "hand contact, else the first sample)")
    c.add_argument("--radius", type=float, default=0.30, metavar="R", help="wheel radius [m] (default 0.30)")
    c.add_argument("--viscous", action="store_true", help="fit a viscous term a1 v too")
    c.add_argument("--quadratic", action="store_true", help="fit a quadratic (air drag) term a2 v² too")
    c.add_argument("--m-eq", type=float, metavar="KG", help="the equivalent mass m + 2 I_w/r² [kg]: prints the "
                   "rolling resistance F = m_eq a0")
    c.set_defaults(func=coastdown)


def identify(args: argparse.Namespace) -> int:
    """Run the fits and print the tables."""
    from wcfmi.cli.run import check_writable
    from wcfmi.errors import InputError
    from wcfmi.identify import velocity
    from wcfmi.identify.equation_error import fit_equation_error
    from wcfmi.identify.paramset import write_chair_ssv
    from wcfmi.identify.trial import from_recording
    from wcfmi.models.wheelchair import ChairParams
    from wcfmi.recordings import CALIBRATIONS, read_smartwheel

    name = calibration_name(args.calibration)
    wheel = CALIBRATIONS[name] if name else None

    def read(path: str) -> Any:
        return read_smartwheel(path, wheel)

    for flag, path in (("--ssv", args.ssv), ("--plot", args.plot)):
        if path:  # before the fits: a path that cannot be written would fail after them
            check_writable(Path(path), flag)
    recording = read(args.recording)
    if args.baseline:
        recording = recording.remove_offsets(baseline=read(args.baseline))
    if args.decimate < 1 or args.starts < 1:
        raise InputError(f"--decimate = {args.decimate}, --starts = {args.starts}: both must be >= 1")
    trial = from_recording(recording).decimate(args.decimate)
    first, last = float(trial.time[0]), float(trial.time[-1])
    split = args.split if args.split is not None else 0.5 * (first + last)
    if not first < split < last:
        raise InputError(f"--split {split:g} s: must be inside the trial, {first:g} to {last:g} s, so that both "
                         "parts have samples (default: the middle)")
    fit_on, check_on = trial.window(-math.inf, split, "fit part"), trial.window(split, math.inf, "check part")
    models = args.model or ["WSL", "IRE", "WSC"]
    start = ChairParams(dynamics=models[0], h_max=1.0 / trial.rate)
    print(f"{args.recording}: {len(trial)} samples at {trial.rate:g} Hz, one instrumented wheel, symmetric "
          f"pushing assumed; fit on t < {split:g} s, check on t >= {split:g} s; held: r = {start.r} m, "
          f"I_w = {start.I_w} kg.m2, mu_c = {start.mu_c} (WSL, IRE)")
    logging.getLogger("wcfmi.identify").setLevel(logging.ERROR)  # the flags are printed below
    fits, rows = velocity.held_out(fit_on, [fit_on, check_on], start, models=models, starts=args.starts)
    print("\noutput error (wheel-speed least squares):")
    for model, fit in fits.items():
        values = ", ".join(estimate(n, float(v), float(s)) for n, v, s in zip(fit.names, fit.values, fit.stderr,
                                                                               strict=True))
        print(f"  {model}: {values}; RMS error {fit.rms:.4f} m/s = {100 * fit.relative_rms:.2f} % of RMS speed")
    eq = fit_equation_error(fit_on, start)
    terms = ", ".join(f"{n} = {eq.value(n):.4g}" for n in eq.kept)
    print(f"equation error (W1, zero-lag filtered v, v̇): {terms}; condition number {eq.condition:.3g}; "
          f"v̇ noise without the filter {100 * eq.acceleration_noise:.0f} % of its RMS")
    print("\nvelocity estimation (fitted on the fit part):")
    print(velocity.format_table(rows))
    if len(models) > 1:  # from_recording: one wheel, both sides alike
        print("(one wheel, symmetric pushing: the chair goes straight, where WSL, IRE and WSC give the same speeds)")
    if args.ssv:
        path = write_chair_ssv(args.ssv, fits[models[0]].params,
                               description=f"{models[0]} fitted to {args.recording} (wcfmi identify)")
        print(f"\n{models[0]} fit written to {path} (wcfmi run ssp/Overground.ssd --parameter-set chair={path})")
    if args.plot:
        velocity.plot(fits, check_on, args.plot)
        print(f"plot: {args.plot}")
    return 0


def coastdown(args: argparse.Namespace) -> int:
    """Fit the coast and print both laws."""
    import numpy as np

    from wcfmi.errors import InputError
    from wcfmi.identify.coastdown import digiovine, fit_coastdown
    from wcfmi.models.propulsion import PushParams
    from wcfmi.recordings import CALIBRATIONS, read_smartwheel

    if not args.radius > 0.0 or (args.m_eq is not None and not args.m_eq > 0.0):
        raise InputError(f"--radius = {args.radius!r} m, --m-eq = {args.m_eq!r} kg: both must be > 0")
    name = calibration_name(args.calibration)
    recording = read_smartwheel(args.recording, CALIBRATIONS[name] if name else None)
    t, theta = recording.time, recording.angle
    start, why = args.start, "as given"
    if start is None:  # the coast starts where the hands last leave the rim: |Mz|/r_h falls to F_off
        p = PushParams()
        touching = (np.zeros(0, dtype=int) if recording.moments is None else
                    np.flatnonzero(np.abs(recording.moments[:, 2]) / p.r_h > p.F_off))
        start, why = ((float(t[min(int(touching[-1]) + 1, len(t) - 1)]), "the end of the hands' last contact")
                      if len(touching) else (float(t[0]), "the first sample: no hand contact found"))
    coast = t >= start
    if coast.sum() < 10:
        raise InputError(f"{args.recording}: --start {start:g} s leaves {int(coast.sum())} samples (the recording "
                         f"ends at {float(t[-1]):g} s)")
    tc, thc = t[coast] - start, theta[coast]
    poly = digiovine(tc, thc, args.radius)
    direct = fit_coastdown(tc, thc, args.radius, viscous=args.viscous, quadratic=args.quadratic)
    print(f"{args.recording}: coast from {start:.3f} s ({why}), {len(tc)} samples; rolling "
          f"{direct.rolling / recording.sample_rate:.2f} s before the stop (noise-robust detection); r = "
          f"{args.radius:g} m")
    for label, fit in (("DiGiovine (constant deceleration, rolling samples)", poly),
                       ("direct fit of the stop", direct)):
        terms = [f"v0 = {fit.v0:.4f} ± {fit.error('v0'):.2g} m/s", f"a0 = {fit.a0:.5f} ± {fit.error('a0'):.2g} m/s2"]
        terms += [f"{n} = {getattr(fit, n):.4g} ± {fit.error(n):.2g} {u}" for n, u, on in
                  (("a1", "1/s", args.viscous), ("a2", "1/m", args.quadratic)) if on and fit is direct]
        force = ""
        if args.m_eq is not None:
            force = f"; F = m_eq a0 = {fit.resistance(args.m_eq):.3f} ± {args.m_eq * fit.error('a0'):.2g} N"
        print(f"  {label}: {', '.join(terms)}; stop after {fit.stop_time:.2f} s, {fit.distance:.3f} m; residual "
              f"RMS {1e3 * fit.rms:.2f} mm{force}")
    if args.m_eq is None:
        print("  (a0 = F/m_eq: give --m-eq to get the rolling resistance F)")
    return 0
