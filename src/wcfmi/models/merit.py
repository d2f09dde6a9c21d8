"""Figures of merit of the haptic ergometer and the stability of its loop with the user (models.md §3, §6).

- :func:`tracking_error`: RMS(ω_wheel − ω*)/RMS(ω*) (models.md §3; the paper reports 0.9 %).
- :func:`frequency_response`, :func:`ergometer_frequency_response`: |ω_wheel/ω*| and phase from a stepped sine
  sweep, with and without the compensators.
- :func:`effective_mass` (check K8) and :func:`mass_admittance` (check K9).
- :func:`loop_matrix`, :func:`spectral_radius`, :func:`stability_map`, :func:`critical_mass`,
  :func:`critical_yaw_inertia`, :func:`simulate_hand_loop`: the stability of the closed loop hand + virtual chair
  + compensator + plant.

Stability method. The loop is sampled (every component steps at h and exchanges values at t_k, Jacobi-style,
so each component adds one step between its input and its output) and its components are linear near a cruise
(Coulomb terms saturated, no limit active, the chair's resistances constant), so the rigorous test is the
spectral radius of the linear one-step map x_k+1 = A x_k of the whole loop — plant sampled exactly
(:func:`~wcfmi.models.motor.discretise`), the transport delay, the compensator's and the chair's one-step
outputs and any extra measurement delay as shift states. It is built here from the physics
(:func:`~wcfmi.models.motor.loop_matrices`, the lead and (F1), (W1)–(W2) linearised), independently of the
models' stepping code; :func:`simulate_hand_loop` cross-checks it with the nonlinear models stepped in time on
each side of the boundary. A frequency-domain (Nyquist or passivity) test would need the delays as e^{−sT}
and the sampling's aliasing by hand; the eigenvalues carry both exactly.

The hand (models.md §3, :class:`~wcfmi.models.hand.HandImpedance`) grips both rims: its mass I_h = m_h r_h²
moves rigidly with the real wheel (it adds to the plant's inertia) and its spring and damper K = k_h r_h²,
B = b_h r_h² pull the wheel toward the user's intended motion, sampled at t_k and held over the step (as a
co-simulated hand gives them; the continuous spring differs by B h/I ≈ 0.5 % per step). The pushrim measures
the moment the hand transmits, M = −B Δω − K Δθ − I_h ω̇ — its inertial part is what makes a light virtual
chair unstable. With identical sides the loop splits into a common mode (per-wheel virtual inertia
m r²/2 + I_w) and a differential mode (J r²/(2b²) + I_w), hence a critical mass independent of J and a critical
yaw inertia independent of m — the form of the paper's limits (18 kg, 1 kg·m², models.md §3). At the defaults
the boundary lies at m ≈ 5.7 kg and J ≈ 0.45 kg·m² (``tests/test_merit.py`` prints it), where the per-wheel
virtual inertia is ≈ 3.3 I_h.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wcfmi.errors import InputError
from wcfmi.models.compensator import Compensator, CompensatorParams, lead_coefficients
from wcfmi.models.hand import HandImpedance
from wcfmi.models.motor import MotorParams, MotorPlant, discretise, loop_matrices, wheel_acceleration
from wcfmi.models.wheelchair import ChairParams, Wheelchair
from wcfmi.results import Result

FloatArray = NDArray[np.float64]

R_WHEEL, B_HALF, R_HANDRIM, I_WHEEL = 0.30, 0.28, 0.27, 0.10
"""Virtual chair geometry defaults [m, m, m, kg.m2] (models.md §0)."""


# --- accuracy ----------------------------------------------------------------------------------------------------

def tracking_error(omega_wheel: ArrayLike, omega_ref: ArrayLike) -> float:
    """RMS(ω_wheel − ω*)/RMS(ω*) [1] of equally long series of wheel and reference speeds [rad/s] (models.md §3).

    Raises
    ------
    InputError
        Series of different shapes, non-finite values, or a reference whose RMS is 0.

    Examples
    --------
    >>> round(tracking_error([2.02, 3.03], [2.0, 3.0]), 6)
    0.01
    """
    wheel, ref = np.asarray(omega_wheel, dtype=np.float64), np.asarray(omega_ref, dtype=np.float64)
    if wheel.shape != ref.shape or wheel.size == 0:
        raise InputError(f"tracking_error: omega_wheel {wheel.shape} and omega_ref {ref.shape} [rad/s] must be "
                         "non-empty and of the same shape")
    if not (np.all(np.isfinite(wheel)) and np.all(np.isfinite(ref))):
        raise InputError("tracking_error: omega_wheel and omega_ref [rad/s] must be finite")
    rms_ref = float(np.sqrt(np.mean(ref**2)))
    if rms_ref == 0.0:
        raise InputError("tracking_error: RMS(omega_ref) = 0 rad/s; the relative error is undefined")
    return float(np.sqrt(np.mean((wheel - ref) ** 2))) / rms_ref


def sine_response(t: ArrayLike, u: ArrayLike, y: ArrayLike, f: float) -> complex:
    """Complex gain Y/U at frequency f [Hz] of a steady sinusoidal record: least squares on [1, cos, sin] of each.

    ``t`` [s], ``u`` and ``y`` in any consistent units; the record should hold whole periods.
    """
    time = np.asarray(t, dtype=np.float64)
    basis = np.column_stack([np.ones_like(time), np.cos(2 * np.pi * f * time), np.sin(2 * np.pi * f * time)])
    (_, cu, su), (_, cy, sy) = (np.linalg.lstsq(basis, np.asarray(s, dtype=np.float64), rcond=None)[0]
                                for s in (u, y))
    return complex(cy, -sy) / complex(cu, -su)


def frequency_response(
    run: Callable[[FloatArray, FloatArray], FloatArray], freqs: ArrayLike, *, h: float = 1e-3,
    offset: float = 3.0, amplitude: float = 0.5, settle: float = 1.0, periods: int = 4,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Stepped sine sweep: for each f, ω* = offset + amplitude sin(2π f t) through ``run(t, ω*) -> ω_wheel``.

    The first ``settle`` seconds (and at least one period) are left out; the gain is fitted on the next
    ``periods`` whole periods (:func:`sine_response`). The default offset keeps the wheel away from the Coulomb
    friction's zero crossing, where the plant is nonlinear.

    Returns
    -------
    (freqs [Hz], magnitude [1], phase [deg])
    """
    f_arr = np.asarray(freqs, dtype=np.float64)
    gains = []
    for f in f_arr.tolist():
        start = max(settle, 1.0 / f)
        n = round((start + periods / f) / h)
        t = np.arange(n + 1) * h
        y = run(t, np.asarray(offset + amplitude * np.sin(2 * np.pi * f * t), dtype=np.float64))
        keep = t >= t[-1] - periods / f
        gains.append(sine_response(t[keep], offset + amplitude * np.sin(2 * np.pi * f * t[keep]), y[keep], f))
    g = np.asarray(gains)
    return f_arr, np.abs(g), np.degrees(np.angle(g))


def ergometer_frequency_response(
    freqs: ArrayLike, *, compensated: bool = True, compensator: CompensatorParams | None = None,
    plant: MotorParams | None = None, h: float = 1e-3, offset: float = 3.0, amplitude: float = 0.5,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """|ω_wheel/ω*| and phase [deg] of the ergometer (both wheels alike, no hand) from a stepped sine sweep.

    ``compensated``: the virtual chair's speed passes the :class:`~wcfmi.models.compensator.Compensator`
    (``compensator`` parameters, defaults if None), whose outputs reach the plant one step later (Jacobi
    exchange); otherwise ω* goes straight to the drive's velocity command, no feed-forward. ω_wheel is the
    plant's measured speed (``plant`` parameters, defaults if None).
    """
    def run(t: FloatArray, omega_ref: FloatArray) -> FloatArray:
        motor = MotorPlant(plant)
        w0 = float(omega_ref[0])
        comp = Compensator(compensator) if compensated else None
        c_state = None if comp is None else comp.steady_state(w0, w0)
        ff0 = 0.0 if c_state is None else c_state.ff_L
        m_state = motor.steady_state(w0, w0, tau_ff_L=ff0, tau_ff_R=ff0)
        m_out = motor.outputs(m_state)
        out = [m_out.omega_L]
        for k in range(len(t) - 1):
            ref, step = float(omega_ref[k]), float(t[k + 1] - t[k])
            if comp is None or c_state is None:
                inputs = motor.Inputs(ref, ref)
            else:
                c_out = comp.outputs(c_state)
                inputs = motor.Inputs(c_out.omega_cmd_L, c_out.omega_cmd_R, c_out.tau_ff_L, c_out.tau_ff_R)
                c_state, _ = comp.step(c_state, comp.Inputs(ref, ref), step)
            m_state, m_out = motor.step(m_state, inputs, step)
            out.append(m_out.omega_L)
        return np.asarray(out)

    return frequency_response(run, freqs, h=h, offset=offset, amplitude=amplitude)


# --- passivity figures (models.md §3, checks K8, K9) ------------------------------------------------------------

def effective_mass(m: float, J: float, b: float = B_HALF) -> float:
    """Per-wheel effective mass of the virtual chair at the rim (1/m + b²/J)⁻¹ [kg] (models.md §3, check K8).

    ``m`` [kg], yaw inertia ``J`` [kg.m2] (``inf``: no yaw, the mass itself), half track ``b`` [m].

    Examples
    --------
    >>> round(effective_mass(18.0, 1.0, 0.28), 2)
    7.47
    """
    return 1.0 / (1.0 / m + b * b / J)


METHODS = ("forward", "backward", "tustin")


def mass_admittance(m: float, T: float, omega: float, method: str) -> complex:
    """Y(e^{jωT}) [m/(N.s)] of a pure mass m [kg] discretised at step T [s] (models.md §3, check K9).

    forward Euler v⁺ = v + T F/m: Y = T/(m(z − 1)); backward Euler v⁺ = v + T F⁺/m: Y = T z/(m(z − 1));
    Tustin: Y = T (z + 1)/(2m (z − 1)). Re{Y} is −T/(2m), +T/(2m) and 0 at every ω ≠ 0: forward Euler
    generates energy, backward Euler dissipates, Tustin is lossless.

    Examples
    --------
    >>> f"{mass_admittance(18.0, 1e-3, 10.0, 'forward').real:.3e}"
    '-2.778e-05'
    """
    z = complex(math.cos(omega * T), math.sin(omega * T))
    numerator = {"forward": 1.0, "backward": z, "tustin": (z + 1.0) / 2.0}.get(method)
    if numerator is None:
        raise InputError(f"mass_admittance: method = {method!r} must be one of {', '.join(METHODS)}")
    return T * numerator / (m * (z - 1.0))


# --- stability of the loop with the user (models.md §3, "Passivity and minimal virtual mass") -------------------

def loop_matrix(
    m: float, J: float, *, h: float = 1e-3, plant: MotorParams | None = None,
    compensator: CompensatorParams | None = None, hand: HandImpedance | None = None,
    r: float = R_WHEEL, b: float = B_HALF, r_h: float = R_HANDRIM, I_w: float = I_WHEEL,
    measurement_delay: int = 0,
) -> FloatArray:
    """One-step map A of the linearised sampled loop, both hands on the rims, at cruise (see the module docstring).

    States, per side L then R: plant (θ − θ_ref, ω, τ, z) with the hand's mass on the wheel, the commands
    waiting in the plant's transport delay (ω_c, τ_ff), the compensator (last ω*, last lead output, ω_cmd,
    τ_ff), then ``measurement_delay`` shift states of the measured moment; last the virtual chair (v, ω) of
    (W1)–(W2) with x_G = 0 (J is then its yaw inertia about O) and no resistance. θ states are left out when
    k_h = 0 (they then feed nothing back).

    Parameters
    ----------
    m, J
        Virtual chair's mass [kg] and yaw inertia [kg.m2].
    h
        Communication step [s].
    plant, compensator, hand
        Parameters of the motor plant, the compensators and the hand (defaults if None).
    r, b, r_h, I_w
        Virtual chair's wheel radius [m], half track [m], handrim radius [m] and wheel spin inertia [kg.m2].
    measurement_delay
        Extra steps [1] between the measured moment and its users (compensator, virtual chair).
    """
    plant, compensator, hand = plant or MotorParams(), compensator or CompensatorParams(), hand or HandImpedance()
    I_h, B, K = hand.m_h * r_h**2, hand.b_h * r_h**2, hand.k_h * r_h**2
    A_c, B_c = loop_matrices(plant, extra_inertia=I_h)
    phi, gam = discretise(A_c, B_c, h)
    inertia = plant.inertia + I_h
    b0, b1, a1 = lead_coefficients(compensator.tau_v, compensator.tau_f, h)
    delayed = bool(plant.delay_cycles)
    m_v, m_w = m + 2.0 * I_w / r**2, J + 2.0 * I_w * b**2 / r**2
    q = 10 + measurement_delay                   # states per side
    n = 2 * q + 2
    iv, iw = 2 * q, 2 * q + 1                     # virtual chair v, ω
    A = np.zeros((n, n))

    def moment_row(side: int) -> FloatArray:
        """Row vector of the measured moment M = M_sd − I_h ω̇ at t_k, M_sd = −B ω − K θ."""
        o = side * q
        row = np.zeros(n)
        row[o + 1], row[o] = -B, -K                              # M_sd
        # ω̇ = (τ + M_sd − b_v ω)/I, with the hand mass in I
        acc = np.zeros(n)
        acc[o + 2], acc[o + 1] = 1.0 / inertia, -plant.b_v / inertia
        acc += row / inertia
        return row - I_h * acc

    for side, sign in ((0, -1.0), (1, 1.0)):
        o = side * q
        ref = np.zeros(n)                                        # ω* = (v ∓ b ω)/r
        ref[iv], ref[iw] = 1.0 / r, sign * b / r
        M_now = moment_row(side)
        unit = np.eye(n)[o:o + q]
        M_used = M_now if measurement_delay == 0 else unit[9 + measurement_delay]
        # plant: continuous states driven by the applied commands and the held hand spring-damper
        applied_w, applied_f = (unit[4], unit[5]) if delayed else (unit[8], unit[9])
        M_sd = np.zeros(n)
        M_sd[o + 1], M_sd[o] = -B, -K
        for i in range(4):
            A[o + i, o:o + 4] += phi[i]
            A[o + i] += gam[i, 0] * applied_w + gam[i, 1] * applied_f + gam[i, 2] * M_sd
        A[o + 4, o + 8] = A[o + 5, o + 9] = 1.0                  # transport delay registers
        # compensator: Tustin lead (direct form I), command, feed-forward (F1) without Coulomb slope (cruise)
        y = b0 * ref + b1 * unit[6] - a1 * unit[7]
        A[o + 6], A[o + 7], A[o + 8] = ref, y, y
        A[o + 9] = (compensator.I_dev / h + compensator.b_v) * y - compensator.I_dev / h * unit[8] \
            - compensator.k_M * M_used
        # measurement delay line (state o+10 holds the newest sample)
        for j in range(measurement_delay):
            A[o + 10 + j] = M_now if j == 0 else unit[9 + j]
        # virtual chair (W1), (W2) with held moments: v⁺ = v + h ΣM/(r m_v), ω⁺ = ω + h b (M_R − M_L)/(r m_w)
        A[iv] += h / (r * m_v) * M_used
        A[iw] += sign * h * b / (r * m_w) * M_used
    A[iv, iv] += 1.0
    A[iw, iw] += 1.0
    if K == 0.0:
        keep = [i for i in range(n) if i % q != 0 or i >= 2 * q]
        A = A[np.ix_(keep, keep)]
    return A


def spectral_radius(m: float, J: float, **loop: Any) -> float:
    """Largest |eigenvalue| [1] of :func:`loop_matrix` (keywords passed on): < 1 is asymptotically stable."""
    return float(np.max(np.abs(np.linalg.eigvals(loop_matrix(m, J, **loop)))))


def stability_map(masses: ArrayLike, yaw_inertias: ArrayLike, **loop: Any) -> FloatArray:
    """Spectral radius [1] of the loop over a grid: rows follow ``masses`` [kg], columns ``yaw_inertias`` [kg.m2].

    Entries < 1 are stable; keywords are passed to :func:`loop_matrix`.
    """
    ms, Js = np.asarray(masses, dtype=np.float64), np.asarray(yaw_inertias, dtype=np.float64)
    return np.array([[spectral_radius(float(m), float(J), **loop) for J in Js] for m in ms])


def _boundary(radius: Callable[[float], float], lo: float, hi: float, rtol: float) -> float:
    """Smallest x in [lo, hi] above which radius(x) < 1 throughout a log grid, refined by bisection."""
    grid = np.geomspace(lo, hi, 41)
    stable = [radius(float(x)) < 1.0 for x in grid]
    if not stable[-1]:
        raise InputError(f"no stable value up to {hi:g}: the loop is unstable over the whole range")
    k = len(grid) - 1
    while k > 0 and stable[k - 1]:
        k -= 1
    if k == 0:
        return float(grid[0])
    a, b = float(grid[k - 1]), float(grid[k])
    while b - a > rtol * b:
        mid = math.sqrt(a * b)
        a, b = (a, mid) if radius(mid) < 1.0 else (mid, b)
    return b


def critical_mass(*, J: float = 100.0, lo: float = 0.1, hi: float = 200.0, rtol: float = 1e-4,
                  **loop: Any) -> float:
    """Virtual mass [kg] below which the loop with the user is unstable (the common mode), at yaw inertia J.

    Returns ``lo`` if the loop is stable down to it. Keywords are passed to :func:`loop_matrix`.

    Examples
    --------
    >>> 1.0 < critical_mass() < 18.0
    True
    """
    return _boundary(lambda m: spectral_radius(m, J, **loop), lo, hi, rtol)


def critical_yaw_inertia(*, m: float = 1000.0, lo: float = 0.01, hi: float = 20.0, rtol: float = 1e-4,
                         **loop: Any) -> float:
    """Virtual yaw inertia [kg.m2] below which the loop is unstable (the differential mode), at mass m."""
    return _boundary(lambda J: spectral_radius(m, J, **loop), lo, hi, rtol)


def simulate_hand_loop(
    m: float, J: float, *, mode: str = "common", omega0: float = 3.0, kick: float = 5.0, duration: float = 4.0,
    h: float = 1e-3, plant: MotorParams | None = None, compensator: CompensatorParams | None = None,
    hand: HandImpedance | None = None, r_h: float = R_HANDRIM,
) -> Result:
    """Time-domain cross-check of :func:`loop_matrix`: the nonlinear models stepped with the hands on the rims.

    The virtual WSC chair (:class:`~wcfmi.models.wheelchair.Wheelchair`, x_G = 0, resistances off so that it
    cruises), the :class:`~wcfmi.models.compensator.Compensator` and the :class:`~wcfmi.models.motor.MotorPlant`
    (the hand's mass rigidly on each wheel) exchange values every h [s] (Jacobi); each hand pulls its wheel
    toward the intended motion θ_ref = ω0 t with B, K, and the pushrim reads M = M_sd − I_h ω̇ from the true
    wheel state. Everything starts in the cruise at ``omega0`` [rad/s]; a moment ``kick`` [N.m] is added for
    20 ms on both wheels (``mode="common"``) or with opposite signs (``"differential"``).

    Returns
    -------
    Result
        ``dw_L``, ``dw_R``: true wheel speeds minus ω0 [rad/s]; ``M_L``, ``M_R``: measured moments [N.m].
    """
    if mode not in ("common", "differential"):
        raise InputError(f"simulate_hand_loop: mode = {mode!r} must be 'common' or 'differential'")
    plant, hand = plant or MotorParams(), hand or HandImpedance()
    I_h, B, K = hand.m_h * r_h**2, hand.b_h * r_h**2, hand.k_h * r_h**2
    chair = Wheelchair(ChairParams(dynamics="WSC", m=m, J_G=J, x_G=0.0, mu_r=0.0, mu_c=0.0, CdA=0.0))
    loaded = plant.replace(I_w=plant.I_w + I_h)
    motor, comp = MotorPlant(loaded), Compensator(compensator)
    r = chair.params.r
    c_state = chair.initial_state(v=r * omega0)
    q_state = comp.steady_state(omega0, omega0)
    m_state = motor.steady_state(omega0, omega0, tau_ff_L=q_state.ff_L, tau_ff_R=q_state.ff_R)
    n = round(duration / h)
    rows: list[Sequence[float]] = []
    sign = 1.0 if mode == "common" else -1.0
    for k in range(n + 1):
        t = k * h
        extra = kick if t < 0.02 else 0.0
        moments = []
        for w, th, tq, e in ((m_state.omega_L, m_state.theta_L, m_state.tau_L, extra),
                             (m_state.omega_R, m_state.theta_R, m_state.tau_R, sign * extra)):
            M_sd = -B * (w - omega0) - K * (th - omega0 * t) + e
            moments.append((M_sd, M_sd - I_h * wheel_acceleration(loaded, w, tq, M_sd)))
        (sd_L, M_L), (sd_R, M_R) = moments
        rows.append((m_state.omega_L - omega0, m_state.omega_R - omega0, M_L, M_R))
        if k == n:
            break
        c_out, q_out = chair.outputs(c_state), comp.outputs(q_state)
        c_state, _ = chair.step(c_state, chair.Inputs(M_L, M_R), h)
        q_state, _ = comp.step(q_state, comp.Inputs(c_out.omega_L, c_out.omega_R, M_L, M_R), h)
        m_state, _ = motor.step(m_state, motor.Inputs(q_out.omega_cmd_L, q_out.omega_cmd_R, q_out.tau_ff_L,
                                                      q_out.tau_ff_R, sd_L, sd_R), h)
    return Result.from_rows(np.arange(n + 1) * h, ["dw_L", "dw_R", "M_L", "M_R"], rows,
                            ["rad/s", "rad/s", "N.m", "N.m"],
                            ["left wheel speed minus cruise", "right wheel speed minus cruise",
                             "left measured hand moment", "right measured hand moment"])
