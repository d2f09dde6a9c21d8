"""What a fit says and what it assumed: every chair parameter fitted or held, the pair a reader compares, warnings.

An output-error fit (:class:`~wcfmi.identify.output_error.Fit`) frees a few parameters and holds the rest of
:class:`~wcfmi.models.wheelchair.ChairParams` at values that bias it if wrong (C_dA = 0.4 m² on a drag-free trial
moves m_eq by 1.5 %). :func:`estimates` lists each physical parameter as fitted (value, standard error) or held
(value and where it came from); :func:`derived` gives m_eq = m + 2 I_w/r² and F = μ_r N_r + μ_c N_c (W1, the
straight-line resistance with trailing casters, :func:`~wcfmi.models.wheelchair.static_loads`) with their standard
errors by the delta method on the fit's covariance: on a straight trial these two are what the data determine,
while m and μ_r alone correlate at about −0.99. :func:`warnings` says when a value ends at its search bound or
two parameters cannot be told apart.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wcfmi.identify.output_error import BOUNDS, Fit, confusion
from wcfmi.models.wheelchair import ChairParams, static_loads

NOT_PHYSICAL = ("dynamics", "g", "v_eps", "h_max", "v0", "omega0", "x0", "y0", "psi0", "r_h")
"""ChairParams fields that are no property a fit could hold wrongly: the model, constants, numerics, the initial state,
and the handrim radius (the moments are measured about the axle)."""

AT_BOUND = 1e-3
"""A fitted value within this share of its search range from a bound is reported as at the bound."""

CORRELATED = 0.95
"""|correlation| beyond which two fitted parameters are reported as not told apart by the trial."""


@dataclass(frozen=True)
class Estimate:
    """One chair parameter in a fit's report: ``fitted`` (with its standard error) or held (with its ``source``)."""

    name: str
    value: float
    unit: str
    fitted: bool
    stderr: float = math.nan
    source: str = "default"

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit not in ("", "1") else ""
        if not self.fitted:
            return f"{self.name} = {self.value:.4g}{unit} (held: {self.source})"
        if not math.isfinite(self.stderr):
            return f"{self.name} = {self.value:.4g}{unit} (not identifiable)"
        return f"{self.name} = {self.value:.4g} ± {self.stderr:.2g}{unit}"


def estimates(fit: Fit, given: Mapping[str, float] | None = None) -> list[Estimate]:
    """Every physical chair parameter of ``fit``: the fitted ones first, then the held ones with their source.

    ``given`` are the values the user set (source "given"); the others come from the defaults, or from the model
    where it ignores them (WSL and IRE: no yaw inertia, no caster dynamics).
    """
    given = given or {}
    defaults = ChairParams(dynamics=fit.params.dynamics)
    fields = {f.name: f for f in dataclasses.fields(ChairParams)}
    rows = [Estimate(n, float(v), fields[n].metadata["unit"], True, float(s))
            for n, v, s in zip(fit.names, fit.values.tolist(), fit.stderr.tolist(), strict=True)]
    for name, f in fields.items():
        if name in fit.names or name in NOT_PHYSICAL:
            continue
        value = float(getattr(fit.params, name))
        unused = fit.params.dynamics != "WSC" and name in ("J_G", "c_s") and name not in given
        source = ("given" if name in given else "not in the model" if unused else
                  "default" if value == getattr(defaults, name) else "start")
        rows.append(Estimate(name, value, f.metadata["unit"], False, source=source))
    return rows


def covariance(fit: Fit) -> NDArray[np.float64]:
    """The fitted parameters' covariance (NaN rows and columns for the unidentifiable ones)."""
    return np.asarray(fit.correlation * np.outer(fit.stderr, fit.stderr), dtype=float)


@dataclass(frozen=True)
class OtherErrors:
    """Standard errors of a fit from another source than its least squares: per parameter (``names``), m_eq, F.

    The bootstrap's (:class:`~wcfmi.identify.bootstrap.BootstrapFit`) and the calibration's
    (:class:`~wcfmi.identify.calibration.CalibrationErrors`), printed beside the least-squares ones.
    """

    names: tuple[str, ...]
    stderr: NDArray[np.float64]
    m_eq: float
    F: float

    def error(self, name: str) -> float:
        """The standard error of ``name`` (a fitted parameter, ``m_eq`` [kg] or ``F`` [N])."""
        if name == "m_eq":
            return self.m_eq
        if name == "F":
            return self.F
        return float(self.stderr[self.names.index(name)])


def equivalent_mass(p: ChairParams) -> float:
    """m_eq = m + 2 I_w/r² [kg] (W1)."""
    return p.m + 2.0 * p.I_w / p.r**2


def resistance(p: ChairParams) -> float:
    """F = μ_r N_r + μ_c N_c [N]: the straight-line rolling resistance with trailing casters (W1, static loads)."""
    n_r, n_c = static_loads(p)
    return p.mu_r * n_r + p.mu_c * n_c


def derived(fit: Fit) -> dict[str, tuple[float, float]]:
    """(value, standard error) of m_eq [kg] and F [N] by the delta method on the fit's covariance."""
    ok = np.isfinite(fit.stderr)
    cov = covariance(fit)[np.ix_(ok, ok)]
    names = [n for n, keep in zip(fit.names, ok.tolist(), strict=True) if keep]
    out = {}
    for label, f in (("m_eq", equivalent_mass), ("F", resistance)):
        value = f(fit.params)
        gradient = []
        for name in names:
            x = float(getattr(fit.params, name))
            step = 1e-6 * max(abs(x), 1e-3)
            gradient.append((f(fit.params.replace(**{name: x + step})) - value) / step)
        g = np.array(gradient)
        out[label] = (value, math.sqrt(max(float(g @ cov @ g), 0.0)) if len(g) else 0.0)
    return out


def warnings(fit: Fit) -> list[str]:
    """Bounds hit, parameters not identifiable (naming what each is confused with), |ρ| > 0.95 pairs.

    A fitted value at its search bound; a parameter the trial cannot identify, with those it cannot tell it from;
    two fitted parameters the trial cannot tell apart (|ρ| > 0.95).
    """
    found = []
    for name, value in zip(fit.names, fit.values.tolist(), strict=True):
        low, high = BOUNDS[name]
        span = high - low
        for bound, side in ((low, "lower"), (high, "upper")):
            if abs(value - bound) <= AT_BOUND * span:
                found.append(f"{name} = {value:.4g} is at the {side} bound of its search ({low:g} to {high:g}): the "
                             "trial does not determine it; its standard error means nothing")
    for name in fit.unidentifiable:
        found.append(f"{name} is not identifiable: {confusion(name, fit.partners.get(name, ()))}; held at "
                     f"{getattr(fit.params, name):.4g}")
    for i, a in enumerate(fit.names):
        for j in range(i + 1, len(fit.names)):
            rho = float(fit.correlation[i, j])
            if math.isfinite(rho) and abs(rho) > CORRELATED:
                found.append(f"{a} and {fit.names[j]} correlate at {rho:+.3f}: the trial tells only their "
                             "combination (m_eq and F are what it determines); ill-conditioned")
    return found


def correlation_lines(fit: Fit) -> list[str]:
    """The correlation matrix of the fitted parameters, one row each."""
    names = fit.names
    lines = [" " * 8 + "".join(f"{n:>8}" for n in names)]
    for i, n in enumerate(names):
        lines.append(f"{n:<8}" + "".join(f"{fit.correlation[i, j]:>8.3f}" for j in range(len(names))))
    return lines
