"""SSD and SSV documents from the data model, written so that libcosim and OMSimulator can read them too.

- prefixes ``ssd:``, ``ssc:``, ``ssv:`` (libcosim matches them literally), every namespace declared once, on
  the root element (libcosim would take a nested ``xmlns`` for a child element);
- parameter sets where the model puts them: bind at component level for libcosim, which ignores
  system-level bindings and applies only the *first* binding of each component;
- the step size and algorithm in the vendor annotations of :mod:`wcfmi.ssp.vendor`;
- the ``ssc:Unit`` definitions of every unit used, from :data:`wcfmi.units.UNITS` where not given;
- deterministic bytes: no dates, attributes in a fixed order, shortest round-trip floats, and archives with
  sorted entries and fixed timestamps.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Iterable, Mapping
from os import PathLike
from pathlib import Path

from lxml import etree  # type: ignore[import-untyped]  # no stubs in the venv

from wcfmi.errors import Problem, SspError
from wcfmi.ssp.model import (
    Annotation,
    Component,
    Connection,
    Connector,
    DefaultExperiment,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    Unit,
    Value,
    complete_parameter_units,
)
from wcfmi.ssp.package import member_name
from wcfmi.ssp.vendor import experiment_annotations, system_annotations
from wcfmi.ssp.xmlsafe import PREFIXES, q, safe_parser

StrPath = str | PathLike[str]

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_EXPONENTS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
"""The types written: FMI 2.0's, which :mod:`wcfmi.ssp.read` reads back (not SSP's Binary, which it refuses)."""


def ssd_bytes(system: System) -> bytes:
    """Return the SSD document of ``system`` (UTF-8, byte-identical for equal systems).

    Raises
    ------
    KeyError
        A unit is used that is neither in ``system.units`` nor in :data:`wcfmi.units.UNITS`.
    SspError
        A connector or value of a type not in FMI 2.0 (Binary), an Enumeration connector without the name of
        its enumeration type, or an Enumeration value that is not its item's name.
    """
    system = system.with_declared_units()
    root = etree.Element(q("ssd", "SystemStructureDescription"), nsmap=PREFIXES)
    _attributes(root, version="1.0", name=system.variant_name)
    _system(etree.SubElement(root, q("ssd", "System")), system)
    _units(root, "ssd", system.units)
    if system.default_experiment is not None:
        _experiment(etree.SubElement(root, q("ssd", "DefaultExperiment")), system.default_experiment)
    return _serialize(root)


def ssv_bytes(parameter_set: ParameterSet) -> bytes:
    """Return the SSV document of ``parameter_set``, its units completed from :data:`wcfmi.units.UNITS`.

    Raises
    ------
    SspError
        A value of a type not in FMI 2.0 (Binary), or an Enumeration value that is not its item's name (a ``str``).
    """
    root = etree.Element(q("ssv", "ParameterSet"), nsmap=PREFIXES)
    _parameter_set(root, complete_parameter_units(parameter_set))
    return _serialize(root)


def write_ssp(destination: StrPath, systems: Iterable[System], *,
              resources: Mapping[str, StrPath] | None = None) -> Path:
    """Write an SSP package: every system as its ``variant``, every ``.ssv`` it binds, and ``resources``.

    Parameters
    ----------
    destination
        A path ending in ``.ssp`` for an archive (replaced if it exists), else a folder (created; files in it
        are overwritten, others left alone).
    systems
        The variants; one of them should be ``SystemStructure.ssd``.
    resources
        Files to copy in, by package-relative name: typically the FMUs, ``{"resources/Gain.fmu": path}``.

    Returns
    -------
    Path
        ``destination``.

    Raises
    ------
    SspError
        Two variants share a file name, one ``.ssv`` source is bound to different parameter sets, or a name
        would leave the package.
    """
    members = _members(list(systems), {name: Path(path).read_bytes() for name, path in (resources or {}).items()})
    destination = Path(destination)
    if destination.suffix == ".ssp":
        _write_archive(destination, members)
    else:
        for name, data in sorted(members.items()):
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
    return destination


def _members(systems: list[System], resources: dict[str, bytes]) -> dict[str, bytes]:
    """Return package-relative name → contents for every file of the package."""
    problems: list[Problem] = []
    members: dict[str, bytes] = {}

    def add(name: str, data: bytes, origin: str) -> None:
        clean = member_name(name)
        if clean is None:
            problems.append(Problem(origin, None, f"{name!r} must be a relative path inside the package"))
        elif members.get(clean, data) != data:
            problems.append(Problem(origin, None, f"{name!r} is written twice, with different contents"))
        else:
            members[clean] = data

    for name, data in resources.items():
        add(name, data, "resources")
    for system in systems:
        add(system.variant, ssd_bytes(system), system.variant)
        for binding in _bindings(system.with_declared_units()):
            if binding.source is not None:
                add(binding.source, ssv_bytes(binding.parameter_set), system.variant)
    if problems:
        raise SspError(problems)
    return members


def _bindings(system: System) -> list[ParameterBinding]:
    return [*system.parameter_bindings, *(b for c in system.elements for b in c.parameter_bindings)]


def _write_archive(destination: Path, members: Mapping[str, bytes]) -> None:
    destination.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(destination, "w") as archive:
        for name, data in sorted(members.items()):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, data)


def _serialize(root: etree._Element) -> bytes:
    etree.cleanup_namespaces(root)
    return bytes(etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True))


def _attributes(element: etree._Element, **values: str | None) -> None:
    """Set the attributes that are not ``None``, in the order given."""
    for key, value in values.items():
        if value is not None:
            element.set(key, value)


def _system(element: etree._Element, system: System) -> None:
    _attributes(element, name=system.name, description=system.description)
    _connectors(element, system.connectors)
    _bindings_element(element, system.parameter_bindings)
    if system.elements:
        elements = etree.SubElement(element, q("ssd", "Elements"))
        for component in system.elements:
            _component(etree.SubElement(elements, q("ssd", "Component")), component)
    if system.connections:
        connections = etree.SubElement(element, q("ssd", "Connections"))
        for connection in system.connections:
            _connection(etree.SubElement(connections, q("ssd", "Connection")), connection)
    _annotations(element, "ssd", system.annotations, system_annotations(system.default_experiment))


def _component(element: etree._Element, component: Component) -> None:
    _attributes(element, name=component.name, type="application/x-fmu-sharedlibrary", source=component.source,
                implementation=None if component.implementation == "any" else component.implementation,
                description=component.description)
    _connectors(element, component.connectors)
    _bindings_element(element, component.parameter_bindings)
    _annotations(element, "ssd", component.annotations)


def _connectors(parent: etree._Element, connectors: tuple[Connector, ...]) -> None:
    if not connectors:
        return
    container = etree.SubElement(parent, q("ssd", "Connectors"))
    for connector in connectors:
        element = etree.SubElement(container, q("ssd", "Connector"))
        _attributes(element, name=connector.name, kind=connector.kind, description=connector.description)
        if connector.type not in (None, *_TYPES):
            raise SspError([Problem(connector.name, connector.line, f"connector type {connector.type!r}: wcfmi "
                                    f"writes the FMI 2.0 types {', '.join(_TYPES)} (what it reads and runs)")])
        if connector.type == "Enumeration":
            if not connector.enumeration:  # SSP 1.0 requires the enumeration type's name
                raise SspError([Problem(connector.name, connector.line, "an Enumeration connector needs the name of "
                                        "its enumeration type (Connector.enumeration)")])
            _attributes(etree.SubElement(element, q("ssc", "Enumeration")), name=connector.enumeration)
        elif connector.type is not None:
            _attributes(etree.SubElement(element, q("ssc", connector.type)),
                        unit=connector.unit if connector.type == "Real" else None)


def _connection(element: etree._Element, connection: Connection) -> None:
    _attributes(element, startElement=connection.start_element, startConnector=connection.start_connector,
                endElement=connection.end_element, endConnector=connection.end_connector)


def _bindings_element(parent: etree._Element, bindings: tuple[ParameterBinding, ...]) -> None:
    if not bindings:
        return
    container = etree.SubElement(parent, q("ssd", "ParameterBindings"))
    for binding in bindings:
        element = etree.SubElement(container, q("ssd", "ParameterBinding"))
        _attributes(element, source=binding.source, prefix=binding.prefix or None)
        if binding.source is None:
            values = etree.SubElement(element, q("ssd", "ParameterValues"))
            _parameter_set(etree.SubElement(values, q("ssv", "ParameterSet")), binding.parameter_set)


def _parameter_set(element: etree._Element, parameter_set: ParameterSet) -> None:
    _attributes(element, version="1.0", name=parameter_set.name, description=parameter_set.description)
    parameters = etree.SubElement(element, q("ssv", "Parameters"))
    for parameter in parameter_set.parameters:
        _parameter(etree.SubElement(parameters, q("ssv", "Parameter")), parameter)
    _units(element, "ssv", parameter_set.units)


def _parameter(element: etree._Element, parameter: Parameter) -> None:
    if parameter.type not in _TYPES:
        raise SspError([Problem(parameter.name, parameter.line, f"parameter type {parameter.type!r}: wcfmi "
                                f"writes the FMI 2.0 types {', '.join(_TYPES)} (what it reads and runs)")])
    if parameter.type == "Enumeration" and not isinstance(parameter.value, str):  # SSP: the item's name
        raise SspError([Problem(parameter.name, parameter.line, f"an Enumeration value is the name of its item, "
                                f"got {parameter.value!r}; bind the item's value as an Integer instead")])
    element.set("name", parameter.name)
    value = etree.SubElement(element, q("ssv", parameter.type))
    _attributes(value, value=_text(parameter.value), unit=parameter.unit if parameter.type == "Real" else None)


def _units(parent: etree._Element, prefix: str, units: tuple[Unit, ...]) -> None:
    if not units:
        return
    container = etree.SubElement(parent, q(prefix, "Units"))
    for unit in units:
        element = etree.SubElement(container, q("ssc", "Unit"), name=unit.name)
        base = etree.SubElement(element, q("ssc", "BaseUnit"))
        for key in _EXPONENTS:
            exponent = getattr(unit, key)
            if exponent:
                base.set(key, str(exponent))
        _attributes(base, factor=None if unit.factor == 1.0 else _text(unit.factor),
                    offset=None if unit.offset == 0.0 else _text(unit.offset))


def _experiment(element: etree._Element, experiment: DefaultExperiment) -> None:
    _attributes(element, startTime=_text(experiment.start_time),
                stopTime=None if experiment.stop_time is None else _text(experiment.stop_time))
    _annotations(element, "ssd", experiment.annotations, experiment_annotations(experiment))


def _annotations(parent: etree._Element, prefix: str, kept: tuple[Annotation, ...],
                 generated: list[etree._Element] | None = None) -> None:
    if not kept and not generated:
        return
    container = etree.SubElement(parent, q(prefix, "Annotations"))
    for element in generated or []:
        container.append(element)
    for annotation in kept:
        element = etree.SubElement(container, q("ssc", "Annotation"), type=annotation.type)
        if annotation.content:
            element.append(etree.fromstring(annotation.content.encode(), safe_parser()))


def _text(value: Value) -> str:
    """Return ``value`` as XML Schema spells it (``true``, ``INF``, shortest round-trip decimal)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "INF" if value > 0 else "-INF"
        return repr(value)
    return str(value)
