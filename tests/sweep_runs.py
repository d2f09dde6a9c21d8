"""Run functions of the sweep tests, in a module of their own so that Dask workers import them by name.

The tests put this folder on the workers' PYTHONPATH (tests/test_studies_sweep.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np


def noisy_square(params: Mapping[str, Any]) -> dict[str, float]:
    """x² and a noise sample drawn from the run's seed; raises for x < 0 (a failing run)."""
    x = float(params["x"])
    if x < 0:
        raise ValueError(f"x = {x}: must be >= 0")
    return {"square": x * x, "noise": float(np.random.default_rng(params["seed"]).normal())}
