"""Sensitivity of an error to every parameter: S_p = (Δe/e)/(Δp/p) for ±10 % of each (thesis 4.5.3).

models.md §2 (identification and sensitivity). For a base point p₀ and an error function e (any picklable
``fn(params) -> {output: value}``: the rendered feel, :func:`wcfmi.studies.feel.rendered_feel`, or the
velocity-prediction error, :func:`wcfmi.studies.prediction.velocity_prediction_error`), the sweep is the base
run and, for each parameter p, the runs at p₀(1 − δ) and p₀(1 + δ), the others at p₀: 1 + 2P independent runs
(:func:`runs`). From that table, per parameter and output (:func:`sensitivities`):

    S₋ = ((e₋ − e₀)/e₀)/(−δ),   S₊ = ((e₊ − e₀)/e₀)/δ,   S = ((e₊ − e₋)/e₀)/(2δ) (the central estimate).

|S| = 1 means a 10 % error of the parameter moves the error by 10 %; S₋ ≠ S₊ says the error is not linear in
the parameter over ±δ (at a minimum of e, S₋ < 0 < S₊).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from wcfmi.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

STEP = 0.10
"""Relative change δ of each parameter (±10 %, thesis 4.5.3)."""


def runs(base: Mapping[str, float], names: Sequence[str], *, step: float = STEP,
         fixed: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """The sweep's runs: the base, then each of ``names`` at (1 − step) and (1 + step) times its base value.

    Every run carries every parameter of ``base`` (and the ``fixed`` settings, e.g. ``stop_time``), plus
    ``parameter`` (the one changed, "" for the base) and ``change`` (−step, 0 or +step). A base value of 0 has
    no relative change: it raises :class:`~wcfmi.errors.InputError` naming the parameter.
    """
    if not 0.0 < step < 1.0:
        raise InputError(f"sensitivity step = {step!r}: must be between 0 and 1 (0.1 for ±10 %)")
    missing = [n for n in names if n not in base]
    if missing:
        raise InputError(f"sensitivity: no base value for {', '.join(missing)}")
    zero = [n for n in names if base[n] == 0.0]
    if zero:
        raise InputError(f"sensitivity: {', '.join(zero)} = 0 at the base point: no relative change Δp/p")
    fixed = dict(fixed or {})
    out = [{"parameter": "", "change": 0.0, **base, **fixed}]
    for name in names:
        for change in (-step, step):
            out.append({"parameter": name, "change": change, **base, name: base[name] * (1.0 + change), **fixed})
    return out


def sensitivities(table: pd.DataFrame, outputs: Sequence[str]) -> pd.DataFrame:
    """S₋, S₊ and S per parameter and output from a sweep of :func:`runs` (see the module docstring).

    Returns a table with columns ``parameter``, ``value`` (its base value), ``output``, ``e0``, ``e_minus``,
    ``e_plus``, ``S_minus``, ``S_plus``, ``S``; NaN where a run failed or e₀ = 0.
    """
    import pandas as pd

    base_rows = table[table["parameter"] == ""]
    if len(base_rows) != 1:
        raise InputError(f"sensitivity table: expected one base run (parameter ''), found {len(base_rows)}")
    base = base_rows.iloc[0]
    rows = []
    for name in dict.fromkeys(table.loc[table["parameter"] != "", "parameter"]):
        minus = table[(table["parameter"] == name) & (table["change"] < 0)].iloc[0]
        plus = table[(table["parameter"] == name) & (table["change"] > 0)].iloc[0]
        step = float(plus["change"])
        for output in outputs:
            e0, em, ep = float(base[output]), float(minus[output]), float(plus[output])
            ok = e0 != 0.0 and math.isfinite(e0)
            rows.append({"parameter": name, "value": float(base[name]), "output": output, "e0": e0,
                         "e_minus": em, "e_plus": ep,
                         # + 0.0: no −0 where the error did not move
                         "S_minus": (em - e0) / e0 / -step + 0.0 if ok else math.nan,
                         "S_plus": (ep - e0) / e0 / step + 0.0 if ok else math.nan,
                         "S": (ep - em) / e0 / (2 * step) + 0.0 if ok else math.nan})
    return pd.DataFrame(rows, columns=["parameter", "value", "output", "e0", "e_minus", "e_plus", "S_minus",
                                       "S_plus", "S"])
