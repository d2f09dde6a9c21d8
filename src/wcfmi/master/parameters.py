"""A run's parameter values: the package's bindings, then the sets and values given, typed as each FMU declares.

Parameter values, each level overriding the one before (SSP: the higher level wins):

1. the FMU's start values;
2. the component's own bindings, in the order written;
3. the system's bindings (names ``component.variable``);
4. extra parameter sets and then single values (``wcfmi run --parameter-set``, ``--param``), in the order given.

A String parameter whose value is a relative path to a file of the package (``resources/...``) is given to
the FMU as that file's absolute path, so that recordings travel with the package.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wcfmi.errors import MasterError, SspError
from wcfmi.master.component import Value
from wcfmi.results import family
from wcfmi.ssp import ParameterSet, System
from wcfmi.ssp.package import member_name, open_package
from wcfmi.ssp.read import parameter_set_of


@dataclass
class Overrides:
    """Parameters given on top of the package's: sets for one component (or ``component.variable`` names), values."""

    sets: list[tuple[str | None, ParameterSet]] = field(default_factory=list)
    values: dict[str, Value | str] = field(default_factory=dict)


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


def resolve_overrides(system: System, overrides: Overrides | None) -> Overrides:
    """``overrides`` with each parameter set's component resolved (:func:`resolve_set_component`)."""
    overrides = overrides or Overrides()
    if not overrides.sets:
        return overrides
    names = {c.name: parameter_names(system.source_path(c)) for c in system.elements}
    return Overrides([(resolve_set_component(system, s, comp, names), s) for comp, s in overrides.sets],
                     overrides.values)


def parameter_values(system: System, overrides: Overrides | None = None) -> dict[str, dict[str, Value | str]]:
    """Every component's parameter values from the package's and the given ones, sets resolved."""
    return dict(component_parameters(system, resolve_overrides(system, overrides)))


def typed_parameters(component: str, values: Mapping[str, Value | str], fmu: Path) -> dict[str, Value]:
    """Values converted to the types the FMU declares (a string, as typed on a command line, becomes a number)."""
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
        if getattr(variable, "dimensions", None):  # an FMI 3.0 array: its values, as a start attribute writes them
            typed[name] = value
            continue
        typed[name] = convert(items.get(value, value) if isinstance(value, str) else value, variable.type,
                              f"{component}.{name}")
    return typed


def parameter_names(fmu: Path) -> list[str]:
    """The variables of ``fmu`` a parameter set may give: its parameters and inputs (their start values)."""
    from fmpy import read_model_description

    md: Any = read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality in ("parameter", "input")]


def convert(value: Value | str, kind: str, name: str) -> Value:
    """``value`` as an FMI ``kind`` (``Real``, ``Integer``, ``Enumeration``, ``Boolean``, ``String``); strings parsed.

    An Enumeration is given as its integer value (:func:`open_system` also accepts the item's name). FMI 3.0
    types as their FMI 2.0 family (:func:`wcfmi.results.family`; a Binary as its bytes in hex).
    """
    kind = family(kind)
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


def read_parameter_set(path: str | Path) -> ParameterSet:
    """Read one ``.ssv`` file (safely parsed, schema-checked); :class:`wcfmi.errors.SspError` with its problems."""
    path = Path(path)
    if not path.is_file():
        raise MasterError(f"{path}: no such parameter set file")
    with open_package(path.parent) as package:
        found, problems = parameter_set_of(package, path.name)
    if found is None or problems:
        raise SspError(problems)
    return found


def resolve_set_component(system: System, parameter_set: ParameterSet, given: str | None,
                          fmu_parameters: Mapping[str, Sequence[str]]) -> str | None:
    """The component a parameter set applies to.

    That is ``given``; or none if the set's names are ``component.variable``; else the one component whose FMU
    has every parameter of the set (:class:`MasterError` if not exactly one).
    """
    if given is not None:
        if system.component(given) is None:
            raise MasterError(f"parameter set {parameter_set.name!r} for {given!r}: no component {given!r} in "
                              f"{system.variant}")
        return given
    names = [p.name for p in parameter_set.parameters]
    if names and all(n.partition(".")[0] in fmu_parameters for n in names):
        return None
    fits = [c for c, params in fmu_parameters.items() if set(names) <= set(params)]
    if len(fits) != 1:
        raise MasterError(f"parameter set {parameter_set.name!r} fits components {fits}: name its component")
    return fits[0]
