"""SSD and SSV documents (already parsed and schema-valid) into the data model of :mod:`wcfmi.ssp.model`.

What wcfmi does not run (nested systems, signal dictionaries, parameter mappings, transformations,
``inout`` connectors, non-FMU components) is reported as a problem at its line rather than silently dropped;
Binary connectors and values are read (for FMI 3.0 FMUs: a value as its hex text). Geometry, top-level
metadata and annotations, and connection annotations are dropped: they do not change a simulation. Every type
that :mod:`wcfmi.ssp.write` writes is read back equal: Enumeration connectors with the name of their
enumeration type, ``ssv:Enumeration`` values as their item's name.
"""

from __future__ import annotations

from copy import deepcopy
from typing import cast

from lxml import etree  # type: ignore[import-untyped]  # no stubs in the venv

from wcfmi.errors import Problem, SspError
from wcfmi.ssp.model import (
    Annotation,
    Component,
    Connection,
    Connector,
    ConnectorKind,
    DefaultExperiment,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    Unit,
    Value,
)
from wcfmi.ssp.package import Package, member_name
from wcfmi.ssp.vendor import (
    SUBSTITUTE_EXPECTED,
    WCFMI_TYPE,
    StepSize,
    read_experiment_annotation,
    read_system_annotation,
    step_size_problems,
    substitute_of,
)
from wcfmi.ssp.xmlsafe import parse, q, schema_problems, tag_name

_PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
_FMU_TYPE = "application/x-fmu-sharedlibrary"
_TYPE_TAGS = {q("ssc", name): name for name in ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")}
_VALUE_TAGS = {q("ssv", name): name for name in ("Real", "Integer", "Boolean", "String", "Enumeration", "Binary")}
_WCFMI_EXPECTED = (
    f"the {WCFMI_TYPE} annotation must be one <wcfmi:FixedStepMaster algorithm='gauss-seidel'|'jacobi' "
    "stepSizeNanoseconds='N'/>"
)
_WCFMI_IN_COMPONENT = (
    f"a component's {WCFMI_TYPE} annotation belongs in the system's ssd:Annotations, naming the component "
    "(<wcfmi:Substitute component='NAME' kind='can-drive'/>): OMSimulator aborts on annotations inside a component"
)
_TRANSFORMATIONS = {q("ssc", f"{kind}Transformation") for kind in ("Linear", "BooleanMapping", "IntegerMapping",
                                                                    "EnumerationMapping")}


def read_document(package: Package, name: str) -> tuple[etree._Element | None, list[Problem]]:
    """Read, safely parse and schema-validate the member ``name``; return its root only if it is valid."""
    file = package.file_name(name)
    try:
        data = package.read(name)
    except OSError as err:
        return None, [Problem(file, None, f"cannot be read: {err}")]
    tree, problems = parse(data, file)
    if tree is None:
        return None, problems
    problems = schema_problems(tree, file)
    return (None if problems else tree.getroot()), problems


def read_system(package: Package, variant: str) -> tuple[System | None, list[Problem]]:
    """Read the SSD ``variant`` of ``package`` and the ``.ssv`` files it binds.

    Returns
    -------
    system, problems
        The system (``None`` if the SSD is malformed or not valid SSP 1.0) and every problem found.
    """
    root, problems = read_document(package, variant)
    if root is None:
        return None, problems
    reader = _Reader(package, package.file_name(variant))
    system = reader.document(root, variant)
    return system, problems + reader.problems


class _Reader:
    """Builds model objects from schema-valid elements, collecting problems instead of raising."""

    def __init__(self, package: Package | None, file: str) -> None:
        self.package = package
        self.file = file
        self.problems: list[Problem] = []

    def problem(self, element: etree._Element, message: str) -> None:
        self.problems.append(Problem(self.file, element.sourceline, message))

    def unsupported(self, element: etree._Element, what: str | None = None) -> None:
        self.problem(element, f"{what or tag_name(element)} is not supported by wcfmi")

    def document(self, root: etree._Element, variant: str) -> System:
        element = root.find(q("ssd", "System"))
        if element is None:  # the schema requires one
            raise SspError([Problem(self.file, root.sourceline, "the SSD has no ssd:System element")])
        for dictionaries in element.iterfind(q("ssd", "SignalDictionaries")):
            self.unsupported(dictionaries)
        system_annotations, oms_step = self.system_annotations(element)
        experiment_element = root.find(q("ssd", "DefaultExperiment"))
        experiment = self.default_experiment(experiment_element, oms_step)
        name = element.get("name", "")
        structure_name = root.get("name", "")
        elements = self.elements(element)
        names = {c.name for c in elements}
        self.problems += [Problem(self.file, a.line, SUBSTITUTE_EXPECTED) for a in system_annotations
                          if a.type == WCFMI_TYPE and substitute_of(a) not in names]
        return System(
            name=name,
            elements=elements,
            connectors=self.connectors(element),
            connections=self.connections(element),
            parameter_bindings=self.bindings(element),
            units=self.units(root.find(q("ssd", "Units"))),
            default_experiment=experiment,
            annotations=system_annotations,
            description=element.get("description"),
            variant=variant,
            structure_name=None if structure_name == name else structure_name,
            root=None if self.package is None or self.package.is_archive else self.package.path,
            file=self.file,
            line=element.sourceline,
        )

    def elements(self, system: etree._Element) -> tuple[Component, ...]:
        found = []
        for element in system.iterfind(f"{q('ssd', 'Elements')}/*"):
            if element.tag == q("ssd", "Component"):
                found.append(self.component(element))
            else:
                self.unsupported(element, f"{tag_name(element)} (only FMU components, no nested systems)")
        return tuple(found)

    def component(self, element: etree._Element) -> Component:
        kind = element.get("type", _FMU_TYPE)
        if kind != _FMU_TYPE:
            self.unsupported(element, f"component type {kind!r} (only {_FMU_TYPE})")
        if element.get("implementation", "any") == "ModelExchange":
            self.unsupported(element, "implementation='ModelExchange' (wcfmi runs FMUs in co-simulation)")
        source = element.get("source", "")
        if member_name(source) is None:
            self.problem(element, f"component source {source!r} must be a relative path inside the package")
        annotations = self.annotations(element.find(q("ssd", "Annotations")))
        self.problems += [Problem(self.file, a.line, _WCFMI_IN_COMPONENT) for a in annotations if a.type == WCFMI_TYPE]
        return Component(
            name=element.get("name", ""),
            source=source,
            connectors=self.connectors(element),
            parameter_bindings=self.bindings(element),
            annotations=annotations,
            description=element.get("description"),
            line=element.sourceline,
        )

    def connectors(self, element: etree._Element) -> tuple[Connector, ...]:
        return tuple(self.connector(c) for c in element.iterfind(f"{q('ssd', 'Connectors')}/{q('ssd', 'Connector')}"))

    def connector(self, element: etree._Element) -> Connector:
        kind = element.get("kind", "")
        if kind == "inout":
            self.unsupported(element, "connector kind 'inout'")
        type_name, unit, enumeration = None, None, None
        for child in element:
            if child.tag in _TYPE_TAGS:
                type_name, unit = _TYPE_TAGS[child.tag], child.get("unit")
                if type_name == "Enumeration":
                    enumeration = child.get("name")
        return Connector(
            name=element.get("name", ""),
            kind=cast(ConnectorKind, kind),
            type=type_name,
            unit=unit,
            description=element.get("description"),
            line=element.sourceline,
            enumeration=enumeration,
        )

    def connections(self, system: etree._Element) -> tuple[Connection, ...]:
        found = []
        for element in system.iterfind(f"{q('ssd', 'Connections')}/{q('ssd', 'Connection')}"):
            for child in element:
                if child.tag in _TRANSFORMATIONS:
                    self.unsupported(child, f"{tag_name(child)} on a connection")
            if element.get("suppressUnitConversion") in ("true", "1"):
                self.unsupported(element, "suppressUnitConversion")
            found.append(Connection(
                element.get("startElement"), element.get("startConnector", ""),
                element.get("endElement"), element.get("endConnector", ""),
                line=element.sourceline,
            ))
        return tuple(found)

    def bindings(self, element: etree._Element) -> tuple[ParameterBinding, ...]:
        path = f"{q('ssd', 'ParameterBindings')}/{q('ssd', 'ParameterBinding')}"
        found = (self.binding(b) for b in element.iterfind(path))
        return tuple(b for b in found if b is not None)

    def binding(self, element: etree._Element) -> ParameterBinding | None:
        if element.get("type", _PARAMETER_SET_TYPE) != _PARAMETER_SET_TYPE:
            self.unsupported(element, f"parameter binding type {element.get('type')!r}")
            return None
        if element.get("sourceBase", "SSD") != "SSD":
            self.unsupported(element, "sourceBase='component'")
        if element.find(q("ssd", "ParameterMapping")) is not None:
            self.unsupported(element, "ssd:ParameterMapping")
        source, values = element.get("source"), element.find(q("ssd", "ParameterValues"))
        if (source is None) == (values is None):
            self.problem(element, "a parameter binding needs either a source or inline ssd:ParameterValues, not "
                                  + ("both" if source is not None else "neither"))
            return None
        parameter_set = self.inline_set(values) if values is not None else self.referenced_set(element, str(source))
        if parameter_set is None:
            return None
        return ParameterBinding(parameter_set, source=source, prefix=element.get("prefix", ""),
                                line=element.sourceline)

    def inline_set(self, values: etree._Element) -> ParameterSet | None:
        children = list(values)
        if len(children) != 1 or children[0].tag != q("ssv", "ParameterSet"):
            self.problem(values, "inline ssd:ParameterValues must hold exactly one ssv:ParameterSet")
            return None
        return self.parameter_set(children[0])

    def referenced_set(self, element: etree._Element, source: str) -> ParameterSet | None:
        name = member_name(source)
        if name is None:
            self.problem(element, f"parameter source {source!r} must be a relative path inside the package")
            return None
        if self.package is None:  # only SSDs, which are read from a package, reference .ssv files
            self.problem(element, f"parameter source {source!r}: a parameter file is read only from a package")
            return None
        if not self.package.exists(name):
            self.problem(element, f"parameter source {source!r} does not exist in the package")
            return None
        root, problems = read_document(self.package, name)
        self.problems += problems
        if root is None:
            return None
        if root.tag != q("ssv", "ParameterSet"):
            self.problem(element, f"parameter source {source!r} is a {tag_name(root)}, not an ssv:ParameterSet")
            return None
        reader = _Reader(None, self.package.file_name(name))
        parameter_set = reader.parameter_set(root)
        self.problems += reader.problems
        return parameter_set

    def parameter_set(self, element: etree._Element) -> ParameterSet:
        parameters = element.iterfind(f"{q('ssv', 'Parameters')}/{q('ssv', 'Parameter')}")
        return ParameterSet(
            name=element.get("name", ""),
            parameters=tuple(self.parameter(p) for p in parameters),
            units=self.units(element.find(q("ssv", "Units"))),
            description=element.get("description"),
            file=self.file,
            line=element.sourceline,
        )

    def parameter(self, element: etree._Element) -> Parameter:
        value = next(child for child in element if child.tag in _VALUE_TAGS)  # one is required by the schema
        type_name = _VALUE_TAGS[value.tag]
        return Parameter(
            name=element.get("name", ""),
            value=_value(type_name, value.get("value", "")),
            type=type_name,
            unit=value.get("unit"),
            line=element.sourceline,
        )

    def units(self, element: etree._Element | None) -> tuple[Unit, ...]:
        if element is None:
            return ()
        return tuple(_unit(u, self.file) for u in element.iterfind(q("ssc", "Unit")))

    def annotations(self, element: etree._Element | None) -> tuple[Annotation, ...]:
        if element is None:
            return ()
        return tuple(_annotation(a) for a in element.iterfind(q("ssc", "Annotation")))

    def system_annotations(self, system: etree._Element) -> tuple[tuple[Annotation, ...], StepSize | None]:
        kept, step = [], None
        for annotation in self.annotations(system.find(q("ssd", "Annotations"))):
            found = read_system_annotation(annotation)
            if found is None:
                kept.append(annotation)
            else:
                step = found
        return tuple(kept), step

    def default_experiment(self, element: etree._Element | None, oms_step: StepSize | None) -> DefaultExperiment | None:
        kept, steps = self.experiment_annotations(element)
        steps += [] if oms_step is None else [oms_step]
        if element is None and not steps:
            return None
        self.problems += [Problem(self.file, line, message) for line, message in step_size_problems(steps)]
        stop = None if element is None else element.get("stopTime")
        return DefaultExperiment(
            start_time=0.0 if element is None else float(element.get("startTime", "0")),
            stop_time=None if stop is None else float(stop),
            step_size=steps[0].nanoseconds / 1e9 if steps else None,
            algorithm=next((s.algorithm for s in steps if s.algorithm), "gauss-seidel"),
            annotations=tuple(kept),
            line=None if element is None else element.sourceline,
        )

    def experiment_annotations(self, element: etree._Element | None) -> tuple[list[Annotation], list[StepSize]]:
        """Split the DefaultExperiment's annotations into those kept verbatim and the step sizes read."""
        kept, steps = [], []
        for annotation in () if element is None else self.annotations(element.find(q("ssd", "Annotations"))):
            found = read_experiment_annotation(annotation)
            if found is not None:
                steps.append(found)
            elif annotation.type == WCFMI_TYPE:
                self.problems.append(Problem(self.file, annotation.line, _WCFMI_EXPECTED))
            else:
                kept.append(annotation)
        return kept, steps


def _value(type_name: str, text: str) -> Value:
    """An ``ssv`` value as the model holds it (a String and an Enumeration's item name as the text)."""
    if type_name == "Real":
        return float(text)
    if type_name == "Integer":
        return int(text)
    if type_name == "Boolean":
        return text.strip() in ("true", "1")
    return text


def _unit(element: etree._Element, file: str) -> Unit:
    base = element.find(q("ssc", "BaseUnit"))
    if base is None:  # the schema requires one; a reader without schema check must not crash on it
        raise SspError([Problem(file, element.sourceline, f"unit {element.get('name')!r} has no ssc:BaseUnit")])
    exponents = {key: int(base.get(key, "0")) for key in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")}
    return Unit(
        element.get("name", ""), **exponents,
        factor=float(base.get("factor", "1")), offset=float(base.get("offset", "0")), line=element.sourceline,
    )


def _annotation(element: etree._Element) -> Annotation:
    """Keep the annotation's element verbatim, with only the namespace declarations it uses."""
    children = list(element)
    if not children:
        return Annotation(element.get("type", ""), line=element.sourceline)
    content = deepcopy(children[0])
    content.tail = None
    etree.cleanup_namespaces(content)
    return Annotation(element.get("type", ""), etree.tostring(content, encoding="unicode"), line=element.sourceline)


def parameter_set_of(package: Package, name: str) -> tuple[ParameterSet | None, list[Problem]]:
    """The parameter set of the ``.ssv`` file ``name`` of ``package`` and its problems (None and why if unreadable)."""
    root, problems = read_document(package, name)
    if root is None:
        return None, problems
    reader = _Reader(None, package.file_name(name))
    found = reader.parameter_set(root)
    return found, reader.problems
