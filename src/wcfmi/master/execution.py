"""The execution: components, their connections, and the fixed-step loop that steps them.

Every output of every component lives in one vector ``y`` (each component's :attr:`outputs` is a view of
it), followed by the start values of the unconnected inputs. A component's inputs are gathered from ``y``
with one ``numpy.take`` on prepared indices, overridden by the manipulators, then the component steps.

- **Gauss-Seidel** (default): components in :func:`~wcfmi.master.ordering.dependency_order`; each is stepped
  from ``t_k`` to ``t_k+1`` with the outputs at ``t_k+1`` of those before it and at ``t_k`` of those after.
- **Jacobi**: every input from the outputs at ``t_k`` (a copy of ``y`` taken at the start of the step).

Time is ``t_k = t0 + k h`` from the integer counter ``k``. Observers see ``y`` at every point ``k`` before
step ``k`` (so a failing step leaves every point up to its start recorded); the pacer is called after each
step. A component that ends the run (:class:`~wcfmi.errors.Terminated`: FMI's Discard with
``fmi2Terminated``) ends it normally: the observers see one last point at its time, and
:attr:`RunInfo.ended_by` names it.

When every component is a native FMU (:meth:`FmuComponent.native_unit`), the steps run in blocks in C
(:mod:`wcfmi.native.loop`: the same calls in the same order, the same numbers) and the observers see the points
of a block after it, the manipulators are asked ahead for its steps; the loop steps in Python instead when
:attr:`Execution.native_loop` is off, with a manipulator whose values may depend on more than the step and its
time (not ``ahead``), a pacer that waits, or an observer that must be called between steps (``per_step``).

Every FMI type travels in ``y`` as a float (:mod:`wcfmi.master.component`); a String is connected only to
a String, numbers to any number.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import MasterError, StepError, Terminated
from wcfmi.master.component import Component, Split, nonfinite
from wcfmi.master.manipulators import Manipulator
from wcfmi.master.observers import Observer
from wcfmi.master.ordering import dependency_order
from wcfmi.pacing import AsFastAsPossible, Pacer
from wcfmi.results import STRINGS

if TYPE_CHECKING:
    from wcfmi.native.loop import Block

logger = logging.getLogger(__name__)

ALGORITHMS = ("gauss-seidel", "jacobi")
Link = tuple[str, str, str, str]
"""A connection: (source component, output, destination component, input)."""


@dataclass(frozen=True)
class RunInfo:
    """How a run went: steps done, simulated end time and span [s], wall-clock time [s] (misses: the pacer's)."""

    steps: int
    end_time: float
    wall_time: float
    simulated_time: float = 0.0
    ended_by: str | None = None
    """The component that ended the run before its stop time (:class:`~wcfmi.errors.Terminated`), if one did."""

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (initialization included in the wall-clock time)."""
        return self.simulated_time / self.wall_time if self.wall_time > 0 else float("inf")


class Execution:
    """Components connected output → input, stepped at a fixed step.

    Parameters
    ----------
    components
        The components (their order is the tie-breaker of the Gauss-Seidel order).
    connections
        (source, output, destination, input) by names; an input may be driven once.
    step
        Communication step [s].
    start_time
        ``t0`` [s].
    algorithm
        ``"gauss-seidel"`` or ``"jacobi"``.
    order
        The Gauss-Seidel order, if not the dependency order.
    """

    def __init__(self, components: Sequence[Component], connections: Sequence[Link], *, step: float,
                 start_time: float = 0.0, algorithm: str = "gauss-seidel", order: Sequence[str] | None = None) -> None:
        if algorithm not in ALGORITHMS:
            raise MasterError(f"algorithm = {algorithm!r}: must be one of {', '.join(ALGORITHMS)}")
        if not step > 0.0:
            raise MasterError(f"step = {step!r} s: must be > 0")
        self.components = {c.name: c for c in components}
        if len(self.components) != len(components):
            raise MasterError("component names must be unique")
        self.connections = tuple(connections)
        self.step, self.start_time, self.algorithm = float(step), float(start_time), algorithm
        edges = [(src, dst) for src, _, dst, _ in self.connections]
        self.order = tuple(order) if order is not None else dependency_order(list(self.components), edges)
        if sorted(self.order) != sorted(self.components):
            raise MasterError(f"order {self.order} must name every component once: {sorted(self.components)}")
        self._layout()
        self.native_loop = True
        """Run an all-native system in C blocks (module docstring); off: one Python call per FMU and step."""
        self.k = 0
        self._initialized = False
        self.ended: Terminated | None = None

    # --- layout --------------------------------------------------------------------------------------------

    def _layout(self) -> None:
        comps = [self.components[n] for n in self.components]
        self.offsets: dict[str, int] = {}
        position = 0
        for c in comps:
            self.offsets[c.name] = position
            position += len(c.output_names)
        n_out = position
        self.names = tuple(f"{c.name}.{o}" for c in comps for o in c.output_names)
        self.units = tuple(u for c in comps for u in c.output_units)
        self.types = tuple(t for c in comps for t in _types(c, "output"))
        sources: dict[tuple[str, str], int] = {}
        for src, out, dst, inp in self.connections:
            for comp, var, kind in ((src, out, "output"), (dst, inp, "input")):
                names = getattr(self.components.get(comp), f"{kind}_names", None)
                if names is None:
                    raise MasterError(f"connection {src}.{out} -> {dst}.{inp}: no component {comp!r}")
                if var not in names:
                    raise MasterError(f"connection {src}.{out} -> {dst}.{inp}: {comp!r} has no {kind} {var!r}")
            if (dst, inp) in sources:
                raise MasterError(f"input {dst}.{inp} is driven by more than one connection")
            kinds = (_types(self.components[src], "output")[self.components[src].output_names.index(out)],
                     _types(self.components[dst], "input")[self.components[dst].input_names.index(inp)])
            if kinds[0] != kinds[1] and "String" in kinds:  # numbers convert into each other, text does not
                raise MasterError(f"connection {src}.{out} -> {dst}.{inp}: a {kinds[0]} output to a {kinds[1]} input")
            sources[dst, inp] = self.offsets[src] + self.components[src].output_names.index(out)
        constants: list[float] = []
        self._index: dict[str, NDArray[np.intp]] = {}
        for c in comps:
            index = []
            for i, inp in enumerate(c.input_names):
                if (c.name, inp) in sources:
                    index.append(sources[c.name, inp])
                else:
                    index.append(n_out + len(constants))
                    constants.append(float(c.inputs[i]))
            self._index[c.name] = np.array(index, dtype=np.intp)
        self.y = np.zeros(n_out + len(constants))
        self.y[n_out:] = constants
        self.outputs = self.y[:n_out]
        self._previous = self.y.copy()
        for c in comps:
            start = self.offsets[c.name]
            c.outputs = self.y[start:start + len(c.output_names)]

    def input_slot(self, name: str) -> tuple[str, int]:
        """``component.input`` → (component, index of the input); :class:`MasterError` if there is none."""
        comp, _, var = name.partition(".")
        component = self.components.get(comp)
        if component is None or var not in component.input_names:
            known = [f"{c.name}.{i}" for c in self.components.values() for i in c.input_names]
            raise MasterError(f"{name!r} is not an input of the system; inputs are {known}")
        return comp, component.input_names.index(var)

    # --- initialization and stepping -----------------------------------------------------------------------

    def initialize(self, manipulators: Sequence[Manipulator] = ()) -> None:
        """Enter initialization everywhere, propagate start values to the inputs in order, exit in order.

        The manipulators' values at the start time override the inputs before each component exits
        initialization, so that the first point has them (fmpy applies its input there too).
        """
        start: dict[str, list[tuple[int, float | str]]] = {}
        for manipulator, slots in self._bind(manipulators):
            for key, value in manipulator.values(0, self.start_time).items():
                comp, index = slots[key]
                start.setdefault(comp, []).append((index, value))
        for c in self.components.values():
            c.enter_initialization(self.start_time)
        for name in self.order:
            c = self.components[name]
            np.take(self.y, self._index[name], out=c.inputs)
            for i, value in start.get(name, ()):
                c.inputs[i] = STRINGS.code(value) if isinstance(value, str) else value
            c.exit_initialization()
        self.k = 0
        self._initialized = True

    def run(self, stop_time: float, *, observers: Sequence[Observer] = (), manipulators: Sequence[Manipulator] = (),
            pacer: Pacer | None = None, progress: Callable[[int, int], None] | None = None,
            stop: threading.Event | None = None) -> RunInfo:
        """Initialize (if not yet), then step to ``stop_time`` [s] (rounded to a whole number of steps).

        ``stop``, once set (e.g. by a signal handler), ends the run between two steps, the point reached
        recorded; :attr:`RunInfo.steps` then tells where. ``progress`` is called once before the first step.

        Raises
        ------
        StepError
            A component failed or gave a non-finite output; the observers are closed first, with every point
            up to the failed step's start.
        """
        self._check_not_ended()
        steps = round((stop_time - self.start_time) / self.step)
        if steps < 0:
            raise MasterError(f"stop time {stop_time} s is before the start time {self.start_time} s")
        pacer = pacer or AsFastAsPossible()
        overrides = self._bind(manipulators)
        started = time.perf_counter()
        k = first = self.k
        opened: list[Observer] = []
        try:
            for observer in observers:
                observer.start(self.names, self.units, steps, types=self.types)
                opened.append(observer)
            if not self._initialized:
                self.initialize(manipulators)
            self._check_outputs(0, self.start_time)
            pacer.start(self.step)
            if progress is not None:
                progress(self.k, steps)
            k = self._loop(steps, observers, manipulators, overrides, pacer, progress, stop or threading.Event())
        finally:
            wall = time.perf_counter() - started
            for observer in opened:
                observer.close()
        if self.ended is not None:  # a component ended the run at its own time
            end = self.ended.time
            return RunInfo(k, end, wall, end - self.start_time - first * self.step, self.ended.component)
        return RunInfo(k, self.start_time + k * self.step, wall, (k - first) * self.step)

    def _loop(self, steps: int, observers: Sequence[Observer], manipulators: Sequence[Manipulator],
              overrides: list[tuple[Manipulator, dict[str, tuple[str, int]]]], pacer: Pacer,
              progress: Callable[[int, int], None] | None, stop: threading.Event) -> int:
        block = self._native_block(observers, manipulators, pacer)
        if block is not None:
            return self._block_loop(block, steps, observers, overrides, progress, stop)
        h, t0, y, outputs = self.step, self.start_time, self.y, self.outputs
        jacobi = self.algorithm == "jacobi"
        source = self._previous if jacobi else y
        plan = [(self.components[n], self._index[n], n) for n in self.order]
        collect, before = self._collectors()
        take, isfinite, copyto = source.take, np.isfinite, np.copyto  # the method: no numpy dispatch per call
        stopped = stop.is_set
        tick = max(steps // 100, 1)
        k = self.k
        while True:
            t = t0 + k * h
            for observer in observers:
                observer.observe(k, t, outputs)
            if k >= steps or stopped():
                break
            pending: dict[str, list[tuple[int, float | str]]] = {}
            for manipulator, slots in overrides:
                for key, value in manipulator.values(k, t).items():
                    comp, index = slots[key]
                    pending.setdefault(comp, []).append((index, value))
            if jacobi:
                copyto(source, y)
            try:
                for component, gather, name in plan:
                    for early in before.get(name, ()):
                        early()
                    take(gather, out=component.inputs)
                    if pending and name in pending:
                        inputs = component.inputs
                        for i, value in pending[name]:
                            inputs[i] = STRINGS.code(value) if isinstance(value, str) else value
                    component.do_step(t, h)
            except Terminated as end:  # the normal end: its point is the last one
                logger.info("%s", end)
                for late in collect:
                    late()
                self.ended, self.k = end, k + 1
                for observer in observers:
                    observer.observe(k + 1, end.time, outputs, final=True)
                return k + 1
            k += 1
            self.k = k
            pacer.wait()
            for late in collect:  # the split steps' second halves: their round trips were in the wait
                late()
            if not isfinite(outputs.sum()):
                self._check_outputs(k, t)
            if progress is not None and k % tick == 0:
                progress(k, steps)
        return k

    def _collectors(self) -> tuple[list[Callable[[], None]], dict[str, list[Callable[[], None]]]]:
        """The ``collect`` of the components whose step is split in two (:class:`~wcfmi.master.component.Split`).

        All of them, called after the pacer's wait; and by name, those of a component's sources stepped before it
        in the same step, called before it gathers its inputs (it reads what a whole step would have given).
        """
        split = {n: c.collect for n, c in self.components.items() if isinstance(c, Split)}
        rank = {n: i for i, n in enumerate(self.order)}
        before: dict[str, list[Callable[[], None]]] = {}
        for src, _, dst, _ in self.connections:
            if src in split and rank[src] < rank[dst] and split[src] not in before.setdefault(dst, []):
                before[dst].append(split[src])
        return [split[n] for n in self.order if n in split], {n: fs for n, fs in before.items() if fs}

    def _native_block(self, observers: Sequence[Observer], manipulators: Sequence[Manipulator],
                      pacer: Pacer) -> Block | None:
        """The C loop over every component, if they are all native and nothing needs Python between steps."""
        if (not self.native_loop or not all(getattr(m, "ahead", False) for m in manipulators)
                or type(pacer) is not AsFastAsPossible or any(getattr(o, "per_step", False) for o in observers)):
            return None
        units = []
        for name in self.order:
            unit_of = getattr(self.components[name], "native_unit", None)
            unit = unit_of(self.offsets[name]) if unit_of is not None else None
            if unit is None:
                return None
            unit["gather"] = self._index[name].tolist()
            units.append(unit)
        from wcfmi.native.loop import Block, library

        lib = library()
        return None if lib is None else Block(lib, units, self.y, self._previous, len(self.outputs),
                                              self.algorithm == "jacobi")

    def _block_loop(self, block: Block, steps: int, observers: Sequence[Observer],
                    overrides: list[tuple[Manipulator, dict[str, tuple[str, int]]]],
                    progress: Callable[[int, int], None] | None, stop: threading.Event) -> int:
        """:meth:`_loop` in blocks of steps in C; the same points observed, the same errors raised."""
        from wcfmi.native.loop import BLOCK

        h, t0, outputs = self.step, self.start_time, self.outputs
        unit = {name: i for i, name in enumerate(self.order)}
        tick = max(steps // 100, 1)
        k = self.k
        for observer in observers:
            observer.observe(k, t0 + k * h, outputs)
        while k < steps and not stop.is_set():
            n = min(steps - k, BLOCK, tick - k % tick if progress is not None else BLOCK)
            ahead: tuple[list[int], list[int], list[int], list[float]] | None = None
            if overrides:  # the values of the block's steps, in the order _loop applies them
                ahead = ([0], [], [], [])
                for j in range(k, k + n):
                    t = t0 + j * h
                    for manipulator, slots in overrides:
                        for key, value in manipulator.values(j, t).items():
                            comp, index = slots[key]
                            ahead[1].append(unit[comp])
                            ahead[2].append(index)
                            ahead[3].append(STRINGS.code(value) if isinstance(value, str) else value)
                    ahead[0].append(len(ahead[1]))
            done, failed, status, function, nonfinite = block.run(t0, h, k, n, ahead)
            seen = done - nonfinite  # a point with a non-finite output is not observed (as in _loop)
            if seen:
                times: NDArray[np.float64] = t0 + np.arange(k + 1, k + seen + 1, dtype=np.float64) * h
                for observer in observers:
                    _observe_rows(observer, k + 1, times, block.rows[:seen])
            k += done
            self.k = k
            if failed is not None:
                component = self.components[self.order[failed]]
                failure = component.step_failure(t0 + k * h, status, function)  # type: ignore[attr-defined]
                if not isinstance(failure, Terminated):
                    raise failure
                logger.info("%s", failure)
                self.ended, self.k = failure, k + 1
                for observer in observers:
                    observer.observe(k + 1, failure.time, outputs, final=True)
                return k + 1
            if nonfinite:
                self._check_outputs(k, t0 + (k - 1) * h)
            if progress is not None and k % tick == 0:
                progress(k, steps)
        return k

    def _check_not_ended(self) -> None:
        """The component that ended the run takes no further step (FMI: only terminate and free it)."""
        if self.ended is not None:
            raise MasterError(f"{self.ended}: the run cannot go on; open the system again")

    def _bind(self, manipulators: Sequence[Manipulator]) -> list[tuple[Manipulator, dict[str, tuple[str, int]]]]:
        return [(m, {name: self.input_slot(name) for name in m.names()}) for m in manipulators]

    def _check_outputs(self, k: int, t: float) -> None:
        """Raise a StepError naming the first non-finite output (``t``: start of the step that made it)."""
        name = nonfinite(self.names, self.outputs.tolist())
        if name is not None:
            comp, _, var = name.partition(".")
            raise StepError(comp, var, t, "non-finite", f"output {var} = {self.outputs[self.names.index(name)]!r}")

    def close(self) -> None:
        """Close every component (idempotent)."""
        for c in self.components.values():
            try:
                c.close()
            except Exception as err:  # closing must reach every component
                logger.warning("closing %s: %s", c.name, err)

    def __enter__(self) -> Execution:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _observe_rows(observer: Observer, k: int, times: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
    """Points ``k, k + 1, ...`` at ``times`` (one row of outputs each): in one call if the observer takes blocks."""
    block = getattr(observer, "observe_block", None)
    if block is not None:
        block(k, times, rows)
        return
    for i, t in enumerate(times.tolist()):
        observer.observe(k + i, t, rows[i])


def _types(component: Component, kind: str) -> tuple[str, ...]:
    """The FMI types of a component's inputs or outputs (all Real for a component that does not give them)."""
    names: tuple[str, ...] = getattr(component, f"{kind}_names")
    return tuple(getattr(component, f"{kind}_types", ("Real",) * len(names)))
