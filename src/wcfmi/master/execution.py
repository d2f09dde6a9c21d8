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
a String, a Binary to a Binary, numbers to any number (FMI 2.0 and 3.0 alike: the conversions are
:mod:`wcfmi.master.fmi3`'s).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import MasterError, StepError, Terminated
from wcfmi.master.algorithms import Algorithm, GaussSeidel, Jacobi, NativeBlock, Override
from wcfmi.master.component import Component, Split, nonfinite
from wcfmi.master.manipulators import Manipulator
from wcfmi.master.observers import Observer, offloaded
from wcfmi.master.ordering import dependency_order
from wcfmi.native.loop import Block, library
from wcfmi.pacing import AsFastAsPossible, Pacer
from wcfmi.results import STRINGS, TEXT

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
    end_flag: str | None = None
    """What in its FMI calls said so (:attr:`wcfmi.errors.Terminated.flag`)."""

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
        self.order = tuple(order) if order is not None else dependency_order(
            list(self.components), edges, last=[c.name for c in components if not c.input_names])
        if sorted(self.order) != sorted(self.components):
            raise MasterError(f"order {self.order} must name every component once: {sorted(self.components)}")
        self._layout()
        self._place = {name: i for i, name in enumerate(self.order)}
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
        self.types = tuple(t for c in comps for t in c.output_types)
        sources: dict[tuple[str, str], int] = {}
        for src, out, dst, inp in self.connections:
            for comp, var, kind in ((src, out, "output"), (dst, inp, "input")):
                component = self.components.get(comp)
                if component is None:
                    raise MasterError(f"connection {src}.{out} -> {dst}.{inp}: no component {comp!r}")
                names = component.output_names if kind == "output" else component.input_names
                if var not in names:
                    raise MasterError(f"connection {src}.{out} -> {dst}.{inp}: {comp!r} has no {kind} {var!r}")
            if (dst, inp) in sources:
                raise MasterError(f"input {dst}.{inp} is driven by more than one connection")
            kinds = (self.components[src].output_types[self.components[src].output_names.index(out)],
                     self.components[dst].input_types[self.components[dst].input_names.index(inp)])
            if kinds[0] != kinds[1] and TEXT & set(kinds):  # numbers convert into each other, text does not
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
        if type(pacer) is not AsFastAsPossible:  # heavy observers off a paced cycle's thread
            observers = offloaded(observers)
        overrides = self._bind(manipulators)
        started = time.perf_counter()
        k = first = self.k
        opened: list[Observer] = []
        try:
            for observer in observers:
                observer.start(self.names, self.units, steps, types=self.types)
                opened.append(observer)
            pacer.prepare()  # the slow part before a drive is enabled: no gap between its enable and the first step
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
            return RunInfo(k, end, wall, end - self.start_time - first * self.step, self.ended.component,
                           self.ended.flag)
        return RunInfo(k, self.start_time + k * self.step, wall, (k - first) * self.step)

    def _loop(self, steps: int, observers: Sequence[Observer], manipulators: Sequence[Manipulator],
              overrides: list[tuple[Manipulator, dict[str, tuple[str, int]]]], pacer: Pacer,
              progress: Callable[[int, int], None] | None, stop: threading.Event) -> int:
        """The one stepping loop: the algorithm advances, the observers see each point it reaches."""
        algorithm = self._algorithm(observers, manipulators, pacer)
        h, t0, outputs = self.step, self.start_time, self.outputs
        stopped = stop.is_set
        tick = max(steps // 100, 1)
        most = algorithm.block
        k = self.k
        for observer in observers:
            observer.observe(k, t0 + k * h, outputs)
        while k < steps and not stopped():
            n = min(steps - k, most, tick - k % tick if progress is not None else most)
            done, rows, end = algorithm.advance(k, n, self._ahead(overrides, k, n) if overrides else ())
            if len(rows) == 1:
                for observer in observers:
                    observer.observe(k + 1, t0 + (k + 1) * h, rows[0])
            elif len(rows):
                times: NDArray[np.float64] = t0 + np.arange(k + 1, k + len(rows) + 1, dtype=np.float64) * h
                for observer in observers:
                    observer.observe_block(k + 1, times, rows)
            k += done
            self.k = k
            if isinstance(end, Terminated):  # the normal end: its point is the last one
                if end.step_end:  # at the end of its step: the master's time for it, t0 + (k + 1) h
                    end = Terminated(end.component, t0 + (k + 1) * h, end.detail, step_end=True, flag=end.flag)
                logger.info("%s", end)
                self.ended, self.k = end, k + 1
                for observer in observers:
                    observer.observe(k + 1, end.time, outputs, final=True)
                return k + 1
            if end is not None:  # a failure in C, once the points before it are seen
                raise end
            if len(rows) < done:  # the last step left an output non-finite
                self._check_outputs(k, t0 + (k - 1) * h)
            if progress is not None and k % tick == 0:
                progress(k, steps)
        return k

    def _algorithm(self, observers: Sequence[Observer], manipulators: Sequence[Manipulator],
                   pacer: Pacer) -> Algorithm:
        """How the run steps: in C if every component is native and nothing needs Python between steps."""
        components = [(self.components[n], self._index[n]) for n in self.order]
        n_out = len(self.outputs)
        if (self.native_loop and all(m.ahead for m in manipulators) and type(pacer) is AsFastAsPossible
                and not any(o.per_step for o in observers)):
            units = [c.native_unit(self.offsets[c.name]) for c, _ in components]
            lib = library() if all(u is not None for u in units) else None
            if lib is not None:
                native = [u for u in units if u is not None]
                block = Block(lib, [{**u.calls, "gather": gather.tolist()} for u, (_, gather) in zip(
                    native, components, strict=True)], self.y, self._previous, n_out, self.algorithm == "jacobi")
                return NativeBlock(block, native, self.algorithm, self.step, self.start_time)
        if self.algorithm == "jacobi":
            return Jacobi(components, self.y, n_out, self.step, self.start_time, pacer, self._previous)
        return GaussSeidel(components, self.y, n_out, self.step, self.start_time, pacer, self._collect_early())

    def _collect_early(self) -> list[list[Callable[[], None]]]:
        """By place in the order: the ``collect`` of the split components that are its sources and step before it.

        Called before it gathers its inputs (:class:`~wcfmi.master.component.Split`): it reads what a whole step
        would have given.
        """
        split = {n: c.collect for n, c in self.components.items() if isinstance(c, Split)}
        before: list[list[Callable[[], None]]] = [[] for _ in self.order]
        for src, _, dst, _ in self.connections:
            if src in split and self._place[src] < self._place[dst] and split[src] not in before[self._place[dst]]:
                before[self._place[dst]].append(split[src])
        return before

    def _ahead(self, overrides: list[tuple[Manipulator, dict[str, tuple[str, int]]]], k: int,
               n: int) -> list[list[Override]]:
        """The manipulators' values for steps ``k .. k + n - 1``, by step, in the order they apply."""
        h, t0, place, code = self.step, self.start_time, self._place, STRINGS.code
        ahead = []
        for j in range(k, k + n):
            step: list[Override] = []
            for manipulator, slots in overrides:
                for key, value in manipulator.values(j, t0 + j * h).items():
                    comp, index = slots[key]
                    step.append((place[comp], index, code(value) if isinstance(value, str) else value))
            ahead.append(step)
        return ahead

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
