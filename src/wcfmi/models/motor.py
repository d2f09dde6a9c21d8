"""The ergometer's motor plant: drive velocity loop, torque loop, motor + roller, chair wheel (models.md §3).

One side of the ergometer (models.md §3, "Motor plant"): a servo motor turns a roller of radius r_roll on
which the chair's rear wheel (tyre radius r) rests, so the wheel turns n = r/r_roll times slower than the motor.
Everything below is referred to the **wheel axle** (speeds in wheel rad/s, torques in N·m at the wheel, > 0
driving the wheel forward, models.md §0), the motor + roller inertia reflected as n² I_m::

    I ω̇ = τ + M − T_c s(ω) − b_v ω,            I = I_w + n² I_m                        (P1)
    τ̇  = (sat(τ_cmd) − τ) / τ_c                  torque (current) loop, first-order lag     (P2)
    τ_cmd = K_p (ω_c − ω) + z + τ_ff,   ż = K_i (ω_c − ω)   unless saturated              (P3)
    θ̇  = ω

with s(u) = tanh(u/ω_ε) the smooth sign (as in models.md §2), M the user's hand moment on the real wheel,
ω_c the velocity command and τ_ff the torque feed-forward. sat(·) clips at ±τ_lim = ±n τ_max; while it clips,
the integrator holds (conditional-integration anti-windup, the AKD's own rule: "if the current command
saturates, the integrator will hold and stop integrating", AKD2G VL.KI reference).

A user's hand on the rim (docs/models.md §3, "Hand coupling across FMUs") comes as its affine form, its spring
referred to the hand's planned angle θ_ref so that the free term stays bounded however far the wheel turns,

    M = M_free − K_h (θ − θ_ref) − B_h ω − I_h ω̇                                          (P4)

(inputs ``M``, ``K_h``, ``B_h``, ``I_h``, ``theta_ref``, all but M zero without a hand impedance), applied with
the wheel's own state: I_h and B_h join the wheel's inertia and viscous friction in the exact update,
K_h (θ − θ_ref) is held over each sub-step at its start. The stiff hand-wheel loop is closed here, not through
the master.

Transport delay: the command given at step k acts over step k + 1 (``delay_cycles = 1``), as a CiA 402
drive in cyclic synchronous velocity mode applies the target received before SYNC k at SYNC k + 1 — the real
drive behind the same connectors has that delay, one communication step whatever the step
(docs/architecture.md, "The real drive over CAN").

Measurement: the encoder counts N_enc per motor revolution, q = 2π/(N_enc n) rad at the wheel; the reported
angle is q·⌊θ/q⌋ and the reported speed the count difference over the drive's velocity sample T_vel, i.e.
q (⌊θ/q⌋ − ⌊(θ − ω T_vel)/q⌋)/T_vel.

Why continuous, not discrete: the AKD closes its velocity loop at 16 kHz (T_vel = 62.5 µs), 200 times its
75 Hz default bandwidth; sampling there adds T_vel/2 ≈ 31 µs of equivalent delay (< 1° at 75 Hz), far below the
one-step transport delay modelled explicitly. The loop (P1)-(P3) is therefore integrated as a continuous system,
exactly: on each internal sub-step (≤ ``h_max``) the linear part is advanced with its matrix exponential
(:func:`discretise`, cached per sub-step length; its :func:`expm` is plain floats in a fixed order, no BLAS, the
same bits on every machine and in the native kernel), and the Coulomb term, held over the sub-step, is made
linearly implicit — its slope F' at the sub-step's start enters as δ = −F'(ω⁺ − ω)/(1 + g F'), g the wheel
speed's exact response to a unit torque over the sub-step, with the friction it implies kept within ±T_c —
so a small ω_ε is stable at any step (stiff-safe), the wheel comes to rest without chattering, and a wheel torn
from rest by a large torque does not feel the linearised friction's overshoot. Saturation switches are decided
at the start of each sub-step (error O(h_max) at a switch, none elsewhere).

Defaults: an AKD-class drive (120 V, single phase, as in the thesis' ergometer) with an AKM5x-class servo
motor on a 100 mm roller under a 24-inch wheel; each parameter says where its value comes from.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import InputError, ParameterError
from wcfmi.models.base import Model, Parameters, param, signal

# --- defaults and where they come from -----------------------------------------------------------------------

R_WHEEL = 0.30
"""Chair rear-wheel radius [m] (models.md §0; a 24-inch wheel)."""
R_ROLL = 0.05
"""Roller radius [m]: a 100 mm roller (assumed), so the motor turns n = 6 times faster than the wheel."""
I_WHEEL = 0.10
"""Spin inertia of the chair's rear wheel [kg.m2] (models.md §0)."""
I_MOTOR = 1.7e-3
"""Motor rotor + roller at the motor shaft [kg.m2]: an AKM5x-class rotor (catalogue range ≈ 3–12 kg·cm², take
6 kg·cm²) plus a hollow aluminium roller Ø100 mm × 120 mm with 5 mm wall (0.48 kg, ½ m (r_o² + r_i²) ≈ 1.1e-3)."""
BANDWIDTH = 75.0
"""Velocity-loop bandwidth [Hz]: the default of the AKD WorkBench slider tuner (AKD User Guide §8.7.4)."""
INTEGRAL_CORNER = BANDWIDTH * 0.08 - 1.0
"""Velocity-loop integral corner VL.KI [Hz]: the slider tuner's rule BW·0.08 − 1 (AKD User Guide §8.7.4), 5 Hz."""
TORQUE_BANDWIDTH = 2000.0
"""Current-loop bandwidth [Hz]: AKD WorkBench sets IL.KP for the lesser of 2 kHz and f_PWM/4 (User Guide §8.7.1)."""
VELOCITY_FILTER = 675.0
"""Corner [Hz] of the AKD's default low-pass (AR1) on the velocity-loop output (AKD/KAS velocity-loop help)."""

_I_DEVICE = I_WHEEL + (R_WHEEL / R_ROLL) ** 2 * I_MOTOR


@dataclass(frozen=True)
class MotorParams(Parameters):
    """Parameters of one side of the ergometer (both sides alike), referred to the wheel axle unless stated.

    Defaults: see the module docstring and the constants of :mod:`wcfmi.models.motor`; they give
    n = 6, I = 0.1612 kg·m² at the wheel, τ_lim = 60 N·m at the wheel.
    """

    r: float = param(R_WHEEL, "m", "chair rear-wheel (tyre) radius on the roller", gt=0.0)
    r_roll: float = param(R_ROLL, "m", "roller radius", gt=0.0)
    I_w: float = param(I_WHEEL, "kg.m2", "spin inertia of the chair wheel on the roller (with anything "
                       "rigidly on it)", ge=0.0)
    I_m: float = param(I_MOTOR, "kg.m2", "motor rotor + roller inertia at the motor shaft", gt=0.0)
    tau_max: float = param(10.0, "N.m", "peak motor torque at the shaft (AKM5x-class peak torque, reached "
                           "at the peak current of a 120 V AKD-x00606-class drive)", gt=0.0)
    tau_c: float = param(1.0 / (2 * math.pi * TORQUE_BANDWIDTH) + 1.0 / (2 * math.pi * VELOCITY_FILTER), "s",
                         "time constant of the torque loop's first-order lag: the 2 kHz current loop in series "
                         "with the 675 Hz velocity-loop low-pass (sum of their time constants)", gt=0.0)
    K_p: float = param(2 * math.pi * BANDWIDTH * _I_DEVICE, "N.m.s/rad", "velocity-loop proportional gain "
                       "at the wheel: 2π·75 Hz × I (the AKD slider rule VL.KP = 2π BW J_total / K_t, in torque)",
                       gt=0.0)
    K_i: float = param(2 * math.pi * INTEGRAL_CORNER * 2 * math.pi * BANDWIDTH * _I_DEVICE, "N.m/rad",
                       "velocity-loop integral gain at the wheel: K_p × 2π VL.KI, VL.KI = 5 Hz", gt=0.0)
    T_c: float = param(1.0, "N.m", "Coulomb friction at the wheel: tyre rolling on the roller, μ_r = 0.010 "
                       "(models.md §0) × 343 N (half the rear load of the 90 kg default) × r = 1.03 N·m; "
                       "bearings included", ge=0.0)
    b_v: float = param(0.02, "N.m.s/rad", "viscous friction at the wheel (bearings, motor damping)", ge=0.0)
    omega_eps: float = param(0.01, "rad/s", "speed scale of the smooth sign tanh(ω/ω_ε) of Coulomb friction "
                             "(3 mm/s at the tyre, the v_ε range of models.md §2)", gt=0.0)
    counts: int = param(2**24, "1", "encoder counts per motor revolution (Kollmorgen SFD: 24 bit)", ge=1.0)
    T_vel: float = param(62.5e-6, "s", "drive's velocity sample: the reported speed is the count difference "
                         "over it (AKD velocity loop at 16 kHz)", gt=0.0)
    delay_cycles: int = param(1, "1", "transport delay of the commands in communication steps (0 or 1)",
                                ge=0.0, le=1.0)
    h_max: float = param(1e-3, "s", "largest internal sub-step (the linear loop is exact at any sub-step; "
                         "friction breakaway and saturation switches are resolved to it)", gt=0.0)

    def check(self) -> None:
        """Cross-field checks: the delay is a whole number of steps."""
        if self.delay_cycles not in (0, 1):
            raise ParameterError(f"MotorParams.delay_cycles = {self.delay_cycles!r} 1: must be 0 or 1 "
                                 "(transport delay of the commands in communication steps)")

    @property
    def ratio(self) -> float:
        """Motor (roller) turns per wheel turn, n = r / r_roll [1]."""
        return self.r / self.r_roll

    @property
    def inertia(self) -> float:
        """I = I_w + n² I_m [kg.m2]: everything the motor turns, at the wheel (models.md §3)."""
        return self.I_w + self.ratio**2 * self.I_m

    @property
    def tau_lim(self) -> float:
        """Torque limit at the wheel n τ_max [N.m]."""
        return self.ratio * self.tau_max

    @property
    def angle_quantum(self) -> float:
        """Encoder angle step at the wheel 2π/(N_enc n) [rad]."""
        return 2.0 * math.pi / (self.counts * self.ratio)


# --- physics as pure functions (models.md §3, "Motor plant") -------------------------------------------------

def coulomb_friction(omega: float, T_c: float, omega_eps: float) -> float:
    """Smooth Coulomb friction torque T_c tanh(ω/ω_ε) [N.m] opposing ω [rad/s] (models.md §3, (P1))."""
    return T_c * math.tanh(omega / omega_eps)


def friction_torque(omega: float, T_c: float, b_v: float, omega_eps: float) -> float:
    """Coulomb + viscous friction T_c tanh(ω/ω_ε) + b_v ω [N.m] at wheel speed ω [rad/s] (models.md §3)."""
    return coulomb_friction(omega, T_c, omega_eps) + b_v * omega


def wheel_acceleration(p: MotorParams, omega: float, tau: float, M: float) -> float:
    """ω̇ = (τ + M − T_c s(ω) − b_v ω) / I [rad/s2] (P1): motor torque τ and hand moment M [N.m]."""
    return (tau + M - friction_torque(omega, p.T_c, p.b_v, p.omega_eps)) / p.inertia


def hand_moment(M_free: float, K_h: float, B_h: float, I_h: float, theta_ref: float, theta: float, omega: float,
                alpha: float) -> float:
    """The hand's affine form M = M_free − K_h (θ − θ_ref) − B_h ω − I_h ω̇ [N.m] at the wheel's θ, ω, ω̇ (P4).

    θ_ref [rad] is the rest angle of the hand's spring (its planned angle), θ [rad] the wheel's.

    The plant applies it with its own state, implicitly; this is the explicit evaluation, for a plant that
    cannot (the simulated drive behind CAN, fed from the last feedback).
    """
    return M_free - K_h * (theta - theta_ref) - B_h * omega - I_h * alpha


def encoder_angle(theta: float, quantum: float) -> float:
    """Angle [rad] an incremental count of step ``quantum`` [rad] reports for the true angle θ [rad]."""
    return quantum * math.floor(theta / quantum)


def encoder_speed(theta: float, omega: float, quantum: float, T_vel: float) -> float:
    """Speed [rad/s] from the count difference over T_vel [s] ending at θ [rad], the wheel turning at ω [rad/s].

    The angle T_vel earlier is taken as θ − ω T_vel (over 62.5 µs the acceleration's share is far below a count).
    """
    counts = math.floor(theta / quantum) - math.floor((theta - omega * T_vel) / quantum)
    return quantum * counts / T_vel


def loop_matrices(p: MotorParams, *, extra_inertia: float = 0.0, extra_damping: float = 0.0,
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Continuous linear velocity loop (P1)-(P3), unsaturated, Coulomb term left out (models.md §3).

    States x = (θ, ω, τ, z), inputs u = (ω_c, τ_ff, d) with d the torque on the wheel other than the motor's
    and the viscous friction (hand moment minus Coulomb friction): ẋ = A x + B u.

    Parameters
    ----------
    p
        Plant parameters.
    extra_inertia, extra_damping
        Inertia [kg.m2] and damping [N.m.s/rad] added to the wheel (the hand gripping the rim, I_h and B_h of
        (P4)).
    """
    inertia = p.inertia + extra_inertia
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [0.0, -(p.b_v + extra_damping) / inertia, 1.0 / inertia, 0.0],
        [0.0, -p.K_p / p.tau_c, -1.0 / p.tau_c, 1.0 / p.tau_c],
        [0.0, -p.K_i, 0.0, 0.0],
    ])
    B = np.array([
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0 / inertia],
        [p.K_p / p.tau_c, 1.0 / p.tau_c, 0.0],
        [p.K_i, 0.0, 0.0],
    ])
    return A, B


def saturated_matrices(p: MotorParams, *, extra_inertia: float = 0.0, extra_damping: float = 0.0,
                       ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The loop while the torque command clips (integrator held): states (θ, ω, τ), inputs (τ_lim·sign, d)."""
    inertia = p.inertia + extra_inertia
    A = np.array([
        [0.0, 1.0, 0.0],
        [0.0, -(p.b_v + extra_damping) / inertia, 1.0 / inertia],
        [0.0, 0.0, -1.0 / p.tau_c],
    ])
    B = np.array([[0.0, 0.0], [0.0, 1.0 / inertia], [1.0 / p.tau_c, 0.0]])
    return A, B


_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0,
           960960.0, 16380.0, 182.0, 1.0)
"""Coefficients b_0 … b_13 of the [13/13] Padé approximant of e^x (Higham 2005, Table 2.2 and eq. 2.1)."""
_THETA13 = 5.371920351148152
"""Largest 1-norm for which the [13/13] Padé approximant is exact in double precision (Higham 2005, Table 2.3)."""

_Matrix = list[list[float]]


def _matmul(a: _Matrix, b: _Matrix) -> _Matrix:
    """The product a b, each entry summed over k in increasing order from 0.0 (the C kernel sums alike)."""
    inner, cols = range(len(b)), range(len(b[0]))
    out = []
    for row in a:
        new = []
        for j in cols:
            acc = 0.0
            for k in inner:
                acc += row[k] * b[k][j]
            new.append(acc)
        out.append(new)
    return out


def _combine(terms: list[tuple[float, _Matrix]], base: _Matrix | None, identity: float) -> _Matrix:
    """The sum base + Σ c_k M_k + identity·I, entry by entry, left to right (base first, the identity last)."""
    n = len(terms[0][1])
    out = []
    for i in range(n):
        row = []
        for j in range(n):
            acc = 0.0 if base is None else base[i][j]
            for c, m in terms:
                acc += c * m[i][j]
            row.append(acc + identity * (1.0 if i == j else 0.0))
        out.append(row)
    return out


def _solve(p: _Matrix, q: _Matrix) -> _Matrix:
    """X with P X = Q: Gaussian elimination with partial pivoting (first largest |pivot|), back substitution."""
    n = len(p)
    p, q = [row[:] for row in p], [row[:] for row in q]
    for k in range(n):
        best = k
        for i in range(k + 1, n):
            if abs(p[i][k]) > abs(p[best][k]):
                best = i
        p[k], p[best], q[k], q[best] = p[best], p[k], q[best], q[k]
        for i in range(k + 1, n):
            f = p[i][k] / p[k][k]
            for j in range(k + 1, n):
                p[i][j] -= f * p[k][j]
            for j in range(n):
                q[i][j] -= f * q[k][j]
    x = [[0.0] * n for _ in range(n)]
    for i in range(n - 1, -1, -1):
        for c in range(n):
            acc = q[i][c]
            for j in range(i + 1, n):
                acc -= p[i][j] * x[j][c]
            x[i][c] = acc / p[i][i]
    return x


def _norm1(a: _Matrix) -> float:
    """‖A‖₁, the largest column sum of |a_ij| (summed down each column from 0.0)."""
    best = 0.0
    for j in range(len(a[0])):
        acc = 0.0
        for row in a:
            acc += abs(row[j])
        if acc > best:
            best = acc
    return best


def _scaled(a: _Matrix, k: int) -> _Matrix:
    """2^k A, exactly (a power of two)."""
    return [[math.ldexp(v, k) for v in row] for row in a]


def expm(a: _Matrix) -> _Matrix:
    """e^A of a small square matrix: scaling and squaring with the [13/13] Padé approximant.

    A is scaled by 2^-s, s the least integer ≥ 0 with η 2^-s ≤ θ₁₃, η = min(max(d₆, d₈), max(d₈, d₁₀)) and
    d_k = ‖A^k‖₁^(1/k) (Al-Mohy & Higham 2009, Alg. 3.1, with exact norms: the bound that does not over-scale
    the loop's strongly non-normal matrix as ‖A‖₁ would); the approximant (Higham 2005, eq. 2.1) is then squared
    s times. Plain floats in a fixed order of operations, no BLAS: the same bits on every machine, and the native
    kernel (``native/c/motor_plant.c``) does the same operations, so that the two plants are equal to the bit.
    """
    a2 = _matmul(a, a)
    a4 = _matmul(a2, a2)
    a6 = _matmul(a4, a2)
    d8 = _norm1(_matmul(a4, a4)) ** (1.0 / 8.0)
    eta = min(max(_norm1(a6) ** (1.0 / 6.0), d8), max(d8, _norm1(_matmul(a4, a6)) ** (1.0 / 10.0)))
    s = 0
    if eta > _THETA13:
        mantissa, s = math.frexp(eta / _THETA13)      # ⌈log₂ x⌉ exactly: x = mantissa 2^s, mantissa in [½, 1)
        if mantissa == 0.5:
            s -= 1
    a, a2, a4, a6 = _scaled(a, -s), _scaled(a2, -2 * s), _scaled(a4, -4 * s), _scaled(a6, -6 * s)
    b = _PADE13
    u = _matmul(a, _combine([(b[7], a6), (b[5], a4), (b[3], a2)],
                            _matmul(a6, _combine([(b[13], a6), (b[11], a4), (b[9], a2)], None, 0.0)), b[1]))
    v = _combine([(b[6], a6), (b[4], a4), (b[2], a2)],
                 _matmul(a6, _combine([(b[12], a6), (b[10], a4), (b[8], a2)], None, 0.0)), b[0])
    e = _solve(_combine([(-1.0, u)], v, 0.0), _combine([(1.0, u)], v, 0.0))
    for _ in range(s):
        e = _matmul(e, e)
    return e


def discretise(
    A: NDArray[np.float64], B: NDArray[np.float64], h: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact zero-order-hold discretisation (Φ, Γ) = (e^{Ah}, ∫₀ʰ e^{As} ds B) by Van Loan's block exponential.

    The block [[A h, B h], [0, 0]] is exponentiated by :func:`expm`.
    """
    n, m = B.shape
    rows = [[*a, *b] for a, b in zip(A.tolist(), B.tolist(), strict=True)] + [[0.0] * (n + m)] * m
    E = np.array(expm([[v * h for v in row] for row in rows]))
    return E[:n, :n], E[:n, n:]


# --- the model --------------------------------------------------------------------------------------------------

class MotorState(NamedTuple):
    """True wheel motion, drive states and the commands waiting for the next step, per side."""

    omega_L: float = 0.0
    omega_R: float = 0.0
    theta_L: float = 0.0
    theta_R: float = 0.0
    tau_L: float = 0.0
    tau_R: float = 0.0
    z_L: float = 0.0
    z_R: float = 0.0
    cmd_L: float = 0.0
    cmd_R: float = 0.0
    ff_L: float = 0.0
    ff_R: float = 0.0
    sat_L: float = 0.0
    sat_R: float = 0.0


class MotorInputs(NamedTuple):
    """Commands from the compensators and the hand moments on the real wheels."""

    omega_cmd_L: float = signal(0.0, "rad/s", "left wheel speed command, > 0 rolling forward")
    omega_cmd_R: float = signal(0.0, "rad/s", "right wheel speed command, > 0 rolling forward")
    tau_ff_L: float = signal(0.0, "N.m", "left torque feed-forward, at the wheel axle")
    tau_ff_R: float = signal(0.0, "N.m", "right torque feed-forward, at the wheel axle")
    M_L: float = signal(0.0, "N.m", "user's hand moment on the real left wheel, > 0 pushing forward (with a hand "
                        "impedance its affine form's free term M_free, (P4))")
    M_R: float = signal(0.0, "N.m", "user's hand moment on the real right wheel, > 0 pushing forward (with a hand "
                        "impedance its affine form's free term M_free, (P4))")
    K_h_L: float = signal(0.0, "N.m/rad", "hand stiffness about the left axle, applied with the wheel's angle from "
                          "theta_ref_L (P4)")
    K_h_R: float = signal(0.0, "N.m/rad", "hand stiffness about the right axle, applied with the wheel's angle from "
                          "theta_ref_R (P4)")
    B_h_L: float = signal(0.0, "N.m.s/rad", "hand damping about the left axle, applied with the wheel's speed (P4)")
    B_h_R: float = signal(0.0, "N.m.s/rad", "hand damping about the right axle, applied with the wheel's speed (P4)")
    I_h_L: float = signal(0.0, "kg.m2", "hand inertia about the left axle, moving with the wheel (P4)")
    I_h_R: float = signal(0.0, "kg.m2", "hand inertia about the right axle, moving with the wheel (P4)")
    theta_ref_L: float = signal(0.0, "rad", "rest angle of the left hand's spring K_h (θ − θ_ref), the hand's "
                                "planned angle (P4)")
    theta_ref_R: float = signal(0.0, "rad", "rest angle of the right hand's spring K_h (θ − θ_ref), the hand's "
                                "planned angle (P4)")


class MotorOutputs(NamedTuple):
    """What the drives report."""

    omega_L: float = signal(0.0, "rad/s", "measured left wheel speed (encoder count difference), > 0 forward")
    omega_R: float = signal(0.0, "rad/s", "measured right wheel speed (encoder count difference), > 0 forward")
    theta_L: float = signal(0.0, "rad", "measured left wheel angle (encoder counts)")
    theta_R: float = signal(0.0, "rad", "measured right wheel angle (encoder counts)")
    tau_m_L: float = signal(0.0, "N.m", "left motor torque referred to the wheel axle (n × shaft torque)")
    tau_m_R: float = signal(0.0, "N.m", "right motor torque referred to the wheel axle (n × shaft torque)")
    sat_L: float = signal(0.0, "1", "1 if the left torque command clipped during the last step, else 0")
    sat_R: float = signal(0.0, "1", "1 if the right torque command clipped during the last step, else 0")


_new = tuple.__new__
_Coeffs = tuple[float, ...]


def _clip(delta: float, friction: float, T_c: float) -> float:
    """Friction correction δ, bounded so that the friction it implies, friction − δ, stays within ±T_c."""
    if friction - delta > T_c:
        return friction - T_c
    if friction - delta < -T_c:
        return friction + T_c
    return delta


_Side = Callable[[float, float, float, float, float, float, float, float],
                 tuple[float, float, float, float, float]]


def _side_stepper(co: _Coeffs, n: int, K: float) -> _Side:
    """One side over n sub-steps of (P1)-(P4), coefficients ``co`` of :meth:`MotorPlant._coefficients` bound.

    Linear mode: exact update of the deviations from the held inputs' equilibrium, then the linearly implicit
    Coulomb correction δ (bounded by :func:`_clip`). Saturated mode (|τ_cmd| > τ_lim at the sub-step's start):
    torque loop driven by ±τ_lim, integrator held. The hand's spring K (θ − θ_ref) [N.m] is held over each sub-step
    at its start (the hand's inertia and damping are in ``co``). Returns (ω, θ, τ, z, saturated).
    """
    (a11, a12, a13, g1, a21, a22, a23, g2, a31, a32, a33, g3, a41, a42, a43, g4,
     s11, s12, e11, h1, s22, e21, s31, s32, e31, h3, hs, b_v, K_p, T_c, eps, lim) = co
    tanh, steps = math.tanh, range(n)

    def side(w: float, th: float, tq: float, z: float, w_c: float, t_ff: float, M: float, th_ref: float,
             ) -> tuple[float, float, float, float, float]:
        sat = 0.0
        dth = w_c * hs
        for _ in steps:
            m = M - K * (th - th_ref)
            u = w / eps
            if -19.0 < u < 19.0:
                s = tanh(u)
                d, slope = m - T_c * s, T_c * (1.0 - s * s) / eps
            else:
                d, slope = (m - T_c if u > 0.0 else m + T_c), 0.0
            xw = w_c - w
            cmd = K_p * xw + z + t_ff
            if -lim <= cmd <= lim:
                te = b_v * w_c - d
                xt = tq - te
                xz = z + t_ff - te
                w1 = w_c - a11 * xw + a12 * xt + a13 * xz
                tq1 = te - a21 * xw + a22 * xt + a23 * xz
                z1 = te - t_ff - a31 * xw + a32 * xt + a33 * xz
                th1 = th + dth - a41 * xw + a42 * xt + a43 * xz
                if slope:
                    delta = _clip(-slope * (w1 - w) / (1.0 + g1 * slope), m - d, T_c)
                    w1 += g1 * delta
                    tq1 += g2 * delta
                    z1 += g3 * delta
                    th1 += g4 * delta
            else:
                sat = 1.0
                target = lim if cmd > 0.0 else -lim
                w1 = s11 * w + s12 * tq + e11 * target + h1 * d
                tq1 = s22 * tq + e21 * target
                th1 = th + s31 * w + s32 * tq + e31 * target + h3 * d
                z1 = z
                if slope:
                    delta = _clip(-slope * (w1 - w) / (1.0 + h1 * slope), m - d, T_c)
                    w1 += h1 * delta
                    th1 += h3 * delta
            w, tq, z, th = w1, tq1, z1, th1
        return w, th, tq, z, sat

    return side


class MotorPlant(Model[MotorParams, MotorState, MotorInputs, MotorOutputs]):
    """Both sides of the ergometer: drive velocity loops, torque loops, motors, rollers and chair wheels.

    Examples
    --------
    >>> plant = MotorPlant()
    >>> state = plant.initial_state()
    >>> for _ in range(500):
    ...     state, out = plant.step(state, plant.Inputs(omega_cmd_L=2.0, omega_cmd_R=2.0), 0.001)
    >>> round(out.omega_L, 2)
    2.0
    """

    State = MotorState
    Inputs = MotorInputs
    Outputs = MotorOutputs

    def __init__(self, params: MotorParams | None = None) -> None:
        super().__init__(params or MotorParams())
        p = self.params
        self._cache: dict[tuple[float, float, float], _Coeffs] = {}
        self._h_max = p.h_max
        q = p.angle_quantum
        self._encoder = (q, 1.0 / q, p.T_vel, q / p.T_vel)
        self._delay = bool(p.delay_cycles)
        self._sides: dict[tuple[float, float, float, float], _Side] = {}
        self._coefficients(self._h_max)

    def steady_state(self, omega_L: float = 0.0, omega_R: float = 0.0, *, M_L: float = 0.0, M_R: float = 0.0,
                     tau_ff_L: float = 0.0, tau_ff_R: float = 0.0) -> MotorState:
        """The equilibrium turning at ω_L, ω_R [rad/s] under constant hand moments and feed-forwards [N.m].

        The commands equal the speeds, the motor torque balances friction minus hand moment and the integrator
        holds what the feed-forward does not supply.
        """
        p = self.params
        tau_L = friction_torque(omega_L, p.T_c, p.b_v, p.omega_eps) - M_L
        tau_R = friction_torque(omega_R, p.T_c, p.b_v, p.omega_eps) - M_R
        return self.initial_state(omega_L=omega_L, omega_R=omega_R, tau_L=tau_L, tau_R=tau_R,
                                  z_L=tau_L - tau_ff_L, z_R=tau_R - tau_ff_R, cmd_L=omega_L, cmd_R=omega_R,
                                  ff_L=tau_ff_L, ff_R=tau_ff_R)

    def _coefficients(self, hs: float, I_h: float = 0.0, B_h: float = 0.0) -> _Coeffs:
        """Sub-step coefficients (cached by sub-step length and the hand's inertia and damping, (P4)).

        Linear-mode (Φ, Γ) rows for (ω, τ, z, θ), saturated-mode rows, then h_s, b_v + B_h, K_p, T_c, ω_ε, τ_lim.
        """
        key = round(hs, 15)
        found = self._cache.get((key, I_h, B_h))
        if found is not None:
            return found
        p = self.params
        phi, gam = discretise(*loop_matrices(p, extra_inertia=I_h, extra_damping=B_h), key)
        phs, gas = discretise(*saturated_matrices(p, extra_inertia=I_h, extra_damping=B_h), key)
        # Linear mode, about the equilibrium of the held inputs (ω = ω_c, τ = z + τ_ff = b_v ω_c − d): rows ω, τ,
        # z, θ of Φ over the deviations of (ω, τ, z + τ_ff), each followed by Γ's column for d (the friction
        # correction). θ's own column is (0, 0, 0, 1).
        rows = [float(v) for i in (1, 2, 3, 0) for v in (*phi[i, 1:], gam[i, 2])]
        # Saturated mode: row ω: Φ[ω, τ], Γ[τ_lim, d]; row τ: Φ[τ, τ], Γ[τ_lim] (the others are 0); row θ as ω.
        rows += [float(v) for v in (*phs[1, 1:], *gas[1], phs[2, 2], gas[2, 0], *phs[0, 1:], *gas[0])]
        rows += [key, p.b_v + B_h, p.K_p, p.T_c, p.omega_eps, p.tau_lim]
        if not (rows[3] > 0.0 and rows[19] > 0.0):
            raise ParameterError(f"MotorParams: the wheel speed's response to a torque over a sub-step of {hs!r} s "
                                 "is not positive; the velocity loop is too fast for h_max (reduce h_max)")
        coeffs = tuple(rows)
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key, I_h, B_h] = coeffs
        return coeffs

    def _stepper(self, h: float, K_h: float, B_h: float, I_h: float) -> _Side:
        """One side's step of h [s] under a hand of impedance K_h, B_h, I_h (cached; refused if negative)."""
        found = self._sides.get((h, K_h, B_h, I_h))
        if found is not None:
            return found
        for name, value, unit in (("K_h", K_h, "N.m/rad"), ("B_h", B_h, "N.m.s/rad"), ("I_h", I_h, "kg.m2")):
            if value < 0.0:
                raise InputError(f"MotorPlant: input {name} = {value!r} {unit} must be >= 0 (the hand's impedance)")
        n = 1 if h <= self._h_max else math.ceil(h / self._h_max - 1e-9)
        side = _side_stepper(self._coefficients(h / n, I_h, B_h), n, K_h)
        if len(self._sides) > 64:
            self._sides.clear()
        self._sides[h, K_h, B_h, I_h] = side
        return side

    def advance(self, state: MotorState, inputs: MotorInputs, h: float) -> MotorState:
        """Advance both sides by h [s] in sub-steps of at most ``h_max`` (see the module docstring)."""
        (w_L, w_R, th_L, th_R, tq_L, tq_R, z_L, z_R, c_L, c_R, f_L, f_R, _, _) = state
        oc_L, oc_R, ff_L, ff_R, M_L, M_R, K_L, K_R, B_L, B_R, I_L, I_R, ref_L, ref_R = inputs
        if self._delay:
            c_L, c_R, f_L, f_R, oc_L, oc_R, ff_L, ff_R = oc_L, oc_R, ff_L, ff_R, c_L, c_R, f_L, f_R
        else:
            c_L, c_R, f_L, f_R = oc_L, oc_R, ff_L, ff_R
        w_L, th_L, tq_L, z_L, s_L = self._stepper(h, K_L, B_L, I_L)(w_L, th_L, tq_L, z_L, oc_L, ff_L, M_L, ref_L)
        w_R, th_R, tq_R, z_R, s_R = self._stepper(h, K_R, B_R, I_R)(w_R, th_R, tq_R, z_R, oc_R, ff_R, M_R, ref_R)
        return _new(MotorState, (w_L, w_R, th_L, th_R, tq_L, tq_R, z_L, z_R, c_L, c_R, f_L, f_R, s_L, s_R))

    def outputs(self, state: MotorState) -> MotorOutputs:
        """Encoder angle and count-difference speed, motor torque at the wheel, saturation flags.

        The encoder formulas are :func:`encoder_angle` and :func:`encoder_speed`, inlined here for speed
        (``tests/test_motor.py`` holds them equal).
        """
        q, inv_q, T_vel, rate = self._encoder
        floor = math.floor
        w_L, w_R, th_L, th_R, tq_L, tq_R = state[:6]
        k_L, k_R = floor(th_L * inv_q), floor(th_R * inv_q)  # encoder_angle, encoder_speed inlined (cost)
        return _new(MotorOutputs, (
            rate * (k_L - floor((th_L - w_L * T_vel) * inv_q)), rate * (k_R - floor((th_R - w_R * T_vel) * inv_q)),
            q * k_L, q * k_R, tq_L, tq_R, state[12], state[13]))
