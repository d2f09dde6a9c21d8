"""An execution from an SSP system: its FMUs loaded with fmpy, their parameters bound, its step and algorithm.

:func:`open_system` loads a package and opens it; :func:`open_execution` opens a system already loaded. The
parameters are :mod:`wcfmi.master.parameters`'; FMUs come extracted from :mod:`wcfmi.master.cache`. Nothing here
builds an FMU (:mod:`wcfmi.checkout` does, before a run).

A bare FMU (``X.fmu``) is run as a system of one component named after the file (:func:`fmu_system`), its
experiment as ``fmpy.simulate_fmu`` takes it from the FMU.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from wcfmi.errors import MasterError
from wcfmi.master.cache import extracted
from wcfmi.master.component import Component, FmuComponent, Value
from wcfmi.master.execution import Execution, Link
from wcfmi.master.fmi3 import Fmi3Component, fmi_version, unsupported
from wcfmi.master.parameters import Overrides, parameter_values, typed_parameters
from wcfmi.master.pyslave import PythonSlaveComponent, is_python_fmu
from wcfmi.ssp import Component as SspComponent
from wcfmi.ssp import DefaultExperiment, System, load


def fmu_system(path: str | Path) -> System:
    """A bare FMU as a system of one component named after the file (``Types.fmu`` → ``Types``).

    Its default experiment is the one ``fmpy.simulate_fmu`` would run: the FMU's start and stop time (0 and
    1 s where not given) and its step (``fixedInternalStepSize``, else the DefaultExperiment's ``stepSize``,
    doubled while there would be more than 1000 steps; else fmpy's ``auto_interval``).

    Raises
    ------
    MasterError
        No such file, or no FMI 2.0 or 3.0 co-simulation FMU (``wcfmi validate`` says why).
    """
    from fmpy import read_model_description
    from fmpy.util import auto_interval

    fmu = Path(path).resolve()
    if not fmu.is_file():
        raise MasterError(f"{path}: no such FMU")
    try:
        md: Any = read_model_description(str(fmu))
    except Exception as err:  # fmpy raises whatever zipfile or lxml raise
        raise MasterError(f"{path}: not a readable FMU ({err}); see wcfmi validate {path}") from err
    if md.fmiVersion.startswith("3.") and unsupported(md) is not None:
        raise MasterError(f"{path}: {unsupported(md)}")
    if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
        raise MasterError(f"{path}: the master runs FMI 2.0 and 3.0 co-simulation FMUs; this is FMI {md.fmiVersion}"
                          f"{'' if md.coSimulation else ' without co-simulation'}")
    experiment = md.defaultExperiment
    start = float(experiment.startTime) if experiment and experiment.startTime is not None else 0.0
    stop = float(experiment.stopTime) if experiment and experiment.stopTime is not None else start + 1.0
    fixed = md.coSimulation.fixedInternalStepSize
    step = float(fixed) if fixed is not None else (
        float(experiment.stepSize) if experiment and experiment.stepSize is not None else None)
    if step is None:
        step = float(auto_interval(stop - start))
    else:
        while (stop - start) / step > 1000:
            step *= 2
    component = SspComponent(fmu.stem, fmu.name)
    return System(fmu.stem, elements=(component,), default_experiment=DefaultExperiment(start, stop, step),
                  description=md.description, structure_name=fmu.name, root=fmu.parent)


def open_system(path: str | Path, variant: str | None = None, *, overrides: Overrides | None = None,
                step: float | None = None, algorithm: str | None = None, workdir: str | Path | None = None,
                logging_on: bool = True, in_process: bool = False, twins: Mapping[str, Path] | None = None,
                substitutes: Mapping[str, Component] | None = None) -> tuple[Execution, System]:
    """Load and validate an SSP package, instantiate its FMUs with their parameters, return the execution.

    Parameters
    ----------
    path
        An ``.ssp`` archive, an SSP folder or an ``.ssd`` file; or an ``.fmu`` (:func:`fmu_system`).
    variant
        The SSD (default ``SystemStructure.ssd``).
    overrides
        Parameter sets and values given on top of the package's (:mod:`wcfmi.master.parameters`).
    step, algorithm
        Override the DefaultExperiment's step [s] and algorithm.
    workdir
        The run's folder (archive unpacked and FMUs extracted there); a temporary one removed on close if None,
        and then the FMUs are extracted once into :func:`~wcfmi.master.cache.fmu_cache` instead.
    logging_on
        Ask the FMUs for their messages (forwarded to ``logging``; pythonfmu sends none without it).
    in_process
        Run pythonfmu FMUs' slave classes in-process, without their binary
        (:class:`~wcfmi.master.pyslave.PythonSlaveComponent`: same results, faster); other FMUs as usual.
    twins
        FMUs to run in the package's place, by component: the native (C) twins of :mod:`wcfmi.native`, the same
        interface and numbers (:func:`wcfmi.checkout.native_twins` builds them).
    substitutes
        Components to use instead of the FMUs of the same instance names (the real drive over CAN for
        ``plant``, a :class:`~wcfmi.master.component.ModelComponent`); the package's parameters for those
        instances are not applied: the substitute comes configured. The execution closes them.

    The FMUs are not built here: a checkout's are built by :func:`wcfmi.checkout.ensure_fmus` (``wcfmi run`` and
    :func:`wcfmi.checkout.prepare` call it first).

    Raises
    ------
    wcfmi.errors.SspError
        The package is invalid (every problem listed).
    MasterError
        No step size, a parameter that does not resolve, or a connection to the system's own connectors.
    """
    own = workdir is None
    run_dir = Path(tempfile.mkdtemp(prefix="wcfmi-run-")) if workdir is None else Path(workdir)
    try:
        if Path(path).suffix.lower() == ".fmu":
            system = fmu_system(path)
        else:
            system = load(path, variant, workdir=run_dir / "package" if Path(path).suffix == ".ssp" else None)
        execution = open_execution(system, step=experiment_step(system, step), algorithm=algorithm,
                                   parameters=parameter_values(system, overrides), workdir=run_dir,
                                   in_process=in_process, twins=twins, substitutes=substitutes,
                                   logging_on=logging_on, cached=own)
    except BaseException:
        if own:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    if own:
        _remove_on_close(execution, run_dir)
    return execution, system


def experiment_step(system: System, step: float | None = None) -> float:
    """The run's communication step [s]: ``step``, else the DefaultExperiment's (:class:`MasterError` if neither)."""
    experiment = system.default_experiment
    h = step if step is not None else (experiment.step_size if experiment else None)
    if h is None:
        raise MasterError(f"{system.variant}: no step size in the DefaultExperiment; give the run a step")
    return h


def open_execution(system: System, *, step: float, algorithm: str | None = None,
                   parameters: Mapping[str, Mapping[str, Value | str]], workdir: str | Path | None = None,
                   in_process: bool = False, twins: Mapping[str, Path] | None = None,
                   substitutes: Mapping[str, Component] | None = None, logging_on: bool = True,
                   cached: bool | None = None) -> Execution:
    """The execution of a loaded ``system``: its FMUs (``twins`` in their place) instantiated with ``parameters``.

    ``workdir``: where the FMUs are extracted (a temporary folder removed on close if None); ``cached``
    (default: no ``workdir`` given): extracted once into :func:`fmu_cache` instead. The rest as :func:`open_system`.
    """
    experiment = system.default_experiment
    outer = [c for c in system.connections if c.start_element is None or c.end_element is None]
    if outer:
        raise MasterError(f"{system.variant}: connections to the system's own connectors are not run "
                          f"(line {outer[0].line})")
    unknown = sorted(set(substitutes or {}) - {c.name for c in system.elements})
    if unknown:
        raise MasterError(f"substitutes {unknown} name no component of {system.variant}")
    own = workdir is None
    cached = own if cached is None else cached
    run_dir = Path(tempfile.mkdtemp(prefix="wcfmi-run-")) if workdir is None else Path(workdir)
    components: list[Any] = []
    try:
        for c in system.elements:
            if substitutes and c.name in substitutes:
                components.append(substitutes[c.name])
                continue
            fmu = (twins or {}).get(c.name, system.source_path(c))
            typed = typed_parameters(c.name, parameters.get(c.name, {}), fmu)
            source: Path = (extracted(fmu, c.name) if cached and fmu.is_file() else None) or fmu
            if in_process and is_python_fmu(fmu):
                components.append(PythonSlaveComponent(c.name, source, parameters=typed, workdir=run_dir / "fmus"))
            elif fmi_version(source) == "3.0":
                components.append(Fmi3Component(c.name, source, parameters=typed, workdir=run_dir / "fmus",
                                                logging_on=logging_on, origin=fmu))
            else:
                components.append(FmuComponent(c.name, source, parameters=typed, workdir=run_dir / "fmus",
                                               logging_on=logging_on, origin=fmu))
        links: list[Link] = [_link(system, c.start_element, c.start_connector, c.end_element, c.end_connector)
                             for c in system.connections]
        execution = Execution(components, links, step=step, start_time=experiment.start_time if experiment else 0.0,
                              algorithm=algorithm or (experiment.algorithm if experiment else "gauss-seidel"))
    except BaseException:
        for component in components:
            component.close()
        if own:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    if own:
        _remove_on_close(execution, run_dir)
    return execution


def _link(system: System, start: str | None, start_connector: str, end: str | None, end_connector: str) -> Link:
    """(source, output, destination, input) whichever way the connection is written (SSP takes the kinds)."""
    if start is None or end is None:  # SSP: no element means the system's own connector
        raise MasterError(f"connection {start or system.name}.{start_connector} -> {end or system.name}."
                          f"{end_connector}: the master connects components only, not the system's own connectors")
    component = system.component(start)
    connector = component.connector(start_connector) if component else None
    if connector is not None and connector.kind == "input":
        return end, end_connector, start, start_connector
    return start, start_connector, end, end_connector


def _remove_on_close(execution: Execution, folder: Path) -> None:
    close = execution.close

    def close_and_remove() -> None:
        close()
        shutil.rmtree(folder, ignore_errors=True)

    execution.close = close_and_remove  # type: ignore[method-assign]
