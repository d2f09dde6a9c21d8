"""Packing a system into one ``.ssp`` archive that another tool or machine loads unchanged (``wcfmi pack``).

:func:`pack` takes any system wcfmi runs (an SSP folder, one of its ``.ssd`` variants, an ``.ssp``), builds what
it lacks (:func:`wcfmi.checkout.prepare`) and writes the chosen variant as the archive's ``SystemStructure.ssd``,
with the ``.ssv`` files it binds and its FMUs under the same names: the native (C) twins of wcfmi's FMUs by
default, which any FMI 2.0 host loads without Python, or the Python FMUs as they are. The archive is then read
back with wcfmi's reader and checked against the rules of libcosim and OMSimulator (:mod:`wcfmi.ssp.checks`);
a selector libcosim drops (an Enumeration parameter) is named with the item libcosim will run instead.

The system carries its scenario in its parameters (the ergometer demo's turn is its User's ``turn_*``
parameters, :func:`wcfmi.ergometer.demo_turn`), so the packed archive runs the same as ``wcfmi run`` on it. A
user's scenario file (``wcfmi run --scenario F``) goes in as one more component, ``Scenario.fmu``
(:mod:`wcfmi.native.scenario`), whose outputs drive the inputs the scenario names (:func:`with_scenario`); what a
connection cannot carry is said per input.
"""

from __future__ import annotations

import dataclasses
import re
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from wcfmi.checkout import prepare
from wcfmi.errors import InputError, MasterError, Problem, SspError
from wcfmi.fmi.builder import BuildProgress
from wcfmi.master.component import Value
from wcfmi.master.manipulators import Table
from wcfmi.master.parameters import Overrides, read_parameter_set, resolve_overrides, typed_parameters
from wcfmi.simulation import ParameterSets
from wcfmi.ssp import (
    DEFAULT_VARIANT,
    Component,
    Connection,
    Connector,
    FmuInterface,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    libcosim_problems,
    load,
    omsimulator_problems,
    read_fmu_interface,
    validate,
    write_ssp,
)
from wcfmi.ssp.package import member_name

PYTHON_HOST = ("Python >= 3.10 with pythonfmu's runtime, numpy and scipy on its path, and libpython loaded by the "
               "host (docs/interop.md, \"Python FMUs in a non-Python host\")")
"""What a host needs to run the Python FMUs of a packed system."""


@dataclass(frozen=True)
class Packed:
    """What :func:`pack` wrote and what other tools will make of it."""

    path: Path
    """The ``.ssp`` archive."""
    system: System
    """The packed system, as read back from the archive (``root`` is the folder it was unpacked into, removed)."""
    native: tuple[str, ...]
    """The components whose FMU in the archive needs no Python (a native twin, or another tool's FMU)."""
    python: tuple[str, ...]
    """The components whose FMU in the archive is a Python (pythonfmu) FMU."""
    selectors: tuple[str, ...]
    """Per Enumeration parameter the system binds, one line: what libcosim, which drops them, runs instead."""
    problems: tuple[Problem, ...]
    """What libcosim or OMSimulator would refuse or ignore in the archive (:mod:`wcfmi.ssp.checks`), the dropped
    selectors apart."""
    given: Mapping[str, Mapping[str, Value]] = dataclasses.field(default_factory=dict)
    """The values given to :func:`pack` that the archive's bindings carry, by component and variable."""
    scenario: tuple[str, ...] = ()
    """Per input the scenario given to :func:`pack` names, one line: the Scenario FMU's output that drives it, or
    why the archive does not carry it."""


def pack(path: str | Path, destination: str | Path, variant: str | None = None, *, native: bool = True,
         parameters: Mapping[str, Value | str] | None = None, parameter_sets: ParameterSets = (),
         integer_selectors: bool = False, scenario: str | Path | None = None, portable: bool = True,
         progress: BuildProgress | None = None) -> Packed:
    """Write the ``variant`` of the system at ``path`` into the archive ``destination`` (``.ssp``, replaced).

    ``native``: each wcfmi FMU that has a native twin goes in as that twin (built where missing); other FMUs go
    in as they are. The archive's one variant is ``SystemStructure.ssd``, so that a tool that reads only that
    (OMSimulator, libcosim's ``from_ssp_file`` without a name) takes it. ``parameters`` and ``parameter_sets``
    (as ``wcfmi run --param``, ``--parameter-set`` take them: a user's own turn, ``user.turn_steer``, ...) go into
    each component's first binding (:func:`with_values`), so that the archive runs them. ``integer_selectors``:
    the packed FMUs declare their Enumeration parameters as Integer ones (:func:`integer_selector_fmu`), which
    libcosim applies where it drops an Enumeration. ``scenario``: a scenario file as ``wcfmi run --scenario`` takes
    it, carried by a Scenario FMU (:func:`with_scenario`). ``portable``: the twins carry a binary for every
    platform this machine can build for (``wcfmi build --native``'s); else this machine's only, for a quicker pack
    that stays on it. ``progress`` sees each FMU built.

    Raises
    ------
    InputError
        ``destination`` does not end in ``.ssp``, or is the archive being packed.
    SspError
        The system is not valid, or (a bug) the archive written does not read back.
    MasterError
        The scenario file cannot be read, or names what is no input of the system.
    """
    source, out = Path(path), Path(destination)
    if out.suffix.lower() != ".ssp":
        raise InputError(f"{out}: the packed system is written as an .ssp archive: give a file name ending in .ssp")
    if source.suffix.lower() == ".ssp" and source.resolve() == out.resolve():
        raise InputError(f"{out}: is the archive being packed: write the packed system to another file")
    with tempfile.TemporaryDirectory(prefix="wcfmi-pack-") as scratch:
        system, twins, _ = prepare(source, variant, native=native, workdir=Path(scratch), progress=progress,
                                   portable=portable)
        given = given_values(system, parameters or {}, parameter_sets)
        system = with_values(system, given)
        lines: list[str] = []
        if scenario is not None:
            system, fmu, lines = with_scenario(system, scenario, Path(scratch) / "scenario")
            twins = {**twins, fmu.name: fmu.path}
        resources: dict[str, Path] = {}
        for c in system.elements:
            member = member_name(c.source)
            if member is None:  # the reader refuses such a source: not reached
                raise SspError([Problem(system.file or system.variant, c.line, f"{c.source!r} leaves the package")])
            resources[member] = twins.get(c.name, system.source_path(c))
            if integer_selectors:
                resources[member] = integer_selector_fmu(resources[member], Path(scratch) / "integer" / member)
        packed = dataclasses.replace(system, variant=DEFAULT_VARIANT, root=None, file=None)
        write_ssp(out, [packed], resources=resources)
    return dataclasses.replace(check_packed(out), given=given, scenario=tuple(lines))


@dataclass(frozen=True)
class ScenarioFmu:
    """The Scenario FMU :func:`with_scenario` built: its component's name and its file."""

    name: str
    path: Path


def with_scenario(system: System, path: str | Path, scratch: Path) -> tuple[System, ScenarioFmu, list[str]]:
    """``system`` with the scenario file ``path`` carried by a Scenario FMU (built in ``scratch``); a line per input.

    The file is read as ``wcfmi run --scenario`` reads it (:meth:`wcfmi.master.manipulators.Table.read`, each
    column as its input's type). Each Real input it drives gets an output of the new component ``scenario``
    connected to it, holding the scenario's values, before its first time the input's start value (an input the
    scenario leaves alone keeps it), so that the archive runs as ``wcfmi run --scenario`` does. Not carried, and said
    so: an input of another type (the Scenario FMU's outputs are Real), and a connected input that the scenario
    leaves alone at some time (before its first time, or by an empty cell), since the connection cannot be given
    back then; a connected input it drives throughout has its connection replaced.
    """
    from wcfmi.native.scenario import Signal, build_scenario_fmu

    fmus = {c.name: _interface(system.source_path(c)) for c in system.elements}
    types = {f"{c}.{v.name}": v.type for c, fmu in fmus.items() for v in fmu.variables.values()
             if v.causality == "input"}
    items = {f"{c}.{v.name}": dict(v.items) for c, fmu in fmus.items() for v in fmu.variables.values()
             if v.causality == "input" and v.items}
    table = Table.read(path, types, items)
    unknown = [name for name in table.names() if name not in types]
    if unknown:
        raise MasterError(f"{path}: {', '.join(map(repr, unknown))} is not an input of the system; inputs are "
                          f"{sorted(types)}")
    start = system.default_experiment.start_time if system.default_experiment is not None else 0.0
    driven = {(c.end_element, c.end_connector): c for c in system.connections}
    name = next(n for n in ("scenario", *(f"scenario_{k}" for k in range(2, len(system.elements) + 3)))
                if system.component(n) is None)
    starts = {c.name: _starts(system.source_path(c)) for c in system.elements}
    signals: list[Signal] = []
    lines: list[str] = []
    outputs: set[str] = set()
    for target in table.names():
        comp, _, var = target.partition(".")
        column = table.columns[target]
        source = driven.get((comp, var))
        if types[target] != "Real":
            lines.append(f"{target}: a {types[target]} input, which the Scenario FMU's Real outputs do not drive: "
                         "not in the archive (wcfmi run --scenario drives it)")
            continue
        if source is not None and (table.time[0] > start + 1e-9 or None in column):
            lines.append(f"{target}: connected from {source.start_element}.{source.start_connector}, which drives it "
                         "where the scenario leaves it alone: not in the archive (wcfmi run --scenario drives it)")
            continue
        held, values = starts[comp].get(var, 0.0), []
        for cell in column:  # an empty cell leaves the input at its last value
            held = float(cell) if cell is not None and not isinstance(cell, str) else held
            values.append(held)
        output = _identifier(target, outputs)
        outputs.add(output)
        signals.append(Signal(output, target, fmus[comp].variables[var].unit, starts[comp].get(var, 0.0),
                              tuple(values)))
        replaced = (f", in place of its connection from {source.start_element}.{source.start_connector}"
                    if source is not None else "")
        lines.append(f"{target}: driven by {name}.{output}, {len(table.time)} rows held from each time to the "
                     f"next{replaced}")
    fmu = ScenarioFmu(name, build_scenario_fmu(table.time.tolist(), signals, scratch / "Scenario.fmu", start=start))
    carried = {_target(s.target) for s in signals}
    elements = []
    for c in system.elements:
        missing = [Connector(var, "input", "Real", fmus[c.name].variables[var].unit) for comp, var in sorted(carried)
                   if comp == c.name and c.connector(var) is None]
        elements.append(dataclasses.replace(c, connectors=(*c.connectors, *missing)) if missing else c)
    source_name = "resources/Scenario.fmu"
    if any(c.source == source_name for c in system.elements):
        source_name = f"resources/{name}.fmu"
    elements.append(Component(name, source_name, connectors=tuple(
        Connector(s.output, "output", "Real", s.unit, description=f"drives {s.target}") for s in signals),
        description=f"the scenario {Path(path).name}, held from each time to the next"))
    connections = [c for c in system.connections if (c.end_element, c.end_connector) not in carried]
    connections += [Connection(name, s.output, *_target(s.target)) for s in signals]
    return dataclasses.replace(system, elements=tuple(elements), connections=tuple(connections)), fmu, lines


def _target(name: str) -> tuple[str, str]:
    """``component.input`` -> (component, input)."""
    comp, _, var = name.partition(".")
    return comp, var


def _identifier(target: str, taken: set[str]) -> str:
    """``component.input`` as an identifier not in ``taken`` (``user.steer`` -> ``user_steer``)."""
    base = re.sub(r"\W", "_", target)
    return next(n for n in (base, *(f"{base}_{k}" for k in range(2, len(taken) + 3))) if n not in taken)


def given_values(system: System, parameters: Mapping[str, Value | str],
                 parameter_sets: ParameterSets) -> dict[str, dict[str, Value]]:
    """The values given on top of the package's, by component and variable, typed as each FMU declares them.

    The precedence of a run (:mod:`wcfmi.master.parameters`): the sets in their order, then the single values.
    """
    sets = [item if isinstance(item, tuple) else (None, item) for item in parameter_sets]
    overrides = resolve_overrides(system, Overrides(
        [(comp, s if isinstance(s, ParameterSet) else read_parameter_set(s)) for comp, s in sets], dict(parameters)))
    dotted = [(p.name if comp is None else f"{comp}.{p.name}", p.value) for comp, s in overrides.sets
              for p in s.parameters] + list(overrides.values.items())
    components = {c.name: c for c in system.elements}
    given: dict[str, dict[str, Value | str]] = {}
    for name, value in dotted:
        comp, _, var = name.partition(".")
        if comp not in components or not var:
            raise MasterError(f"parameter {name!r}: expected component.variable with a component of "
                              f"{sorted(components)}")
        given.setdefault(comp, {})[var] = value
    return {comp: typed_parameters(comp, values, system.source_path(components[comp]))
            for comp, values in given.items()}


def with_values(system: System, values: Mapping[str, Mapping[str, Value]]) -> System:
    """``system`` with ``values`` (by component and variable, typed) in each component's first binding.

    The first, because libcosim applies only that one; a component without a binding gets one, in
    ``resources/<component>.ssv``. An Enumeration goes in as the Integer of its item (libcosim aborts on an
    ``ssv:Enumeration``), a Real with its FMU variable's unit.
    """
    elements = []
    for c in system.elements:
        if c.name not in values:
            elements.append(c)
            continue
        fmu = _interface(system.source_path(c))
        first = c.parameter_bindings[0] if c.parameter_bindings else ParameterBinding(
            ParameterSet(c.name, description=f"{c.name}'s parameters, given to wcfmi pack"),
            source=f"resources/{c.name}.ssv")
        merged = {p.name: p for p in first.parameter_set.parameters}
        for name, value in values[c.name].items():
            kind = fmu.variables[name].type  # typed_parameters refused a name the FMU lacks
            merged[name] = Parameter(name, value, "Integer" if kind == "Enumeration" else kind,
                                     fmu.variables[name].unit if kind == "Real" else None)
        binding = dataclasses.replace(first, parameter_set=dataclasses.replace(
            first.parameter_set, parameters=tuple(merged.values())))
        elements.append(dataclasses.replace(c, parameter_bindings=(binding, *c.parameter_bindings[1:])))
    return dataclasses.replace(system, elements=tuple(elements))


def check_packed(archive: Path) -> Packed:
    """Read ``archive`` back with wcfmi's reader, tell its Python FMUs from the others, check it for the tools."""
    problems = validate(archive)
    if problems:
        raise SspError(problems)
    with tempfile.TemporaryDirectory(prefix="wcfmi-pack-check-") as scratch:
        system = load(archive, workdir=Path(scratch) / "package")
        fmus = {c.name: _interface(system.source_path(c)) for c in system.elements}
        starts = {c.name: _enumeration_starts(system.source_path(c)) for c in system.elements}
        python = {c.name for c in system.elements if is_python_fmu(system.source_path(c))}
    # the dropped selectors are said by selector_lines, with what libcosim runs instead
    others = [p for p in [*libcosim_problems(system, fmus), *omsimulator_problems(system)]
              if "keeps the FMU's start value" not in p.message]
    names = tuple(c.name for c in system.elements)
    return Packed(archive, system, tuple(n for n in names if n not in python), tuple(n for n in names if n in python),
                  tuple(selector_lines(system, fmus, starts)), tuple(others))


def selector_lines(system: System, fmus: Mapping[str, FmuInterface],
                   starts: Mapping[str, Mapping[str, str]]) -> list[str]:
    """Per Enumeration parameter of a component's first binding: the item bound, and the one libcosim runs.

    libcosim drops Enumeration variables (docs/interop.md), so it runs each selector at its FMU's start value:
    the same run where the two agree. ``starts``: the start item of each Enumeration variable, by component.
    """
    lines = []
    for c in system.elements:
        fmu = fmus.get(c.name)
        if fmu is None or not c.parameter_bindings:
            continue
        for p in c.parameter_bindings[0].parameter_set.parameters:
            variable = fmu.variables.get(p.name)
            if variable is None or variable.type != "Enumeration":
                continue
            bound = next((name for name, value in variable.items if value == p.value or name == p.value), str(p.value))
            start = starts.get(c.name, {}).get(p.name, "?")
            verdict = "the same run" if start == bound else "another run than wcfmi's"
            lines.append(f"{c.name}.{p.name} = {bound!r}: libcosim, which drops Enumeration parameters, runs the "
                         f"FMU's start {start!r}: {verdict}")
    return lines


def integer_selector_fmu(fmu: Path, out: Path) -> Path:
    """Write ``fmu`` to ``out`` with each Enumeration parameter declared as an Integer of the same start.

    FMI 2.0 sets an Enumeration by ``fmi2SetInteger`` with the item's value, so the FMU's code takes the same
    calls; a tool that drops Enumeration variables (libcosim) then applies a binding of one (its ``ssv:Integer``).
    Every other entry is copied as it is.
    """
    from lxml import etree  # type: ignore[import-untyped]  # no stubs in the venv

    from wcfmi.ssp.xmlsafe import safe_parser

    with zipfile.ZipFile(fmu) as source:
        root = etree.fromstring(source.read("modelDescription.xml"), safe_parser())
        for variable in root.iter("ScalarVariable"):
            enumeration = variable.find("Enumeration")
            if variable.get("causality") != "parameter" or enumeration is None:
                continue
            integer = etree.Element("Integer", **({"start": enumeration.get("start")} if enumeration.get(
                "start") is not None else {}))
            integer.tail = enumeration.tail
            variable.replace(enumeration, integer)
        described = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as sink:
            for info in source.infolist():
                sink.writestr(info, described if info.filename == "modelDescription.xml" else source.read(info))
    return out


def is_python_fmu(fmu: Path) -> bool:
    """Whether ``fmu`` is a pythonfmu FMU (its ``resources/slavemodule.txt``), which needs Python in the host."""
    with zipfile.ZipFile(fmu) as archive:
        return "resources/slavemodule.txt" in archive.namelist()


def _interface(fmu: Path) -> FmuInterface:
    with fmu.open("rb") as stream:
        return read_fmu_interface(stream, str(fmu))


def _starts(fmu: Path) -> dict[str, float]:
    """The start value of every Real variable of ``fmu`` that declares one."""
    from fmpy import read_model_description

    description = read_model_description(str(fmu), validate=False)
    return {v.name: float(v.start) for v in description.modelVariables if v.type == "Real" and v.start is not None}


def _enumeration_starts(fmu: Path) -> dict[str, str]:
    """The start item's name of every Enumeration variable of ``fmu``."""
    from fmpy import read_model_description

    description = read_model_description(str(fmu), validate=False)
    starts = {}
    for v in description.modelVariables:
        if v.type == "Enumeration" and v.declaredType is not None and v.start is not None:
            items = {int(i.value): i.name for i in v.declaredType.items}
            starts[v.name] = items.get(int(v.start), str(v.start))
    return starts
