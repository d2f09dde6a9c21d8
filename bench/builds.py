"""Which build a benchmark row measures, named in every row.

The installed wcfmi runs its models compiled with mypyc (or pure, with WCFMI_PURE=1); an FMU carries and runs
the pure sources.
"""

from __future__ import annotations

import importlib
import sys
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path
from types import ModuleType

from wcfmi.fmi.builder import vendored_package


def build_of(module: ModuleType) -> str:
    """``compiled (mypyc)`` or ``pure Python``: how ``module`` runs here."""
    return "compiled (mypyc)" if str(module.__file__).endswith(tuple(EXTENSION_SUFFIXES)) else "pure Python"


def installed_build() -> str:
    """How the installed wcfmi's models run (the stepping contract's module decides)."""
    import wcfmi.models.base

    return build_of(wcfmi.models.base)


def pure_package(folder: Path) -> str:
    """Write the sources an FMU embeds into ``folder`` and make them importable: their package name."""
    vendored = vendored_package()
    vendored.write(folder)
    sys.path.insert(0, str(folder))
    return vendored.name


def pure_module(package: str, name: str) -> ModuleType:
    """``<package>.models.<name>``, the pure-Python copy of a model module."""
    return importlib.import_module(f"{package}.models.{name}")
