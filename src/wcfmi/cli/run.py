"""``wcfmi run [SSP]``: run an SSP system on the master (default: the ergometer demo) and print its summary.

:func:`wcfmi.cli.build_parser` adds it with :func:`add_verbs`; the verb sets ``func`` to a function of the
parsed arguments returning the exit code; errors derived from :class:`wcfmi.errors.WcfmiError` are left to
the caller (``wcfmi.cli.main`` prints them and exits 2).

The real drive: ``run --plant can --can-interface I --can-channel C [--bitrate B]`` (or ``--variant RealDrive``,
whose ``plant`` carries :func:`wcfmi.ssp.vendor.can_drive_annotation`) puts a
:class:`~wcfmi.drive.component.DriveComponent` in the ``plant`` FMU's place through
``open_system(substitutes=...)``; nothing else in the system changes.
``--simulated-drive`` starts the simulated CiA 402 drive on an in-process ``virtual`` bus instead (the hand
moments reach it as a test-only physics input). The run writes a BLF log of the bus beside its results.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wcfmi.errors import WcfmiError
from wcfmi.results import Result

if TYPE_CHECKING:
    from wcfmi.drive.client import DriveClient
    from wcfmi.master.system import Overrides
    from wcfmi.models.motor import MotorParams
    from wcfmi.ssp import System

DEMO_STOP_TIME = 20.0
"""Simulated time of ``wcfmi run`` without an SSP [s] (the demo of :mod:`wcfmi.demo`)."""

DRIVE_LOG = "run.blf"
"""File name of the drive's BLF log, in the folder of ``--output`` (else ``out/``)."""


def _parameter_value(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or "." not in name:
        raise argparse.ArgumentTypeError(f"{text!r}: expected component.variable=value")
    return name.strip(), value.strip()


def _parameter_set(text: str) -> tuple[str | None, str]:
    comp, sep, path = text.partition("=")
    return (comp.strip(), path) if sep and "/" not in comp and not comp.endswith(".ssv") else (None, text)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``wcfmi run``."""
    parser.add_argument("ssp", nargs="?", metavar="SSP",
                        help="an .ssp archive, SSP folder, .ssd file or bare .fmu (default: the ergometer demo, ssp/)")
    parser.add_argument("--variant", metavar="V", help="the SSD to run (default SystemStructure.ssd)")
    parser.add_argument("--stop-time", type=float, metavar="T", help="simulated time [s] (default: the "
                        f"DefaultExperiment's stop time, else {DEMO_STOP_TIME:g})")
    parser.add_argument("--step", type=float, metavar="H", help="communication step [s] (default: the "
                        "DefaultExperiment's)")
    parser.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), help="coupling (default: the "
                        "DefaultExperiment's, else gauss-seidel)")
    parser.add_argument("--param", action="append", type=_parameter_value, default=[], metavar="COMP.VAR=VALUE",
                        help="set one parameter (wins over every parameter set); repeatable")
    parser.add_argument("--parameter-set", action="append", type=_parameter_set, default=[],
                        metavar="[COMP=]FILE.ssv", help="apply a parameter set to a component (found by its "
                        "parameter names when COMP is left out); repeatable, later ones win")
    parser.add_argument("--scenario", metavar="FILE.csv|.json", help="inputs over time (time, comp.input columns; "
                        "held between rows); the demo's default is its left turn")
    parser.add_argument("--output", metavar="FILE.csv|.mat", help="stream the results to a file as the run goes")
    parser.add_argument("--decimation", type=int, default=1, metavar="N", help="record every N-th step (default 1)")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the run: the ergometer's figure, else the "
                        "chair's path and speed, then every variable")
    parser.add_argument("--real-time", nargs="?", type=float, const=1.0, metavar="FACTOR",
                        help="pace the run to the wall clock (FACTOR times real time, default 1)")
    parser.add_argument("--progress", action="store_true", help="show a progress bar on stderr")
    parser.add_argument("--in-process", action="store_true", help="run pythonfmu FMUs' Python slaves in-process, "
                        "without their binary (same results, faster; wcfmi.master.pyslave)")
    parser.add_argument("--native", action="store_true", help="run the native (C) twin of every wcfmi FMU that has "
                        "one in its place (same interface and numbers, no Python inside; built into native/ "
                        "beside the FMUs on first use)")
    drive = parser.add_argument_group("the real drive", "the CiA 402 drive pair over CAN in the plant's place")
    drive.add_argument("--plant", choices=("fmu", "can"), help="the motor plant: the MotorPlant FMU, or the drive "
                       "over CAN (default: can for a variant whose plant is annotated so, e.g. RealDrive, else fmu)")
    drive.add_argument("--can-interface", metavar="I", help="python-can interface (socketcan, pcan, kvaser, "
                       "vector, ...)")
    drive.add_argument("--can-channel", metavar="C", help="python-can channel (can0, PCAN_USBBUS1, ...)")
    drive.add_argument("--bitrate", type=int, metavar="B", help="bit rate [bit/s] where the interface takes one")
    drive.add_argument("--simulated-drive", action="store_true", help="start the simulated CiA 402 drive on an "
                       "in-process virtual bus instead of a real one (no hardware; no --can-* options)")


def run(args: argparse.Namespace) -> int:
    """``wcfmi run``: run an SSP system (or the ergometer demo) and print its summary.

    With the CAN drive as the plant (``--plant can``, or a variant annotated so), the run is wrapped in
    :func:`~wcfmi.drive.client.stop_on_signals` and the drive's deadline misses and round trips are printed.
    """
    from wcfmi.cli.ssp import load_system
    from wcfmi.master import Overrides
    from wcfmi.master.system import REPO_SSP, fmu_system, read_parameter_set
    from wcfmi.ssp.vendor import is_can_drive

    path = Path(args.ssp) if args.ssp else REPO_SSP
    overrides = Overrides([(comp, read_parameter_set(file)) for comp, file in args.parameter_set],
                          dict(args.param))
    system = fmu_system(path) if path.suffix.lower() == ".fmu" else load_system(path, args.variant,
                                                                                   native=args.native)
    plants = [c.name for c in system.elements if is_can_drive(c.annotations)]
    if args.plant == "can" or (plants and args.plant != "fmu"):
        return _run_on_drive(args, path, overrides, system, plants or ["plant"])
    if args.simulated_drive or args.can_interface or args.can_channel:
        raise WcfmiError("--simulated-drive and --can-* need the drive as the plant (--plant can)")
    return _run(args, path, overrides)


def _run_on_drive(args: argparse.Namespace, path: Path, overrides: Overrides, system: System, plants: list[str]) -> int:
    """:func:`run` with the CAN drive (real, or simulated on a virtual bus) in place of the ``plants``."""
    from contextlib import ExitStack

    from wcfmi.drive.client import BusConfig, DriveClient, SafetyConfig, stop_on_signals
    from wcfmi.drive.component import DriveComponent, simulated_rig

    if len(plants) != 1 or system.component(plants[0]) is None:
        raise WcfmiError(f"{system.variant}: the CAN drive takes the place of one component (the one annotated "
                         f"so, else 'plant'), not {plants}")
    name = plants[0]
    experiment = system.default_experiment
    h = args.step if args.step is not None else (experiment.step_size if experiment else None)
    if h is None:
        raise WcfmiError(f"{system.variant}: no step size in the DefaultExperiment; give one (--step)")
    params = plant_params(system, overrides, name)
    log = (Path(args.output).parent if args.output else Path("out")) / DRIVE_LOG
    with stop_on_signals(), ExitStack() as stack:
        if args.simulated_drive:
            if args.can_interface or args.can_channel:
                raise WcfmiError("--simulated-drive starts its own virtual bus: leave out --can-interface/-channel")
            config = stack.enter_context(simulated_rig(params))
        elif args.can_interface and args.can_channel:
            config = BusConfig(args.can_interface, args.can_channel, bitrate=args.bitrate)
        else:
            raise WcfmiError("the CAN drive needs --can-interface and --can-channel (or --simulated-drive)")
        # the simulated drive shares this process (and its GIL) with the FMUs: deadlines relaxed as in
        # tests/test_drive_swap.py; a real drive keeps the defaults
        safety = (SafetyConfig(feedback_timeout=0.05, drive_heartbeat_timeout=0.3, master_heartbeat_timeout=0.3)
                  if args.simulated_drive else SafetyConfig())
        client = DriveClient(config, params=params, step=h, safety=safety, physics_input=args.simulated_drive,
                             log_path=log)
        try:
            return _run(args, path, overrides, {name: DriveComponent(name, client)})
        finally:  # a failed run too: what the drive did, and where its log is
            for line in drive_summary_lines(client):
                print(line)
            if log.is_file():
                print(f"CAN log: {log}")


def _run(args: argparse.Namespace, path: Path, overrides: Overrides, substitutes: dict[str, Any] | None = None) -> int:
    """Open the system (``substitutes`` in place of FMUs), run it, print the summary; the exit code."""
    from wcfmi import ergometer
    from wcfmi.master import FileRecorder, RealTime, Recorder, Scenario, Table, open_system

    demo = args.ssp is None
    execution, system = open_system(path, args.variant, overrides=overrides, step=args.step, algorithm=args.algorithm,
                                    in_process=args.in_process, native=args.native, substitutes=substitutes)
    with execution:
        experiment = system.default_experiment
        stop = args.stop_time or (experiment.stop_time if experiment and experiment.stop_time else DEMO_STOP_TIME)
        manipulators: list[Any] = []
        if args.scenario:
            manipulators.append(Table.read(args.scenario))
        elif demo:
            manipulators.append(Scenario(ergometer.turning_scenario(stop), ["user.steer"]))
        recorder = Recorder(args.decimation)
        observers: list[Any] = [recorder]
        if args.output:
            observers.append(FileRecorder(args.output, decimation=args.decimation))
        pacer = RealTime(args.real_time) if args.real_time else None
        print(f"{system.variant_name}: {', '.join(execution.order)} ({execution.algorithm}, h = {execution.step:g} s, "
              f"{stop:g} s)", flush=True)
        try:
            info = execution.run(stop, observers=observers, manipulators=manipulators, pacer=pacer,
                                 progress=_progress_bar if args.progress else None)
        finally:
            if args.progress:
                print(file=sys.stderr)
            if args.output:
                print(f"results: {args.output}")
    result = recorder.result()
    if info.ended_by is not None:
        print(f"{info.ended_by} ended the run at t = {info.end_time:.9g} s (fmi2Terminated)")
    for line in summary_lines(result, info.wall_time):
        print(line)
    if pacer is not None:
        stats = pacer.stats()
        print(f"real time x{args.real_time:g}: {stats.misses} overrun(s) of {info.steps} steps, "
              f"worst {stats.lateness_max * 1e3:.2f} ms late")
    if args.plot:
        from wcfmi.plot import RunMetadata, plot_run

        metadata = RunMetadata.of(system, path, algorithm=execution.algorithm, step=execution.step, stop_time=stop,
                                  extra_sets=args.parameter_set, values=args.param)
        print(f"plot: {plot_run(result, args.plot, metadata)}")
    return 0


def _progress_bar(k: int, steps: int) -> None:
    filled = 40 * k // steps
    print(f"\r[{'#' * filled}{'.' * (40 - filled)}] {100 * k // steps:3d} %", end="", file=sys.stderr, flush=True)


def drive_summary_lines(client: DriveClient) -> Iterator[str]:
    """The drive's part of the run summary: cycles, feedback-deadline misses and lockstep round trips."""
    import numpy as np

    samples = client.samples()
    trip = samples["round_trip"][samples["missed"] == 0] * 1e3
    yield (f"drive: {len(samples)} CAN cycles, {client.misses} feedback deadline miss(es) "
           f"({client.safety.feedback_timeout * 1e3:g} ms), {client.clamped} command(s) clamped")
    if trip.size:
        yield (f"drive round trip: median {np.median(trip):.3f} ms, p99 {np.percentile(trip, 99):.3f} ms, "
               f"max {trip.max():.3f} ms")


def summary_lines(result: Result, wall_time: float) -> Iterator[str]:
    """The demo's summary (:func:`wcfmi.demo.summary_lines`) for the ergometer; distance and speed otherwise."""
    from wcfmi import demo, ergometer

    names = set(result.names)
    ergometer_names = {f"{c}.{v}" for c, v in (("user", "M_L"), ("plant", "omega_L"), ("chair", "x"),
                                                ("biofeedback", "M_BF_L"))}
    if ergometer_names <= names:
        try:
            yield from demo.summary_lines(ergometer.Run(result, wall_time))
            return
        except WcfmiError as err:  # e.g. no complete push in a very short run
            logging.getLogger(__name__).info("no full summary: %s", err)
    import numpy as np

    t = result["time"]
    stop = float(t[-1] - t[0])
    if {"chair.x", "chair.y"} <= names and stop > 0:
        distance = float(np.sum(np.hypot(np.diff(result["chair.x"]), np.diff(result["chair.y"]))))
        yield f"chair: {distance:.2f} m in {stop:g} s, mean speed {distance / stop:.2f} m/s"
    yield f"run time {wall_time:.2f} s, {stop / wall_time if wall_time > 0 else float('inf'):.1f}x real time"


def plant_params(system: System, overrides: Overrides, name: str) -> MotorParams:
    """The :class:`~wcfmi.models.motor.MotorParams` of component ``name`` from the package's and given values."""
    from wcfmi.master.system import Overrides, _parameter_names, component_parameters, resolve_set_component
    from wcfmi.models.motor import MotorParams

    if overrides.sets:  # as open_system resolves them
        names = {c.name: _parameter_names(system.source_path(c)) for c in system.elements}
        overrides = Overrides([(resolve_set_component(system, s, comp, names), s) for comp, s in overrides.sets],
                              overrides.values)
    defaults = MotorParams()
    values = component_parameters(system, overrides)[name]
    try:
        params: MotorParams = defaults.replace(**{k: type(getattr(defaults, k))(v) for k, v in values.items()})
    except (AttributeError, TypeError, ValueError) as err:
        raise WcfmiError(f"{name}: parameters {dict(values)} are not motor parameters: {err}") from err
    return params


def add_verbs(verbs: Any) -> None:
    """Add ``run`` to the sub-parsers ``verbs`` of the ``wcfmi`` parser."""
    p_run = verbs.add_parser("run", help="run an SSP system (default: the ergometer demo) and print its summary")
    add_run_arguments(p_run)
    p_run.set_defaults(func=run)
