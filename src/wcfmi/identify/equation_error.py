"""Equation error: (W1), (W2) solved for θ by linear least squares on a recording (models.md §2, thesis 4.4.1).

(W1), (W2) are linear in θ = [m_eq, m x_G, μ_r N_r, μ_c N_c, J_eff] once v, v̇, ω, ω̇, the caster angles and the
signs of the contact speeds are known::

    m_eq v̇ − m x_G ω² + μ_r N_r (s_L + s_R)/2 + μ_c N_c Σ k_i s(u_i) cos φ_i           = (M_L + M_R)/r − F_air
    J_eff ω̇ + m x_G v ω + μ_r N_r b (s_R − s_L)/2 + μ_c N_c Σ k_i s(u_i) a_ω,i             = b (M_R − M_L)/r

with s_L,R = s(v ∓ b ω), k_i = (x_s − d)/(2 (x_s − d cos φ_i)) each caster's share of the trailing N_c at its
contact (models.md §0; the rear load's own change with φ, second order, is left out), a_ω,i = x_s sin φ_i ∓ y_s
cos φ_i. Speeds are low-passed by a zero-lag filter (Butterworth, scipy.signal.filtfilt) and differentiated.

Why it fails on noisy acceleration: v̇ is a regressor, not only the target. Noise in it (differentiation
multiplies the speed noise by the frequency) is an error in the variables, which least squares answers by
shrinking m_eq (attenuation by var(v̇)/(var(v̇) + var(noise))); the filter trades that bias against lag-free
smoothing. The columns that carry no signal in a trial (ω² and ω̇ on a straight line; the caster column, a
copy of the rear one while the casters trail) are found by QR with pivoting and left out, and the condition
number of what is kept is reported: a large one means the trial cannot separate those terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.signal import butter, filtfilt

from wcfmi.identify.trial import Trial
from wcfmi.models.caster import CasterEstimator, CasterParams
from wcfmi.models.wheelchair import ChairParams, body_velocity

Array = NDArray[np.float64]

THETA = ("m_eq", "m_xG", "muN_r", "muN_c", "J_eff")
"""The unknowns: m_eq [kg], m x_G [kg.m], μ_r N_r [N], μ_c N_c [N], J_eff [kg.m2]."""

_RANK = 1e-8


@dataclass(frozen=True)
class EquationErrorFit:
    """θ (NaN where the trial does not determine it), the condition number of the kept columns, residual RMS.

    Where the caster and rear columns coincide (casters trailing all along), ``muN_r`` holds their sum.
    """

    theta: Array
    kept: tuple[str, ...]
    condition: float
    rms: float
    acceleration_noise: float

    def value(self, name: str) -> float:
        """One entry of θ by its name in :data:`THETA`."""
        return float(self.theta[THETA.index(name)])


def zero_lag(x: Array, rate: float, cutoff: float) -> Array:
    """Low-pass x without lag: 2nd-order Butterworth at ``cutoff`` [Hz] forwards and backwards (filtfilt)."""
    b, a = butter(2, cutoff / (0.5 * rate))
    return np.asarray(filtfilt(b, a, x), dtype=float)


def fit_equation_error(trial: Trial, chair: ChairParams, *, cutoff: float = 4.0) -> EquationErrorFit:
    """Solve (W1), (W2) for θ on the trial; geometry (r, b, x_s, y_s, d), v_ε and air drag from ``chair``.

    One measured wheel (symmetric pushing): (W1) only. ``acceleration_noise`` is RMS(v̇ raw − v̇ filtered)/RMS(v̇
    filtered) [1], the raw v̇ from a plain difference of the measured speed: how noisy the regressor would be
    without the filter.
    """
    rate = trial.rate
    v_raw, w_raw = body_velocity(trial.omega_L, trial.omega_R, chair.r, chair.b)
    v, w = zero_lag(v_raw, rate, cutoff), zero_lag(w_raw, rate, cutoff)
    v_dot, w_dot = np.gradient(v, trial.time), np.gradient(w, trial.time)
    noise = float(np.sqrt(np.mean((np.gradient(v_raw, trial.time) - v_dot) ** 2) / np.mean(v_dot**2)))
    m_l, m_r = zero_lag(trial.M_L, rate, cutoff), zero_lag(trial.M_R, rate, cutoff)
    eps = chair.v_eps * 100.0  # the filtered speeds are not exact: a wider sign than the model's
    s_l, s_r = np.tanh((v - chair.b * w) / eps), np.tanh((v + chair.b * w) / eps)
    phi_l, phi_r = _caster_angles(chair, trial, v, w)
    cols_v = [v_dot, -(w**2), 0.5 * (s_l + s_r), np.zeros_like(v), np.zeros_like(v)]
    cols_w = [np.zeros_like(v), v * w, 0.5 * chair.b * (s_r - s_l), np.zeros_like(v), w_dot]
    for phi, y in ((phi_l, chair.y_s), (phi_r, -chair.y_s)):
        c, s = np.cos(phi), np.sin(phi)
        share = (chair.x_s - chair.d) / (2.0 * (chair.x_s - chair.d * c))
        u = (v - w * y) * c + w * chair.x_s * s
        cols_v[3] = cols_v[3] + share * np.tanh(u / eps) * c
        cols_w[3] = cols_w[3] + share * np.tanh(u / eps) * (chair.x_s * s - y * c)
    drag = 0.5 * chair.rho * chair.CdA * v * np.abs(v)
    rows_v, rhs_v = np.column_stack(cols_v), (m_l + m_r) / chair.r - drag
    if len(trial.measured) == 2:
        design = np.vstack([rows_v, np.column_stack(cols_w)])
        rhs = np.concatenate([rhs_v, chair.b * (m_r - m_l) / chair.r])
    else:
        design, rhs = rows_v, rhs_v
    norms = np.linalg.norm(design, axis=0)
    scaled = design / np.where(norms > 0.0, norms, 1.0)
    _, r_factor, pivots = scipy.linalg.qr(scaled, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r_factor))
    rank = int(np.sum(diag > _RANK * max(diag[0], 1e-300)))
    kept = sorted(int(j) for j in pivots[:rank] if norms[j] > 0.0)
    lumped = THETA.index("muN_r"), THETA.index("muN_c")
    if lumped[1] in kept and lumped[0] not in kept:  # trailing casters: one resistance, named the rear's (the sum)
        kept = sorted({*kept} - {lumped[1]} | {lumped[0]})
    solution, *_ = np.linalg.lstsq(design[:, kept], rhs, rcond=None)
    theta = np.full(len(THETA), math.nan)
    theta[kept] = solution
    condition = float(np.linalg.cond(scaled[:, kept]))
    rms = float(np.sqrt(np.mean((design[:, kept] @ solution - rhs) ** 2)))
    return EquationErrorFit(theta, tuple(THETA[j] for j in kept), condition, rms, noise)


def _caster_angles(chair: ChairParams, trial: Trial, v: Array, w: Array) -> tuple[Array, Array]:
    """The casters' angles along the trial from the estimator (C1) fed by the filtered wheel speeds."""
    estimator = CasterEstimator(CasterParams.matching(chair, phi_L0=trial.phi_L0, phi_R0=trial.phi_R0))
    omega_l, omega_r = ((v - chair.b * w) / chair.r).tolist(), ((v + chair.b * w) / chair.r).tolist()
    state = estimator.initial_state()
    phi_l, phi_r = np.empty(len(v)), np.empty(len(v))
    phi_l[0], phi_r[0] = state.phi_L, state.phi_R
    for k, h in enumerate(np.diff(trial.time).tolist()):
        state, _ = estimator.step(state, (omega_l[k], omega_r[k], 0.0, 0.0), h)
        phi_l[k + 1], phi_r[k + 1] = state.phi_L, state.phi_R
    return phi_l, phi_r
