"""The ``study`` verbs of the ``wcfmi`` command line: ``sensitivity``, ``stability-map`` and ``identify``.

Each runs its sweep (:mod:`wcfmi.studies`) on a Dask LocalCluster of ``--workers`` processes (default 2), on an
existing scheduler (``--scheduler tcp://host:port``), or in this process (``--in-process``), with a progress bar
on stderr; the results are the same table either way.
"""

from __future__ import annotations

import argparse
import functools
import logging
import math
import sys
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wcfmi.cli.identify import STARTS, UNITS, add_recording_options, calibration_name, estimate
from wcfmi.cli.run import check_writable
from wcfmi.errors import InputError
from wcfmi.models.wheelchair import ChairParams

# wcfmi --help imports every verb's module: wcfmi.studies (Dask, pandas) and the recordings' readers are imported
# by the verbs

if TYPE_CHECKING:
    import pandas as pd

    from wcfmi.studies.sweep import RunFunction


def progress_bar(done: int, total: int) -> None:
    """``[#########...........]  12/31 runs`` on stderr, redrawn in place as it grows; a newline at the end."""
    width = 30
    filled = width * done // total
    if done not in (1, total) and filled == width * (done - 1) // total:
        return
    end = "\n" if done == total else ""
    print(f"\r[{'#' * filled}{'.' * (width - filled)}] {done:>4}/{total} runs", end=end, file=sys.stderr,
          flush=True)


@contextmanager
def client_of(args: argparse.Namespace) -> Iterator[Any]:
    """The Dask client the options ask for, or None with ``--in-process``."""
    if args.in_process:
        yield None
        return
    try:
        import distributed

        from wcfmi.studies.sweep import open_client
    except ModuleNotFoundError as err:
        if err.name not in ("dask", "distributed"):
            raise
        raise InputError("a study on Dask needs dask.distributed: pip install 'wcfmi[studies]' "
                         "(or run it with --in-process)") from err
    if not args.verbose:  # distributed logs every worker's start and stop at INFO (its import sets that level)
        logging.getLogger(distributed.__name__).setLevel(logging.WARNING)
    with open_client(args.scheduler, workers=args.workers) as client:
        yield client


def run_sweep(args: argparse.Namespace, fn: RunFunction, runs: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """The sweep of ``fn`` over ``runs`` where the options say; failed runs reported on stderr."""
    from wcfmi.studies.sweep import sweep

    with client_of(args) as client:
        table = sweep(fn, runs, seed=args.seed, client=client, progress=progress_bar)
    failed = table[table["error"] != ""]
    for _, row in failed.head(5).iterrows():
        print(f"wcfmi: run {row['run']} failed: {row['error']}", file=sys.stderr)
    if len(failed):
        print(f"wcfmi: {len(failed)} of {len(table)} runs failed (their rows have the error)", file=sys.stderr)
    if args.runs:
        write_csv(table, args.runs)
    return table


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse ``--runs``, ``--output`` and ``--plot`` paths that cannot be written, before the sweep."""
    for flag in ("--runs", "--output", "--plot"):
        path = getattr(args, flag[2:], None)
        if path:
            check_writable(Path(path), flag)


def write_csv(table: pd.DataFrame, path: str | Path) -> None:
    """Write ``table`` as CSV, its folder made; a path that cannot be written is one error line."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        table.to_csv(path, index=False)
    except OSError as err:
        raise InputError(f"{path}: cannot write the table ({err.strerror or err})") from err


def parse_settings(pairs: Sequence[str]) -> dict[str, float]:
    """``component.field=value`` pairs as a dict of floats."""
    out = {}
    for pair in pairs:
        name, _, value = pair.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if "." not in name or not math.isfinite(number):
            raise InputError(f"--set {pair!r}: expected component.field=number, e.g. chair.m=80")
        out[name] = number
    return out


def sensitivity(args: argparse.Namespace) -> int:
    """``wcfmi study sensitivity``: S_p of the rendered feel or of the velocity-prediction error."""
    check_outputs(args)
    from wcfmi.studies import sensitivity as sens
    from wcfmi.studies.feel import CHAIR_PARAMETERS

    chair = ChairParams()
    base = {f"chair.{n}": float(getattr(chair, n)) for n in CHAIR_PARAMETERS}
    held: dict[str, Any] = {}
    if args.chair:  # the sensitivities at a fitted chair (identify --ssv), not at the default one
        from wcfmi.identify.paramset import read_chair_ssv

        for name, value in read_chair_ssv(args.chair).items():
            if name in CHAIR_PARAMETERS:
                base[f"chair.{name}"] = float(value)
            else:
                held[f"chair.{name}"] = value
    base.update(parse_settings(args.set))
    names = args.param or [f"chair.{n}" for n in CHAIR_PARAMETERS]
    fn: RunFunction
    if args.error == "feel":
        from wcfmi.studies.feel import rendered_feel

        stop_time = 2.0 if args.stop_time is None else args.stop_time
        fn, outputs, fixed = rendered_feel, ["tracking_error", "stability_margin"], {"stop_time": stop_time}
        base.update({name: _default(name) for name in names if name not in base})
    else:
        if args.recording is None:
            raise InputError("study sensitivity --error prediction needs --recording FILE.csv (a SmartWheel CSV)")
        from wcfmi.recordings import CALIBRATIONS, read_smartwheel
        from wcfmi.studies.prediction import trial_from_recording, velocity_prediction_error

        name = calibration_name(args.calibration)
        wheel = CALIBRATIONS[name] if name else None
        recording = read_smartwheel(args.recording, wheel)
        if args.baseline:
            recording = recording.remove_offsets(baseline=read_smartwheel(args.baseline, wheel))
        trial = trial_from_recording(recording, stop_time=args.stop_time)
        fn, outputs, fixed = functools.partial(velocity_prediction_error, trial=trial), ["rms_error",
                                                                                        "rms_error_pct"], held
    table = run_sweep(args, fn, sens.runs(base, names, step=args.step, fixed=fixed))
    result = sens.sensitivities(table, outputs)
    if args.output:
        write_csv(result, args.output)
    print(f"sensitivity S = (Δe/e)/(Δp/p) for ±{100 * args.step:g} % of each parameter ({len(table)} runs)")
    for line in sensitivity_lines(result, names, outputs):
        print(line)
    return 0


def identify_trials(args: argparse.Namespace) -> int:
    """``wcfmi study identify``: output-error fits of many recordings from many starts, the best of each printed."""
    check_outputs(args)
    from wcfmi.studies import identification

    if args.starts < 1 or args.decimate < 1:
        raise InputError(f"--starts = {args.starts}, --decimate = {args.decimate}: both must be >= 1")
    missing = [path for path in args.recordings if not Path(path).is_file()]
    if missing:  # a mistake in the command, not one run's failure (a malformed recording is that)
        more = f" (nor {len(missing) - 1} more)" if missing[1:] else ""
        raise InputError(f"{missing[0]}: no such recording{more}")
    models = args.model or ["WSL"]
    table = run_sweep(args, identification.fit_run,
                      identification.runs(args.recordings, models, args.starts, decimate=args.decimate,
                                          baseline=args.baseline, calibration=calibration_name(args.calibration)))
    best = identification.best_fits(table)
    if args.output:
        write_csv(best, args.output)
    print(f"output-error fits: {len(args.recordings)} recording(s) × {len(models)} model(s) × {args.starts} "
          f"start(s) ({len(table)} runs; one instrumented wheel, symmetric pushing assumed); the best start of each:")
    for _, row in best.iterrows():
        values = ", ".join(estimate(n, float(row[n]), float(row[f"{n}_stderr"])) for n in UNITS
                           if n in row and not math.isnan(row[n]))
        print(f"  {Path(row['recording']).name} {row['dynamics']}: {values}; wheel-speed error "
              f"{row['rms_pct']:.2f} % of the RMS speed")
    return 0 if len(best) == len(args.recordings) * len(models) else 1


def sensitivity_lines(result: pd.DataFrame, names: Sequence[str], outputs: Sequence[str]) -> list[str]:
    """The table as printed: a column group per output (S₋, S₊, S), a row per parameter with its base value."""
    groups = [f"{o} (base {result[result.output == o].e0.iloc[0]:.4g})" for o in outputs]
    lines = [f"{'':<26}" + "".join(f"  {g:<29}" for g in groups),
             f"{'parameter':<16}{'value':>10}" + "".join(f"  {'S-':>9} {'S+':>9} {'S':>9}" for _ in outputs)]
    indexed = result.set_index(["parameter", "output"])
    for name in names:
        value = float(result[result.parameter == name].value.iloc[0])
        cells = "".join("  " + " ".join(f"{indexed.loc[(name, o), k]:>9.4g}" for k in ("S_minus", "S_plus", "S"))
                        for o in outputs)
        lines.append(f"{name:<16}{value:>10.4g}{cells}")
    return [line.rstrip() for line in lines]


def _default(name: str) -> float:
    """The default value of a ``component.field`` parameter of the ergometer."""
    from wcfmi.studies.feel import setup

    component, _, field = name.partition(".")
    try:
        value = getattr(getattr(setup({}), component), field)
    except AttributeError as err:
        raise InputError(f"--param {name!r}: no such ergometer parameter (component.field, e.g. hand.m_h)") \
            from err
    return float(value)


def stability_map(args: argparse.Namespace) -> int:
    """``wcfmi study stability-map``: the loop's stability over mass × yaw inertia, its minima, a plot."""
    check_outputs(args)
    from wcfmi.studies import stability as st

    masses = st.log_grid(args.masses, name="--masses", unit="kg")
    inertias = st.log_grid(args.yaw_inertias, name="--yaw-inertias", unit="kg.m2")
    table = run_sweep(args, st.stability_point, st.grid(masses, inertias))
    if args.output:
        write_csv(table, args.output)
    m_min, J_min = st.minimal_inertias(table)
    print(f"stability map, {len(masses)} masses × {len(inertias)} yaw inertias ({len(table)} runs): stable for "
          f"m ≥ {m_min:.4g} kg and J ≥ {J_min:.4g} kg·m² on the grid (paper: {st.PAPER_LIMITS[0]:g} kg, "
          f"{st.PAPER_LIMITS[1]:g} kg·m²)")
    if args.plot:
        print(st.plot_stability_map(table, args.plot))
    return 0


def add_verbs(verbs: Any) -> None:
    """Add ``study`` with its three sub-verbs to the sub-parsers ``verbs``."""
    p_study = verbs.add_parser("study", help="parameter studies: sensitivity, stability map, identification (on "
                               "Dask)")
    studies = p_study.add_subparsers(dest="study", required=True)
    common = argparse.ArgumentParser(add_help=False)
    where = common.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this Dask scheduler's workers")
    where.add_argument("--in-process", action="store_true", help="run every run in this process (no Dask)")
    common.add_argument("--workers", type=int, default=2, metavar="N",
                        help="worker processes of the LocalCluster (default 2)")
    common.add_argument("--seed", type=int, default=None, help="seed of the sweep (each run gets its own)")
    common.add_argument("--runs", metavar="FILE.csv", help="write the table of every run (parameters, outputs, "
                        "error)")
    common.add_argument("--output", metavar="FILE.csv", help="write the result table")

    p_sens = studies.add_parser("sensitivity", parents=[common], help="S_p = (Δe/e)/(Δp/p) for ±10 %% of every "
                                "parameter")
    p_sens.add_argument("--error", choices=("feel", "prediction"), default="feel",
                        help="feel: the ergometer's tracking error and stability margin (default); prediction: "
                        "the velocity-prediction error on --recording")
    p_sens.add_argument("--param", action="append", default=[], metavar="COMPONENT.FIELD",
                        help="a parameter to vary (repeat; default: every physical chair.* parameter)")
    p_sens.add_argument("--set", action="append", default=[], metavar="COMPONENT.FIELD=VALUE",
                        help="base value of a parameter (repeat)")
    p_sens.add_argument("--step", type=float, default=0.1, help="relative change of each parameter (default 0.1)")
    p_sens.add_argument("--stop-time", type=float, default=None, metavar="T",
                        help="seconds of each ergometer run (feel, default 2) or of the recording kept "
                        "(prediction, default all)")
    p_sens.add_argument("--recording", metavar="FILE.csv", help="SmartWheel CSV of the trial (prediction)")
    p_sens.add_argument("--chair", metavar="FILE.ssv", help="take the sensitivities at this chair (a fitted one: "
                        "wcfmi identify --ssv), not at the default chair; --set wins over it")
    add_recording_options(p_sens)
    p_sens.set_defaults(func=sensitivity)

    p_id = studies.add_parser("identify", parents=[common], help="output-error fits of many recordings from many "
                              "starts (each fit one run)")
    p_id.add_argument("recordings", nargs="+", metavar="RECORDING", help="SmartWheel CSV exports or SD .txt files "
                      "(one wheel each)")
    p_id.add_argument("--model", action="append", choices=("WSL", "IRE", "WSC"), help="models to fit (repeatable; "
                      "default WSL)")
    p_id.add_argument("--starts", type=int, default=STARTS, metavar="N", help="starts per recording and model: "
                      f"the default chair, then drawn within the bounds from --seed (default {STARTS}, as identify)")
    p_id.add_argument("--decimate", type=int, default=4, metavar="K", help="keep every K-th sample (default 4: "
                      "60 Hz)")
    add_recording_options(p_id)
    p_id.set_defaults(func=identify_trials)

    p_map = studies.add_parser("stability-map", parents=[common], help="stability of the loop with the user over "
                               "virtual mass × yaw inertia")
    p_map.add_argument("--masses", default="1:100:25", metavar="LO:HI:N", help="log grid of masses [kg] "
                       "(default 1:100:25)")
    p_map.add_argument("--yaw-inertias", default="0.05:10:25", metavar="LO:HI:N", help="log grid of yaw "
                       "inertias [kg.m2] (default 0.05:10:25)")
    p_map.add_argument("--plot", metavar="FILE.png", help="draw the map")
    p_map.set_defaults(func=stability_map)
