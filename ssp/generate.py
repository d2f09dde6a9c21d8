"""Generate the SSP systems of this folder and their parameter sets with :mod:`wcfmi.ssp`'s writer.

Run ``python ssp/generate.py`` after changing an FMU's variables or a parameter set, and commit what it writes:

- ``SystemStructure.ssd``: the haptic ergometer with the simulated motor plant, wired exactly as
  :data:`wcfmi.ergometer.CONNECTIONS` (so the master can be checked against the direct-wired reference);
- ``Overground.ssd``: user → biofeedback → wheelchair ⇄ caster estimator, the user reading the chair's wheels;
- ``RealDrive.ssd``: the ergometer with the real drive over CAN in the plant's place: the same system,
  annotated ``<wcfmi:Substitute component="plant" kind="can-drive"/>`` in the system's annotations (where
  OMSimulator accepts it; :mod:`wcfmi.cli.run` puts the drive there; the ``MotorPlant`` FMU stays the plant's
  source, as SSP wants an FMU);
- ``Estimator.ssd``: recorded pushes (the ``User`` FMU in playback) → wheelchair → caster estimator on the
  wheel angles (``feed = angle``);
- ``resources/*.ssv``: component-level parameter sets (libcosim applies those only): the default adult user,
  an everyday, a light sports and a heavy chair (each with the matching caster geometry for the estimator;
  the angle-fed sets also carry the casters' angles at the recording's start, ``phi_L0``, ``phi_R0``), two
  floors (tile, carpet) for the chair, and the biofeedback's tables node by node.

Connectors, their types and units come from the built FMUs (``resources/*.fmu``, built here when missing or
built from other sources than this checkout's), so the files stay consistent with the FMUs' variable names.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from wcfmi import ergometer
from wcfmi.models.biofeedback import BiofeedbackTables
from wcfmi.ssp import (
    Component,
    Connection,
    Connector,
    DefaultExperiment,
    FmuInterface,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    read_fmu_interface,
    write_ssp,
)
from wcfmi.ssp.vendor import can_drive_annotation

HERE = Path(__file__).resolve().parent
RESOURCES = HERE / "resources"

FMUS = {"user": "User", "biofeedback": "Biofeedback", "chair": "Wheelchair", "caster": "CasterEstimator",
        "compensator": "Compensator", "plant": "MotorPlant"}
"""Component name → FMU model name (the ergometer's names, as in :data:`wcfmi.ergometer.ORDER`)."""

# --- parameter sets: one dict per set, values typed as the FMUs declare them -----------------------------

ADULT_USER: dict[str, float | bool | str] = {
    "source": "synthetic", "cadence": 1.0, "duty": 0.35, "M_peak_L": 15.0, "M_peak_R": 15.0, "t_start": 0.25,
    "v_target": 1.2, "hand_impedance": True, "m_h": 1.5, "b_h": 20.0, "k_h": 300.0, **ergometer.demo_turn(),
}
"""A default adult pushing at 1 Hz with 15 N·m peaks, cruising at 1.2 m/s, hands coupled to the rims (as
:class:`ErgometerSetup`), turning left by itself over the middle third of the 20 s demo
(:func:`wcfmi.ergometer.demo_turn`): the system carries the demo's scenario, so a copy or another tool runs it."""

CHAIRS: dict[str, dict[str, float | str]] = {
    "everyday_chair": {"dynamics": "WSC", "m": 90.0, "J_G": 5.0, "x_G": 0.1, "I_w": 0.1, "r": 0.3, "r_h": 0.27,
                       "b": 0.28, "x_s": 0.45, "y_s": 0.25, "d": 0.05, "r_c": 0.0635},
    "sports_chair": {"dynamics": "WSC", "m": 78.0, "J_G": 3.6, "x_G": 0.06, "I_w": 0.07, "r": 0.305, "r_h": 0.28,
                     "b": 0.30, "x_s": 0.40, "y_s": 0.20, "d": 0.03, "r_c": 0.04},
    "heavy_chair": {"dynamics": "WSC", "m": 125.0, "J_G": 8.0, "x_G": 0.15, "I_w": 0.14, "r": 0.3, "r_h": 0.27,
                    "b": 0.30, "x_s": 0.50, "y_s": 0.28, "d": 0.06, "r_c": 0.1},
}
"""Wheelchair + user: mass [kg], yaw inertia [kg.m2], geometry [m] (everyday = the models' defaults)."""

CASTER_GEOMETRY = ("r", "b", "x_s", "y_s", "d", "r_c")
RECORDING_START = {"phi_L0": 0.0, "phi_R0": 0.0}
"""Caster angles [rad] at a recording's start, carried by the angle-fed estimator's sets: edit them to the
casters' angles when a recording starts with them swung (a turn in place, a reverse)."""
FLOORS: dict[str, dict[str, float]] = {
    "tile": {"mu_r": 0.010, "mu_c": 0.020},
    "carpet": {"mu_r": 0.025, "mu_c": 0.060},
}
"""Rolling resistance coefficients of the rear wheels and casters [1] (tile = the models' defaults)."""


def _type(value: float | bool | str) -> str:
    return "Boolean" if isinstance(value, bool) else "String" if isinstance(value, str) else "Real"


def parameter_set(name: str, values: dict[str, float | bool | str], fmu: FmuInterface,
                  description: str) -> ParameterSet:
    """A parameter set of ``values``, each with the FMU variable's type and unit.

    An Enumeration, given by its item's name, is bound as an ``ssv:Integer`` of the item's value: libcosim and
    OMSimulator read no ``ssv:Enumeration``.
    """
    parameters = []
    for key, value in values.items():
        variable = fmu.variables[key]  # KeyError: the FMU has no such parameter
        if variable.type == "Enumeration":
            parameters.append(Parameter(key, dict(variable.items)[str(value)], "Integer", None))
            continue
        kind = _type(value)
        if kind != variable.type:
            raise TypeError(f"{fmu.source}: {key} is {variable.type}, the set gives a {kind}")
        parameters.append(Parameter(key, value, kind, variable.unit if kind == "Real" else None))
    return ParameterSet(name, tuple(parameters), description=description)


def binding(set_: ParameterSet, file: str) -> ParameterBinding:
    """A component-level binding of ``set_`` stored as ``resources/<file>.ssv``."""
    return ParameterBinding(set_, source=f"resources/{file}.ssv")


def connectors(fmu: FmuInterface, inputs: set[str] | None = None) -> tuple[Connector, ...]:
    """The FMU's inputs (all, or those named) and outputs, as connectors with types and units."""
    found = []
    for variable in fmu.variables.values():
        if variable.causality == "input" and (inputs is None or variable.name in inputs):
            found.append(Connector(variable.name, "input", variable.type, variable.unit))
        elif variable.causality == "output":
            found.append(Connector(variable.name, "output", variable.type, variable.unit))
    return tuple(found)


def interfaces() -> dict[str, FmuInterface]:
    """The interface of each FMU of :data:`FMUS` by model name, built into ``resources/`` when missing or stale."""
    from wcfmi.checkout import out_of_date

    fmus = [RESOURCES / f"{name}.fmu" for name in FMUS.values()]
    if any(not fmu.is_file() or out_of_date(fmu) for fmu in fmus):
        from wcfmi.fmi.builder import build_all

        build_all(RESOURCES)
    found = {}
    for name in FMUS.values():
        with (RESOURCES / f"{name}.fmu").open("rb") as stream:
            found[name] = read_fmu_interface(stream, f"resources/{name}.fmu")
    return found


def sets(fmus: dict[str, FmuInterface]) -> dict[str, ParameterSet]:
    """Every parameter set by file stem."""
    chair, caster, user = fmus["Wheelchair"], fmus["CasterEstimator"], fmus["User"]
    found = {"adult_user": parameter_set("adult_user", ADULT_USER, user, "default adult user, hands on the rims")}
    nodes = {name: value for name, value, *_ in BiofeedbackTables().nodes()}
    found["biofeedback_tables"] = parameter_set("biofeedback_tables", nodes, fmus["Biofeedback"],
                                                "target MEF_T(theta_p) and intensity eps(theta_p), node by node "
                                                "(placeholders: edit them to a study's pattern)")
    # The SmartWheel trial inside the User FMU (wcfmi.recordings.playback.BUNDLED, with its licence): no
    # String parameter, and no recording under resources/, where a tool would take it for a result table.
    playback = {"source": "playback", "recording": "propulsion",
                "F_contact": 5.0, "t_offset": 0.0}
    found["recorded_user"] = parameter_set("recorded_user", playback, user,
                                           "SmartWheel propulsion trial played back on both hands")
    for stem, values in CHAIRS.items():
        label = stem.replace("_", " ")
        found[stem] = parameter_set(stem, values, chair, f"{label}: user + chair mass, inertia and geometry")
        geometry = {k: values[k] for k in CASTER_GEOMETRY}
        for feed in ("speed", "angle"):
            name = f"{stem}_casters" + ("_angle" if feed == "angle" else "")
            start = RECORDING_START if feed == "angle" else {}
            found[name] = parameter_set(name, {"feed": feed, **geometry, **start}, caster,
                                        f"caster estimator matching the {label} (fed by wheel {feed}s)")
    for stem, values in FLOORS.items():
        found[stem] = parameter_set(stem, values, chair, f"{stem} floor: rolling resistance of wheels and casters")
    return found


def component(name: str, fmus: dict[str, FmuInterface], *bound: tuple[ParameterSet, str],
              inputs: set[str] | None = None) -> Component:
    """The component ``name`` of FMU :data:`FMUS` ``[name]`` with its connectors and bindings."""
    fmu = fmus[FMUS[name]]
    return Component(name, f"resources/{FMUS[name]}.fmu", connectors=connectors(fmu, inputs),
                     parameter_bindings=tuple(binding(s, file) for s, file in bound))


def ergometer_system(fmus: dict[str, FmuInterface], found: dict[str, ParameterSet]) -> System:
    """The haptic ergometer on the simulated plant (SystemStructure.ssd)."""
    elements = (
        component("user", fmus, (found["adult_user"], "adult_user")),
        component("biofeedback", fmus, (found["biofeedback_tables"], "biofeedback_tables")),
        component("chair", fmus, (found["everyday_chair"], "everyday_chair")),
        component("caster", fmus, (found["everyday_chair_casters"], "everyday_chair_casters")),
        component("compensator", fmus),
        component("plant", fmus),
    )
    connections = tuple(Connection(src, out, dst, inp) for src, out, dst, inp in ergometer.CONNECTIONS)
    return System("ergometer", elements=elements, connections=connections,
                  description="Haptic wheelchair ergometer (Chénier, Bigras & Aissaoui): user, biofeedback, "
                              "virtual WSC chair, caster estimator, compensator and simulated motor plant",
                  default_experiment=DefaultExperiment(0.0, 20.0, 1e-3, "gauss-seidel"),
                  structure_name="ergometer_simulated_plant")


def real_drive_system(fmus: dict[str, FmuInterface], found: dict[str, ParameterSet]) -> System:
    """The ergometer with the CAN drive in the plant's place (RealDrive.ssd); nothing else changes."""
    simulated = ergometer_system(fmus, found)
    return dataclasses.replace(simulated, annotations=(can_drive_annotation("plant"),), variant="RealDrive.ssd",
                               description="Haptic wheelchair ergometer on the real drives: the motor plant is "
                                           "the CiA 402 drive pair over CAN (wcfmi run --variant RealDrive)",
                               structure_name="ergometer_real_drive")


def overground_system(fmus: dict[str, FmuInterface], found: dict[str, ParameterSet]) -> System:
    """The same user and chair on the floor, without the ergometer (Overground.ssd)."""
    elements = (
        component("user", fmus, (found["adult_user"], "adult_user")),
        component("biofeedback", fmus, (found["biofeedback_tables"], "biofeedback_tables")),
        component("chair", fmus, (found["everyday_chair"], "everyday_chair")),
        component("caster", fmus, (found["everyday_chair_casters"], "everyday_chair_casters")),
    )
    # The ergometer's wiring without its compensator and plant: the user and the biofeedback feel the chair's wheels.
    connections = tuple(Connection("chair" if src == "plant" else src, out, dst, inp)
                        for src, out, dst, inp in ergometer.CONNECTIONS if dst not in ("compensator", "plant"))
    return System("overground", elements=elements, connections=connections, variant="Overground.ssd",
                  description="The user pushing the virtual chair overground (no ergometer): the user reads "
                              "the chair's wheels",
                  default_experiment=DefaultExperiment(0.0, 20.0, 1e-3, "gauss-seidel"),
                  structure_name="overground")


def estimator_system(fmus: dict[str, FmuInterface], found: dict[str, ParameterSet]) -> System:
    """Recorded pushes → wheelchair → caster estimator on the wheel angles (Estimator.ssd)."""
    elements = (
        component("user", fmus, (found["recorded_user"], "recorded_user")),
        component("chair", fmus, (found["everyday_chair"], "everyday_chair")),
        component("caster", fmus, (found["everyday_chair_casters_angle"], "everyday_chair_casters_angle"),
                  inputs={"theta_L", "theta_R"}),
    )
    pairs = [("chair", "M", "user", "M"), ("chair", "phi", "caster", "phi"), ("caster", "theta", "chair", "theta")]
    connections = tuple(Connection(src, f"{so}_{s}", dst, f"{di}_{s}")
                        for s in ("L", "R") for dst, di, src, so in pairs)
    return System("estimator", elements=elements, connections=connections, variant="Estimator.ssd",
                  description="A SmartWheel recording played back on the chair; the caster estimator fed by "
                              "the wheel angles",
                  default_experiment=DefaultExperiment(0.0, 30.0, 1e-3, "gauss-seidel"),
                  structure_name="estimator")


def generate(destination: Path = HERE) -> list[Path]:
    """Write the four systems and every parameter set into ``destination``; return the files written."""
    fmus = interfaces()
    found = sets(fmus)
    systems = [ergometer_system(fmus, found), real_drive_system(fmus, found), overground_system(fmus, found),
               estimator_system(fmus, found)]
    extra = [binding(s, stem) for stem, s in found.items()]
    carrier = System("parameter_sets", elements=(Component(
        "sets", "resources/User.fmu", parameter_bindings=tuple(extra)),), variant="_sets.ssd")
    write_ssp(destination, [*systems, carrier])
    (destination / carrier.variant).unlink()  # the carrier only made the writer write every .ssv file
    return sorted(p for p in destination.rglob("*") if p.suffix in (".ssd", ".ssv"))


if __name__ == "__main__":
    for path in generate(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE):
        print(path)
