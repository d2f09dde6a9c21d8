"""The compiled models (mypyc, setup.py) against their own sources run as plain Python, as inside an FMU.

The FMUs carry the pure sources (``wcfmi.fmi.builder.vendored_package``); the installed package runs the
binaries compiled from the same files. Both must give the same numbers, bit for bit: the same IEEE double
operations in the same order, the same libm. Where nothing is compiled (``WCFMI_PURE=1``, or a source tree
without the binaries) there is nothing to compare: the comparisons skip, saying so.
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

from conftest import needs

needs("pythonfmu")

from wcfmi.fmi.builder import vendored_package  # noqa: E402

KERNELS = ("base", "wheelchair", "caster", "motor", "compensator", "biofeedback", "hand", "pushrim",
           "propulsion.synthetic", "propulsion.playback")  # what setup.py compiles, under wcfmi.models
MODELS = [("wheelchair", "Wheelchair"), ("caster", "CasterEstimator"), ("motor", "MotorPlant"),
          ("compensator", "Compensator"), ("biofeedback", "Biofeedback"),
          ("propulsion.synthetic", "SyntheticUser")]


def compiled(module: ModuleType) -> bool:
    return any(str(module.__file__).endswith(suffix) for suffix in EXTENSION_SUFFIXES)


def installed(name: str) -> ModuleType:
    return importlib.import_module(f"wcfmi.models.{name}")


def test_the_installed_models_are_the_compiled_ones() -> None:
    """Unless the install opted out (WCFMI_PURE), every module setup.py compiles must be the binary."""
    if os.environ.get("WCFMI_PURE"):
        pytest.skip("pure-Python install (WCFMI_PURE): no binaries to check")
    pure = [f"{installed(name).__name__} ({installed(name).__file__})" for name in KERNELS
            if not compiled(installed(name))]
    assert not pure, (f"WCFMI_PURE is unset, so the models should be compiled, but these run as pure Python: "
                      f"{', '.join(pure)}; reinstall (pip install -e .) or set WCFMI_PURE=1")


@pytest.fixture(scope="module")
def pure(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The package name of a pure-Python copy of wcfmi's models, importable for this module's tests."""
    folder, vendored = tmp_path_factory.mktemp("pure"), vendored_package()
    vendored.write(folder)
    sys.path.insert(0, str(folder))
    yield vendored.name
    sys.path.remove(str(folder))


def inputs(model_class: type, t: np.ndarray) -> dict[str, np.ndarray]:
    """Smooth, pushing-like series for every input: a rectified sine per input, each its own phase [SI]."""
    return {name: 8.0 * np.maximum(np.sin(2 * math.pi * 0.9 * t + k), -0.2) + k
            for k, name in enumerate(model_class.Inputs._fields)}


def comparison(module: str, cls: str) -> object:
    """The parameters of one comparison, skipped when the installed module is itself the pure source."""
    source = installed(module)
    return pytest.param(module, cls, id=cls, marks=pytest.mark.skipif(
        not compiled(source), reason=f"models not compiled: nothing to compare ({source.__file__} is the source)"))


@pytest.mark.parametrize(("module", "cls"), [comparison(module, cls) for module, cls in MODELS])
def test_compiled_and_pure_give_the_same_numbers(pure: str, module: str, cls: str) -> None:
    t = np.arange(0.0, 3.0, 1e-3)
    fast = getattr(installed(module), cls)()
    slow_module = importlib.import_module(f"{pure}.models.{module}")
    assert not compiled(slow_module)
    slow = getattr(slow_module, cls)()
    a, b = fast.simulate(t, **inputs(type(fast), t)).array, slow.simulate(t, **inputs(type(slow), t)).array
    assert a.dtype.names == b.dtype.names
    for name in a.dtype.names:
        assert np.all(np.isfinite(a[name])), name
        np.testing.assert_array_equal(a[name], b[name], err_msg=f"{cls}.{name}")
    assert max(np.ptp(a[name]) for name in a.dtype.names[1:]) > 0.0  # the run moved
