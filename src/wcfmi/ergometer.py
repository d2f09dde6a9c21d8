"""The haptic ergometer wired together directly in Python: the reference every co-simulation is checked against.

The loop (models.md §3): the user's hand moments act on the real wheels (motor plant) and, through
the biofeedback, on the virtual chair; the chair's wheel speeds ω* go through the compensator to the drive
whose wheels the user feels. The caster estimator closes the chair's loop on its casters.

Coupling: Gauss-Seidel in the order of :data:`ORDER` (each component is stepped from t_k to t_k+1 with the
outputs at t_k+1 of those before it and at t_k of those after it), or Jacobi (every input from t_k). Time is
``k h`` from an integer counter. Results are recorded as ``component.variable`` at every t_k.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from itertools import chain
from typing import Any, Protocol

import numpy as np

from wcfmi.errors import DefinitionError, InputError
from wcfmi.models.base import Signal
from wcfmi.models.biofeedback import Biofeedback, BiofeedbackParams
from wcfmi.models.caster import CasterEstimator, CasterParams
from wcfmi.models.compensator import Compensator, CompensatorParams
from wcfmi.models.hand import HandImpedance
from wcfmi.models.motor import MotorParams, MotorPlant
from wcfmi.models.propulsion.synthetic import SyntheticUser, SyntheticUserParams
from wcfmi.models.wheelchair import ChairParams, Wheelchair
from wcfmi.results import Result

ORDER = ("user", "biofeedback", "chair", "caster", "compensator", "plant")
"""Components in dependency order (Gauss-Seidel); plant → user and caster → chair are the loops' delays."""

SIDES = ("L", "R")

# Connections: (destination component, input) <- (source component, output), with the side as a suffix.
CONNECTIONS: tuple[tuple[str, str, str, str], ...] = tuple(
    (dst, f"{di}_{s}", src, f"{so}_{s}") for s in SIDES for dst, di, src, so in (
        ("user", "theta", "plant", "theta"), ("user", "omega", "plant", "omega"),
        ("biofeedback", "Mz", "user", "M"), ("biofeedback", "Fx", "user", "Fx"),
        ("biofeedback", "Fy", "user", "Fy"), ("biofeedback", "Fz", "user", "Fz"),
        ("biofeedback", "contact", "user", "contact"), ("biofeedback", "theta", "plant", "theta"),
        ("biofeedback", "omega", "plant", "omega"),
        ("chair", "M", "biofeedback", "M_eff"), ("chair", "phi", "caster", "phi"),
        ("caster", "omega", "chair", "omega"),
        ("compensator", "omega_ref", "chair", "omega"), ("compensator", "M", "user", "M"),
        ("plant", "omega_cmd", "compensator", "omega_cmd"), ("plant", "tau_ff", "compensator", "tau_ff"),
        ("plant", "M", "user", "M_free"), ("plant", "K_h", "user", "K_h"), ("plant", "B_h", "user", "B_h"),
        ("plant", "I_h", "user", "I_h"),
    ))


class Stepper(Protocol):
    """What :func:`run` steps: a model of :mod:`wcfmi.models`, or an adapter with its step (the CAN drive)."""

    @property
    def Inputs(self) -> type[Any]:
        """The NamedTuple class of the inputs (its defaults are the unconnected inputs' values)."""

    @property
    def Outputs(self) -> type[Any]:
        """The NamedTuple class of the outputs."""

    @property
    def OUTPUTS(self) -> tuple[Signal, ...]:
        """The outputs' signal table (names and units)."""

    def initial_state(self) -> Any:
        """The state at the start."""

    def outputs(self, state: Any) -> Any:
        """The outputs of ``state`` (a tuple in the order of ``OUTPUTS``)."""

    def step(self, state: Any, inputs: tuple[float, ...], h: float, t: float) -> tuple[Any, Any]:
        """Advance from ``t`` [s] by ``h`` [s] with ``inputs`` held: the new state and its outputs."""


@dataclass(frozen=True)
class ErgometerSetup:
    """Parameters of every component (defaults: models.md §0 chair and user, AKD-class plant)."""

    user: SyntheticUserParams = field(default_factory=lambda: SyntheticUserParams(M_peak_L=15.0, M_peak_R=15.0))
    hand: HandImpedance | None = field(default_factory=HandImpedance)
    biofeedback: BiofeedbackParams = field(default_factory=BiofeedbackParams)
    chair: ChairParams = field(default_factory=ChairParams)
    compensator: CompensatorParams = field(default_factory=CompensatorParams)
    plant: MotorParams = field(default_factory=MotorParams)

    def models(self) -> dict[str, Stepper]:
        """One model per component, in :data:`ORDER`."""
        return {
            "user": SyntheticUser(self.user, hand=self.hand),
            "biofeedback": Biofeedback(self.biofeedback),
            "chair": Wheelchair(self.chair),
            "caster": CasterEstimator(CasterParams.matching(self.chair)),
            "compensator": Compensator(self.compensator),
            "plant": MotorPlant(self.plant),
        }


@dataclass(frozen=True)
class DriveErgometerSetup(ErgometerSetup):
    """:class:`~wcfmi.ergometer.ErgometerSetup` with the started ``drive`` in the ``plant``'s place."""

    drive: Any = None

    def models(self) -> dict[str, Stepper]:
        """The same components, the plant being :class:`~wcfmi.drive.plant.DrivePlant` of :attr:`drive`."""
        from wcfmi.drive.client import DriveClient  # python-can only for a run on the drive
        from wcfmi.drive.plant import DrivePlant

        if not isinstance(self.drive, DriveClient):
            raise DefinitionError(f"DriveErgometerSetup.drive = {self.drive!r}: must be a started DriveClient")
        models = super().models()
        models["plant"] = DrivePlant(self.drive)
        return models


Scenario = Callable[[float], Mapping[str, float]]
"""Inputs set from outside at time t [s], by ``component.input`` name (e.g. ``{"user.steer": 0.3}``)."""


def turning_scenario(stop_time: float) -> Scenario:
    """Straight for the first third, a left turn (steer 0.3) in the middle third, straight again."""
    def scenario(t: float) -> Mapping[str, float]:
        return {"user.steer": 0.3 if stop_time / 3 <= t < 2 * stop_time / 3 else 0.0}
    return scenario


@dataclass(frozen=True)
class Run:
    """A finished run: the recorded result and the wall-clock time it took [s]."""

    result: Result
    wall_time: float


def run(setup: ErgometerSetup | None = None, *, stop_time: float = 20.0, step: float = 1e-3,
        scenario: Scenario | None = None, algorithm: str = "gauss-seidel") -> Run:
    """Simulate the ergometer for ``stop_time`` [s] at ``step`` [s] and record every output at every step."""
    if algorithm not in ("gauss-seidel", "jacobi"):
        raise InputError(f"algorithm = {algorithm!r}: must be gauss-seidel or jacobi")
    models = (setup or ErgometerSetup()).models()
    scenario = scenario or (lambda t: {})
    states = {name: m.initial_state() for name, m in models.items()}
    outputs = {name: m.outputs(states[name]) for name, m in models.items()}
    # Per component: its default inputs and (input index, source, output index) for each connection.
    plans = {name: (list(m.Inputs()), [(m.Inputs._fields.index(inp), src, models[src].Outputs._fields.index(out))
                                       for dst, inp, src, out in CONNECTIONS if dst == name])
             for name, m in models.items()}
    names = [f"{c}.{s.name}" for c in ORDER for s in models[c].OUTPUTS]
    units = [s.unit for c in ORDER for s in models[c].OUTPUTS]
    n = round(stop_time / step)
    rows = np.empty((n + 1, len(names)))
    started = time.perf_counter()
    for k in range(n + 1):
        rows[k] = list(chain.from_iterable(outputs[c] for c in ORDER))
        if k == n:
            break
        overrides = scenario(k * step)
        seen = outputs if algorithm == "gauss-seidel" else dict(outputs)
        for name in ORDER:
            model = models[name]
            defaults, plan = plans[name]
            values = defaults.copy()
            for i, src, j in plan:
                values[i] = seen[src][j]
            for key, value in overrides.items():
                comp, _, inp = key.partition(".")
                if comp == name:
                    values[model.Inputs._fields.index(inp)] = value
            states[name], outputs[name] = model.step(states[name], tuple(values), step, k * step)
    wall = time.perf_counter() - started
    return Run(Result.from_rows(np.arange(n + 1) * step, names, rows, units), wall)
