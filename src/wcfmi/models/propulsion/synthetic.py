"""A synthetic wheelchair user: periodic pushes on both handrims, with forces and an optional hand impedance.

Time course (both hands together, synchronous propulsion). From ``t_start`` on, every cycle of 1/f [s] opens
with a push of T_p = duty/f, the hand on the rim, then a recovery, the hand off. During a push the user means
the moment

    M_ff(τ) = M_peak (1 ∓ steer) sin(π τ / T_p),      τ ∈ [0, T_p) the time since onset,

(left −, right +: ``steer`` > 0 turns left, as ω > 0 does in models.md §0), 0 in recovery. The user's own
turn adds to the ``steer`` input: steer = clip(steer_in + turn_steer [turn_start ≤ t < turn_stop], −1, 1), t the
step's start, so that a system carries its scenario's turn in its parameters (the ergometer demo's: 0.3 over the
middle third of 20 s).

Forces (so that MEF exists, models.md §4). The hand applies its moment as a tangential force F_t = M / r_h
at the rim (no moment of the hand itself, so the user's FEF equals its MEF) plus a non-tangential force of
magnitude F_n = F_grip + κ_n |F_t|: F_grip holds the rim even when no moment is meant (it is what a
push-detection threshold on F_tot sees at contact), κ_n the part of the push that is not tangential. F_n is
split into a radial part −F_n cos β (toward the hub) and an axial part F_n sin β (> 0 outward). Hence
MEF = F_t / √(F_t² + F_n²): 0 at the ends of a push, 67 % at the default peak (10 N·m, F_grip = 15 N,
κ_n = 0.7), within the 60–80 % the project takes as realistic mid-push. The hand's angle on the rim follows
the wheel from φ_on at onset (the geometry of :mod:`wcfmi.models.biofeedback`).

Hand impedance (optional, :class:`~wcfmi.models.hand.HandImpedance`). Without it the user is a pure source:
the moments follow time alone. With it the hand, once on the rim, is tied to the arm's planned motion
through Z_h(s) = m_h s + b_h + k_h/s at the handrim radius (models.md §3), the equilibrium-trajectory view of
the arm. The user plans the motion its intended moment would give a wheel of inertia ``I_plan`` (its
internal model of the chair), from the rim's motion at contact (θ_on, ω_on):

    α_ref = M_ff / I_plan,   ω_ref = ω_on + ∫ α_ref dτ,   θ_ref = θ_on + ∫ ω_ref dτ   (closed forms),

and about the axle the hand applies

    M = M_ff + K (θ_ref − θ) + B (ω_ref − ω) + I_h (α_ref − ω̇),   K = k_h r_h², B = b_h r_h², I_h = m_h r_h².

The user outputs it also as its affine form in the wheel's motion (models.md §3, (P4)), the spring referred to the
hand's planned angle θ_ref (also an output): M = M_free − K (θ − θ_ref) − B ω − I_h ω̇, M_free = M_ff + B ω_ref
+ I_h α_ref, bounded by the intended moment and the speed however far the wheel has turned.

A wheel that moves as planned gets M = M_ff; one that runs ahead of the hand (lighter, or driven) gets
less, one that lags (heavier, braked, more resistance) more. The user reads the wheel's angle and speed
at the step's start (held over the step), ω̇ as the backward difference of the speed inputs. That explicit
coupling is the loop the stability study of models.md §3 is about: stepped with
a wheel of inertia I (one step of delay, as a co-simulation master gives it), it diverges when I < I_h.
M may turn negative (the gripping hand brakes) if the wheel runs far ahead of the plan.

Cruising (``v_target`` > 0, the default 1.2 m/s). A user holds a speed by the effort of each push, so every
push is the half-sine above scaled at its onset by :func:`push_scale` (M_peak × scale, 0 ≤ scale ≤ s_max):
a proportional-integral regulator sampled once per cycle, on the speed the user feels, v = r (ω_L + ω_R)/2
from the wheel inputs. The proportional part corrects the fraction k_p of the error of the speed at onset
within that push; the integral part learns, from the error of the mean speed over the cycle just ended
(r times the mean wheel angle turned over it, times the cadence), the effort the resistance takes. Errors
are counted in pushes: the user plans that a push at scale 1 adds r M_peak T_p (2/π) / I_plan to the speed
(0.16 m/s with the defaults), its internal model of the chair. The integral starts at 0 and is held while
the scale is clipped, so the start-up pushes (up to s_max M_peak) wind nothing up; with the defaults the
chair is within 10 % of the target after 2-3 pushes and settles with < 10 % overshoot.

Without regulation (``v_target`` = 0) every push is at M_peak: the mean propulsive force
2 M_peak duty (2/π) / r (14.9 N with M_peak = 10 N·m and r = 0.30 m) either exceeds the chair's resistance
(≈ 10.8 N for the default chair of models.md §0), and the chair speeds up until air drag balances, or falls
short of it and the chair slows down. About 7.3 N·m balances the default chair's rolling resistance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import cos, sin
from typing import NamedTuple

from wcfmi.models.base import EVENT_TOLERANCE, Model, Parameters, param, signal, step_end
from wcfmi.models.hand import HandImpedance

# --- pure functions -------------------------------------------------------------------------------------

def time_in_push(t: float, tol: float, t_start: float, cadence: float, duty: float) -> float:
    """Time τ [s] since the onset of the push under way at ``t`` [s], or −1.0 in recovery (or before start).

    Pushes start at ``t_start + k / cadence`` [s] (k = 0, 1, ...) and last ``duty / cadence``. A time within
    ``tol`` [s] before an onset or a push's end counts as that event (``tol`` = EVENT_TOLERANCE h at a step's
    end, :mod:`wcfmi.models.base`): both switches fall on the same step whether the master's t is k h or a sum.

    Examples
    --------
    >>> round(time_in_push(2.35, 1e-9, 0.25, 1.0, 0.35), 9), time_in_push(2.65, 1e-9, 0.25, 1.0, 0.35)
    (0.1, -1.0)
    >>> time_in_push(0.6 - 1e-12, 1e-9, 0.25, 1.0, 0.35)
    -1.0
    """
    margin = tol * cadence
    cycles = (t - t_start) * cadence
    k = math.floor(cycles + margin)
    phase = cycles - k
    if k < 0 or phase >= duty - margin:
        return -1.0
    return phase / cadence if phase > 0.0 else 0.0


class HandConstants(NamedTuple):
    """What :func:`hand_on_rim` needs, derived once from the parameters (units as in the module docstring).

    ``w_p`` = π / T_p [rad/s] is the rate of the half-sine; β enters by its cosine and sine.
    """

    w_p: float
    r_h: float
    phi_on: float
    F_grip: float
    kappa_n: float
    cos_beta: float
    sin_beta: float
    K: float
    B: float
    I_h: float
    I_plan: float


def hand_on_rim(
    tau: float, M_peak: float, theta: float, omega: float, alpha: float, touching: float, theta_on: float,
    omega_on: float, c: HandConstants,
) -> tuple[float, float, float, float, float, float, float, float]:
    """One hand τ [s] into a push: its moment, affine form, force components and push memory (module docstring).

    With M_ff = M_peak sin(π τ / T_p) and the planned motion of a wheel of inertia I_plan driven by it,
    a = M_peak / I_plan, α_ref = a sin(π τ / T_p), ω_ref = ω_on + a (T_p/π) (1 − cos(π τ / T_p)),
    θ_ref = θ_on + ω_on τ + a (T_p/π) (τ − (T_p/π) sin(π τ / T_p)):
    M = M_ff + K (θ_ref − θ) + B (ω_ref − ω) + I_h (α_ref − α). Then F_t = M / r_h,
    F_n = F_grip + κ_n |F_t|, radial −F_n cos β, axial F_n sin β, and (Fx, Fy) = F_t e_t + F_r e_r at the
    hand angle φ_h = φ_on + θ − θ_on (e_t, e_r as in :mod:`wcfmi.models.biofeedback`).

    Parameters
    ----------
    tau
        Time since the push's onset [s].
    M_peak
        Peak intended moment [N.m] (steering included).
    theta, omega, alpha
        The wheel's angle [rad], speed [rad/s] and acceleration [rad/s2].
    touching
        1 if the hand was already on the rim, else 0: the push starts now, and θ_on, ω_on are set from the
        wheel (θ_on back to the onset time, θ − ω τ).
    theta_on, omega_on
        The wheel's angle [rad] and speed [rad/s] at the push's onset.
    c
        Constants; K = B = I_h = 0 make a pure source.

    Returns
    -------
    tuple
        (M [N.m], M_free [N.m], θ_ref [rad], Fx [N], Fy [N], Fz [N], θ_on [rad], ω_on [rad/s]); M_free = M_ff
        + B ω_ref + I_h α_ref is the free term of the affine form M = M_free − K (θ − θ_ref) − B ω − I_h α
        (models.md §3, (P4)).
    """
    w_p, r_h, phi_on, F_grip, kappa_n, cos_b, sin_b, K, B, I_h, I_plan = c
    if touching < 0.5:
        omega_on, theta_on = omega, theta - omega * tau
    x = w_p * tau
    s = sin(x)
    a = M_peak / I_plan
    a_T = a / w_p
    M_ff = M_peak * s
    theta_ref = theta_on + omega_on * tau + a_T * (tau - s / w_p)
    omega_ref = omega_on + a_T * (1.0 - cos(x))
    alpha_ref = a * s
    M = M_ff + K * (theta_ref - theta) + B * (omega_ref - omega) + I_h * (alpha_ref - alpha)
    M_free = M_ff + B * omega_ref + I_h * alpha_ref
    F_t = M / r_h
    F_r = -(F_grip + kappa_n * abs(F_t))
    phi_h = phi_on + theta - theta_on
    cos_h, sin_h = cos(phi_h), sin(phi_h)
    F_in = F_r * cos_b
    return (M, M_free, theta_ref, F_t * cos_h + F_in * sin_h, F_in * cos_h - F_t * sin_h, -F_r * sin_b, theta_on,
            omega_on)


def push_scale(
    v_now: float, v_mean: float, v_target: float, s_int: float, gain: float, k_p: float, k_i: float, s_max: float,
) -> tuple[float, float]:
    """The cruising regulator: the scale in [0, s_max] of the next push, and the new integral part.

    ``gain`` [m/s] is the speed a push at scale 1 would add, as the user plans it (module docstring). The push
    corrects the fraction k_p of the error in the speed now, v_target − v_now [m/s]; the integral part learns
    what the resistance takes from the error of the mean speed v̄ over the cycle just ended:
    scale = clip(s_int + k_p (v_target − v_now) / gain, 0, s_max), s_int ← s_int + k_i (v_target − v̄) / gain,
    the integral held while the scale is clipped (no wind-up during start-up or coasting).

    Examples
    --------
    >>> push_scale(1.2, 1.2, 1.2, 0.7, 0.16, 0.5, 0.25, 3.0)
    (0.7, 0.7)
    >>> [round(x, 4) for x in push_scale(1.04, 1.1, 1.2, 0.7, 0.16, 0.5, 0.25, 3.0)]
    [1.2, 0.8562]
    >>> push_scale(0.0, 0.0, 1.2, 1.0, 0.16, 0.5, 0.25, 3.0)
    (3.0, 1.0)
    """
    scale = s_int + k_p * (v_target - v_now) / gain
    if scale > s_max:
        return s_max, s_int
    if scale < 0.0:
        return 0.0, s_int
    return scale, max(0.0, s_int + k_i * (v_target - v_mean) / gain)


# --- parameters -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SyntheticUserParams(Parameters):
    """How the synthetic user pushes (defaults: an adult at a comfortable speed on a hard floor)."""

    cadence: float = param(1.0, "Hz", "push frequency (cycles per second)", gt=0.0, le=5.0)
    duty: float = param(0.35, "1", "push time / cycle time", gt=0.0, lt=1.0)
    M_peak_L: float = param(10.0, "N.m", "peak intended moment of the left hand in its strongest push "
                            "(the regulator scales each push by at most 1)", ge=0.0)
    M_peak_R: float = param(10.0, "N.m", "peak intended moment of the right hand in its strongest push "
                            "(the regulator scales each push by at most 1)", ge=0.0)
    t_start: float = param(0.25, "s", "onset of the first push (hands off the rims before)", gt=0.0)
    r_h: float = param(0.27, "m", "handrim radius (models.md §0)", gt=0.0)
    phi_on: float = param(-1.0, "rad", "hand angle on the rim at push onset, from top dead centre, "
                          "> 0 forward", ge=-math.pi, le=math.pi)
    F_grip: float = param(15.0, "N", "non-tangential force holding the rim whenever the hand is on it",
                          ge=0.0)
    kappa_n: float = param(0.7, "1", "non-tangential force per unit of tangential force", ge=0.0)
    beta: float = param(0.35, "rad", "angle of the non-tangential force out of the wheel plane, > 0 outward",
                        ge=-math.pi / 2, le=math.pi / 2)
    I_plan: float = param(4.15, "kg.m2", "wheel inertia the user plans its hand motion for (with a hand "
                          "impedance); default: one wheel's share of the default chair, (m/2 + I_w/r²) r²",
                          gt=0.0)
    v_target: float = param(1.2, "m/s", "cruising speed the user holds by scaling each push (everyday "
                            "cruising, 1.1-1.3 m/s); 0: no regulation, every push at M_peak", ge=0.0)
    r: float = param(0.30, "m", "rear wheel radius: the user's speed is r times the mean wheel speed",
                     gt=0.0)
    s_max: float = param(3.0, "1", "strongest push the regulator asks for, in units of M_peak (start-up "
                         "pushes)", ge=1.0)
    k_p: float = param(0.8, "1", "regulator: fraction of the last cycle's speed error a push corrects "
                       "(proportional part)", ge=0.0, lt=2.0)
    k_i: float = param(0.1, "1", "regulator: fraction of the last cycle's speed error added to the push "
                       "for good (integral part: what the resistance takes)", ge=0.0, lt=1.0)
    turn_steer: float = param(0.0, "1", "the user's own turn: steering asymmetry added to the steer input from "
                              "turn_start to turn_stop (> 0 turns left)", ge=-2.0, le=2.0)
    turn_start: float = param(0.0, "s", "start of the user's own turn (the step that starts there steers)",
                              ge=0.0)
    turn_stop: float = param(0.0, "s", "end of the user's own turn (the step that starts there no longer "
                             "steers); <= turn_start: no turn", ge=0.0)


# --- the model ------------------------------------------------------------------------------------------


class UserInputs(NamedTuple):
    """The wheels' motion the hands feel, and the steering asymmetry."""

    theta_L: float = signal(0.0, "rad", "wheel angle, > 0 rolling forward (continuous), left")
    theta_R: float = signal(0.0, "rad", "wheel angle, > 0 rolling forward (continuous), right")
    omega_L: float = signal(0.0, "rad/s", "wheel angular velocity, > 0 rolling forward, left")
    omega_R: float = signal(0.0, "rad/s", "wheel angular velocity, > 0 rolling forward, right")
    steer: float = signal(0.0, "1", "steering asymmetry in [-1, 1] (clipped): right moment × (1 + steer), "
                          "left × (1 − steer); > 0 turns left")


class UserOutputs(NamedTuple):
    """Hand moments, force components and contact of both hands."""

    M_L: float = signal(0.0, "N.m", "hand moment about the wheel axle, > 0 pushing forward, left")
    M_R: float = signal(0.0, "N.m", "hand moment about the wheel axle, > 0 pushing forward, right")
    Fx_L: float = signal(0.0, "N", "hand force on the pushrim, forward (wheel plane, frame not turning with it), left")
    Fx_R: float = signal(0.0, "N", "hand force on the pushrim, forward (wheel plane, frame not turning with it), right")
    Fy_L: float = signal(0.0, "N", "hand force on the pushrim, up (wheel plane, frame not turning with it), left")
    Fy_R: float = signal(0.0, "N", "hand force on the pushrim, up (wheel plane, frame not turning with it), right")
    Fz_L: float = signal(0.0, "N", "hand force on the pushrim along the axle, > 0 outward, left")
    Fz_R: float = signal(0.0, "N", "hand force on the pushrim along the axle, > 0 outward, right")
    contact_L: float = signal(0.0, "1", "hand on the pushrim: 1 in contact, 0 in recovery, left")
    contact_R: float = signal(0.0, "1", "hand on the pushrim: 1 in contact, 0 in recovery, right")
    M_free_L: float = signal(0.0, "N.m", "free term of the hand moment's affine form M = M_free − K_h (θ − θ_ref) − "
                             "B_h ω − I_h ω̇ on the wheel (M itself without a hand impedance), left")
    M_free_R: float = signal(0.0, "N.m", "free term of the hand moment's affine form M = M_free − K_h (θ − θ_ref) − "
                             "B_h ω − I_h ω̇ on the wheel (M itself without a hand impedance), right")
    K_h_L: float = signal(0.0, "N.m/rad", "hand stiffness about the axle, k_h r_h², in contact (else 0), left")
    K_h_R: float = signal(0.0, "N.m/rad", "hand stiffness about the axle, k_h r_h², in contact (else 0), right")
    B_h_L: float = signal(0.0, "N.m.s/rad", "hand damping about the axle, b_h r_h², in contact (else 0), left")
    B_h_R: float = signal(0.0, "N.m.s/rad", "hand damping about the axle, b_h r_h², in contact (else 0), right")
    I_h_L: float = signal(0.0, "kg.m2", "hand inertia about the axle, m_h r_h², in contact (else 0), left")
    I_h_R: float = signal(0.0, "kg.m2", "hand inertia about the axle, m_h r_h², in contact (else 0), right")
    theta_ref_L: float = signal(0.0, "rad", "hand's planned angle, the rest angle of its spring K_h (θ − θ_ref) in "
                                "the affine form, in contact (else 0), left")
    theta_ref_R: float = signal(0.0, "rad", "hand's planned angle, the rest angle of its spring K_h (θ − θ_ref) in "
                                "the affine form, in contact (else 0), right")


class UserState(NamedTuple):
    """The outputs at the current time and the memory of each hand's push (time is the master's ``t``).

    ``theta_on`` is the wheel angle at the push's onset time, ``omega_on`` its speed then; ``omega_prev`` the
    previous speed input (for ω̇). The regulator keeps the mean wheel angle at the last onset
    (``theta_cycle``), how many onsets it saw (``cycles``, counted to 1), its integral part ``s_int`` and the
    ``scale`` of the push under way (1 without regulation).
    """

    M_L: float = 0.0
    M_R: float = 0.0
    Fx_L: float = 0.0
    Fx_R: float = 0.0
    Fy_L: float = 0.0
    Fy_R: float = 0.0
    Fz_L: float = 0.0
    Fz_R: float = 0.0
    contact_L: float = 0.0
    contact_R: float = 0.0
    M_free_L: float = 0.0
    M_free_R: float = 0.0
    K_h_L: float = 0.0
    K_h_R: float = 0.0
    B_h_L: float = 0.0
    B_h_R: float = 0.0
    I_h_L: float = 0.0
    I_h_R: float = 0.0
    theta_ref_L: float = 0.0
    theta_ref_R: float = 0.0
    theta_on_L: float = 0.0
    theta_on_R: float = 0.0
    omega_on_L: float = 0.0
    omega_on_R: float = 0.0
    omega_prev_L: float = 0.0
    omega_prev_R: float = 0.0
    theta_cycle: float = 0.0
    cycles: float = 0.0
    s_int: float = 0.0
    scale: float = 1.0


_new = tuple.__new__
"""Build a NamedTuple from a tuple of all its fields, without the keyword machinery (the hot path)."""


class SyntheticUser(Model[SyntheticUserParams, UserState, UserInputs, UserOutputs]):
    """Periodic pushes on both rims, a pure time-driven source or, with a hand impedance, a closed loop.

    Parameters
    ----------
    params
        How the user pushes (defaults: :class:`SyntheticUserParams`).
    hand
        Hand impedance coupling the hand to the rim during contact; ``None`` (default): a pure source whose
        moments ignore the wheels' motion (the angle still sets the force directions).

    Examples
    --------
    >>> user = SyntheticUser(SyntheticUserParams(cadence=1.0, duty=0.4, M_peak_L=10.0, M_peak_R=10.0))
    >>> res = user.simulate([0.0, 0.25, 0.45])
    >>> res["M_L"].round(6).tolist(), res["contact_L"].tolist()
    ([0.0, 0.0, 10.0], [0.0, 1.0, 1.0])
    """

    State = UserState
    Inputs = UserInputs
    Outputs = UserOutputs

    def __init__(self, params: SyntheticUserParams | None = None, *, hand: HandImpedance | None = None
                 ) -> None:
        super().__init__(params or SyntheticUserParams())
        self.hand = hand
        p = self.params
        r2 = p.r_h * p.r_h
        z = hand or HandImpedance(m_h=0.0, b_h=0.0, k_h=0.0)
        self.constants = HandConstants(math.pi * p.cadence / p.duty, p.r_h, p.phi_on, p.F_grip, p.kappa_n,
                                       math.cos(p.beta), math.sin(p.beta), z.k_h * r2, z.b_h * r2, z.m_h * r2,
                                       p.I_plan)
        self._clock = (p.t_start, p.cadence, p.duty)
        self._M_peak = (p.M_peak_L, p.M_peak_R)
        # The speed a push at M_peak adds to a wheel of inertia I_plan: r ∫M dt / I_plan = r M T_p (2/π) / I_plan.
        gain = p.r * 0.5 * (p.M_peak_L + p.M_peak_R) * (p.duty / p.cadence) * (2.0 / math.pi) / p.I_plan
        self._regulator = (p.v_target if gain > 0.0 else 0.0, gain, p.r * p.cadence, p.r, p.k_p, p.k_i, p.s_max)
        self._turn = (p.turn_steer, p.turn_start, p.turn_stop)

    def advance_at(self, state: UserState, inputs: UserInputs, t: float, h: float) -> UserState:
        """Both hands at the step's end (:func:`~wcfmi.models.base.step_end` of the master's t), inputs held."""
        (_, _, _, _, _, _, _, _, on_l, on_r, _, _, _, _, _, _, _, _, _, _, th0_l, th0_r, w0_l, w0_r, w_prev_l,
         w_prev_r, th_cycle, cycles, s_int, scale) = state
        th_l, th_r, w_l, w_r, steer = inputs
        tau = time_in_push(step_end(t, h), EVENT_TOLERANCE * h, *self._clock)
        if tau < 0.0:
            return _new(UserState, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, w_l, w_r, th_cycle, cycles, s_int, scale))
        v_target, gain, r_cadence, r, k_p, k_i, s_max = self._regulator
        if on_l < 0.5 and v_target > 0.0:  # a push starts: its effort from the mean speed of the cycle ended
            th_onset = 0.5 * (th_l + th_r - (w_l + w_r) * tau)
            v_now = 0.5 * r * (w_l + w_r)
            v_mean = r_cadence * (th_onset - th_cycle) if cycles > 0.5 else v_now
            scale, s_int = push_scale(v_now, v_mean, v_target, s_int, gain, k_p, k_i, s_max)
            th_cycle, cycles = th_onset, 1.0
        turn_steer, turn_start, turn_stop = self._turn
        if turn_start <= t < turn_stop:  # the user's own turn (module docstring)
            steer = steer + turn_steer
        steer = 1.0 if steer > 1.0 else -1.0 if steer < -1.0 else steer
        M_pk_l, M_pk_r = self._M_peak
        c = self.constants
        M_l, F0_l, ref_l, Fx_l, Fy_l, Fz_l, th0_l, w0_l = hand_on_rim(
            tau, scale * M_pk_l * (1.0 - steer), th_l, w_l, (w_l - w_prev_l) / h, on_l, th0_l, w0_l, c)
        M_r, F0_r, ref_r, Fx_r, Fy_r, Fz_r, th0_r, w0_r = hand_on_rim(
            tau, scale * M_pk_r * (1.0 + steer), th_r, w_r, (w_r - w_prev_r) / h, on_r, th0_r, w0_r, c)
        K, B, I_h = c.K, c.B, c.I_h
        return _new(UserState, (M_l, M_r, Fx_l, Fx_r, Fy_l, Fy_r, Fz_l, Fz_r, 1.0, 1.0, F0_l, F0_r, K, K, B, B,
                                I_h, I_h, ref_l, ref_r, th0_l, th0_r, w0_l, w0_r, w_l, w_r, th_cycle, cycles, s_int,
                                scale))

    def outputs(self, state: UserState) -> UserOutputs:
        """Return the outputs kept in the state."""
        return _new(UserOutputs, state[:20])
