"""Compile the C Model Exchange test FMUs of this folder (me_frame.c + one model) into ``.fmu`` archives.

Each model's description is written from :data:`MODELS` (tests/test_exchange.py uses them): its variables as
``(name, type, causality, variability, initial, start, derivative of)``, their value references those of the
model's C enums (Reals, Integers, Booleans and Binaries counted apart). FMI 3.0 only: a type ``Real[2,3]`` is an
array (its values consecutive slots of its kind, from its value reference), ``Binary`` a Binary (start in hex).
"""

from __future__ import annotations

import math
import shutil
import subprocess
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

HERE = Path(__file__).parent

Variable = tuple[str, str, str, str, str | None, str | None, str | None]


@dataclass(frozen=True)
class Model:
    """One ME test FMU: its C file, GUID (given to the compiler), experiment and variables."""

    source: str
    guid: str
    description: str
    experiment: tuple[float, float, float]
    indicators: int
    variables: tuple[Variable, ...]
    step_events: bool = False
    cosimulation: bool = False
    """Co-simulation too (me_frame.c's fmi2DoStep), beside Model Exchange."""
    fmi3_only: bool = False
    """Arrays or Binaries: built as FMI 3.0 only."""


PULSES: tuple[Variable, ...] = (
    ("x", "Real", "output", "continuous", "exact", "0", None),
    ("der(x)", "Real", "local", "continuous", "calculated", None, "x"),
    ("gain", "Real", "input", "continuous", None, "1", None),
    ("rate", "Real", "output", "discrete", "calculated", None, None),
    ("count", "Integer", "output", "discrete", "calculated", None, None))

MODELS = {
    "Bouncing": Model("bouncing.c", "{5a1c7e0e-me01-4b0b-9d1e-bouncing0001}", "A bouncing ball (state events)",
                      (0.0, 3.0, 0.01), 1, (
                          ("h", "Real", "output", "continuous", "exact", "1", None),
                          ("der(h)", "Real", "local", "continuous", "calculated", None, "h"),
                          ("v", "Real", "output", "continuous", "exact", "0", None),
                          ("der(v)", "Real", "local", "continuous", "calculated", None, "v"),
                          ("g", "Real", "parameter", "fixed", "exact", "-9.81", None),
                          ("e", "Real", "parameter", "tunable", "exact", "0.7", None),
                          ("v_min", "Real", "parameter", "fixed", "exact", "0.1", None),
                          ("resting", "Boolean", "local", "discrete", "exact", "false", None))),
    "Pulses": Model("pulses.c", "{5a1c7e0e-me02-4b0b-9d1e-pulses000002}", "A rate switched by time events",
                    (0.0, 2.0, 0.1), 0, PULSES),
    "Robertson": Model("robertson.c", "{5a1c7e0e-me03-4b0b-9d1e-robertson003}", "Robertson's kinetics (stiff)",
                       (0.0, 40.0, 0.4), 0, (
                           ("y1", "Real", "output", "continuous", "exact", "1", None),
                           ("der(y1)", "Real", "local", "continuous", "calculated", None, "y1"),
                           ("y2", "Real", "output", "continuous", "exact", "0", None),
                           ("der(y2)", "Real", "local", "continuous", "calculated", None, "y2"),
                           ("y3", "Real", "output", "continuous", "exact", "0", None),
                           ("der(y3)", "Real", "local", "continuous", "calculated", None, "y3"))),
    "PulsesBoth": Model("pulses.c", "{5a1c7e0e-me05-4b0b-9d1e-pulsesboth05}", "Pulses, co-simulation too",
                        (0.0, 2.0, 0.1), 0, PULSES, cosimulation=True),
    "Limit": Model("limit.c", "{5a1c7e0e-me04-4b0b-9d1e-limit0000004}", "x' = x until x > 2 (a step event ends it)",
                   (0.0, 2.0, 0.1), 0, (
                       ("x", "Real", "output", "continuous", "exact", "1", None),
                       ("der(x)", "Real", "local", "continuous", "calculated", None, "x"),
                       ("x_max", "Real", "parameter", "fixed", "exact", "2", None)), step_events=True),
    "Decay": Model("decay.c", "{5a1c7e0e-me06-4b0b-9d1e-decay0000006}", "Two decaying states, arrays and Binary",
                   (0.0, 2.0, 0.1), 0, (
                       ("x", "Real[2]", "output", "continuous", "exact", "1 2", None),
                       ("der(x)", "Real[2]", "local", "continuous", "calculated", None, "x"),
                       ("rate", "Real[2]", "parameter", "fixed", "exact", "1 0.5", None),
                       ("u", "Real", "input", "continuous", None, "0", None),
                       ("xx", "Real[2,2]", "output", "continuous", "calculated", None, None),
                       ("count", "Integer", "output", "discrete", "calculated", None, None),
                       ("tag", "Binary", "parameter", "tunable", "exact", "ab01", None),
                       ("echo", "Binary", "output", "discrete", "calculated", None, None)), fmi3_only=True),
}
"""FMU name (its model identifier) -> its model."""


def description(name: str) -> str:
    """The modelDescription.xml of ``MODELS[name]``."""
    model = MODELS[name]
    counts: dict[str, int] = {"Real": 0, "Integer": 0, "Boolean": 0}
    index = {v[0]: i + 1 for i, v in enumerate(model.variables)}
    rows = []
    for variable, kind, causality, variability, initial, start, derivative in model.variables:
        vr = counts[kind]
        counts[kind] += 1
        attributes = f'name={quoteattr(variable)} valueReference="{vr}" causality="{causality}" ' \
                     f'variability="{variability}"' + (f' initial="{initial}"' if initial else "")
        typed = (f' start="{start}"' if start is not None else "") + (
            f' derivative="{index[derivative]}"' if derivative else "")
        rows.append(f"    <ScalarVariable {attributes}><{kind}{typed}/></ScalarVariable>")
    outputs = [index[v[0]] for v in model.variables if v[2] == "output"]
    derivatives = [index[v[0]] for v in model.variables if v[6]]
    initial = sorted([i for i in outputs if model.variables[i - 1][4] == "calculated"] + derivatives)
    start, stop, step = model.experiment
    not_needed = str(not model.step_events).lower()
    cosimulation = f'\n  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"/>' if (
        model.cosimulation) else ""
    unknowns = lambda indices: "".join(f'<Unknown index="{i}"/>' for i in indices)  # noqa: E731
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{model.guid}" description="{model.description}"
  generationDateAndTime="2026-01-01T00:00:00Z" variableNamingConvention="structured"
  numberOfEventIndicators="{model.indicators}">
  <ModelExchange modelIdentifier="{name}" completedIntegratorStepNotNeeded="{not_needed}"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>{cosimulation}
  <DefaultExperiment startTime="{start}" stopTime="{stop}" stepSize="{step}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>{unknowns(outputs)}</Outputs>
    <Derivatives>{unknowns(derivatives)}</Derivatives>
    <InitialUnknowns>{unknowns(initial)}</InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


_FMI3_TYPES = {"Real": ("Float64", 0), "Integer": ("Int32", 100), "Boolean": ("Boolean", 200),
               "Binary": ("Binary", 300)}
"""The FMI 3.0 type of each FMI 2.0 one and the first value reference of its kind (me3_frame.c; time is 15)."""


def _dimensions(kind: str) -> tuple[str, list[int]]:
    """``Real[2,3]`` as ``("Real", [2, 3])``; a scalar's dimensions ``[]``."""
    base, _, dims = kind.partition("[")
    return base, [int(n) for n in dims.rstrip("]").split(",")] if dims else []


def description3(name: str) -> str:
    """The FMI 3.0 modelDescription.xml of ``MODELS[name]`` (Model Exchange only; the states' indicators as h's)."""
    model = MODELS[name]
    counts: dict[str, int] = {"Real": 0, "Integer": 0, "Boolean": 0, "Binary": 0}
    vrs = {}
    rows = ['    <Float64 name="time" valueReference="15" causality="independent" variability="continuous"/>']
    for variable, typed, causality, variability, initial, start, derivative in model.variables:
        kind, dims = _dimensions(typed)
        tag, base = _FMI3_TYPES[kind]
        vrs[variable] = base + counts[kind]
        counts[kind] += math.prod(dims)
        attributes = f'name={quoteattr(variable)} valueReference="{vrs[variable]}" causality="{causality}" ' \
                     f'variability="{variability}"' + (f' initial="{initial}"' if initial else "")
        binary_start = start if kind == "Binary" else None
        attributes += (f' start="{start}"' if start is not None and binary_start is None else "") + (
            f' derivative="{vrs[derivative]}"' if derivative else "")
        inside = "".join(f'<Dimension start="{n}"/>' for n in dims) + (
            f'<Start value="{binary_start}"/>' if binary_start is not None else "")
        rows.append(f"    <{tag} {attributes}>{inside}</{tag}>" if inside else f"    <{tag} {attributes}/>")
    outputs = [vrs[v[0]] for v in model.variables if v[2] == "output"]
    derivatives = [vrs[v[0]] for v in model.variables if v[6]]
    initial = [vrs[v[0]] for v in model.variables if v[4] == "calculated" and (v[2] == "output" or v[6])]
    indicators = [vrs[v[0]] for v in model.variables[:model.indicators]]  # Bouncing's: h, its first variable
    structure = "".join(f'\n    <{tag} valueReference="{vr}"/>' for tag, group in (
        ("Output", outputs), ("ContinuousStateDerivative", derivatives), ("InitialUnknown", initial),
        ("EventIndicator", indicators)) for vr in group)
    start, stop, step = model.experiment
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{model.guid}"
  description="{model.description}" generationDateAndTime="2026-01-01T00:00:00Z"
  variableNamingConvention="structured">
  <ModelExchange modelIdentifier="{name}" needsCompletedIntegratorStep="{str(model.step_events).lower()}"
    canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <DefaultExperiment startTime="{start}" stopTime="{stop}" stepSize="{step}"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>{structure}
  </ModelStructure>
</fmiModelDescription>
"""


def build(name: str, out: Path, *, fmi3: bool = False) -> Path:
    """``out/NAME.fmu`` (FMI 2.0) or ``out/fmi3/NAME.fmu`` (FMI 3.0), compiled with gcc against fmpy's headers."""
    import fmpy

    gcc = shutil.which("gcc")
    if gcc is None:
        raise FileNotFoundError("gcc is needed to build the C test FMUs")
    headers = Path(fmpy.__file__).parent / "c-code"
    if fmi3:
        out = out / "fmi3"
        out.mkdir(exist_ok=True)  # the builds may run at once
    library = out / f"{name}.so"
    frames, flags = (["me3_frame.c", "me3_stubs.c"], ["-DFMI3"]) if fmi3 else (["me_frame.c"], [])
    subprocess.run([gcc, "-shared", "-fPIC", "-O0", "-Wall", "-Werror", "-Wno-unused-parameter", *flags,
                    f'-DGUID="{MODELS[name].guid}"', "-I", str(headers), "-I", str(HERE),
                    *(str(HERE / frame) for frame in frames), str(HERE / MODELS[name].source), "-o", str(library)],
                   check=True)
    fmu = out / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("modelDescription.xml", description3(name) if fmi3 else description(name))
        archive.write(library, f"binaries/{'x86_64-linux' if fmi3 else 'linux64'}/{name}.so")
    return fmu
