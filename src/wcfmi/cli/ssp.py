"""``wcfmi validate [SSP|FMU]``, ``wcfmi info [SSP|FMU]`` (an FMU by :mod:`wcfmi.cli.fmu`), ``wcfmi pack SYSTEM``.

Without a path they take the repository's ``ssp/``, as ``wcfmi run`` does.

:func:`wcfmi.cli.build_parser` adds them with :func:`add_verbs`; each verb sets ``func`` to a function of the
parsed arguments returning the exit code (``validate``: 1 with every problem listed).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from wcfmi.cli import fmu
from wcfmi.errors import WcfmiError
from wcfmi.master.ordering import delayed, dependency_order
from wcfmi.ssp import System, load, variants
from wcfmi.ssp import validate as validate_ssp
from wcfmi.ssp.vendor import can_drive_components

# wcfmi --help imports every verb's module: wcfmi.checkout (the build side, pythonfmu) is imported by the verbs


def check_kind(path: Path) -> None:
    """Refuse a path that names no kind of system wcfmi runs: a file that is not .ssp, .ssd or .fmu."""
    if path.is_file() and path.suffix.lower() not in (".ssp", ".ssd", ".fmu"):
        raise WcfmiError(f"{path}: not a system: give an SSP package (.ssp archive or folder), an .ssd file of one, "
                         "or an .fmu")


def load_system(path: Path, variant: str | None, *, native: bool = False,
                workdir: Path | None = None) -> tuple[System, dict[str, Path]]:
    """The variant, loaded once, its FMUs built first (:func:`wcfmi.checkout.prepare`); and its native twins.

    ``native``: the twins of its wcfmi FMUs are built too; an archive is unpacked into ``workdir``.
    """
    from wcfmi.checkout import prepare

    check_kind(path)
    start = time.perf_counter()
    system, twins, built = prepare(path, variant, native=native, workdir=workdir, progress=fmu.print_build_progress)
    if built:  # the first run (or one after a model edit) builds the FMUs: say so, with the time it took
        print(f"FMUs built into {built[0].parent} in {time.perf_counter() - start:.1f} s (later runs reuse them)",
              file=sys.stderr)
    return system, twins


def parameter_value(text: str) -> tuple[str, str]:
    """``--param COMP.VAR=VALUE`` (``wcfmi run``, ``wcfmi pack``): the name and the value as typed."""
    name, sep, value = text.partition("=")
    if not sep or "." not in name:
        raise argparse.ArgumentTypeError(f"{text!r}: expected component.variable=value")
    return name.strip(), value.strip()


def parameter_set_argument(text: str) -> tuple[str | None, str]:
    """``--parameter-set [COMP=]FILE.ssv`` (``wcfmi run``, ``wcfmi pack``): the component, if given, and the file."""
    comp, sep, path = text.partition("=")
    return (comp.strip(), path) if sep and "/" not in comp and not comp.endswith(".ssv") else (None, text)


def _path(args: argparse.Namespace) -> Path:
    """The path given, else the repository's ``ssp/`` (as ``wcfmi run`` takes it)."""
    from wcfmi.checkout import REPO_SSP  # the build side: pythonfmu, only when no path is given

    return Path(args.path) if args.path else REPO_SSP


def validate(args: argparse.Namespace) -> int:
    """``wcfmi validate [SSP|FMU]``: list every problem and exit 1, else exit 0."""
    path = _path(args)
    if not path.exists():
        raise WcfmiError(f"{path}: no such SSP archive, folder, .ssd or .fmu file")
    if path.suffix.lower() == ".fmu":
        return fmu.validate(argparse.Namespace(fmu=str(path)))
    problems = validate_ssp(path, args.variant)
    if problems:
        print(f"{path}: {len(problems)} problem(s)")
        for problem in problems:
            print(f"  - {problem}")
        return 1
    names = [args.variant] if args.variant else (variants(path) if path.suffix != ".ssd" else [path.name])
    print(f"{path}: valid ({', '.join(names)})")
    return 0


def info(args: argparse.Namespace) -> int:
    """``wcfmi info [SSP|FMU]``: the FMU's variables, or each variant's components, connections and experiment."""
    path = _path(args)
    check_kind(path)
    if path.suffix.lower() == ".fmu":
        return fmu.info(argparse.Namespace(fmu=str(path)))
    for line in describe_ssp(path, args.variant):
        print(line)
    return 0


def describe_ssp(path: Path, variant: str | None = None) -> Iterator[str]:
    """Lines of ``wcfmi info SSP``: per variant, its experiment, components and bindings, connections, order."""
    chosen = [variant] if variant else (variants(path) if path.suffix != ".ssd" else [path.name])
    for name in chosen:
        system = load(path, name) if path.suffix != ".ssp" else _load_archive(path, name)
        e = system.default_experiment
        yield f"{system.variant} — {system.variant_name}: {system.description or ''}".rstrip(": ")
        if e is not None:
            yield (f"  experiment: {e.start_time:g} to {e.stop_time if e.stop_time is not None else '?'} s, "
                   f"step {e.step_size} s ({e.step_size_ns} ns), {e.algorithm}")
        on_drive = can_drive_components(system.annotations)
        for c in system.elements:
            sets = ", ".join(b.source or f"inline {b.parameter_set.name!r}" for b in c.parameter_bindings)
            drive = "  (run on the CAN drive: --plant can)" if c.name in on_drive else ""
            yield f"  {c.name:<12} {c.source}" + (f"  parameters: {sets}" if sets else "") + drive
        edges = [(c.start_element or "", c.end_element or "") for c in system.connections]
        order = dependency_order([c.name for c in system.elements], edges)
        loops = ", ".join(f"{s}->{d}" for s, d in delayed(order, edges))
        yield f"  {len(system.connections)} connections; Gauss-Seidel order {' -> '.join(order)}"
        if loops:
            yield f"  one-step delays: {loops}"
        yield ""


def pack(args: argparse.Namespace) -> int:
    """``wcfmi pack [SYSTEM] -o X.ssp``: the system in one archive (:func:`wcfmi.pack.pack`), and what it needs."""
    from wcfmi.native.build import plan_platforms
    from wcfmi.pack import PYTHON_HOST
    from wcfmi.pack import pack as pack_system

    path = _path(args)
    check_kind(path)
    if path.suffix.lower() == ".fmu":
        raise WcfmiError(f"{path}: an FMU is handed over as it is; wcfmi pack takes an SSP system (folder, .ssd, .ssp)")
    packed = pack_system(path, args.output, args.variant, native=not args.python, parameters=dict(args.param),
                         parameter_sets=args.parameter_set, integer_selectors=args.integer_selectors,
                         scenario=args.scenario, portable=not args.host_only, progress=fmu.print_build_progress)
    e = packed.system.default_experiment
    print(f"{packed.path}: {packed.system.variant_name} as {packed.system.variant}, "
          f"{len(packed.system.elements)} FMUs" + (f", {e.stop_time:g} s at h = {e.step_size:g} s" if (
              e is not None and e.stop_time is not None and e.step_size is not None) else ""))
    if packed.native:
        print(f"  native FMUs (any FMI 2.0 host, no Python): {', '.join(packed.native)}")
        for plan in plan_platforms(portable=not args.host_only, zig_host=True):
            print(f"    {plan.line()}")
    if packed.python:
        print(f"  Python FMUs: {', '.join(packed.python)}; a host needs {PYTHON_HOST}")
    carried = [f"{comp}.{name} = {value!r}" for comp, values in packed.given.items() for name, value in values.items()]
    if carried:
        print(f"  carried in the bindings: {', '.join(carried)}")
    for line in packed.selectors:
        print(f"  {line}")
    for line in packed.scenario:
        print(f"  scenario: {line}")
    for problem in packed.problems:
        print(f"wcfmi: warning: {problem}", file=sys.stderr)
    return 0


def _load_archive(path: Path, variant: str | None) -> System:
    with tempfile.TemporaryDirectory(prefix="wcfmi-info-") as folder:
        return load(path, variant, workdir=Path(folder) / "package")


def add_verbs(verbs: Any) -> None:
    """Add ``validate``, ``info`` (SSP or FMU) and ``pack`` to the sub-parsers ``verbs`` of the ``wcfmi`` parser."""
    p_validate = verbs.add_parser("validate", help="validate an SSP package or an FMU; exit 1 listing every problem")
    p_validate.add_argument("path", nargs="?", metavar="SSP|FMU", help=".ssp, SSP folder, .ssd or .fmu (default: the "
                          "ergometer demo's, ssp/)")
    p_validate.add_argument("--variant", metavar="V", help="only this SSD of the package")
    p_validate.set_defaults(func=validate)
    p_info = verbs.add_parser("info", help="describe an SSP package (variants, components, order) or an FMU")
    p_info.add_argument("path", nargs="?", metavar="SSP|FMU", help=".ssp, SSP folder, .ssd or .fmu (default: the "
                          "ergometer demo's, ssp/)")
    p_info.add_argument("--variant", metavar="V", help="only this SSD of the package")
    p_info.set_defaults(func=info)
    p_pack = verbs.add_parser("pack", help="pack an SSP system into one .ssp archive for another tool or machine "
                              "(native FMUs by default)")
    p_pack.add_argument("path", nargs="?", metavar="SYSTEM", help="SSP folder, .ssd or .ssp (default: the ergometer "
                        "demo's, ssp/)")
    p_pack.add_argument("-o", "--output", required=True, metavar="X.ssp", help="the archive to write (replaced)")
    p_pack.add_argument("--variant", metavar="V", help="the SSD of the package to pack (default SystemStructure.ssd)")
    p_pack.add_argument("--param", action="append", type=parameter_value, default=[], metavar="COMP.VAR=VALUE",
                        help="a parameter value carried by the archive (in the component's first binding), e.g. "
                        "a user's own turn user.turn_steer=0.5; repeatable")
    p_pack.add_argument("--parameter-set", action="append", type=parameter_set_argument, default=[],
                        metavar="[COMP=]FILE.ssv", help="a parameter set carried by the archive, as wcfmi run takes "
                        "it; repeatable, later ones win")
    p_pack.add_argument("--scenario", metavar="FILE.csv|.json", help="inputs over time, as wcfmi run takes them, "
                        "carried by a Scenario FMU whose outputs drive those inputs (docs/interop.md)")
    p_pack.add_argument("--integer-selectors", action="store_true", help="declare the FMUs' Enumeration "
                        "parameters as Integer ones, which libcosim applies (it drops Enumerations)")
    p_pack.add_argument("--python", action="store_true", help="pack the Python FMUs instead of their native twins "
                        "(a host then needs Python, pythonfmu's runtime, numpy and scipy)")
    p_pack.add_argument("--host-only", action="store_true", help="the native FMUs with this machine's binary only "
                        "(a quicker pack that stays here); by default every platform wcfmi build --native builds")
    p_pack.set_defaults(func=pack)
