"""The stepping contract every wcfmi model follows, and the parameter declarations they share.

A model is bound to a frozen dataclass of parameters (validated on construction). Its step is a pure map::

    state, outputs = model.step(state, inputs, h, t)

with ``state``, ``inputs`` and ``outputs`` small ``NamedTuple`` s, inputs held constant over ``[t, t + h)``
(zero-order hold, as a co-simulation master gives them) and ``t`` [s] the communication point the master gives.
Most models do not depend on time and implement :meth:`Model.advance` ``(state, inputs, h)``; the time-driven ones
(pushes, recordings) implement :meth:`Model.advance_at` ``(state, inputs, t, h)`` and decide their switches on
the master's ``t`` (:data:`EVENT_TOLERANCE`), so masters whose times differ by rounding switch on the same step.
FMUs are thin wrappers of that call (their doStep takes the step on the nanosecond grid, :func:`grid_step`);
:meth:`Model.simulate` runs it over time series. Every signal and parameter is declared once, with its unit (from
:mod:`wcfmi.units`) and a description (:func:`signal`, :func:`param`), so that FMU variables can be generated
from the same table.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar, Generic, NamedTuple, TypeVar

import numpy as np
from numpy.typing import ArrayLike

try:
    from mypy_extensions import mypyc_attr
except ImportError:  # a pure-Python copy (as inside an FMU) needs no compiler hints
    def mypyc_attr(*_args: object, **_kwargs: object) -> Any:  # type: ignore[misc]
        """Stand-in of mypy_extensions.mypyc_attr: leaves the class as it is."""
        return lambda cls: cls

from wcfmi.errors import DefinitionError, InputError, ParameterError
from wcfmi.results import Result
from wcfmi.units import check_unit

EVENT_TOLERANCE = 1e-6
"""Fraction of a step [1] by which a step's end may fall short of an event time and still reach it: an event at
t_e fires on the step whose end t + h >= t_e − 1e-6 h, whether a master computes t as k h or adds h repeatedly."""


STEP_GRID_TOLERANCE = 1e-9
"""Fraction of a step [1] within which a communication step is taken as its whole number of nanoseconds."""

DOUBLE_EPSILON = 2.220446049250313e-16
"""Spacing of doubles relative to their magnitude [1] (2⁻⁵²): one addition rounds by at most half of it."""


def grid_step(h: float, t: float = 0.0) -> float:
    """The step h [s] from t [s], as its whole number of nanoseconds when only rounding keeps it off it.

    SSP and libcosim count steps in nanoseconds, and libcosim passes t_(k+1) − t_k in double, which carries one
    rounding of t: within 1e-9 h of the grid (up to t = 4.5e6 h). A master that sums its time step by step and
    clips its last step to land on the stop time (OMSimulator: h = 1e-3 − 1.46e-12 s after 20 s of 1 ms steps)
    carries one rounding per step, at most n ε (t + h) with n = (t + h) / h steps (at most 1e-6 h, as events):
    the step is taken on the grid within the larger of the two. On the grid every master's step has the same
    bits (FMUs apply this at doStep); a step no rounding explains (a stop time off the grid) is kept as given.

    Examples
    --------
    >>> grid_step(0.010000000000000009 - 0.009000000000000008), grid_step(1.0e-3 + 1e-10)
    (0.001, 0.0010000001)
    >>> grid_step(1e-3 - 1.46e-12, t=19.999), grid_step(1e-3 - 1.46e-12, t=1.0)
    (0.001, 0.00099999999854)
    """
    if not h > 0.0:  # refused by the step itself, with its message
        return h
    grid = round(h * 1e9) / 1e9
    summed = (t + h) * (t + h) / h * DOUBLE_EPSILON
    return grid if abs(h - grid) <= max(STEP_GRID_TOLERANCE * h, min(EVENT_TOLERANCE * h, summed)) else h


def step_end(t: float, h: float) -> float:
    """The end t + h [s] of the step a master gives from ``t`` [s], on the step's grid when near it.

    Taken on the grid n h when within EVENT_TOLERANCE h of it, the grid counted in whole nanoseconds
    (n round(h 1e9) / 1e9, libcosim's clock): k h, a running sum of h and integer nanoseconds then give the same
    bits, whatever the last bits of h.

    Examples
    --------
    >>> step_end(0.001, 1e-3) == step_end(0.001 - 1e-14, 1e-3 + 2e-19) == 0.002, step_end(0.0005, 1e-3)
    (True, 0.0015)
    """
    end = t + h
    grid = round(end / h) * round(h * 1e9) / 1e9
    return grid if abs(end - grid) <= EVENT_TOLERANCE * h else end


def _nonfinite(values: tuple[float, ...]) -> bool:
    """Whether any of ``values`` is NaN or infinite: their sum then is.

    isnan and isinf compile to plain C under mypyc, where isfinite would be a Python call.
    """
    total: float = sum(values)
    return math.isnan(total) or math.isinf(total)


class Signal(NamedTuple):
    """One input or output of a model: name, unit and a one-line description."""

    name: str
    unit: str
    description: str


@mypyc_attr(native_class=False)
class _Declared(float):
    """A field default that carries its unit and description until :func:`signals` reads them."""

    unit: str
    description: str


def signal(default: float, unit: str, description: str) -> Any:
    """Declare a field of a model's ``Inputs`` or ``Outputs`` NamedTuple with its default, unit and description.

    Write ``M_L: float = signal(0.0, "N.m", "hand moment ...")``: the one declaration of that signal.
    :func:`signals` reads the table back once, when the model class is defined, and leaves plain float
    defaults. (The unit rides on the default because mypyc drops ``Annotated`` metadata from NamedTuple
    fields; typed ``Any`` so that mypyc keeps the object instead of unboxing it to a C double.)
    """
    value = _Declared(default)
    value.unit, value.description = check_unit(unit), description
    return value


_TABLES: dict[type[Any], tuple[Signal, ...]] = {}


def signals(tuple_type: type[Any]) -> tuple[Signal, ...]:
    """The signal table of a NamedTuple whose fields are declared with :func:`signal` (read once, cached).

    Raises :class:`~wcfmi.errors.DefinitionError` naming the field that lacks a declaration.
    """
    if tuple_type in _TABLES:
        return _TABLES[tuple_type]
    defaults: dict[str, Any] = tuple_type._field_defaults
    table = []
    for name in tuple_type._fields:
        declared = defaults.get(name)
        if not isinstance(declared, _Declared):
            raise DefinitionError(f"{tuple_type.__name__}.{name}: declare it as "
                            f"{name}: float = signal(default, unit, description)")
        table.append(Signal(name, declared.unit, declared.description))
    plain = {name: float(value) for name, value in defaults.items()}
    tuple_type._field_defaults = plain
    tuple_type.__new__.__defaults__ = tuple(plain.values())
    _TABLES[tuple_type] = result = tuple(table)
    return result


def param(
    default: Any,
    unit: str,
    description: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """Declare a parameter field with its unit, description and admissible range."""
    meta = {"unit": check_unit(unit), "description": description,
            "gt": gt, "ge": ge, "lt": lt, "le": le, "choices": choices}
    return dataclasses.field(default=default, metadata=meta)


def _range_text(meta: Mapping[str, Any]) -> str:
    parts = [f"{op} {meta[key]:g}" for key, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
             if meta[key] is not None]
    return " and ".join(parts)


@mypyc_attr(native_class=False)
class Validated(type):
    """Metaclass of the classes that validate their fields in ``__post_init__`` (parameters, tables).

    It changes nothing at run time. It keeps them ordinary Python classes where mypyc compiles their module
    (mypyc makes native classes only of plain metaclasses), so that a value of the wrong type reaches the
    validation, a :class:`ParameterError` naming the field, value and unit, instead of failing the compiled
    constructor's type check with a bare ``TypeError``. They are built once per model, off the hot path.
    """


@dataclasses.dataclass(frozen=True)
class Parameters(metaclass=Validated):
    """Base of every parameter dataclass: checks each field against its declared range on construction."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            meta, value = f.metadata, getattr(self, f.name)
            where = f"{type(self).__name__}.{f.name}"
            if meta.get("choices") is not None:
                if value not in meta["choices"]:
                    raise ParameterError(f"{where} = {value!r}: must be one of {', '.join(meta['choices'])}"
                                         f" ({meta['description']})")
                continue
            unit = meta.get("unit", "1")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterError(f"{where} = {value!r} {unit}: must be a finite number ({meta['description']})")
            if f.type in ("int", int) and not isinstance(value, int):
                if not float(value).is_integer():
                    raise ParameterError(f"{where} = {value!r} {unit}: must be an integer ({meta['description']})")
                object.__setattr__(self, f.name, int(value))  # 1.0 from a parameter file means 1
            ok = ((meta["gt"] is None or value > meta["gt"]) and (meta["ge"] is None or value >= meta["ge"])
                  and (meta["lt"] is None or value < meta["lt"]) and (meta["le"] is None or value <= meta["le"]))
            if not ok:
                raise ParameterError(f"{where} = {value!r} {unit}: must be {_range_text(meta)}"
                                     f" ({meta['description']})")
        self.check()

    def check(self) -> None:
        """Cross-field checks of a subclass (raise :class:`ParameterError`); none by default."""

    def replace(self, **changes: Any) -> Any:
        """A copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)


P = TypeVar("P", bound=Parameters)
S = TypeVar("S", bound=tuple[Any, ...])
U = TypeVar("U", bound=tuple[Any, ...])
Y = TypeVar("Y", bound=tuple[Any, ...])


@mypyc_attr(allow_interpreted_subclasses=True)
class Model(ABC, Generic[P, S, U, Y]):
    """A model bound to its parameters: ``step(state, inputs, h, t) -> (state, outputs)``.

    Subclasses set ``State``, ``Inputs`` and ``Outputs`` (NamedTuple classes with defaults; the fields of
    ``Inputs`` and ``Outputs`` declared with :func:`signal`) and implement :meth:`advance` (the physics of one
    step, inputs already checked) or, if the step depends on time, :meth:`advance_at`, and :meth:`outputs`. The
    signal tables ``INPUTS`` and ``OUTPUTS`` (tuples of :class:`Signal`, in field order) are derived from them
    when the class is defined.
    """

    State: ClassVar[type[Any]]
    Inputs: ClassVar[type[Any]]
    Outputs: ClassVar[type[Any]]
    INPUTS: ClassVar[tuple[Signal, ...]]
    OUTPUTS: ClassVar[tuple[Signal, ...]]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if getattr(cls, "__abstractmethods__", None):
            return
        if cls.advance is Model.advance and cls.advance_at is Model.advance_at:
            raise DefinitionError(f"{cls.__name__}: implement advance(state, inputs, h) or "
                                  "advance_at(state, inputs, t, h)")
        cls.INPUTS, cls.OUTPUTS = signals(cls.Inputs), signals(cls.Outputs)

    def __init__(self, params: P) -> None:
        self.params = params

    def initial_state(self, **values: float) -> S:
        """The initial state (at rest, unless a model's parameters set it), with any field overridden by keyword."""
        fields: tuple[str, ...] = self.State._fields
        unknown = set(values) - set(fields)
        if unknown:
            raise InputError(f"{type(self).__name__}: unknown state field(s) {sorted(unknown)}; "
                             f"expected some of {fields}")
        state: S = self.State(**{k: float(v) for k, v in values.items()})
        for name, value in zip(fields, state, strict=True):
            if not math.isfinite(value):
                raise InputError(f"{type(self).__name__}: initial {name} = {value!r} must be finite")
        return state

    def step(self, state: S, inputs: U | tuple[float, ...], h: float, t: float = 0.0) -> tuple[S, Y]:
        """Advance ``state`` from time ``t`` [s] by ``h`` [s] with ``inputs`` held; return the new state and outputs.

        ``inputs`` is an ``Inputs`` or any tuple in the order of ``INPUTS`` (a plain tuple is cheaper in a
        hot loop). ``t`` is the communication point a master gives (only time-driven models read it).
        """
        if not h > 0.0 or math.isinf(h):
            raise InputError(f"{type(self).__name__}: step h = {h!r} s must be finite and > 0 "
                             "(time cannot go backwards or stand still)")
        if _nonfinite(inputs):
            self._raise_bad_input(inputs)
        new = self.advance_at(state, inputs, t, h)  # type: ignore[arg-type]  # any tuple in INPUTS order
        if _nonfinite(new):
            raise InputError(f"{type(self).__name__}: state became non-finite ({new}) after a step of {h} s "
                             f"with inputs {inputs}; inputs or step are far outside the model's range")
        return new, self.outputs(new)

    def _raise_bad_input(self, inputs: tuple[float, ...]) -> None:
        for signal, value in zip(self.INPUTS, inputs, strict=True):
            if not math.isfinite(value):
                raise InputError(f"{type(self).__name__}: input {signal.name} = {value!r} {signal.unit} "
                                 f"must be finite ({signal.description})")

    def advance(self, state: S, inputs: U, h: float) -> S:
        """The physics of one step (inputs and step already checked), in a model that does not depend on time."""
        raise DefinitionError(f"{type(self).__name__}: its step depends on time; call advance_at(state, inputs, t, h)")

    def advance_at(self, state: S, inputs: U, t: float, h: float) -> S:
        """The physics of the step from ``t`` [s] to ``t + h``: :meth:`advance` unless the model reads the time."""
        return self.advance(state, inputs, h)

    @abstractmethod
    def outputs(self, state: S) -> Y:
        """Outputs of ``state``."""

    def simulate(self, t: ArrayLike, state0: S | None = None, **series: ArrayLike) -> Result:
        """Simulate over the time vector ``t`` [s] with inputs given as series (or constants) by name.

        Input ``k`` is held over ``[t[k], t[k+1])``. Row ``k`` of the result holds the outputs at ``t[k]``
        (row 0: those of ``state0``). Units are those of ``OUTPUTS``. If a step fails, the
        :class:`~wcfmi.errors.InputError` names the time and carries the rows computed so far as
        ``err.result``.
        """
        time = np.asarray(t, dtype=np.float64)
        if time.ndim != 1 or len(time) < 1 or not np.all(np.isfinite(time)):
            raise InputError(f"{type(self).__name__}.simulate: t must be a 1-D array of finite times [s]")
        steps = np.diff(time)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise InputError(f"{type(self).__name__}.simulate: time goes backwards or stands still at "
                             f"index {k + 1}: t = {time[k]!r} s then {time[k + 1]!r} s")
        unknown = set(series) - set(self.Inputs._fields)
        if unknown:
            raise InputError(f"{type(self).__name__}.simulate: unknown input(s) {sorted(unknown)}; "
                             f"inputs are {self.Inputs._fields}")
        defaults = self.Inputs()
        columns = []
        for name, default in zip(self.Inputs._fields, defaults, strict=True):
            column = np.broadcast_to(np.asarray(series.get(name, default), dtype=np.float64), time.shape)
            columns.append(column.tolist())
        rows_in = list(zip(*columns, strict=True))
        state = self.initial_state() if state0 is None else state0
        rows = [self.outputs(state)]
        step, make_inputs, starts = self.step, self.Inputs, time.tolist()
        try:
            for k, h in enumerate(steps.tolist()):
                state, y = step(state, make_inputs(*rows_in[k]), h, starts[k])
                rows.append(y)
        except InputError as err:
            partial = self._result(time[: len(rows)], rows)
            wrapped = InputError(f"{err} (at t = {time[len(rows) - 1]:.9g} s)")
            wrapped.result = partial  # type: ignore[attr-defined]
            raise wrapped from err
        return self._result(time, rows)

    def _result(self, time: ArrayLike, rows: list[Y]) -> Result:
        return Result.from_rows(np.asarray(time), [s.name for s in self.OUTPUTS], rows,
                                [s.unit for s in self.OUTPUTS], [s.description for s in self.OUTPUTS])
