"""FMI 3.0 in the master: the variables' types and arrays as the master's floats, and co-simulation FMUs.

The reusable layer (for any FMI 3.0 interface, co-simulation or Model Exchange)
-------------------------------------------------------------------------------
:func:`scalars` flattens a model description's variables into the master's scalar names: an array
``y`` of dimensions 2 x 3 is ``y[1,1]``, ``y[1,2]``, ... ``y[2,3]`` (row-major, indices from 1 as FMI's
structured names have them). :class:`Access` gets and sets the values of such a list on an fmpy FMI 3.0
instance, one call per type, into and out of the master's float64 vectors (:mod:`wcfmi.master.component`):

- Float64 as it is; Float32 rounded to the nearest float32 when set (IEEE), exact when read;
- Int8 to UInt64 and Enumeration (Int64 to FMI 3.0) as their integer values: a value set must be whole and
  in the type's range (else :class:`~wcfmi.errors.StepError`: a connection from an FMI 2.0 Real carries
  its value, never a silently wrapped one); an Int64 or UInt64 beyond 2^53 does not fit a float64 exactly
  (logged once per variable);
- Boolean as 0.0/1.0; String as its code in :data:`~wcfmi.results.STRINGS`; Binary as the code of its bytes in
  hex (``"0a1b"``), so that a result records it as text.

SSP 2.0 (§5.3.6, Allowed Connections) leaves connections between connectors of different types, and the
conversions, to the implementation (SSP 1.0 knows no FMI 3.0 types): wcfmi converts between any two number
types as above, Strings only to Strings, Binaries only to Binaries (:mod:`wcfmi.master.execution`).

The component
-------------
:class:`Fmi3Component` runs an FMI 3.0 co-simulation FMU (fmpy's ``FMU3Slave``) as a
:class:`~wcfmi.master.component.Component`, instantiated with its instantiation token and without event mode
or early return. Left out, said in one line when an FMU needs it: clocks, scheduled execution, event mode in
co-simulation, early return, intermediate updates.
"""

from __future__ import annotations

import ctypes
import logging
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import MasterError, StepError, Terminated
from wcfmi.master.component import LOG_LEVELS, STATUS_NAMES, Described, Value, _unit, extract_fmu
from wcfmi.results import STRINGS

NUMBERS: dict[str, Any] = {"Float64": ctypes.c_double, "Float32": ctypes.c_float, "Int8": ctypes.c_int8,
                           "UInt8": ctypes.c_uint8, "Int16": ctypes.c_int16, "UInt16": ctypes.c_uint16,
                           "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32, "Int64": ctypes.c_int64,
                           "UInt64": ctypes.c_uint64, "Boolean": ctypes.c_bool}
"""The ctypes type of each FMI 3.0 number type (Boolean: ``fmi3Boolean`` is C's bool)."""
TYPES = (*NUMBERS, "Enumeration", "String", "Binary")
"""The FMI 3.0 variable types the master runs (no Clock)."""
_EXACT = 2.0 ** 53
"""Past this magnitude an integer does not travel exactly as a float64."""


@dataclass(frozen=True)
class Scalar:
    """One value of a variable: the variable itself (``name`` its flattened name), or one element of an array."""

    name: str
    variable: Any
    index: int
    """Position in the variable's values (row-major); 0 for a scalar."""

    @property
    def type(self) -> str:
        """The FMI 3.0 type (an Enumeration stays ``Enumeration``)."""
        return str(self.variable.type)


def shape(variable: Any) -> tuple[int, ...]:
    """The variable's dimensions (``()`` for a scalar), from fmpy's start values of its Dimension elements."""
    return tuple(int(n) for n in (getattr(variable, "shape", None) or ()))


def scalars(variables: Sequence[Any]) -> list[Scalar]:
    """Every value of ``variables`` as named here: arrays flattened row-major (``y[1,2]``, module docstring)."""
    found = []
    for v in variables:
        dims = shape(v)
        if not dims:
            found.append(Scalar(str(v.name), v, 0))
            continue
        for k, index in enumerate(np.ndindex(*dims)):
            found.append(Scalar(f"{v.name}[{','.join(str(i + 1) for i in index)}]", v, k))
    return found


def start_values(variable: Any, given: Value | Sequence[Value] | None = None) -> list[float]:
    """The master's floats of a variable's start (or of ``given``): as many as the variable has values.

    An array's values are a sequence or a text of values separated by blanks (as a ``start`` attribute writes
    them); an Enumeration may be its item's name. :class:`MasterError` if the count is not the variable's.
    """
    count = int(np.prod(shape(variable))) if shape(variable) else 1
    value = variable.start if given is None else given
    if value is None:
        return [0.0] * count
    kind = str(variable.type)
    items: list[Any] = (value.split() if count > 1 else [value]) if isinstance(value, str) else (
        list(value) if isinstance(value, list | tuple) else [value])
    if len(items) != count:
        raise MasterError(f"variable {variable.name}: {count} values expected ({'x'.join(map(str, shape(variable)))}"
                          f"), got {len(items)}: {value!r}")
    return [as_float(item, kind, variable) for item in items]


def starts(variables: Sequence[Any], given: Mapping[str, Value]) -> NDArray[np.float64]:
    """The flattened values of ``variables`` before the first step: each one's value in ``given``, else its start."""
    return np.array([x for v in variables for x in start_values(v, given.get(v.name))], dtype=np.float64)


def flatten(component: Described) -> tuple[list[Scalar], list[Scalar]]:
    """A component's inputs and outputs as scalars (:func:`scalars`): its names, units and FMI 3.0 types set from them.

    The one place where an FMI 3.0 component (co-simulation or Model Exchange) gets its flattened interface.
    """
    ins, outs = scalars(component.input_variables), scalars(component.output_variables)
    component.input_names, component.output_names = tuple(s.name for s in ins), tuple(s.name for s in outs)
    component.input_units = tuple(_unit(s.variable) for s in ins)
    component.output_units = tuple(_unit(s.variable) for s in outs)
    component.input_types, component.output_types = tuple(s.type for s in ins), tuple(s.type for s in outs)
    return ins, outs


def set_variable(owner: str, fmu: Any, variable: Any, value: Value | Sequence[Value], time: float = 0.0) -> None:
    """Set one variable (all its values, :func:`start_values`) on an instantiated fmpy FMI 3.0 instance."""
    Access(owner, scalars([variable])).bind(fmu).set(np.array(start_values(variable, value), dtype=np.float64), time)


def as_float(value: Any, kind: str, variable: Any = None) -> float:
    """One value of the FMI 3.0 type ``kind`` as the master's float (module docstring); text as XML writes it."""
    if kind == "String":
        return STRINGS.code(str(value))
    if kind == "Binary":
        data = value if isinstance(value, bytes | bytearray) else bytes.fromhex(str(value))
        return STRINGS.code(bytes(data).hex())
    if kind == "Boolean":
        return 1.0 if (str(value).lower() in ("true", "1") if isinstance(value, str) else bool(value)) else 0.0
    if kind == "Enumeration" and isinstance(value, str) and variable is not None and variable.declaredType:
        items = {i.name: int(i.value) for i in variable.declaredType.items}
        if value in items:
            return float(items[value])
    return float(value)


class _Group:
    """The values of one FMI 3.0 type among a list of scalars: their value references, positions and buffer."""

    _CTYPES: ClassVar[dict[str, Any]] = {**NUMBERS, "Enumeration": ctypes.c_int64, "String": ctypes.c_char_p,
                                         "Binary": ctypes.POINTER(ctypes.c_uint8)}

    def __init__(self, kind: str, found: list[Scalar], positions: list[int]) -> None:
        self.kind = kind
        self.function = "Int64" if kind == "Enumeration" else kind
        variables = list(dict.fromkeys(found[i].variable for i in positions))  # each variable once, in order
        self.vr = (ctypes.c_uint * len(variables))(*(v.valueReference for v in variables))
        self.positions = np.array(positions, dtype=np.intp)
        self.size = len(positions)
        self.buffer: Any = (self._CTYPES[kind] * self.size)()
        self.sizes: Any = (ctypes.c_size_t * self.size)() if kind == "Binary" else None
        self.view: Any = np.ctypeslib.as_array(self.buffer) if kind in NUMBERS or kind == "Enumeration" else None
        info = np.iinfo(self.view.dtype) if self.view is not None and kind not in ("Float64", "Float32",
                                                                                   "Boolean") else None
        self.range = (int(info.min), int(info.max)) if info is not None else None
        """The whole numbers the type holds, ``min <= x <= max`` (checked as ``min <= x < max + 1``: float64 rounds
        the 64-bit types' max up to max + 1)."""
        self.big = kind in ("Int64", "UInt64", "Enumeration")
        self.warned = False
        self.bytes: list[bytes] = []  # the Binary values set last: alive until the next set
        self.get: Any = None  # fmi3Get<kind> and fmi3Set<kind>, once bound to an instance (Access.bind)
        self.set: Any = None

    @classmethod
    def split(cls, found: list[Scalar]) -> list[_Group]:
        """One group per type, in :data:`TYPES` order; a variable's values stay together, in order."""
        return [cls(kind, found, [i for i, s in enumerate(found) if s.type == kind])
                for kind in TYPES if any(s.type == kind for s in found)]


class Access:
    """Get and set a list of scalars (:func:`scalars`) on an fmpy FMI 3.0 instance, as the master's floats.

    :meth:`bind` it to an fmpy ``FMU3Slave`` or ``FMU3Model`` once instantiated: the calls are then the library's
    raw ``fmi3Get*`` and ``fmi3Set*`` functions on prepared buffers, one per type; a status above Warning raises
    fmpy's ``FMICallException``, as fmpy's own calls do, for the caller to turn into its error. Conversions as the
    module docstring says.
    """

    def __init__(self, owner: str, found: list[Scalar]) -> None:
        self.owner = owner
        self.scalars = found
        self.groups = _Group.split(found)
        self.logger = logging.getLogger(f"wcfmi.master.fmu.{owner}")
        self._instance: Any = None
        whole = [(i, g.range) for g in self.groups if g.range is not None for i in g.positions.tolist()]
        self._whole = np.array([i for i, _ in whole], dtype=np.intp)  # the integers' positions, and their ranges
        self._low = np.array([r[0] for _, r in whole], dtype=np.float64)
        self._high = np.array([r[1] + 1.0 for _, r in whole], dtype=np.float64)  # exclusive (the _Group.range)

    def bind(self, fmu: Any) -> Access:
        """Use the instance ``fmu`` (instantiated) and its library's raw functions (with fmpy's argument types)."""
        self._instance = fmu.component
        for g in self.groups:
            g.get, g.set = getattr(fmu.dll, f"fmi3Get{g.function}"), getattr(fmu.dll, f"fmi3Set{g.function}")
        return self

    def get(self, into: NDArray[np.float64]) -> None:
        """Read every scalar into ``into`` (in :attr:`scalars` order)."""
        instance = self._instance
        for g in self.groups:
            if g.kind == "Binary":
                _checked_call(g, "Get", g.get(instance, g.vr, len(g.vr), g.sizes, g.buffer, g.size))
                into[g.positions] = [STRINGS.code(ctypes.string_at(p, n).hex() if p else "")
                                     for p, n in zip(g.buffer, g.sizes, strict=True)]  # copied at once
                continue
            _checked_call(g, "Get", g.get(instance, g.vr, len(g.vr), g.buffer, g.size))
            if g.kind == "String":
                into[g.positions] = [STRINGS.code((b or b"").decode("utf-8", "replace")) for b in g.buffer]
                continue
            into[g.positions] = g.view
            if g.big and not g.warned and (np.abs(g.view.astype(np.float64)) > _EXACT).any():
                g.warned = True
                self.logger.warning("%s: a %s value beyond 2^53 is recorded and passed on rounded to a float64",
                                    self.owner, g.kind)

    def set(self, values: NDArray[np.float64], time: float) -> None:
        """Send ``values`` (in :attr:`scalars` order); StepError for a value that the type cannot hold."""
        if self._whole.size:
            self._check(values[self._whole], time)
        instance = self._instance
        for g in self.groups:
            chunk = values[g.positions]
            if g.kind == "String":
                for j, code in enumerate(chunk.tolist()):
                    g.buffer[j] = STRINGS.text(code).encode("utf-8")
                _checked_call(g, "Set", g.set(instance, g.vr, len(g.vr), g.buffer, g.size))
                continue
            if g.kind == "Binary":
                g.bytes = [self._binary(g, j, code, time) for j, code in enumerate(chunk.tolist())]
                for j, data in enumerate(g.bytes):
                    g.buffer[j] = ctypes.cast(ctypes.c_char_p(data), ctypes.POINTER(ctypes.c_uint8))
                    g.sizes[j] = len(data)
                _checked_call(g, "Set", g.set(instance, g.vr, len(g.vr), g.sizes, g.buffer, g.size))
                continue
            g.view[:] = chunk != 0 if g.kind == "Boolean" else chunk
            _checked_call(g, "Set", g.set(instance, g.vr, len(g.vr), g.buffer, g.size))

    def _check(self, chunk: NDArray[np.float64], time: float) -> None:
        """Every integer value whole and in its type's range (one test for all of them), else a StepError."""
        bad = ~((chunk == np.trunc(chunk)) & (chunk >= self._low) & (chunk < self._high))
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            scalar = self.scalars[int(self._whole[j])]
            g = next(g for g in self.groups if g.kind == scalar.type)
            low, high = g.range or (0, 0)
            raise StepError(self.owner, scalar.name, time, "Error", f"{scalar.name} = {float(chunk[j])!r} does not "
                            f"fit {g.kind} (whole numbers {low} to {high})")

    def _binary(self, g: _Group, j: int, code: float, time: float) -> bytes:
        text = STRINGS.text(code)
        try:
            return bytes.fromhex(text)
        except ValueError:
            name = self.scalars[int(g.positions[j])].name
            raise StepError(self.owner, name, time, "Error",
                            f"{name} = {text!r}: a Binary is given as its bytes in hex (\"0a1b\")") from None


def _checked_call(g: _Group, verb: str, status: int) -> None:
    """Raise fmpy's FMICallException for a status above Warning, as fmpy's own calls do."""
    if status > 1:
        from fmpy.fmi1 import FMICallException

        raise FMICallException(function=f"fmi3{verb}{g.function}", status=status)


def save_fmu_state(fmu: Any) -> bytes:
    """An fmpy FMI 3.0 instance's FMU state, serialized (``fmi3GetFMUState``, ``fmi3SerializeFMUState``)."""
    state = fmu.getFMUState()
    try:
        return bytes(fmu.serializeFMUState(state))
    finally:
        fmu.freeFMUState(state)


def restore_fmu_state(fmu: Any, state: bytes) -> None:
    """Back to a state of :func:`save_fmu_state` (``fmi3DeserializeFMUState``, ``fmi3SetFMUState``)."""
    fmu_state = fmu.deserializeFMUState(state)
    try:
        fmu.setFMUState(fmu_state)
    finally:
        fmu.freeFMUState(fmu_state)


def can_save_state(owner: str, interface: Any, version: str) -> None:
    """:class:`MasterError` unless the FMU says it can get, set and serialize its state."""
    if not (interface.canGetAndSetFMUstate and interface.canSerializeFMUstate):
        flags = "canGetAndSetFMUState, canSerializeFMUState" if version.startswith("3") else (
            "canGetAndSetFMUstate, canSerializeFMUstate")
        raise MasterError(f"component {owner!r}: the FMU cannot save and restore its state (its model description's "
                          f"{flags} are not both true)")


def fmi_version(fmu: Path) -> str:
    """The ``fmiVersion`` of an FMU (an ``.fmu`` file or an extracted folder), from its model description."""
    from fmpy import read_model_description

    md: Any = read_model_description(str(fmu / "modelDescription.xml" if fmu.is_dir() else fmu))
    return str(md.fmiVersion)


_LEFT_OUT = "the master runs FMI 3.0 co-simulation without clocks, scheduled execution, event mode or early return"


def unsupported(md: Any) -> str | None:
    """Why the master cannot run this FMI 3.0 model description (one line), or ``None``.

    Co-simulation runs here (:class:`Fmi3Component`), Model Exchange in :mod:`wcfmi.master.exchange`.
    """
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    if clocks:
        return f"it has clocks ({', '.join(clocks[:3])}): {_LEFT_OUT}"
    if md.coSimulation is None and md.modelExchange is None:
        kinds = ["scheduled execution"] if md.scheduledExecution is not None else []
        return f"it has no co-simulation interface ({' and '.join(kinds) or 'no interface'} only): {_LEFT_OUT}"
    return None


class Fmi3Component(Described):
    """An FMI 3.0 co-simulation FMU instance through fmpy's ``FMU3Slave`` (module docstring).

    Every input and output of every type is in :attr:`inputs` and :attr:`outputs`, arrays flattened
    (:func:`scalars`), their FMI 3.0 types in :attr:`input_types` and :attr:`output_types`. Inputs hold their
    start values (or the values given in ``parameters``) until something sets them. A step whose
    ``terminateSimulation`` is true ends the run (:class:`~wcfmi.errors.Terminated` at the step's end, the
    outputs read there, as fmpy records it). Calls only as the standard allows: ``fmi3Terminate`` once initialized,
    ``fmi3FreeInstance`` unless a call returned Fatal.

    Parameters
    ----------
    name, fmu, parameters, workdir, logging_on, origin
        As :class:`~wcfmi.master.component.FmuComponent`; an array parameter is given as its values (a sequence
        or a text of values separated by blanks), a Binary one as its bytes in hex.
    """

    def __init__(self, name: str, fmu: str | Path, *, parameters: Mapping[str, Value] | None = None,
                 workdir: str | Path | None = None, logging_on: bool = True, origin: str | Path | None = None) -> None:
        from fmpy import read_model_description
        from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

        origin = fmu if origin is None else origin
        self._state = "closed"
        folder, self._tmp = extract_fmu(fmu, name, workdir)
        try:
            md: Any = read_model_description(str(folder / "modelDescription.xml"))
            why = unsupported(md)
            if why is not None:
                raise MasterError(f"component {name!r}: {origin}: {why}")
        except BaseException:
            self._remove()
            raise
        super().__init__(name, md)
        self.model_description = md
        ins, outs = flatten(self)
        self._in, self._out = Access(name, ins), Access(name, outs)
        self.parameters = dict(parameters or {})
        try:
            self.inputs = starts(self.input_variables, self.parameters)
        except MasterError:
            self._remove()
            raise
        self.outputs = np.zeros(len(outs))

        def log(environment: object, status: int, category: bytes, message: bytes) -> None:
            text = (message or b"").decode("utf-8", "replace")
            if status >= 2:
                self.last_message = text
            self.logger.log(LOG_LEVELS.get(status, logging.ERROR), "%s", text)

        self._log = fmi3LogMessageCallback(log)
        self._fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=name)
        try:
            self._fmu.instantiate(loggingOn=logging_on, logMessage=log)
        except Exception as err:  # fmpy raises a bare Exception when fmi3InstantiateCoSimulation returns NULL
            self.close()
            detail = f": {self.last_message}" if self.last_message else " (an instantiation token or platform refused?)"
            raise MasterError(f"component {name!r}: {origin}: fmi3InstantiateCoSimulation failed{detail}") from err
        self._state = "instantiated"
        self._asked_event = False
        self._in.bind(self._fmu)
        self._out.bind(self._fmu)


    def enter_initialization(self, start_time: float) -> None:
        """Apply the parameters, enter initialization mode at ``start_time``, read the initial guesses."""
        for key, value in self.parameters.items():
            self._call(f"setting parameter {key} = {value!r}", lambda k=key, v=value: self._set(k, v), start_time,
                       key)
        self._call("entering initialization", lambda: self._fmu.enterInitializationMode(startTime=start_time),
                   start_time)
        self._state = "initialization"
        self._call("reading the outputs", lambda: self._out.get(self._outputs), start_time)

    def exit_initialization(self) -> None:
        """Send the inputs, exit initialization mode, read the outputs at the start time."""
        self._call("setting the inputs", lambda: self._in.set(self._inputs, 0.0), 0.0)
        self._call("exiting initialization", self._fmu.exitInitializationMode, 0.0)
        self._state = "initialized"
        self._call("reading the outputs", lambda: self._out.get(self._outputs), 0.0)

    def do_step(self, time: float, step: float) -> None:
        """Send the inputs, ``fmi3DoStep``, read the outputs; StepError above Warning, Terminated when asked to."""
        self._call("setting the inputs", lambda: self._in.set(self._inputs, time), time)
        event, terminate, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double(time)
        # instantiated without event mode or early return: event and early should stay false, last is t + h
        status = self._fmu.dll.fmi3DoStep(self._fmu.component, time, step, True, ctypes.byref(event),
                                          ctypes.byref(terminate), ctypes.byref(early), ctypes.byref(last))
        if status > 2 or (status == 2 and not terminate.value):
            self._failed(status)
            detail = f": {self.last_message}" if self.last_message else ""
            raise StepError(self.name, self._named_variable(), time, STATUS_NAMES.get(status, str(status)),
                            f"fmi3DoStep{detail}")
        if early.value:  # not allowed at instantiation: as fmpy, a failure
            raise StepError(self.name, None, time, STATUS_NAMES[status], f"fmi3DoStep returned early at t = "
                            f"{last.value:.9g} s: {_LEFT_OUT}")
        if event.value and not self._asked_event:
            self._asked_event = True
            self.logger.warning("%s: fmi3DoStep asks for event handling at t = %.9g s (ignored: %s)", self.name,
                                time + step, _LEFT_OUT)
        self._call("reading the outputs", lambda: self._out.get(self._outputs), time)
        if terminate.value:  # the step is done (no early return): the run ends at its end
            raise Terminated(self.name, time + step, self.last_message, step_end=True,
                             flag="fmi3DoStep's terminateSimulation")

    def close(self) -> None:
        """Terminate (if initialized), free the instance (unless Fatal), remove its temporary folder (idempotent)."""
        state, self._state = self._state, "closed"
        if state == "initialized":
            try:
                self._fmu.terminate()
            except Exception as err:  # fmpy raises FMICallException; freeInstance is still due
                self.logger.debug("terminate: %s", err)
        if state not in ("closed", "fatal"):
            self._fmu.freeInstance()
        self._remove()

    def save_state(self) -> object:
        """The FMU state, serialized (bytes), so that it survives the instance (as FMI 2.0's FmuComponent)."""
        can_save_state(self.name, self.model_description.coSimulation, "3.0")
        saved: list[bytes] = []
        self._call("saving the FMU state", lambda: saved.append(save_fmu_state(self._fmu)), 0.0)
        return saved[0]

    def restore_state(self, state: object) -> None:
        """Restore a state of :meth:`save_state` and read the outputs again."""
        if not isinstance(state, bytes | bytearray):
            raise MasterError(f"component {self.name!r}: a state of save_state() is bytes, got {type(state)}")
        self._call("restoring the FMU state", lambda: restore_fmu_state(self._fmu, bytes(state)), 0.0)
        self._call("reading the outputs", lambda: self._out.get(self._outputs), 0.0)

    def _remove(self) -> None:
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def _set(self, name: str, value: Value) -> None:
        variable = self.variables.get(name)
        if variable is None:
            raise MasterError(f"component {self.name!r} has no variable {name!r} (parameter given)")
        set_variable(self.name, self._fmu, variable, value)

