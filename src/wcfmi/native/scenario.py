"""The Scenario FMU: a scenario's inputs over time as the outputs of a native FMU, for ``wcfmi pack --scenario``.

``wcfmi run --scenario F`` overrides inputs from a table (:class:`wcfmi.master.manipulators.Table`): the value of
the last row at or before each step's time, held over the step. A packed system carries it as one more component,
``Scenario.fmu``: an FMI 2.0 co-simulation FMU with no inputs and one Real output per input the scenario drives,
connected to it. Its C source (``c/scenario.c``) is the same for every scenario: what differs is its table,
``resources/scenario.wctable`` (the layout of :mod:`wcfmi.native.recording`: the exact doubles of the scenario),
and its model description, both written here. Its outputs at time ``t`` are the row at or before ``t`` + 1e-9 s,
the value the manipulator gives the step from ``t``: an input it drives reads that at ``t_k`` under Jacobi, and
under Gauss-Seidel too, where a component without inputs steps last
(:func:`wcfmi.master.ordering.dependency_order`). The first row, at time −∞, holds what the inputs are before the
scenario's first time (their start values). The binaries are built as every native FMU's
(:func:`wcfmi.native.build.plan_platforms`), so two builds of one scenario are byte-identical.
"""

from __future__ import annotations

import hashlib
import math
import struct
import tempfile
import uuid
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

import numpy as np

import wcfmi
from wcfmi.fmi.builder import write_archive
from wcfmi.fmi.description import GUID_NAMESPACE
from wcfmi.native import C_SOURCES
from wcfmi.native.build import FMU_CFLAGS, description_bytes, plan_platforms, platform_binary, universal_darwin
from wcfmi.native.recording import TABLE_MAGIC

MODEL = "Scenario"
"""The FMU's model name and model identifier (its binary is ``Scenario.so``, ``.dll``, ``.dylib``)."""

SOURCE = "scenario.c"
TABLE = "resources/scenario.wctable"
HEADERS = ("wcfmi_resources.h",)


@dataclass(frozen=True)
class Signal:
    """One output of the Scenario FMU: the input it drives, its values at the scenario's times."""

    output: str
    """The FMU's output (the input's ``component.input`` as one identifier: ``user_steer``)."""
    target: str
    """The ``component.input`` it drives."""
    unit: str | None
    before: float
    """The input's value before the scenario's first time (its start value)."""
    values: tuple[float, ...]
    """One per time of the table, each held from its time to the next."""


def scenario_table(times: Sequence[float], signals: Sequence[Signal]) -> bytes:
    """``resources/scenario.wctable``: the row at −∞ of the values before, then one row per time (module docstring)."""
    rows = np.empty((len(times) + 1, len(signals) + 1), dtype="<f8")
    rows[0, 0] = -math.inf
    rows[0, 1:] = [s.before for s in signals]
    rows[1:, 0] = times
    for j, s in enumerate(signals, 1):
        rows[1:, j] = s.values
    return TABLE_MAGIC + struct.pack("<QQ", *rows.shape) + rows.tobytes()


def scenario_description(signals: Sequence[Signal], starts: Sequence[float], guid: uuid.UUID, start: float
                         ) -> Element:
    """The FMI 2.0 model description: one discrete Real output per signal, of start ``starts`` (at ``start`` [s])."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": MODEL, "guid": str(guid),
        "description": "a scenario's inputs over time, each held from its time to the next (wcfmi pack --scenario)",
        "generationTool": f"wcfmi {wcfmi.__version__} (native C99 FMU)", "variableNamingConvention": "flat",
        "numberOfEventIndicators": "0"})
    cosim = SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL, "needsExecutionTool": "false", "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "false", "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUstate": "false", "canSerializeFMUstate": "false"})
    files = SubElement(cosim, "SourceFiles")
    SubElement(files, "File", {"name": SOURCE})
    units = sorted({s.unit for s in signals if s.unit})
    if units:
        definitions = SubElement(root, "UnitDefinitions")
        for unit in units:
            SubElement(definitions, "Unit", {"name": unit})
    SubElement(root, "DefaultExperiment", {"startTime": repr(start)})
    variables = SubElement(root, "ModelVariables")
    for vr, (s, value) in enumerate(zip(signals, starts, strict=True)):
        variable = SubElement(variables, "ScalarVariable", {
            "name": s.output, "valueReference": str(vr), "description": f"drives {s.target}",
            "causality": "output", "variability": "discrete", "initial": "exact"})
        SubElement(variable, "Real", {"start": repr(value), **({"unit": s.unit} if s.unit else {})})
    outputs = SubElement(SubElement(root, "ModelStructure"), "Outputs")
    for index in range(len(signals)):
        SubElement(outputs, "Unknown", {"index": str(index + 1), "dependencies": ""})
    return root


def value_at(t: float, signal: Signal, times: Sequence[float]) -> float:
    """The signal at ``t``: its row at or before ``t`` + 1e-9 s of ``times``, or its value before the first."""
    i = int(np.searchsorted(np.asarray(times, dtype=np.float64), t + 1e-9, side="right")) - 1
    return signal.before if i < 0 else signal.values[i]


def build_scenario_fmu(times: Sequence[float], signals: Sequence[Signal], out: Path, *, start: float = 0.0,
                       portable: bool = True) -> Path:
    """Write ``out`` (``Scenario.fmu``): the table of ``signals`` at ``times``, its binaries for every platform.

    ``start``: the system's start time, at which the outputs' start values are taken. ``portable`` as for
    :func:`wcfmi.native.build.build_native_fmu`.
    """
    table = scenario_table(times, signals)
    guid = uuid.uuid5(GUID_NAMESPACE, f"{MODEL} {wcfmi.__version__} native {hashlib.sha256(table).hexdigest()}")
    root = scenario_description(signals, [value_at(start, s, times) for s in signals], guid, start)
    files = {"modelDescription.xml": description_bytes(root), TABLE: table}
    for name in (SOURCE, *HEADERS):
        files[f"sources/{name}"] = (C_SOURCES / name).read_bytes()
    with tempfile.TemporaryDirectory(prefix="wcfmi_scenario_") as tmp:
        sources = Path(tmp) / "sources"
        sources.mkdir()
        for name in (SOURCE, *HEADERS):
            (sources / name).write_bytes(files[f"sources/{name}"])
        plans = [plan for plan in plan_platforms(portable) if plan.toolchain is not None]
        compile_one = partial(platform_binary, sources, MODEL, FMU_CFLAGS, [SOURCE], "2.0")
        with ThreadPoolExecutor(max_workers=len(plans)) as pool:  # the compilers run side by side
            files.update(universal_darwin(dict(pool.map(compile_one, plans))))
    return write_archive(out, files)
