"""``wcfmi run [SSP]``: run an SSP system on the master (default: the ergometer demo) and print its summary.

The run is :func:`wcfmi.simulation.simulate`'s: this module parses the flags, builds the checkout's
FMUs (:func:`wcfmi.cli.ssp.load_system`), calls the library and prints what it returns.

:func:`wcfmi.cli.build_parser` adds it with :func:`add_verbs`; the verb sets ``func`` to a function of the
parsed arguments returning the exit code; errors derived from :class:`wcfmi.errors.WcfmiError` are left to
the caller (``wcfmi.cli.main`` prints them and exits 2).

The real drive: ``run --plant can --can-interface I --can-channel C [--bitrate B]`` (or ``--variant RealDrive``,
whose system annotation :func:`wcfmi.ssp.vendor.can_drive_annotation` names the ``plant``) puts a
:class:`~wcfmi.drive.component.DriveComponent` in the ``plant`` FMU's place through
``wcfmi.simulation.Simulation(substitutes=...)``; nothing else in the system changes.
``--simulated-drive`` starts the simulated CiA 402 drive on an in-process ``virtual`` bus instead (the hand
moments reach it as a test-only physics input). The run writes a BLF log of the bus beside its results.

SIGINT and SIGTERM end a run between two steps (:class:`StopSignals`): the components are terminated and
freed, the results kept, and the exit code is 130 or 143.
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from contextlib import ExitStack
from pathlib import Path
from types import FrameType, TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np

from wcfmi import demo
from wcfmi.cli.rtcheck import add_pacing_arguments, make_pacer, report_lines
from wcfmi.cli.ssp import load_system, parameter_set_argument, parameter_value
from wcfmi.cli.view import add_run_arguments as add_view_arguments
from wcfmi.cli.view import check_run_flags as check_view_flags
from wcfmi.cli.view import open_run_view
from wcfmi.errors import WcfmiError
from wcfmi.master.exchange import integration_lines, integrations
from wcfmi.models.motor import MotorParams
from wcfmi.simulation import STOP_TIME, Plan, open_simulation, plan
from wcfmi.ssp.vendor import SOLVERS, can_drive_components

if TYPE_CHECKING:
    from wcfmi.drive.client import DriveClient
    from wcfmi.drive.config import BusConfig

# wcfmi --help imports every verb's module: wcfmi.checkout (the build side), wcfmi.drive (python-can) and wcfmi.plot
# (matplotlib) are imported where a run needs them

class StopSignals:
    """SIGINT and SIGTERM set :attr:`event` (the run loop ends between two steps) instead of raising.

    A KeyboardInterrupt raised inside a pythonfmu binary's doStep is a Fatal error there (and crashed the
    process), so the handler only sets the flag. A second signal puts the previous handlers back, so a third
    one interrupts at once (a run stuck in a component).
    """

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():  # only there can Python handle signals
            self._previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._restore()

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:
            self._restore()
        self.signum = signum
        self.event.set()

    def _restore(self) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous = {}

    @property
    def name(self) -> str:
        """``SIGINT`` or ``SIGTERM``."""
        return signal.Signals(self.signum).name if self.signum is not None else ""

    @property
    def exit_code(self) -> int:
        """128 + the signal number (130 for SIGINT, 143 for SIGTERM), as shells report it."""
        return 128 + (self.signum or 0)


def _per_component(kind: Callable[[str], Any]) -> Callable[[str], tuple[str | None, Any]]:
    """``[COMP=]VALUE`` as (COMP or None, VALUE of ``kind``): a setting for one component, or for all."""
    def parse(text: str) -> tuple[str | None, Any]:
        comp, sep, value = text.rpartition("=")
        try:
            return (comp.strip() if sep else None), kind(value.strip())
        except (ValueError, argparse.ArgumentTypeError) as err:
            raise argparse.ArgumentTypeError(f"{text!r}: expected [component=]value ({err})") from err
    return parse


def _solver_name(text: str) -> str:
    if text not in SOLVERS:
        raise argparse.ArgumentTypeError(f"{text!r}: the solver is one of {', '.join(SOLVERS)}")
    return text


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``wcfmi run``."""
    parser.add_argument("ssp", nargs="?", metavar="SSP",
                        help="an .ssp archive, SSP folder, .ssd file or bare .fmu (default: the ergometer demo, ssp/)")
    parser.add_argument("--variant", metavar="V", help="the SSD to run (default SystemStructure.ssd)")
    parser.add_argument("--stop-time", type=float, metavar="T", help="simulated time [s] (default: the "
                        f"DefaultExperiment's stop time, else {STOP_TIME:g})")
    parser.add_argument("--step", type=float, metavar="H", help="communication step [s] (default: the "
                        "DefaultExperiment's)")
    parser.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), help="coupling (default: the "
                        "DefaultExperiment's, else gauss-seidel)")
    parser.add_argument("--param", action="append", type=parameter_value, default=[], metavar="COMP.VAR=VALUE",
                        help="set one parameter (wins over every parameter set); repeatable")
    parser.add_argument("--parameter-set", action="append", type=parameter_set_argument, default=[],
                        metavar="[COMP=]FILE.ssv", help="apply a parameter set to a component (found by its "
                        "parameter names when COMP is left out); repeatable, later ones win")
    parser.add_argument("--scenario", metavar="FILE.csv|.json", help="inputs over time (time, comp.input columns; "
                        "held between rows); a User's own turn (turn_* parameters, the demo's) adds to its steer")
    parser.add_argument("--output", metavar="FILE.csv|.mat", help="stream the results to a file as the run goes")
    parser.add_argument("--decimation", type=int, default=1, metavar="N", help="record every N-th step (default 1)")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the run: the ergometer's figure, else the "
                        "chair's path and speed, then every variable")
    parser.add_argument("--real-time", nargs="?", type=float, const=1.0, metavar="FACTOR",
                        help="pace the run to the wall clock (FACTOR times real time, default 1)")
    add_pacing_arguments(parser)
    parser.add_argument("--progress", action="store_true", help="show a progress bar on stderr")
    parser.add_argument("--in-process", action="store_true", help="run pythonfmu FMUs' Python slaves in-process, "
                        "without their binary (same results, faster; wcfmi.master.pyslave)")
    parser.add_argument("--native", action="store_true", help="run the native (C) twin of every wcfmi FMU that has "
                        "one in its place (same interface and numbers, no Python inside; built into native/ "
                        "beside the FMUs on first use)")
    exchange = parser.add_argument_group("Model Exchange", "FMUs the master integrates (docs/guide.md)")
    exchange.add_argument("--model-exchange", action="store_true", help="run FMUs that have both interfaces as "
                          "Model Exchange (default: co-simulation where an FMU has it)")
    exchange.add_argument("--solver", action="append", type=_per_component(_solver_name), default=[],
                          metavar="[COMP=]NAME", help=f"integrate with {', '.join(SOLVERS)} (default cvode); "
                          "without COMP every Model Exchange component; repeatable")
    exchange.add_argument("--rtol", action="append", type=_per_component(float), default=[], metavar="[COMP=]R",
                          help="CVode's relative tolerance (default 1e-5)")
    exchange.add_argument("--max-step", action="append", type=_per_component(float), default=[],
                          metavar="[COMP=]H", help="the solver's largest step [s] (default: CVode unbounded, "
                          "fixed-step one step per communication step)")
    drive = parser.add_argument_group("the real drive", "the CiA 402 drive pair over CAN in the plant's place")
    drive.add_argument("--plant", choices=("fmu", "can"), help="the motor plant: the MotorPlant FMU, or the drive "
                       "over CAN (default: can for a variant whose plant is annotated so, e.g. RealDrive, else fmu)")
    drive.add_argument("--can-interface", metavar="I", help="python-can interface (socketcan, pcan, kvaser, "
                       "vector, loopback for wcfmi drive-sim on this machine, ...)")
    drive.add_argument("--can-channel", metavar="C", help="python-can channel (can0, PCAN_USBBUS1, ...)")
    drive.add_argument("--bitrate", type=int, metavar="B", help="bit rate [bit/s] where the interface takes one")
    drive.add_argument("--no-can-log", action="store_true", help="write no BLF log of the run's CAN frames "
                       "(default: every frame, beside --output: run.csv -> run.blf)")
    drive.add_argument("--simulated-drive", action="store_true", help="start the simulated CiA 402 drive on an "
                       "in-process virtual bus instead of a real one (no hardware); with --can-*, the simulated "
                       "drive runs there already (wcfmi drive-sim; the hand moments go to it too)")
    add_view_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """``wcfmi run``: run an SSP system (or the ergometer demo) and print its summary.

    The flags are checked first (:func:`check_flags`), then the run goes under :class:`StopSignals`. With the
    CAN drive as the plant (``--plant can``, or a variant annotated so), the drive's deadline misses and round
    trips are printed.
    """
    check_flags(args)
    with StopSignals() as signals:
        return _run_system(args, signals)


def _run_system(args: argparse.Namespace, signals: StopSignals) -> int:
    """Build and load the system once, work out the run (:func:`wcfmi.simulation.plan`), run it with its plant."""
    from wcfmi.checkout import REPO_SSP  # the build tooling: pythonfmu, only for a run

    path = Path(args.ssp) if args.ssp else REPO_SSP
    with ExitStack() as stack:
        # an archive is unpacked once, into a folder that lives as long as the run
        workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="wcfmi-run-"))) if (
            path.suffix.lower() == ".ssp") else None
        system, twins = load_system(path, args.variant, native=args.native, workdir=workdir)
        planned = plan(system, stop_time=args.stop_time, step=args.step, algorithm=args.algorithm,
                       parameters=dict(args.param), parameter_sets=args.parameter_set)
        plants = can_drive_components(system.annotations)
        if args.plant == "can" or (plants and args.plant != "fmu"):
            return _run_on_drive(args, path, planned, twins, args.scenario, plants or ["plant"], signals)
        if args.simulated_drive or args.can_interface or args.can_channel:
            raise WcfmiError("--simulated-drive and --can-* need the drive as the plant (--plant can)")
        return _run(args, path, planned, twins, args.scenario, signals)


def check_flags(args: argparse.Namespace) -> None:
    """Refuse numeric flags no run can use, and outputs that cannot be written, before anything starts."""
    if args.stop_time is not None and not (math.isfinite(args.stop_time) and args.stop_time >= 0):
        raise WcfmiError(f"--stop-time {args.stop_time:g} s: must be a finite time >= 0 s (0 records the initial "
                         "point only)")
    if args.step is not None and not (math.isfinite(args.step) and args.step > 0):
        raise WcfmiError(f"--step {args.step:g} s: must be a finite step > 0 s (1e-3 for the ergometer)")
    if args.real_time is not None and not (math.isfinite(args.real_time) and args.real_time > 0):
        raise WcfmiError(f"--real-time {args.real_time:g}: the factor must be > 0 and finite (1: real time; "
                         "leave the flag out to run as fast as possible)")
    if args.decimation < 1:
        raise WcfmiError(f"--decimation {args.decimation}: must be an integer >= 1")
    check_view_flags(args)
    if args.output:
        check_writable(Path(args.output), "--output")
        if Path(args.output).suffix.lower() not in (".csv", ".mat"):
            raise WcfmiError(f"--output {args.output}: results are written as .csv or .mat; give one of those")
    if args.plot:
        from matplotlib.backend_bases import FigureCanvasBase

        check_writable(Path(args.plot), "--plot")
        kinds = FigureCanvasBase.get_supported_filetypes()
        if Path(args.plot).suffix.lower().lstrip(".") not in kinds:
            raise WcfmiError(f"--plot {args.plot}: not an image type matplotlib writes; give one of "
                             f"{', '.join('.' + k for k in sorted(kinds))}")


def check_writable(path: Path, flag: str) -> None:
    """Raise unless ``path`` can be written (its folder created where missing), leaving nothing behind.

    Tried, not predicted from permission bits: root passes every ``os.access`` check, and /proc refuses anyway.
    """
    if path.is_dir():
        raise WcfmiError(f"{flag} {path}: is a folder; give a file name in it")
    folder = path.parent
    while not folder.exists():  # the writers create missing folders: the first existing one must take them
        folder = folder.parent
    if not folder.is_dir():
        raise WcfmiError(f"{flag} {path}: {folder} is a file, not a folder; choose another path")
    try:
        if path.exists():
            with path.open("ab"):  # appending nothing leaves the file as it is
                pass
        else:
            with tempfile.TemporaryFile(dir=folder):
                pass
    except OSError as err:
        raise WcfmiError(f"{flag} {path}: cannot write there ({err.strerror}); choose another path") from err


def _run_on_drive(args: argparse.Namespace, path: Path, planned: Plan, twins: Mapping[str, Path],
                  scenario: str | None, plants: list[str], signals: StopSignals) -> int:
    """:func:`run` with the CAN drive (real, or simulated on a virtual bus) in place of the ``plants``."""
    from wcfmi.drive.component import DriveComponent
    from wcfmi.drive.feedback import log_path_for

    system = planned.system
    if len(plants) != 1 or system.component(plants[0]) is None:
        raise WcfmiError(f"{system.variant}: the CAN drive takes the place of one component (the one annotated "
                         f"so, else 'plant'), not {plants}")
    name = plants[0]
    log = None if args.no_can_log else log_path_for(args.output)
    replaces = log is not None and log.exists()
    with ExitStack() as stack:
        client = drive_client(args, plant_params(planned.parameters, name), planned.step, log, stack)
        try:
            return _run(args, path, planned, twins, scenario, signals, {name: DriveComponent(name, client)})
        finally:  # a failed run too: what the drive did, and where its log is
            for line in drive_summary_lines(client):
                print(line)
            if log is not None and log.is_file():
                print(f"CAN log: {log}{' (replaced)' if replaces else ''}")


def drive_client(args: argparse.Namespace, params: MotorParams, step: float, log: Path | None,
                 stack: ExitStack) -> DriveClient:
    """The drive the run steps in the plant's place: its bus from the flags (a simulated rig kept in ``stack``)."""
    from wcfmi.drive.client import BusConfig, DriveClient, SafetyConfig
    from wcfmi.drive.component import simulated_rig

    in_process = args.simulated_drive and not (args.can_interface or args.can_channel)
    if in_process:
        config = stack.enter_context(simulated_rig(params))
    elif args.can_interface and args.can_channel:
        config = BusConfig(args.can_interface, args.can_channel, bitrate=args.bitrate)
        _probe_bus(config)
    else:
        raise WcfmiError("the CAN drive needs --can-interface and --can-channel (or --simulated-drive)")
    # the simulated drive shares this process (and its GIL) with the FMUs: deadlines relaxed as in
    # tests/test_drive_swap.py; a real drive keeps the defaults
    safety = (SafetyConfig(feedback_timeout=0.05, drive_heartbeat_timeout=0.3, master_heartbeat_timeout=0.3)
              if in_process else SafetyConfig())
    return DriveClient(config, params=params, step=step, safety=safety, physics_input=args.simulated_drive,
                       log_path=log)


def _probe_bus(config: BusConfig) -> None:
    """Open and close the bus once before the FMUs load: a missing driver is one line, and nothing is written.

    python-can's own warnings while opening (e.g. pcan's optional ``uptime``) are left out of that line.
    """
    can_logger = logging.getLogger("can")
    level = can_logger.level
    can_logger.setLevel(logging.ERROR)
    try:
        config.open().shutdown()
    finally:
        can_logger.setLevel(level)


def _run(args: argparse.Namespace, path: Path, planned: Plan, twins: Mapping[str, Path], scenario: str | None,
         signals: StopSignals, substitutes: dict[str, Any] | None = None) -> int:
    """Open the run (``substitutes`` in place of FMUs), say what runs, run it, print the summary; the exit code."""
    system = planned.system
    with open_simulation(planned, scenario=scenario, output=args.output, decimation=args.decimation,
                         record=bool(args.plot),  # only the plot needs the points in memory
                         substitutes=substitutes, in_process=args.in_process, twins=twins,
                         model_exchange=args.model_exchange,
                         integration=integrations(system, solver=dict(args.solver), relative_tolerance=dict(args.rtol),
                                                  max_step=dict(args.max_step))) as simulation:
        for warning in planned.warnings():
            print(f"wcfmi: warning: {warning}", file=sys.stderr)
        pacer = make_pacer(args)
        observers: list[Any] = []
        view = None
        if args.view:  # wcfmi.cli.view: a stream observer, and the page's server that stops with the run
            execution = simulation.execution
            stream, view = open_run_view(args, execution.names, execution.units, title=system.variant_name,
                                         parameters=planned.parameters, pacer=pacer,
                                         components=(substitutes or {}).values())
            observers.append(stream)
        print(f"{system.variant_name}: {', '.join(simulation.order)} ({planned.algorithm}, h = {planned.step:g} s, "
              f"{planned.stop_time:g} s)", flush=True)
        for line in integration_lines(simulation.execution.components.values()):
            print(line, flush=True)
        if simulation.scenario_note:  # `wcfmi run` and `wcfmi run ssp` differed silently here (issue 11)
            print(simulation.scenario_note, flush=True)
        try:
            outcome = simulation.run(observers=observers, pacer=pacer,
                                     progress=_progress_bar if args.progress else None, stop=signals.event)
        except BaseException:
            if simulation.execution.k > 0 and args.output:
                print(f"results up to the failure: {args.output}", file=sys.stderr)
            for line in report_lines(pacer, args.output) if pacer is not None and simulation.execution.k else ():
                print(line, file=sys.stderr)  # a failed paced run too: a stall may be why it failed
            raise
        finally:
            if pacer is not None:
                pacer.finish()
            if args.progress:
                print(file=sys.stderr)
            if view is not None:
                view.close()
    if args.output:
        print(f"results: {args.output}")
    info = outcome.info
    stopped = signals.signum is not None and info.steps < planned.steps
    if stopped:
        where = f"; results in {args.output}" if args.output else ""
        print(f"stopped by {signals.name} at t = {info.end_time:.10g} s ({info.steps} steps){where}", file=sys.stderr)
    if info.ended_by is not None:
        print(f"{info.ended_by} ended the run at t = {info.end_time:.9g} s ({info.end_flag})")
    for line in demo.summary_lines(outcome.summary, info.wall_time):
        print(line)
    for line in report_lines(pacer, args.output) if pacer is not None else ():
        print(line)
    if stopped:  # the user asked to stop: no plot of a run cut short
        return signals.exit_code
    if args.plot and outcome.result is not None:  # recorded for the plot (record=True)
        from wcfmi.plot import RunMetadata, plot_run

        metadata = RunMetadata.of(system, path, algorithm=planned.algorithm, step=planned.step,
                                  stop_time=planned.stop_time, extra_sets=args.parameter_set, values=args.param)
        print(f"plot: {plot_run(outcome.result, args.plot, metadata)}")
    return signals.exit_code if signals.signum is not None else 0


def _progress_bar(k: int, steps: int) -> None:
    steps = max(steps, 1)  # --stop-time 0: the bar is drawn once, at 0 %
    filled = 40 * k // steps
    print(f"\r[{'#' * filled}{'.' * (40 - filled)}] {100 * k // steps:3d} %", end="", file=sys.stderr, flush=True)


def drive_summary_lines(client: DriveClient) -> Iterator[str]:
    """The drive's part of the run summary: cycles, feedback-deadline misses, waits and round trips."""
    samples = client.samples()
    trip = samples["round_trip"][samples["missed"] == 0] * 1e3
    yield (f"drive: {len(samples)} CAN cycles, {client.misses} feedback deadline miss(es) ({client.run_misses} in "
           f"the run at {client.safety.feedback_timeout * 1e3:g} ms, the rest in the stop sequence), {client.waits} "
           f"step(s) waited for their feedback, {client.stale} late TPDO(s) of earlier SYNCs set aside, "
           f"{client.clamped} command(s) clamped")
    if trip.size:
        yield (f"drive round trip: median {np.median(trip):.3f} ms, p99 {np.percentile(trip, 99):.3f} ms, "
               f"max {trip.max():.3f} ms")


def plant_params(parameters: Mapping[str, Mapping[str, Any]], name: str) -> MotorParams:
    """The :class:`~wcfmi.models.motor.MotorParams` of component ``name`` from the run's parameter values."""
    defaults = MotorParams()
    values = parameters[name]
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
