"""Semantic checks of a system against the FMUs it references; every check returns all the problems it finds.

The FMUs are seen through :class:`FmuInterface` (names, causalities, types and units of their variables), so
the checks need no FMU file and no fmpy.
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from wcfmi.errors import Problem
from wcfmi.ssp.model import Component, Connection, Connector, Parameter, ParameterBinding, System, Unit
from wcfmi.units import UNITS

Dimension = tuple[float, ...]

_WCFMI_UNITS: dict[str, Dimension] = {name: Unit.of(name).dimension for name in UNITS}
_SOURCE_KINDS = {"output", "calculatedParameter"}
_PAIRS = ({"output", "input"}, {"calculatedParameter", "parameter"})


@dataclass(frozen=True)
class FmuVariable:
    """What the checks need to know of one FMU variable."""

    name: str
    causality: str
    variability: str
    type: str
    unit: str | None = None
    items: tuple[tuple[str, int], ...] = ()
    """An Enumeration's items: (name, value) pairs."""


@dataclass(frozen=True)
class FmuInterface:
    """The variables of one FMU by name, and its unit definitions (name → dimension)."""

    source: str
    variables: Mapping[str, FmuVariable]
    units: Mapping[str, Dimension] = field(default_factory=dict)


@dataclass(frozen=True)
class _Endpoint:
    """One end of a connection, resolved: its label for messages, connector, unit and where units are defined."""

    label: str
    element: str | None
    connector: Connector
    unit: str | None
    units: tuple[Mapping[str, Dimension], ...]


def check_system(system: System, fmus: Mapping[str, FmuInterface]) -> list[Problem]:
    """Return every semantic problem of ``system``; ``fmus`` maps component names to their FMU's interface.

    Components missing from ``fmus`` (their FMU could not be read, already reported) are checked without it.
    """
    file = system.file or system.variant
    return [
        *_duplicates(file, "component", system.elements),
        *_duplicates(file, "system connector", system.connectors),
        *(p for c in system.elements for p in _duplicates(file, f"connector of {c.name!r}", c.connectors)),
        *_experiment(system, file),
        *(p for c in system.elements if c.name in fmus for p in _component(system, c, fmus[c.name], file)),
        *_connections(system, fmus, file),
        *_parameters(system, fmus),
    ]


def libcosim_problems(system: System, fmus: Mapping[str, FmuInterface] | None = None) -> list[Problem]:
    """Return what libcosim (as in libcosimpy 0.0.6) would refuse or silently ignore in a valid ``system``.

    libcosim refuses connections to system connectors (it requires ``startElement`` and ``endElement``) and a
    DefaultExperiment without its step-size annotation; it ignores system-level parameter bindings and every
    binding of a component after the first; it takes a connection's start as the output. Given the FMUs'
    interfaces by component (``fmus``), also that it drops every Enumeration variable of an FMU ("FMI 2.0
    Enumeration variable type not supported"), so a binding of one leaves the FMU's start value.
    """
    file = system.file or system.variant
    outer = [c for c in system.connections if c.start_element is None or c.end_element is None]
    found = [Problem(file, c.line, "libcosim refuses connections to system connectors") for c in outer]
    found += [Problem(file, c.line, "libcosim takes the start as the output: write this connection output first")
              for c in system.connections
              if c not in outer and _kind(system, c.start_element, c.start_connector) == "input"]
    found += [Problem(file, b.line, "libcosim ignores system-level parameter bindings: bind at component level")
              for b in system.parameter_bindings]
    found += [Problem(file, b.line, f"libcosim applies only the first parameter binding of {c.name!r}")
              for c in system.elements for b in c.parameter_bindings[1:]]
    if system.default_experiment is None or system.default_experiment.step_size is None:
        found.append(Problem(file, system.line, "libcosim needs a step size (or one given to from_ssp_file)"))
    for c in system.elements:
        fmu = (fmus or {}).get(c.name)
        if fmu is None or not c.parameter_bindings:
            continue
        first = c.parameter_bindings[0].parameter_set
        found += [Problem(first.file or file, p.line, f"libcosim drops Enumeration variables: {c.name}.{p.name} "
                                                      "keeps the FMU's start value")
                  for p in first.parameters if p.name in fmu.variables and fmu.variables[p.name].type == "Enumeration"]
    return found


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
OMSIMULATOR_PATH_ELEMENTS = frozenset({"model"})
"""Names that OMSimulator 3.0's path resolution takes for a path element: a parameter named ``model`` makes it
look for ``model.root.<component>.`` and crash."""


def omsimulator_problems(system: System) -> list[Problem]:
    """Return what OMSimulator 3.0 would refuse in a valid ``system`` (as built from its public source).

    Its names must be identifiers (``[A-Za-z_][A-Za-z0-9_]*``: the SSD's name, the system's, every component's,
    connector's and bound parameter's), its parameter importer binds Real, Integer and Boolean values only (no
    String, no Enumeration: bind an Enumeration as the Integer of its item's value, which it sets, as its
    variables count an Enumeration as an Integer), and no parameter or connector may be named like one of its
    path elements (:data:`OMSIMULATOR_PATH_ELEMENTS`).
    """
    file = system.file or system.variant
    named: list[tuple[str, int | None, str]] = [("SSD", system.line, system.variant_name), ("system", system.line,
                                                                                          system.name)]
    named += [("system connector", c.line, c.name) for c in system.connectors]
    for component in system.elements:
        named.append(("component", component.line, component.name))
        named += [(f"connector of {component.name!r}", c.line, c.name) for c in component.connectors]
    found = [Problem(file, line, f"OMSimulator needs identifiers: {what} name {name!r} is not one")
             for what, line, name in named if not _IDENTIFIER.fullmatch(name)]
    found += [Problem(file, line, f"OMSimulator takes {what} name {name!r} for a path element: rename it")
              for what, line, name in named if name in OMSIMULATOR_PATH_ELEMENTS and "connector" in what]
    for binding in _all_bindings(system):
        where = binding.parameter_set.file or file
        for parameter in binding.parameter_set.parameters:
            if not _IDENTIFIER.fullmatch(parameter.name):
                found.append(Problem(where, parameter.line, f"OMSimulator needs identifiers: parameter name "
                                                            f"{parameter.name!r} is not one"))
            if parameter.name in OMSIMULATOR_PATH_ELEMENTS:
                found.append(Problem(where, parameter.line, f"OMSimulator takes parameter name {parameter.name!r} "
                                                            "for a path element: rename it"))
            if parameter.type not in ("Real", "Integer", "Boolean"):
                found.append(Problem(where, parameter.line, f"OMSimulator binds no {parameter.type} parameter "
                                                            f"({parameter.name!r}): use Real, Integer or Boolean"))
    return found


def _all_bindings(system: System) -> list[ParameterBinding]:
    return [*system.parameter_bindings, *(b for c in system.elements for b in c.parameter_bindings)]


def _kind(system: System, element: str | None, name: str) -> str | None:
    component = None if element is None else system.component(element)
    connector = None if component is None else component.connector(name)
    return None if connector is None else connector.kind


def _duplicates(file: str, what: str, items: Iterable[Component | Connector]) -> list[Problem]:
    return [Problem(file, line, f"{what} name {name!r} is already used (line {first})")
            for name, line, first in _repeated(items)]


def _repeated(items: Iterable[Component | Connector | Parameter]) -> list[tuple[str, int | None, int | None]]:
    """Return (name, line, line of its first use) for every item whose name an earlier item already has."""
    first: dict[str, int | None] = {}
    found = []
    for item in items:
        if item.name in first:
            found.append((item.name, item.line, first[item.name]))
        first.setdefault(item.name, item.line)
    return found


def _experiment(system: System, file: str) -> list[Problem]:
    experiment = system.default_experiment
    if experiment is None:
        return []
    found = []
    if experiment.stop_time is not None and experiment.stop_time <= experiment.start_time:
        found.append(f"stop time {experiment.stop_time} s is not after start time {experiment.start_time} s")
    if experiment.step_size is not None:
        nanoseconds = experiment.step_size * 1e9
        if nanoseconds < 0.5:
            found.append(f"step size {experiment.step_size} s must be at least 1 ns")
        elif abs(nanoseconds - round(nanoseconds)) > 1e-6 * nanoseconds:
            found.append(f"step size {experiment.step_size} s is not a whole number of nanoseconds")
    return [Problem(file, experiment.line, message) for message in found]


def _component(system: System, component: Component, fmu: FmuInterface, file: str) -> list[Problem]:
    found = []
    for connector in component.connectors:
        variable = fmu.variables.get(connector.name)
        where = f"connector {connector.name!r} of component {component.name!r}"
        if variable is None:
            found.append(Problem(file, connector.line, f"{where}: {fmu.source} has no variable {connector.name!r}"))
            continue
        messages = []
        if variable.causality != connector.kind:
            messages.append(f"declared {connector.kind} but the FMU's variable is {variable.causality}")
        if connector.type is not None and connector.type != variable.type:
            messages.append(f"declared {connector.type} but the FMU's variable is {variable.type}")
        mismatch = _unit_mismatch(connector.unit, (_ssd_units(system), fmu.units),
                                  variable.unit, (fmu.units, _ssd_units(system)))
        if mismatch:
            messages.append(f"{mismatch} of the FMU's variable")
        found += [Problem(file, connector.line, f"{where}: {message}") for message in messages]
    return found


def _connections(system: System, fmus: Mapping[str, FmuInterface], file: str) -> list[Problem]:
    found, sinks = [], defaultdict(list)
    for connection in system.connections:
        start, start_problem = _endpoint(system, fmus, connection.start_element, connection.start_connector)
        end, end_problem = _endpoint(system, fmus, connection.end_element, connection.end_connector)
        found += [Problem(file, connection.line, m) for m in (start_problem, end_problem) if m]
        if start is None or end is None:
            continue
        message, sink = _direction(start, end)
        mismatch = _unit_mismatch(start.unit, start.units, end.unit, end.units)
        if mismatch:
            message = message or f"connection {start.label} → {end.label}: {mismatch} at the other end"
        if message:
            found.append(Problem(file, connection.line, message))
        if sink is not None:
            sinks[(sink.element, sink.connector.name)].append((sink, connection))
    return found + _driven_twice(sinks, file)


def _endpoint(system: System, fmus: Mapping[str, FmuInterface], element: str | None,
              name: str) -> tuple[_Endpoint | None, str | None]:
    ssd_units = _ssd_units(system)
    if element is None:
        connector = system.connector(name)
        if connector is None:
            return None, f"unknown connector {name!r}: the system declares no such connector"
        return _Endpoint(f"system.{name}", None, connector, connector.unit, (ssd_units,)), None
    component = system.component(element)
    if component is None:
        return None, f"unknown component {element!r} in a connection: the system has no such element"
    connector = component.connector(name)
    if connector is None:
        return None, (f"unknown connector {name!r} of component {element!r}: "
                      "declare it in the component's ssd:Connectors")
    fmu = fmus.get(element)
    variable = None if fmu is None else fmu.variables.get(name)
    unit = connector.unit or (None if variable is None else variable.unit)
    units = (ssd_units,) if fmu is None else (ssd_units, fmu.units)
    return _Endpoint(f"{element}.{name}", element, connector, unit, units), None


def _direction(start: _Endpoint, end: _Endpoint) -> tuple[str | None, _Endpoint | None]:
    """Return (problem or None, the driven end) of a connection, by the SSP 1.0 table of allowed kinds."""
    kinds = (start.connector.kind, end.connector.kind)
    text = f"connection {start.label} ({kinds[0]}) → {end.label} ({kinds[1]})"
    if (start.element is None) != (end.element is None):
        if kinds[0] != kinds[1]:
            return f"{text}: a system connector and a component connector must be of the same kind", None
        inner, outer = (end, start) if start.element is None else (start, end)
        return None, (outer if kinds[0] in _SOURCE_KINDS else inner)
    if set(kinds) not in _PAIRS:
        return f"{text}: a connection must join an output to an input (or a calculatedParameter to a parameter)", None
    # between components the output drives the input; between system connectors the input drives the output
    drives = _SOURCE_KINDS if start.element is not None else {"input", "parameter"}
    return None, (end if kinds[0] in drives else start)


def _driven_twice(sinks: Mapping[tuple[str | None, str], list[tuple[_Endpoint, Connection]]],
                  file: str) -> list[Problem]:
    found = []
    for drivers in sinks.values():
        if len(drivers) > 1:
            label = drivers[0][0].label
            lines = ", ".join(str(c.line) for _, c in drivers)
            found += [Problem(file, c.line, f"{label} is driven by {len(drivers)} connections (lines {lines}); "
                                            "an input takes one") for _, c in drivers[1:]]
    return found


def _parameters(system: System, fmus: Mapping[str, FmuInterface]) -> list[Problem]:
    found = []
    for binding in system.parameter_bindings:
        found += _system_binding(system, binding, fmus)
    for component in system.elements:
        if component.name in fmus:
            for binding in component.parameter_bindings:
                found += _component_binding(system, binding, fmus[component.name], component.name)
    return found


def _system_binding(system: System, binding: ParameterBinding, fmus: Mapping[str, FmuInterface]) -> list[Problem]:
    found = _duplicate_parameters(binding)
    for parameter in binding.parameter_set.parameters:
        name = binding.prefix + parameter.name
        if system.connector(name) is not None:
            continue
        element = max((e for e in system.elements if name.startswith(e.name + ".")),
                      key=lambda e: len(e.name), default=None)
        file = binding.parameter_set.file or ""
        if element is None:
            found.append(Problem(file, parameter.line,
                                 f"parameter {name!r} names no system connector and no 'element.variable'"))
        elif element.name in fmus:
            variable = name[len(element.name) + 1:]
            problem = _parameter_problem(system, parameter, variable, fmus[element.name], binding)
            found += [Problem(file, parameter.line, f"parameter {name!r}: {problem}")] if problem else []
    return found


def _component_binding(system: System, binding: ParameterBinding, fmu: FmuInterface, component: str) -> list[Problem]:
    found = _duplicate_parameters(binding)
    for parameter in binding.parameter_set.parameters:
        name = binding.prefix + parameter.name
        problem = _parameter_problem(system, parameter, name, fmu, binding)
        if problem:
            found.append(Problem(binding.parameter_set.file or "", parameter.line,
                                 f"parameter {name!r} of component {component!r}: {problem}"))
    return found


def _duplicate_parameters(binding: ParameterBinding) -> list[Problem]:
    parameter_set = binding.parameter_set
    return [Problem(parameter_set.file or "", line, f"parameter {name!r} is already set (line {first}) "
                                                    f"in parameter set {parameter_set.name!r}")
            for name, line, first in _repeated(parameter_set.parameters)]


def _parameter_problem(system: System, parameter: Parameter, name: str, fmu: FmuInterface,
                       binding: ParameterBinding) -> str | None:
    variable = fmu.variables.get(name)
    if variable is None:
        return f"{fmu.source} has no variable {name!r}"
    if variable.causality not in ("parameter", "input") or variable.variability == "constant":
        return f"the FMU's variable is a {variable.variability} {variable.causality}, not a parameter or input"
    if variable.type != parameter.type and (parameter.type, variable.type) != ("Integer", "Enumeration"):
        # An Integer sets an Enumeration to its item's value: the binding that libcosim and OMSimulator read.
        return f"the value is {parameter.type} but the FMU's variable is {variable.type}"
    names = [name for name, _ in variable.items]
    if parameter.type == "Enumeration" and names and parameter.value not in names:
        return f"{parameter.value!r} is none of the items of the FMU's Enumeration ({', '.join(names)})"
    set_units = {u.name: u.dimension for u in binding.parameter_set.units}
    mismatch = _unit_mismatch(parameter.unit, (set_units, _ssd_units(system), fmu.units),
                              variable.unit, (fmu.units, _ssd_units(system)))
    return f"{mismatch} of the FMU's variable" if mismatch else None


def _ssd_units(system: System) -> Mapping[str, Dimension]:
    return {u.name: u.dimension for u in system.units}


def _unit_mismatch(unit: str | None, tables: tuple[Mapping[str, Dimension], ...],
                   other: str | None, other_tables: tuple[Mapping[str, Dimension], ...]) -> str | None:
    """Return why ``unit`` and ``other`` disagree, or ``None`` if they agree.

    A missing unit agrees with anything; two units agree when their base-unit exponents, factor and offset
    are equal (so ``Hz`` agrees with ``1/s``); a unit that is defined nowhere agrees only with itself.
    """
    if unit is None or other is None or unit == other:
        return None
    first, second = _dimension(unit, tables), _dimension(other, other_tables)
    if first is None or second is None:
        undefined = unit if first is None else other
        return (f"unit {undefined!r} is defined neither in ssd:Units, nor in the FMU, nor in wcfmi.units, "
                f"so {unit!r} cannot be compared with {other!r}")
    if first == second:
        return None
    return f"unit {unit!r} {_describe(first)} disagrees with {other!r} {_describe(second)}"


def _dimension(unit: str, tables: tuple[Mapping[str, Dimension], ...]) -> Dimension | None:
    for table in (*tables, _WCFMI_UNITS):
        if unit in table:
            return table[unit]
    return None


def _describe(dimension: Dimension) -> str:
    names = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
    exponents = ".".join(f"{n}{int(e)}" if e != 1 else n for n, e in zip(names, dimension[:8], strict=True) if e)
    scale = "" if dimension[8:] == (1.0, 0.0) else f" ×{dimension[8]:g}{dimension[9]:+g}"
    return f"[{exponents or '1'}{scale}]"
