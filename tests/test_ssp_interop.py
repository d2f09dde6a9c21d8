"""Issue 11 item 5: the repository's SSP loads in OMSimulator and libcosim without a workaround.

"identifiers that both accept for system, component and connector names; no String parameters where an Integer
or Enumeration does (a model selector is an enumeration); no parameter named like a path element of those tools;
recordings where no tool mistakes them for result tables (inside the FMU that plays them, for instance). Keep the
writer's output valid against the SSP 1.0 XSDs for every type."

OMSimulator is not installable here (its PyPI package downloads its binary from build.openmodelica.org at install
time): what its 3.0 importer refuses is checked by :func:`wcfmi.ssp.omsimulator_problems`, held against the cases
the issue reports. libcosim runs through libcosimpy.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import pytest
from lxml import etree

from conftest import needs

needs("fmpy")

from wcfmi.ssp import (  # noqa: E402
    Component,
    Connector,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    libcosim_problems,
    load,
    omsimulator_problems,
    read_fmu_interface,
    ssv_bytes,
    variants,
)
from wcfmi.ssp.xmlsafe import schema_problems  # noqa: E402

VARIANTS = ("SystemStructure", "Overground", "RealDrive", "Estimator")


def interfaces(folder: Path, system: System) -> dict[str, object]:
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
    system = System("ergometer", elements=(chair,), structure_name="ergometer-simulated-plant")
    assert [p.message for p in omsimulator_problems(system)] == [
        "OMSimulator needs identifiers: SSD name 'ergometer-simulated-plant' is not one",
        "OMSimulator needs identifiers: connector of 'chair' name 'v-x' is not one",
        "OMSimulator takes parameter name 'model' for a path element: rename it",
        "OMSimulator binds no String parameter ('model'): use Real, Integer or Boolean",
    ]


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
