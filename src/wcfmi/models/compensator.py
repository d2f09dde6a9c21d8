"""Haptic-interface compensators between the virtual chair and the motor plant (models.md §3, "Compensators").

Per side, from the virtual chair's wheel speed ω* and the measured hand moment M (both held over the step):

1. **Velocity-loop lag compensation**, the lead pre-filter C(s) = (τ_v s + 1)/(τ_f s + 1), τ_f ≪ τ_v
   (models.md §3). At low frequency C(jω) ≈ e^{jω(τ_v − τ_f)}: it advances the command by τ_v − τ_f, which the
   defaults set to the ergometer's delay from ω* to the wheel (:data:`LEAD`). Discretised by Tustin's rule
   s → (2/h)(z − 1)/(z + 1), which keeps that advance exactly (to first order in ω) at any step, keeps the DC gain
   1 and the gain at high frequency τ_v/τ_f, and is stable for any h > 0; a step-invariant (ZOH) version would
   lose (τ_v − τ_f)(1 − (h/τ_f)/(e^{h/τ_f} − 1)) of the advance — 42 % at h = τ_f. Direct form I,
   y = b0 ω* + b1 ω*⁻ − a1 y⁻ (:func:`lead_coefficients`, :func:`lead_step`), whose states (the last input and
   output) do not depend on the step.
2. **Command checks**: |ω_cmd| ≤ ω_max, |ω_cmd − ω_cmd⁻| ≤ α_max h; each clip raises a flag. Non-finite
   inputs are rejected by :meth:`~wcfmi.models.base.Model.step` with an :class:`~wcfmi.errors.InputError`
   naming the input, its value and unit.
3. **Feed-forward of the ergometer's own dynamics** (models.md §3), so that the user feels the virtual chair
   and not the rollers. The plant obeys I ω̇ = τ + M − T_c s(ω) − b_v ω (:mod:`wcfmi.models.motor`, (P1)); to
   move the wheel along ω_cmd the motor must supply

       τ_ff = I (ω_cmd − ω_cmd⁻)/h + T_c s(ω_cmd) + b_v ω_cmd − k_M M                              (F1)

   — the inertia term over the step the command moves in, the friction model at the commanded speed, and the
   hand moment: it acts on the *real* wheel too, so without −M the drive's PI loop would have to reject the
   user's whole push as a disturbance (the thesis' ergometer measures M, so it can be fed forward; k_M = 1).

Outputs are the command and feed-forward computed from the inputs of the last step (one step of delay, the
contract of :mod:`wcfmi.models.base`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from wcfmi.errors import ParameterError
from wcfmi.models.base import Model, Parameters, param, signal
from wcfmi.models.motor import MotorParams, coulomb_friction

_PLANT = MotorParams()

LEAD = 2.5e-3
"""Default command advance τ_v − τ_f [s]: the ergometer's delay from ω* to the wheel at a 1 ms step, 2.5 steps —
this component's output step, the plant's transport delay, and half a step for the hold of ω* — as the sine
sweep without lead measures it (``ergometer_frequency_response`` with τ_v = τ_f: −0.90° at 1 Hz). Scale it
with the step."""


@dataclass(frozen=True)
class CompensatorParams(Parameters):
    """Compensator parameters; the device model defaults to :class:`~wcfmi.models.motor.MotorParams`' defaults."""

    tau_f: float = param(1e-3, "s", "lead pre-filter denominator time constant τ_f (one 1 ms step; a smaller "
                         "one raises the lead's gain τ_v/τ_f at high frequency and with it the smallest stable "
                         "virtual mass, see wcfmi.models.merit)", gt=0.0)
    tau_v: float = param(1e-3 + LEAD, "s", "lead pre-filter numerator time constant τ_v (τ_v = τ_f: no lead)",
                         gt=0.0)
    I_dev: float = param(_PLANT.inertia, "kg.m2", "ergometer inertia at the wheel fed forward (wheel + "
                         "reflected motor and roller)", ge=0.0)
    T_c: float = param(_PLANT.T_c, "N.m", "Coulomb friction of the ergometer at the wheel fed forward", ge=0.0)
    b_v: float = param(_PLANT.b_v, "N.m.s/rad", "viscous friction of the ergometer at the wheel fed forward",
                       ge=0.0)
    omega_eps: float = param(_PLANT.omega_eps, "rad/s", "speed scale of the smooth sign of the friction model",
                             gt=0.0)
    k_M: float = param(1.0, "1", "fraction of the measured hand moment fed forward (0: none)", ge=0.0, le=1.0)
    omega_max: float = param(20.0, "rad/s", "wheel speed command limit (6 m/s at r = 0.30 m, above any "
                             "propulsion speed)", gt=0.0)
    alpha_max: float = param(150.0, "rad/s2", "wheel acceleration command limit (3× what 40 N·m gives the "
                             "lightest stable virtual chair, 18 kg and 1 kg·m², models.md §3)", gt=0.0)

    def check(self) -> None:
        """Cross-field checks: the pre-filter leads (τ_v ≥ τ_f)."""
        if self.tau_v < self.tau_f:
            raise ParameterError(f"CompensatorParams.tau_v = {self.tau_v!r} s: must be >= tau_f = "
                                 f"{self.tau_f!r} s (a lead pre-filter; tau_v = tau_f disables it)")


# --- pure functions (models.md §3, "Compensators") -----------------------------------------------------------

def lead_coefficients(tau_v: float, tau_f: float, h: float) -> tuple[float, float, float]:
    """(b0, b1, a1) of C(z) = (b0 + b1 z⁻¹)/(1 + a1 z⁻¹): Tustin's (τ_v s + 1)/(τ_f s + 1) at step h [s]."""
    k = 2.0 / h
    den = tau_f * k + 1.0
    return (tau_v * k + 1.0) / den, (1.0 - tau_v * k) / den, (1.0 - tau_f * k) / den


def lead_step(u: float, u_prev: float, y_prev: float, b0: float, b1: float, a1: float) -> float:
    """One sample y = b0 u + b1 u⁻ − a1 y⁻ [rad/s] of the lead pre-filter (direct form I)."""
    return b0 * u + b1 * u_prev - a1 * y_prev


def limit_command(y: float, previous: float, omega_max: float, step_max: float) -> tuple[float, float, float]:
    """Clip y [rad/s] to ±ω_max, then to previous ± step_max [rad/s]; return (command, v flag, a flag)."""
    v_flag = 0.0
    if y > omega_max:
        y, v_flag = omega_max, 1.0
    elif y < -omega_max:
        y, v_flag = -omega_max, 1.0
    a_flag = 0.0
    if y > previous + step_max:
        y, a_flag = previous + step_max, 1.0
    elif y < previous - step_max:
        y, a_flag = previous - step_max, 1.0
    return y, v_flag, a_flag


def feedforward_torque(p: CompensatorParams, command: float, previous: float, h: float, M: float) -> float:
    """τ_ff [N.m] of (F1): inertia over the step, friction at the commanded speed, minus k_M times the hand moment."""
    return (p.I_dev * (command - previous) / h + coulomb_friction(command, p.T_c, p.omega_eps)
            + p.b_v * command - p.k_M * M)


# --- the model --------------------------------------------------------------------------------------------------

class CompensatorState(NamedTuple):
    """Lead-filter states (last input ω* and output), the last commands and flags, per side."""

    u_L: float = 0.0
    u_R: float = 0.0
    y_L: float = 0.0
    y_R: float = 0.0
    cmd_L: float = 0.0
    cmd_R: float = 0.0
    ff_L: float = 0.0
    ff_R: float = 0.0
    v_lim_L: float = 0.0
    v_lim_R: float = 0.0
    a_lim_L: float = 0.0
    a_lim_R: float = 0.0


class CompensatorInputs(NamedTuple):
    """The virtual chair's wheel speeds and the measured hand moments."""

    omega_ref_L: float = signal(0.0, "rad/s", "virtual chair's left wheel speed ω*, > 0 rolling forward")
    omega_ref_R: float = signal(0.0, "rad/s", "virtual chair's right wheel speed ω*, > 0 rolling forward")
    M_L: float = signal(0.0, "N.m", "measured hand moment on the left wheel, > 0 pushing forward")
    M_R: float = signal(0.0, "N.m", "measured hand moment on the right wheel, > 0 pushing forward")


class CompensatorOutputs(NamedTuple):
    """Commands for the motor plant (or the real drive) and the limit flags."""

    omega_cmd_L: float = signal(0.0, "rad/s", "left wheel speed command for the drive")
    omega_cmd_R: float = signal(0.0, "rad/s", "right wheel speed command for the drive")
    tau_ff_L: float = signal(0.0, "N.m", "left torque feed-forward, at the wheel axle")
    tau_ff_R: float = signal(0.0, "N.m", "right torque feed-forward, at the wheel axle")
    v_lim_L: float = signal(0.0, "1", "1 if the left command was clipped to the speed limit in the last step")
    v_lim_R: float = signal(0.0, "1", "1 if the right command was clipped to the speed limit in the last step")
    a_lim_L: float = signal(0.0, "1", "1 if the left command was clipped to the acceleration limit in the last step")
    a_lim_R: float = signal(0.0, "1", "1 if the right command was clipped to the acceleration limit in the last step")


_new = tuple.__new__


class Compensator(Model[CompensatorParams, CompensatorState, CompensatorInputs, CompensatorOutputs]):
    """Lead pre-filter, command limits and inertia/friction/hand-moment feed-forward, both sides.

    Examples
    --------
    >>> comp = Compensator()
    >>> state = comp.steady_state(2.0, 2.0)
    >>> state, out = comp.step(state, comp.Inputs(omega_ref_L=2.0, omega_ref_R=2.0), 0.001)
    >>> round(out.omega_cmd_L, 12), round(out.tau_ff_L, 3)
    (2.0, 1.04)
    """

    State = CompensatorState
    Inputs = CompensatorInputs
    Outputs = CompensatorOutputs

    def __init__(self, params: CompensatorParams | None = None) -> None:
        super().__init__(params or CompensatorParams())
        self._last_h = math.nan
        self._lead = (1.0, 0.0, 0.0)

    def steady_state(self, omega_ref_L: float = 0.0, omega_ref_R: float = 0.0, *,
                     M_L: float = 0.0, M_R: float = 0.0) -> CompensatorState:
        """The state after constant ω* [rad/s] and hand moments [N.m] for a long time (no limit active)."""
        p = self.params
        ff_L = feedforward_torque(p, omega_ref_L, omega_ref_L, 1.0, M_L)
        ff_R = feedforward_torque(p, omega_ref_R, omega_ref_R, 1.0, M_R)
        return self.initial_state(u_L=omega_ref_L, u_R=omega_ref_R, y_L=omega_ref_L, y_R=omega_ref_R,
                                  cmd_L=omega_ref_L, cmd_R=omega_ref_R, ff_L=ff_L, ff_R=ff_R)

    def advance(self, state: CompensatorState, inputs: CompensatorInputs, h: float) -> CompensatorState:
        """Lead pre-filter, then speed and acceleration limits, then the feed-forward (F1), per side."""
        p = self.params
        if h != self._last_h:
            self._last_h, self._lead = h, lead_coefficients(p.tau_v, p.tau_f, h)
        b0, b1, a1 = self._lead
        step_max = p.alpha_max * h
        u_L, u_R, M_L, M_R = inputs
        y_L = lead_step(u_L, state.u_L, state.y_L, b0, b1, a1)
        y_R = lead_step(u_R, state.u_R, state.y_R, b0, b1, a1)
        c_L, v_L, a_L = limit_command(y_L, state.cmd_L, p.omega_max, step_max)
        c_R, v_R, a_R = limit_command(y_R, state.cmd_R, p.omega_max, step_max)
        f_L = feedforward_torque(p, c_L, state.cmd_L, h, M_L)
        f_R = feedforward_torque(p, c_R, state.cmd_R, h, M_R)
        return _new(CompensatorState, (u_L, u_R, y_L, y_R, c_L, c_R, f_L, f_R, v_L, v_R, a_L, a_R))

    def outputs(self, state: CompensatorState) -> CompensatorOutputs:
        """The last commands and flags."""
        return _new(CompensatorOutputs, state[4:])
