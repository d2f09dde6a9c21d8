"""The ergometer's rendered feel as a function of its parameters: one run of a sensitivity sweep.

:func:`rendered_feel` co-simulates the ergometer (:func:`wcfmi.ergometer.run`, the models wired in Python,
Gauss-Seidel at 1 ms, the turning scenario) with some parameters changed, and returns

- ``tracking_error``: RMS(ω_wheel − ω*)/RMS(ω*) [1] over both wheels (models.md §3,
  :func:`~wcfmi.models.merit.tracking_error`): how closely the rollers render the virtual chair;
- ``stability_margin`` [1]: the factor by which the virtual chair's inertias could shrink before the loop with
  the user goes unstable, min(m/m_c, J_O/J_c), the critical mass and yaw inertia of the linearised sampled
  loop (:func:`~wcfmi.models.merit.critical_mass`, :func:`~wcfmi.models.merit.critical_yaw_inertia`, the
  minimal virtual mass of models.md §3) computed with the run's own chair geometry, hand (at the user's
  handrim radius), compensator and plant; J_O = J_G + m x_G² (the loop is linearised at x_G = 0 about O).

Parameters are named ``component.field``: ``chair.m``, ``hand.m_h``, ``compensator.tau_v``, ``plant.K_p``,
``user.cadence``, ...; ``stop_time`` [s] sets the run's length (default 2 s).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

import numpy as np

from wcfmi import ergometer
from wcfmi.errors import InputError
from wcfmi.models import merit
from wcfmi.models.compensator import CompensatorParams
from wcfmi.models.hand import HandImpedance
from wcfmi.models.motor import MotorParams

COMPONENTS = ("chair", "hand", "compensator", "plant", "user", "biofeedback")
"""The :class:`~wcfmi.ergometer.ErgometerSetup` fields a parameter name may start with."""

CHAIR_PARAMETERS = ("m", "J_G", "x_G", "I_w", "r", "r_h", "b", "x_s", "y_s", "d", "r_c", "mu_r", "mu_c", "CdA",
                    "rho")
"""The virtual chair's physical parameters with a nonzero default, whose ±10 % a sensitivity sweep tries.

Left out: zero defaults (``slope``, ``c_s``: no relative change), the initial state, the smooth sign's and
sub-step's numerical settings, and g.
"""


def setup(params: Mapping[str, Any]) -> ergometer.ErgometerSetup:
    """The default :class:`~wcfmi.ergometer.ErgometerSetup` with the ``component.field`` values of ``params``.

    Keys without a dot (``stop_time``, ``seed``) are left to the caller.
    """
    base = ergometer.ErgometerSetup()
    changes: dict[str, dict[str, Any]] = {}
    for key, value in params.items():
        component, dot, name = key.partition(".")
        if not dot:
            continue
        if component not in COMPONENTS:
            raise InputError(f"parameter {key!r}: unknown component {component!r}; expected one of "
                             f"{', '.join(COMPONENTS)}")
        changes.setdefault(component, {})[name] = value
    replaced: dict[str, Any] = {}
    for component, fields in changes.items():
        current = getattr(base, component)
        known = {f.name for f in dataclasses.fields(current)}
        unknown = sorted(set(fields) - known)
        if unknown:
            raise InputError(f"parameter {component}.{unknown[0]}: {type(current).__name__} has no such field")
        replaced[component] = current.replace(**fields)
    return dataclasses.replace(base, **replaced)


@functools.lru_cache(maxsize=256)
def critical_inertias(h: float, plant: MotorParams, compensator: CompensatorParams, hand: HandImpedance | None,
                      r: float, b: float, r_h: float, I_w: float) -> tuple[float, float]:
    """(m_c [kg], J_c [kg.m2]) of the loop (:mod:`wcfmi.models.merit`), cached: most runs of a sweep share them.

    No hand impedance (``hand`` None: a user who is a pure moment source) couples nothing back: a zero impedance.
    """
    no_hand = HandImpedance(m_h=0.0, b_h=0.0, k_h=0.0)
    loop: dict[str, Any] = {"h": h, "plant": plant, "compensator": compensator, "hand": hand or no_hand,
                            "r": r, "b": b, "r_h": r_h, "I_w": I_w}
    return merit.critical_mass(rtol=1e-6, **loop), merit.critical_yaw_inertia(rtol=1e-6, **loop)


def stability_margin(chosen: ergometer.ErgometerSetup, *, h: float = 1e-3) -> float:
    """min(m/m_c, J_O/J_c) [1] of the setup's loop with the user (see the module docstring)."""
    chair = chosen.chair
    # the hand holds the real rim, the user's (the virtual chair's r_h enters nothing on the ergometer)
    m_c, J_c = critical_inertias(h, chosen.plant, chosen.compensator, chosen.hand, chair.r, chair.b,
                                 chosen.user.r_h, chair.I_w)
    return min(chair.m / m_c, (chair.J_G + chair.m * chair.x_G**2) / J_c)


def rendered_feel(params: Mapping[str, Any]) -> dict[str, float]:
    """Tracking error and stability margin of the ergometer with ``params`` (see the module docstring)."""
    chosen = setup(params)
    stop_time = float(params.get("stop_time", 2.0))
    run = ergometer.run(chosen, stop_time=stop_time, scenario=ergometer.turning_scenario(stop_time))
    res = run.result
    wheel = np.concatenate([res["plant.omega_L"], res["plant.omega_R"]])
    ref = np.concatenate([res["chair.omega_L"], res["chair.omega_R"]])
    return {"tracking_error": merit.tracking_error(wheel, ref), "stability_margin": stability_margin(chosen)}
