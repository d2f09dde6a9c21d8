"""The data model of an SSP system: frozen dataclasses that mirror SSD and SSV 1.0, and nothing of the runtime.

Every object read from a file remembers the line it came from (``line``, left out of comparisons), so that a
semantic problem found later can still name its file and line.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from wcfmi.errors import Problem, SspError
from wcfmi.ssp.package import member_name
from wcfmi.units import UNITS, check_unit

DEFAULT_VARIANT = "SystemStructure.ssd"
"""The SSD that SSP 1.0 requires at the root of every package, and the variant read when none is named."""

ConnectorKind = Literal["input", "output", "parameter", "calculatedParameter", "inout"]
Algorithm = Literal["gauss-seidel", "jacobi"]
Implementation = Literal["any", "CoSimulation", "ModelExchange"]
Value = float | int | bool | str


def _line() -> Any:
    """A ``line`` field: where the object was read, left out of comparisons and reprs."""
    return field(default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Unit:
    """A unit definition (``ssc:Unit``): SI base-unit exponents, then ``value_SI = factor * value + offset``.

    Examples
    --------
    >>> Unit.of("N.m").kg, Unit.of("N.m").m, Unit.of("N.m").s
    (1, 2, -2)
    """

    name: str
    kg: int = 0
    m: int = 0
    s: int = 0
    A: int = 0
    K: int = 0
    mol: int = 0
    cd: int = 0
    rad: int = 0
    factor: float = 1.0
    offset: float = 0.0
    line: int | None = _line()

    @classmethod
    def of(cls, name: str) -> Unit:
        """Return the definition of ``name`` from :data:`wcfmi.units.UNITS` (``KeyError`` if it is not there)."""
        base = UNITS[check_unit(name)]
        return cls(name, kg=base.kg, m=base.m, s=base.s, A=base.A, K=base.K, rad=base.rad)

    @property
    def dimension(self) -> tuple[float, ...]:
        """The exponents, factor and offset: two units agree when their dimensions are equal."""
        return (self.kg, self.m, self.s, self.A, self.K, self.mol, self.cd, self.rad, self.factor, self.offset)


@dataclass(frozen=True)
class Annotation:
    """A vendor annotation (``ssc:Annotation``) kept as its ``type`` and its one XML element, serialized."""

    type: str
    content: str = ""
    line: int | None = _line()


@dataclass(frozen=True)
class Connector:
    """A connector (``ssd:Connector``) of a component or of the system.

    ``type`` is ``None`` when the SSD leaves it to the FMU; ``unit`` applies to ``Real`` connectors only;
    ``enumeration`` names the enumeration type of an ``Enumeration`` connector (``ssc:Enumeration/@name``,
    which SSP 1.0 requires).
    """

    name: str
    kind: ConnectorKind
    type: str | None = "Real"
    unit: str | None = None
    description: str | None = None
    line: int | None = _line()
    enumeration: str | None = None


@dataclass(frozen=True)
class Parameter:
    """One parameter value (``ssv:Parameter``).

    ``type`` is ``Real``, ``Integer``, ``Boolean``, ``String`` or ``Enumeration``; an Enumeration's value is
    the name of its item (``str``), as ``ssv:Enumeration`` holds it.
    """

    name: str
    value: Value
    type: str = "Real"
    unit: str | None = None
    line: int | None = _line()


@dataclass(frozen=True)
class ParameterSet:
    """A parameter set (``ssv:ParameterSet``), inline in an SSD or in its own ``.ssv`` file (``file``)."""

    name: str
    parameters: tuple[Parameter, ...] = ()
    units: tuple[Unit, ...] = ()
    description: str | None = None
    file: str | None = field(default=None, compare=False, repr=False)
    line: int | None = _line()


@dataclass(frozen=True)
class ParameterBinding:
    """A parameter binding (``ssd:ParameterBinding``) of a component or of the system.

    ``source`` is the ``.ssv`` file relative to the package root, or ``None`` for values inline in the SSD.
    ``prefix`` is prepended to every parameter name before it is resolved (SSP 1.0 semantics).
    """

    parameter_set: ParameterSet
    source: str | None = None
    prefix: str = ""
    line: int | None = _line()


@dataclass(frozen=True)
class Component:
    """A component (``ssd:Component``): an FMU given by ``source``, relative to the package root.

    ``implementation`` is SSP's: ``any`` (the master takes co-simulation where the FMU has it),
    ``CoSimulation`` or ``ModelExchange``.
    """

    name: str
    source: str
    connectors: tuple[Connector, ...] = ()
    parameter_bindings: tuple[ParameterBinding, ...] = ()
    annotations: tuple[Annotation, ...] = ()
    description: str | None = None
    line: int | None = _line()
    implementation: Implementation = "any"

    def connector(self, name: str) -> Connector | None:
        """Return the connector called ``name``, or ``None``."""
        return next((c for c in self.connectors if c.name == name), None)


@dataclass(frozen=True)
class Connection:
    """A connection (``ssd:Connection``); an element of ``None`` means a connector of the system itself.

    SSP 1.0 takes the direction from the connectors' kinds, but libcosim reads ``start`` as the output side:
    write the source first.
    """

    start_element: str | None
    start_connector: str
    end_element: str | None
    end_connector: str
    line: int | None = _line()


@dataclass(frozen=True)
class DefaultExperiment:
    """The default experiment: start and stop time (s) and, through vendor annotations, the master's step.

    ``step_size`` (s) must be a whole number of nanoseconds (libcosim counts time in nanoseconds);
    ``algorithm`` is how the wcfmi master orders the components within a step.
    """

    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None
    algorithm: Algorithm = "gauss-seidel"
    annotations: tuple[Annotation, ...] = ()
    line: int | None = _line()

    @property
    def step_size_ns(self) -> int | None:
        """The step size in integer nanoseconds (what libcosim and the wcfmi master count in), or ``None``."""
        return None if self.step_size is None else round(self.step_size * 1e9)


@dataclass(frozen=True)
class System:
    """One variant of an SSP package: an SSD file and the system it describes.

    Parameters
    ----------
    name
        The system's name (``ssd:System/@name``).
    elements
        The components, each an FMU.
    connectors
        The system's own connectors (its inputs, outputs and parameters).
    connections
        The connections between the components' and the system's connectors.
    parameter_bindings
        System-level parameter bindings (names are ``element.variable``). libcosim ignores them: bind at
        component level for files that other tools should apply.
    units
        Unit definitions (``ssd:Units``). The writer adds the missing ones from :data:`wcfmi.units.UNITS`.
    default_experiment
        Start, stop, step size and algorithm, or ``None``.
    annotations
        The system's vendor annotations other than the step-size ones the writer generates.
    description
        Free text.
    variant
        The SSD's file name inside the package (``SystemStructure.ssd`` for the default variant).
    structure_name
        The SSD's own name (``ssd:SystemStructureDescription/@name``), shown when choosing a variant;
        ``None`` means the system's name.
    root
        The package folder that sources are relative to (set by the reader; not compared).

    Examples
    --------
    >>> gain = Component("gain", "resources/Gain.fmu", connectors=(Connector("y", "output", unit="rad/s"),))
    >>> System("demo", elements=(gain,)).component("gain").source
    'resources/Gain.fmu'
    """

    name: str
    elements: tuple[Component, ...] = ()
    connectors: tuple[Connector, ...] = ()
    connections: tuple[Connection, ...] = ()
    parameter_bindings: tuple[ParameterBinding, ...] = ()
    units: tuple[Unit, ...] = ()
    default_experiment: DefaultExperiment | None = None
    annotations: tuple[Annotation, ...] = ()
    description: str | None = None
    variant: str = DEFAULT_VARIANT
    structure_name: str | None = None
    root: Path | None = field(default=None, compare=False, repr=False)
    file: str | None = field(default=None, compare=False, repr=False)
    line: int | None = _line()

    @property
    def variant_name(self) -> str:
        """The name this variant is shown under: ``structure_name``, or else the system's name."""
        return self.structure_name or self.name

    def component(self, name: str) -> Component | None:
        """Return the component called ``name``, or ``None``."""
        return next((c for c in self.elements if c.name == name), None)

    def connector(self, name: str) -> Connector | None:
        """Return the system's own connector called ``name``, or ``None``."""
        return next((c for c in self.connectors if c.name == name), None)

    def source_path(self, component: Component) -> Path:
        """Return the FMU file of ``component`` (requires ``root``, which :func:`wcfmi.ssp.load` sets)."""
        name = member_name(component.source)
        if self.root is None or name is None:
            where = f"not a file of a loaded package (system {self.name!r})"
            raise SspError([Problem(str(component.source), None, where)])
        return self.root / name

    def with_declared_units(self) -> System:
        """Return a copy whose ``units`` also define every unit its connectors and parameters use.

        The parameter sets read from ``.ssv`` files get their own ``units`` completed the same way (each file
        defines its units); those inline count as the SSD's.

        Raises
        ------
        KeyError
            A unit is used that is neither declared nor in :data:`wcfmi.units.UNITS`.
        """
        return replace(
            self,
            units=_complete_units(self.units, _system_unit_names(self)),
            parameter_bindings=_complete_files(self.parameter_bindings),
            elements=tuple(replace(c, parameter_bindings=_complete_files(c.parameter_bindings)) for c in self.elements),
        )


def complete_parameter_units(parameter_set: ParameterSet) -> ParameterSet:
    """Return a copy of ``parameter_set`` whose ``units`` define every unit its parameters use."""
    names = {p.unit for p in parameter_set.parameters if p.unit}
    return replace(parameter_set, units=_complete_units(parameter_set.units, names))


def _complete_files(bindings: tuple[ParameterBinding, ...]) -> tuple[ParameterBinding, ...]:
    return tuple(b if b.source is None else replace(b, parameter_set=complete_parameter_units(b.parameter_set))
                 for b in bindings)


def _system_unit_names(system: System) -> set[str]:
    connectors = [*system.connectors, *(c for e in system.elements for c in e.connectors)]
    inline = [*system.parameter_bindings, *(b for e in system.elements for b in e.parameter_bindings)]
    names = {c.unit for c in connectors if c.unit}
    names |= {p.unit for b in inline if b.source is None for p in b.parameter_set.parameters if p.unit}
    return names


def _complete_units(units: tuple[Unit, ...], names: set[str]) -> tuple[Unit, ...]:
    known = {u.name for u in units}
    return units + tuple(Unit.of(name) for name in sorted(names - known))
