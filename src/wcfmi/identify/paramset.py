"""The fitted chair as an SSV parameter set that the SSP's ``chair`` component loads (``wcfmi run --parameter-set``)."""

from __future__ import annotations

import dataclasses
from os import PathLike
from pathlib import Path

from wcfmi.errors import InputError
from wcfmi.models.wheelchair import ChairParams
from wcfmi.ssp.model import Parameter, ParameterSet
from wcfmi.ssp.write import ssv_bytes

INITIAL = ("v0", "omega0", "x0", "y0", "psi0", "h_max")
"""Not written: the run's initial state and the integrator's step are not the chair's properties."""


def chair_parameter_set(params: ChairParams, *, name: str = "fitted_chair", description: str = "") -> ParameterSet:
    """Every chair property of ``params`` as a parameter of the ``Wheelchair`` FMU (units from the fields).

    The model selector ``dynamics``, an Enumeration of the FMU, is the ``ssv:Integer`` of its item's value (1, 2,
    ...), the binding that libcosim and OMSimulator read too (ssp/README.md).
    """
    parameters = []
    for f in dataclasses.fields(params):
        if f.name in INITIAL:
            continue
        value = getattr(params, f.name)
        if f.metadata.get("choices"):
            parameters.append(Parameter(f.name, list(f.metadata["choices"]).index(value) + 1, "Integer"))
        else:
            parameters.append(Parameter(f.name, float(value), "Real", f.metadata["unit"]))
    return ParameterSet(name, tuple(parameters), description=description or None)


def write_chair_ssv(path: str | PathLike[str], params: ChairParams, *, description: str = "") -> Path:
    """Write :func:`chair_parameter_set` of ``params`` to ``path`` (.ssv); returns the path."""
    target = Path(path)
    target.write_bytes(ssv_bytes(chair_parameter_set(params, name=target.stem, description=description)))
    return target


def read_chair_ssv(path: str | PathLike[str]) -> dict[str, float | str]:
    """The chair properties of a parameter set as :func:`write_chair_ssv` writes it, by ``ChairParams`` field.

    The ``dynamics`` Integer is read back as its model's name; a parameter that is no chair property is an
    :class:`~wcfmi.errors.InputError` naming it and the file.
    """
    from wcfmi.master.parameters import read_parameter_set

    fields = {f.name: f for f in dataclasses.fields(ChairParams)}
    found: dict[str, float | str] = {}
    for parameter in read_parameter_set(Path(path)).parameters:
        f = fields.get(parameter.name)
        if f is None or f.name in INITIAL:
            raise InputError(f"{path}: parameter {parameter.name!r} is no chair property (ChairParams: "
                             f"{', '.join(n for n in fields if n not in INITIAL)})")
        choices = f.metadata.get("choices")
        if choices:
            index = int(parameter.value)
            if not 1 <= index <= len(choices):
                raise InputError(f"{path}: {parameter.name} = {parameter.value!r}: expected 1 to {len(choices)} "
                                 f"({', '.join(choices)})")
            found[f.name] = list(choices)[index - 1]
        else:
            found[f.name] = float(parameter.value)
    return found
