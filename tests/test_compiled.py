"""The compiled models (mypyc, setup.py) against their own sources run as plain Python, as inside an FMU.

The FMUs carry the pure sources (``wcfmi.fmi.builder.vendored_package``); the installed package runs the
binaries compiled from the same files. Both must give the same numbers, bit for bit: the same IEEE double
operations in the same order, the same libm.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
from collections.abc import Iterator
from importlib.machinery import EXTENSION_SUFFIXES
from types import ModuleType

import numpy as np
import pytest

import wcfmi.models.base
from wcfmi.fmi.builder import vendored_package

MODELS = [("wheelchair", "Wheelchair"), ("caster", "CasterEstimator"), ("motor", "MotorPlant"),
          ("compensator", "Compensator"), ("biofeedback", "Biofeedback"),
          ("propulsion.synthetic", "SyntheticUser")]


@pytest.fixture(scope="module")
def pure(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The package name of a pure-Python copy of wcfmi's models, importable for this module's tests."""
    folder, vendored = tmp_path_factory.mktemp("pure"), vendored_package()
    vendored.write(folder)
    sys.path.insert(0, str(folder))
    yield vendored.name
    sys.path.remove(str(folder))


def compiled(module: ModuleType) -> bool:
    return any(str(module.__file__).endswith(suffix) for suffix in EXTENSION_SUFFIXES)


def test_the_installed_models_are_the_compiled_ones() -> None:
    """Unless an install opted out (WCFMI_PURE), the tests below compare binaries with sources."""
    if os.environ.get("WCFMI_PURE"):
        pytest.skip("pure-Python install (WCFMI_PURE)")
    for name, _ in MODELS:
        assert compiled(importlib.import_module(f"wcfmi.models.{name}")), name
    assert compiled(wcfmi.models.base)


def inputs(model_class: type, t: np.ndarray) -> dict[str, np.ndarray]:
    """Smooth, pushing-like series for every input: a rectified sine per input, each its own phase [SI]."""
    return {name: 8.0 * np.maximum(np.sin(2 * math.pi * 0.9 * t + k), -0.2) + k
            for k, name in enumerate(model_class.Inputs._fields)}


@pytest.mark.parametrize(("module", "cls"), MODELS)
def test_compiled_and_pure_give_the_same_numbers(pure: str, module: str, cls: str) -> None:
    t = np.arange(0.0, 3.0, 1e-3)
    fast = getattr(importlib.import_module(f"wcfmi.models.{module}"), cls)()
    slow_module = importlib.import_module(f"{pure}.models.{module}")
    assert not compiled(slow_module)
    slow = getattr(slow_module, cls)()
    a, b = fast.simulate(t, **inputs(type(fast), t)).array, slow.simulate(t, **inputs(type(slow), t)).array
    assert a.dtype.names == b.dtype.names
    for name in a.dtype.names:
        assert np.all(np.isfinite(a[name])), name
        np.testing.assert_array_equal(a[name], b[name], err_msg=f"{cls}.{name}")
    assert max(np.ptp(a[name]) for name in a.dtype.names[1:]) > 0.0  # the run moved
