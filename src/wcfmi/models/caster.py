"""Open-loop caster orientation estimator (TCST 2011), fed by the rear wheels' kinematics only (models.md §1).

Each caster obeys (C1)::

    dφ/dt = [v_sy cos φ − v_sx sin φ] / d − ω,     v_sx = v − ω y,  v_sy = ω x_s

with (v, ω) from the rear-wheel speeds (no slip) and the caster's swivel axis at (x_s, y = ±y_s). Nothing
about friction or inertia enters, so the estimate holds on any floor.

Integration. Over a step the wheel speeds are held, so (v, ω) are constant and (C1) reads
dχ/dt = R cos χ − ω with χ = φ + α, R = |V_S|/d, α = atan2(v_sx, v_sy). With u = tan(χ/2) it is a Riccati
equation with constant coefficients, u̇ = a − c u² (a = (R − ω)/2, c = (R + ω)/2), linear in homogeneous
coordinates u = p/q: (ṗ, q̇) = (a q, c p). Its flow is a 2×2 matrix exponential in closed form (cosh/sinh,
cos/sin or polynomial by the sign of a c), so the step is *exact* for held inputs: stable and accurate for any
step, stiff or not (u_c/d reaches 60 s⁻¹ at 3 m/s), with no sub-step tuning (:func:`advance_angle`). The vector
(q, p) turns by exactly Δχ/2, which keeps the angle continuous; it is wrapped to (−π, π] only for output.

Fed by wheel angles (instrumented wheels: SmartWheel, 240 Hz, 4096 ticks/rev), the "derivative filter" is the
first difference of each unwrapped angle over the step, applied as a constant rate within it. (C1) is
homogeneous of degree one in (v, ω): it depends on the path, not on time, so the first difference is exactly the
path increment the caster sees. Any smoothing (Savitzky-Golay, Butterworth) would only add lag; the ±1-tick
jitter of a single difference (0.46 mm of rim travel, against a relaxation length d = 50 mm) does not
accumulate, since the increments telescope to the true total angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from wcfmi.models.base import Model, Parameters, param, signal
from wcfmi.results import Result

FEEDS = ("speed", "angle")
_new = tuple.__new__
_TWO_PI: Final = 2.0 * math.pi


@dataclass(frozen=True)
class CasterParams(Parameters):
    """Geometry of the rear wheels and casters (defaults: models.md §0) and the estimator's feed."""

    feed: str = param("speed", "1", "what drives the estimator: rear wheel speeds (speed) or angles (angle)",
                      choices=FEEDS)
    r: float = param(0.30, "m", "rear wheel radius", gt=0.0)
    b: float = param(0.28, "m", "half rear track (track = 2 b)", gt=0.0)
    x_s: float = param(0.45, "m", "caster swivel axes ahead of the rear-axle midpoint O", gt=0.0)
    y_s: float = param(0.25, "m", "caster swivel axes left/right of O", ge=0.0)
    d: float = param(0.05, "m", "caster trail (swivel axis to contact point)", gt=0.0)
    r_c: float = param(0.0635, "m", "caster wheel radius", gt=0.0)
    phi_L0: float = param(0.0, "rad", "left caster angle at the start, CCW from body x, 0 trailing straight",
                          ge=-math.pi, le=math.pi)
    phi_R0: float = param(0.0, "rad", "right caster angle at the start, CCW from body x, 0 trailing straight",
                          ge=-math.pi, le=math.pi)

    @classmethod
    def matching(cls, chair: object, feed: str = "speed", *, phi_L0: float = 0.0, phi_R0: float = 0.0
                 ) -> CasterParams:
        """The estimator's geometry taken from a chair's parameters (any object with r, b, x_s, y_s, d, r_c).

        ``phi_L0``, ``phi_R0`` [rad] are the casters' angles at the start.
        """
        return cls(feed=feed, phi_L0=phi_L0, phi_R0=phi_R0,
                   **{name: getattr(chair, name) for name in ("r", "b", "x_s", "y_s", "d", "r_c")})


class CasterState(NamedTuple):
    """Continuous caster angles, the last wheel angles (angle feed) and the casters' last rolling speeds."""

    phi_L: float = 0.0
    phi_R: float = 0.0
    theta_L: float = 0.0
    theta_R: float = 0.0
    u_L: float = 0.0
    u_R: float = 0.0


class CasterInputs(NamedTuple):
    """Rear wheel speeds (speed feed) or angles (angle feed)."""

    omega_L: float = signal(0.0, "rad/s", "left rear wheel angular velocity, > 0 rolling forward (speed feed)")
    omega_R: float = signal(0.0, "rad/s", "right rear wheel angular velocity, > 0 rolling forward (speed feed)")
    theta_L: float = signal(0.0, "rad", "left rear wheel angle at the end of the step, continuous (angle feed)")
    theta_R: float = signal(0.0, "rad", "right rear wheel angle at the end of the step, continuous (angle feed)")


class CasterOutputs(NamedTuple):
    """Caster angles, wrapped, and caster wheel spins."""

    phi_L: float = signal(0.0, "rad", "left caster angle, CCW from body x, 0 trailing straight, in (-pi, pi]")
    phi_R: float = signal(0.0, "rad", "right caster angle, CCW from body x, 0 trailing straight, in (-pi, pi]")
    omega_c_L: float = signal(0.0, "rad/s", "left caster wheel spin, > 0 rolling along its heading")
    omega_c_R: float = signal(0.0, "rad/s", "right caster wheel spin, > 0 rolling along its heading")


def swivel_velocity(v: float, omega: float, x_s: float, y: float) -> tuple[float, float]:
    """Velocity [m/s] of a swivel axis at (x_s, y) in the body frame: (v − ω y, ω x_s) (models.md §1)."""
    return v - omega * y, omega * x_s


def caster_rate(phi: float, v: float, omega: float, x_s: float, y: float, d: float) -> float:
    """dφ/dt [rad/s] of (C1) for one caster at (x_s, y) with trail d."""
    v_sx, v_sy = swivel_velocity(v, omega, x_s, y)
    return (v_sy * math.cos(phi) - v_sx * math.sin(phi)) / d - omega


def rolling_speed(phi: float, v: float, omega: float, x_s: float, y: float) -> float:
    """Caster rolling speed u_c [m/s] = v_sx cos φ + v_sy sin φ (C2); > 0 rolling along its heading."""
    v_sx, v_sy = swivel_velocity(v, omega, x_s, y)
    return v_sx * math.cos(phi) + v_sy * math.sin(phi)


def steady_angle(v: float, omega: float, x_s: float, y: float, d: float) -> float | None:
    """Stable equilibrium φ* [rad] of (C1) in a steady motion, or None where none exists (|ω| d > |V_S|).

    φ* = atan2(v_sy, v_sx) − asin(ω d/|V_S|) (models.md §1; checks K2, K3).
    """
    v_sx, v_sy = swivel_velocity(v, omega, x_s, y)
    speed = math.hypot(v_sx, v_sy)
    if speed == 0.0 or abs(omega) * d > speed:
        return None
    return math.atan2(v_sy, v_sx) - math.asin(omega * d / speed)


def straight_line_angle(phi0: float, s: float, d: float) -> float:
    """Closed form of (C1) on a straight line (ω = 0): tan(φ/2) = tan(φ₀/2) exp(−s/d), s travelled [m] (§1)."""
    return 2.0 * math.atan(math.tan(phi0 / 2.0) * math.exp(-s / d))


def advance_angle(
    phi: float, v: float, omega: float, x_s: float, y: float, d: float, h: float,
) -> tuple[float, float]:
    """Exact solution of (C1) over h [s] with (v, ω) held: the new continuous φ [rad] and u_c [m/s] (C2).

    The flow of (ṗ, q̇) = (a q, c p) is [[C, a S], [c S, C]] with C = cosh(kh), S = sinh(kh)/k, k² = a c
    (cos/sin where a c < 0). Turning (q, p) by it turns χ/2 by Δ = atan2(S φ̇₀/2, C + S u_c₀/(2d)), where φ̇₀
    and u_c₀ are (C1) and (C2) at the start (they are R cos χ − ω and d R sin χ). So Δφ = 2Δ needs neither α
    nor half angles, and cos φ, sin φ at the end follow from cos 2Δ, sin 2Δ by algebra. The step is cut into
    pieces of |Δχ| < 3 rad, which keeps Δ unambiguous.
    """
    v_sx, v_sy = v - omega * y, omega * x_s
    r2 = (v_sx * v_sx + v_sy * v_sy) / (d * d)  # R²
    spin = (math.sqrt(r2) + (omega if omega > 0.0 else -omega)) * h  # bounds |Δχ|
    pieces = 1 if spin <= 3.0 else math.ceil(spin / 3.0)
    h /= pieces
    kh2 = 0.25 * (r2 - omega * omega) * h * h  # (k h)² = a c h²
    if kh2 > 1e-12:
        kh = math.sqrt(kh2)
        e = math.exp(kh)
        big_c, big_s = 0.5 * (e + 1.0 / e), 0.5 * h * (e - 1.0 / e) / kh
    elif kh2 < -1e-12:
        kh = math.sqrt(-kh2)
        big_c, big_s = math.cos(kh), h * math.sin(kh) / kh
    else:
        big_c, big_s = 1.0 + 0.5 * kh2, h * (1.0 + kh2 / 6.0)
    cos_phi, sin_phi = math.cos(phi), math.sin(phi)
    u_c = v_sx * cos_phi + v_sy * sin_phi
    for _ in range(pieces):
        y_half = 0.5 * big_s * ((v_sy * cos_phi - v_sx * sin_phi) / d - omega)
        x_half = big_c + 0.5 * big_s * u_c / d
        phi += 2.0 * math.atan2(y_half, x_half)
        n = x_half * x_half + y_half * y_half
        cos_d, sin_d = (x_half * x_half - y_half * y_half) / n, 2.0 * x_half * y_half / n
        cos_phi, sin_phi = cos_phi * cos_d - sin_phi * sin_d, sin_phi * cos_d + cos_phi * sin_d
        u_c = v_sx * cos_phi + v_sy * sin_phi
    return phi, u_c


class CasterEstimator(Model[CasterParams, CasterState, CasterInputs, CasterOutputs]):
    """The two casters' orientations from the rear wheels (C1, C2), stepped by the contract of base.

    With ``feed="speed"`` the inputs ``omega_L``, ``omega_R`` are held over the step; with ``feed="angle"`` the
    inputs ``theta_L``, ``theta_R`` are the wheel angles at the end of the step and the speeds their first
    differences over it (start from a state whose ``theta_L``, ``theta_R`` are the first sample's, as
    :meth:`simulate` does).

    Examples
    --------
    >>> est = CasterEstimator(CasterParams(phi_L0=1.0, phi_R0=-1.0))
    >>> state = est.initial_state()
    >>> state, out = est.step(state, CasterInputs(omega_L=3.0, omega_R=3.0), 0.02)
    >>> abs(out.phi_L) < 1.0
    True
    """

    State = CasterState
    Inputs = CasterInputs
    Outputs = CasterOutputs

    def __init__(self, params: CasterParams | None = None) -> None:
        super().__init__(params or CasterParams())
        p = self.params
        self._angle_feed = p.feed == "angle"
        self._geometry, self._r_c = (p.r, p.b, p.x_s, p.y_s, p.d), p.r_c

    def initial_state(self, **values: float) -> CasterState:
        """The state with the casters at the parameters' start angles (phi_L0, phi_R0), at rest.

        Any field of :class:`CasterState` given by keyword overrides them (with the angle feed, the wheel
        angles ``theta_L``, ``theta_R`` of the first sample).
        """
        start = {"phi_L": self.params.phi_L0, "phi_R": self.params.phi_R0}
        state: CasterState = super().initial_state(**{**start, **values})
        return state

    def advance(self, state: CasterState, inputs: CasterInputs, h: float) -> CasterState:
        """Both casters over h by :func:`advance_angle`, from held speeds or angle differences."""
        omega_l, omega_r, theta_l, theta_r = inputs
        if self._angle_feed:
            omega_l, omega_r = (theta_l - state[2]) / h, (theta_r - state[3]) / h
        r, b, x_s, y_s, d = self._geometry
        v, omega = r * (omega_r + omega_l) / 2.0, r * (omega_r - omega_l) / (2.0 * b)
        phi_l, u_l = advance_angle(state[0], v, omega, x_s, y_s, d, h)
        phi_r, u_r = advance_angle(state[1], v, omega, x_s, -y_s, d, h)
        return _new(CasterState, (phi_l, phi_r, theta_l, theta_r, u_l, u_r))

    def outputs(self, state: CasterState) -> CasterOutputs:
        """Angles wrapped to (−π, π] and spins u_c/r_c (C2) of the last step."""
        phi_l, phi_r, _, _, u_l, u_r = state
        r_c = self._r_c
        return _new(CasterOutputs, (math.remainder(phi_l, _TWO_PI), math.remainder(phi_r, _TWO_PI),
                                    u_l / r_c, u_r / r_c))

    def simulate(self, t: ArrayLike, state0: CasterState | None = None, **series: ArrayLike) -> Result:
        """As :meth:`Model.simulate`; with the angle feed, step k goes from sample k to sample k + 1.

        The angle feed's inputs are the wheel angles at the *end* of the step (as a master that steps the
        wheels first hands them over), so the series is shifted by one sample and the initial state takes the
        first sample's angles.
        """
        if not self._angle_feed:
            return super().simulate(t, state0, **series)
        shifted = {}
        first = {}
        for name in ("theta_L", "theta_R"):
            values = np.broadcast_to(np.asarray(series.get(name, 0.0), dtype=np.float64), np.shape(t))
            first[name] = float(values[0]) if values.size else 0.0
            shifted[name] = np.append(values[1:], values[-1:])
        if state0 is None:
            state0 = self.initial_state(**first)
        return super().simulate(t, state0, **{**series, **shifted})
