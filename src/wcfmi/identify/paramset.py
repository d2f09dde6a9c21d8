"""The fitted chair as an SSV parameter set that the SSP's ``chair`` component loads (``wcfmi run --parameter-set``)."""

from __future__ import annotations

import dataclasses
from os import PathLike
from pathlib import Path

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
