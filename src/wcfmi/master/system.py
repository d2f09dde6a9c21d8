"""An execution from an SSP package: FMUs loaded with fmpy, parameters bound, the experiment's step and algorithm.

Parameter values, each level overriding the one before (SSP: the higher level wins):

1. the FMU's start values;
2. the component's own bindings, in the order written;
3. the system's bindings (names ``component.variable``);
4. extra parameter sets (``--parameter-set``) and then single values (``--param``), in the order given.

A String parameter whose value is a relative path to a file of the package (``resources/...``) is given to
the FMU as that file's absolute path, so that recordings travel with the package.

A bare FMU (``X.fmu``) is run as a system of one component named after the file (:func:`fmu_system`), its
experiment as ``fmpy.simulate_fmu`` takes it from the FMU.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wcfmi.errors import MasterError
from wcfmi.master.component import Component, FmuComponent, Value
from wcfmi.master.execution import Execution, Link
from wcfmi.ssp import Component as SspComponent
from wcfmi.ssp import DefaultExperiment, ParameterSet, System
from wcfmi.ssp.package import member_name

if TYPE_CHECKING:
    from wcfmi.fmi.builder import BuildProgress

logger = logging.getLogger(__name__)

REPO_SSP = Path(__file__).resolve().parents[3] / "ssp"
"""The systems of this repository (``ssp/``), whose FMUs are built into ``ssp/resources`` when missing."""

CACHE_ENTRIES = 64
"""Extracted FMUs kept in :func:`fmu_cache` (the least recently used beyond that are removed)."""


@dataclass
class Overrides:
    """Parameters given on top of the package's: sets for one component (or ``component.variable`` names), values."""

    sets: list[tuple[str | None, ParameterSet]] = field(default_factory=list)
    values: dict[str, Value | str] = field(default_factory=dict)


def ensure_fmus(path: str | Path, variant: str | None = None, *, progress: BuildProgress | None = None) -> list[Path]:
    """Build the FMUs that an SSP *folder*'s variant references but lacks, or holds built from other sources.

    An FMU counts as out of date when it was built by :mod:`wcfmi.fmi.builder` from a script of ``fmus/``
    and its embedded script or wcfmi package differs from this checkout's (the builder names the package by
    a hash of its sources); FMUs of other origins are left alone. Returns the FMUs built (none if all are
    there and current, or if ``path`` is an archive). ``progress`` sees each FMU built
    (:func:`wcfmi.fmi.builder.build_all`).
    """
    folder = Path(path)
    if folder.suffix == ".ssd":
        variant, folder = variant or folder.name, folder.parent
    if not folder.is_dir():
        return []
    stamp = fmu_cache().parent / "checked" / hashlib.sha256(f"{folder.resolve()}\0{variant}".encode()).hexdigest()
    if stamp.is_file() and stamp.read_text(encoding="utf-8") == _fingerprint(folder):
        return []  # nothing changed since the last check, which found every FMU there and current
    built = _build_missing(folder, variant, progress)
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(_fingerprint(folder), encoding="utf-8")
    except OSError as err:  # no cache: the next run checks again
        logger.info("cannot remember the FMU check in %s: %s", stamp, err)
    return built


def _fingerprint(folder: Path) -> str:
    """A digest of the sizes and modification times of what :func:`ensure_fmus` reads.

    The package's files, wcfmi's sources and the FMU scripts: a stat of each, where checking the FMUs
    themselves takes most of a second.
    """
    import wcfmi

    roots = [folder, Path(wcfmi.__file__).parent, REPO_SSP.parent / "fmus"]
    lines = [f"{p}\0{p.stat().st_size}\0{p.stat().st_mtime_ns}" for root in roots if root.is_dir()
             for p in sorted(root.rglob("*")) if p.is_file() and "__pycache__" not in p.parts]
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def _build_missing(folder: Path, variant: str | None, progress: BuildProgress | None) -> list[Path]:
    """:func:`ensure_fmus` on a folder, without the shortcut."""
    from wcfmi.ssp.package import open_package
    from wcfmi.ssp.read import read_system

    with open_package(folder) as package:
        names = [variant if (variant or "").endswith(".ssd") else f"{variant}.ssd"] if variant else package.variants()
        missing = set()
        for name in names:
            if not package.exists(name):
                continue
            system, _ = read_system(package, name)
            for c in system.elements if system else ():
                member = member_name(c.source)
                if member and member.endswith(".fmu") and (not (folder / member).is_file()
                                                           or out_of_date(folder / member)):
                    missing.add(folder / member)
    if not missing:
        return []
    from wcfmi.fmi.builder import build_all

    built = []
    for out in sorted({p.parent for p in missing}):
        logger.info("building the FMUs into %s", out)
        built += build_all(out, progress=progress)
    return [p for p in built if p in missing]


def _built_from(fmu: Path) -> tuple[Path, str, str] | None:
    """(script, slave module name, embedded script text) of an FMU that :mod:`wcfmi.fmi.builder` built.

    None for an FMU of another origin.
    """
    import zipfile

    from wcfmi.fmi.builder import fmu_scripts

    try:
        with zipfile.ZipFile(fmu) as archive:
            module = archive.read("resources/slavemodule.txt").decode("utf-8").strip()
            if not module.startswith("wcfmi_fmu_"):
                return None
            embedded = archive.read(f"resources/{module}.py").decode("utf-8")
    except (KeyError, OSError, zipfile.BadZipFile, UnicodeDecodeError):
        return None
    for script in fmu_scripts():
        name = _module_prefix(script)
        if module.startswith(name) and module[len(name):].count("_") == _current_vendored(script).count("_"):
            return script, module, embedded
    return None


def _module_prefix(script: Path) -> str:
    """How the builder's module names of the FMU of ``script`` start (then the embedded package's suffix)."""
    import re

    return f"wcfmi_fmu_{re.sub(r'[^0-9A-Za-z_]', '_', script.stem)}_"


def out_of_date(fmu: Path) -> bool:
    """Whether ``fmu`` was built from a script of ``fmus/`` whose current build would differ (see ensure_fmus)."""
    from wcfmi.fmi.builder import script_text

    origin = _built_from(fmu)
    if origin is None:
        return False
    script, module, embedded = origin
    vendored = _current_vendored(script)
    current = _module_prefix(script) + vendored
    stale = module != current or embedded != script_text(script, f"wcfmi_{vendored}")
    if stale:
        logger.info("%s is out of date (built as %s, the checkout gives %s)", fmu, module, current)
    return stale


def native_folder(system: System) -> Path | None:
    """Where the native twins of a folder package's FMUs are kept: ``native/`` beside them.

    None if the FMUs are in several folders.
    """
    sources = {system.source_path(c).parent for c in system.elements}
    return sources.pop() / "native" if len(sources) == 1 else None


def native_twins(system: System, out_dir: Path, progress: BuildProgress | None = None) -> dict[str, Path]:
    """The native FMU to run in place of each component's wcfmi Python FMU whose model has a kernel.

    Built into ``out_dir`` where missing or out of date (:func:`wcfmi.native.build.ensure_native`); by component
    name. Components whose FMU has no native twin keep their FMU.
    """
    from wcfmi.native.build import ensure_native, has_kernel

    scripts = {}
    for c in system.elements:
        origin = _built_from(system.source_path(c))
        if origin is not None and has_kernel(origin[0]):
            scripts[c.name] = origin[0]
    built = ensure_native(sorted(set(scripts.values())), out_dir, progress)
    return {name: built[script.stem] for name, script in scripts.items()}


_VENDORED: dict[Path, str] = {}


def _current_vendored(script: Path) -> str:
    """The version-and-hash suffix of the package the builder would embed now in the FMU of ``script``.

    Computed once per script and process (FMUs that embed the same files share it).
    """
    if script not in _VENDORED:
        from wcfmi.fmi.builder import vendored_for

        _VENDORED[script] = vendored_for(script).name[len("wcfmi_"):]
    return _VENDORED[script]


def fmu_cache() -> Path:
    """Where :func:`open_system` keeps extracted FMUs (:func:`extracted`).

    ``$WCFMI_CACHE``, else ``$XDG_CACHE_HOME/wcfmi``, else ``~/.cache/wcfmi``; then ``fmus/``.
    """
    base = os.environ.get("WCFMI_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "wcfmi"
    return Path(base) / "fmus"


def extracted(fmu: Path, name: str) -> Path | None:
    """``fmu`` extracted once into :func:`fmu_cache`, keyed by its contents and the instance name.

    A run then starts on a folder that is already there, with the ``__pycache__`` of a Python FMU's sources
    (extracting and compiling them anew took most of a second). One folder per instance name, so two
    instances of one FMU still load two copies of its binary, as from a run folder. ``None`` if the cache
    cannot be written (the caller extracts into the run's folder).
    """
    from fmpy import extract

    digest = hashlib.sha256(fmu.read_bytes()).hexdigest()[:16]
    folder = fmu_cache() / f"{fmu.stem}-{digest}-{name}"
    if folder.is_dir():
        os.utime(folder)  # recently used: kept by the pruning
        return folder
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        partial = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=folder.parent))
    except OSError as err:
        logger.info("no FMU cache (%s): extracting %s into the run's folder", err, fmu.name)
        return None
    try:
        extract(str(fmu), unzipdir=str(partial))
        partial.rename(folder)  # atomic: a run started at the same time sees all of it or nothing
    except OSError:
        if not folder.is_dir():  # else the other run renamed first: use its folder
            raise
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    entries = sorted((p for p in folder.parent.iterdir() if not p.name.startswith(".")), key=os.path.getmtime)
    for old in entries[:-CACHE_ENTRIES]:
        shutil.rmtree(old, ignore_errors=True)
    return folder


def component_parameters(system: System, overrides: Overrides | None = None) -> dict[str, dict[str, Value]]:
    """The parameter values to set, by component and variable (module docstring for the precedence)."""
    values: dict[str, dict[str, Value]] = {c.name: {} for c in system.elements}
    for c in system.elements:
        for binding in c.parameter_bindings:
            for p in binding.parameter_set.parameters:
                values[c.name][binding.prefix + p.name] = p.value
    dotted: list[tuple[str, Value]] = [(b.prefix + p.name, p.value) for b in system.parameter_bindings
                                       for p in b.parameter_set.parameters]
    overrides = overrides or Overrides()
    for comp, set_ in overrides.sets:
        dotted += [(p.name if comp is None else f"{comp}.{p.name}", p.value) for p in set_.parameters]
    dotted += list(overrides.values.items())
    for name, value in dotted:
        comp, _, var = name.partition(".")
        if comp not in values or not var:
            raise MasterError(f"parameter {name!r}: expected component.variable with a component of "
                              f"{sorted(values)}")
        values[comp][var] = value
    if system.root is not None:
        for params in values.values():
            for key, value in params.items():
                member = member_name(value) if isinstance(value, str) and value else None
                if member and (system.root / member).is_file():
                    params[key] = str((system.root / member).resolve())
    return values


def fmu_system(path: str | Path) -> System:
    """A bare FMU as a system of one component named after the file (``Types.fmu`` → ``Types``).

    Its default experiment is the one ``fmpy.simulate_fmu`` would run: the FMU's start and stop time (0 and
    1 s where not given) and its step (``fixedInternalStepSize``, else the DefaultExperiment's ``stepSize``,
    doubled while there would be more than 1000 steps; else fmpy's ``auto_interval``).

    Raises
    ------
    MasterError
        No such file, or no FMI 2.0 co-simulation FMU (``wcfmi validate`` says why).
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
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise MasterError(f"{path}: the master runs FMI 2.0 co-simulation FMUs; this is FMI {md.fmiVersion}"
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
                build_missing: bool = True, logging_on: bool = True, in_process: bool = False,
                native: bool = False, substitutes: Mapping[str, Component] | None = None,
                ) -> tuple[Execution, System]:
    """Load and validate an SSP package, instantiate its FMUs with their parameters, return the execution.

    Parameters
    ----------
    path
        An ``.ssp`` archive, an SSP folder or an ``.ssd`` file; or an ``.fmu`` (:func:`fmu_system`).
    variant
        The SSD (default ``SystemStructure.ssd``).
    overrides
        Parameter sets and values given on top of the package's.
    step, algorithm
        Override the DefaultExperiment's step [s] and algorithm.
    workdir
        The run's folder (archive unpacked and FMUs extracted there); a temporary one removed on close if None,
        and then the FMUs are extracted once into :func:`fmu_cache` instead (:func:`extracted`).
    build_missing
        Build missing FMUs into a folder package first (:func:`ensure_fmus`).
    logging_on
        Ask the FMUs for their messages (forwarded to ``logging``; pythonfmu sends none without it).
    in_process
        Run pythonfmu FMUs' slave classes in-process, without their binary
        (:class:`~wcfmi.master.pyslave.PythonSlaveComponent`: same results, faster); other FMUs as usual.
    native
        Run the native twin (C, :mod:`wcfmi.native`) of every wcfmi FMU whose model has one, in its place: the
        same interface, the same numbers. They are built into ``native/`` beside the FMUs (a cache) or, for an
        archive, into the run's folder.
    substitutes
        Components to use instead of the FMUs of the same instance names (the real drive over CAN for
        ``plant``, a :class:`~wcfmi.master.component.ModelComponent`); the package's parameters for those
        instances are not applied: the substitute comes configured. The execution closes them.

    Raises
    ------
    wcfmi.errors.SspError
        The package is invalid (every problem listed).
    MasterError
        No step size, a parameter that does not resolve, or a connection to the system's own connectors.
    """
    from wcfmi.ssp import load

    if build_missing:
        ensure_fmus(path, variant)
    own = workdir is None
    run_dir = Path(tempfile.mkdtemp(prefix="wcfmi-run-")) if workdir is None else Path(workdir)
    components: list[Any] = []
    try:
        if Path(path).suffix.lower() == ".fmu":
            system = fmu_system(path)
        else:
            system = load(path, variant, workdir=run_dir / "package" if Path(path).suffix == ".ssp" else None)
        experiment = system.default_experiment
        h = step if step is not None else (experiment.step_size if experiment else None)
        if h is None:
            raise MasterError(f"{system.variant}: no step size in the DefaultExperiment; give one (--step)")
        outer = [c for c in system.connections if c.start_element is None or c.end_element is None]
        if outer:
            raise MasterError(f"{system.variant}: connections to the system's own connectors are not run "
                              f"(line {outer[0].line})")
        if overrides is not None and overrides.sets:
            names = {c.name: _parameter_names(system.source_path(c)) for c in system.elements}
            overrides = Overrides([(resolve_set_component(system, s, comp, names), s) for comp, s in overrides.sets],
                                  overrides.values)
        values = component_parameters(system, overrides)
        from wcfmi.master.pyslave import PythonSlaveComponent, is_python_fmu

        unknown = sorted(set(substitutes or {}) - {c.name for c in system.elements})
        if unknown:
            raise MasterError(f"substitutes {unknown} name no component of {system.variant}")
        twins: dict[str, Path] = {}
        if native:  # an archive is unpacked into the run's folder: its twins are built there too
            kept = None if Path(path).suffix == ".ssp" else native_folder(system)
            twins = native_twins(system, kept or run_dir / "native")
        for c in system.elements:
            if substitutes and c.name in substitutes:
                components.append(substitutes[c.name])
                continue
            fmu = twins.get(c.name, system.source_path(c))
            typed = _typed(c.name, values[c.name], fmu)
            source: Path = (extracted(fmu, c.name) if own and fmu.is_file() else None) or fmu
            if in_process and is_python_fmu(fmu):
                components.append(PythonSlaveComponent(c.name, source, parameters=typed, workdir=run_dir / "fmus"))
            else:
                components.append(FmuComponent(c.name, source, parameters=typed, workdir=run_dir / "fmus",
                                               logging_on=logging_on, origin=fmu))
        links: list[Link] = [_link(system, c.start_element, c.start_connector, c.end_element, c.end_connector)
                             for c in system.connections]
        execution = Execution(components, links, step=h, start_time=experiment.start_time if experiment else 0.0,
                              algorithm=algorithm or (experiment.algorithm if experiment else "gauss-seidel"))
    except BaseException:
        for component in components:
            component.close()
        if own:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise
    if own:
        _remove_on_close(execution, run_dir)
    return execution, system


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


def _typed(component: str, values: Mapping[str, Value | str], fmu: Path) -> dict[str, Value]:
    """Values converted to the types the FMU declares (a command-line string becomes a float, int or bool)."""
    from fmpy import read_model_description

    md: Any = read_model_description(str(fmu))
    variables = {v.name: v for v in md.modelVariables}
    typed: dict[str, Value] = {}
    for name, value in values.items():
        variable = variables.get(name)
        if variable is None:
            raise MasterError(f"parameter {component}.{name}: the FMU {fmu.name} has no variable {name!r} "
                              f"(wcfmi info {fmu} lists them)")
        items = {i.name: i.value for i in variable.declaredType.items} if variable.type == "Enumeration" else {}
        if items and isinstance(value, str) and value not in items and not value.strip().lstrip("+-").isdigit():
            raise MasterError(f"parameter {component}.{name} is an Enumeration: {value!r} is none of its items "
                              f"{', '.join(f'{item} ({number})' for item, number in items.items())}")
        typed[name] = convert(items.get(value, value) if isinstance(value, str) else value, variable.type,
                              f"{component}.{name}")
    return typed


def _parameter_names(fmu: Path) -> list[str]:
    """The variables of ``fmu`` a parameter set may give: its parameters and inputs (their start values)."""
    from fmpy import read_model_description

    md: Any = read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality in ("parameter", "input")]


def convert(value: Value | str, kind: str, name: str) -> Value:
    """``value`` as an FMI ``kind`` (``Real``, ``Integer``, ``Enumeration``, ``Boolean``, ``String``); strings parsed.

    An Enumeration is given as its integer value (:func:`open_system` also accepts the item's name).
    """
    try:
        if kind == "Real":
            return float(value)
        if kind in ("Integer", "Enumeration"):
            return int(value)
        if kind == "Boolean":
            if isinstance(value, str):
                if value.lower() not in ("true", "false", "1", "0"):
                    raise MasterError(f"parameter {name} is {kind}: {value!r} is not true/false/1/0")
                return value.lower() in ("true", "1")
            return bool(value)
        return str(value)
    except ValueError as err:
        raise MasterError(f"parameter {name} is {kind}: {err}") from err


def _remove_on_close(execution: Execution, folder: Path) -> None:
    close = execution.close

    def close_and_remove() -> None:
        close()
        shutil.rmtree(folder, ignore_errors=True)

    execution.close = close_and_remove  # type: ignore[method-assign]


def read_parameter_set(path: str | Path) -> ParameterSet:
    """Read one ``.ssv`` file (safely parsed, schema-checked); :class:`wcfmi.errors.SspError` with its problems."""
    from wcfmi.errors import SspError
    from wcfmi.ssp.package import open_package
    from wcfmi.ssp.read import _Reader, read_document

    path = Path(path)
    if not path.is_file():
        raise MasterError(f"{path}: no such parameter set file")
    with open_package(path.parent) as package:
        root, problems = read_document(package, path.name)
        if root is None:
            raise SspError(problems)
        reader = _Reader(None, package.file_name(path.name))
        found = reader.parameter_set(root)
        if reader.problems:
            raise SspError(reader.problems)
        return found


def resolve_set_component(system: System, parameter_set: ParameterSet, given: str | None,
                          fmu_parameters: Mapping[str, Sequence[str]]) -> str | None:
    """The component a parameter set applies to.

    That is ``given``; or none if the set's names are ``component.variable``; else the one component whose FMU
    has every parameter of the set (:class:`MasterError` if not exactly one).
    """
    if given is not None:
        if system.component(given) is None:
            raise MasterError(f"--parameter-set {given}=...: no component {given!r} in {system.variant}")
        return given
    names = [p.name for p in parameter_set.parameters]
    if names and all(n.partition(".")[0] in fmu_parameters for n in names):
        return None
    fits = [c for c, params in fmu_parameters.items() if set(names) <= set(params)]
    if len(fits) != 1:
        raise MasterError(f"parameter set {parameter_set.name!r} fits components {fits}: give it as COMPONENT=FILE")
    return fits[0]
