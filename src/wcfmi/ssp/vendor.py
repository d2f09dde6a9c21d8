"""Vendor annotations that carry the master's step size and algorithm, which SSP 1.0 itself leaves out.

Three tools, three places, one step size:

- libcosim (``com.opensimulationplatform``) reads ``osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize`` (s)
  in the DefaultExperiment and truncates ``seconds * 1e9`` to integer nanoseconds, so the decimal written is
  chosen to truncate to exactly the intended count;
- OMSimulator (``org.openmodelica``) reads ``oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster``
  (``description="oms-ma"``, ``stepSize`` in s) in the *system's* annotations;
- the wcfmi master (:data:`WCFMI_TYPE`) reads ``wcfmi:FixedStepMaster`` in the DefaultExperiment: the step
  in integer nanoseconds (its time is an integer step counter) and the algorithm (Gauss-Seidel or Jacobi),
  which neither of the others records.

The reader consumes exactly these forms (so that writing what was read does not duplicate them) and keeps
any other annotation verbatim.

One system annotation of wcfmi's own, ``wcfmi:Substitute component="plant" kind="can-drive"``
(:func:`can_drive_annotation`, :func:`can_drive_components`), puts the CAN drive in that component's place when
the wcfmi master runs the system (``ssp/RealDrive.ssd``); other tools keep the FMU. It names its component from
the system's ``ssd:Annotations`` because OMSimulator aborts on any annotation inside a component and refuses one at
the SSD's top level, while at system level it reads the first annotation only (its own, which the writer puts
first) and ignores the rest (see :func:`wcfmi.ssp.checks.omsimulator_problems`). Another, in the same place,
``wcfmi:Integration component="ball" solver="cvode" relativeTolerance="1e-8" maxStep="0.01"``
(:func:`integration_annotation`, :func:`integration_of`), sets how the wcfmi master integrates a Model Exchange
component (:mod:`wcfmi.master.exchange`); the tolerance and the step are optional.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

from lxml import etree  # type: ignore[import-untyped]  # no stubs in the venv

from wcfmi.ssp.model import Algorithm, Annotation, DefaultExperiment
from wcfmi.ssp.xmlsafe import WCFMI, q, safe_parser

OSP_TYPE = "com.opensimulationplatform"
OMS_TYPE = "org.openmodelica"
WCFMI_TYPE = "org.wcfmi"
"""The annotation type of wcfmi's own annotations (reverse-domain style, as SSP asks; a placeholder name)."""

CAN_DRIVE_KIND = "can-drive"
"""``kind`` of the ``wcfmi:Substitute`` system annotation that puts the CAN drive in a component's place."""

SOLVERS = ("cvode", "euler", "rk4")
"""The solvers of a Model Exchange component (:class:`wcfmi.master.exchange.Integration`)."""
SYSTEM_ANNOTATION_EXPECTED = (
    f'the {WCFMI_TYPE} system annotation must be one <wcfmi:Substitute component="NAME" kind="{CAN_DRIVE_KIND}"/> '
    f'or one <wcfmi:Integration component="NAME" solver="{"|".join(SOLVERS)}" relativeTolerance="R" '
    'maxStep="H"/> (tolerance and step optional, positive) naming a component of the system')

_OMS_MASTER = "oms-ma"
_OMS_ATTRIBUTES = {"description", "stepSize", "absoluteTolerance", "relativeTolerance"}
_ALGORITHMS = ("gauss-seidel", "jacobi")


@dataclass(frozen=True)
class StepSize:
    """A step size found in one vendor annotation: integer nanoseconds, the algorithm if given, where."""

    nanoseconds: int
    vendor: str
    algorithm: Algorithm | None = None
    line: int | None = None


def libcosim_seconds(nanoseconds: int) -> str:
    """Return the shortest decimal that libcosim turns back into exactly ``nanoseconds``.

    libcosim converts with ``duration_cast``, which truncates: ``0.00013`` would become 129 999 ns.

    Examples
    --------
    >>> libcosim_seconds(1_000_000), libcosim_seconds(130_000)
    ('0.001', '0.00013000000000000002')
    """
    seconds = nanoseconds / 1e9
    while int(seconds * 1e9) < nanoseconds:
        seconds = math.nextafter(seconds, math.inf)
    return repr(seconds)


def experiment_annotations(experiment: DefaultExperiment) -> list[etree._Element]:
    """Return the ``ssc:Annotation`` elements for the DefaultExperiment: libcosim's and wcfmi's."""
    nanoseconds = experiment.step_size_ns
    if nanoseconds is None:
        return []
    osp = _annotation(OSP_TYPE)
    algorithm = etree.SubElement(osp, q("osp", "Algorithm"))
    etree.SubElement(algorithm, q("osp", "FixedStepAlgorithm"), baseStepSize=libcosim_seconds(nanoseconds))
    ours = _annotation(WCFMI_TYPE)
    etree.SubElement(ours, q("wcfmi", "FixedStepMaster"),
                     algorithm=experiment.algorithm, stepSizeNanoseconds=str(nanoseconds))
    return [osp, ours]


def system_annotations(experiment: DefaultExperiment | None) -> list[etree._Element]:
    """Return the ``ssc:Annotation`` elements for the system: OMSimulator's fixed-step master."""
    if experiment is None or experiment.step_size_ns is None:
        return []
    oms = _annotation(OMS_TYPE)
    information = etree.SubElement(etree.SubElement(oms, q("oms", "Annotations")), q("oms", "SimulationInformation"))
    etree.SubElement(information, q("oms", "FixedStepMaster"),
                     description=_OMS_MASTER, stepSize=repr(experiment.step_size_ns / 1e9))
    return [oms]


def read_experiment_annotation(annotation: Annotation) -> StepSize | None:
    """Return the step size that a DefaultExperiment annotation carries, if it is libcosim's or wcfmi's."""
    content = _content(annotation)
    if content is None:
        return None
    if annotation.type == OSP_TYPE:
        return _osp_step(content, annotation.line)
    if annotation.type == WCFMI_TYPE:
        return _wcfmi_step(content, annotation.line)
    return None


def read_system_annotation(annotation: Annotation) -> StepSize | None:
    """Return the step size that a system annotation carries, if it is OMSimulator's fixed-step master."""
    content = _content(annotation)
    if annotation.type != OMS_TYPE or content is None or content.tag != q("oms", "Annotations"):
        return None
    information = _only_child(content, q("oms", "SimulationInformation"))
    if information is None or information.attrib:
        return None
    master = _only_child(information, q("oms", "FixedStepMaster"))
    if master is None or set(master.attrib) - _OMS_ATTRIBUTES or master.get("description") != _OMS_MASTER:
        return None
    seconds = _float(master.get("stepSize"))
    return None if seconds is None else StepSize(round(seconds * 1e9), "OMSimulator", line=annotation.line)


def step_size_problems(steps: list[StepSize]) -> list[tuple[int | None, str]]:
    """Return (line, message) for step sizes that are not positive or that disagree between vendors."""
    found = [(s.line, f"{s.vendor} step size is {s.nanoseconds} ns; it must be positive")
             for s in steps if s.nanoseconds <= 0]
    if len({s.nanoseconds for s in steps}) > 1:
        listed = ", ".join(f"{s.vendor} {s.nanoseconds} ns (line {s.line})" for s in steps)
        found.append((steps[0].line, f"the vendor annotations disagree on the step size: {listed}"))
    return found


def can_drive_annotation(component: str) -> Annotation:
    """The system annotation that puts the CAN drive in ``component``'s place (written by ssp/generate.py)."""
    element = etree.Element(q("wcfmi", "Substitute"), nsmap={"wcfmi": WCFMI}, component=component,
                            kind=CAN_DRIVE_KIND)
    return Annotation(WCFMI_TYPE, etree.tostring(element, encoding="unicode"))


def substitute_of(annotation: Annotation) -> str | None:
    """The component that a system annotation puts the CAN drive in place of, or ``None`` if it is no such one."""
    content = _content(annotation) if annotation.type == WCFMI_TYPE else None
    if content is None or content.tag != q("wcfmi", "Substitute") or len(content) or \
            set(content.attrib) != {"component", "kind"} or content.get("kind") != CAN_DRIVE_KIND:
        return None
    return str(content.get("component"))


@dataclass(frozen=True)
class IntegrationSettings:
    """What a ``wcfmi:Integration`` system annotation sets for one Model Exchange component."""

    component: str
    solver: str
    relative_tolerance: float | None = None
    max_step: float | None = None


def integration_annotation(settings: IntegrationSettings) -> Annotation:
    """The system annotation that sets how the wcfmi master integrates a Model Exchange component."""
    attributes = {"component": settings.component, "solver": settings.solver}
    if settings.relative_tolerance is not None:
        attributes["relativeTolerance"] = repr(settings.relative_tolerance)
    if settings.max_step is not None:
        attributes["maxStep"] = repr(settings.max_step)
    element = etree.Element(q("wcfmi", "Integration"), attributes, nsmap={"wcfmi": WCFMI})
    return Annotation(WCFMI_TYPE, etree.tostring(element, encoding="unicode"))


def integration_of(annotation: Annotation) -> IntegrationSettings | None:
    """The settings a system annotation gives a Model Exchange component, or ``None`` if it is no valid such one."""
    content = _content(annotation) if annotation.type == WCFMI_TYPE else None
    if content is None or content.tag != q("wcfmi", "Integration") or len(content) or \
            not {"component", "solver"} <= set(content.attrib) <= {"component", "solver", "relativeTolerance",
                                                                   "maxStep"} or content.get("solver") not in SOLVERS:
        return None
    numbers = [_float(content.get(key)) if key in content.attrib else None
               for key in ("relativeTolerance", "maxStep")]
    if any(x is None or not (math.isfinite(x) and x > 0) for key, x in zip(("relativeTolerance", "maxStep"), numbers,
                                                                         strict=True) if key in content.attrib):
        return None
    return IntegrationSettings(str(content.get("component")), str(content.get("solver")), numbers[0], numbers[1])


def can_drive_components(annotations: Sequence[Annotation]) -> list[str]:
    """The components that a system's annotations put the CAN drive in place of (see :func:`can_drive_annotation`)."""
    return [name for name in map(substitute_of, annotations) if name is not None]


def _annotation(kind: str) -> etree._Element:
    return etree.Element(q("ssc", "Annotation"), type=kind)


def _content(annotation: Annotation) -> etree._Element | None:
    if not annotation.content:
        return None
    try:
        return etree.fromstring(annotation.content.encode(), safe_parser())
    except etree.XMLSyntaxError:
        return None


def _only_child(element: etree._Element, tag: str) -> etree._Element | None:
    children = list(element)
    return children[0] if len(children) == 1 and children[0].tag == tag else None


def _osp_step(content: etree._Element, line: int | None) -> StepSize | None:
    if content.tag != q("osp", "Algorithm") or content.attrib:
        return None
    fixed = _only_child(content, q("osp", "FixedStepAlgorithm"))
    if fixed is None or set(fixed.attrib) != {"baseStepSize"}:
        return None
    seconds = _float(fixed.get("baseStepSize"))
    return None if seconds is None else StepSize(round(seconds * 1e9), "libcosim", line=line)


def _wcfmi_step(content: etree._Element, line: int | None) -> StepSize | None:
    if content.tag != q("wcfmi", "FixedStepMaster") or len(content):
        return None
    algorithm, nanoseconds = content.get("algorithm"), content.get("stepSizeNanoseconds", "")
    if algorithm not in _ALGORITHMS or not nanoseconds.lstrip("-").isdigit():
        return None
    return StepSize(int(nanoseconds), "wcfmi", cast(Algorithm, algorithm), line)


def _float(text: str | None) -> float | None:
    try:
        return None if text is None else float(text)
    except ValueError:
        return None
