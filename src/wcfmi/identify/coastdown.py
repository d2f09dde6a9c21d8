"""Coast-down: the resistance over the inertia from a freely rolling chair's wheel angle (models.md §2, K5).

With no hand moment the chair (WSL form, ω = 0) decelerates as v̇ = −(a₀ + a₁ v + a₂ v²) while it rolls: a₀ = F/m_eq
(Coulomb: rolling resistance μ N over the equivalent mass m_eq = m + 2 I_w/r²), a₁ viscous [1/s], a₂ quadratic
(air drag ½ ρ C_dA/m_eq) [1/m]. The chair stops when v reaches 0 and stays there.

- :func:`digiovine`: the baseline (DiGiovine 1997): the wheel angle fitted by a second-order polynomial, a
  constant deceleration; exact for Coulomb only, biased when speed-dependent terms exist.
- :func:`fit_coastdown`: the direct fit of the model's stop: the angle simulated from (θ₀, v₀, a₀[, a₁, a₂]) and
  fitted by least squares, including the stop itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import quad, solve_ivp
from scipy.optimize import least_squares

from wcfmi.errors import InputError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CoastDown:
    """Initial speed v0 [m/s] and the deceleration law a0 [m/s2] + a1 [1/s] v + a2 [1/m] v²."""

    v0: float
    a0: float
    a1: float = 0.0
    a2: float = 0.0

    def deceleration(self, v: float) -> float:
        """−v̇ [m/s2] at speed v [m/s] while rolling."""
        return self.a0 + self.a1 * v + self.a2 * v * v

    @property
    def stop_time(self) -> float:
        """Time to stop [s]: ∫₀^v0 dv / (a0 + a1 v + a2 v²) (Coulomb only: v0/a0)."""
        return float(quad(lambda v: 1.0 / self.deceleration(v), 0.0, self.v0, epsabs=1e-12, epsrel=1e-12)[0])

    @property
    def distance(self) -> float:
        """Distance to stop [m]: ∫₀^v0 v dv / (a0 + a1 v + a2 v²) (Coulomb only: v0²/(2 a0))."""
        return float(quad(lambda v: v / self.deceleration(v), 0.0, self.v0, epsabs=1e-12, epsrel=1e-12)[0])

    def path(self, t: Array) -> Array:
        """Distance rolled [m] at times t [s] from t = 0, zero speed after the stop."""
        def rhs(_: float, z: Array) -> list[float]:
            return [z[1], -self.deceleration(z[1])]

        def stopped(_: float, z: Array) -> float:
            return float(z[1])
        stopped.terminal = True  # type: ignore[attr-defined]
        sol = solve_ivp(rhs, (0.0, float(t[-1]) + 1.0), [0.0, self.v0], events=stopped, dense_output=True,
                        rtol=1e-10, atol=1e-12)
        end = float(sol.t[-1])
        s = np.asarray(sol.sol(np.minimum(t, end))[0], dtype=float)
        return s


def _rolling(theta: Array) -> int:
    """How many samples come before the wheel stops (angle still increasing by more than a tick's worth)."""
    moving = np.nonzero(np.diff(theta) > 1e-9)[0]
    if len(moving) < 3:
        raise InputError("coast-down: the wheel angle does not increase over 3 samples (no rolling)")
    return int(moving[-1]) + 1


def digiovine(t: Array, theta: Array, r: float) -> CoastDown:
    """Constant deceleration from θ(t) ≈ c₀ + c₁ t + c₂ t² over the rolling samples (DiGiovine 1997).

    ``t`` [s] from the start of the coast, ``theta`` the wheel angle [rad], ``r`` the wheel radius [m].
    """
    n = _rolling(theta)
    c2, c1, _ = np.polyfit(t[:n], theta[:n], 2)
    return CoastDown(v0=float(c1 * r), a0=float(-2.0 * c2 * r))


def fit_coastdown(t: Array, theta: Array, r: float, *, viscous: bool = False, quadratic: bool = False) -> CoastDown:
    """Direct fit of the model's stop to the wheel angle [rad] at t [s] (the stop included).

    Starts from :func:`digiovine`; the terms a1 (``viscous``) and a2 (``quadratic``) are fitted only if asked
    (non-negative).
    """
    t = np.asarray(t, dtype=float) - float(t[0])
    theta = np.asarray(theta, dtype=float)
    first = digiovine(t, theta, r)
    terms = [True, True, viscous, quadratic]

    def law(z: Array) -> CoastDown:
        values = iter(z[1:])
        v0, a0, a1, a2 = (next(values) if on else 0.0 for on in terms)
        return CoastDown(float(v0), float(a0), float(a1), float(a2))

    def residuals(z: Array) -> Array:
        return np.asarray(z[0] + law(z).path(t) - theta * r, dtype=float)

    z0 = np.array([theta[0] * r, first.v0, first.a0] + [0.0] * (viscous + quadratic))
    low = [-np.inf, 0.0, 1e-6] + [0.0] * (viscous + quadratic)
    result = least_squares(residuals, z0, bounds=(low, np.inf), x_scale="jac", xtol=1e-12, ftol=1e-12)
    return law(result.x)
