"""Coast-down: the resistance over the inertia from a freely rolling chair's wheel angle (models.md §2, K5).

With no hand moment the chair (WSL form, ω = 0) decelerates as v̇ = −(a₀ + a₁ v + a₂ v²) while it rolls: a₀ = F/m_eq
(Coulomb: rolling resistance μ N over the equivalent mass m_eq = m + 2 I_w/r²), a₁ viscous [1/s], a₂ quadratic
(air drag ½ ρ C_dA/m_eq) [1/m]. The chair stops when v reaches 0 and stays there.

- :func:`digiovine`: the baseline (DiGiovine 1997): the wheel angle fitted by a second-order polynomial, a
  constant deceleration; exact for Coulomb only, biased when speed-dependent terms exist.
- :func:`fit_coastdown`: the direct fit of the model's stop: the angle simulated from (θ₀, v₀, a₀[, a₁, a₂]) and
  fitted by least squares, including the stop itself.

Both return a :class:`CoastDownFit`: the law with the standard errors of its terms (least squares: the residuals'
variance times the inverse of the normal matrix) and the residuals' RMS. The stop is found in the angle itself,
robust to encoder noise (:func:`rolling_samples`): a sample rolls while the angle is below its final value by more
than the noise's band, the noise measured from the angle's second differences. a₀ is F/m_eq: F needs m_eq
(:meth:`CoastDown.resistance`).
"""

from __future__ import annotations

import math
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

    def resistance(self, m_eq: float) -> float:
        """The rolling resistance F = m_eq a0 [N] for the equivalent mass m_eq = m + 2 I_w/r² [kg] (W1)."""
        return m_eq * self.a0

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


TERMS = ("v0", "a0", "a1", "a2")
"""The law's terms, in the order of :attr:`CoastDownFit.stderr`."""


@dataclass(frozen=True)
class CoastDownFit(CoastDown):
    """A fitted law, with the standard error of each term (NaN where the term is held at 0).

    ``rms`` [m] is the RMS of the residual rolled distance r θ − s(t); ``rolling`` the samples before the stop.
    """

    stderr: tuple[float, float, float, float] = (math.nan,) * 4
    rms: float = math.nan
    rolling: int = 0

    def error(self, term: str) -> float:
        """The standard error of ``term`` (one of :data:`TERMS`)."""
        return self.stderr[TERMS.index(term)]


def noise_level(theta: Array) -> float:
    """σ of the angle's measurement noise [rad], from its second differences (robust: their MAD/0.6745/√6).

    A smooth motion sampled fast has second differences far below the noise; white noise of σ gives second
    differences of σ√6. Encoder quantisation (q = 2π/4096) reads as about q/√12 where it flickers, and as 0 on a
    clean ramp; the tick itself is added to the band by :func:`rolling_samples`.
    """
    second = np.diff(theta, 2)
    return float(np.median(np.abs(second - np.median(second)))) / 0.6745 / math.sqrt(6.0)


def rolling_samples(theta: Array, *, tick: float = 2.0 * math.pi / 4096) -> int:
    """How many samples come before the wheel stops, robust to encoder noise and quantisation.

    The final angle is the median of the last 5 % of the samples (at least 5); a sample rolls while the angle is
    below it by more than the band 4σ + tick (:func:`noise_level`). A wheel still rolling at the end rolls
    throughout. Near the stop the angle approaches its final value as a₀ (t_s − t)²/(2 r): the band cuts off the
    last sqrt(2 r band / a₀) seconds, which carry no information on a constant deceleration.
    """
    n = len(theta)
    tail = theta[-max(5, n // 20):]
    final = float(np.median(tail))
    band = 4.0 * noise_level(theta) + tick
    if float(tail.max() - tail.min()) > 2.0 * band:  # the tail still rolls: no stop in the record
        return n
    below = np.flatnonzero(theta < final - band)
    if len(below) < 3:
        raise InputError(f"coast-down: the wheel angle rises by less than the noise band ({band:.3g} rad) before "
                         "it settles: no rolling to fit")
    return int(below[-1]) + 1


def _stderr(jacobian: Array, residuals: Array) -> Array:
    """Standard errors of least squares: sqrt(diag((JᵀJ)⁻¹) · RSS/(n − p))."""
    n, p = jacobian.shape
    variance = float(residuals @ residuals) / max(n - p, 1)
    try:
        return np.asarray(np.sqrt(np.diag(np.linalg.inv(jacobian.T @ jacobian)) * variance), dtype=float)
    except np.linalg.LinAlgError:
        return np.full(p, math.inf)


def digiovine(t: Array, theta: Array, r: float) -> CoastDownFit:
    """Constant deceleration from θ(t) ≈ c₀ + c₁ t + c₂ t² over the rolling samples (DiGiovine 1997).

    ``t`` [s] from the start of the coast, ``theta`` the wheel angle [rad], ``r`` the wheel radius [m].
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    n = rolling_samples(theta)
    basis = np.column_stack([t[:n] ** 2, t[:n], np.ones(n)])
    coefficients, *_ = np.linalg.lstsq(basis, theta[:n], rcond=None)
    c2, c1, _ = coefficients
    se = _stderr(basis, basis @ coefficients - theta[:n])
    rms = r * math.sqrt(float(np.mean((basis @ coefficients - theta[:n]) ** 2)))
    return CoastDownFit(v0=float(c1 * r), a0=float(-2.0 * c2 * r),
                        stderr=(float(se[1] * r), float(2.0 * se[0] * r), math.nan, math.nan), rms=rms, rolling=n)


def fit_coastdown(t: Array, theta: Array, r: float, *, viscous: bool = False,
                  quadratic: bool = False) -> CoastDownFit:
    """Direct fit of the model's stop to the wheel angle [rad] at t [s] (the stop included).

    Starts from :func:`digiovine`; the terms a1 (``viscous``) and a2 (``quadratic``) are fitted only if asked
    (non-negative). The standard errors are those of least squares at the optimum (module docstring).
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
    fitted = law(result.x)
    se = iter(_stderr(np.asarray(result.jac, dtype=float), np.asarray(result.fun, dtype=float))[1:])
    stderr = tuple(float(next(se)) if on else math.nan for on in terms)
    return CoastDownFit(fitted.v0, fitted.a0, fitted.a1, fitted.a2, stderr=(stderr[0], stderr[1], stderr[2],
                        stderr[3]), rms=math.sqrt(float(np.mean(np.asarray(result.fun) ** 2))), rolling=first.rolling)
