"""Validate and load SSP packages: an ``.ssp`` archive, an SSP folder, or one ``.ssd`` file in a folder."""

from __future__ import annotations

import tempfile
import zipfile
from collections import Counter
from dataclasses import replace
from os import PathLike
from pathlib import Path
from typing import IO, Any

from wcfmi.errors import FmuError, Problem, SspError
from wcfmi.ssp.checks import FmuInterface, FmuVariable, check_system
from wcfmi.ssp.model import DEFAULT_VARIANT, System, Unit
from wcfmi.ssp.package import Package, member_name, open_package
from wcfmi.ssp.read import read_system
from wcfmi.ssp.xmlsafe import MAX_XML_BYTES, parse

StrPath = str | PathLike[str]


def variants(path: StrPath) -> list[str]:
    """Return the variants (the ``.ssd`` files at the root) of the SSP archive or folder at ``path``.

    Raises
    ------
    SspError
        The archive has entries that escape it, or is not a readable zip archive.
    """
    path = Path(path)
    with open_package(_package_path(path)) as package:
        problems = _missing(path) or package.problems
        if problems:
            raise SspError(problems)
        return package.variants()


def validate(path: StrPath, variant: str | None = None) -> list[Problem]:
    """Return every problem of an SSP package, each with its file and line; an empty list means valid.

    Parameters
    ----------
    path
        An ``.ssp`` archive, an SSP folder, or an ``.ssd`` file (its folder is then the package).
    variant
        The SSD to check (``"RealDrive"`` or ``"RealDrive.ssd"``); ``None`` checks every variant of a
        package, or the one ``.ssd`` file given. Variant names are checked for uniqueness across the package.

    Returns
    -------
    list of Problem
        Malformed XML, SSP 1.0 schema violations, unsafe archive entries, missing or unreadable FMUs, and the
        semantic problems of :func:`wcfmi.ssp.checks.check_system`. A file that is malformed or not valid
        SSP 1.0 reports those problems only: its semantics are checked once it is valid.

    Examples
    --------
    >>> for problem in validate("ssp"):  # doctest: +SKIP
    ...     print(problem)
    ssp/SystemStructure.ssd:42: unknown component 'wheelchiar' in a connection: the system has no such element
    """
    path = Path(path)
    with open_package(_package_path(path)) as package:
        return _check(package, path, variant, default=False)[1]


def load(path: StrPath, variant: str | None = None, *, workdir: StrPath | None = None) -> System:
    """Validate and read one variant of an SSP package.

    Parameters
    ----------
    path
        An ``.ssp`` archive, an SSP folder, or an ``.ssd`` file.
    variant
        The SSD to read; ``None`` reads ``SystemStructure.ssd`` (or the ``.ssd`` file given).
    workdir
        Where an archive is unpacked (created; it must be empty), so that the FMUs can be loaded from files:
        the run's own folder. ``None`` unpacks into a new temporary folder, which the caller then owns.
        A folder package is read in place and nothing is written.

    Returns
    -------
    System
        The system, with ``root`` set to the folder its sources are relative to.

    Raises
    ------
    SspError
        Once, with every problem that :func:`validate` finds for this variant. Nothing is unpacked then.
    """
    path = Path(path)
    with open_package(_package_path(path)) as package:
        systems, problems = _check(package, path, variant, default=True)
        if problems:
            raise SspError(problems)
        (system,) = systems
        if package.is_archive:
            folder = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="wcfmi-ssp-"))
            system = replace(system, root=package.extract(folder))
        return system


def read_fmu_interface(stream: IO[bytes], source: str) -> FmuInterface:
    """Read the variables and units of the FMU in ``stream`` (its modelDescription.xml parsed safely first).

    Raises
    ------
    FmuError
        The FMU is not a zip archive, has no acceptable modelDescription.xml, or has neither a co-simulation nor a Model
        Exchange interface.
    """
    from fmpy import read_model_description

    try:
        with zipfile.ZipFile(stream) as fmu:
            info = fmu.getinfo("modelDescription.xml")
            if info.file_size > MAX_XML_BYTES:
                raise FmuError(f"its modelDescription.xml is larger than {MAX_XML_BYTES} bytes")
            data = fmu.read(info)
    except (zipfile.BadZipFile, KeyError) as err:
        raise FmuError(f"not an FMU ({err})") from err
    tree, problems = parse(data, "modelDescription.xml")
    if tree is None:
        raise FmuError("; ".join(str(p) for p in problems))
    stream.seek(0)
    description = read_model_description(stream, validate=False)
    if description.coSimulation is None and description.modelExchange is None:
        raise FmuError("it has neither a co-simulation nor a Model Exchange interface")
    return FmuInterface(source, {v.name: _variable(v) for v in description.modelVariables},
                        {u.name: _unit(u).dimension for u in description.unitDefinitions if u.baseUnit is not None})


def _check(package: Package, path: Path, variant: str | None, *,
           default: bool) -> tuple[list[System], list[Problem]]:
    """Return the systems read and every problem of the chosen variants of ``package``, opened from ``path``."""
    refused = _missing(path) or package.problems
    if refused:
        return [], list(refused)
    names, problems = _chosen_variants(package, path, variant, default=default)
    systems = []
    for name in names:
        system, found = _checked_system(package, name)
        problems += found
        systems += [] if system is None else [system]
    problems += _variant_name_problems(package)
    return systems, sorted(problems, key=lambda p: (p.file, p.line or 0))


def _missing(path: Path) -> list[Problem]:
    return [] if path.exists() else [Problem(str(path), None, "no such SSP archive, folder or .ssd file")]


def _package_path(path: Path) -> Path:
    return path.parent if path.suffix == ".ssd" and path.is_file() else path


def _chosen_variants(package: Package, path: Path, variant: str | None, *,
                     default: bool) -> tuple[list[str], list[Problem]]:
    available = package.variants()
    if path.suffix == ".ssd" and path.is_file():
        wanted = [_variant_file(variant or path.name)]
    elif variant is not None:
        wanted = [_variant_file(variant)]
    else:
        wanted = [DEFAULT_VARIANT] if default else available
    missing = [Problem(package.display, None, f"the package has no variant {name!r}; it has {available}")
               for name in wanted if name not in available]
    if DEFAULT_VARIANT not in available and path.suffix != ".ssd" and not missing:
        missing.append(Problem(package.display, None, f"an SSP package must hold {DEFAULT_VARIANT} at its root"))
    return [name for name in wanted if name in available], missing


def _variant_file(variant: str) -> str:
    return variant if variant.endswith(".ssd") else f"{variant}.ssd"


def _checked_system(package: Package, variant: str) -> tuple[System | None, list[Problem]]:
    system, problems = read_system(package, variant)
    if system is None:
        return None, problems
    fmus: dict[str, FmuInterface] = {}
    for component in system.elements:
        name = member_name(component.source)
        if name is None or component.name in fmus:
            continue  # an unusable source is reported by the reader, a duplicate name by the checks
        where = f"FMU {component.source!r} of component {component.name!r}"
        if not package.exists(name):
            problems.append(Problem(package.file_name(variant), component.line, f"{where} is missing from the package"))
            continue
        try:
            with package.open(name) as stream:
                fmus[component.name] = read_fmu_interface(stream, component.source)
        except Exception as err:  # fmpy raises bare Exceptions for malformed model descriptions
            problems.append(Problem(package.file_name(variant), component.line, f"{where} cannot be read: {err}"))
    return system, problems + check_system(system, fmus)


def _variant_name_problems(package: Package) -> list[Problem]:
    """Return a problem for each SSD whose name attribute another SSD of the package already uses."""
    names: list[tuple[str, str, int | None]] = []
    for variant in package.variants():
        tree, _ = parse(package.read(variant), variant)  # a malformed SSD is reported when it is checked
        if tree is not None:
            names.append((variant, str(tree.getroot().get("name")), tree.getroot().sourceline))
    counts = Counter(name for _, name, _ in names)
    return [Problem(package.file_name(variant), line,
                    f"variant name {name!r} is used by {counts[name]} SSD files of the package; names must be unique")
            for variant, name, line in names if counts[name] > 1]


def _variable(variable: Any) -> FmuVariable:
    unit = variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)
    items = tuple((i.name, int(i.value)) for i in variable.declaredType.items) if variable.type == "Enumeration" else ()
    return FmuVariable(variable.name, str(variable.causality), str(variable.variability), str(variable.type), unit,
                       items)


def _unit(unit: Any) -> Unit:
    base = unit.baseUnit
    return Unit(unit.name, kg=base.kg, m=base.m, s=base.s, A=base.A, K=base.K, mol=base.mol, cd=base.cd,
                rad=base.rad, factor=base.factor, offset=base.offset)
