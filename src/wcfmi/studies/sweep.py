"""The sweep engine: independent runs, in this process or on a Dask cluster, gathered into one table.

A sweep is a picklable function ``fn(params) -> outputs`` (a module-level function, or a
:func:`functools.partial` of one) and a list of parameter dicts, one per run. :func:`sweep` calls ``fn`` on
each, in this process (``client=None``: the oracle) or through a ``dask.distributed`` client (a
:class:`~distributed.LocalCluster` of processes, or an existing scheduler; :func:`open_client` makes either),
the same code either way, and returns a :class:`pandas.DataFrame`: a row per run in the order given, its
parameters, its outputs and ``error`` (empty when it ran; ``"ZeroDivisionError: ..."`` when it raised, its
outputs then NaN, the other runs unaffected).

Reproducible: the table depends only on ``fn``, the runs and ``seed``, never on the number of workers or
the order in which runs finish. With a ``seed`` every run gets its own ``seed`` parameter, an integer drawn
from ``numpy.random.SeedSequence(seed, spawn_key=(i,))`` for run i, so that a noisy run is the same wherever
it runs.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

import numpy as np

from wcfmi.errors import InputError

if TYPE_CHECKING:
    import pandas as pd
    from distributed import Client

log = logging.getLogger(__name__)

RunFunction = Callable[[Mapping[str, Any]], Mapping[str, float]]
"""What a sweep runs: parameters of one run in, named outputs (floats) out."""

Progress = Callable[[int, int], None]
"""Called with (runs done, runs in all) as runs finish; the CLI draws its bar from it."""

Outcome = tuple[dict[str, float], str]
"""One run's outputs and error text ("" when it ran)."""


def call(fn: RunFunction, params: Mapping[str, Any]) -> Outcome:
    """Run ``fn(params)``; an exception becomes its error text (``"Type: message"``), so the sweep goes on.

    The same function runs in this process and in a Dask worker, so that both give the same table.
    """
    try:
        outputs = fn(params)
        return {str(k): float(v) for k, v in outputs.items()}, ""
    except Exception as err:  # any failure of one run is that run's row, not the sweep's end
        return {}, f"{type(err).__name__}: {err}"


def seeded(runs: Sequence[Mapping[str, Any]], seed: int | None) -> list[dict[str, Any]]:
    """The runs with a ``seed`` parameter each (see the module docstring), or as they are if ``seed`` is None."""
    if seed is None:
        return [dict(p) for p in runs]
    return [{**p, "seed": int(np.random.SeedSequence(seed, spawn_key=(i,)).generate_state(1)[0])}
            for i, p in enumerate(runs)]


def sweep(fn: RunFunction, runs: Sequence[Mapping[str, Any]], *, seed: int | None = None,
          client: Client | None = None, progress: Progress | None = None) -> pd.DataFrame:
    """Run ``fn`` on every parameter dict of ``runs`` and gather the table (see the module docstring).

    Parameters
    ----------
    fn
        The run: picklable (a module-level function or a partial of one) when ``client`` is given.
    runs
        One parameter dict per run; values are numbers or short texts (they become columns).
    seed
        Seed of the sweep: each run gets a ``seed`` parameter of its own (None: no seed parameter).
    client
        A ``dask.distributed.Client`` (:func:`open_client`) to run on, or None to run in this process.
    progress
        Called with (done, total) after each run finishes.

    Returns
    -------
    pandas.DataFrame
        Column ``run`` (0, 1, ...), then the parameters, the outputs and ``error``; one row per run, in order.
    """
    params = seeded(runs, seed)
    total = len(params)
    outcomes: list[Outcome | None] = [None] * total
    done = 0
    if client is None:
        for i, p in enumerate(params):
            outcomes[i] = call(fn, p)
            done += 1
            if progress is not None:
                progress(done, total)
    else:
        from distributed import as_completed

        futures = client.map(call, [fn] * total, params, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for future in as_completed(futures):  # type: ignore[no-untyped-call]
            i = index[future.key]
            try:
                outcomes[i] = future.result()
            except Exception as err:  # the worker died or the run was lost: that run's row says so
                outcomes[i] = ({}, f"{type(err).__name__}: {err}")
            done += 1
            if progress is not None:
                progress(done, total)
    return table(params, [o for o in outcomes if o is not None])


def table(params: Sequence[Mapping[str, Any]], outcomes: Sequence[Outcome]) -> pd.DataFrame:
    """One row per run: ``run``, the parameters, the outputs (NaN where a run has none) and ``error``."""
    import pandas as pd

    param_names = list(dict.fromkeys(k for p in params for k in p))
    output_names = list(dict.fromkeys(k for out, _ in outcomes for k in out))
    clash = set(param_names) & {*output_names, "run", "error"}
    if clash:
        raise InputError(f"sweep: {', '.join(sorted(clash))} named both as a parameter and as an output or "
                         "column of the table; rename one")
    rows = [{"run": i, **p, **{k: out.get(k, math.nan) for k in output_names}, "error": err}
            for i, (p, (out, err)) in enumerate(zip(params, outcomes, strict=True))]
    return pd.DataFrame(rows, columns=["run", *param_names, *output_names, "error"])


@contextmanager
def open_client(scheduler: str | None = None, *, workers: int = 2) -> Iterator[Client]:
    """A Dask client: on the scheduler at ``scheduler`` (``tcp://host:port``), or on a new LocalCluster.

    The LocalCluster has ``workers`` worker processes of one thread each (the models hold the GIL) and no
    dashboard; it is closed on exit. A remote scheduler's workers must import wcfmi (and the study's module).
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:  # type: ignore[no-untyped-call]
            yield client
        return
    if workers < 1:
        raise InputError(f"open_client: workers = {workers}: need at least 1 worker process")
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,  # type: ignore[no-untyped-call]
                           dashboard_address=None)
    with cluster, Client(cluster) as client:  # type: ignore[no-untyped-call]
        yield client
