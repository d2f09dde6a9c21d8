"""The coupling algorithms: how one call steps every component of an execution (libcosim's ``algorithm``).

An algorithm advances the components from point ``k`` by up to ``n`` communication steps (at most its
:attr:`~Algorithm.block`) and says how far it got; :meth:`wcfmi.master.execution.Execution.run` is the one loop
around it (observers, manipulators, pacing, progress, the end of the run). Each reads the components' inputs
from the execution's vector ``y`` through its prepared indices and lets the components write their outputs
into it:

- :class:`GaussSeidel`: the components in the execution's order, each from the outputs at ``t_k+1`` of those
  before it and at ``t_k`` of those after;
- :class:`Jacobi`: every input from the outputs at ``t_k`` (a copy of ``y`` taken before the step);
- :class:`NativeBlock`: either of them in C, blocks of steps of native FMUs (:mod:`wcfmi.native.loop`: the same
  calls in the same order, the same numbers).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import StepError, Terminated
from wcfmi.master.component import Component, NativeUnit, Split
from wcfmi.native.loop import BLOCK, Block
from wcfmi.pacing import Pacer

Override = tuple[int, int, float]
"""An input a manipulator sets in a step, after the connections: (component's place in the order, input, value)."""

Advanced = tuple[int, NDArray[np.float64], StepError | Terminated | None]
"""What a call did: the steps done, the outputs after each of them that are all finite (one row each; fewer rows
than steps: the last step done left an output non-finite), and how the next step ended, if it did not complete:
a component ended the run (:class:`~wcfmi.errors.Terminated`), or failed in C (the error for the execution to
raise once it has seen the points before it; a Python step raises its StepError itself)."""


class Algorithm(Protocol):
    """Steps every component of an execution (module docstring)."""

    name: str
    """``gauss-seidel`` or ``jacobi``, as the system's DefaultExperiment names it."""
    block: int
    """The most steps one call takes (1: the execution sees every point between two calls)."""

    def advance(self, k: int, n: int, overrides: Sequence[Sequence[Override]]) -> Advanced:
        """Steps ``k .. k + n - 1`` with each step's ``overrides`` (none given: none)."""


class GaussSeidel:
    """Each component in order, from the outputs at ``t_k+1`` of those before it and at ``t_k`` of those after.

    ``components`` in the order they step, each with the indices of its inputs in ``y`` (whose first ``n_out``
    values are the outputs). ``pacer`` waits after each step. A component whose step is split in two
    (:class:`~wcfmi.master.component.Split`, the CAN drive) is collected after the wait, and before a component
    stepped after it in the same step gathers inputs from it (``collect`` by place in the order).
    """

    name = "gauss-seidel"
    block = 1

    def __init__(self, components: Sequence[tuple[Component, NDArray[np.intp]]], y: NDArray[np.float64],
                 n_out: int, step: float, start_time: float, pacer: Pacer,
                 collect: Sequence[Sequence[Callable[[], None]]] = ()) -> None:
        early = list(collect) or [()] * len(components)
        self._plan = [(i, component, gather, early[i]) for i, (component, gather) in enumerate(components)]
        self._collect = [c.collect for c, _ in components if isinstance(c, Split)]
        self._y, self._h, self._t0, self._wait = y, step, start_time, pacer.wait
        self._source = y
        self._outputs = y[:n_out]
        self._row = y[np.newaxis, :n_out]  # the one row a step gives: a view of the outputs
        self._none = y[:0, np.newaxis]

    def advance(self, k: int, n: int, overrides: Sequence[Sequence[Override]]) -> Advanced:
        """One step from ``k`` (``n`` is 1), then the pacer's wait."""
        t, h = self._t0 + k * self._h, self._h
        take = self._source.take
        pending = overrides[0] if overrides else ()
        try:
            for i, component, gather, early in self._plan:
                for collect in early:
                    collect()
                take(gather, out=component.inputs)
                for unit, index, value in pending:
                    if unit == i:
                        component.inputs[index] = value
                component.do_step(t, h)
        except Terminated as end:  # the normal end: its point is the last one
            for collect in self._collect:
                collect()
            return 0, self._none, end
        self._wait()
        for collect in self._collect:  # the split steps' second halves: their round trips were in the wait
            collect()
        return 1, self._row if math.isfinite(self._outputs.sum()) else self._none, None


class Jacobi(GaussSeidel):
    """Every input from the outputs at ``t_k``: a copy of ``y`` taken before each step (``previous``)."""

    name = "jacobi"

    def __init__(self, components: Sequence[tuple[Component, NDArray[np.intp]]], y: NDArray[np.float64],
                 n_out: int, step: float, start_time: float, pacer: Pacer, previous: NDArray[np.float64]) -> None:
        super().__init__(components, y, n_out, step, start_time, pacer)  # every input from t_k: none collected early
        self._source = previous

    def advance(self, k: int, n: int, overrides: Sequence[Sequence[Override]]) -> Advanced:
        """One step from ``k``, every input from the outputs at ``t_k``."""
        np.copyto(self._source, self._y)
        return super().advance(k, n, overrides)


class NativeBlock:
    """Gauss-Seidel or Jacobi in C over native FMUs (:class:`wcfmi.native.loop.Block`), up to :data:`BLOCK` steps."""

    block = BLOCK

    def __init__(self, block: Block, units: Sequence[NativeUnit], name: str, step: float, start_time: float) -> None:
        self._run, self._units, self.name = block.run, list(units), name
        self._rows, self._h, self._t0 = block.rows, step, start_time

    def advance(self, k: int, n: int, overrides: Sequence[Sequence[Override]]) -> Advanced:
        """Steps ``k .. k + n - 1`` in one call of the C loop."""
        ahead: tuple[list[int], list[int], list[int], list[float]] | None = None
        if overrides:  # by step, flattened as the C loop takes them
            ahead = ([0], [], [], [])
            for step in overrides:
                for unit, index, value in step:
                    ahead[1].append(unit)
                    ahead[2].append(index)
                    ahead[3].append(value)
                ahead[0].append(len(ahead[1]))
        done, failed, status, function, nonfinite = self._run(self._t0, self._h, k, n, ahead)
        rows = self._rows[:done - nonfinite]  # a point with a non-finite output is not observed
        if failed is None:
            return done, rows, None
        return done, rows, self._units[failed].failure(self._t0 + (k + done) * self._h, status, function)
