"""Units of every wcfmi quantity, as SI base-unit exponents (Modelica-style names: ``N.m``, ``rad/s``, ``kg.m2``).

This is the one table that model parameters, model signals and (later) FMU ``<UnitDefinitions>`` draw from:
a unit that is not here cannot be declared.
"""

from __future__ import annotations

from typing import NamedTuple

from wcfmi.errors import UnitError


class BaseUnit(NamedTuple):
    """Exponents of the SI base units (and rad, as FMI 2.0 counts it)."""

    kg: int = 0
    m: int = 0
    s: int = 0
    A: int = 0
    K: int = 0
    rad: int = 0


class DisplayUnit(NamedTuple):
    """A display unit: ``value_display = factor * value + offset``."""

    name: str
    factor: float
    offset: float = 0.0


UNITS: dict[str, BaseUnit] = {
    "1": BaseUnit(),
    "%": BaseUnit(),
    "kg": BaseUnit(kg=1),
    "m": BaseUnit(m=1),
    "m2": BaseUnit(m=2),
    "s": BaseUnit(s=1),
    "Hz": BaseUnit(s=-1),
    "1/s": BaseUnit(s=-1),
    "rad": BaseUnit(rad=1),
    "rad/s": BaseUnit(rad=1, s=-1),
    "rad/s2": BaseUnit(rad=1, s=-2),
    "m/s": BaseUnit(m=1, s=-1),
    "m/s2": BaseUnit(m=1, s=-2),
    "N": BaseUnit(kg=1, m=1, s=-2),
    "N.m": BaseUnit(kg=1, m=2, s=-2),
    "N.m.s/rad": BaseUnit(kg=1, m=2, s=-1, rad=-1),
    "N.s/m": BaseUnit(kg=1, s=-1),
    "N/m": BaseUnit(kg=1, s=-2),
    "N.m/rad": BaseUnit(kg=1, m=2, s=-2, rad=-1),
    "kg.m2": BaseUnit(kg=1, m=2),
    "kg/m3": BaseUnit(kg=1, m=-3),
    "J": BaseUnit(kg=1, m=2, s=-2),
    "W": BaseUnit(kg=1, m=2, s=-3),
    "A": BaseUnit(A=1),
    "V": BaseUnit(kg=1, m=2, s=-3, A=-1),
    "N.m/A": BaseUnit(kg=1, m=2, s=-2, A=-1),
    "N.m/%": BaseUnit(kg=1, m=2, s=-2),
}

DISPLAY_UNITS: dict[str, tuple[DisplayUnit, ...]] = {
    "rad": (DisplayUnit("deg", 180.0 / 3.141592653589793),),
    "rad/s": (DisplayUnit("rpm", 30.0 / 3.141592653589793), DisplayUnit("deg/s", 180.0 / 3.141592653589793)),
}


def check_unit(unit: str) -> str:
    """Return ``unit`` if it is in :data:`UNITS`, else raise :class:`~wcfmi.errors.UnitError` (a ``KeyError``)."""
    if unit not in UNITS:
        raise UnitError(f"unit {unit!r} is not in wcfmi.units.UNITS; add it there with its base-unit exponents")
    return unit
