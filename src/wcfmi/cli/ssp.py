"""``wcfmi validate [SSP|FMU]`` and ``wcfmi info [SSP|FMU]``: an SSP package here, an FMU by :mod:`wcfmi.cli.fmu`.

Without a path both take the repository's ``ssp/``, as ``wcfmi run`` does.

:func:`wcfmi.cli.build_parser` adds them with :func:`add_verbs`; each verb sets ``func`` to a function of the
parsed arguments returning the exit code (``validate``: 1 with every problem listed).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wcfmi.cli import fmu
from wcfmi.errors import WcfmiError

if TYPE_CHECKING:
    from wcfmi.ssp import System


def load_system(path: Path, variant: str | None, *, native: bool = False) -> System:
    """The variant as :func:`~wcfmi.master.system.open_system` will read it (its FMUs built first).

    ``native``: the native twins of its FMUs built too, where the FMUs are in a folder (an archive's are built by
    the run itself).
    """
    from wcfmi.master.system import ensure_fmus, native_folder, native_twins
    from wcfmi.ssp import load

    start = time.perf_counter()
    built = ensure_fmus(path, variant, progress=fmu.print_build_progress)
    system = _load_archive(path, variant) if path.suffix == ".ssp" else load(path, variant)
    folder = native_folder(system) if native and path.suffix != ".ssp" else None
    if folder is not None:
        before = {p.name for p in folder.glob("*.fmu")}
        built += [p for p in native_twins(system, folder, fmu.print_build_progress).values() if p.name not in before]
    if built:  # the first run (or one after a model edit) builds the FMUs: say so, with the time it took
        print(f"FMUs built into {built[0].parent} in {time.perf_counter() - start:.1f} s (later runs reuse them)",
              file=sys.stderr)
    return system


def _path(args: argparse.Namespace) -> Path:
    """The path given, else the repository's ``ssp/`` (as ``wcfmi run`` takes it)."""
    from wcfmi.master.system import REPO_SSP

    return Path(args.path) if args.path else REPO_SSP


def validate(args: argparse.Namespace) -> int:
    """``wcfmi validate [SSP|FMU]``: list every problem and exit 1, else exit 0."""
    path = _path(args)
    if not path.exists():
        raise WcfmiError(f"{path}: no such SSP archive, folder, .ssd or .fmu file")
    if path.suffix.lower() == ".fmu":
        return fmu.validate(argparse.Namespace(fmu=str(path)))
    from wcfmi.ssp import validate as validate_ssp
    from wcfmi.ssp import variants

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
    if path.suffix.lower() == ".fmu":
        return fmu.info(argparse.Namespace(fmu=str(path)))
    for line in describe_ssp(path, args.variant):
        print(line)
    return 0


def describe_ssp(path: Path, variant: str | None = None) -> Iterator[str]:
    """Lines of ``wcfmi info SSP``: per variant, its experiment, components and bindings, connections, order."""
    from wcfmi.master.ordering import delayed, dependency_order
    from wcfmi.ssp import load, variants
    from wcfmi.ssp.vendor import can_drive_components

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


def _load_archive(path: Path, variant: str | None) -> Any:
    import tempfile

    from wcfmi.ssp import load

    with tempfile.TemporaryDirectory(prefix="wcfmi-info-") as folder:
        return load(path, variant, workdir=Path(folder) / "package")


def add_verbs(verbs: Any) -> None:
    """Add ``validate`` and ``info`` (SSP or FMU) to the sub-parsers ``verbs`` of the ``wcfmi`` parser."""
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
