"""The stability map: the haptic loop with the user over a grid of virtual mass × yaw inertia (models.md §3).

Each grid point is one run (:func:`stability_point`): the spectral radius of the linearised sampled loop,
:func:`wcfmi.models.merit.spectral_radius` (hand + virtual chair + compensator + plant, every delay of the
co-simulation), stable below 1. The runs go through :func:`wcfmi.studies.sweep.sweep`, so a map is computed in
this process or on a Dask cluster alike. :func:`minimal_inertias` locates the minimal mass and yaw inertia on
the grid (the stable set is the corner m > m_c, J > J_c: the common and differential modes decouple);
:func:`plot_stability_map` draws it with the paper's limits (18 kg, 1 kg·m²) marked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from wcfmi.errors import InputError
from wcfmi.models import merit

if TYPE_CHECKING:
    import pandas as pd

PAPER_LIMITS = (18.0, 1.0)
"""Minimal simulated mass [kg] and yaw inertia [kg.m2] the TMech 2014 ergometer needed (models.md §3)."""


def grid(masses: ArrayLike, yaw_inertias: ArrayLike) -> list[dict[str, float]]:
    """The runs of a map: one ``{"m": kg, "J": kg.m2}`` per grid point, masses varying slowest."""
    return [{"m": float(m), "J": float(J)} for m in np.asarray(masses, dtype=np.float64)
            for J in np.asarray(yaw_inertias, dtype=np.float64)]


def stability_point(params: Mapping[str, Any]) -> dict[str, float]:
    """``radius`` [1] of the loop at ``params["m"]`` [kg], ``params["J"]`` [kg.m2] (step ``h`` [s], default 1 ms)."""
    return {"radius": merit.spectral_radius(float(params["m"]), float(params["J"]), h=float(params.get("h", 1e-3)))}


def minimal_inertias(table: pd.DataFrame) -> tuple[float, float]:
    """The smallest grid mass [kg] and yaw inertia [kg.m2] of the stable corner of a map's ``table``.

    m_min: the smallest mass from which every larger mass is stable at the largest yaw inertia of the grid;
    J_min likewise at the largest mass. Raises :class:`~wcfmi.errors.InputError` if the map has failed runs or
    no stable point there.
    """
    failed = table[table["error"] != ""]
    if len(failed):
        raise InputError(f"stability map: {len(failed)} run(s) failed, e.g. m = {failed['m'].iloc[0]} kg, "
                         f"J = {failed['J'].iloc[0]} kg.m2: {failed['error'].iloc[0]}")
    stable = table.assign(stable=table["radius"] < 1.0)

    def lowest(edge: pd.DataFrame, column: str) -> float:
        ordered = edge.sort_values(column)
        flags = ordered["stable"].to_numpy()
        if not flags[-1]:
            raise InputError(f"stability map: unstable at the largest {column} = {ordered[column].iloc[-1]:g}")
        k = len(flags) - 1
        while k > 0 and flags[k - 1]:
            k -= 1
        return float(ordered[column].iloc[k])

    return (lowest(stable[stable["J"] == stable["J"].max()], "m"),
            lowest(stable[stable["m"] == stable["m"].max()], "J"))


def plot_stability_map(table: pd.DataFrame, path: str | Path, *, title: str = "") -> Path:
    """Draw the map (log axes, the spectral radius in colour, the boundary ρ = 1, the minima, the paper's limits).

    Writes a PNG at ``path`` and returns it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import TwoSlopeNorm

    ms, Js = np.unique(table["m"].to_numpy()), np.unique(table["J"].to_numpy())
    radius = table.pivot(index="m", columns="J", values="radius").loc[ms, Js].to_numpy()
    m_min, J_min = minimal_inertias(table)
    fig, ax = plt.subplots(figsize=(7.0, 5.5), layout="constrained")
    excess = radius - 1.0
    norm = TwoSlopeNorm(0.0, vmin=min(float(excess.min()), -1e-12), vmax=max(float(excess.max()), 1e-12))
    mesh = ax.pcolormesh(Js, ms, excess, shading="nearest", cmap="RdBu_r", norm=norm)
    fig.colorbar(mesh, ax=ax, label="spectral radius ρ − 1  (red: unstable, blue: stable)")
    ax.contour(Js, ms, radius, levels=[1.0], colors="k", linewidths=1.5)
    ax.axhline(m_min, color="k", ls="--", lw=1)
    ax.axvline(J_min, color="k", ls="--", lw=1)
    ax.plot(*PAPER_LIMITS[::-1], marker="*", ms=14, color="gold", mec="k", ls="none",
            label=f"paper's minimum ({PAPER_LIMITS[0]:g} kg, {PAPER_LIMITS[1]:g} kg·m²)")
    ax.plot(J_min, m_min, marker="o", color="k", ls="none", label=f"located: m ≥ {m_min:.3g} kg, J ≥ {J_min:.3g} kg·m²")
    ax.set(xscale="log", yscale="log", xlabel="virtual yaw inertia J [kg·m²]", ylabel="virtual mass m [kg]",
           title=title or "stability of the loop with the user (spectral radius of the sampled loop)")
    ax.legend(loc="lower right")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def log_grid(text: str, *, name: str, unit: str) -> Sequence[float]:
    """Values of ``LO:HI:N`` (N log-spaced values from LO to HI), the map's axes on the command line."""
    try:
        lo_text, hi_text, n_text = text.split(":")
        lo, hi, n = float(lo_text), float(hi_text), int(n_text)
    except ValueError as err:
        raise InputError(f"{name} = {text!r}: expected LO:HI:N, e.g. 1:100:25 ({unit})") from err
    if not (0.0 < lo < hi < math.inf and n >= 2):
        raise InputError(f"{name} = {text!r} {unit}: needs 0 < LO < HI < inf and N >= 2")
    return [float(v) for v in np.geomspace(lo, hi, n)]
