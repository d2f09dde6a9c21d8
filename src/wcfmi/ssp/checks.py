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
from wcfmi.results import family
from wcfmi.ssp.model import Component, Connection, Connector, Parameter, ParameterBinding, System, Unit
from wcfmi.ssp.vendor import OSP_TYPE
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
    """Return what libcosim (as in libcosimpy 0.0.6) would refuse, abort on or silently ignore in a valid ``system``.

    On top of :func:`check_system` (directions, one driver per input, the FMUs' variables), which libcosim
    also enforces (``system_structure::connect_variables`` in ``src/cosim/system_structure.cpp`` throws on an
    invalid connection and on a second one to a target), the rules, from libcosim's
    ``src/cosim/ssp/ssp_parser.cpp`` (``ssp_parser``, ``parse_connector_type``,
    ``parse_parameter_set``) and ``src/cosim/ssp/ssp_loader.cpp`` (``ssp_loader::load``, ``add_parameter_set``):

    - a system without components is refused (``get_child("ssd:Elements")`` throws);
    - a connector needs its type: without one, "A valid connector type was not found!"; an Enumeration
      connector aborts the process (``COSIM_PANIC_M("Don't know how to handle Enumeration type!")``, Binary
      too, which wcfmi neither reads nor writes);
    - every component binding is parsed, and an Enumeration value in any of them aborts the process
      (``COSIM_PANIC``): bind a selector as the Integer of its item;
    - connections to system connectors are refused (``startElement`` and ``endElement`` are required), and
      the start is taken as the output;
    - system-level bindings are never read, only the first binding of a component is applied, and a
      binding's ``prefix`` is ignored (names are looked up as written, a miss only logged);
    - the DefaultExperiment needs the step-size annotation, and a ``com.opensimulationplatform`` annotation
      there must be ``osp:Algorithm/osp:FixedStepAlgorithm`` ("Unknown algorithm" otherwise).

    Given the FMUs' interfaces by component (``fmus``), also that it drops every Enumeration variable of an FMU
    ("FMI 2.0 Enumeration variable type not supported"): a binding of one leaves the FMU's start value, and a
    connection to one fails to load.

    Both tools match element names with their prefixes (boost's property tree and pugixml know no namespaces):
    an SSD that binds the SSP namespaces to other prefixes than ``ssd``, ``ssc``, ``ssv`` (and ``osp``) is
    "No such node (ssd:SystemStructureDescription)" to libcosim. The model keeps no prefix; wcfmi's writer
    always writes these, so the checks hold for what it writes.
    """
    file = system.file or system.variant
    outer = [c for c in system.connections if c.start_element is None or c.end_element is None]
    found = [Problem(file, c.line, "libcosim refuses connections to system connectors") for c in outer]
    if not system.elements:
        found.append(Problem(file, system.line, "libcosim needs at least one component (ssd:Elements)"))
    found += [Problem(file, c.line, "libcosim takes the start as the output: write this connection output first")
              for c in system.connections
              if c not in outer and _kind(system, c.start_element, c.start_connector) == "input"]
    found += [Problem(file, b.line, "libcosim ignores system-level parameter bindings: bind at component level")
              for b in system.parameter_bindings]
    for component in system.elements:
        found += _libcosim_component(component, file, (fmus or {}).get(component.name))
    found += _libcosim_experiment(system, file)
    if fmus:
        found += [Problem(file, c.line, f"libcosim drops Enumeration variables: the connection to "
                                        f"{element}.{name} fails to load")
                  for c in system.connections if c not in outer
                  for element, name in ((c.start_element, c.start_connector), (c.end_element, c.end_connector))
                  if _fmu_type(fmus, element, name) == "Enumeration"]
    return found


def _libcosim_component(component: Component, file: str, fmu: FmuInterface | None) -> list[Problem]:
    where = f"connector {component.name}.{{}}"
    found = [Problem(file, c.line, f"libcosim needs the type of {where.format(c.name)} (ssc:Real, ssc:Integer, "
                                   "ssc:Boolean or ssc:String)") for c in component.connectors if c.type is None]
    found += [Problem(file, c.line, f"libcosim aborts on Enumeration connectors ({where.format(c.name)}): "
                                    "leave the variable unconnected")
              for c in component.connectors if c.type == "Enumeration"]
    found += [Problem(file, b.line, f"libcosim applies only the first parameter binding of {component.name!r}")
              for b in component.parameter_bindings[1:]]
    found += [Problem(file, b.line, f"libcosim ignores the binding's prefix {b.prefix!r} of {component.name!r}: "
                                    "write the full variable names")
              for b in component.parameter_bindings if b.prefix]
    for binding in component.parameter_bindings:
        parameters = binding.parameter_set.parameters
        where_set = binding.parameter_set.file or file
        found += [Problem(where_set, p.line, f"libcosim aborts on Enumeration values ({component.name}.{p.name}): "
                                             "bind it as the Integer of its item")
                  for p in parameters if p.type == "Enumeration"]
    if fmu is not None and component.parameter_bindings:
        first = component.parameter_bindings[0].parameter_set
        found += [Problem(first.file or file, p.line,
                          f"libcosim drops Enumeration variables: {component.name}.{p.name} keeps the FMU's "
                          "start value")
                  for p in first.parameters if p.name in fmu.variables and fmu.variables[p.name].type == "Enumeration"]
    return found


def _libcosim_experiment(system: System, file: str) -> list[Problem]:
    experiment = system.default_experiment
    if experiment is None or experiment.step_size is None:
        return [Problem(file, system.line, "libcosim needs a step size (or one given to from_ssp_file)")]
    return [Problem(file, a.line, "libcosim reads a com.opensimulationplatform annotation of the DefaultExperiment "
                                  "as osp:Algorithm/osp:FixedStepAlgorithm only (it refuses this one)")
            for a in experiment.annotations if a.type == OSP_TYPE]


def _fmu_type(fmus: Mapping[str, FmuInterface], element: str | None, name: str) -> str | None:
    fmu = None if element is None else fmus.get(element)
    variable = None if fmu is None else fmu.variables.get(name)
    return None if variable is None else variable.type


_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
OMSIMULATOR_PATH_ELEMENTS = frozenset({"model"})
"""Names that OMSimulator 3.0's path resolution takes for a path element: a parameter named ``model`` makes it
look for ``model.root.<component>.`` and crash."""
_OMS_KINDS = ("input", "output", "parameter", "calculatedParameter")
_OMS_VALUES = ("Real", "Integer", "Boolean")


def omsimulator_problems(system: System) -> list[Problem]:
    """Return what OMSimulator 3.0 would refuse or abort on in a valid ``system``.

    On top of :func:`check_system` (connection directions, one driver per input, units), which
    ``System::addConnection`` also enforces ("Causality mismatch", "is already connected", "Unit mismatch"),
    the rules, from OMSimulator's ``src/OMSimulatorLib`` (the 3.0 the issue ran, and the sources read):

    - names must be identifiers (``[A-Za-z_][A-Za-z0-9_]*``: the SSD's, the system's, every component's,
      connector's and bound parameter's): ``ComRef::isValidIdent`` in ``ComponentFMUCS::NewComponent``,
      ``SystemWC::NewSystem`` and ``Model::addSystem``;
    - no parameter or connector named like a path element (:data:`OMSIMULATOR_PATH_ELEMENTS`);
    - a component holds only ``ssd:Connectors``, ``ssd:ElementGeometry`` and ``ssd:ParameterBindings``: any
      ``ssd:Annotations`` there is "Wrong xml schema detected", and the component is dropped, which ends in
      the ``std::logic_error`` abort the issue met (``ComponentFMUCS.cpp``, ``NewComponent(const
      pugi::xml_node&, ...)``, the same in ``ComponentFMUME.cpp``); wcfmi's own annotations go in the
      system's ``ssd:Annotations`` instead;
    - a connector needs its type (``Connector::getTypeString``: "Failed to import ssd:Connector:type
      Version-1.0"); the 3.0 importer takes Real, Integer, Boolean and Enumeration connectors of kinds input,
      output, parameter and calculatedParameter (``Connector::NewConnector``): a String connector is "Failed
      to import connector ... with type String" and aborts the load (the Connector.cpp read here adds String:
      a later version may take it); Binary (a TODO there; wcfmi neither reads nor writes it) and ``inout``
      are refused in every version read;
    - an Enumeration connector is imported (its type looked up in ``ssd:Enumerations``, ``ComponentFMUCS.cpp``),
      but ``SystemWC::updateInputs`` of the versions without its Enumeration case moves Real, Integer and
      Boolean values only (``logError_InternalError`` at the first step): leave selectors unconnected and
      bind them;
    - the two ends of a connection have one type, or Integer and Enumeration (``System::addConnection``:
      "Type mismatch in connection");
    - a binding's ``prefix`` is ignored (``Values::importFromSnapshot`` reads ``source``, ``ParameterValues``
      and ``ParameterMapping`` only): names are taken as written;
    - a parameter value is Real, Integer or Boolean (``Values::importStartValuesHelper``: "Unknown
      ParameterBinding-type"; 3.0 binds no String, later sources do): bind an Enumeration as the Integer of
      its item's value, which it sets, as its ``Variable`` counts an Enumeration as an Integer;
    - the system is typed from its first ``ssc:Annotation``, which must be ``org.openmodelica`` with an
      ``oms:FixedStepMaster`` (``Model::getSystemType``, and ``System::importFromSnapshot`` reads no other
      annotation of the system): the writer puts it first when the system has a step size. The SSD's own
      top level may hold only ``ssd:System``, ``ssd:Units``, ``ssd:Enumerations`` and
      ``ssd:DefaultExperiment`` (``Model::importFromSnapshot``: "wrong xml schema detected"); the reader
      keeps no top-level annotation, so the writer writes none.
    """
    file = system.file or system.variant
    named: list[tuple[str, int | None, str]] = [("SSD", system.line, system.variant_name), ("system", system.line,
                                                                                          system.name)]
    connectors = _connectors_of(system)
    named += [("component", c.line, c.name) for c in system.elements]
    named += [(what, c.line, c.name) for what, c in connectors]
    found = [Problem(file, line, f"OMSimulator needs identifiers: {what} name {name!r} is not one")
             for what, line, name in named if not _IDENTIFIER.fullmatch(name)]
    found += [Problem(file, line, f"OMSimulator takes {what} name {name!r} for a path element: rename it")
              for what, line, name in named if name in OMSIMULATOR_PATH_ELEMENTS and "connector" in what]
    found += [Problem(file, a.line, f"OMSimulator aborts on annotations inside a component ({c.name!r}, type "
                                    f"{a.type!r}): it takes only Connectors, ElementGeometry and ParameterBindings "
                                    "there; put the annotation in the system's ssd:Annotations")
              for c in system.elements for a in c.annotations]
    found += [Problem(file, c.line, message) for what, c in connectors
              if (message := _oms_connector(what, c)) is not None]
    found += _oms_connection_types(system, file)
    if system.default_experiment is None or system.default_experiment.step_size is None:
        found.append(Problem(file, system.line, "OMSimulator types the system from the oms:FixedStepMaster of its "
                                                "first annotation: give the system a step size"))
    for binding in _all_bindings(system):
        found += _oms_binding(binding, file)
    return found


def _connectors_of(system: System) -> list[tuple[str, Connector]]:
    """Every connector with what it is, for messages: the system's own, then each component's."""
    return [*(("system connector", c) for c in system.connectors),
            *((f"connector of {e.name!r}", c) for e in system.elements for c in e.connectors)]


def _oms_connector(what: str, connector: Connector) -> str | None:
    named = f"{what} {connector.name!r}"
    if connector.kind not in _OMS_KINDS:
        return f"OMSimulator imports no {connector.kind} connector ({named})"
    if connector.type is None:
        return f"OMSimulator needs the type of {named} (ssc:Real, ssc:Integer or ssc:Boolean)"
    if connector.type == "String":
        return f"OMSimulator 3.0 imports no String connector ({named}): leave the variable unconnected"
    if connector.type == "Enumeration":
        return (f"OMSimulator moves Enumeration values ({named}) only where SystemWC::updateInputs has that case "
                "(older versions fail the first step): leave selectors unconnected and bind them as Integer")
    return None


def _oms_connection_types(system: System, file: str) -> list[Problem]:
    found = []
    for connection in system.connections:
        types = {_declared_type(system, connection.start_element, connection.start_connector),
                 _declared_type(system, connection.end_element, connection.end_connector)}
        if None not in types and len(types) == 2 and types != {"Integer", "Enumeration"}:
            found.append(Problem(file, connection.line, "OMSimulator refuses a connection between types "
                                                        f"{' and '.join(sorted(str(t) for t in types))}"))
    return found


def _declared_type(system: System, element: str | None, name: str) -> str | None:
    owner = system if element is None else system.component(element)
    connector = None if owner is None else owner.connector(name)
    return None if connector is None else connector.type


def _oms_binding(binding: ParameterBinding, file: str) -> list[Problem]:
    where = binding.parameter_set.file or file
    found = [Problem(file, binding.line, f"OMSimulator ignores the binding's prefix {binding.prefix!r}: write the "
                                         "full variable names")] if binding.prefix else []
    for parameter in binding.parameter_set.parameters:
        if not _IDENTIFIER.fullmatch(parameter.name):
            found.append(Problem(where, parameter.line, f"OMSimulator needs identifiers: parameter name "
                                                        f"{parameter.name!r} is not one"))
        if parameter.name in OMSIMULATOR_PATH_ELEMENTS:
            found.append(Problem(where, parameter.line, f"OMSimulator takes parameter name {parameter.name!r} "
                                                        "for a path element: rename it"))
        if parameter.type not in _OMS_VALUES:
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
        element = re.fullmatch(r"(.+)\[\d+(,\d+)*\]", connector.name)  # one value of an FMI 3.0 array
        variable = fmu.variables.get(connector.name) or (fmu.variables.get(element[1]) if element else None)
        where = f"connector {connector.name!r} of component {component.name!r}"
        if variable is None:
            found.append(Problem(file, connector.line, f"{where}: {fmu.source} has no variable {connector.name!r}"))
            continue
        messages = []
        if variable.causality != connector.kind:
            messages.append(f"declared {connector.kind} but the FMU's variable is {variable.causality}")
        if connector.type is not None and connector.type not in (variable.type, family(variable.type)):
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
    if parameter.type not in (variable.type, family(variable.type)) and (parameter.type, variable.type) != (
            "Integer", "Enumeration"):
        # An Integer sets an Enumeration to its item's value: the binding that libcosim and OMSimulator read.
        # SSP 1.0 has no FMI 3.0 types: a Real sets a Float64 or Float32, an Integer any Int (wcfmi.results.family).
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
