"""The extraction cache: each FMU unpacked once, keyed by its contents and instance name, reused by later runs."""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import tempfile
from pathlib import Path

logger = logging.getLogger(__name__)

CACHE_ENTRIES = 64
"""Extracted FMUs kept in :func:`fmu_cache` (the least recently used beyond that are removed)."""


def fmu_cache() -> Path:
    """Where :func:`open_system` keeps extracted FMUs (:func:`extracted`).

    ``$WCFMI_CACHE``, else ``$XDG_CACHE_HOME/wcfmi``, else ``~/.cache/wcfmi``; then ``fmus/``.
    """
    base = os.environ.get("WCFMI_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "wcfmi"
    return Path(base) / "fmus"


def extracted(fmu: Path, name: str) -> Path | None:
    """``fmu`` extracted once into :func:`fmu_cache`, keyed by its contents and the instance name.

    A run then starts on a folder that is already there, with the ``__pycache__`` of a Python FMU's sources
    (extracting and compiling them anew took most of a second). One folder per instance name, so two
    instances of one FMU still load two copies of its binary, as from a run folder. ``None`` if the cache
    cannot be written (the caller extracts into the run's folder).
    """
    from fmpy import extract

    digest = hashlib.sha256(fmu.read_bytes()).hexdigest()[:16]
    folder = fmu_cache() / f"{fmu.stem}-{digest}-{name}"
    if folder.is_dir():
        os.utime(folder)  # recently used: kept by the pruning
        return folder
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        partial = Path(tempfile.mkdtemp(prefix=f".{folder.name}-", dir=folder.parent))
    except OSError as err:
        logger.info("no FMU cache (%s): extracting %s into the run's folder", err, fmu.name)
        return None
    try:
        extract(str(fmu), unzipdir=str(partial))
        partial.rename(folder)  # atomic: a run started at the same time sees all of it or nothing
    except OSError:
        if not folder.is_dir():  # else the other run renamed first: use its folder
            raise
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    entries = sorted((p for p in folder.parent.iterdir() if not p.name.startswith(".")), key=os.path.getmtime)
    for old in entries[:-CACHE_ENTRIES]:
        shutil.rmtree(old, ignore_errors=True)
    return folder
