"""Pure physics of the ergometer and the virtual wheelchair: no FMI, no I/O.

Every model follows the stepping contract of :mod:`wcfmi.models.base`. An install compiles the stepping
models with mypyc (``setup.py``; ``WCFMI_PURE=1`` opts out); FMUs carry and run the same sources as plain
Python. An editable install compiles in place, so a source edited after its build would silently lose to its
stale binary: importing refuses that, naming the file.
"""

from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path


def _refuse_stale_binaries(folder: Path) -> None:
    for suffix in EXTENSION_SUFFIXES:
        for binary in folder.rglob(f"*{suffix}"):
            source = binary.with_name(binary.name[: -len(suffix)] + ".py")
            if source.is_file() and source.stat().st_mtime > binary.stat().st_mtime:
                raise ImportError(f"{source} changed after it was compiled to {binary.name}: rebuild with "
                                  "`make` (or `pip install --no-deps -e .`)")


_refuse_stale_binaries(Path(__file__).parent)
