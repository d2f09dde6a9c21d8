"""The base class of every wcfmi FMU: a wcfmi model behind pythonfmu's ``Fmi2Slave``, made safe for any host.

A thin FMU script names the model and its parameter class; everything else follows from the model's tables
(:attr:`~wcfmi.models.base.Model.INPUTS`, :attr:`~wcfmi.models.base.Model.OUTPUTS`, the parameter fields and
their metadata), so a variable is declared once, with unit, description, start and bounds.

How pythonfmu 0.7.0 behaves and what this class does about it (docs/architecture.md, "Choices already measured"):

- A Python exception that escapes any method the binary calls becomes ``fmi2Fatal``, and the binary has then
  already released the instance, so a later ``fmi2FreeInstance`` releases it again and corrupts the host's heap.
  Every entry point here catches everything and reports through the FMI logger instead.
- The binary maps ``do_step`` returning False to ``fmi2Discard``; every other entry point can only return
  ``fmi2OK`` or ``fmi2Fatal``. So an *expected* failure of a step (a NaN input, a step the model refuses) is a
  Discard that leaves the state as it was; an *unexpected* one (an exception inside the model, rejected
  parameters, a state that cannot be restored) is logged with status ``fmi2Error`` and puts the instance in
  an error state in which every later step is refused (Discard, the message repeated) until the host frees or
  resets it. That is the nearest to ``fmi2Error`` that the binary allows.
- The binary releases a reference to the script module's namespace once per instantiation (a ``Py_DECREF``
  of the borrowed ``PyModule_GetDict`` in its class lookup): with a thin script, the first instance frees the
  namespace and the second ``fmi2Instantiate`` segfaults. Defining an FMU class gives that reference back
  (:func:`_give_back_namespace_reference`).
- Hosts extract FMUs to temporary folders; the embedded wcfmi package keeps its name for the process, so
  a later load of an FMU of the same build finds it imported from a folder that may be gone. Every script
  calls :func:`refresh_package_paths` before its own imports (the builder adds the call), which points the
  package's search path at the copies that exist.
- State save/restore covers the model state, the time and every variable, not only the registered variables.
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import math
import sys
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, ClassVar, Final
from xml.etree.ElementTree import Element

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import ScalarVariable

from wcfmi import __version__
from wcfmi.errors import DefinitionError, FmuError, FmuTypeError, InputError, UnknownVariableError, WcfmiError
from wcfmi.fmi.description import Value, Variable, complete, default_display_unit, guid, item_name
from wcfmi.models.base import Model, Parameters, grid_step

STATE_FORMAT: Final = 1
"""Version of the layout of a saved FMU state (a JSON object once serialized)."""

_new_tuple = tuple.__new__
"""Build a NamedTuple from a sequence of all its fields without the keyword machinery (the hot path)."""
_TYPES: Final = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String, "Enumeration": Integer}
"""pythonfmu's class of each type: an Enumeration is an Integer to the binary (fmi2Get/SetInteger)."""
_KINDS: Final = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String",
                 "Enumeration": "Integer"}
"""The FMI functions' kind (fmi2GetInteger, ...) of each type."""
_CAUSALITY: Final = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
                     "output": Fmi2Causality.output}
_ANNOTATIONS: Final = {"str": "String", "int": "Integer", "bool": "Boolean"}


def _parameter_type(field: dataclasses.Field[Any]) -> str:
    if field.metadata.get("choices"):
        return "Enumeration"
    annotation = field.type if isinstance(field.type, str) else getattr(field.type, "__name__", "float")
    if annotation in _ANNOTATIONS:
        return _ANNOTATIONS[annotation]
    if isinstance(field.default, str):
        return "String"
    return "Real"


def _bound(meta: Mapping[str, Any], inclusive: str, strict: str) -> float | None:
    values = [float(meta[k]) for k in (inclusive, strict) if meta.get(k) is not None]
    if not values:
        return None
    return max(values) if inclusive == "ge" else min(values)


def parameter_variables(parameters: type[Parameters], *, skip: Sequence[str] = ()) -> tuple[Variable, ...]:
    """Parameter variables from the fields of a :class:`~wcfmi.models.base.Parameters` dataclass."""
    rows = []
    for field in dataclasses.fields(parameters):
        if field.name in skip:
            continue
        meta = field.metadata
        type_name = _parameter_type(field)
        description = str(meta.get("description", ""))
        unit = str(meta.get("unit", "1"))
        if field.default is dataclasses.MISSING:
            raise DefinitionError(f"{parameters.__name__}.{field.name} has no default: an FMU parameter needs a start")
        items = tuple(meta.get("choices") or ())
        start: Value = (float(field.default) if type_name == "Real" else
                        items.index(field.default) + 1 if items else field.default)
        bounded = type_name in ("Real", "Integer", "Boolean")
        rows.append(Variable(field.name, "parameter", type_name, unit if type_name == "Real" else None,
                             description, start, _bound(meta, "ge", "gt") if bounded else None,
                             _bound(meta, "le", "lt") if bounded else None,
                             default_display_unit(unit) if type_name == "Real" else None, items))
    return tuple(rows)


class ModelSlave(Fmi2Slave):  # type: ignore[misc]
    """An FMI 2.0 Co-Simulation slave that steps one wcfmi model (subclass it in a thin FMU script).

    Subclasses set :attr:`model` and :attr:`parameters`, and may set :attr:`boolean_outputs`,
    :attr:`display_units`, :attr:`step_size` and :attr:`description`. The FMU's variables are, in this order
    (their value references): the parameter fields, the model's inputs, its outputs, then
    :meth:`extra_variables`.

    The FMU's ``modelName`` is the class name; the script's module name must be unique per FMU and version,
    which :func:`wcfmi.fmi.builder.build_fmu` ensures.
    """

    model: ClassVar[type[Model[Any, Any, Any, Any]]]
    parameters: ClassVar[type[Parameters]]
    boolean_outputs: ClassVar[frozenset[str]] = frozenset()
    """Outputs that the model gives as 0.0/1.0 and the FMU exposes as Boolean (discrete)."""
    display_units: ClassVar[Mapping[str, str]] = MappingProxyType({})
    """Display unit by variable name, over the default (``deg`` for every angle)."""
    step_size: ClassVar[float] = 1e-3
    """Default communication step [s] written into ``<DefaultExperiment>``."""
    author = "wcfmi (after Chénier, Bigras & Aissaoui, ÉTS Montréal)"
    license = "Apache-2.0"
    copyright = "wcfmi authors"
    version = __version__
    description: str | None = None

    # --- the variable table ------------------------------------------------------------------------------

    @classmethod
    def parameter_table(cls) -> tuple[Variable, ...]:
        """Parameter variables (default: every field of :attr:`parameters`)."""
        return parameter_variables(cls.parameters)

    @classmethod
    def extra_variables(cls) -> tuple[Variable, ...]:
        """Further parameters a subclass declares (e.g. a recording's path); none by default."""
        return ()

    @classmethod
    def variable_table(cls) -> tuple[Variable, ...]:
        """Every variable of the FMU in value-reference order: parameters, inputs, outputs, extras."""
        model, rows = cls.model, list(cls.parameter_table())
        defaults = model.Inputs()
        for signal, start in zip(model.INPUTS, defaults, strict=True):
            rows.append(Variable(signal.name, "input", "Real", signal.unit, signal.description, float(start),
                                 display_unit=cls._display_unit(signal.name, signal.unit)))
        for signal in model.OUTPUTS:
            boolean = signal.name in cls.boolean_outputs
            rows.append(Variable(signal.name, "output", "Boolean" if boolean else "Real",
                                 None if boolean else signal.unit, signal.description, False if boolean else 0.0,
                                 display_unit=None if boolean else cls._display_unit(signal.name, signal.unit)))
        rows.extend(cls.extra_variables())
        unknown = set(cls.boolean_outputs) - {s.name for s in model.OUTPUTS}
        if unknown:
            raise DefinitionError(f"{cls.__name__}.boolean_outputs names no output: {sorted(unknown)}")
        return tuple(rows)

    @classmethod
    def _display_unit(cls, name: str, unit: str) -> str | None:
        return cls.display_units.get(name, default_display_unit(unit))

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        _give_back_namespace_reference(cls)

    # --- construction: no side effects (pythonfmu instantiates the class at build time) -------------------

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        cls = type(self)
        # Fmi2Slave.__init__ shadows these class attributes with None; the class's values are meant.
        self.author, self.license, self.copyright = cls.author, cls.license, cls.copyright
        self.version = str(cls.version)
        doc = (cls.model.__doc__ or cls.__name__).strip().splitlines() or [cls.__name__]
        self.description = getattr(cls, "description", None) or doc[0]
        self.guid = guid(self.modelName or cls.__name__, self.version)
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=cls.step_size)
        self._table = table = self.variable_table()
        self._vr = {var.name: vr for vr, var in enumerate(table)}
        self._n_param = len(self.parameter_table())
        self._inputs = range(self._n_param, self._n_param + len(cls.model.INPUTS))
        self._outputs = range(self._inputs.stop, self._inputs.stop + len(cls.model.OUTPUTS))
        self._values: list[Value] = [var.start for var in table]
        self._kinds: list[str] = [_KINDS[var.type] for var in table]
        self._config_vrs = [vr for vr, var in enumerate(table) if var.causality == "parameter"]
        self._of_type = {kind: frozenset(vr for vr, var in enumerate(table) if _KINDS[var.type] == kind)
                         for kind in ("Real", "Integer", "Boolean", "String")}
        self._settable = {  # by kind, before and after initialization (then only inputs)
            (kind, after): frozenset(vr for vr, var in enumerate(table) if _KINDS[var.type] == kind and (
                var.causality == "input" or (var.causality == "parameter" and not after)))
            for kind in ("Real", "Integer", "Boolean", "String") for after in (False, True)}
        self._model: Model[Any, Any, Any, Any] | None = None
        self._state: tuple[float, ...] = ()  # the model's State, as its step returns it
        self._time = 0.0
        self._failure: str | None = None
        self._initialized = False
        self._write_outputs(self._default_outputs())
        # Output starts are the outputs at rest with the default parameters (initial="exact").
        self._table = tuple(var._replace(start=self._values[vr]) if var.causality == "output" else var
                            for vr, var in enumerate(table))
        for vr, var in enumerate(self._table):
            self.register_variable(self._scalar(vr, var))

    def _scalar(self, vr: int, var: Variable) -> ScalarVariable:
        values = self._values

        def getter() -> Value:
            return values[vr]

        def setter(value: Value) -> None:
            values[vr] = value

        kind = _TYPES[var.type]
        scalar: ScalarVariable = kind(var.name, causality=_CAUSALITY[var.causality], description=var.description,
                                      getter=getter, setter=setter)
        return scalar

    def _default_outputs(self) -> tuple[float, ...]:
        model = self.make_model(self.parameters())
        outputs: tuple[float, ...] = model.outputs(self.initial_state(model, model.Inputs()))
        return outputs

    def to_xml(self, model_options: Mapping[str, str] | None = None) -> Element:
        """The model description: pythonfmu's, completed by :func:`wcfmi.fmi.description.complete`."""
        options = {"canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true", **(model_options or {})}
        root: Element = super().to_xml(options)
        root.set("generationTool", f"wcfmi {self.version} ({root.get('generationTool')})")
        return complete(root, self._table)

    # --- hooks for subclasses ----------------------------------------------------------------------------

    def make_model(self, params: Parameters) -> Model[Any, Any, Any, Any]:
        """The model for validated parameters (called when initialization ends and on restoring a state)."""
        return self.model(params)

    def initial_state(self, model: Model[Any, Any, Any, Any], inputs: tuple[float, ...]) -> tuple[float, ...]:
        """The model's state when initialization ends, given the inputs set then (default: at rest)."""
        state: tuple[float, ...] = model.initial_state()
        return state

    def parameter_values(self) -> dict[str, Value]:
        """The current parameter values by name, typed as the parameter dataclass expects.

        An Enumeration is given as its item's name (:class:`~wcfmi.errors.ParameterError` listing the items if
        its value is none of theirs).
        """
        result: dict[str, Value] = {}
        for var, value in zip(self._table[: self._n_param], self._values[: self._n_param], strict=True):
            if var.type == "Enumeration":
                value = item_name(var, int(value), f"{self.parameters.__name__}.{var.name}")
            result[var.name] = float(value) if var.type == "Real" else value
        return result

    def value(self, name: str) -> Value:
        """The current value of a variable by name."""
        if name not in self._vr:
            raise UnknownVariableError(f"{type(self).__name__} has no variable {name!r}")
        return self._values[self._vr[name]]

    def item(self, name: str) -> str:
        """The name of the current item of the Enumeration variable ``name`` (an error naming the items)."""
        return item_name(self._table[self._vr[name]], int(self.value(name)), f"{type(self).__name__}.{name}")

    def extra_state(self) -> dict[str, Any]:
        """JSON-able state of a subclass beyond the model state and the variables; none by default."""
        return {}

    def restore_extra_state(self, extra: Mapping[str, Any]) -> None:
        """Restore what :meth:`extra_state` saved."""

    # --- logging -----------------------------------------------------------------------------------------

    def _report(self, status: Fmi2Status, message: str) -> None:
        """Log through the FMI logger; '%' doubled, as the host formats the message like printf (FMI 2.0)."""
        try:
            text = f"{type(self).__name__} '{self.instance_name}': {message}"
            self.log(text.replace("%", "%%"), status)
        except Exception:
            pass

    def _fail(self, where: str, err: BaseException) -> None:
        """Enter the error state and log why as fmi2Error (with the traceback, unless wcfmi raised it on purpose)."""
        self._failure = f"{where}: {type(err).__name__}: {err}"
        detail = ""
        if not isinstance(err, WcfmiError):
            trace = traceback.format_exception(type(err), err, err.__traceback__, limit=-6)
            detail = "\n" + "".join(trace).rstrip()
        self._report(Fmi2Status.error, self._failure + detail)

    # --- FMI entry points: none of them lets an exception escape -----------------------------------------

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        """Record the start time."""
        try:
            self._time = float(start_time)
        except Exception as err:
            self._fail("setup_experiment", err)

    def enter_initialization_mode(self) -> None:
        """Nothing to do: parameters are checked when initialization ends."""

    def exit_initialization_mode(self) -> None:
        """Validate the parameters, build the model and its initial state; an invalid value is an Error."""
        try:
            if self._failure is not None:
                return
            self._start_model(self.parameter_values())
            self._initialized = True
        except Exception as err:
            self._model = None
            self._fail("initialization failed", err)

    def _start_model(self, values: Mapping[str, Value]) -> None:
        params = self.parameters(**values)
        model = self.make_model(params)
        inputs = tuple(float(self._values[i]) for i in self._inputs)
        state = self.initial_state(model, model.Inputs._make(inputs))
        self._model, self._state = model, state
        self._write_outputs(model.outputs(state))

    def _write_outputs(self, outputs: tuple[float, ...]) -> None:
        self._values[self._outputs.start:self._outputs.stop] = outputs

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Step the model by ``step_size`` with the inputs held; False (Discard) on any failure."""
        try:
            if self._failure is not None:
                self._report(Fmi2Status.error, f"step refused at t = {current_time!r} s: the instance is in the "
                             f"error state after {self._failure}; free or reset it")
                return False
            model = self._model
            if model is None:
                self._report(Fmi2Status.error, "step refused: initialization has not ended")
                return False
            inputs = _new_tuple(model.Inputs, self._values[self._inputs.start:self._inputs.stop])
            state, outputs = model.step(self._state, inputs, grid_step(step_size, current_time), current_time)
        except InputError as err:
            self._report(Fmi2Status.discard, f"step from t = {current_time!r} s discarded, state kept: {err}")
            return False
        except Exception as err:
            self._fail(f"exception in the model at t = {current_time!r} s", err)
            return False
        self._state = state
        self._time = current_time + step_size
        self._write_outputs(outputs)
        return True

    # --- a shortcut for an in-process master --------------------------------------------------------------

    @property
    def input_references(self) -> range:
        """Value references of the model's inputs (all Real), in the model's order."""
        return self._inputs

    @property
    def output_references(self) -> range:
        """Value references of the model's outputs, in the model's order."""
        return self._outputs

    def exchange(self, inputs: list[float], current_time: float, step_size: float) -> tuple[bool, list[Value]]:
        """``set_real`` of every input, ``do_step``, then every output: the three FMI calls in one.

        For a master that calls this slave in-process (:mod:`wcfmi.master.pyslave`): ``inputs`` are floats in
        the order of :attr:`input_references`; the outputs come in the order of :attr:`output_references`,
        Boolean ones as the model gives them (0.0 or 1.0). Only the per-call reference checks are skipped.
        """
        self._values[self._inputs.start:self._inputs.stop] = inputs
        return self.do_step(current_time, step_size), self._values[self._outputs.start:self._outputs.stop]

    def terminate(self) -> None:
        """Nothing to release: models hold no resources."""

    def get_real(self, vrs: Sequence[int]) -> list[float]:
        """Real values by value reference (NaN and an Error log for a wrong reference)."""
        try:
            if not self._of_type["Real"].issuperset(vrs):
                self._wrong_type("Real", vrs)
            return list(map(self._values.__getitem__, vrs))  # type: ignore[arg-type]  # Real slots hold floats
        except Exception as err:
            self._fail("get_real", err)
            return [math.nan] * len(vrs)

    def get_integer(self, vrs: Sequence[int]) -> list[int]:
        """Integer values by value reference."""
        try:
            self._check_type("Integer", vrs)
            return [int(self._values[vr]) for vr in vrs]
        except Exception as err:
            self._fail("get_integer", err)
            return [0] * len(vrs)

    def get_boolean(self, vrs: Sequence[int]) -> list[bool]:
        """Boolean values by value reference (a 0/1 output of the model reads as False/True)."""
        try:
            self._check_type("Boolean", vrs)
            return [bool(self._values[vr]) for vr in vrs]
        except Exception as err:
            self._fail("get_boolean", err)
            return [False] * len(vrs)

    def get_string(self, vrs: Sequence[int]) -> list[str]:
        """String values by value reference."""
        try:
            self._check_type("String", vrs)
            return [str(self._values[vr]) for vr in vrs]
        except Exception as err:
            self._fail("get_string", err)
            return [""] * len(vrs)

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        """Set Real inputs or parameters (a NaN input is kept: the next step discards it, naming it)."""
        try:
            if not self._settable["Real", self._initialized].issuperset(vrs):
                self._check_settable("Real", vrs)
            store = self._values
            for vr, value in zip(vrs, values, strict=True):
                store[vr] = float(value)
        except Exception as err:
            self._fail("set_real", err)

    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> None:
        """Set Integer parameters."""
        self._set("Integer", vrs, values, int)

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> None:
        """Set Boolean parameters."""
        self._set("Boolean", vrs, values, bool)

    def set_string(self, vrs: Sequence[int], values: Sequence[str]) -> None:
        """Set String parameters (model selectors, file paths)."""
        self._set("String", vrs, values, str)

    def _set(self, kind: str, vrs: Sequence[int], values: Sequence[Any], cast: Any) -> None:
        try:
            self._check_settable(kind, vrs)
            for vr, value in zip(vrs, values, strict=True):
                self._values[vr] = cast(value)
        except Exception as err:
            self._fail(f"set_{kind.lower()}", err)

    def _check_type(self, kind: str, vrs: Sequence[int]) -> None:
        if not self._of_type[kind].issuperset(vrs):
            self._wrong_type(kind, vrs)

    def _wrong_type(self, kind: str, vrs: Sequence[int]) -> None:
        bad = [f"{vr} ({self._table[vr].name}: {self._kinds[vr]})" if 0 <= vr < len(self._kinds) else
               f"{vr} (no such variable)" for vr in vrs if vr not in self._of_type[kind]]
        raise FmuTypeError(f"value reference(s) {', '.join(bad)} are not of type {kind}")

    def _check_settable(self, kind: str, vrs: Sequence[int]) -> None:
        self._check_type(kind, vrs)
        table = self._table
        for vr in vrs:
            var = table[vr]
            if var.causality == "output":
                raise FmuError(f"variable {var.name} is an output and cannot be set")
            if var.causality == "parameter" and self._initialized:
                raise FmuError(f"parameter {var.name} is fixed: it cannot be set after initialization")

    # --- state: everything that defines the instance, restorable in a fresh instance ---------------------

    def _get_fmu_state(self) -> dict[str, Any]:
        """A snapshot of the instance (model state, time, variables, error state, subclass extras)."""
        try:
            return {"format": STATE_FORMAT, "fmu": type(self).__name__, "version": str(self.version),
                    "values": list(self._values), "state": list(self._state), "time": self._time,
                    "initialized": self._initialized, "failure": self._failure, "extra": self.extra_state()}
        except Exception as err:
            self._fail("get_fmu_state", err)
            return {"error": f"the state could not be saved: {err}"}

    def _set_fmu_state(self, state: Mapping[str, Any]) -> None:
        """Restore a snapshot of :meth:`_get_fmu_state` (possibly of another instance of this FMU)."""
        try:
            self._restore(state)
        except Exception as err:
            self._fail("set_fmu_state", err)

    def _restore(self, state: Mapping[str, Any]) -> None:
        if not isinstance(state, Mapping) or "error" in state:
            reason = state.get("error") if isinstance(state, Mapping) else f"not a state: {state!r}"
            raise FmuError(f"invalid FMU state: {reason}")
        name, version = type(self).__name__, str(self.version)
        if state.get("format") != STATE_FORMAT or state.get("fmu") != name or state.get("version") != version:
            raise FmuError(f"the state is of {state.get('fmu')} {state.get('version')} (format "
                             f"{state.get('format')}), not of {name} {version} (format {STATE_FORMAT})")
        values = list(state["values"])
        if len(values) != len(self._values):
            raise FmuError(f"the state holds {len(values)} variables, this FMU has {len(self._values)}")
        previous = [self._values[vr] for vr in self._config_vrs]
        self._values[:] = values
        self._failure = state["failure"]
        self._time = float(state["time"])
        self.restore_extra_state(state.get("extra", {}))
        if state["initialized"]:
            if self._model is None or [self._values[vr] for vr in self._config_vrs] != previous:
                self._start_model(self.parameter_values())
            model = self._model
            if model is None:  # _start_model sets it or raises: kept explicit for the type checker
                raise FmuError(f"invalid FMU state: {type(self).__name__} has no model to restore it into")
            self._state = model.State._make(float(x) for x in state["state"])
            self._values[:] = values
        else:
            self._model, self._state = None, ()
        self._initialized = bool(state["initialized"])

    @staticmethod
    def _fmu_state_to_bytes(state: Mapping[str, Any]) -> bytes:
        """Serialize a state as UTF-8 JSON (floats as ``repr``: exact; NaN as ``NaN``)."""
        try:
            return json.dumps(state, allow_nan=True, separators=(",", ":")).encode("utf-8")
        except Exception as err:
            return json.dumps({"error": f"the state could not be serialized: {err}"}).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        """Read a serialized state; a malformed one is restored as an error (logged by the instance)."""
        try:
            state = json.loads(bytes(data).decode("utf-8"))
            if not isinstance(state, dict):
                return {"error": "the serialized state is not a JSON object"}
            return state
        except Exception as err:
            return {"error": f"the serialized state could not be read: {err}"}

    def _get_log_queue(self) -> list[Any]:
        log_queue: list[Any] = self.log_queue
        return log_queue


def refresh_package_paths() -> None:
    """Let the embedded wcfmi package import its submodules from every live copy of it on ``sys.path``.

    The package is imported once per process under its version-and-content name; if the folder it was first
    imported from is gone (hosts extract FMUs to temporary folders and delete them on unloading), a submodule
    that a later FMU imports and no FMU before it did would not be found. pythonfmu puts each FMU's
    ``resources`` on ``sys.path`` before it runs the FMU's script, so the search path of every loaded package
    of it becomes the copies found there and those it had, as far as they still exist; the code is the same in
    each, as the name says.
    """
    top = __name__.split(".")[0]
    roots = [Path(entry) / top for entry in sys.path if entry and (Path(entry) / top).is_dir()]
    for name, module in list(sys.modules.items()):
        if name != top and not name.startswith(top + "."):
            continue
        path = getattr(module, "__path__", None)
        if not isinstance(path, list):
            continue
        copies = [str(root.joinpath(*name.split(".")[1:])) for root in roots]
        path[:] = [folder for folder in dict.fromkeys([*copies, *path]) if Path(folder).is_dir()]


def _give_back_namespace_reference(cls: type) -> None:
    """Compensate pythonfmu 0.7.0's class lookup, which releases a reference to the script's namespace.

    On every ``fmi2Instantiate``, the binary's ``findClass`` executes the script's source again in the
    module's namespace, then calls ``Py_DECREF`` on that namespace, a borrowed reference (``PyModule_GetDict``).
    The namespace of a thin script is held by its module alone, so the first instance frees it and the next
    ``fmi2Instantiate`` crashes. The class statement runs in that very execution: taking one reference there
    balances the release (plus one for the import itself, which lives as long as the process anyway).
    """
    module = sys.modules.get(cls.__module__)
    if module is not None:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(vars(module)))
