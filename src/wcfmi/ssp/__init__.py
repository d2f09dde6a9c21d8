"""Read, validate and write SSP 1.0 systems (SSD and SSV) — the description, apart from any runtime.

Reading is safe against hostile packages: zip entries that would escape, symbolic links, DOCTYPEs and entity
expansion are refused, and nothing is written except where :func:`load` is told to unpack an archive.
Validation checks the SSP 1.0 XSDs that fmpy ships and the semantics against the referenced FMUs
(endpoints, directions, units, parameters, names) and returns every problem with its file and line.

Examples
--------
>>> from wcfmi.ssp import Component, Connection, Connector, DefaultExperiment, System, ssd_bytes
>>> gain = Component("gain", "resources/Gain.fmu", connectors=(Connector("y", "output", unit="rad/s"),))
>>> system = System("demo", elements=(gain,), default_experiment=DefaultExperiment(stop_time=1.0, step_size=1e-3))
>>> ssd_bytes(system).startswith(b"<?xml")
True
"""

from wcfmi.errors import Problem, SspError
from wcfmi.ssp.checks import FmuInterface, FmuVariable, check_system, libcosim_problems, omsimulator_problems
from wcfmi.ssp.load import load, read_fmu_interface, validate, variants
from wcfmi.ssp.model import (
    DEFAULT_VARIANT,
    Annotation,
    Component,
    Connection,
    Connector,
    DefaultExperiment,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    Unit,
)
from wcfmi.ssp.vendor import libcosim_seconds
from wcfmi.ssp.write import ssd_bytes, ssv_bytes, write_ssp

__all__ = [
    "DEFAULT_VARIANT",
    "Annotation",
    "Component",
    "Connection",
    "Connector",
    "DefaultExperiment",
    "FmuInterface",
    "FmuVariable",
    "Parameter",
    "ParameterBinding",
    "ParameterSet",
    "Problem",
    "SspError",
    "System",
    "Unit",
    "check_system",
    "libcosim_problems",
    "libcosim_seconds",
    "load",
    "omsimulator_problems",
    "read_fmu_interface",
    "ssd_bytes",
    "ssv_bytes",
    "validate",
    "variants",
    "write_ssp",
]
