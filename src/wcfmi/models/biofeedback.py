"""Haptic biofeedback on the push's effectiveness (models.md §4; Blouin et al., RESNA 2014).

Per side, the block reads the instrumented wheel (hand moment Mz, force components, wheel angle and speed,
hand contact) and returns a moment M_BF that is subtracted from the hand moment before it drives the virtual
wheelchair, M_eff = Mz − M_BF: the user feels more rolling resistance while the effectiveness of the push
falls short of a target pattern.

Effectiveness (models.md §4):

- moment effectiveness MEF = (Mz / r_h) / F_tot · 100 %, F_tot = |(Fx, Fy, Fz)| (check K10);
- geometric force effectiveness FEF = F_t / F_tot · 100 %, F_t the component of the force tangent to the
  handrim at the hand. The two differ by the moment the hand itself applies about the axle: for a pure force
  at the rim, Mz = r_h F_t and FEF = MEF.

Geometry of FEF (per wheel, the same for both sides). The force components are those the hand applies to
the pushrim, in a frame that does not turn with the wheel: x forward, y up (both in the wheel's plane),
z along the axle, > 0 outward (away from the chair). The hand's position on the rim is its angle φ_h from
top dead centre, > 0 forward, so the hand sits at r_h (sin φ_h, cos φ_h) from the hub; forward rotation of
the wheel carries it forward, φ_h = φ_on + θ_p, with φ_on its angle at push onset and θ_p the wheel angle
turned since then (the hand grips the rim: no slip). The unit tangent of forward rotation is
e_t = (cos φ_h, −sin φ_h), the outward radial e_r = (sin φ_h, cos φ_h), so

    F_t = Fx cos φ_h − Fy sin φ_h,     F_r = Fx sin φ_h + Fy cos φ_h,

and the moment of a force applied at the rim about the axle (forward > 0) is r_h F_t.

Law (models.md §4), during hand contact only:

    M_BF = ε(θ_p) · max(0, MEF_T(θ_p) − MEF) · s(ω_wheel),     s(ω) = tanh(ω / ω_ε),

with the target pattern MEF_T [%] and the intensity ε [N·m per % of MEF] given as tables of θ_p
(:class:`BiofeedbackTables`). Since ε ≥ 0 and s(ω) has the sign of ω, M_BF ω ≥ 0: the biofeedback only
ever takes energy out of the wheel (it is a resistance, passive), and it vanishes at rest.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import NamedTuple

from wcfmi.errors import ParameterError
from wcfmi.models.base import Model, Parameters, Validated, param, signal
from wcfmi.units import check_unit

# --- effectiveness and rim geometry (models.md §4) ----------------------------------------------------


def total_force(Fx: float, Fy: float, Fz: float) -> float:
    """Magnitude of the hand force F_tot = |(Fx, Fy, Fz)| [N] (models.md §4)."""
    return math.sqrt(Fx * Fx + Fy * Fy + Fz * Fz)


def effective_force(Mz: float, r_h: float) -> float:
    """Force [N] at the handrim that alone would give the moment Mz [N.m]: Mz / r_h (models.md §4, K10)."""
    return Mz / r_h


def _percent(F: float, F_tot: float, F_min: float) -> float:
    return 100.0 * F / F_tot if F_tot > F_min else 0.0


def mef(Mz: float, F_tot: float, r_h: float, F_min: float = 0.0) -> float:
    """Moment effectiveness MEF = (Mz / r_h) / F_tot · 100 [%] (models.md §4, check K10).

    Parameters
    ----------
    Mz
        Hand moment about the wheel axle [N.m], > 0 pushing forward.
    F_tot
        Magnitude of the hand force [N] (:func:`total_force`).
    r_h
        Handrim radius [m].
    F_min
        Total force [N] at or below which the ratio is not defined by the push (no force, or sensor noise):
        the result is then 0, never NaN or a spike.

    Examples
    --------
    >>> round(mef(8.0, 50.0, 0.27), 1)
    59.3
    """
    return _percent(Mz / r_h, F_tot, F_min)


def fef(F_t: float, F_tot: float, F_min: float = 0.0) -> float:
    """Geometric force effectiveness FEF = F_t / F_tot · 100 [%] (models.md §4); 0 when F_tot ≤ F_min [N]."""
    return _percent(F_t, F_tot, F_min)


def tangential_force(Fx: float, Fy: float, phi_h: float) -> float:
    """Component F_t [N] of the in-plane force (Fx, Fy) [N] along the rim's forward tangent at the hand.

    ``phi_h`` [rad] is the hand's angle from top dead centre, > 0 forward (module docstring):
    F_t = Fx cos φ_h − Fy sin φ_h.
    """
    return Fx * math.cos(phi_h) - Fy * math.sin(phi_h)


def biofeedback_moment(MEF: float, MEF_T: float, eps: float, omega: float, omega_eps: float) -> float:
    """M_BF = ε · max(0, MEF_T − MEF) · tanh(ω / ω_ε) [N.m] (models.md §4).

    Parameters
    ----------
    MEF, MEF_T
        Moment effectiveness and its target [%].
    eps
        Intensity ε [N.m/%]: the moment added per % of MEF missing.
    omega
        Wheel speed [rad/s], > 0 rolling forward.
    omega_eps
        Speed scale of the smooth sign [rad/s].
    """
    deficit = MEF_T - MEF
    return eps * deficit * math.tanh(omega / omega_eps) if deficit > 0.0 else 0.0


def interpolate(x: float, xs: tuple[float, ...], ys: tuple[float, ...]) -> float:
    """Piecewise-linear table y(x) through (xs, ys), xs increasing; the end values hold outside."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect_right(xs, x)
    x0, y0 = xs[i - 1], ys[i - 1]
    return y0 + (ys[i] - y0) * (x - x0) / (xs[i] - x0)


# --- parameters ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BiofeedbackParams(Parameters):
    """Scalar parameters of the biofeedback (both sides); the tables are :class:`BiofeedbackTables`."""

    r_h: float = param(0.27, "m", "handrim radius (models.md §0)", gt=0.0)
    phi_on: float = param(-1.0, "rad", "hand angle on the rim at push onset, from top dead centre, "
                          "> 0 forward (FEF geometry)", ge=-math.pi, le=math.pi)
    F_min: float = param(5.0, "N", "total hand force at or below which MEF and FEF read 0 and the "
                         "biofeedback rests (noise, not a push; the usual push-off threshold)", ge=0.0)
    omega_eps: float = param(0.01, "rad/s", "speed scale of the smooth sign tanh(ω/ω_ε) of M_BF "
                             "(3 mm/s at the rim of a 0.30 m wheel, models.md §2)", gt=0.0)


_TABLE_SPEC = (("theta_T", "MEF_T", "%", "target moment effectiveness", 0.0, 100.0),
              ("theta_eps", "eps", "N.m/%", "biofeedback intensity", 0.0, math.inf))
"""(breakpoints, values, unit, meaning, low, high) of each table of :class:`BiofeedbackTables`."""


@dataclass(frozen=True)
class BiofeedbackTables(metaclass=Validated):
    """The two tables of the law (models.md §4), functions of the push angle θ_p [rad], interpolated linearly.

    Each is a tuple of breakpoints (strictly increasing) and a tuple of values of the same length; outside the
    breakpoints the end values hold; one point makes a constant. Validated on construction
    (:class:`~wcfmi.errors.ParameterError`).

    The defaults are placeholders [E] of plausible shape, not the published tables (unknown to us): a target
    that rises from 50 % at onset to 80 % mid-push and falls back, over a push of 1.6 rad (≈ 92°), and a
    constant intensity of 0.1 N·m per % (10 % short of the target: 1 N·m more resistance, ≈ 10 % of a push).
    Each has five nodes, which is what the FMU exposes (:meth:`nodes`, :meth:`from_nodes`).
    """

    theta_T: tuple[float, ...] = (0.0, 0.4, 0.8, 1.2, 1.6)
    MEF_T: tuple[float, ...] = (50.0, 70.0, 80.0, 70.0, 50.0)
    theta_eps: tuple[float, ...] = (0.0, 0.4, 0.8, 1.2, 1.6)
    eps: tuple[float, ...] = (0.1, 0.1, 0.1, 0.1, 0.1)

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, tuple(float(v) for v in getattr(self, f.name)))
        where = type(self).__name__
        for x_name, y_name, unit, what, low, high in _TABLE_SPEC:
            xs, ys = getattr(self, x_name), getattr(self, y_name)
            if not xs or len(xs) != len(ys):
                raise ParameterError(f"{where}.{x_name} = {xs} rad and {y_name} = {ys} {check_unit(unit)}: "
                                     f"need as many values as breakpoints, at least one ({what})")
            for k, x in enumerate(xs):
                if not math.isfinite(x) or (k and not x > xs[k - 1]):
                    after = f" (> {x_name}_{k - 1} = {xs[k - 1]!r} rad)" if k else ""
                    raise ParameterError(f"{where}.{x_name}[{k}] (node {x_name}_{k}) = {x!r} rad: breakpoints "
                                         f"must be finite and strictly increasing{after} ({what})")
            for k, y in enumerate(ys):
                if not low <= y <= high:
                    upper = f" and <= {high:g}" if math.isfinite(high) else ""
                    raise ParameterError(f"{where}.{y_name}[{k}] (node {y_name}_{k}) = {y!r} {unit}: must be "
                                         f">= {low:g}{upper} ({what})")

    def nodes(self) -> tuple[tuple[str, float, str, str, float | None, float | None], ...]:
        """The tables as scalar nodes (name, value, unit, description, min, max): ``theta_T_0``, ``MEF_T_0``, ...

        FMI 2.0 has no arrays: this is how an FMU or an SSP parameter set carries the tables (five nodes
        each with the defaults); :meth:`from_nodes` reads them back.
        """
        found: list[tuple[str, float, str, str, float | None, float | None]] = []
        for x_name, y_name, unit, what, low, high in _TABLE_SPEC:
            xs, ys = getattr(self, x_name), getattr(self, y_name)
            top = high if math.isfinite(high) else None
            for k, x in enumerate(xs):
                found.append((f"{x_name}_{k}", x, "rad", f"{what}: push angle of node {k}, strictly increasing",
                              None, None))
            for k, y in enumerate(ys):
                found.append((f"{y_name}_{k}", y, unit, f"{what} at node {k}", low, top))
        return tuple(found)

    @classmethod
    def from_nodes(cls, values: Mapping[str, float], *, like: BiofeedbackTables | None = None
                   ) -> BiofeedbackTables:
        """Tables of as many nodes as ``like`` (default: the defaults), their values by node name.

        A node missing from ``values`` keeps its value in ``like``; validated as on construction.
        """
        like = like or cls()
        tables = {}
        for f in fields(like):
            tables[f.name] = tuple(float(values.get(f"{f.name}_{k}", v)) for k, v in enumerate(getattr(like, f.name)))
        return cls(**tables)


# --- the model ----------------------------------------------------------------------------------------


class BiofeedbackInputs(NamedTuple):
    """Instrumented-wheel signals of both sides (defaults: no contact, at rest)."""

    Mz_L: float = signal(0.0, "N.m", "hand moment about the wheel axle (instrumented wheel Mz), > 0 pushing forward")
    Mz_R: float = signal(0.0, "N.m", "hand moment about the wheel axle (instrumented wheel Mz), > 0 pushing forward")
    Fx_L: float = signal(0.0, "N", "hand force on the pushrim, forward (wheel plane, frame not turning with the wheel)")
    Fx_R: float = signal(0.0, "N", "hand force on the pushrim, forward (wheel plane, frame not turning with the wheel)")
    Fy_L: float = signal(0.0, "N", "hand force on the pushrim, up (wheel plane, frame not turning with the wheel)")
    Fy_R: float = signal(0.0, "N", "hand force on the pushrim, up (wheel plane, frame not turning with the wheel)")
    Fz_L: float = signal(0.0, "N", "hand force on the pushrim along the axle, > 0 outward")
    Fz_R: float = signal(0.0, "N", "hand force on the pushrim along the axle, > 0 outward")
    theta_L: float = signal(0.0, "rad", "wheel angle, > 0 rolling forward (continuous)")
    theta_R: float = signal(0.0, "rad", "wheel angle, > 0 rolling forward (continuous)")
    omega_L: float = signal(0.0, "rad/s", "wheel angular velocity, > 0 rolling forward")
    omega_R: float = signal(0.0, "rad/s", "wheel angular velocity, > 0 rolling forward")
    contact_L: float = signal(0.0, "1", "hand on the pushrim: 1 (>= 0.5) in contact, 0 not")
    contact_R: float = signal(0.0, "1", "hand on the pushrim: 1 (>= 0.5) in contact, 0 not")


class BiofeedbackOutputs(NamedTuple):
    """Effective moments, biofeedback moments, effectiveness and push angle of both sides."""

    M_eff_L: float = signal(0.0, "N.m", "effective moment Mz − M_BF, for the wheelchair model")
    M_eff_R: float = signal(0.0, "N.m", "effective moment Mz − M_BF, for the wheelchair model")
    M_BF_L: float = signal(0.0, "N.m", "biofeedback moment (a resistance: M_BF ω >= 0), 0 outside contact")
    M_BF_R: float = signal(0.0, "N.m", "biofeedback moment (a resistance: M_BF ω >= 0), 0 outside contact")
    MEF_L: float = signal(0.0, "%", "moment effectiveness (Mz/r_h)/F_tot; 0 when F_tot <= F_min")
    MEF_R: float = signal(0.0, "%", "moment effectiveness (Mz/r_h)/F_tot; 0 when F_tot <= F_min")
    FEF_L: float = signal(0.0, "%",
                          "geometric force effectiveness F_t/F_tot at the hand; 0 outside contact or F_tot <= F_min")
    FEF_R: float = signal(0.0, "%",
                          "geometric force effectiveness F_t/F_tot at the hand; 0 outside contact or F_tot <= F_min")
    theta_p_L: float = signal(0.0, "rad", "push angle: wheel angle turned since push onset; 0 outside contact")
    theta_p_R: float = signal(0.0, "rad", "push angle: wheel angle turned since push onset; 0 outside contact")


class BiofeedbackState(NamedTuple):
    """Contact memory (1 in contact, 0 not), wheel angle at push onset, the outputs of the last inputs."""

    on_L: float = 0.0
    on_R: float = 0.0
    theta_on_L: float = 0.0
    theta_on_R: float = 0.0
    M_eff_L: float = 0.0
    M_eff_R: float = 0.0
    M_BF_L: float = 0.0
    M_BF_R: float = 0.0
    MEF_L: float = 0.0
    MEF_R: float = 0.0
    FEF_L: float = 0.0
    FEF_R: float = 0.0
    theta_p_L: float = 0.0
    theta_p_R: float = 0.0



class Biofeedback(Model[BiofeedbackParams, BiofeedbackState, BiofeedbackInputs, BiofeedbackOutputs]):
    """Per-side haptic biofeedback (models.md §4): M_eff = Mz − M_BF.

    A direct-feedthrough block: the outputs after a step are those of the inputs held over it (the state keeps
    them, with the contact memory and the wheel angle at push onset). A push starts when ``contact`` rises to
    0.5 or more; θ_p is the wheel angle turned since. The law acts only in contact and with F_tot > F_min.

    Parameters
    ----------
    params
        Scalar parameters (defaults: :class:`BiofeedbackParams`).
    tables
        Target MEF_T(θ_p) [%] and intensity ε(θ_p) [N.m/%] (defaults: :class:`BiofeedbackTables`), the
        same for both sides.

    Examples
    --------
    >>> bf = Biofeedback()
    >>> u = BiofeedbackInputs(Mz_L=8.0, Fx_L=30.0, Fy_L=-40.0, omega_L=3.0, contact_L=1.0)
    >>> state, y = bf.step(bf.initial_state(), u, 0.001)
    >>> round(y.MEF_L, 1), round(y.M_BF_L, 2)
    (59.3, 0.0)
    """

    State = BiofeedbackState
    Inputs = BiofeedbackInputs
    Outputs = BiofeedbackOutputs

    def __init__(self, params: BiofeedbackParams | None = None, *, tables: BiofeedbackTables | None = None
                 ) -> None:
        super().__init__(params or BiofeedbackParams())
        self.tables = tables or BiofeedbackTables()

    def _side(self, on: float, theta_on: float, Mz: float, Fx: float, Fy: float, Fz: float, theta: float,
             omega: float, contact: float) -> tuple[float, float, float, float, float, float, float]:
        """One side: (on, θ_on, M_eff, M_BF, MEF, FEF, θ_p) from the contact memory and the inputs."""
        p, tab = self.params, self.tables
        F_tot = total_force(Fx, Fy, Fz)
        MEF = mef(Mz, F_tot, p.r_h, p.F_min)
        if contact < 0.5:
            return 0.0, theta_on, Mz, 0.0, MEF, 0.0, 0.0
        if on < 0.5:
            theta_on = theta
        theta_p = theta - theta_on
        FEF = fef(tangential_force(Fx, Fy, p.phi_on + theta_p), F_tot, p.F_min)
        M_BF = (biofeedback_moment(MEF, interpolate(theta_p, tab.theta_T, tab.MEF_T),
                                   interpolate(theta_p, tab.theta_eps, tab.eps), omega, p.omega_eps)
                if F_tot > p.F_min else 0.0)
        return 1.0, theta_on, Mz - M_BF, M_BF, MEF, FEF, theta_p

    def advance(self, state: BiofeedbackState, inputs: BiofeedbackInputs, h: float) -> BiofeedbackState:
        """Evaluate both sides on the held inputs (the block has no dynamics: ``h`` does not enter)."""
        mz_l, mz_r, fx_l, fx_r, fy_l, fy_r, fz_l, fz_r, theta_l, theta_r, omega_l, omega_r, c_l, c_r = inputs
        on_l, th_l, me_l, bf_l, mef_l, fef_l, tp_l = self._side(
            state.on_L, state.theta_on_L, mz_l, fx_l, fy_l, fz_l, theta_l, omega_l, c_l)
        on_r, th_r, me_r, bf_r, mef_r, fef_r, tp_r = self._side(
            state.on_R, state.theta_on_R, mz_r, fx_r, fy_r, fz_r, theta_r, omega_r, c_r)
        return BiofeedbackState(on_l, on_r, th_l, th_r, me_l, me_r, bf_l, bf_r, mef_l, mef_r, fef_l, fef_r,
                                tp_l, tp_r)

    def initial_state_for(self, inputs: BiofeedbackInputs) -> BiofeedbackState:
        """Return the state at rest holding the outputs of the first inputs (a push may be under way)."""
        return self.advance(self.initial_state(), inputs, 0.0)

    def outputs(self, state: BiofeedbackState) -> BiofeedbackOutputs:
        """Return the outputs kept in the state."""
        return BiofeedbackOutputs._make(state[4:])
