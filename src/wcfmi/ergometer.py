"""The haptic ergometer's models stepped in-process: the reference every FMU co-simulation is checked against.

The loop (models.md §3): the user's hand moments act on the real wheels (motor plant) and, through
the biofeedback, on the virtual chair; the chair's wheel speeds ω* go through the compensator to the drive
whose wheels the user feels. The caster estimator closes the chair's loop on its casters.

Coupling: the master's (:mod:`wcfmi.master.algorithms`), Gauss-Seidel in the order of :data:`ORDER` (each
component is stepped from t_k to t_k+1 with the outputs at t_k+1 of those before it and at t_k of those after
it), or Jacobi (every input from t_k). Time is ``k h`` from an integer counter. Results are recorded as
``component.variable`` at every t_k. The ergometer's limits (:data:`STABLE_STEP`, :data:`COUPLING_LIMITS`,
:data:`TRACKING_LIMIT`) and the checks a run of its system makes (:func:`coupling_watch`, :func:`step_warnings`)
are here too.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from wcfmi.errors import DefinitionError, InputError
from wcfmi.master.component import ModelComponent
from wcfmi.master.execution import ALGORITHMS, Execution
from wcfmi.master.manipulators import Scenario as MasterScenario
from wcfmi.master.observers import CouplingWatch, Recorder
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

STABLE_STEP = 5e-3
"""Largest step [s] up to which the ergometer with the synthetic user's hand impedance renders within 0.9 % in
both couplings (README, "The step and the coupling"; Jacobi passes 1.0 % at 10 ms)."""

COUPLING_LIMITS = {"user.M_L": 100.0, "user.M_R": 100.0}
"""Hand moments [N.m] no user reaches (the default's start-up pushes reach 45): past them a coupling diverges."""

TRACKING_LIMIT = 0.02
"""Tracking error [1] past which an ergometer run's coupling diverges: twice the worst sound figure measured (1.0 %,
Jacobi at 10 ms), half the least of the explicit hand loop's (4 % at 1.25 ms; README, "The step and the coupling");
judged once the wheel speed's RMS reaches 1 rad/s (a run past its start-up transient)."""

CONNECTIONS: tuple[tuple[str, str, str, str], ...] = tuple(
    (src, f"{so}_{s}", dst, f"{di}_{s}") for s in SIDES for dst, di, src, so in (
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
        ("plant", "I_h", "user", "I_h"), ("plant", "theta_ref", "user", "theta_ref"),
    ))
"""(source, output, destination, input), as everywhere in the master; written above as destination <- source."""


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


def coupling_watch() -> CouplingWatch:
    """The ergometer's coupling checks: the hand moments' limits, the wheels' tracking of the chair (models.md §3).

    A system without those variables is not watched for them (:class:`~wcfmi.master.observers.CouplingWatch`).
    """
    return CouplingWatch(COUPLING_LIMITS, {(f"plant.omega_{s}", f"chair.omega_{s}"): TRACKING_LIMIT for s in SIDES},
                         floor=1.0)


def step_warnings(step: float, parameters: Mapping[str, Mapping[str, object]]) -> list[str]:
    """A warning if ``step`` [s] is past :data:`STABLE_STEP` where a component couples the hand by its impedance.

    ``parameters``: every component's parameter values, by component and variable.
    """
    if step <= STABLE_STEP:
        return []
    coupled = [name for name, values in parameters.items()
               if str(values.get("hand_impedance", "")).lower() in ("true", "1")]
    if not coupled:
        return []
    return [f"step {step * 1e3:g} ms is past the {STABLE_STEP * 1e3:g} ms up to which the hand impedance of "
            f"{', '.join(coupled)} renders within 0.9 % (tracking error 1.0 % in Jacobi at 10 ms); keep the step "
            "at 1 ms (the compensator is tuned for it)"]


Scenario = Callable[[float], Mapping[str, float]]
"""Inputs set from outside at time t [s], by ``component.input`` name (e.g. ``{"user.steer": 0.3}``)."""


DEMO_STOP_TIME = 20.0
"""The demo's length [s] (the DefaultExperiment of ``ssp/``), whose middle third is its turn."""


def demo_turn(stop_time: float = DEMO_STOP_TIME) -> dict[str, float]:
    """The User's own turn over the middle third of ``stop_time`` [s]: its ``turn_*`` parameters.

    The ergometer demo's (``ssp/``'s ``adult_user.ssv``): steer 0.3 from 6.667 to 13.33 s, whatever a run's
    stop time. Equal to the bit to :func:`turning_scenario` on the ``steer`` input.
    """
    return {"turn_steer": 0.3, "turn_start": stop_time / 3, "turn_stop": 2 * stop_time / 3}


def turning_scenario(stop_time: float) -> Scenario:
    """Straight for the first third, a left turn (steer 0.3) in the middle third, straight again."""
    turn = demo_turn(stop_time)

    def scenario(t: float) -> Mapping[str, float]:
        return {"user.steer": turn["turn_steer"] if turn["turn_start"] <= t < turn["turn_stop"] else 0.0}
    return scenario


@dataclass(frozen=True)
class Run:
    """A finished run: the recorded result and the wall-clock time it took [s]."""

    result: Result
    wall_time: float


def run(setup: ErgometerSetup | None = None, *, stop_time: float = 20.0, step: float = 1e-3,
        scenario: Scenario | None = None, algorithm: str = "gauss-seidel") -> Run:
    """Simulate the ergometer for ``stop_time`` [s] at ``step`` [s] and record every output at every step.

    The models stepped in-process (:class:`~wcfmi.master.component.ModelComponent`) by the master's execution in
    :data:`ORDER`, ``scenario`` setting inputs from outside.
    """
    if algorithm not in ALGORITHMS:
        raise InputError(f"algorithm = {algorithm!r}: must be gauss-seidel or jacobi")
    models = (setup or ErgometerSetup()).models()
    components = [ModelComponent(name, models[name]) for name in ORDER]
    inputs = [f"{c.name}.{i}" for c in components for i in c.input_names]
    recorder = Recorder()
    started = time.perf_counter()
    with Execution(components, CONNECTIONS, step=step, algorithm=algorithm, order=ORDER) as execution:
        execution.run(stop_time, observers=[recorder],
                      manipulators=[MasterScenario(scenario, inputs)] if scenario is not None else [])
    return Run(recorder.result(), time.perf_counter() - started)
