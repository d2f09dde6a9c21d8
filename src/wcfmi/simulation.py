"""A run as one library call: :func:`simulate` does what ``wcfmi run`` does (FMPy's ``simulate_fmu`` as the model).

Load the system once (an SSP archive, folder or ``.ssd`` file, or a bare ``.fmu``), work out the run once
(:func:`plan`: the step, the stop time, the algorithm, every component's parameters, sets and single values on
top of the package's), open it (:class:`Simulation`: its FMUs instantiated, a scenario bound, the results
file opened), run it with the coupling checks of the ergometer (:func:`wcfmi.ergometer.coupling_watch`) and
return an :class:`Outcome`: every recorded point, how the run went, the warnings.

>>> from wcfmi.simulation import simulate
>>> outcome = simulate("ssp", stop_time=2.0, output="out/run.csv")  # doctest: +SKIP
>>> outcome.result["chair.x"][-1]  # doctest: +SKIP

``wcfmi run`` is this call and its printing: it opens a :class:`Simulation` (:func:`open_simulation`), says what
runs, then calls :meth:`Simulation.run`. Building a checkout's FMUs (and their native twins) is not part of a run:
:func:`wcfmi.checkout.prepare` does it first, and gives the twins to run with ``twins=``.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

from wcfmi import ergometer
from wcfmi.demo import RunSummary, Summary
from wcfmi.errors import MasterError
from wcfmi.master.component import Component, Described, Value
from wcfmi.master.exchange import Integration
from wcfmi.master.execution import Execution, RunInfo
from wcfmi.master.manipulators import Manipulator, Table
from wcfmi.master.observers import FileRecorder, Observer, Recorder
from wcfmi.master.parameters import Overrides, parameter_values, read_parameter_set, resolve_overrides
from wcfmi.master.system import experiment_step, fmu_system, open_execution
from wcfmi.pacing import Pacer, PacingStats, RealTime
from wcfmi.results import Result, written_files
from wcfmi.ssp import ParameterSet, System
from wcfmi.ssp import load as load_ssp

logger = logging.getLogger(__name__)

STOP_TIME = 20.0
"""Simulated time [s] of a system whose DefaultExperiment gives no stop time."""

RECORDER_MEMORY = 0.5
"""Share of the machine's available memory the in-memory recording of a run may take."""

ParameterSets = Sequence[str | Path | ParameterSet | tuple[str | None, str | Path | ParameterSet]]
"""Parameter sets given on top of the package's: a file or a set (its component found by its parameter names),
or ``(component, file or set)``; later ones win."""


@dataclass(frozen=True)
class Plan:
    """A run worked out once: the system, its experiment as it will run, and every component's parameters."""

    system: System
    start_time: float
    stop_time: float
    step: float
    algorithm: str
    overrides: Overrides
    """The parameters given on top of the package's, each set's component resolved."""
    parameters: dict[str, dict[str, Value | str]]
    """Every component's parameter values by component and variable (package's, then the overrides)."""

    @property
    def steps(self) -> int:
        """Communication steps from the start to the stop time."""
        return round((self.stop_time - self.start_time) / self.step)

    def warnings(self) -> list[str]:
        """What the system's own checks find before the run starts (the ergometer: a step past its stable one)."""
        return ergometer.step_warnings(self.step, self.parameters)


def load(path: str | Path, variant: str | None = None, *, workdir: str | Path | None = None) -> System:
    """The system at ``path``: one variant of an SSP package (:func:`wcfmi.ssp.load`), or a bare FMU as a system.

    An archive is unpacked into ``workdir`` (a new temporary folder, which the caller then owns, if ``None``).
    """
    if Path(path).suffix.lower() == ".fmu":
        return fmu_system(path)
    return load_ssp(path, variant, workdir=workdir)


def plan(system: System, *, stop_time: float | None = None, step: float | None = None, algorithm: str | None = None,
         parameters: Mapping[str, Value | str] | None = None, parameter_sets: ParameterSets = ()) -> Plan:
    """Work out a run of ``system``: the DefaultExperiment's values where none is given, the parameters resolved.

    Raises
    ------
    MasterError
        No step in the DefaultExperiment and none given, a stop time before the start, a parameter that does not
        resolve.
    """
    experiment = system.default_experiment
    h = experiment_step(system, step)
    start = experiment.start_time if experiment else 0.0
    stop = stop_time if stop_time is not None else (
        experiment.stop_time if experiment and experiment.stop_time else STOP_TIME)
    if stop < start:
        raise MasterError(f"{system.variant}: stop time {stop:g} s is before the start time {start:g} s")
    sets = [item if isinstance(item, tuple) else (None, item) for item in parameter_sets]
    overrides = resolve_overrides(system, Overrides(
        [(comp, s if isinstance(s, ParameterSet) else read_parameter_set(s)) for comp, s in sets],
        dict(parameters or {})))
    return Plan(system, start, stop, h, algorithm or (experiment.algorithm if experiment else "gauss-seidel"),
                overrides, parameter_values(system, overrides))


@dataclass(frozen=True)
class Outcome:
    """A finished run: its recorded points and how it went."""

    result: Result | None
    """Every ``decimation``-th point, as ``wcfmi run --output`` writes it (None if the run was not recorded in
    memory: ``record=False``)."""
    summary: RunSummary
    """What ``wcfmi run`` prints of it, summed up as it went (:func:`wcfmi.demo.summary_lines` prints it)."""
    info: RunInfo
    plan: Plan
    order: tuple[str, ...]
    """The components in the order they were stepped."""
    scenario: str | None = None
    """What the scenario applied was (:attr:`Simulation.scenario_note`), if one was."""
    warnings: tuple[str, ...] = ()
    """The checks' warnings: before the run (:meth:`Plan.warnings`), then the coupling's."""
    output: Path | None = None
    pacing: PacingStats | None = None
    """How the pacer kept the wall clock (:class:`~wcfmi.pacing.RealTime`: overruns, lateness), if it paced."""

    @property
    def complete(self) -> bool:
        """Whether the run reached its stop time (or a component ended it): not stopped from outside."""
        return self.info.ended_by is not None or self.info.steps >= self.plan.steps


class Simulation:
    """An open run: the system's components instantiated with their parameters, ready for :meth:`run`.

    Parameters
    ----------
    plan
        The run (:func:`plan`).
    scenario
        Inputs over time: a :class:`~wcfmi.master.manipulators.Manipulator`, or a ``.csv``/``.json`` file of them
        (:meth:`Table.read <wcfmi.master.manipulators.Table.read>`).
    output
        Stream the results to this ``.csv`` or ``.mat`` file as the run goes.
    decimation
        Record (and write) every N-th point.
    record
        Keep the points in memory (:attr:`Outcome.result`); without, the memory does not grow with the run (the
        summary is summed up as it goes, the points go to ``output``).
    substitutes
        Components in place of the FMUs of those instance names (the CAN drive for ``plant``); they come
        configured, the package's parameters for them are not applied; the simulation closes them.
    in_process, twins
        Run pythonfmu FMUs' slaves in-process; run these FMUs (native twins, by component) in the package's
        place (:func:`wcfmi.checkout.prepare` builds them). Same numbers either way.
    checks
        Watch the coupling (:func:`wcfmi.ergometer.coupling_watch`; variables a system lacks are left out).
    workdir
        The run's folder (FMUs extracted there); a temporary one, removed on close, if None, and then the FMUs
        come from the extraction cache (:func:`wcfmi.master.cache.extracted`).
    model_exchange, integration
        Run FMUs that have Model Exchange as such even where they have co-simulation too; the solver settings
        of Model Exchange components by name (:func:`wcfmi.master.open_system`).
    """

    def __init__(self, plan: Plan, *, scenario: Manipulator | str | Path | None = None,
                 output: str | Path | None = None, decimation: int = 1, record: bool = True,
                 substitutes: Mapping[str, Component] | None = None, in_process: bool = False,
                 twins: Mapping[str, Path] | None = None, checks: bool = True, workdir: str | Path | None = None,
                 logging_on: bool = True, model_exchange: bool = False,
                 integration: Mapping[str, Integration] | None = None) -> None:
        if decimation < 1:
            raise MasterError(f"decimation {decimation}: must be an integer >= 1")
        self.plan = plan
        self.output = Path(output) if output is not None else None
        self.decimation = decimation
        self.record = record
        self.checks = checks
        self._cleanup: list[Callable[[], None]] = []
        self.execution: Execution = open_execution(
            plan.system, step=plan.step, algorithm=plan.algorithm, parameters=plan.parameters, workdir=workdir,
            in_process=in_process, twins=twins, substitutes=substitutes, logging_on=logging_on,
            model_exchange=model_exchange, integration=integration)
        try:
            table = Table.read(scenario, input_types(self.execution), enumeration_items(self.execution)) if (
                isinstance(scenario, (str, Path))) else None
            self.scenario: Manipulator | None = None
            """The scenario bound to the run, if any."""
            notes = [own_turns(plan.parameters)]
            if table is not None:
                self.scenario = table
                notes.insert(0, f"{scenario} ({', '.join(table.names())})")
            elif scenario is not None and not isinstance(scenario, (str, Path)):
                self.scenario = scenario
                notes.insert(0, ', '.join(scenario.names()))
            self.scenario_note: str | None = "scenario: " + "; ".join(n for n in notes if n) if any(notes) else None
            """What the scenario is, in one line (``scenario: FILE (names)``, the system's own turn)."""
            if record:
                self._check_memory()
        except BaseException:
            self.close()
            raise

    @property
    def order(self) -> tuple[str, ...]:
        """The components in the order they are stepped."""
        return self.execution.order

    def add_cleanup(self, function: Callable[[], None]) -> None:
        """Call ``function`` when the simulation closes (after its components): an unpacked archive's folder."""
        self._cleanup.append(function)

    def run(self, *, observers: Sequence[Observer] = (), pacer: Pacer | None = None,
            progress: Callable[[int, int], None] | None = None, stop: threading.Event | None = None) -> Outcome:
        """Run to the plan's stop time, recording every point (and writing them to :attr:`output`).

        ``observers`` see the run too (a live view); ``stop``, once set, ends the run between two steps with the
        points reached recorded. A run that cannot start leaves no output file behind; one that fails later keeps
        every point up to the failed step.
        """
        recorder = Recorder(self.decimation) if self.record else None
        summary = Summary(self.decimation)
        watch = ergometer.coupling_watch() if self.checks else None
        everyone: list[Observer] = [summary, *([recorder] if recorder is not None else []),
                                    *([watch] if watch is not None else [])]
        if self.output is not None:
            everyone.append(FileRecorder(self.output, decimation=self.decimation))
        written = [p for p in (written_files(self.output) if self.output else []) if not p.exists()]
        manipulators = [self.scenario] if self.scenario is not None else []
        try:
            info = self.execution.run(self.plan.stop_time, observers=[*everyone, *observers],
                                      manipulators=manipulators, pacer=pacer, progress=progress, stop=stop)
        except BaseException:
            if self.execution.k == 0:  # the run could not start: leave no empty output behind
                _remove(written)
            raise
        warnings = tuple(self.plan.warnings()) + tuple(watch.warnings if watch is not None else ())
        pacing = pacer.stats() if isinstance(pacer, RealTime) else None
        return Outcome(recorder.result() if recorder is not None else None, summary.result(), info, self.plan,
                       self.execution.order, self.scenario_note, warnings, self.output, pacing)

    def _check_memory(self) -> None:
        """Refuse a run whose in-memory recording would not fit (a stop time of 1e12 s)."""
        steps = self.plan.steps
        need = (steps // self.decimation + 1) * (len(self.execution.names) + 1) * 8
        try:
            free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):  # no sysconf (Windows): assume 8 GB
            free = 8 << 30
        if need > RECORDER_MEMORY * free:
            raise MasterError(f"stop time {self.plan.stop_time:g} s: {steps:.3g} steps of {self.plan.step:g} s, "
                              f"whose recording would take {need / 2**30:.3g} GB of the {free / 2**30:.3g} GB free; "
                              "shorten the run or record every N-th step (decimation N)")

    def close(self) -> None:
        """Close every component, then remove what the run unpacked (idempotent)."""
        self.execution.close()
        while self._cleanup:
            self._cleanup.pop()()

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def open_simulation(system: System | Plan | str | Path, variant: str | None = None, *,
                    stop_time: float | None = None, step: float | None = None, algorithm: str | None = None,
                    parameters: Mapping[str, Value | str] | None = None, parameter_sets: ParameterSets = (),
                    **options: Any) -> Simulation:
    """Load (a path; once), plan (unless given a :class:`Plan`) and open a run: :class:`Simulation`'s ``options``."""
    if isinstance(system, Plan):
        return Simulation(system, **options)
    unpacked = None
    if not isinstance(system, System):
        if Path(system).suffix.lower() == ".ssp":  # the archive's folder lives as long as the run
            unpacked = Path(tempfile.mkdtemp(prefix="wcfmi-run-"))
        try:
            system = load(system, variant, workdir=unpacked / "package" if unpacked else None)
        except BaseException:
            _remove([unpacked] if unpacked else [])
            raise
    try:
        simulation = Simulation(plan(system, stop_time=stop_time, step=step, algorithm=algorithm,
                                     parameters=parameters, parameter_sets=parameter_sets), **options)
    except BaseException:
        _remove([unpacked] if unpacked else [])
        raise
    if unpacked is not None:
        simulation.add_cleanup(lambda: _remove([unpacked]))
    return simulation


def simulate(system: System | Plan | str | Path, variant: str | None = None, *, stop_time: float | None = None,
             step: float | None = None, algorithm: str | None = None,
             parameters: Mapping[str, Value | str] | None = None, parameter_sets: ParameterSets = (),
             observers: Sequence[Observer] = (), pacer: Pacer | None = None,
             progress: Callable[[int, int], None] | None = None, stop: threading.Event | None = None,
             **options: Any) -> Outcome:
    """Run a system and return its :class:`Outcome`: ``wcfmi run`` as a call.

    ``system`` is a path (``.ssp``, SSP folder, ``.ssd``, ``.fmu``), a loaded :class:`~wcfmi.ssp.System` or a
    :class:`Plan`; the experiment's values are the DefaultExperiment's where not given; ``options`` are
    :class:`Simulation`'s (``scenario``, ``output``, ``decimation``, ``substitutes``, ``in_process``,
    ``twins``, ``checks``, ``workdir``). ``observers``, ``pacer``, ``progress`` and ``stop`` as
    :meth:`Simulation.run`.

    Examples
    --------
    >>> outcome = simulate("ssp", stop_time=4.0, parameters={"chair.m_u": 90})  # doctest: +SKIP
    >>> outcome.result["plant.omega_L"].max()  # doctest: +SKIP
    """
    with open_simulation(system, variant, stop_time=stop_time, step=step, algorithm=algorithm,
                         parameters=parameters, parameter_sets=parameter_sets, **options) as simulation:
        return simulation.run(observers=observers, pacer=pacer, progress=progress, stop=stop)


def own_turns(parameters: Mapping[str, Mapping[str, object]]) -> str | None:
    """What the system's users steer by their own ``turn_*`` parameters, in one line (None if none turns).

    ``parameters``: every component's parameter values (:attr:`Plan.parameters`); the ergometer demo's turn is
    its ``adult_user.ssv``'s (:func:`wcfmi.ergometer.demo_turn`), added to any scenario's ``steer``.
    """
    turns = []
    for name, values in parameters.items():
        steer, start, stop = (_number(values.get(k)) for k in ("turn_steer", "turn_start", "turn_stop"))
        if steer is not None and start is not None and stop is not None and steer != 0.0 and stop > start:
            turns.append(f"{name}.turn_steer {steer:g} from {start:.4g} to {stop:.4g} s")
    return f"the system's own turn ({', '.join(turns)})" if turns else None


def _number(value: object) -> float | None:
    """``value`` as a float (a ``--param`` gives text), None if it is none."""
    try:
        return float(value) if isinstance(value, (int, float, str)) and not isinstance(value, bool) else None
    except ValueError:
        return None


def input_types(execution: Execution) -> dict[str, str]:
    """The FMI type of every input of the system by ``component.input``."""
    return {f"{c.name}.{name}": kind for c in execution.components.values()
            for name, kind in zip(c.input_names, c.input_types, strict=True)}


def enumeration_items(execution: Execution) -> dict[str, dict[str, int]]:
    """The items (name -> value) of every Enumeration input of the FMUs by ``component.input``."""
    return {f"{c.name}.{v.name}": {i.name: int(i.value) for i in v.declaredType.items}
            for c in execution.components.values() if isinstance(c, Described) for v in c.input_variables
            if v.type == "Enumeration" and v.declaredType is not None}


# --- output files --------------------------------------------------------------------------------------------------


def _remove(paths: Sequence[Path]) -> None:
    for path in paths:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


