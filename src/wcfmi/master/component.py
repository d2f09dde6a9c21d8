"""The component interface the master steps, and its FMU implementation (fmpy, raw calls on prepared arrays).

The interface
-------------
A *component* is anything that, given inputs, advances by a communication step and gives outputs:
an FMU through fmpy (:class:`FmuComponent`), the real drive over CAN, a Python model. The master never asks
which. It needs, and only needs:

``name``
    The instance name (``plant``), used in results (``plant.omega_L``), logs and error messages.
``input_names``, ``input_units``, ``output_names``, ``output_units``
    Tuples in a fixed order. Units as in :mod:`wcfmi.units`.
``input_types``, ``output_types``
    The FMI 2.0 type of each (:data:`TYPES`). Every type travels as a float: Integer and Enumeration as
    their integer values, Boolean as 0.0/1.0, String as its code in :data:`STRINGS`.
``inputs``, ``outputs``
    1-D ``float64`` arrays of those lengths. The master writes ``inputs`` before each call and reads
    ``outputs`` after it. ``inputs`` holds the inputs' start values when the component is created (the value
    given for an input before initialization in its place: the master holds it on an unconnected input). The
    master may replace either array by another of the same length and dtype (a view of its own buffer) before
    :meth:`~Component.enter_initialization`; the component must then use the array the attribute holds.
``enter_initialization(start_time)``
    Parameters are applied (given to the constructor); ``outputs`` holds the initial guesses.
``exit_initialization()``
    Take ``inputs``, finish initialization, fill ``outputs`` with the values at the start time.
``do_step(time, step)``
    Hold ``inputs`` over ``[time, time + step)``, advance, fill ``outputs`` with the values at
    ``time + step``. On failure raise :class:`~wcfmi.errors.StepError` (component, variable, time,
    status); to end the run normally (FMI: Discard with ``fmi2Terminated``), raise
    :class:`~wcfmi.errors.Terminated` with the outputs at its time. The master computes ``time`` as
    ``t0 + k * step`` from an integer counter.
``close()``
    Release everything; idempotent; safe after a failure. (A hardware adapter first makes the hardware safe.)

``native_unit(offset)``
    What the master's C loop needs to step the component there (:class:`NativeUnit`), or ``None``: it is
    stepped from Python (all but native FMUs; :meth:`Component.native_unit` says so by default).

Optional: ``save_state() -> object`` and ``restore_state(state)`` (:class:`Stateful`), for masters that
retry or iterate a step. :func:`is_stateful` tells whether a component has them.

A CAN drive adapter is a class with these members; nothing in the master changes. Give it to
:func:`wcfmi.master.open_system` as ``substitutes={"plant": drive}`` to run a system with it in place of
the ``plant`` FMU.

Implementations here: :class:`FmuComponent` (any FMI 2.0 co-simulation FMU, through fmpy) and
:class:`ModelComponent` (a wcfmi model in-process); :class:`wcfmi.master.pyslave.PythonSlaveComponent` runs a
pythonfmu FMU's Python slave without its binary; :class:`wcfmi.master.fmi3.Fmi3Component` an FMI 3.0
co-simulation FMU (its types: :mod:`wcfmi.master.fmi3`).
"""

from __future__ import annotations

import ctypes
import itertools
import logging
import math
import re
import shutil
import tempfile
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import InputError, MasterError, StepError, Terminated
from wcfmi.results import STRINGS

Value = float | int | bool | str
"""A parameter value."""

STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}
"""FMI 2.0 status codes by value."""

_BY_ENVIRONMENT: weakref.WeakValueDictionary[int, Described] = weakref.WeakValueDictionary()
"""Live components by their componentEnvironment: fmpy's logger proxy keeps one logger for the whole process
(the last registered), so each message is routed to its instance by the environment the FMU passes back."""
_ENVIRONMENTS = itertools.count(1)

LOG_LEVELS = {0: logging.DEBUG, 1: logging.WARNING, 2: logging.WARNING, 3: logging.ERROR, 4: logging.CRITICAL}
"""The ``logging`` level of an FMU message by its FMI status."""
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_FMI2_LAST_SUCCESSFUL_TIME, _FMI2_TERMINATED = 2, 3  # fmi2StatusKind


def nonfinite(names: tuple[str, ...], values: object) -> str | None:
    """The first name whose value is NaN or infinite (``values`` a sequence of floats), else ``None``."""
    for name, value in zip(names, values, strict=False):  # type: ignore[call-overload]
        if not math.isfinite(value):
            return str(name)
    return None


@dataclass(frozen=True)
class NativeUnit:
    """What :class:`wcfmi.native.loop.Block` needs to step one FMU in C, and what a failed call there means."""

    calls: dict[str, Any]
    """The instance, its ``fmi2*`` functions, its inputs and value references, where its outputs go in ``y``."""
    failure: Callable[[float, int, str], StepError | Terminated]
    """``(time, status, function)`` of the failed call -> the error to raise, or the end of the run."""


class Component(Protocol):
    """What the master steps (module docstring): set inputs, step, get outputs, close."""

    name: str
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    input_types: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    output_types: tuple[str, ...]
    inputs: NDArray[np.float64]
    outputs: NDArray[np.float64]

    def enter_initialization(self, start_time: float) -> None:
        """Start initialization at ``start_time`` [s] (parameters already applied)."""

    def exit_initialization(self) -> None:
        """Take ``inputs``, end initialization, fill ``outputs``."""

    def do_step(self, time: float, step: float) -> None:
        """Advance from ``time`` by ``step`` [s] with ``inputs`` held; fill ``outputs`` or raise StepError."""

    def close(self) -> None:
        """Release everything (idempotent)."""

    def native_unit(self, offset: int) -> NativeUnit | None:
        """How the C loop steps this component with its outputs at ``offset`` in ``y``; None: from Python."""
        return None


@runtime_checkable
class Stateful(Protocol):
    """The optional part of the interface: save and restore the whole state."""

    def save_state(self) -> object:
        """A snapshot that :meth:`restore_state` accepts."""

    def restore_state(self, state: object) -> None:
        """Go back to a snapshot of :meth:`save_state`."""


@runtime_checkable
class Split(Protocol):
    """The optional part of a component whose step is split in two (the CAN drive's exchange).

    :meth:`Component.do_step` sends and returns at once, ``collect`` fills ``outputs``. The execution calls
    ``collect`` after the pacer's wait, and before a component stepped later in the same
    step gathers inputs from it (:meth:`wcfmi.master.execution.Execution.run`).
    """

    def collect(self) -> None:
        """Fill ``outputs`` with the result of the step :meth:`Component.do_step` started (or raise StepError)."""


def is_stateful(component: object) -> bool:
    """Whether ``component`` can save and restore its state."""
    return isinstance(component, Stateful)


def extract_fmu(fmu: str | Path, name: str, workdir: str | Path | None) -> tuple[Path, str | None]:
    """The folder of an FMU: ``fmu`` itself if it is one, else its extraction into ``workdir/name``.

    With no ``workdir`` a new temporary folder is made; its path is returned second, for the caller to remove.
    """
    from fmpy import extract

    path = Path(fmu)
    if path.is_dir():
        return path, None
    tmp = tempfile.mkdtemp(prefix=f"wcfmi-{name}-") if workdir is None else None
    root = Path(tmp) if tmp is not None else Path(str(workdir))
    return Path(extract(str(path), unzipdir=str(root / name))), tmp


TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
"""The FMI 2.0 variable types; every one travels in the master's float vectors (module docstring)."""


def as_float(value: Value, kind: str) -> float:
    """A value of the FMI type ``kind`` as the master's float (module docstring); text as a model description has it."""
    if kind == "String":
        return STRINGS.code(str(value))
    if kind == "Boolean":
        return 1.0 if (str(value).lower() in ("true", "1") if isinstance(value, str) else bool(value)) else 0.0
    return float(value)


def input_starts(variables: list[Any], given: Mapping[str, Value]) -> NDArray[np.float64]:
    """The inputs' values before the first step: the value given (set before initialization), else the start.

    An unconnected input holds this value for the whole run (until a manipulator overrides it), as in fmpy,
    OMSimulator and libcosim; 0 where there is neither.
    """
    values = [given.get(v.name, v.start) for v in variables]
    return np.array([0.0 if x is None else as_float(x, v.type) for v, x in zip(variables, values, strict=True)],
                    dtype=np.float64)


class _Group:
    """The variables of one FMI type among a component's inputs or outputs: positions, value references, a buffer."""

    _CTYPES: ClassVar[dict[str, Any]] = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int,
                                         "String": ctypes.c_char_p}

    def __init__(self, kind: str, variables: list[Any], positions: list[int]) -> None:
        self.kind = kind
        self.positions = np.array(positions, dtype=np.intp)
        self.vr = (ctypes.c_uint * len(positions))(*(variables[i].valueReference for i in positions))
        self.size = len(positions)
        self.buffer: Any = (self._CTYPES[kind] * len(positions))()
        self.view: Any = np.ctypeslib.as_array(self.buffer) if kind != "String" else None
        self.function = ""  # fmi2Set<kind> or fmi2Get<kind>, and the function itself, once the library is loaded
        self.call: Any = None

    @classmethod
    def split(cls, variables: list[Any]) -> list[_Group]:
        """One group per FMI function family (Enumerations are Integers to FMI 2.0), Real first."""
        kinds = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer", "Boolean": "Boolean",
                 "String": "String"}
        groups = []
        for kind in ("Real", "Integer", "Boolean", "String"):
            positions = [i for i, v in enumerate(variables) if kinds[v.type] == kind]
            if positions:
                groups.append(cls(kind, variables, positions))
        return groups


class Described(Component):
    """A component whose interface a model description declares: its variables, inputs and outputs.

    The inputs and outputs in the description's order, with their units and FMI types, and the variable an FMU's
    message is about; the buffers and the checked call: :class:`FmuComponent`, the in-process
    :class:`~wcfmi.master.pyslave.PythonSlaveComponent`, :class:`~wcfmi.master.fmi3.Fmi3Component` and
    :class:`~wcfmi.master.exchange.ModelExchangeComponent`.
    """

    def __init__(self, name: str, md: Any) -> None:
        self.name = name
        self.logger = logging.getLogger(f"wcfmi.master.fmu.{name}")
        self.last_message = ""
        self.variables: dict[str, Any] = {v.name: v for v in md.modelVariables}
        self.input_variables = [v for v in md.modelVariables if v.causality == "input"]
        self.output_variables = [v for v in md.modelVariables if v.causality == "output"]
        self.input_names = tuple(str(v.name) for v in self.input_variables)
        self.input_units = tuple(_unit(v) for v in self.input_variables)
        self.input_types = tuple(str(v.type) for v in self.input_variables)
        self.output_names = tuple(str(v.name) for v in self.output_variables)
        self.output_units = tuple(_unit(v) for v in self.output_variables)
        self.output_types = tuple(str(v.type) for v in self.output_variables)

    def _make_callbacks(self) -> Any:
        """The FMI 2.0 callbacks (fmpy's), the FMU's messages routed to this component's logger and ``last_message``."""
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        def log(env: object, instance: bytes, status: int, category: bytes, message: bytes) -> None:
            # fmpy's logger proxy keeps one callback for the process (the last one given): route by environment
            text = message.decode("utf-8", "replace")
            target = _BY_ENVIRONMENT.get(env, self) if isinstance(env, int) else self
            if status >= 2:
                target.last_message = text
            target.logger.log(LOG_LEVELS.get(status, logging.ERROR), "%s", text)

        environment = next(_ENVIRONMENTS)
        _BY_ENVIRONMENT[environment] = self
        callbacks = fmi2CallbackFunctions()
        callbacks.componentEnvironment = environment
        callbacks.logger = fmi2CallbackLoggerTYPE(log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(callbacks))
        return callbacks

    def _named_variable(self) -> str | None:
        """The first of this FMU's variable names that its last message mentions (as a whole word)."""
        for name in (*self.input_names, *self.output_names, *self.variables):  # wcfmi FMUs write Params.name
            if re.search(rf"((?<![\w.])|Params\.){re.escape(name)}(?![\w])", self.last_message):
                return str(name)
        return None

    # --- buffers (the master may swap them for views of its own) and calls, shared by the FMU components -----------

    @property
    def inputs(self) -> NDArray[np.float64]:
        """The inputs set at each communication point, in :attr:`input_names` order."""
        return self._inputs

    @inputs.setter
    def inputs(self, array: NDArray[np.float64]) -> None:
        self._inputs = _checked(array, len(self.input_names), self.name, "inputs")

    @property
    def outputs(self) -> NDArray[np.float64]:
        """The outputs after the last step, in :attr:`output_names` order."""
        return self._outputs

    @outputs.setter
    def outputs(self, array: NDArray[np.float64]) -> None:
        self._outputs = _checked(array, len(self.output_names), self.name, "outputs")

    def _call(self, what: str, call: Any, time: float, variable: str | None = None) -> None:
        from fmpy.fmi1 import FMICallException

        try:
            call()
        except FMICallException as err:
            self._failed(err.status)
            raise StepError(self.name, variable or self._named_variable(), time, STATUS_NAMES.get(err.status, "?"),
                            f"{what} failed" + (f": {self.last_message}" if self.last_message else "")) from err

    def _failed(self, status: int) -> None:
        """Follow the standard's state machine on a failed call: Error and Fatal leave few calls legal."""
        if status == 3:
            self._state = "error"
        elif status >= 4:
            self._state = "fatal"


class FmuComponent(Described):
    """An FMI 2.0 co-simulation FMU instance through fmpy, stepped with raw ctypes calls on prepared arrays.

    Every input and output of every FMI 2.0 type is in :attr:`inputs` and :attr:`outputs` (their types in
    :attr:`input_types` and :attr:`output_types`): Integers and Enumerations as their integer values,
    Booleans as 0.0/1.0, Strings as their codes in :data:`STRINGS`. Inputs hold their start values (or the
    values given for them in ``parameters``) until something sets them.

    The instance makes only the calls the standard allows in its state: ``fmi2Terminate`` only once it is
    initialized, ``fmi2FreeInstance`` always except after a Fatal status (after which the standard allows
    no call at all). A step that returns Discard with ``fmi2Terminated`` true is the FMU ending the run: it
    raises :class:`~wcfmi.errors.Terminated` with the FMU's last successful time, its outputs read there
    (not for a pythonfmu FMU, whose binary says "terminated" after any refused step: a StepError).

    Parameters
    ----------
    name
        Instance name.
    fmu
        Path of the ``.fmu`` file (extracted into ``workdir``) or of an already extracted folder.
    parameters
        Values by variable name, set before initialization (types as the model description declares them).
    workdir
        Where to extract the FMU (a new temporary folder, removed by :meth:`close`, if ``None``).
    logging_on
        Whether the FMU sends its messages (pythonfmu sends none without it, not even errors); they are
        forwarded to ``logging`` under ``wcfmi.master.fmu.<name>``, OK messages at DEBUG level.
    origin
        The FMU as the user named it, in messages (default ``fmu``; an extracted folder is a cache's path).

    Examples
    --------
    >>> plant = FmuComponent("plant", "ssp/resources/MotorPlant.fmu")  # doctest: +SKIP
    >>> plant.enter_initialization(0.0); plant.exit_initialization(); plant.do_step(0.0, 1e-3)  # doctest: +SKIP
    """

    def __init__(self, name: str, fmu: str | Path, *, parameters: Mapping[str, Value] | None = None,
                 workdir: str | Path | None = None, logging_on: bool = True, origin: str | Path | None = None) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        origin = fmu if origin is None else origin
        self._state = "closed"
        folder, self._tmp = extract_fmu(fmu, name, workdir)
        md: Any = read_model_description(str(folder / "modelDescription.xml"))
        if md.coSimulation is None:
            raise MasterError(f"component {name!r}: {origin} has no co-simulation interface")
        super().__init__(name, md)
        self.model_description = md
        inputs, outputs = self.input_variables, self.output_variables
        self._in_groups = _Group.split(inputs)
        self._out_groups = _Group.split(outputs)
        # the common case, Reals only (or Reals first): set and read straight from and into the arrays
        self._in_real = all(t == "Real" for t in self.input_types)
        real_out = [i for i, t in enumerate(self.output_types) if t == "Real"]
        self._reals_first = real_out == list(range(len(real_out)))
        self._out_real = len(real_out) == len(outputs)
        self._real_vr = (ctypes.c_uint * len(real_out))(*(outputs[i].valueReference for i in real_out))
        self._in_vr = (ctypes.c_uint * len(inputs))(*(v.valueReference for v in inputs))
        self.parameters = dict(parameters or {})
        self.inputs = input_starts(inputs, self.parameters)
        self.outputs = np.zeros(len(outputs))
        self._callbacks = self._make_callbacks()
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(folder),
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        try:
            self._fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        except Exception as err:  # fmpy raises a bare Exception when fmi2Instantiate returns NULL
            self.close()
            detail = f": {self.last_message}" if self.last_message else " (a GUID or platform the binary refuses?)"
            raise MasterError(f"component {name!r}: {origin}: fmi2Instantiate failed{detail}") from err
        self._state = "instantiated"
        self._c = self._fmu.component
        # pythonfmu's binary answers fmi2Terminated = true after every refused step, whatever its slave meant
        # (measured): its answer tells nothing, so its Discard stays a failure, as in PythonSlaveComponent
        self._python = (folder / "resources" / "slavemodule.txt").is_file()
        self._f = _hot_functions(self._fmu.dll, python=self._python)
        self._set_real, self._get_real, self._do_step = self._f["fmi2SetReal"], self._f["fmi2GetReal"], self._f[
            "fmi2DoStep"]
        for verb, groups in (("Set", self._in_groups), ("Get", self._out_groups)):
            for group in groups:
                group.function = f"fmi2{verb}{group.kind}"
                group.call = self._f[group.function]

    # --- buffers: the master may swap them for views of its own ------------------------------------------

    @property
    def inputs(self) -> NDArray[np.float64]:
        """The inputs sent before each step, in :attr:`input_names` order (types as the class docstring)."""
        return self._inputs

    @inputs.setter
    def inputs(self, array: NDArray[np.float64]) -> None:
        self._inputs = _checked(array, len(self.input_names), self.name, "inputs")
        self._in_ptr = self._inputs.ctypes.data_as(_DOUBLE_P)

    @property
    def outputs(self) -> NDArray[np.float64]:
        """The outputs after the last step, in :attr:`output_names` order (types as the class docstring)."""
        return self._outputs

    @outputs.setter
    def outputs(self, array: NDArray[np.float64]) -> None:
        self._outputs = _checked(array, len(self.output_names), self.name, "outputs")
        if self._reals_first:
            self._out_ptr = self._outputs[: len(self._real_vr)].ctypes.data_as(_DOUBLE_P)
        else:
            real = self._out_groups[0]
            self._out_ptr = ctypes.cast(real.buffer, _DOUBLE_P)

    # --- life cycle ----------------------------------------------------------------------------------------

    def enter_initialization(self, start_time: float) -> None:
        """Set up the experiment, apply the parameters, enter initialization mode, read the initial guesses."""
        self._call("setting up the experiment", lambda: self._fmu.setupExperiment(startTime=start_time), start_time)
        for key, value in self.parameters.items():
            self._call(f"setting parameter {key} = {value!r}", lambda k=key, v=value: self._set(k, v), start_time, key)
        self._call("entering initialization", self._fmu.enterInitializationMode, start_time)
        self._state = "initialization"
        self._read(start_time)

    def exit_initialization(self) -> None:
        """Send the inputs, exit initialization mode, read the outputs at the start time."""
        from fmpy.fmi1 import FMICallException

        self._send(0.0)
        self.last_message = ""
        status = "Error"  # pythonfmu returns OK here whatever happened: an Error logged is the failure
        try:
            self._fmu.exitInitializationMode()
            self._state = "initialized"
        except FMICallException as err:
            self._failed(err.status)
            status = STATUS_NAMES.get(err.status, "?")
        if self._state != "initialized" or self.last_message:
            # wcfmi FMUs, Python or native, say "initialization failed" themselves: once in the message
            raise StepError(self.name, self._named_variable(), 0.0, status,
                            f"exiting initialization: {self.last_message}" if self.last_message
                            else "exiting initialization failed")
        self._read(0.0)

    def do_step(self, time: float, step: float) -> None:
        """Send the inputs, step, read the outputs (raw calls; a status above Warning is a StepError).

        Raises
        ------
        wcfmi.errors.Terminated
            The FMU ended the run: Discard with ``fmi2Terminated`` true (the outputs are read first).
        StepError
            Any other status above Warning.
        """
        c = self._c
        if self._in_real:
            status = self._set_real(c, self._in_vr, len(self._in_vr), self._in_ptr)
            if status > 1:
                raise self.step_failure(time, status, "fmi2SetReal")
        else:
            self._send(time)
        status = self._do_step(c, time, step, 1)
        if status > 1:
            raise self.step_failure(time, status, "fmi2DoStep")
        self._read(time)

    def step_failure(self, time: float, status: int, function: str) -> StepError | Terminated:
        """What a step's call that returned ``status`` means: the FMU ended the run, or it failed.

        A Discard of ``fmi2DoStep`` with ``fmi2Terminated`` true is the end (its outputs read); see the class
        docstring.
        """
        if function == "fmi2DoStep" and status == 2 and not self._python and self._terminated():
            return self._terminate(time)
        return self._error(time, status, function)

    def native_unit(self, offset: int) -> NativeUnit | None:
        """What :class:`wcfmi.native.loop.Block` needs to step this FMU in C, or ``None``.

        ``offset``: where its outputs start in the master's vector. ``None`` if it must be stepped from Python: a
        pythonfmu binary (it needs the GIL and its interpreter), an input not Real, an output neither Real nor
        Boolean.
        """
        kinds = {g.kind for g in self._out_groups}
        if self._python or not self._in_real or not kinds <= {"Real", "Boolean"} or self._state != "initialized":
            return None
        groups = {g.kind: g for g in self._out_groups}
        real, boolean = groups.get("Real"), groups.get("Boolean")
        return NativeUnit({
            "instance": self._c, "set_real": self._set_real, "do_step": self._do_step, "get_real": self._get_real,
            "get_boolean": self._f["fmi2GetBoolean"], "inputs": self._inputs, "in_vr": list(self._in_vr),
            "real_vr": list(real.vr) if real else [],
            "real_at": [offset + int(i) for i in real.positions] if real else [],
            "bool_vr": list(boolean.vr) if boolean else [],
            "bool_at": [offset + int(i) for i in boolean.positions] if boolean else []}, self.step_failure)

    def close(self) -> None:
        """Terminate (if initialized) and free the instance (unless Fatal), remove its temporary folder (idempotent).

        Only calls that the standard allows in the instance's state are made (class docstring).
        """
        state, self._state = self._state, "closed"
        if state == "initialized":
            try:
                self._fmu.terminate()
            except Exception as err:  # fmpy raises FMICallException; freeInstance is still due
                self.logger.debug("terminate: %s", err)
        if state not in ("closed", "fatal"):
            self._fmu.freeInstance()  # the library stays loaded: pythonfmu's binary holds the interpreter
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def save_state(self) -> object:
        """The FMU state, serialized (bytes), so that it survives the instance."""
        state = self._fmu.getFMUstate()
        try:
            return bytes(self._fmu.serializeFMUstate(state))
        finally:
            self._fmu.freeFMUstate(state)

    def restore_state(self, state: object) -> None:
        """Restore a state of :meth:`save_state` and read the outputs again."""
        if not isinstance(state, bytes | bytearray):
            raise MasterError(f"component {self.name!r}: a state of save_state() is bytes, got {type(state)}")
        fmu_state = self._fmu.deSerializeFMUstate(bytes(state))
        self._fmu.setFMUstate(fmu_state)
        self._fmu.freeFMUstate(fmu_state)
        self._read(0.0)

    # --- internals -----------------------------------------------------------------------------------------

    def _send(self, time: float) -> None:
        c, inputs = self._c, self._inputs
        for group in self._in_groups:
            values = inputs[group.positions]
            if group.kind == "String":
                for j, code in enumerate(values.tolist()):
                    group.buffer[j] = STRINGS.text(code).encode("utf-8")
            else:
                group.view[:] = values != 0 if group.kind == "Boolean" else values
            status = group.call(c, group.vr, group.size, group.buffer)
            if status > 1:
                raise self._error(time, status, group.function)

    def _read(self, time: float) -> None:
        c, out = self._c, self._outputs
        status = self._get_real(c, self._real_vr, len(self._real_vr), self._out_ptr)
        if status > 1:
            raise self._error(time, status, "fmi2GetReal")
        if self._out_real:
            return
        for group in self._out_groups:
            if group.kind == "Real":
                if not self._reals_first:
                    out[group.positions] = group.view
                continue
            status = group.call(c, group.vr, group.size, group.buffer)
            if status > 1:
                raise self._error(time, status, group.function)
            if group.kind == "String":
                out[group.positions] = [STRINGS.code((b or b"").decode("utf-8", "replace")) for b in group.buffer]
            elif group.kind == "Boolean":
                out[group.positions] = group.view != 0
            else:
                out[group.positions] = group.view

    def _terminated(self) -> bool:
        """After a Discard: whether the FMU says the run is over (``fmi2GetBooleanStatus(fmi2Terminated)``)."""
        value = ctypes.c_int(0)
        status = self._f["fmi2GetBooleanStatus"](self._c, _FMI2_TERMINATED, ctypes.byref(value))
        return status <= 1 and value.value != 0

    def _terminate(self, time: float) -> Terminated:
        """The FMU ended the run in the step from ``time``: its outputs and last successful time."""
        last = ctypes.c_double(time)
        if self._f["fmi2GetRealStatus"](self._c, _FMI2_LAST_SUCCESSFUL_TIME, ctypes.byref(last)) > 1:
            last.value = time
        self._read(last.value)
        return Terminated(self.name, last.value, self.last_message)

    def _set(self, name: str, value: Value) -> None:
        variable = self.variables.get(name)
        if variable is None:
            raise MasterError(f"component {self.name!r} has no variable {name!r} (parameter given)")
        vr, kind = [variable.valueReference], variable.type
        if kind == "Real":
            self._fmu.setReal(vr, [float(value)])
        elif kind in ("Integer", "Enumeration"):
            self._fmu.setInteger(vr, [int(value)])
        elif kind == "Boolean":
            self._fmu.setBoolean(vr, [bool(value)])
        else:
            self._fmu.setString(vr, [str(value)])


    def _error(self, time: float, status: int, function: str) -> StepError:
        self._failed(status)
        variable = nonfinite(self.input_names, self._inputs.tolist()) if not function.startswith("fmi2Get") else None
        return StepError(self.name, variable or self._named_variable(), time, STATUS_NAMES.get(status, str(status)),
                         f"{function}: {self.last_message}" if self.last_message else function)


def _hot_functions(dll: Any, *, python: bool) -> dict[str, Any]:
    """The FMI functions of a step by name (setters, getters, fmi2DoStep, the status getters), fmpy's argument types.

    For a pythonfmu FMU (``python``), the functions are bound through :class:`ctypes.PyDLL` on the same
    library handle, so the calls keep the GIL that the FMU takes at once anyway (5 to 15 % faster per step,
    measured); a native FMU's calls release it, so that other Python threads run meanwhile.
    """
    names = [f"fmi2{verb}{kind}" for verb in ("Set", "Get") for kind in ("Real", "Integer", "Boolean", "String")]
    names += ["fmi2DoStep", "fmi2GetBooleanStatus", "fmi2GetRealStatus"]
    if not python:
        return {name: getattr(dll, name) for name in names}
    library = ctypes.PyDLL(dll._name, handle=dll._handle)
    found = {}
    for name in names:
        function, template = getattr(library, name), getattr(dll, name)
        function.argtypes, function.restype = template.argtypes, template.restype
        found[name] = function
    return found


def _unit(variable: Any) -> str:
    unit = variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)
    return str(unit or "")  # none declared: none written (not "1", issue 22)


def _checked(array: NDArray[np.float64], size: int, name: str, what: str) -> NDArray[np.float64]:
    if array.dtype != np.float64 or array.shape != (size,) or not array.flags.c_contiguous:
        raise MasterError(f"component {name!r}: {what} must be a contiguous float64 array of {size} values, "
                          f"got {array.dtype} {array.shape}")
    return array


class ModelComponent(Component):
    """A wcfmi model (:class:`wcfmi.models.base.Model`) stepped in-process as a component, without any FMI.

    Useful to replace one FMU of a system by its model (or by a variant of it) in tests and studies; the
    master does not see the difference.

    Parameters
    ----------
    name
        Instance name.
    model
        The model, with its parameters.
    state
        Initial state (default: ``model.initial_state()``).

    Examples
    --------
    >>> from wcfmi.models.motor import MotorPlant
    >>> plant = ModelComponent("plant", MotorPlant())
    >>> plant.enter_initialization(0.0); plant.exit_initialization(); plant.do_step(0.0, 1e-3)
    >>> plant.output_names[:2]
    ('omega_L', 'omega_R')
    """

    def __init__(self, name: str, model: Any, *, state: tuple[float, ...] | None = None) -> None:
        self.name, self.model = name, model
        self.input_names = tuple(s.name for s in model.INPUTS)
        self.input_units = tuple(s.unit for s in model.INPUTS)
        self.output_names = tuple(s.name for s in model.OUTPUTS)
        self.output_units = tuple(s.unit for s in model.OUTPUTS)
        self.input_types, self.output_types = ("Real",) * len(self.input_names), ("Real",) * len(self.output_names)
        self.inputs = np.array(tuple(model.Inputs()), dtype=np.float64)
        self.outputs = np.zeros(len(self.output_names))
        self._start = state
        self._state: Any = None

    def enter_initialization(self, start_time: float) -> None:
        """Take the initial state; outputs of it."""
        self._state = self._start if self._start is not None else self.model.initial_state()
        self.outputs[:] = self.model.outputs(self._state)

    def exit_initialization(self) -> None:
        """Nothing more: the state does not depend on the inputs."""

    def do_step(self, time: float, step: float) -> None:
        """One model step; a refused step (:class:`wcfmi.errors.InputError`) is a Discard."""
        try:
            self._state, outputs = self.model.step(self._state, tuple(self.inputs.tolist()), step, time)
        except InputError as err:
            raise StepError(self.name, nonfinite(self.input_names, self.inputs.tolist()), time, "Discard",
                            str(err)) from err
        self.outputs[:] = tuple(outputs)  # a plain tuple: numpy reads it faster than a NamedTuple

    def close(self) -> None:
        """Nothing to release."""

    def save_state(self) -> object:
        """The model state (an immutable tuple)."""
        return self._state

    def restore_state(self, state: object) -> None:
        """Go back to a state of :meth:`save_state`."""
        self._state = state
        self.outputs[:] = self.model.outputs(state)
