"""Issue 11 item 5: the repository's SSP loads in OMSimulator and libcosim without a workaround.

"identifiers that both accept for system, component and connector names; no String parameters where an Integer
or Enumeration does (a model selector is an enumeration); no parameter named like a path element of those tools;
recordings where no tool mistakes them for result tables (inside the FMU that plays them, for instance). Keep the
writer's output valid against the SSP 1.0 XSDs for every type."

Issue 21 item 3: "interop checks that catch what the tools refuse: component-level annotations, String and
Enumeration connectors, String bindings, and whatever else OMSimulator's and libcosim's importers reject (read
their source for the rules); a test per rule; RealDrive's substitution carried where OMSimulator accepts it."

OMSimulator is not installable here (its PyPI package downloads its binary from build.openmodelica.org at install
time): what its importer refuses is checked by :func:`wcfmi.ssp.omsimulator_problems`, held against the cases
the issues report and the rules its source gives. libcosim runs through libcosimpy, and every libcosim rule that
refuses or aborts is also checked against it.
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import pytest
from lxml import etree

from conftest import needs

needs("fmpy")

from wcfmi.cli.ssp import describe_ssp  # noqa: E402
from wcfmi.errors import SspError  # noqa: E402
from wcfmi.ssp import (  # noqa: E402
    Annotation,
    Component,
    Connection,
    Connector,
    DefaultExperiment,
    FmuInterface,
    FmuVariable,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    libcosim_problems,
    load,
    omsimulator_problems,
    read_fmu_interface,
    ssd_bytes,
    ssv_bytes,
    variants,
)
from wcfmi.ssp.vendor import OSP_TYPE, WCFMI_TYPE, can_drive_annotation, can_drive_components  # noqa: E402
from wcfmi.ssp.xmlsafe import OSP, WCFMI, schema_problems  # noqa: E402

VARIANTS = ("SystemStructure", "Overground", "RealDrive", "Estimator")


def interfaces(folder: Path, system: System) -> dict[str, FmuInterface]:
    found = {}
    for component in system.elements:
        with (folder / component.source).open("rb") as stream:
            found[component.name] = read_fmu_interface(stream, component.source)
    return found


def test_every_variant_is_what_omsimulator_and_libcosim_accept(ssp_dir: Path) -> None:
    assert sorted(variants(ssp_dir)) == sorted(f"{v}.ssd" for v in VARIANTS)
    for variant in VARIANTS:
        system = load(ssp_dir, f"{variant}.ssd")
        assert omsimulator_problems(system) == [], variant
        # Only what libcosim cannot do at all: the Enumerations it drops are the FMUs' defaults here, but not in
        # the Estimator, which plays the recording (source = playback) on the angle feed.
        dropped = [p.message for p in libcosim_problems(system, interfaces(ssp_dir, system))]
        if variant == "Estimator":
            assert dropped == ["libcosim drops Enumeration variables: user.source keeps the FMU's start value",
                               "libcosim drops Enumeration variables: user.recording keeps the FMU's start value",
                               "libcosim drops Enumeration variables: chair.dynamics keeps the FMU's start value",
                               "libcosim drops Enumeration variables: caster.feed keeps the FMU's start value"]
        else:
            assert all(m.startswith("libcosim drops Enumeration variables: ") for m in dropped), variant


def test_omsimulator_problems_are_the_three_the_issue_met() -> None:
    # "ergometer-simulated-plant" is not a valid ident; Unknown ParameterBinding-type (a String); a parameter
    # named model (Unknown signal "model.root.chair.", then a segfault).
    chair = Component("chair", "resources/Wheelchair.fmu", connectors=(Connector("v-x", "output", "Real", "m/s"),),
                      parameter_bindings=(ParameterBinding(ParameterSet("chair", (
                          Parameter("model", "WSC", "String"), Parameter("m", 90.0, "Real", "kg"),
                          Parameter("dynamics", 1, "Integer"))), source="resources/chair.ssv"),))
    system = System("ergometer", elements=(chair,), structure_name="ergometer-simulated-plant",
                    default_experiment=DefaultExperiment(0.0, 1.0, 1e-3))
    assert [p.message for p in omsimulator_problems(system)] == [
        "OMSimulator needs identifiers: SSD name 'ergometer-simulated-plant' is not one",
        "OMSimulator needs identifiers: connector of 'chair' name 'v-x' is not one",
        "OMSimulator takes parameter name 'model' for a path element: rename it",
        "OMSimulator binds no String parameter ('model'): use Real, Integer or Boolean",
    ]


# --- issue 21 item 3: one small system per rule of OMSimulator's and libcosim's importers --------------------

OLD_SUBSTITUTE = Annotation(WCFMI_TYPE, f'<wcfmi:Substitute xmlns:wcfmi="{WCFMI}" kind="can-drive"/>')
"""RealDrive's substitution as it was: inside the plant component, where OMSimulator aborts on it."""


def clean(*components: Component, connections: tuple[Connection, ...] = (),
          annotations: tuple[Annotation, ...] = ()) -> System:
    """A system that both tools accept, but for what its parts add: a step size, components bound and typed."""
    return System("ergometer", elements=components or (Component("chair", "resources/Wheelchair.fmu",
                                                                  connectors=(Connector("v", "output"),)),),
                  connections=connections, annotations=annotations,
                  default_experiment=DefaultExperiment(0.0, 1.0, 1e-3))


def chair(*connectors: Connector, bindings: tuple[ParameterBinding, ...] = (),
          annotations: tuple[Annotation, ...] = ()) -> Component:
    return Component("chair", "resources/Wheelchair.fmu", connectors=connectors, parameter_bindings=bindings,
                     annotations=annotations)


def bound(*parameters: Parameter, prefix: str = "") -> ParameterBinding:
    return ParameterBinding(ParameterSet("chair", parameters), prefix=prefix)  # inline: the SSD is all there is


def with_experiment_annotation(system: System, annotation: Annotation) -> System:
    experiment = system.default_experiment
    assert experiment is not None
    return dataclasses.replace(system, default_experiment=dataclasses.replace(experiment, annotations=(annotation,)))


def with_old_substitute(system: System) -> System:
    """``system`` with the CAN drive's substitution inside the plant component, as RealDrive.ssd had it."""
    elements = tuple(dataclasses.replace(c, annotations=(OLD_SUBSTITUTE,)) if c.name == "plant" else c
                     for c in system.elements)
    return dataclasses.replace(system, elements=elements, annotations=())


USER = Component("user", "resources/User.fmu", connectors=(Connector("M_L", "output", "Real", "N.m"),
                                                           Connector("source", "output", "Integer")))
OMSIMULATOR_RULES = {
    "component annotation": (clean(chair(Connector("v", "output"), annotations=(OLD_SUBSTITUTE,))),
                             "OMSimulator aborts on annotations inside a component ('chair', type 'org.wcfmi')"),
    "String connector": (clean(chair(Connector("label", "output", "String"))),
                         "OMSimulator 3.0 imports no String connector (connector of 'chair' 'label')"),
    "Enumeration connector": (clean(chair(Connector("dynamics", "input", "Enumeration", enumeration="Dynamics"))),
                              "OMSimulator moves Enumeration values (connector of 'chair' 'dynamics') only where"),
    "untyped connector": (clean(chair(Connector("v", "output", None))),
                          "OMSimulator needs the type of connector of 'chair' 'v'"),
    "inout connector": (clean(chair(Connector("v", "inout"))), "OMSimulator imports no inout connector"),
    "types differ across a connection": (
        clean(USER, chair(Connector("M_L", "input", "Real", "N.m"), Connector("feed", "input", "Real")),
              connections=(Connection("user", "M_L", "chair", "M_L"), Connection("user", "source", "chair", "feed"))),
        "OMSimulator refuses a connection between types Integer and Real"),
    "String binding": (clean(chair(Connector("v", "output"), bindings=(bound(Parameter("label", "x", "String")),))),
                       "OMSimulator binds no String parameter ('label')"),
    "prefixed binding": (clean(chair(Connector("v", "output"), bindings=(bound(Parameter("m", 90.0, "Real"),
                                                                               prefix="chair."),))),
                         "OMSimulator ignores the binding's prefix 'chair.'"),
    "Enumeration binding": (clean(chair(Connector("v", "output"),
                                        bindings=(bound(Parameter("dynamics", "WSC", "Enumeration")),))),
                            "OMSimulator binds no Enumeration parameter ('dynamics')"),
    "no step size": (System("ergometer", elements=(chair(Connector("v", "output")),)),
                     "OMSimulator types the system from the oms:FixedStepMaster of its first annotation"),
}


def test_the_clean_system_of_the_rules_is_clean_for_both_tools() -> None:
    # The base every rule below breaks: without it, a rule's test could pass on another rule's problem.
    system = clean(USER, chair(Connector("M_L", "input", "Real", "N.m"), Connector("feed", "input", "Integer"),
                               bindings=(bound(Parameter("dynamics", 1, "Integer")),)),
                   connections=(Connection("user", "M_L", "chair", "M_L"),
                                Connection("user", "source", "chair", "feed")),
                   annotations=(can_drive_annotation("chair"),))
    assert omsimulator_problems(system) == [] and libcosim_problems(system) == []


@pytest.mark.parametrize("rule", OMSIMULATOR_RULES)
def test_each_omsimulator_rule_catches_exactly_what_breaks_it(rule: str) -> None:
    system, expected = OMSIMULATOR_RULES[rule]
    messages = [p.message for p in omsimulator_problems(system)]
    assert len(messages) == 1 and messages[0].startswith(expected), messages


def test_integer_to_enumeration_is_the_one_mixed_connection_omsimulator_takes() -> None:
    # System::addConnection allows Integer <-> Enumeration; the Enumeration connector itself is still reported.
    system = clean(USER, chair(Connector("feed", "input", "Enumeration", enumeration="Feed")),
                   connections=(Connection("user", "source", "chair", "feed"),))
    assert [p.message.split(" (")[0] for p in omsimulator_problems(system)] == ["OMSimulator moves Enumeration values"]


def enumeration_fmu() -> dict[str, FmuInterface]:
    return {"chair": FmuInterface("Wheelchair.fmu", {
        "dynamics": FmuVariable("dynamics", "input", "discrete", "Enumeration", items=(("WSL", 0), ("WSC", 1))),
        "M_L": FmuVariable("M_L", "input", "continuous", "Real", "N.m")})}


LIBCOSIM_RULES = {
    "no components": (System("ergometer", default_experiment=DefaultExperiment(0.0, 1.0, 1e-3)), None,
                      "libcosim needs at least one component (ssd:Elements)"),
    "untyped connector": (clean(chair(Connector("v", "output", None))), None,
                          "libcosim needs the type of connector chair.v"),
    "Enumeration connector": (clean(chair(Connector("dynamics", "input", "Enumeration", enumeration="Dynamics"))),
                              None, "libcosim aborts on Enumeration connectors (connector chair.dynamics)"),
    "Enumeration value in a later binding": (
        clean(chair(Connector("v", "output"), bindings=(bound(Parameter("m", 90.0, "Real", "kg")),
                                                        bound(Parameter("dynamics", "WSC", "Enumeration"))))),
        None, ("libcosim applies only the first parameter binding of 'chair'",  # and parses every one
               "libcosim aborts on Enumeration values (chair.dynamics)")),
    "prefixed binding": (clean(chair(Connector("v", "output"), bindings=(bound(Parameter("m", 90.0, "Real"),
                                                                               prefix="chair."),))),
                         None, "libcosim ignores the binding's prefix 'chair.' of 'chair'"),
    "OSP annotation not a fixed-step algorithm": (
        with_experiment_annotation(clean(), Annotation(OSP_TYPE, f'<osp:Algorithm xmlns:osp="{OSP}">'
                                                                 "<osp:VariableStepAlgorithm/></osp:Algorithm>")),
        None, "libcosim reads a com.opensimulationplatform annotation of the DefaultExperiment"),
    "connection to an Enumeration variable": (
        clean(USER, chair(Connector("dynamics", "input", "Integer")),
              connections=(Connection("user", "source", "chair", "dynamics"),)),
        enumeration_fmu(), "libcosim drops Enumeration variables: the connection to chair.dynamics fails to load"),
}


@pytest.mark.parametrize("rule", LIBCOSIM_RULES)
def test_each_libcosim_rule_catches_exactly_what_breaks_it(rule: str) -> None:
    system, fmus, expected = LIBCOSIM_RULES[rule]
    messages = [p.message for p in libcosim_problems(system, fmus)]
    starts = (expected,) if isinstance(expected, str) else expected
    assert len(messages) == len(starts) and all(m.startswith(e) for m, e in zip(messages, starts, strict=True)), \
        messages


# What libcosim itself does with each refused system, written by our writer beside an FMU that is not there: its
# parser reads the whole SSD before it looks for an FMU, so "no such FMU" means the SSD passed.
LIBCOSIM_LOAD = """
import sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy._internal import get_last_error_message
try:
    CosimExecution.from_ssp_file(sys.argv[1])
except AssertionError:
    print("refused:", get_last_error_message())
else:
    print("loaded")
"""
LIBCOSIM_DOES = {
    "untyped connector": "refused: A valid connector type was not found!",
    "Enumeration connector": "aborted: ssp_parser.cpp: Internal error: Don't know how to handle Enumeration type!",
    "Enumeration value in a later binding": "aborted: ssp_parser.cpp: Internal error",
    "OSP annotation not a fixed-step algorithm": "refused: Unknown algorithm: osp:VariableStepAlgorithm",
    "no components": "refused: No such node (ssd:Elements)",
}


def libcosim_does(system: System, folder: Path) -> str:
    """Load ``system`` in libcosim (its own process: it may abort); what happened, in one line."""
    ssd = folder / "SystemStructure.ssd"
    ssd.write_bytes(ssd_bytes(system))
    done = subprocess.run([sys.executable, "-c", LIBCOSIM_LOAD, str(ssd)], capture_output=True, text=True,
                          timeout=60, check=False)
    if done.returncode != 0:
        panic = re.search(r"(ssp_parser\.cpp):\d+: (.*)", done.stderr)
        return f"aborted: {panic[1]}: {panic[2]}" if panic else f"aborted ({done.returncode}): {done.stderr[-300:]}"
    return done.stdout.strip().splitlines()[-1]  # after libcosim's own log lines


@pytest.mark.parametrize("rule", LIBCOSIM_DOES)
def test_libcosimpy_refuses_or_aborts_on_what_each_libcosim_rule_reports(rule: str, tmp_path: Path) -> None:
    needs("libcosimpy")
    system, _, _ = LIBCOSIM_RULES[rule]
    assert libcosim_does(system, tmp_path) == LIBCOSIM_DOES[rule]


def test_libcosimpy_passes_the_clean_system_to_its_fmu_lookup(tmp_path: Path) -> None:
    needs("libcosimpy")
    outcome = libcosim_does(clean(chair(Connector("v", "output"), bindings=(bound(Parameter("m", 90.0, "Real")),))),
                            tmp_path)
    assert outcome.startswith("refused: ZIP file error") and "Wheelchair.fmu" in outcome, outcome


def test_libcosimpy_applies_a_prefixed_binding_as_if_it_had_no_prefix(ssp_copy: Path) -> None:
    # The prefixed-binding rule, held against libcosim: with prefix "seat_" the set's "m" names seat_m, which the
    # chair has not, yet libcosim sets the chair's m.
    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    ssd, ssv = ssp_copy / "SystemStructure.ssd", ssp_copy / "resources" / "everyday_chair.ssv"
    ssd.write_text(ssd.read_text(encoding="utf-8").replace('source="resources/everyday_chair.ssv"/>',
                                                           'source="resources/everyday_chair.ssv" prefix="seat_"/>'),
                   encoding="utf-8")
    ssv.write_text(ssv.read_text(encoding="utf-8").replace('<ssv:Real value="90.0" unit="kg"/>',
                                                           '<ssv:Real value="71.5" unit="kg"/>'), encoding="utf-8")
    execution = CosimExecution.from_ssp_file(str(ssd))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.step(1)
    chair = execution.slave_index_from_instance_name("chair")
    names = {v.name: v.reference for v in execution.slave_variables(chair)}
    assert observer.last_real_values(chair, [names[b"m"]]) == [71.5]


def test_realdrive_substitutes_from_the_system_where_omsimulator_ignores_it(ssp_dir: Path) -> None:
    # Issue 21: the plant's component-level <wcfmi:Substitute> aborted OMSimulator 3.0 (exit 134) while
    # omsimulator_problems returned [] for it. Now the system's annotations name the plant, after OMSimulator's
    # own (it reads the first only), and the old form is caught.
    system = load(ssp_dir, "RealDrive.ssd")
    assert can_drive_components(system.annotations) == ["plant"]
    assert all(not c.annotations for c in system.elements)
    text = (ssp_dir / "RealDrive.ssd").read_text(encoding="utf-8")
    system_annotations = text[text.index("</ssd:Connections>"):text.index("</ssd:System>")]
    assert system_annotations.index('type="org.openmodelica"') < system_annotations.index('type="org.wcfmi"')
    assert omsimulator_problems(system) == []
    old = with_old_substitute(system)
    assert [p.message.split(":")[0] for p in omsimulator_problems(old)] == [
        "OMSimulator aborts on annotations inside a component ('plant', type 'org.wcfmi')"]
    marked = [line.split()[0] for line in describe_ssp(ssp_dir, "RealDrive.ssd") if "run on the CAN drive" in line]
    assert marked == ["plant"]  # wcfmi info reads the substitute where the master does


def test_the_old_component_level_substitute_is_one_clear_line_when_read(ssp_copy: Path) -> None:
    (ssp_copy / "RealDrive.ssd").write_bytes(ssd_bytes(with_old_substitute(load(ssp_copy, "RealDrive.ssd"))))
    with pytest.raises(SspError) as raised:
        load(ssp_copy, "RealDrive.ssd")
    assert [p.message for p in raised.value.problems] == [
        "a component's org.wcfmi annotation belongs in the system's ssd:Annotations, naming the component "
        "(<wcfmi:Substitute component='NAME' kind='can-drive'/>): OMSimulator aborts on annotations inside a "
        "component"]


def test_a_substitute_naming_no_component_is_refused(ssp_copy: Path) -> None:
    path = ssp_copy / "RealDrive.ssd"
    path.write_text(path.read_text(encoding="utf-8").replace('component="plant"', 'component="motor"'),
                    encoding="utf-8")
    with pytest.raises(SspError) as raised:
        load(ssp_copy, "RealDrive.ssd")
    assert [p.message for p in raised.value.problems] == [
        'the org.wcfmi system annotation must be one <wcfmi:Substitute component="NAME" kind="can-drive"/> '
        'or one <wcfmi:Integration component="NAME" solver="cvode|euler|rk4" relativeTolerance="R" maxStep="H"/> '
        "(tolerance and step optional, positive) naming a component of the system"]


def test_selectors_are_bound_as_the_integer_value_of_their_item(ssp_dir: Path) -> None:
    # No ssv:String left in any parameter set (OMSimulator 3.0 binds none); a selector is the Integer of its item.
    for ssv in sorted((ssp_dir / "resources").glob("*.ssv")):
        text = ssv.read_text(encoding="utf-8")
        assert "<ssv:String" not in text and "<ssv:Enumeration" not in text, ssv.name
    estimator = load(ssp_dir, "Estimator.ssd")
    sets = [c.parameter_bindings[0].parameter_set for c in estimator.elements if c.name in ("chair", "caster")]
    values = {p.name: (p.type, p.value) for s in sets for p in s.parameters}
    assert values["dynamics"] == ("Integer", 1) and values["feed"] == ("Integer", 2)  # WSC, angle


def test_no_recording_sits_under_the_ssp_resources_the_user_fmu_carries_it(ssp_dir: Path) -> None:
    # OMSimulator's Python API reads every .csv under resources/ as a result table.
    assert [p.name for p in ssp_dir.rglob("*.csv")] == []
    with zipfile.ZipFile(ssp_dir / "resources" / "User.fmu") as fmu:
        carried = sorted(n.rsplit("/", 1)[1] for n in fmu.namelist() if "/recordings/data/" in n)
        licence = next(n for n in fmu.namelist() if n.endswith("/recordings/data/LICENSE.txt"))
        assert "Apache License" in fmu.read(licence).decode("utf-8")
    assert carried == ["LICENSE.txt", "NOTICE.txt", "pushrimkinetics_propulsion.csv"]


def test_parameter_sets_of_every_type_are_valid_ssp() -> None:
    parameters = (Parameter("p_Real", 1.5, "Real", "rad"), Parameter("p_Integer", 2, "Integer"),
                  Parameter("p_Boolean", True, "Boolean"), Parameter("p_String", "x", "String"),
                  Parameter("p_Enumeration", "WSL", "Enumeration"))
    document = ssv_bytes(ParameterSet("all", parameters))
    assert schema_problems(etree.ElementTree(etree.fromstring(document)), "all.ssv") == []
    assert b'<ssv:Enumeration value="WSL"/>' in document and b'<ssv:Integer value="2"/>' in document


@pytest.mark.parametrize("variant", VARIANTS)
def test_libcosimpy_loads_and_steps_every_variant_as_written(ssp_dir: Path, variant: str) -> None:
    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    system = load(ssp_dir, f"{variant}.ssd")
    execution = CosimExecution.from_ssp_file(str(ssp_dir / f"{variant}.ssd"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.num_slaves() == len(system.elements)
    assert execution.step(20)
    assert execution.status().current_time == 20 * 1_000_000  # ns: the step of the SSD's annotation
    chair = execution.slave_index_from_instance_name("chair")
    names = {v.name: v.reference for v in execution.slave_variables(chair)}
    assert b"dynamics" not in names  # libcosim drops Enumeration variables (see libcosim_problems)
    v, m = observer.last_real_values(chair, [names[b"v"], names[b"m"]])
    assert m == 90.0 and 0.0 <= v < 1.0  # the bound chair, starting from rest


# --- the wcfmi CLI on the same SSP: item names and user recordings as before -------------------------------------

def _run(ssp_dir: Path, out: Path, *params: str, variant: str = "SystemStructure", stop: str = "0.4") -> Any:
    from fmpy.util import read_csv

    from wcfmi import cli

    argv = ["run", str(ssp_dir), "--variant", variant, "--stop-time", stop, "--output", str(out)]
    assert cli.main([*argv, *(a for p in params for a in ("--param", p))]) == 0
    return read_csv(str(out))


def test_param_takes_the_item_name_of_a_selector(ssp_dir: Path, tmp_path: Path) -> None:
    # Pushes harder on the right: the curvilinear chair yaws, the straight-line one (dynamics = WSL) cannot.
    wsc = _run(ssp_dir, tmp_path / "wsc.csv", "user.M_peak_R=25")
    wsl = _run(ssp_dir, tmp_path / "wsl.csv", "user.M_peak_R=25", "chair.dynamics=WSL")
    assert abs(wsc["chair.omega"]).max() > 1e-3 and not wsl["chair.omega"].any()


def test_a_recording_path_plays_as_the_recording_the_fmu_carries(ssp_dir: Path, tmp_path: Path) -> None:
    # After the libcosimpy runs above, the FMUs' package is imported from a folder libcosim extracted and then
    # deleted: the carried recording is found in a copy that exists (playback.bundled_recording).
    from conftest import PROPULSION_CSV

    carried = _run(ssp_dir, tmp_path / "carried.csv", variant="Estimator", stop="0.3")
    path = str(PROPULSION_CSV)
    given = _run(ssp_dir, tmp_path / "given.csv", "user.recording=files", f"user.recording_L={path}",
                 f"user.recording_R={path}", variant="Estimator", stop="0.3")
    assert abs(carried["user.M_L"]).max() > 0.0
    for name in ("user.M_L", "user.M_R", "chair.v", "caster.phi_L"):
        assert (carried[name] == given[name]).all(), name
