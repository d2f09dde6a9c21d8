"""The FMU verbs of the ``wcfmi`` command line: ``build [--out DIR]``, and ``info`` / ``validate`` of an FMU.

``info`` and ``validate`` take an SSP too and hand an ``.fmu`` path to the functions here. Each verb is a
function of the parsed arguments that returns the exit code.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wcfmi.errors import BuildError, FmuError

if TYPE_CHECKING:
    from wcfmi.fmi.builder import BuildStep

# wcfmi --help imports every verb's module: the builders are imported by the verbs that build


def print_build_progress(step: BuildStep) -> None:
    """Show :func:`~wcfmi.fmi.builder.build_all` going, on stderr: ``building user.py (7/8)… User.fmu, 0.6 s``."""
    if step.fmu is None:
        print(f"building {step.script.name} ({step.index}/{step.total})…", end="", file=sys.stderr, flush=True)
    else:
        print(f" {step.fmu.name}, {step.seconds:.1f} s", file=sys.stderr, flush=True)


def build(args: argparse.Namespace) -> int:
    """``wcfmi build``: build every FMU of ``fmus/`` (or the scripts given) into ``--out``."""
    from wcfmi.fmi.builder import DEFAULT_OUT, build_all

    scripts = args.scripts or None
    for script in args.scripts:
        check_script(Path(script))
    if args.out:
        check_folder(Path(args.out), "--out")
    if args.native:
        from wcfmi.native.build import DEFAULT_NATIVE_OUT, build_all_variants, plan_platforms

        for fmu in build_all_variants(Path(args.out or DEFAULT_NATIVE_OUT), print_build_progress, scripts=scripts):
            print(fmu.summary())
        for plan in plan_platforms():  # what was built for which platform, and what was skipped and why
            print(plan.line(), file=sys.stderr)
        return 0
    built = build_all(Path(args.out) if args.out else DEFAULT_OUT, scripts, progress=print_build_progress)
    for path in built:
        print(path)
    return 0


def check_folder(path: Path, flag: str) -> None:
    """Make the folder ``path`` (and its parents) now, or raise: a build does not fail after its work."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BuildError(f"{flag} {path}: cannot make the folder there ({err.strerror}); choose another") from err


def check_script(path: Path) -> None:
    """Raise :class:`~wcfmi.errors.BuildError` unless ``path`` is a Python file that compiles."""
    if path.suffix != ".py":
        raise BuildError(f"{path}: an FMU script is a .py file with a pythonfmu Fmi2Slave class (e.g. fmus/user.py)")
    if not path.is_file():
        raise BuildError(f"{path}: no such FMU script (wcfmi build without one builds every script of fmus/)")
    try:
        compile(path.read_bytes(), str(path), "exec")
    except SyntaxError as err:
        raise BuildError(f"{path}:{err.lineno}: not valid Python ({err.msg}); correct it and build again") from err


def check_archive(path: str | Path) -> None:
    """Raise :class:`~wcfmi.errors.FmuError` unless ``path`` is a zip archive with a ``modelDescription.xml``."""
    import zipfile

    path = Path(path)
    if not path.is_file():
        raise FmuError(f"{path}: no such file" if not path.exists() else f"{path}: a folder, not an .fmu file")
    try:
        with zipfile.ZipFile(path) as archive:
            archive.getinfo("modelDescription.xml")
            broken = archive.testzip()
    except zipfile.BadZipFile as err:
        raise FmuError(f"{path}: not an FMU: not a zip archive ({err}; truncated or another kind of file); "
                       "build or download it again") from err
    except KeyError as err:
        raise FmuError(f"{path}: not an FMU: the archive has no modelDescription.xml") from err
    except (OSError, EOFError) as err:
        raise FmuError(f"{path}: cannot read the archive ({err}); build or download it again") from err
    if broken is not None:
        raise FmuError(f"{path}: damaged archive: {broken} fails its checksum; build or download it again")


def describe(path: str | Path) -> list[str]:
    """Lines of ``wcfmi info``: the FMU's identity, then one line per variable (causality, type, start, unit)."""
    from fmpy import read_model_description

    check_archive(path)
    md: Any = read_model_description(str(path))
    cs = md.coSimulation
    lines = [f"{md.modelName} {md.version or ''}".rstrip() + f"  (FMI {md.fmiVersion}, co-simulation "
             f"{cs.modelIdentifier if cs else 'none'}, GUID {md.guid})"]
    if md.description:
        lines.append(md.description)
    if md.defaultExperiment is not None and md.defaultExperiment.stepSize:
        lines.append(f"default step: {md.defaultExperiment.stepSize} s")
    lines.append("")
    header = ("name", "causality", "type", "start", "unit", "description")
    rows = [header]
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
        if v.displayUnit:
            unit = f"{unit} [{v.displayUnit}]"
        start, description = "" if v.start is None else str(v.start), v.description or ""
        if v.type == "Enumeration" and v.declaredType is not None:  # the items, by value, for --param c.e=NAME
            items = {str(i.value): i.name for i in v.declaredType.items}
            start = f"{start} ({items[start]})" if start in items else start
            description = f"{description} [{', '.join(f'{k} {n}' for k, n in items.items())}]".lstrip()
        rows.append((v.name, v.causality or "", v.type, start, unit, description))
    widths = [max(len(str(r[i])) for r in rows) for i in range(5)]
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(r[:5], widths, strict=True)) + "  " + r[5] for r in rows]
    return lines


def info(args: argparse.Namespace) -> int:
    """``wcfmi info FMU``: print the FMU's variables with causality, start, unit and description."""
    for line in describe(args.fmu):
        print(line)
    return 0


def problems(path: str | Path) -> list[str]:
    """Every problem ``fmpy`` finds in an FMU (schema, names, model structure, start values, units).

    A missing file, or one that is not an FMU archive at all, raises :class:`~wcfmi.errors.FmuError`
    (:func:`check_archive`).
    """
    from fmpy.validation import validate_fmu

    check_archive(path)
    found: list[str] = validate_fmu(str(path))
    return found


def validate(args: argparse.Namespace) -> int:
    """``wcfmi validate FMU``: run the full validation; exit 1 with every problem listed, else 0."""
    found = problems(args.fmu)
    if found:
        print(f"{args.fmu}: {len(found)} problem(s)")
        for problem in found:
            print(f"  - {problem}")
        return 1
    print(f"{args.fmu}: valid")
    return 0


def add_verbs(verbs: Any) -> None:
    """Add ``build`` to the sub-parsers ``verbs`` (``info`` and ``validate`` are :mod:`wcfmi.cli.ssp`'s)."""
    p_build = verbs.add_parser("build", help="build every FMU (one <Name>.fmu each)")
    p_build.add_argument("--out", metavar="DIR", help="output folder (default: build/fmus, git-ignored; the SSP "
                         "systems use ssp/resources)")
    p_build.add_argument("scripts", nargs="*", metavar="SCRIPT.py", help="FMU scripts (default: all of fmus/)")
    p_build.add_argument("--native", action="store_true", help="build the native (C) source-code FMUs instead, of "
                         "every model with a kernel (default folder: build/native), with the binaries of every "
                         "platform a toolchain is here for: FMI 2.0 co-simulation, FMI 3.0 in fmi3/, and FMI 2.0 with "
                         "Model Exchange in me/ for the continuous models; one line each")
    p_build.set_defaults(func=build)
