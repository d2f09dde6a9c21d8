"""The virtual wheelchair-user: straight-line (WSL), independent-roller (IRE) and straight-and-curvilinear (WSC).

Conventions (models.md §0): body frame at O, the midpoint of the rear axle, x forward, y left; yaw rate
ω > 0 turning left; wheel speeds ω_L, ω_R > 0 rolling forward; hand moments M_L, M_R > 0 pushing forward;
caster angles φ CCW from body x (0 = trailing behind the swivel). SI units.

The three models share one form: a diagonal inertia in (v, ω), the hand moments as generalised forces, and
resistances that each act along one contact velocity ``w_k = a_v v + a_ω ω``::

    M q̇ = Q_hand + Q_gyro + Q_air + Q_slope − Σ_k F_k s(w_k) (a_v, a_ω)_k,       q = (v, ω)

- WSC (W1, W2): M = diag(m + 2I_w/r², J_O + 2I_w b²/r²); gyroscopic terms ± m x_G; rear wheels
  (a = (1, ∓b)), casters along their heading (a = (cos φ, x_s sin φ ∓ y_s cos φ)), optional yaw scrub (a = (0, 1)).
- IRE: two uncoupled wheels (m/2 + I_w/r²) v̇_i = M_i/r − f_i; in (v, ω) form M = diag(m_eq, m_eq b²), every
  resistance split equally on the wheels.
- WSL: (W1) with ω ≡ 0, φ ≡ 0.

s(u) = tanh(u / v_ε) is the smooth sign. The step is backward Euler in (v, ω) with the resistances implicit
(solved by damped Newton, see ``Wheelchair._newton``), so that a small v_ε — small enough for the Coulomb
figures K5, K6 to hold to four digits — is stable at any step and the chair comes to rest without chattering;
inputs are held over the step, which is cut into sub-steps of at most ``h_max``. Pose and wheel angles follow
by the trapezoidal rule of the speeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

from wcfmi.errors import ParameterError
from wcfmi.models.base import Model, Parameters, param, signal

DYNAMICS = ("WSC", "WSL", "IRE")

FloatOrArray = Any
"""A float or a numpy array: the kinematics serve single steps and whole recordings alike."""


@dataclass(frozen=True)
class ChairParams(Parameters):
    """Wheelchair + user parameters (defaults: models.md §0, a typical adult on an everyday chair)."""

    dynamics: str = param("WSC", "1", "dynamic model: WSC (curvilinear, casters), WSL (straight line), "
                       "IRE (independent rollers)", choices=DYNAMICS)
    m: float = param(90.0, "kg", "mass of user + chair, rear wheels included", gt=0.0)
    J_G: float = param(5.0, "kg.m2", "yaw inertia of user + chair about the centre of mass", gt=0.0)
    x_G: float = param(0.10, "m", "centre of mass ahead of the rear-axle midpoint O", ge=0.0)
    I_w: float = param(0.10, "kg.m2", "spin inertia of one rear wheel", ge=0.0)
    r: float = param(0.30, "m", "rear wheel radius", gt=0.0)
    r_h: float = param(0.27, "m", "handrim radius", gt=0.0)
    b: float = param(0.28, "m", "half rear track (track = 2 b)", gt=0.0)
    x_s: float = param(0.45, "m", "caster swivel axes ahead of O", gt=0.0)
    y_s: float = param(0.25, "m", "caster swivel axes left/right of O", ge=0.0)
    d: float = param(0.05, "m", "caster trail (swivel axis to contact point)", gt=0.0)
    r_c: float = param(0.0635, "m", "caster wheel radius", gt=0.0)
    mu_r: float = param(0.010, "1", "rolling resistance coefficient of the rear wheels", ge=0.0)
    mu_c: float = param(0.020, "1", "rolling resistance coefficient of the casters", ge=0.0)
    CdA: float = param(0.4, "m2", "frontal drag area", ge=0.0)
    rho: float = param(1.2, "kg/m3", "air density", ge=0.0)
    slope: float = param(0.0, "rad", "floor slope along the path, uphill > 0", gt=-math.pi / 2, lt=math.pi / 2)
    c_s: float = param(0.0, "m", "yaw scrub arm: scrub torque = c_s N_r s(ω) (0: none)", ge=0.0)
    g: float = param(9.81, "m/s2", "gravitational acceleration", gt=0.0)
    v_eps: float = param(1e-4, "m/s", "speed scale of the smooth sign tanh(u/v_eps) of Coulomb resistances",
                         gt=0.0)
    h_max: float = param(1e-3, "s", "largest internal sub-step", gt=0.0)
    v0: float = param(0.0, "m/s", "initial forward speed of O (the chair already rolling at the start)")
    omega0: float = param(0.0, "rad/s", "initial yaw rate, > 0 turning left (0 for WSL)")
    x0: float = param(0.0, "m", "initial position of O, floor x")
    y0: float = param(0.0, "m", "initial position of O, floor y")
    psi0: float = param(0.0, "rad", "initial heading of body x from floor x, CCW")

    def check(self) -> None:
        """Cross-field checks: the casters' contacts ahead of O, the centre of mass between them and the rear axle.

        WSL does not turn.
        """
        if self.d >= self.x_s:
            raise ParameterError(f"ChairParams.d = {self.d!r} m: must be < x_s = {self.x_s!r} m "
                                 "(the casters' contacts ahead of the rear axle)")
        if self.x_G > self.x_s - self.d:
            raise ParameterError(f"ChairParams.x_G = {self.x_G!r} m: must be <= x_s - d = {self.x_s - self.d!r} m "
                                 "(centre of mass behind the trailing casters' contacts, else the caster load "
                                 "exceeds the weight)")
        if self.dynamics == "WSL" and self.omega0 != 0.0:
            raise ParameterError(f"ChairParams.omega0 = {self.omega0!r} rad/s: must be 0 with dynamics = WSL "
                                 "(the straight-line model has no yaw)")


class ChairState(NamedTuple):
    """Speeds, pose and wheel angles."""

    v: float = 0.0
    omega: float = 0.0
    x: float = 0.0
    y: float = 0.0
    psi: float = 0.0
    theta_L: float = 0.0
    theta_R: float = 0.0


class ChairInputs(NamedTuple):
    """Hand moments and caster angles."""

    M_L: float = signal(0.0, "N.m", "hand moment on the left wheel about its axle, > 0 pushing forward")
    M_R: float = signal(0.0, "N.m", "hand moment on the right wheel about its axle, > 0 pushing forward")
    phi_L: float = signal(0.0, "rad", "left caster angle, CCW from body x, 0 trailing straight (WSC only)")
    phi_R: float = signal(0.0, "rad", "right caster angle, CCW from body x, 0 trailing straight (WSC only)")


class ChairOutputs(NamedTuple):
    """Wheel speeds and angles, chair speeds and pose."""

    omega_L: float = signal(0.0, "rad/s", "left rear wheel angular velocity, > 0 rolling forward")
    omega_R: float = signal(0.0, "rad/s", "right rear wheel angular velocity, > 0 rolling forward")
    theta_L: float = signal(0.0, "rad", "left rear wheel angle (continuous)")
    theta_R: float = signal(0.0, "rad", "right rear wheel angle (continuous)")
    v: float = signal(0.0, "m/s", "forward speed of the rear-axle midpoint O")
    omega: float = signal(0.0, "rad/s", "yaw rate, > 0 turning left")
    x: float = signal(0.0, "m", "position of O, floor x")
    y: float = signal(0.0, "m", "position of O, floor y")
    psi: float = signal(0.0, "rad", "heading of body x from floor x, CCW (continuous)")


# --- rear-wheel kinematics (models.md §1, no slip) ------------------------------------------------------------

def body_velocity(
    omega_L: FloatOrArray, omega_R: FloatOrArray, r: float, b: float,
) -> tuple[FloatOrArray, FloatOrArray]:
    """Chair speed v [m/s] and yaw rate ω [rad/s] from the wheel speeds [rad/s] (models.md §1; check K1)."""
    return r * (omega_R + omega_L) / 2.0, r * (omega_R - omega_L) / (2.0 * b)


def wheel_speeds(
    v: FloatOrArray, omega: FloatOrArray, r: float, b: float,
) -> tuple[FloatOrArray, FloatOrArray]:
    """Wheel speeds ω_L, ω_R [rad/s] from v [m/s] and ω [rad/s]: ω_R,L = (v ± b ω)/r (models.md §2)."""
    return (v - b * omega) / r, (v + b * omega) / r


def turning_radius(v: float, omega: float) -> float:
    """Radius [m] of the path of O, v/ω, signed (> 0 turning left); ``inf`` on a straight line (check K1)."""
    return math.inf if omega == 0.0 else v / omega


def static_loads(p: ChairParams) -> tuple[float, float]:
    """Total normal loads [N] on the rear wheels and on the trailing casters: N_c = N x_G/(x_s − d), N_r = N − N_c.

    The casters (φ = 0) touch the floor a trail d behind their swivel axes (models.md §0, static loads);
    N = m g cos β on a slope β. WSL and IRE, whose casters always trail, use this split; WSC moves it with the
    caster angles (:func:`caster_loads`).
    """
    weight = p.m * p.g * math.cos(p.slope)
    n_c = weight * p.x_G / (p.x_s - p.d)
    return weight - n_c, n_c


def caster_loads(
    half_moment: float, x_s: float, d: float, cos_L: FloatOrArray, cos_R: FloatOrArray,
) -> tuple[FloatOrArray, FloatOrArray]:
    """Normal loads [N] of the left and right casters at their contacts x_s − d cos φ ahead of O (models.md §0).

    Each caster carries half of the weight's moment about the rear axle, ``half_moment`` = N x_G/2 [N.m]:
    N_c,i = N x_G / (2 (x_s − d cos φ_i)), so that Σ N_c,i (x_s − d cos φ_i) = N x_G (pitch balance) and, with
    both trailing, N_c = N x_G/(x_s − d) (:func:`static_loads`). ``cos_L``, ``cos_R`` are cos φ.
    """
    return half_moment / (x_s - d * cos_L), half_moment / (x_s - d * cos_R)


Resistance = tuple[float, float, float]
"""A Coulomb resistance: (F_k [N], a_v [1], a_ω [m]); it acts on the contact speed w = a_v v + a_ω ω."""


class Coefficients(NamedTuple):
    """What the equations of motion need, derived once from :class:`ChairParams` (models.md §2).

    ``m_v`` [kg] and ``m_w`` [kg.m2] are the generalised inertias of the (v, ω) equations: for WSC (W1, W2)
    m + 2 I_w/r² and J_O + 2 I_w b²/r² with J_O = J_G + m x_G²; for IRE m_eq and m_eq b² (the yaw inertia it
    renders whatever the real one); for WSL ω ≡ 0 (m_w = inf). ``fixed`` are the resistances of IRE and WSL,
    whose casters always trail; WSC's depend on the caster angles through the loads (:func:`contact_resistances`),
    from ``weight`` [N] (m g cos β), ``half_moment`` [N.m] (weight × x_G/2), ``mu_r``, ``mu_c`` and ``c_s`` [m].
    """

    wsl: bool
    ire: bool
    r: float
    b: float
    m_v: float
    m_w: float
    m_xg: float
    drag: float
    f_slope: float
    x_s: float
    y_s: float
    d: float
    v_eps: float
    fixed: tuple[Resistance, ...]
    weight: float
    half_moment: float
    mu_r: float
    mu_c: float
    c_s: float


def coefficients(p: ChairParams) -> Coefficients:
    """The coefficients of the chosen model (models.md §2).

    Resistances: WSC has the rear rolling resistance R_i = μ_r (N_r/2) s(v_i) with v_L,R = v ∓ b ω, the yaw
    scrub torque c_s N_r s(ω) and the caster drag, with the loads where the casters touch the floor
    (:func:`contact_resistances`); IRE splits the rear and caster resistance equally on the two wheels; WSL lumps
    them into one (both with the trailing casters' split, :func:`static_loads`).
    """
    n_r, n_c = static_loads(p)
    m_v = p.m + 2.0 * p.I_w / p.r**2
    total = p.mu_r * n_r + p.mu_c * n_c
    weight = p.m * p.g * math.cos(p.slope)
    fixed: tuple[Resistance, ...] = ()
    if p.dynamics == "WSC":
        m_w = p.J_G + p.m * p.x_G**2 + 2.0 * p.I_w * p.b**2 / p.r**2
    elif p.dynamics == "IRE":
        m_w, fixed = m_v * p.b**2, ((total / 2, 1.0, -p.b), (total / 2, 1.0, p.b))
    else:
        m_w, fixed = math.inf, ((total, 1.0, 0.0),)
    wsc = p.dynamics == "WSC"
    return Coefficients(
        wsl=p.dynamics == "WSL", ire=p.dynamics == "IRE", r=p.r, b=p.b, m_v=m_v, m_w=m_w,
        m_xg=p.m * p.x_G if wsc else 0.0,
        drag=0.5 * p.rho * p.CdA, f_slope=p.m * p.g * math.sin(p.slope), x_s=p.x_s, y_s=p.y_s, d=p.d,
        v_eps=p.v_eps, fixed=fixed, weight=weight, half_moment=weight * p.x_G / 2.0 if wsc else 0.0,
        mu_r=p.mu_r, mu_c=p.mu_c if wsc else 0.0, c_s=p.c_s if wsc else 0.0,
    )


def contact_resistances(c: Coefficients, phi_L: float, phi_R: float) -> tuple[Resistance, ...]:
    """The resistances of the model at caster angles φ_L, φ_R (models.md §0, §1, §2); IRE and WSL: ``c.fixed``.

    WSC: the loads follow the casters' contacts (:func:`caster_loads`), N_r = N − N_c,L − N_c,R; the rear
    wheels resist with μ_r N_r/2 along v ∓ b ω, the yaw scrub with c_s N_r along ω, and each caster with
    F_c = −μ_c N_c,i s(u_c) (cos φ, sin φ), u_c = v_sx cos φ + v_sy sin φ, along its heading. Its generalised
    direction follows from the swivel velocity (v − ω y, ω x_s) of the caster at y = ±y_s:
    a = (cos φ, x_s sin φ − y cos φ). Applied at the contact C = S − d (cos φ, sin φ) the force has the same
    moment about O, (x_s − d cos φ) sin φ − (y − d sin φ) cos φ: its line of action runs through both, so the
    contact's trail moves the load and with it the force, not the arm. No caster drag where μ_c or x_G is 0.
    """
    if c.fixed:
        return c.fixed
    c_l, s_l, c_r, s_r = math.cos(phi_L), math.sin(phi_L), math.cos(phi_R), math.sin(phi_R)
    n_l, n_r = caster_loads(c.half_moment, c.x_s, c.d, c_l, c_r)
    rear = c.weight - n_l - n_r
    f_r = c.mu_r * rear / 2
    res: tuple[Resistance, ...] = ((f_r, 1.0, -c.b), (f_r, 1.0, c.b))
    if c.c_s > 0.0:
        res += ((c.c_s * rear, 0.0, 1.0),)
    if c.mu_c * c.half_moment == 0.0:
        return res
    return (*res, (c.mu_c * n_l, c_l, c.x_s * s_l - c.y_s * c_l), (c.mu_c * n_r, c_r, c.x_s * s_r + c.y_s * c_r))


def driving_forces(c: Coefficients, v: float, omega: float, M_L: float, M_R: float) -> tuple[float, float]:
    """The smooth right-hand sides of (W1), (W2): hand moments, gyroscopic terms, air drag and slope.

    Returns (Q_v [N], Q_ω [N.m]) with M q̇ = Q + Q_res. The gyroscopic terms m x_G ω² and −m x_G v ω (WSC
    only) do no net work (models.md §2, energy invariant). IRE splits the drag on its two wheels too.
    """
    q_v = (M_L + M_R) / c.r + c.m_xg * omega * omega - c.f_slope
    q_w = c.b * (M_R - M_L) / c.r - c.m_xg * v * omega
    if c.drag == 0.0:
        return q_v, q_w
    if c.ire:
        drag_l, drag_r = (v - c.b * omega) * abs(v - c.b * omega), (v + c.b * omega) * abs(v + c.b * omega)
        return q_v - 0.5 * c.drag * (drag_l + drag_r), q_w - 0.5 * c.drag * c.b * (drag_r - drag_l)
    return q_v - c.drag * v * abs(v), q_w


def resistance_forces(
    v: float, omega: float, resistances: tuple[Resistance, ...], v_eps: float,
) -> tuple[float, float, float, float, float, float]:
    """Generalised Coulomb resistances Q_res = −Σ F_k s(w_k) a_k and the Jacobian −∂Q_res/∂(v, ω).

    Returns (Q_v [N], Q_ω [N.m], J_vv [N.s/m], J_vω [N.s], J_ωω [N.m.s], min_k |w_k|/v_ε [1]);
    s(u) = tanh(u/v_ε) (models.md §2). Beyond |w| = 19 v_ε, tanh is ±1 to the last bit and its slope 0:
    that case skips the transcendental.
    """
    q_v = q_w = j_vv = j_vw = j_ww = 0.0
    u_min = math.inf
    for f, a_v, a_w in resistances:
        u = (a_v * v + a_w * omega) / v_eps
        if u > 19.0:
            q_v -= f * a_v
            q_w -= f * a_w
            if u < u_min:
                u_min = u
        elif u < -19.0:
            q_v += f * a_v
            q_w += f * a_w
            if -u < u_min:
                u_min = -u
        else:
            s = math.tanh(u)
            q_v -= f * s * a_v
            q_w -= f * s * a_w
            k = f * (1.0 - s * s) / v_eps
            j_vv += k * a_v * a_v
            j_vw += k * a_v * a_w
            j_ww += k * a_w * a_w
            u_min = 0.0
    return q_v, q_w, j_vv, j_vw, j_ww, u_min


def derivatives(c: Coefficients, v: float, omega: float, inputs: ChairInputs) -> tuple[float, float]:
    """(v̇ [m/s2], ω̇ [rad/s2]) of the continuous model: (W1), (W2), or the IRE / WSL forms."""
    q_v, q_w = driving_forces(c, v, omega, inputs.M_L, inputs.M_R)
    res = contact_resistances(c, inputs.phi_L, inputs.phi_R)
    r_v, r_w, *_ = resistance_forces(v, omega, res, c.v_eps)
    return (q_v + r_v) / c.m_v, (0.0 if c.wsl else (q_w + r_w) / c.m_w)


def kinetic_energy(c: Coefficients, v: float, omega: float) -> float:
    """KE [J] = ½ (m + 2I_w/r²) v² + ½ (J_O + 2I_w b²/r²) ω² (models.md §2, energy invariant; WSL: ω ≡ 0)."""
    return 0.5 * c.m_v * v * v + (0.0 if c.wsl else 0.5 * c.m_w * omega * omega)


def power_balance(c: Coefficients, v: float, omega: float, inputs: ChairInputs) -> tuple[float, float]:
    """(hand power Σ M_i ω_i [W], power lost to resistances, air and slope [W]) — dKE/dt = first − second (K11)."""
    omega_L, omega_R = (v / c.r, v / c.r) if c.wsl else wheel_speeds(v, omega, c.r, c.b)
    speeds = (abs(v - c.b * omega), abs(v + c.b * omega)) if c.ire else (abs(v),)
    lost = c.drag * sum(s**3 for s in speeds) / len(speeds) + c.f_slope * v
    for f, a_v, a_w in contact_resistances(c, inputs.phi_L, inputs.phi_R):
        w = a_v * v + (0.0 if c.wsl else a_w * omega)
        lost += f * math.tanh(w / c.v_eps) * w
    return inputs.M_L * omega_L + inputs.M_R * omega_R, lost


def _newton_direction(g_v: float, g_w: float, a11: float, a12: float, a22: float) -> tuple[float, float]:
    """Solve [[a11, a12], [a12, a22]] d = −g (a22 = inf: ω frozen, WSL)."""
    if a22 == math.inf:
        return -g_v / a11, 0.0
    det = a11 * a22 - a12 * a12
    return (a12 * g_w - a22 * g_v) / det, (a12 * g_v - a11 * g_w) / det


_new_state = tuple.__new__


class Wheelchair(Model[ChairParams, ChairState, ChairInputs, ChairOutputs]):
    """The virtual wheelchair-user (WSC, WSL or IRE, by ``params.dynamics``), stepped by the contract of base.

    Examples
    --------
    >>> chair = Wheelchair(ChairParams(dynamics="WSC"))
    >>> state, out = chair.step(chair.initial_state(), ChairInputs(M_L=10.0, M_R=10.0), 0.001)
    >>> out.v > 0.0
    True
    """

    State = ChairState
    Inputs = ChairInputs
    Outputs = ChairOutputs

    def __init__(self, params: ChairParams | None = None) -> None:
        super().__init__(params or ChairParams())
        self.coefficients = c = coefficients(self.params)
        self._h_max, self._r, self._b = self.params.h_max, c.r, c.b
        # Largest |a_ω| of any resistance: bounds how much a step (Δv, Δω) changes a contact speed.
        self._reach = max([abs(a_w) for _, _, a_w in contact_resistances(c, 0.0, 0.0)] + [math.hypot(c.x_s, c.y_s)])

    def initial_state(self, **values: float) -> ChairState:
        """The state at the parameters' initial speeds and pose (v0, omega0, x0, y0, psi0), wheel angles 0.

        Any field of :class:`ChairState` given by keyword overrides them.
        """
        p = self.params
        start = {"v": p.v0, "omega": p.omega0, "x": p.x0, "y": p.y0, "psi": p.psi0}
        state: ChairState = super().initial_state(**{**start, **values})
        return state

    def advance(self, state: ChairState, inputs: ChairInputs, h: float) -> ChairState:
        """Sub-steps of backward Euler in (v, ω), resistances implicit; trapezoidal pose and wheel angles.

        Each sub-step solves M (q⁺ − q)/h = Q(q) + Q_res(q⁺), q = (v, ω), with Q from
        :func:`driving_forces` and Q_res from :func:`resistance_forces`. While every resistance stays
        saturated (|w_k| > 19 v_ε at q and all along the step) Q_res is constant and the first Newton step is
        exact; otherwise :meth:`_newton` solves the step.
        """
        c = self.coefficients
        M_L, M_R, phi_L, phi_R = inputs
        res = contact_resistances(c, phi_L, phi_R)
        n = 1 if h <= self._h_max else math.ceil(h / self._h_max - 1e-9)
        hs = h / n
        v, w, x, y, psi, th_l, th_r = state
        r, b, v_eps, reach, wsl = c.r, c.b, c.v_eps, self._reach, c.wsl
        a_v, a_w = c.m_v / hs, c.m_w / hs
        for _ in range(n):
            q_v, q_w = driving_forces(c, v, w, M_L, M_R)
            r_v, r_w, j_vv, j_vw, j_ww, u_min = resistance_forces(v, w, res, v_eps)
            if wsl:
                d_v, d_w = (q_v + r_v) / (a_v + j_vv), 0.0
            else:  # the first Newton step from q: (M/h + J) d = Q + Q_res(q)
                a11, a22, g_v, g_w = a_v + j_vv, a_w + j_ww, q_v + r_v, q_w + r_w
                det = a11 * a22 - j_vw * j_vw
                d_v, d_w = (a22 * g_v - j_vw * g_w) / det, (a11 * g_w - j_vw * g_v) / det
            if (u_min - 19.0) * v_eps > abs(d_v) + reach * abs(d_w):
                v1, w1 = v + d_v, w + d_w
            else:
                v1, w1 = self._newton(v, w, q_v, q_w, res, a_v, a_w)
            w_sum = w + w1
            heading = psi + 0.25 * hs * w_sum
            v_mean = 0.5 * (v + v1)
            x += hs * v_mean * math.cos(heading)
            y += hs * v_mean * math.sin(heading)
            psi += 0.5 * hs * w_sum
            th_l += hs * (v_mean - 0.5 * b * w_sum) / r
            th_r += hs * (v_mean + 0.5 * b * w_sum) / r
            v, w = v1, w1
        return _new_state(ChairState, (v, w, x, y, psi, th_l, th_r))

    def _newton(
        self, v: float, w: float, q_v: float, q_w: float, res: tuple[Resistance, ...], a_v: float, a_w: float,
    ) -> tuple[float, float]:
        """Solve M (q⁺ − q)/h = Q + Q_res(q⁺) for q⁺ = (v⁺, ω⁺) by damped Newton (a_v, a_w = M/h).

        The residual is the gradient of a strictly convex function (each resistance is the gradient of
        F v_ε log cosh(w/v_ε)), so Newton with halving of the step on the residual's energy norm converges
        from q whatever v_ε and h: the regularised form of Moreau's implicit Coulomb step, which stops the
        chair without chattering and renders Coulomb resistance exactly away from rest.
        """
        c = self.coefficients
        v_eps, wsl = c.v_eps, c.wsl
        tol = 1e-9 * v_eps
        v1, w1 = v, w
        r_v, r_w, j_vv, j_vw, j_ww, _ = resistance_forces(v1, w1, res, v_eps)
        g_v, g_w = -q_v - r_v, 0.0 if wsl else -q_w - r_w
        norm = g_v * g_v / a_v + g_w * g_w / a_w
        for _ in range(60):
            d_v, d_w = _newton_direction(g_v, g_w, a_v + j_vv, j_vw, a_w + j_ww)
            step = 1.0
            while True:
                vt, wt = v1 + step * d_v, w1 + step * d_w
                r_v, r_w, j_vv, j_vw, j_ww, _ = resistance_forces(vt, wt, res, v_eps)
                g_v = a_v * (vt - v) - q_v - r_v
                g_w = 0.0 if wsl else a_w * (wt - w) - q_w - r_w
                trial = g_v * g_v / a_v + g_w * g_w / a_w
                if trial <= norm or step < 1e-6:
                    break
                step *= 0.5
            v1, w1, norm = vt, wt, trial
            if abs(g_v) / (a_v + j_vv) + c.b * abs(g_w) / (a_w + j_ww) < tol:
                break
        return v1, w1

    def outputs(self, state: ChairState) -> ChairOutputs:
        """Wheel speeds from (v, ω), angles and pose as they are."""
        v, w, x, y, psi, th_l, th_r = state
        r, b = self._r, self._b
        return _new_state(ChairOutputs, ((v - b * w) / r, (v + b * w) / r, th_l, th_r, v, w, x, y, psi))
