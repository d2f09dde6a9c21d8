"""What pythonfmu 0.7.0 leaves out of ``modelDescription.xml``, and the variable table it is written from.

pythonfmu writes neither units nor ``<UnitDefinitions>``, no ``initial`` on outputs, a random GUID (uuid1) and
the build time, and 16 significant digits for Real start values (not enough to round-trip every double). The
functions here complete and fix the tree that :meth:`pythonfmu.Fmi2Slave.to_xml` produces, from one table of
:class:`Variable` rows, so that two builds give the same file and ``fmpy validate`` has nothing to report.

Only the standard library is imported: this module travels inside every FMU.
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Iterable, Sequence
from datetime import datetime, timezone
from typing import NamedTuple
from xml.etree.ElementTree import Element, SubElement

from wcfmi.errors import FmuError, ParameterError
from wcfmi.units import DISPLAY_UNITS, UNITS, BaseUnit

GUID_NAMESPACE = uuid.UUID("6f1c1d2e-3b47-5a8e-9c0d-2e5f7a1b4c63")
"""Namespace of the FMU GUIDs: ``uuid5(GUID_NAMESPACE, f"{model_name} {version}")``."""

GENERATION_DATE = "2026-01-01T00:00:00Z"
"""Generation date written into every model description (``SOURCE_DATE_EPOCH`` overrides it when set)."""

VARIABLE_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
CAUSALITIES = ("parameter", "input", "output")

Value = float | int | bool | str


class Variable(NamedTuple):
    """One FMU variable, declared once: everything the model description says about it.

    ``variability`` and ``initial`` follow from causality and type (:meth:`attributes`); ``min``/``max`` are
    the inclusive FMI bounds (a strict bound of the model, such as ``> 0``, is written as its limit and
    enforced when initialization ends). An ``Enumeration`` names its ``items``, whose values are 1, 2, ...
    in that order; its start is such a value. pythonfmu has no Enumeration: the slave registers it as an
    Integer and :func:`complete` writes it as the Enumeration of a type named after the variable.
    """

    name: str
    causality: str
    type: str
    unit: str | None
    description: str
    start: Value
    min: float | None = None
    max: float | None = None
    display_unit: str | None = None
    items: tuple[str, ...] = ()

    @property
    def variability(self) -> str:
        """``fixed`` for parameters, ``continuous`` for Real inputs/outputs, ``discrete`` otherwise."""
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"

    @property
    def initial(self) -> str | None:
        """``exact`` for parameters and outputs (their start is the value after initialization); none for inputs."""
        return None if self.causality == "input" else "exact"


def guid(model_name: str, version: str) -> uuid.UUID:
    """Deterministic GUID of an FMU: the same name and version give the same GUID on every build."""
    return uuid.uuid5(GUID_NAMESPACE, f"{model_name} {version}")


def generation_date() -> str:
    """The fixed generation date, or ``SOURCE_DATE_EPOCH`` (reproducible-builds convention) when it is set."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is None or not epoch.strip().isdigit():
        return GENERATION_DATE
    return datetime.fromtimestamp(int(epoch), tz=timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def format_value(value: Value, type_name: str) -> str:
    """A start/min/max attribute: the shortest text that reads back to the same double (``repr``)."""
    if type_name == "Boolean":
        return "true" if value else "false"
    if type_name in ("Integer", "Enumeration"):
        return str(int(value))
    if type_name == "Real":
        number = float(value)
        if not math.isfinite(number):
            raise FmuError(f"a Real start or bound must be finite, got {number!r}")
        return repr(number)
    return str(value)


def default_display_unit(unit: str | None) -> str | None:
    """Display unit of a variable with this unit unless the FMU says otherwise: ``deg`` for angles."""
    return "deg" if unit == "rad" else None


def unit_definitions(units: Iterable[str]) -> Element:
    """``<UnitDefinitions>`` for ``units`` (sorted), with base-unit exponents and display units of wcfmi.units."""
    root = Element("UnitDefinitions")
    for name in sorted(set(units)):
        base: BaseUnit = UNITS[name]
        unit = Element("Unit", {"name": name})
        unit.append(Element("BaseUnit", {k: str(v) for k, v in base._asdict().items() if v != 0}))
        for display in DISPLAY_UNITS.get(name, ()):
            attrib = {"name": display.name, "factor": repr(display.factor)}
            if display.offset != 0.0:
                attrib["offset"] = repr(display.offset)
            unit.append(Element("DisplayUnit", attrib))
        root.append(unit)
    return root


def item_name(var: Variable, value: int, where: str) -> str:
    """The name of the item of value ``value`` of an Enumeration variable (``where`` names it in an error).

    Raises
    ------
    ParameterError
        ``value`` is no item's (the message lists them, as the native FMUs word it).
    """
    if not 1 <= value <= len(var.items):
        items = ", ".join(f"{k} ({item})" for k, item in enumerate(var.items, 1))
        raise ParameterError(f"{where} = {value!r}: must be one of {items} ({var.description})")
    return var.items[value - 1]


def type_definitions(table: Sequence[Variable]) -> Element:
    """``<TypeDefinitions>``: an enumeration type per Enumeration variable, named after it, items from 1."""
    root = Element("TypeDefinitions")
    for var in table:
        if var.type == "Enumeration":
            simple = SubElement(root, "SimpleType", {"name": var.name})
            enumeration = SubElement(simple, "Enumeration")
            for value, item in enumerate(var.items, 1):
                SubElement(enumeration, "Item", {"name": item, "value": str(value)})
    return root


def complete(root: Element, table: Sequence[Variable]) -> Element:
    """Complete pythonfmu's model description in place: date, units, types, starts, bounds, initial, dependencies.

    ``table`` lists the variables in value-reference order (the order pythonfmu registered them in); an
    Enumeration, registered as an Integer, becomes ``<Enumeration declaredType=...>``.
    """
    root.set("generationDateAndTime", generation_date())
    scalars = root.findall("ModelVariables/ScalarVariable")
    if [s.get("name") for s in scalars] != [v.name for v in table]:
        raise FmuError("model description and variable table disagree on the variables or their order")
    for element, var in zip(scalars, table, strict=True):
        for key in ("variability", "initial"):
            element.attrib.pop(key, None)
        element.set("variability", var.variability)
        if var.initial is not None:
            element.set("initial", var.initial)
        registered = "Integer" if var.type == "Enumeration" else var.type
        typed = element.find(registered)
        if typed is None:
            raise FmuError(f"variable {var.name}: no <{registered}> element in the model description")
        typed.attrib.clear()
        if var.type == "Enumeration":
            typed.tag = "Enumeration"
            typed.set("declaredType", var.name)
        if var.unit is not None and var.type == "Real":
            typed.set("unit", var.unit)
            if var.display_unit is not None:
                typed.set("displayUnit", var.display_unit)
        if var.min is not None:
            typed.set("min", format_value(var.min, var.type))
        if var.max is not None:
            typed.set("max", format_value(var.max, var.type))
        typed.set("start", format_value(var.start, var.type))
    units = [v.unit for v in table if v.unit is not None and v.type == "Real"]
    position = list(root).index(_first(root, "CoSimulation")) + 1
    if units:
        root.insert(position, unit_definitions(units))
        position += 1
    if any(v.type == "Enumeration" for v in table):
        root.insert(position, type_definitions(table))
    for unknown in root.findall("ModelStructure/Outputs/Unknown"):
        # Outputs are computed by doStep from the inputs held over the step: none depends on an input at the
        # same communication point (no direct feedthrough), which lets masters order the exchange freely.
        unknown.set("dependencies", "")
    return root


def _first(root: Element, tag: str) -> Element:
    element = root.find(tag)
    if element is None:
        raise FmuError(f"model description has no <{tag}>")
    return element
