"""Model Exchange FMUs as components: the master integrates each one between its communication points.

A :class:`ModelExchangeComponent` has the inputs and outputs of :class:`~wcfmi.master.component.FmuComponent`
(the same arrays, types and life cycle), so the algorithms and the execution do not see which kind of FMU they
step. Inside :meth:`~ModelExchangeComponent.do_step` the inputs are held over ``[t, t + h)`` and a solver
integrates the FMU's continuous states, as ``fmpy.simulate_fmu`` does for a whole run (fmpy's ``simulateME`` is
the model of the loop, :func:`integrate`):

- a *time event* (``nextEventTime``) ends an integration at that time;
- a *state event*: an event indicator changed sign (CVode finds the root, RK4 too (:class:`FixedStep`); Euler
  sees the crossing at the end of its step, as fmpy's Euler does);
- a *step event*: ``fmi2CompletedIntegratorStep`` asks for one, after each call of the solver;
- each event is the event iteration (``fmi2NewDiscreteStates`` until no new discrete states are needed), then
  the solver restarts from the new states; ``terminateSimulation`` ends the run (:class:`~wcfmi.errors.Terminated`).

Continuous Real inputs are set in continuous-time mode; an input of another type or variability that changed
at a communication point is set in event mode (an input event). A change of any input restarts CVode there
(the right-hand side jumped).

Solvers (:class:`Integration`, per component): ``cvode`` (SUNDIALS' BDF as fmpy ships it, integrating up to
each communication point and not past it), ``euler`` (explicit, fmpy's ``Euler``: same arithmetic, so the same
results to the bit) and ``rk4`` (classic Runge-Kutta), the fixed-step ones in steps of at most ``max_step``
(default: one step per communication step). ``wcfmi run --solver comp=cvode --rtol comp=1e-8 --max-step comp=1e-3``
or the system annotation ``wcfmi:Integration`` set them (docs/guide.md, "Model Exchange FMUs").

The FMI calls go through one small layer: :class:`_Fmi2Calls` (fmpy's ``FMU2Model``) and :class:`_Fmi3Calls`
(``FMU3Model``: FMI 3.0 Model Exchange). FMI 3.0 variables of every type, arrays flattened (``y[1,2]``) and
Binaries as their hex text, go through :mod:`wcfmi.master.fmi3`'s :class:`~wcfmi.master.fmi3.Access`, as in
co-simulation; Clocks are refused in one line.
"""

from __future__ import annotations

import ctypes
import logging
import math
import shutil
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import MasterError, StepError, Terminated
from wcfmi.master import fmi3 as _fmi3
from wcfmi.master.component import (
    LOG_LEVELS,
    STATUS_NAMES,
    Described,
    Value,
    as_float,
    extract_fmu,
    input_starts,
    nonfinite,
)
from wcfmi.results import STRINGS
from wcfmi.ssp import System
from wcfmi.ssp.vendor import SOLVERS, integration_of

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_CV_ROOT_RETURN = 2  # CVode's flag for a root found (CV_TSTOP_RETURN, 1, is the stop time reached)


@dataclass(frozen=True)
class Integration:
    """How one Model Exchange component is integrated: the solver, its relative tolerance, its largest step.

    ``relative_tolerance`` is CVode's (absolute: it times each state's nominal value, as fmpy sets it);
    ``max_step`` [s] bounds CVode's steps and sets the fixed-step methods' (``None``: CVode unbounded, a fixed
    step one step per communication step).
    """

    solver: str = "cvode"
    relative_tolerance: float = 1e-5
    max_step: float | None = None

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise MasterError(f"solver {self.solver!r}: one of {', '.join(SOLVERS)}")
        if not (math.isfinite(self.relative_tolerance) and self.relative_tolerance > 0):
            raise MasterError(f"relative tolerance {self.relative_tolerance!r}: a positive number")
        if self.max_step is not None and not (math.isfinite(self.max_step) and self.max_step > 0):
            raise MasterError(f"max step {self.max_step!r} s: a positive number of seconds")


def isclose(a: float, b: float) -> bool:
    """Whether two times are the same for the event logic (``math.isclose`` as fmpy's ``simulateME`` uses it)."""
    return math.isclose(a, b)


class _Solver(Protocol):
    """Integrates the FMU's states from ``t`` to ``t_next`` (or to the first root of an event indicator)."""

    def step(self, t: float, t_next: float) -> tuple[bool, float]:
        """(a state event was found, the time reached)."""

    def reset(self, t: float) -> None:
        """Restart at ``t`` from the FMU's states (after an event or a change of the inputs)."""


class _Fmi2Calls:
    """The FMI 2.0 Model Exchange calls of :class:`ModelExchangeComponent`, through fmpy's ``FMU2Model``."""

    version = "2.0"
    update = "fmi2NewDiscreteStates"
    """The calls that may ask to terminate (their ``terminateSimulation``), as the messages name them."""
    completed = "fmi2CompletedIntegratorStep"

    _DERIVATIVES = "getDerivatives"

    def __init__(self, fmu: Any) -> None:
        self.fmu = fmu
        self.get_x, self.set_x = fmu.getContinuousStates, fmu.setContinuousStates
        self.get_dx, self.get_z = getattr(fmu, self._DERIVATIVES), fmu.getEventIndicators
        self.get_nominals, self.set_time = fmu.getNominalsOfContinuousStates, fmu.setTime

    def enter_initialization(self, start_time: float) -> None:
        """Set up the experiment at ``start_time`` and enter initialization mode."""
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()

    def update_discrete_states(self) -> tuple[bool, bool, float | None]:
        """One event iteration: (new discrete states needed, terminate simulation, next event time or None)."""
        needed, terminate, _, _, defined, next_time = self.fmu.newDiscreteStates()
        return bool(needed), bool(terminate), float(next_time) if defined else None

    def save(self) -> bytes:
        """The FMU state, serialized (``fmi2GetFMUstate``, ``fmi2SerializeFMUstate``)."""
        state = self.fmu.getFMUstate()
        try:
            return bytes(self.fmu.serializeFMUstate(state))
        finally:
            self.fmu.freeFMUstate(state)

    def restore(self, state: bytes) -> None:
        """Back to a state of :meth:`save` (``fmi2DeSerializeFMUstate``, ``fmi2SetFMUstate``)."""
        fmu_state = self.fmu.deSerializeFMUstate(state)
        try:
            self.fmu.setFMUstate(fmu_state)
        finally:
            self.fmu.freeFMUstate(fmu_state)

    def part(self, owner: str, items: list[Any], positions: list[int]) -> _Part:
        """Get and set the variables ``items[i]`` for ``i`` in ``positions`` (of the master's vector of ``items``)."""
        return _Fmi2Part(self, items, positions)

    def set_parameter(self, owner: str, variable: Any, value: Value) -> None:
        """Set one variable before initialization."""
        self.set_values(variable.type, [variable.valueReference], [as_float(value, variable.type)])

    def set_values(self, kind: str, vr: list[int], values: list[float]) -> None:
        """Set variables of one FMI type from the master's floats."""
        if kind == "Real":
            self.fmu.setReal(vr, values)
        elif kind in ("Integer", "Enumeration"):
            self.fmu.setInteger(vr, [int(v) for v in values])
        elif kind == "Boolean":
            self.fmu.setBoolean(vr, [v != 0 for v in values])
        else:
            self.fmu.setString(vr, [STRINGS.text(v) for v in values])

    def get_values(self, kind: str, vr: list[int]) -> list[float]:
        """Variables of one FMI type as the master's floats."""
        if kind == "Real":
            return [float(v) for v in self.fmu.getReal(vr)]
        if kind in ("Integer", "Enumeration"):
            return [float(v) for v in self.fmu.getInteger(vr)]
        if kind == "Boolean":
            return [1.0 if v else 0.0 for v in self.fmu.getBoolean(vr)]
        return [STRINGS.code((v or b"").decode("utf-8", "replace")) for v in self.fmu.getString(vr)]


class _Fmi3Calls(_Fmi2Calls):
    """The FMI 3.0 Model Exchange calls, through fmpy's ``FMU3Model``.

    The variables through :class:`wcfmi.master.fmi3.Access` (every FMI 3.0 type, arrays flattened, as in
    co-simulation).
    """

    version = "3.0"
    update = "fmi3UpdateDiscreteStates"
    completed = "fmi3CompletedIntegratorStep"

    _DERIVATIVES = "getContinuousStateDerivatives"

    def enter_initialization(self, start_time: float) -> None:
        """Enter initialization mode at ``start_time``."""
        self.fmu.enterInitializationMode(startTime=start_time)

    def update_discrete_states(self) -> tuple[bool, bool, float | None]:
        """One event iteration: (discrete states need an update, terminate simulation, next event time or None)."""
        needed, terminate, _, _, defined, next_time = self.fmu.updateDiscreteStates()
        return bool(needed), bool(terminate), float(next_time) if defined else None

    def save(self) -> bytes:
        """The FMU state, serialized (:func:`wcfmi.master.fmi3.save_fmu_state`)."""
        return _fmi3.save_fmu_state(self.fmu)

    def restore(self, state: bytes) -> None:
        """Back to a state of :meth:`save`."""
        _fmi3.restore_fmu_state(self.fmu, state)

    def part(self, owner: str, items: list[Any], positions: list[int]) -> _Part:
        """As :meth:`_Fmi2Calls.part`, ``items`` the flattened scalars (:func:`wcfmi.master.fmi3.scalars`)."""
        return _Fmi3Part(owner, self.fmu, items, positions)

    def set_parameter(self, owner: str, variable: Any, value: Value) -> None:
        """Set one variable (every value of an array) before initialization."""
        _fmi3.set_variable(owner, self.fmu, variable, value)


class _Part(Protocol):
    """Some of a component's inputs or outputs: set from, and read into, the master's vector of them."""

    positions: NDArray[np.intp]

    def set(self, values: NDArray[np.float64], time: float) -> None:
        """Send ``values[positions]``."""

    def get(self, into: NDArray[np.float64]) -> None:
        """Read into ``into[positions]``."""


class _Fmi2Part:
    """FMI 2.0 variables, one fmpy call per type."""

    def __init__(self, calls: _Fmi2Calls, variables: list[Any], positions: list[int]) -> None:
        self.calls, self.groups = calls, _groups(variables, positions)
        self.positions = np.array(positions, dtype=np.intp)

    def set(self, values: NDArray[np.float64], time: float) -> None:
        """Send ``values[positions]``."""
        for group in self.groups:
            self.calls.set_values(group.kind, group.vr, values[group.positions].tolist())

    def get(self, into: NDArray[np.float64]) -> None:
        """Read into ``into[positions]``."""
        for group in self.groups:
            into[group.positions] = self.calls.get_values(group.kind, group.vr)


class _Fmi3Part:
    """FMI 3.0 scalars through an :class:`~wcfmi.master.fmi3.Access` of theirs."""

    def __init__(self, owner: str, fmu: Any, found: list[_fmi3.Scalar], positions: list[int]) -> None:
        self.positions = np.array(positions, dtype=np.intp)
        self.access = _fmi3.Access(owner, [found[i] for i in positions]).bind(fmu)
        self.buffer = np.zeros(len(positions))

    def set(self, values: NDArray[np.float64], time: float) -> None:
        """Send ``values[positions]``."""
        self.access.set(values[self.positions], time)

    def get(self, into: NDArray[np.float64]) -> None:
        """Read into ``into[positions]``."""
        self.access.get(self.buffer)
        into[self.positions] = self.buffer


class _Held:
    """The inputs as fmpy's CVode solver asks for them (``input.apply(t)``): held over the step, nothing to do."""

    def apply(self, time: float, continuous: bool = True, discrete: bool = True, after_event: bool = False) -> None:
        """The inputs were set at the communication point."""


def _crossing(before: NDArray[np.float64], after: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which event indicators changed sign (fmpy's ForwardEuler test: from < 0 to >= 0 or from > 0 to <= 0)."""
    return ((before < 0) & (after >= 0)) | ((before > 0) & (after <= 0))


def _crossed(before: NDArray[np.float64], after: NDArray[np.float64]) -> bool:
    """Whether an event indicator changed sign (:func:`_crossing`)."""
    return bool(np.any(_crossing(before, after)))


def illinois_fraction(lo: float, hi: float, z_lo: NDArray[np.float64], z_hi: NDArray[np.float64]) -> float:
    """The next guess of the earliest crossing in ``(lo, hi)``: regula falsi on each crossing indicator, the first.

    Each indicator ``j`` that changes sign from ``z_lo[j]`` to ``z_hi[j]`` is taken as linear between the ends
    (``lo + (hi - lo) z_lo / (z_lo - z_hi)``); the earliest of these guesses, as CVode's root finding takes it.
    """
    crossing = _crossing(z_lo, z_hi)
    a, b = z_lo[crossing], z_hi[crossing]
    return lo + (hi - lo) * float(np.min(a / (a - b)))


_ROOT_ITERATIONS = 200
"""More than the root finding needs to locate a crossing to the rounding of the time: Illinois converges
superlinearly, and a bisection at least every third guess (54 halve a step's fraction to 1e-16) bounds it."""


class FixedStep:
    """Explicit Euler or classic RK4 in equal steps of at most ``max_step`` over each call's interval.

    Euler makes fmpy's ``ForwardEuler`` arithmetic (``x += dt * dx``), so a run with one step per communication
    step equals ``fmpy.simulate_fmu(solver='Euler')`` to the bit; a state event is a sign change of an indicator
    from the start of the call to its end, placed at the end (as fmpy does). RK4 locates a state event inside its
    step: when an indicator changes sign over a step, the crossing is found on the step's fraction by the
    Illinois method (:func:`illinois_fraction`), each guess a new RK4 step from the continuous states saved at the
    step's start, to the rounding of the time (CVode's root tolerance, 100 ulp of ``|t| + |h|``); the step ends
    just past the crossing (the indicator's new sign), where the event is, and the caller's next call finishes it.
    An indicator exactly zero where RK4 starts (a ball just bounced off the floor) takes the sign it has a few ulp
    of time later, as CVode does at a restart: a flight shorter than a step is still seen landing.
    """

    def __init__(self, calls: Any, nx: int, nz: int, method: str, max_step: float | None, t: float) -> None:
        self.calls, self.method, self.max_step = calls, method, max_step
        self.x, self.dx, self.z = np.zeros(nx), np.zeros(nx), np.zeros(nz)
        self.x0, self.k = np.zeros(nx), np.zeros((4, nx))
        self._px, self._pdx = self.x.ctypes.data_as(_DOUBLE_P), self.dx.ctypes.data_as(_DOUBLE_P)
        self._pz = self.z.ctypes.data_as(_DOUBLE_P)
        self.reset(t)

    def step(self, t: float, t_next: float) -> tuple[bool, float]:
        """Integrate from ``t`` to ``t_next``, or (RK4) to a state event before it: (a state event, the time reached).

        The FMU's time is ``t`` at the call; its states are set at the end, its time is left to the caller.
        """
        calls, x = self.calls, self.x
        n = 1 if self.max_step is None else max(1, math.ceil((t_next - t) / self.max_step * (1 - 1e-12)))
        calls.get_x(self._px, x.size)
        for i in range(n):
            a = t if i == 0 else t + (t_next - t) * i / n
            b = t_next if i == n - 1 else t + (t_next - t) * (i + 1) / n
            if i:
                calls.set_time(a)
            dt = b - a
            if self.method == "euler":
                calls.get_dx(self._pdx, x.size)
                x += dt * self.dx
                calls.set_x(self._px, x.size)
                continue
            self._rk4(a, dt)
            calls.set_x(self._px, x.size)
            if self.z.size:
                before = self.z.copy()
                calls.set_time(b)
                calls.get_z(self._pz, self.z.size)
                if _crossed(before, self.z):
                    return True, self._locate(a, dt, before)
        before = self.z.copy()
        calls.set_time(t_next)
        calls.get_z(self._pz, self.z.size)
        return _crossed(before, self.z), t_next

    def _locate(self, a: float, dt: float, z_start: NDArray[np.float64]) -> float:
        """The time just past the first crossing in the RK4 step ``[a, a + dt]`` (class docstring), the FMU there.

        ``x0`` holds the states at ``a``, ``z_start`` the indicators there; ``x`` and ``z``, and the FMU, those at
        ``a + dt`` (past the crossing). The FMU is left at the located time with its states, ``z`` its indicators.
        """
        calls, x = self.calls, self.x
        start, x_hi = self.x0.copy(), x.copy()
        lo, hi, z_lo, z_hi = 0.0, 1.0, z_start.copy(), self.z.copy()
        tolerance = 100 * np.finfo(float).eps * (abs(a) + abs(dt)) / dt  # CVode's ttol, as a fraction of dt
        kept = ""  # the end kept by the last guess: Illinois halves its value when it is kept twice
        widths = [hi - lo]
        for _ in range(_ROOT_ITERATIONS):
            if hi - lo <= tolerance:
                break
            # a bisection when the last two guesses did not halve the bracket (an indicator nearly zero at an end)
            guess = (lo + hi) / 2 if len(widths) > 2 and hi - lo > widths[-3] / 2 else illinois_fraction(
                lo, hi, z_lo, z_hi)
            theta = min(max(guess, lo + tolerance / 2), hi - tolerance / 2)
            x[:] = start
            calls.set_time(a)
            calls.set_x(self._px, x.size)
            self._rk4(a, theta * dt)
            calls.set_x(self._px, x.size)
            calls.set_time(a + theta * dt)
            calls.get_z(self._pz, self.z.size)
            if _crossed(z_lo, self.z):
                hi, z_hi, x_hi[:] = theta, self.z.copy(), x
                if kept == "lo":
                    z_lo /= 2
                kept = "lo"
            else:
                lo, z_lo = theta, self.z.copy()
                if kept == "hi":
                    z_hi /= 2
                kept = "hi"
            widths.append(hi - lo)
        x[:] = x_hi
        calls.set_time(a + hi * dt)
        calls.set_x(self._px, x.size)
        calls.get_z(self._pz, self.z.size)
        return a + hi * dt

    def _rk4(self, t: float, dt: float) -> None:
        """One classic Runge-Kutta step of ``dt`` from the states in ``x`` at ``t`` (the FMU's time)."""
        calls, x, k = self.calls, self.x, self.k
        self.x0[:] = x
        for j, (c, w) in enumerate(((0.0, 0.5), (0.5, 0.5), (0.5, 1.0), (1.0, 0.0))):
            if j:
                calls.set_time(t + c * dt)
                calls.set_x(self._px, x.size)
            calls.get_dx(self._pdx, x.size)
            k[j] = self.dx
            x[:] = self.x0 + w * dt * self.dx
        x[:] = self.x0 + dt / 6.0 * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])

    def reset(self, t: float) -> None:
        """After an event: the indicators of the new states are the next step's starting signs.

        RK4: a zero one takes its sign of a few ulp of time later (class docstring).
        """
        calls, x = self.calls, self.x
        calls.get_z(self._pz, self.z.size)
        zero = self.z == 0
        if self.method != "rk4" or not zero.any():
            return
        calls.get_x(self._px, x.size)
        start, z, later = x.copy(), self.z.copy(), 100 * np.finfo(float).eps * max(abs(t), 1.0)
        self._rk4(t, later)
        calls.set_x(self._px, x.size)
        calls.set_time(t + later)
        calls.get_z(self._pz, self.z.size)
        z[zero] = self.z[zero]
        x[:] = start
        calls.set_time(t)
        calls.set_x(self._px, x.size)
        self.z[:] = z


def cvode(calls: Any, nx: int, nz: int, start_time: float, settings: Integration) -> _Solver:
    """CVode (BDF, dense Newton), as fmpy ships it, on the FMU, stopping at each call's end (``CVodeSetStopTime``).

    fmpy's ``CVodeSolver`` integrates past its output point and interpolates back; here the inputs change at the
    communication points, so CVode stops at each and is restarted where an event or an input changed the
    right-hand side. A failure in the FMU's calls inside CVode's callbacks stops CVode and is raised.
    """
    from fmpy.sundials import CVodeSolver
    from fmpy.sundials.cvode import CV_NORMAL, CVode, CVodeGetRootInfo
    from fmpy.sundials.libraries import sundials_cvode

    set_stop_time = sundials_cvode.CVodeSetStopTime  # fmpy binds most of CVode's API, not this one
    set_stop_time.argtypes, set_stop_time.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_int

    class Solver(CVodeSolver):  # type: ignore[misc]  # fmpy has no type information
        failure: BaseException | None = None

        def f(self, t: float, y: Any, ydot: Any, user_data: Any) -> int:
            try:
                return int(super().f(t, y, ydot, user_data))
            except Exception as err:  # the FMU's call failed: CVode stops on a negative answer
                self.failure = err
                return -1

        def g(self, t: float, y: Any, gout: Any, user_data: Any) -> int:
            try:
                return int(super().g(t, y, gout, user_data))
            except Exception as err:  # as in f
                self.failure = err
                return -1

        def step(self, t: float, t_next: float) -> tuple[bool, float]:
            if not self.discrete:
                self.get_x(self.px, self.nx)
            reached = ctypes.c_double(0.0)
            set_stop_time(self.cvode_mem, t_next)
            flag = CVode(self.cvode_mem, t_next, self.x, ctypes.byref(reached), CV_NORMAL)
            if self.failure is not None:
                failure, self.failure = self.failure, None
                raise failure
            if flag < 0:
                code, function, _, message = self.error_info or (flag, "CVode", "", "failed")
                raise StepError("", None, t, "Error", f"CVode ({function}, flag {code}): {message.strip()}")
            if not self.discrete:
                self.set_x(self.px, self.nx)
            root = flag == _CV_ROOT_RETURN
            if root:
                CVodeGetRootInfo(self.cvode_mem, np.ctypeslib.as_ctypes(np.zeros(self.nz, dtype=np.int32)))
            return root, float(reached.value)

    return Solver(nx=nx, nz=nz, get_x=calls.get_x, set_x=calls.set_x, get_dx=calls.get_dx, get_z=calls.get_z,
                  get_nominals=calls.get_nominals, set_time=calls.set_time, input=_Held(), startTime=start_time,
                  maxStep=settings.max_step if settings.max_step is not None else math.inf,
                  relativeTolerance=settings.relative_tolerance)


@dataclass(frozen=True)
class _Group:
    """Inputs or outputs of one FMI type (as the FMU declares it): positions in the master's array, value references."""

    kind: str
    positions: NDArray[np.intp]
    vr: list[int]


def _groups(variables: list[Any], positions: list[int]) -> list[_Group]:
    found: dict[str, list[int]] = {}
    for i in positions:
        found.setdefault(variables[i].type, []).append(i)
    return [_Group(kind, np.array(at, dtype=np.intp), [variables[i].valueReference for i in at])
            for kind, at in found.items()]


@dataclass(frozen=True)
class SavedState:
    """A :class:`ModelExchangeComponent`'s state between two steps (:meth:`ModelExchangeComponent.save_state`)."""

    fmu: bytes
    """The FMU state, serialized."""
    time: float
    next_event: float | None
    sent: NDArray[np.float64]
    """The inputs as the FMU last got them."""
    events: int
    """How many events :attr:`ModelExchangeComponent.events` listed."""


class ModelExchangeComponent(Described):
    """An FMI 2.0 or 3.0 Model Exchange FMU instance through fmpy, integrated between communication points.

    Inputs and outputs as :class:`~wcfmi.master.component.FmuComponent` (every FMI type as the master's
    floats); :attr:`events` lists ``(time, kind)`` of every event after initialization (``time``, ``state``,
    ``step``, ``input``), for tests and reports. The module docstring says what a step does;
    :meth:`save_state` and :meth:`restore_state` go back to a state between two steps.

    Parameters
    ----------
    name, fmu, parameters, workdir, logging_on, origin
        As :class:`~wcfmi.master.component.FmuComponent`.
    integration
        The solver and its settings (default: CVode at relative tolerance 1e-5, fmpy's default).
    """

    def __init__(self, name: str, fmu: str | Path, *, parameters: Mapping[str, Value] | None = None,
                 workdir: str | Path | None = None, logging_on: bool = True, origin: str | Path | None = None,
                 integration: Integration | None = None) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Model
        from fmpy.fmi3 import FMU3Model

        origin = fmu if origin is None else origin
        self._state = "closed"
        folder, self._tmp = extract_fmu(fmu, name, workdir)
        md: Any = read_model_description(str(folder / "modelDescription.xml"))
        fmi3 = md.fmiVersion.startswith("3.")
        super().__init__(name, md)
        try:
            if md.modelExchange is None:
                raise MasterError(f"component {name!r}: {origin} has no Model Exchange interface")
            if not fmi3 and md.fmiVersion != "2.0":
                raise MasterError(f"component {name!r}: {origin} is FMI {md.fmiVersion}; the master runs FMI 2.0 "
                                  "and 3.0 Model Exchange")
            self._refuse_clocks(origin, fmi3)
            self.parameters = dict(parameters or {})
            ins: list[Any] = self.input_variables
            outs: list[Any] = self.output_variables
            if fmi3:
                ins, outs = _fmi3.flatten(self)
                self.inputs = _fmi3.starts(self.input_variables, self.parameters)
            else:
                self.inputs = input_starts(self.input_variables, self.parameters)
        except MasterError:
            self.close()
            raise
        self.model_description = md
        self.integration = integration or Integration()
        self.events: list[tuple[float, str]] = []
        self.outputs = np.zeros(len(outs))
        declared = [item.variable if fmi3 else item for item in ins]  # an array element's variable
        continuous = [i for i, v in enumerate(declared) if v.type in ("Real", "Float32", "Float64")
                      and v.variability == "continuous"]
        others = [i for i in range(len(ins)) if i not in continuous]
        self._nx, self._nz = int(md.numberOfContinuousStates), int(md.numberOfEventIndicators)
        self._step_events = bool(md.modelExchange.needsCompletedIntegratorStep)
        self._sent = self.inputs.copy()
        self._next_event: float | None = None
        self._solver: _Solver | None = None
        self._now = 0.0  # the time the FMU reached (after exit_initialization and each step)
        self._ended_by = ""  # the call whose terminateSimulation ended the run
        model = FMU3Model if fmi3 else FMU2Model
        self._fmu = model(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=md.modelExchange.modelIdentifier,
                          instanceName=name)
        try:
            if fmi3:
                self._fmu.instantiate(loggingOn=logging_on, logMessage=self._log3)
            else:
                self._callbacks = self._make_callbacks()
                self._fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        except Exception as err:  # fmpy raises a bare Exception when the instantiation returns NULL
            self.close()
            detail = f": {self.last_message}" if self.last_message else (
                " (an instantiation token or platform the binary refuses?)")
            function = "fmi3InstantiateModelExchange" if fmi3 else "fmi2Instantiate"
            raise MasterError(f"component {name!r}: {origin}: {function} failed{detail}") from err
        self._state = "instantiated"
        self._calls: _Fmi2Calls = _Fmi3Calls(self._fmu) if fmi3 else _Fmi2Calls(self._fmu)
        self._continuous = self._calls.part(name, ins, continuous)
        self._discrete = self._calls.part(name, ins, others)
        self._out = self._calls.part(name, outs, list(range(len(outs))))

    # --- life cycle ----------------------------------------------------------------------------------------

    def enter_initialization(self, start_time: float) -> None:
        """Set up the experiment, apply the parameters, enter initialization mode, read the initial guesses."""
        self._time = start_time
        self._guard("entering initialization", start_time, lambda: self._enter(start_time))
        self._state = "initialization"
        self._guard("reading the initial guesses", start_time, self._read)

    def exit_initialization(self) -> None:
        """Send the inputs, exit initialization, iterate the first event, enter continuous time, start the solver."""
        t = self._time

        def exit_() -> None:
            self._continuous.set(self._inputs, t)
            self._discrete.set(self._inputs, t)
            self._sent = self._inputs.copy()
            self._fmu.exitInitializationMode()
            self._state = "event"
            if self._iterate():
                raise StepError(self.name, None, t, "Discard", "the FMU asked to terminate in its initial event "
                                                               "iteration")
            self._fmu.enterContinuousTimeMode()
            self._state = "continuous"
            self._solver = self._new_solver(t)
            self._now = t
            self._read()

        self._guard("exiting initialization", t, exit_)

    def do_step(self, time: float, step: float) -> None:
        """Hold the inputs over ``[time, time + step)``, integrate with events, read the outputs at the end.

        Raises
        ------
        wcfmi.errors.Terminated
            The FMU asked to end the run (``terminateSimulation``); its outputs read at that time.
        StepError
            An FMI call failed or the solver did.
        """
        end = self._guard("integrating", time, lambda: self._integrate(time, self._step_end(time, step)))
        if end is not None:
            raise Terminated(self.name, end, self.last_message, flag=self._ended_by)

    def save_state(self) -> object:
        """The state between two steps (a :class:`SavedState`): the FMU state and what the master keeps of it.

        The solver restarts here (CVode re-initialized from the FMU's states, a fixed-step method's indicators
        read again), as :meth:`restore_state` restarts it, so that the steps after a restore repeat those after
        the save to the bit.

        Raises
        ------
        MasterError
            Not between two steps (initialized, in continuous-time mode), or the FMU cannot save its state.
        """
        if self._solver is None or self._state != "continuous":
            raise MasterError(f"component {self.name!r}: the state is saved between two steps (after "
                              f"exit_initialization), not in state {self._state!r}")
        _fmi3.can_save_state(self.name, self.model_description.modelExchange, self.model_description.fmiVersion)
        fmu = self._guard("saving the FMU state", self._now, self._calls.save)
        self._solver.reset(self._now)
        return SavedState(fmu, self._now, self._next_event, self._sent.copy(), len(self.events))

    def restore_state(self, state: object) -> None:
        """Back to a state of :meth:`save_state`: the FMU state set, the solver restarted there, the outputs read."""
        if not isinstance(state, SavedState):
            raise MasterError(f"component {self.name!r}: a state of save_state() is a SavedState, got {type(state)}")
        if self._solver is None or self._state != "continuous":
            raise MasterError(f"component {self.name!r}: a state is restored between two steps (after "
                              f"exit_initialization), not in state {self._state!r}")
        self._guard("restoring the FMU state", state.time, lambda: self._calls.restore(state.fmu))
        self._now, self._next_event = state.time, state.next_event
        self._sent[:] = state.sent
        del self.events[state.events:]
        solver = self._solver
        self._guard("restarting the solver", state.time, lambda: solver.reset(state.time))
        self._guard("reading the outputs", state.time, self._read)

    def close(self) -> None:
        """Terminate (if initialized) and free the instance (unless Fatal), remove its temporary folder (idempotent)."""
        state, self._state = self._state, "closed"
        self._solver = None
        if state in ("event", "continuous"):
            try:
                self._fmu.terminate()
            except Exception as err:  # fmpy raises FMICallException; freeInstance is still due
                self.logger.debug("terminate: %s", err)
        if state not in ("closed", "fatal"):
            self._fmu.freeInstance()
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    # --- internals -----------------------------------------------------------------------------------------

    def _refuse_clocks(self, origin: str | Path, fmi3: bool) -> None:
        """FMI 3.0: a variable of a type the master does not run (a Clock), refused in one line."""
        for variable in self.variables.values() if fmi3 else ():
            if variable.type not in _fmi3.TYPES:
                raise MasterError(f"component {self.name!r}: {origin}: variable {variable.name!r} is of type "
                                  f"{variable.type}; the master runs FMI 3.0 Model Exchange FMUs without clocks")

    def _log3(self, environment: object, status: int, category: bytes, message: bytes) -> None:
        """An FMI 3.0 FMU's message, to this component's logger (and ``last_message`` above OK)."""
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        if status >= 2:
            self.last_message = text
        self.logger.log(LOG_LEVELS.get(status, logging.ERROR), "%s", text)

    def _enter(self, start_time: float) -> None:
        for key, value in self.parameters.items():
            variable = self.variables.get(key)
            if variable is None:
                raise MasterError(f"component {self.name!r} has no variable {key!r} (parameter given)")
            self._calls.set_parameter(self.name, variable, value)
        self._calls.enter_initialization(start_time)

    def _step_end(self, time: float, step: float) -> float:
        """The master's next time ``t0 + (k + 1) h``, where ``time`` is ``t0 + k h``.

        The integer counter's float, not ``time + step``: the one that fmpy's ``simulateME`` computes for its next
        output point.
        """
        k = round((time - self._time) / step)
        end = self._time + (k + 1) * step
        return end if isclose(end, time + step) else time + step

    def _new_solver(self, t: float) -> _Solver:
        settings = self.integration
        if settings.solver == "cvode":
            return cvode(self._calls, self._nx, self._nz, t, settings)
        return FixedStep(self._calls, self._nx, self._nz, settings.solver, settings.max_step, t)

    def _integrate(self, time: float, end: float) -> float | None:
        """The step's integration (module docstring): the time the FMU terminated at, or None."""
        if self._solver is None:
            raise MasterError(f"component {self.name!r}: do_step before exit_initialization")
        self._send(time)
        solver, t = self._solver, time
        while t < end and not isclose(t, end):
            if self._next_event is not None and (self._next_event < t or isclose(self._next_event, t)):
                self.events.append((t, "time"))  # due now (announced at an event at or past it)
                if self._event(t):
                    return self._end(t)
                if self._next_event is not None and (self._next_event < t or isclose(self._next_event, t)):
                    raise StepError(self.name, None, t, "Error", f"the next event time {self._next_event!r} s is "
                                                                  "not after the event just handled")
                continue
            target = end
            if self._next_event is not None and self._next_event < target and not isclose(self._next_event, target):
                target = self._next_event
            time_event = self._next_event is not None and isclose(target, self._next_event)
            state_event, t = solver.step(t, target)
            kinds = ["time"] if time_event and isclose(t, target) else []  # not if a state event came first
            self._calls.set_time(t)
            if state_event:
                kinds.append("state")
            if self._step_events:
                step_event, terminate = self._fmu.completedIntegratorStep()
                if terminate:
                    self._ended_by = f"{self._calls.completed}'s terminateSimulation"
                    return self._end(t)
                if step_event:
                    kinds.append("step")
            if kinds:
                self.events += [(t, kind) for kind in kinds]
                if self._event(t):
                    return self._end(t)
        self._now = t
        self._read()
        return None

    def _send(self, time: float) -> None:
        """Set the inputs at a communication point: continuous Reals now, the others in an event if they changed."""
        inputs = self._inputs
        if np.array_equal(inputs, self._sent):
            return
        self._continuous.set(inputs, time)
        at = self._discrete.positions
        changed = not np.array_equal(inputs[at], self._sent[at])
        self._sent[:] = inputs
        if changed:
            self.events.append((time, "input"))
            self._fmu.enterEventMode()
            self._state = "event"
            self._discrete.set(inputs, time)
            if self._iterate():
                raise Terminated(self.name, time, self.last_message, flag=self._ended_by)
            self._fmu.enterContinuousTimeMode()
            self._state = "continuous"
        if self._solver is not None:
            self._solver.reset(time)

    def _event(self, t: float) -> bool:
        """Event mode at ``t``: the event iteration, back to continuous time, the solver restarted. True: terminate."""
        self._fmu.enterEventMode()
        self._state = "event"
        if self._iterate():
            return True
        self._fmu.enterContinuousTimeMode()
        self._state = "continuous"
        if self._solver is not None:
            self._solver.reset(t)
        return False

    def _iterate(self) -> bool:
        """``fmi2NewDiscreteStates`` until no new discrete states are needed; True if the FMU asks to terminate."""
        while True:
            needed, terminate, self._next_event = self._calls.update_discrete_states()
            if terminate:
                self._ended_by = f"{self._calls.update}' terminateSimulation"
                return True
            if not needed:
                return False

    def _end(self, t: float) -> float:
        """The FMU asked to terminate at ``t``: its outputs read there."""
        self._read()
        return t

    def _read(self) -> None:
        self._out.get(self._outputs)

    def _guard(self, what: str, time: float, call: Any) -> Any:
        """``call()``; a failed FMI call (fmpy's FMICallException) as a StepError naming ``what``."""
        from fmpy.fmi1 import FMICallException

        try:
            return call()
        except FMICallException as err:
            self._state = "error" if err.status == 3 else "fatal" if err.status >= 4 else self._state
            variable = nonfinite(self.input_names, self._inputs.tolist()) or self._named_variable()
            detail = f"{what}: {self.last_message}" if self.last_message else f"{what} failed"
            raise StepError(self.name, variable, time, STATUS_NAMES.get(err.status, str(err.status)), detail) from err
        except StepError as err:
            if err.component:
                raise
            raise StepError(self.name, self._named_variable(), err.time, err.status, err.detail) from err


def wants_model_exchange(fmu: str | Path, implementation: str = "any", *, forced: bool = False) -> bool:
    """Whether the FMU (file or extracted folder) is run as Model Exchange.

    ``implementation`` is the SSD component's: ``ModelExchange`` asks for it, ``CoSimulation`` refuses it; with
    ``any``, Model Exchange where the FMU has no co-simulation, or has both and ``forced`` (``wcfmi run
    --model-exchange``).

    Raises
    ------
    MasterError
        ``ModelExchange`` asked of an FMU without it.
    """
    from fmpy import read_model_description

    if implementation == "CoSimulation":
        return False
    md: Any = read_model_description(str(fmu), validate=False)  # the component reads it again, validated
    if implementation == "ModelExchange" and md.modelExchange is None:
        raise MasterError(f"{fmu}: implementation='ModelExchange' asked, and the FMU has no Model Exchange interface")
    return md.modelExchange is not None and (implementation == "ModelExchange" or forced or md.coSimulation is None)


def system_integrations(system: System) -> dict[str, Integration]:
    """The solver settings that the system's ``wcfmi:Integration`` annotations give, by component."""
    found = {}
    for annotation in system.annotations:
        settings = integration_of(annotation)
        if settings is not None:
            defaults = Integration()
            found[settings.component] = Integration(
                settings.solver, settings.relative_tolerance or defaults.relative_tolerance, settings.max_step)
    return found


def integrations(system: System, *, solver: Mapping[str | None, str] | None = None,
                 relative_tolerance: Mapping[str | None, float] | None = None,
                 max_step: Mapping[str | None, float] | None = None) -> dict[str, Integration]:
    """The system's solver settings (:func:`system_integrations`) with these given on top, field by field.

    Each mapping is by component name; the key ``None`` gives every component of the system (a named one wins).
    ``wcfmi run --solver [COMP=]NAME --rtol [COMP=]R --max-step [COMP=]H`` passes its flags here.
    """
    found = system_integrations(system)
    names = [c.name for c in system.elements]
    fields = {"solver": solver or {}, "relative_tolerance": relative_tolerance or {}, "max_step": max_step or {}}
    unknown = sorted({k for given in fields.values() for k in given if k is not None} - set(names))
    if unknown:
        raise MasterError(f"solver settings for {unknown}, which name no component of {system.variant_name}")
    for name in names:
        changes: dict[str, Any] = {key: given[name] if name in given else given[None]
                                   for key, given in fields.items() if name in given or None in given}
        if changes:
            found[name] = replace(found.get(name, Integration()), **changes)
    return found


def integration_lines(components: Iterable[object]) -> list[str]:
    """One line per Model Exchange component: how it is integrated (``wcfmi run`` prints them)."""
    lines = []
    for c in components:
        if isinstance(c, ModelExchangeComponent):
            settings = c.integration
            step = f", max step {settings.max_step:g} s" if settings.max_step is not None else ""
            tolerance = f", rtol {settings.relative_tolerance:g}" if settings.solver == "cvode" else ""
            lines.append(f"{c.name}: Model Exchange (FMI {c.model_description.fmiVersion}), {settings.solver}"
                         f"{tolerance}{step}")
    return lines
