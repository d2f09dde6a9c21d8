"""``wcfmi identify RECORDING [RIGHT]`` and ``wcfmi coastdown RECORDING``: fit the chair models to recordings.

``identify``: one instrumented wheel (symmetric pushing assumed: both wheels get its moment and speed), or the left
and right wheels' files of one trial. The trial is cut in two at ``--split``: every model is fitted (output error)
on the first part and checked on the second (and on ``--check`` trials); each parameter is printed fitted or held
(:mod:`wcfmi.identify.report`), with m_eq and F and the warnings, the bootstrap standard errors beside the
least-squares ones with ``--bootstrap N`` (:mod:`wcfmi.identify.bootstrap`) and the held-out part's prediction
error; the equation-error fit of the first part is printed beside, with its conditioning. ``coastdown``: the free
coast after the hands' last contact.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from wcfmi.cli.run import check_writable
from wcfmi.errors import InputError
from wcfmi.identify.calibration import GAIN_UNCERTAINTY
from wcfmi.identify.output_error import BOUNDS
from wcfmi.models.propulsion import PushParams
from wcfmi.models.wheelchair import ChairParams

# wcfmi --help imports every verb's module: the heavier parts its verbs need are imported in them (the recordings'
# readers, the fits' reports and SSV writer).

STARTS = 3
"""Starts of the output-error search, the default of ``identify`` and ``study identify`` alike."""

UNITS = {"m": "kg", "J_G": "kg.m2", "mu_r": "", "mu_c": "", "x_G": "m", "CdA": "m2", "c_s": "m"}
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
    from wcfmi.recordings import CALIBRATIONS

    if name is not None and name not in CALIBRATIONS:
        raise InputError(f"--calibration {name}: unknown wheel (known: {', '.join(CALIBRATIONS)})")
    return name or ""


def add_verbs(verbs: Any) -> None:
    """Add ``identify`` and ``coastdown`` to the sub-parsers ``verbs``."""
    p = verbs.add_parser("identify", help="fit WSL / IRE / WSC to a SmartWheel recording; velocity-estimation table")
    p.add_argument("recordings", nargs="+", metavar="RECORDING", help="SmartWheel CSV export or SD-card .txt: one "
                   "file (one instrumented wheel, symmetric pushing assumed), or the LEFT and RIGHT wheels' files "
                   "of one trial (each side its own moment and speed)")
    add_recording_options(p)
    p.add_argument("--model", action="append", choices=("WSL", "IRE", "WSC"), help="models to fit "
                   "(repeatable; default all three; the first one is written by --ssv)")
    p.add_argument("--free", action="append", default=[], metavar="NAME", choices=sorted(BOUNDS),
                   help="fit this chair parameter too (repeatable; default per model: WSL, IRE m, mu_r; WSC m, "
                   "J_G, mu_r, mu_c)")
    p.add_argument("--hold", action="append", default=[], metavar="NAME", help="hold this parameter at its value "
                   "(repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a chair parameter's value: "
                   "held at it, or the search's start where fitted (repeatable; e.g. CdA=0, I_w=0.12)")
    p.add_argument("--split", type=float, metavar="T", help="fit on t < T, check on t >= T [s] (default: the "
                   "middle)")
    p.add_argument("--check", action="append", default=[], metavar="OTHER", help="also predict this recording "
                   "with each fit (cross-trial prediction; repeatable; two-wheel fits take LEFT,RIGHT)")
    p.add_argument("--starts", type=int, default=STARTS, metavar="N", help="starts of the output-error search "
                   f"(default {STARTS})")
    p.add_argument("--decimate", type=int, default=4, metavar="K", help="keep every K-th sample (moments averaged; "
                   "default 4: 60 Hz)")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N", help="also give each fitted parameter a "
                   "moving-block bootstrap standard error from N refits (e.g. 50; default 0: none)")
    p.add_argument("--gain-uncertainty", type=float, default=GAIN_UNCERTAINTY, metavar="REL", help="relative "
                   "standard uncertainty of each --calibration gain, carried into the fit as its own standard error "
                   f"(default {GAIN_UNCERTAINTY:g}: an assumption; set it from the wheel's calibration report)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap's resampling (default 0)")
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


def chair_settings(pairs: list[str]) -> dict[str, float]:
    """``--set NAME=VALUE`` pairs, each a float field of ChairParams."""
    from wcfmi.identify.report import NOT_PHYSICAL

    fields = {f.name for f in dataclasses.fields(ChairParams)} - set(NOT_PHYSICAL)
    found = {}
    for pair in pairs:
        name, _, text = pair.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if name not in fields or not math.isfinite(value):
            raise InputError(f"--set {pair!r}: expected NAME=number with NAME a chair parameter "
                             f"({', '.join(sorted(fields))})")
        found[name] = value
    return found


def identify(args: argparse.Namespace) -> int:
    """Run the fits and print, per model, every parameter fitted or held, m_eq and F, the warnings, the tables."""
    from wcfmi.identify import report, velocity
    from wcfmi.identify.bootstrap import bootstrap, format_bootstrap
    from wcfmi.identify.calibration import calibration_errors, format_calibration
    from wcfmi.identify.equation_error import fit_equation_error
    from wcfmi.identify.output_error import FREE, fit_output_error
    from wcfmi.identify.paramset import write_chair_ssv
    from wcfmi.identify.trial import from_recording, from_recordings
    from wcfmi.recordings import CALIBRATIONS, read_smartwheel

    name = calibration_name(args.calibration)
    wheel = CALIBRATIONS[name] if name else None
    raw: dict[str, Any] = {}  # each file read once: another calibration recomputes its moments from the channels

    def read(path: str, calibration: Any) -> Any:
        if path not in raw:
            raw[path] = read_smartwheel(path, wheel)
        same = calibration is None or calibration is wheel
        return raw[path] if same else raw[path].calculate_forces_and_moments(calibration)

    def trial_of(paths: list[str], calibration: Any = wheel) -> Any:
        baseline = read(args.baseline, calibration) if args.baseline else None
        recordings = [read(path, calibration) for path in paths]
        if baseline is not None:
            recordings = [recording.remove_offsets(baseline=baseline) for recording in recordings]
        return from_recording(recordings[0]) if len(recordings) == 1 else from_recordings(*recordings)

    if len(args.recordings) > 2:
        raise InputError(f"{len(args.recordings)} recordings: give one (symmetric pushing assumed) or the LEFT and "
                         "RIGHT wheels' files of one trial")
    for flag, path in (("--ssv", args.ssv), ("--plot", args.plot)):
        if path:  # before the fits: a path that cannot be written would fail after them
            check_writable(Path(path), flag)
    if args.decimate < 1 or args.starts < 1:
        raise InputError(f"--decimate = {args.decimate}, --starts = {args.starts}: both must be >= 1")
    if not 0.0 < args.gain_uncertainty < 1.0:
        raise InputError(f"--gain-uncertainty = {args.gain_uncertainty!r}: a relative standard uncertainty in (0, 1)")
    if args.bootstrap == 1 or args.bootstrap < 0:
        raise InputError(f"--bootstrap = {args.bootstrap}: give at least 2 refits (or 0 for none)")
    given = chair_settings(args.set)
    unknown = [n for n in args.hold if n not in BOUNDS and n not in given]
    trial = trial_of(args.recordings).decimate(args.decimate)
    checks = [trial_of(other.split(",")).decimate(args.decimate) for other in args.check]
    first, last = float(trial.time[0]), float(trial.time[-1])
    split = args.split if args.split is not None else 0.5 * (first + last)
    if not first < split < last:
        raise InputError(f"--split {split:g} s: must be inside the trial, {first:g} to {last:g} s, so that both "
                         "parts have samples (default: the middle)")
    if unknown:
        raise InputError(f"--hold {unknown[0]}: not a fitted parameter ({', '.join(sorted(BOUNDS))}); to hold "
                         "another one at a value, --set it")
    fit_on, check_on = trial.window(-math.inf, split, "fit part"), trial.window(split, math.inf, "check part")
    models = args.model or ["WSL", "IRE", "WSC"]
    two = len(args.recordings) == 2
    print(f"{' + '.join(args.recordings)}: {len(trial)} samples at {trial.rate:g} Hz, "
          + ("two instrumented wheels (each side its own moment and speed)" if two else
             "one instrumented wheel, symmetric pushing assumed") +
          f"; fit on t < {split:g} s, check on t >= {split:g} s" + (f" and on {len(checks)} other trial(s)"
                                                                   if checks else ""))
    logging.getLogger("wcfmi.identify").setLevel(logging.ERROR)  # the flags are printed below
    fits = {}
    for model in models:
        free = tuple(dict.fromkeys(n for n in (*FREE[model], *args.free) if n not in args.hold))
        if not free:
            raise InputError(f"{model}: every parameter is held (--hold): nothing to fit")
        start = ChairParams(dynamics=model, h_max=1.0 / trial.rate, omega0=0.0).replace(**given)
        fits[model] = fit_output_error(fit_on, start, free=free, starts=args.starts)
    print("\noutput error (wheel-speed least squares), each parameter fitted (± standard error) or held:")
    for model, fit in fits.items():
        listed = report.estimates(fit, given)
        fitted = ", ".join(str(r) for r in listed if r.fitted)
        print(f"  {model}: {fitted}; RMS error {fit.rms:.4f} m/s = {100 * fit.relative_rms:.2f} % of RMS speed")
        pair = report.derived(fit)
        print(f"    m_eq = {pair['m_eq'][0]:.4g} ± {pair['m_eq'][1]:.2g} kg, F = {pair['F'][0]:.4g} ± "
              f"{pair['F'][1]:.2g} N (what a straight trial determines)")
        if len(fit.names) > 1:
            print("    correlation: " + "; ".join(line.strip() for line in report.correlation_lines(fit)[1:]))
        if args.bootstrap and len(fit.names) > len(fit.unidentifiable):
            boot = bootstrap(fit, fit_on, replicates=args.bootstrap, seed=args.seed)
            print("    " + format_bootstrap(fit, boot, pair))
        if wheel is not None and len(fit.names) > len(fit.unidentifiable):
            def fit_part(calibration: Any) -> Any:
                return trial_of(args.recordings, calibration).decimate(args.decimate).window(-math.inf, split)
            spread = calibration_errors(fit, fit_part, wheel, relative=args.gain_uncertainty)
            print("    " + format_calibration(fit, spread))
        held = velocity.prediction_errors(fit.params, check_on)
        print("    held-out (check part, not fitted): " + "; ".join(
            f"{r.wheel} RMS error {r.rms:.4f} m/s = {r.percent_rms:.2f} %, mean error {r.mean:+.4f} m/s"
            for r in held) + f" (fit part {100 * fit.relative_rms:.2f} %): what model error adds to the noise")
        print("    held: " + ", ".join(str(r).replace(" (held: ", " (") for r in listed if not r.fitted))
        for warning in report.warnings(fit):
            logging.getLogger("wcfmi.cli").warning(f"{model}: {warning}")
    eq = fit_equation_error(fit_on, ChairParams(dynamics=models[0], h_max=1.0 / trial.rate).replace(**given))
    terms = ", ".join(f"{n} = {eq.value(n):.4g}" for n in eq.kept)
    print(f"equation error (W1, zero-lag filtered v, v̇): {terms}; condition number {eq.condition:.3g}; "
          f"v̇ noise without the filter {100 * eq.acceleration_noise:.0f} % of its RMS")
    rows = [row for model in models for t in (fit_on, check_on, *checks)
            for row in velocity.prediction_errors(fits[model].params, t)]
    print("\nvelocity estimation (fitted on the fit part):")
    print(velocity.format_table(rows))
    if len(models) > 1 and not two:  # from_recording: one wheel, both sides alike
        print("(one wheel, symmetric pushing: the chair goes straight, where WSL, IRE and WSC give the same speeds)")
    if args.ssv:
        path = write_chair_ssv(args.ssv, fits[models[0]].params,
                               description=f"{models[0]} fitted to {' + '.join(args.recordings)} (wcfmi identify)")
        print(f"\n{models[0]} fit written to {path} (wcfmi run ssp/Overground.ssd --parameter-set chair={path})")
    if args.plot:
        velocity.plot(fits, check_on, args.plot)
        print(f"plot: {args.plot}")
    return 0


def coastdown(args: argparse.Namespace) -> int:
    """Fit the coast and print both laws."""
    from wcfmi.identify.coastdown import digiovine, fit_coastdown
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
