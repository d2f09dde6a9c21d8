"""Building a checkout's FMUs and their native twins before a run: the build side, which the runtime never imports.

:func:`ensure_fmus` builds the FMUs an SSP folder references but lacks, or holds built from other sources;
:func:`native_twins` builds the native (C) twins of a system's wcfmi FMUs; :func:`prepare` does both and loads
the system once, for :func:`wcfmi.simulation.simulate` (``wcfmi run`` calls it first). :data:`REPO_SSP` is this
checkout's ``ssp/``.
"""

from __future__ import annotations

import hashlib
import logging
import re
import zipfile
from pathlib import Path

import wcfmi
from wcfmi.fmi.builder import BuildProgress, build_all, fmu_scripts, script_text, vendored_for
from wcfmi.master.cache import fmu_cache
from wcfmi.native.build import ensure_native, has_kernel
from wcfmi.simulation import load
from wcfmi.ssp import System
from wcfmi.ssp.package import member_name, open_package
from wcfmi.ssp.read import read_system

logger = logging.getLogger(__name__)

REPO_SSP = Path(__file__).resolve().parents[2] / "ssp"
"""The systems of this repository (``ssp/``), whose FMUs are built into ``ssp/resources`` when missing."""


def ensure_fmus(path: str | Path, variant: str | None = None, *, progress: BuildProgress | None = None) -> list[Path]:
    """Build the FMUs that an SSP *folder*'s variant references but lacks, or holds built from other sources.

    An FMU counts as out of date when it was built by :mod:`wcfmi.fmi.builder` from a script of ``fmus/``
    and its embedded script or wcfmi package differs from this checkout's (the builder names the package by
    a hash of its sources); FMUs of other origins are left alone. Returns the FMUs built (none if all are
    there and current, or if ``path`` is an archive). ``progress`` sees each FMU built
    (:func:`wcfmi.fmi.builder.build_all`).
    """
    folder = Path(path)
    if folder.suffix == ".ssd":
        variant, folder = variant or folder.name, folder.parent
    if not folder.is_dir():
        return []
    stamp = fmu_cache().parent / "checked" / hashlib.sha256(f"{folder.resolve()}\0{variant}".encode()).hexdigest()
    if stamp.is_file() and stamp.read_text(encoding="utf-8") == _fingerprint(folder):
        return []  # nothing changed since the last check, which found every FMU there and current
    built = _build_missing(folder, variant, progress)
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(_fingerprint(folder), encoding="utf-8")
    except OSError as err:  # no cache: the next run checks again
        logger.info("cannot remember the FMU check in %s: %s", stamp, err)
    return built


def _fingerprint(folder: Path) -> str:
    """A digest of the sizes and modification times of what :func:`ensure_fmus` reads.

    The package's files, wcfmi's sources and the FMU scripts: a stat of each, where checking the FMUs
    themselves takes most of a second.
    """
    roots = [folder, Path(wcfmi.__file__).parent, REPO_SSP.parent / "fmus"]
    lines = [f"{p}\0{p.stat().st_size}\0{p.stat().st_mtime_ns}" for root in roots if root.is_dir()
             for p in sorted(root.rglob("*")) if p.is_file() and "__pycache__" not in p.parts]
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def _build_missing(folder: Path, variant: str | None, progress: BuildProgress | None) -> list[Path]:
    """:func:`ensure_fmus` on a folder, without the shortcut."""
    with open_package(folder) as package:
        names = [variant if (variant or "").endswith(".ssd") else f"{variant}.ssd"] if variant else package.variants()
        missing = set()
        for name in names:
            if not package.exists(name):
                continue
            system, _ = read_system(package, name)
            for c in system.elements if system else ():
                member = member_name(c.source)
                if member and member.endswith(".fmu") and (not (folder / member).is_file()
                                                           or out_of_date(folder / member)):
                    missing.add(folder / member)
    if not missing:
        return []
    built = []
    for out in sorted({p.parent for p in missing}):
        logger.info("building the FMUs into %s", out)
        built += build_all(out, progress=progress)
    return [p for p in built if p in missing]


def _built_from(fmu: Path) -> tuple[Path, str, str] | None:
    """(script, slave module name, embedded script text) of an FMU that :mod:`wcfmi.fmi.builder` built.

    None for an FMU of another origin.
    """
    try:
        with zipfile.ZipFile(fmu) as archive:
            module = archive.read("resources/slavemodule.txt").decode("utf-8").strip()
            if not module.startswith("wcfmi_fmu_"):
                return None
            embedded = archive.read(f"resources/{module}.py").decode("utf-8")
    except (KeyError, OSError, zipfile.BadZipFile, UnicodeDecodeError):
        return None
    for script in fmu_scripts():
        name = _module_prefix(script)
        if module.startswith(name) and module[len(name):].count("_") == _current_vendored(script).count("_"):
            return script, module, embedded
    return None


def _module_prefix(script: Path) -> str:
    """How the builder's module names of the FMU of ``script`` start (then the embedded package's suffix)."""
    return f"wcfmi_fmu_{re.sub(r'[^0-9A-Za-z_]', '_', script.stem)}_"


def out_of_date(fmu: Path) -> bool:
    """Whether ``fmu`` was built from a script of ``fmus/`` whose current build would differ (see ensure_fmus)."""
    origin = _built_from(fmu)
    if origin is None:
        return False
    script, module, embedded = origin
    vendored = _current_vendored(script)
    current = _module_prefix(script) + vendored
    stale = module != current or embedded != script_text(script, f"wcfmi_{vendored}")
    if stale:
        logger.info("%s is out of date (built as %s, the checkout gives %s)", fmu, module, current)
    return stale


def native_folder(system: System) -> Path | None:
    """Where the native twins of a folder package's FMUs are kept: ``native/`` beside them.

    None if the FMUs are in several folders.
    """
    sources = {system.source_path(c).parent for c in system.elements}
    return sources.pop() / "native" if len(sources) == 1 else None


def native_twins(system: System, out_dir: Path, progress: BuildProgress | None = None, *,
                 portable: bool = False) -> dict[str, Path]:
    """The native FMU to run in place of each component's wcfmi Python FMU whose model has a kernel.

    Built into ``out_dir`` where missing or out of date (:func:`wcfmi.native.build.ensure_native`, ``portable``:
    for every platform it can); by component name. Components whose FMU has no native twin keep their FMU.
    """
    scripts = {}
    for c in system.elements:
        origin = _built_from(system.source_path(c))
        if origin is not None and has_kernel(origin[0]):
            scripts[c.name] = origin[0]
    built = ensure_native(sorted(set(scripts.values())), out_dir, progress, portable=portable)
    return {name: built[script.stem] for name, script in scripts.items()}


_VENDORED: dict[Path, str] = {}


def _current_vendored(script: Path) -> str:
    """The version-and-hash suffix of the package the builder would embed now in the FMU of ``script``.

    Computed once per script and process (FMUs that embed the same files share it).
    """
    if script not in _VENDORED:
        _VENDORED[script] = vendored_for(script).name[len("wcfmi_"):]
    return _VENDORED[script]


def prepare(path: str | Path, variant: str | None = None, *, native: bool = False, workdir: str | Path | None = None,
            progress: BuildProgress | None = None, portable: bool = False,
            ) -> tuple[System, dict[str, Path], list[Path]]:
    """Build what a run of ``path`` needs and load it once: the system, its native twins, the FMUs built.

    A folder's missing or stale FMUs are built (:func:`ensure_fmus`); an archive is unpacked into ``workdir`` (a
    new temporary folder, which the caller then owns, if None). ``native``: the twins of its wcfmi FMUs are built
    into ``native/`` beside a folder's FMUs (a cache) or into ``workdir/native`` for an archive; ``portable``: for
    every platform the machine can build for, into ``native/portable/``.
    """
    path = Path(path)
    built = ensure_fmus(path, variant, progress=progress) if path.suffix.lower() != ".fmu" else []
    unpacked = Path(workdir) if workdir is not None else None
    system = load(path, variant, workdir=unpacked / "package" if unpacked and path.suffix == ".ssp" else None)
    twins: dict[str, Path] = {}
    if native:
        folder = native_folder(system) if path.suffix != ".ssp" else system.root and system.root / "native"
        if folder is not None:
            folder = folder / "portable" if portable else folder
            before = {p.name for p in folder.glob("*.fmu")}
            twins = native_twins(system, folder, progress, portable=portable)
            built += [p for p in twins.values() if p.name not in before]
    return system, twins, built
