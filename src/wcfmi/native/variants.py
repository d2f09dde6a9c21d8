"""The native FMUs beside FMI 2.0 co-simulation: Model Exchange, and FMI 3.0, from the same variable table.

A native FMU is built in one of three variants (:data:`VARIANTS`), each from the FMI 2.0 co-simulation model
description of :mod:`wcfmi.native.build` (the Python FMU's) and its one variable table:

- ``fmi2``: FMI 2.0 co-simulation, ``<out>/<Name>.fmu`` (as before);
- ``fmi2-me``: FMI 2.0 co-simulation and Model Exchange, ``<out>/me/<Name>.fmu``, for a kernel whose model is
  continuous (its ``derivatives``: Wheelchair, CasterEstimator): the kernel's continuous states ``state.<field>``,
  their derivatives ``der(state.<field>)`` and its event indicators ``indicator[k]`` added as local variables
  after the Python FMU's, with ``<ModelExchange>``, ``<Derivatives>`` and ``<InitialUnknowns>``;
- ``fmi3``: FMI 3.0, ``<out>/fmi3/<Name>.fmu``: co-simulation, and Model Exchange where the kernel has it, the FMI
  2.0 description translated (Float64, Int32, Enumeration, Boolean and String variables with their units, ranges
  and starts, the GUID as instantiation token, ``<Output>``, ``<ContinuousStateDerivative>``, ``<EventIndicator>``
  and ``<InitialUnknown>`` by value reference, the independent variable ``time`` added last) and
  ``sources/buildDescription.xml`` in place of ``<SourceFiles>``.

The binaries of every variant are the same wrapper: ``fmi3_wrapper.c`` includes ``fmi2_wrapper.c``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

from wcfmi.errors import NativeBuildError
from wcfmi.native.layout import Layout


@dataclass(frozen=True)
class Variant:
    """One kind of native FMU: its FMI version, whether it has Model Exchange, where it is written."""

    name: str
    standard: str
    """The FMI version, ``"2.0"`` or ``"3.0"``."""
    model_exchange: bool
    """Model Exchange besides co-simulation (``fmi3``: where the kernel has it)."""
    folder: str
    """The sub-folder of the output folder ("" for the FMI 2.0 co-simulation FMU)."""
    wrapper: str
    """The C file of the entry points (``fmi3_wrapper.c`` includes ``fmi2_wrapper.c``)."""

    def kinds(self, continuous: bool) -> str:
        """What an FMU of this variant runs as: ``CS`` or ``CS+ME``."""
        return "CS+ME" if continuous and (self.model_exchange or self.standard == "3.0") else "CS"


VARIANTS = {v.name: v for v in (Variant("fmi2", "2.0", False, "", "fmi2_wrapper.c"),
                                 Variant("fmi2-me", "2.0", True, "me", "fmi2_wrapper.c"),
                                 Variant("fmi3", "3.0", False, "fmi3", "fmi3_wrapper.c"))}
"""Every variant by name; ``fmi2-me`` only for a kernel whose model is continuous."""


@dataclass(frozen=True)
class Local:
    """A variable of Model Exchange that the Python FMU has not: a state, a derivative or an event indicator."""

    name: str
    kind: str
    """The wrapper's causality: ``WC_STATE``, ``WC_DERIVATIVE``, ``WC_INDICATOR`` or ``WC_INDEPENDENT`` (time)."""
    field: int
    """Index among the kernel's continuous states or event indicators (-1: time)."""
    description: str
    unit: str | None


def locals_of(layout: Layout, n_continuous: int, n_indicators: int) -> list[Local]:
    """The states, derivatives and event indicators of a continuous kernel, in value-reference order.

    A state's unit is that of the output of its name, if any (the wheelchair's ``v`` is in m/s).
    """
    if n_continuous > len(layout.state):
        raise NativeBuildError(f"{layout.name}: the kernel has {n_continuous} continuous states, its state "
                               f"{len(layout.state)} fields")
    units = {v.name: v.unit for v in layout.outputs}
    states = layout.state[:n_continuous]
    return [*(Local(f"state.{s}", "WC_STATE", k, f"continuous state {s} of the kernel", units.get(s))
              for k, s in enumerate(states)),
            *(Local(f"der(state.{s})", "WC_DERIVATIVE", k, f"time derivative of state.{s}", None)
              for k, s in enumerate(states)),
            *(Local(f"indicator[{k + 1}]", "WC_INDICATOR", k, f"event indicator {k + 1} (models.md: a sign or a "
                    "wrap of the model changes where it crosses 0)", None) for k in range(n_indicators))]


TIME = Local("time", "WC_INDEPENDENT", -1, "simulation time", None)
"""The independent variable, which FMI 3.0 declares (last, so that every other value reference stays)."""


def add_locals(root: Element, extra: Sequence[Local]) -> dict[str, int]:
    """Append the ``extra`` variables to an FMI 2.0 description; their indices (from 1) by name."""
    variables = root.find("ModelVariables")
    if variables is None:
        raise NativeBuildError(f"{root.get('modelName')}: no <ModelVariables>")
    first = len(variables.findall("ScalarVariable"))
    index = {local.name: first + k + 1 for k, local in enumerate(extra)}
    for k, local in enumerate(extra):
        attrib = ({"causality": "independent", "variability": "continuous"} if local.kind == "WC_INDEPENDENT"
                  else {"causality": "local", "variability": "continuous", "initial": "calculated"})
        element = SubElement(variables, "ScalarVariable", {
            "name": local.name, "valueReference": str(first + k), "description": local.description, **attrib})
        real = SubElement(element, "Real")
        if local.unit:
            real.set("unit", local.unit)
        if local.kind == "WC_DERIVATIVE":
            real.set("derivative", str(index[local.name[len("der("):-1]]))
    return index


def add_model_exchange(root: Element, extra: Sequence[Local], n_indicators: int, sources: Sequence[str]) -> None:
    """Make an FMI 2.0 co-simulation description (in place) also one of Model Exchange.

    The ``extra`` locals (:func:`locals_of`) are appended to its variables. The outputs lose their empty
    dependencies (co-simulation's "none at the same instant"): in Model Exchange an output follows the states and,
    for the caster's rolling speeds, the inputs.
    """
    cosim = root.find("CoSimulation")
    structure = root.find("ModelStructure")
    if cosim is None or structure is None:
        raise NativeBuildError(f"{root.get('modelName')}: no <CoSimulation> or <ModelStructure>")
    me = Element("ModelExchange", {"modelIdentifier": cosim.get("modelIdentifier", ""),
                                   "needsExecutionTool": "false", "completedIntegratorStepNotNeeded": "true",
                                   "canBeInstantiatedOnlyOncePerProcess": "false",
                                   "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"})
    files = SubElement(me, "SourceFiles")
    for source in sources:
        SubElement(files, "File", {"name": source})
    root.insert(list(root).index(cosim), me)
    root.set("numberOfEventIndicators", str(n_indicators))
    index = add_locals(root, extra)
    for unknown in structure.findall("Outputs/Unknown"):
        unknown.attrib.pop("dependencies", None)
    derivatives = Element("Derivatives")
    for local in extra:
        if local.kind == "WC_DERIVATIVE":
            SubElement(derivatives, "Unknown", {"index": str(index[local.name])})
    initial = Element("InitialUnknowns")
    for local in extra:
        if local.kind in ("WC_STATE", "WC_DERIVATIVE"):
            SubElement(initial, "Unknown", {"index": str(index[local.name])})
    position = [child.tag for child in structure].index("Outputs") + 1 if structure.find("Outputs") is not None else 0
    structure.insert(position, derivatives)
    structure.insert(position + 1, initial)


# --- FMI 3.0: the FMI 2.0 description translated ----------------------------------------------------------------

_ROOT_KEPT = ("modelName", "description", "author", "version", "copyright", "license", "generationTool",
              "generationDateAndTime", "variableNamingConvention")
_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
          "Enumeration": "Enumeration"}
_TYPED_KEPT = ("declaredType", "quantity", "unit", "displayUnit", "relativeQuantity", "min", "max", "nominal",
               "unbounded", "start")


def fmi3_description(root2: Element) -> Element:
    """The FMI 3.0 model description of the FMI 2.0 one ``root2`` (co-simulation, and Model Exchange if it has it).

    Every variable keeps its name, value reference, causality, variability, initial, description, unit, range and
    start; a derivative refers to its state by value reference; the GUID becomes the instantiation token.
    """
    name = root2.get("modelName", "")
    root = Element("fmiModelDescription", {"fmiVersion": "3.0"})
    for key in _ROOT_KEPT:
        if root2.get(key) is not None:
            root.set(key, root2.get(key, ""))
    root.set("instantiationToken", root2.get("guid", ""))
    me, cosim = root2.find("ModelExchange"), root2.find("CoSimulation")
    if cosim is None:
        raise NativeBuildError(f"{name}: the FMI 2.0 description has no <CoSimulation>")
    states = {"canGetAndSetFMUState": "true", "canSerializeFMUState": "true"}
    if me is not None:
        SubElement(root, "ModelExchange", {"modelIdentifier": me.get("modelIdentifier", name),
                                           "needsExecutionTool": "false", "needsCompletedIntegratorStep": "false",
                                           "canBeInstantiatedOnlyOncePerProcess": "false", **states})
    SubElement(root, "CoSimulation", {"modelIdentifier": cosim.get("modelIdentifier", name),
                                      "needsExecutionTool": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
                                      **states, "canHandleVariableCommunicationStepSize": "true",
                                      "hasEventMode": "false"})
    units = root2.find("UnitDefinitions")
    if units is not None:
        root.append(units)
    _type_definitions(root, root2.find("TypeDefinitions"))
    for tag in ("LogCategories", "DefaultExperiment"):
        element = root2.find(tag)
        if element is not None:
            root.append(element)
    scalars = root2.findall("ModelVariables/ScalarVariable")
    vrs = [int(s.get("valueReference", "-1")) for s in scalars]
    variables = SubElement(root, "ModelVariables")
    for scalar in scalars:
        variables.append(_variable(scalar, vrs))
    structure = SubElement(root, "ModelStructure")
    for tag, group in (("Output", "Outputs"), ("ContinuousStateDerivative", "Derivatives")):
        for unknown in root2.findall(f"ModelStructure/{group}/Unknown"):
            structure.append(_unknown(tag, unknown, vrs))
    for unknown in root2.findall("ModelStructure/InitialUnknowns/Unknown"):
        structure.append(_unknown("InitialUnknown", unknown, vrs))
    for scalar in scalars:
        if scalar.get("name", "").startswith("indicator["):
            SubElement(structure, "EventIndicator", {"valueReference": scalar.get("valueReference", "")})
    return root


def _type_definitions(root: Element, types: Element | None) -> None:
    """FMI 2.0's ``<SimpleType><Enumeration>`` as FMI 3.0's ``<EnumerationType>`` (the only types wcfmi declares)."""
    if types is None:
        return
    out = SubElement(root, "TypeDefinitions")
    for simple in types.findall("SimpleType"):
        enumeration = simple.find("Enumeration")
        if enumeration is None:
            raise NativeBuildError(f"type {simple.get('name')}: only enumeration types are translated to FMI 3.0")
        typed = SubElement(out, "EnumerationType", {"name": simple.get("name", "")})
        for item in enumeration.findall("Item"):
            typed.append(item)


def _variable(scalar: Element, vrs: Sequence[int]) -> Element:
    """One FMI 2.0 ``<ScalarVariable>`` as the FMI 3.0 variable of its type."""
    typed2 = next(iter(scalar))
    if typed2.tag not in _TYPES:
        raise NativeBuildError(f"variable {scalar.get('name')}: no FMI 3.0 type for <{typed2.tag}>")
    element = Element(_TYPES[typed2.tag])
    for key in ("name", "valueReference", "description", "causality", "variability", "initial"):
        if scalar.get(key) is not None:
            element.set(key, scalar.get(key, ""))
    for key in _TYPED_KEPT:
        if typed2.get(key) is not None and not (typed2.tag == "String" and key == "start"):
            element.set(key, typed2.get(key, ""))
    if typed2.get("derivative") is not None:
        element.set("derivative", str(vrs[int(typed2.get("derivative", "0")) - 1]))
    if typed2.tag == "String" and typed2.get("start") is not None:
        SubElement(element, "Start", {"value": typed2.get("start", "")})
    return element


def _unknown(tag: str, unknown: Element, vrs: Sequence[int]) -> Element:
    """An FMI 2.0 ``<Unknown index=...>`` as FMI 3.0's ``<tag valueReference=...>``, its dependencies too."""
    element = Element(tag, {"valueReference": str(vrs[int(unknown.get("index", "0")) - 1])})
    if unknown.get("dependencies") is not None:
        element.set("dependencies", " ".join(str(vrs[int(i) - 1]) for i in unknown.get("dependencies", "").split()))
    return element


def build_description(name: str, sources: Sequence[str]) -> bytes:
    """``sources/buildDescription.xml`` of an FMI 3.0 source-code FMU: the C99 files to compile.

    The FMI headers are the importer's.
    """
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', '<fmiBuildDescription fmiVersion="3.0">',
             f'  <BuildConfiguration modelIdentifier="{name}">', '    <SourceFileSet language="C99">',
             *(f'      <SourceFile name="{source}"/>' for source in sources),
             '    </SourceFileSet>', '  </BuildConfiguration>', '</fmiBuildDescription>', '']
    return "\n".join(lines).encode("utf-8")
