"""wcfmi: FMI co-simulation components of a haptic wheelchair ergometer.

The physics lives in :mod:`wcfmi.models` (pure Python and numpy, no FMI); conventions and equation numbers
follow ``docs/models.md`` (body frame at the rear-axle midpoint, x forward, y left, SI units).

An editable install compiles the models in place (``setup.py``), so a model source edited after its build would
silently lose to its stale binary: importing wcfmi refuses that, naming the file.

A run of an SSP system (or a bare FMU) is one call: :func:`wcfmi.simulation.simulate`.
"""

from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path

from wcfmi.errors import StaleBuildError

__version__ = "0.1.0"


def _refuse_stale_binaries(folder: Path) -> None:
    for suffix in EXTENSION_SUFFIXES:
        for binary in folder.rglob(f"*{suffix}"):
            source = binary.with_name(binary.name[: -len(suffix)] + ".py")
            if source.is_file() and source.stat().st_mtime > binary.stat().st_mtime:
                raise StaleBuildError(f"{source} changed after it was compiled to {binary.name}: rebuild with "
                                      "`make` (or `pip install --no-deps -e .`)")


_refuse_stale_binaries(Path(__file__).parent / "models")
