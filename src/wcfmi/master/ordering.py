"""The Gauss-Seidel order of the components: dependency order, with the feedback loops broken deterministically.

Components are taken one at a time. A component whose every source is already taken comes next (the
earliest in the system's element order first). When none is (a loop), the next one is the component with the
fewest distinct sources not yet taken, the earliest in element order among equals: its inputs from those
sources are then one step old, the loop's delay. For the ergometer this gives :data:`wcfmi.ergometer.ORDER`
(user, biofeedback, chair, caster, compensator, plant): the plant → user, plant → biofeedback and
caster → chair connections carry the delays, as in the direct-wired reference.

A component that has no inputs (a table source: the Scenario FMU of a packed scenario, :mod:`wcfmi.native.scenario`)
steps last, after every other: the inputs it drives then read its outputs at ``t_k``, as under Jacobi and as a
scenario's manipulator sets them, not its value at ``t_k+1`` a step ahead.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence


def dependency_order(names: Sequence[str], edges: Iterable[tuple[str, str]], last: Iterable[str] = ()
                     ) -> tuple[str, ...]:
    """Order ``names`` so that each follows its sources wherever the loops allow, ``last`` after all (module docstring).

    Parameters
    ----------
    names
        The components in the system's element order (the tie-breaker).
    edges
        (source, destination) pairs, one per connection (duplicates and self-loops are ignored).
    last
        The components that have no inputs, stepped after all others in their element order.

    Examples
    --------
    >>> dependency_order(["a", "b", "c"], [("a", "b"), ("b", "c"), ("c", "a")])
    ('a', 'b', 'c')
    >>> dependency_order(["c", "b", "a"], [("a", "b"), ("b", "c")])
    ('a', 'b', 'c')
    >>> dependency_order(["table", "a", "b"], [("table", "a"), ("a", "b")], last=["table"])
    ('a', 'b', 'table')
    """
    held = [name for name in names if name in set(last)]
    sources: dict[str, set[str]] = {name: set() for name in names if name not in held}
    for src, dst in edges:
        if src != dst and src in sources and dst in sources:
            sources[dst].add(src)
    taken: list[str] = []
    left = [name for name in names if name not in held]
    while left:
        ready = [n for n in left if sources[n] <= set(taken)]
        chosen = ready[0] if ready else min(left, key=lambda n: (len(sources[n] - set(taken)), left.index(n)))
        taken.append(chosen)
        left.remove(chosen)
    return (*taken, *held)


def delayed(order: Sequence[str], edges: Iterable[tuple[str, str]]) -> list[tuple[str, str]]:
    """The (source, destination) pairs whose destination is stepped before the source (one step delay)."""
    rank = {name: i for i, name in enumerate(order)}
    return sorted({(s, d) for s, d in edges if s in rank and d in rank and rank[s] >= rank[d]})
