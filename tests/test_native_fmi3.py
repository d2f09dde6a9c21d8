"""Issue 20, item 4: the native FMUs as FMI 3.0 (co-simulation, and Model Exchange for the continuous models).

Every native FMU is built as FMI 3.0 from the same variable table as its FMI 2.0 twin; fmpy validates it, and
the ergometer SSP run by the master with every native component an FMI 3.0 FMU (its FMI 3.0 component,
:mod:`wcfmi.master.fmi3`) equals the FMI 2.0 native run to the bit.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree.ElementTree import fromstring

import numpy as np
import pytest

from conftest import needs

needs("fmpy")

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi3 import FMU3Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from wcfmi.checkout import native_twins  # noqa: E402
from wcfmi.cli import main  # noqa: E402
from wcfmi.native.build import NativeFmu, build_all_variants, native_scripts, plan_platforms  # noqa: E402
from wcfmi.native.layout import fmu_class  # noqa: E402
from wcfmi.simulation import simulate  # noqa: E402
from wcfmi.ssp import load  # noqa: E402

NAMES = [fmu_class(script).__name__ for script in native_scripts()]


@pytest.fixture(scope="module")
def fmi3_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, NativeFmu]:
    """Every native FMU as FMI 3.0, by model name."""
    built = build_all_variants(tmp_path_factory.mktemp("fmi3"), variants=("fmi3",), portable=False)
    return {fmu.model: fmu for fmu in built}


def test_every_fmi3_fmu_passes_fmpy_validation(fmi3_fmus: dict[str, NativeFmu]) -> None:
    assert sorted(fmi3_fmus) == sorted(NAMES)
    for name, fmu in fmi3_fmus.items():
        assert validate_fmu(str(fmu.path)) == [], name
        assert fmu.standard == "3.0" and fmu.platforms == ("x86_64-linux",)
        assert fmu.kinds == ("CS+ME" if name in ("Wheelchair", "CasterEstimator") else "CS"), name
        with zipfile.ZipFile(fmu.path) as archive:
            assert f"binaries/x86_64-linux/{name}.so" in archive.namelist()
            assert "sources/buildDescription.xml" in archive.namelist()
            root = fromstring(archive.read("modelDescription.xml"))
        assert root.get("fmiVersion") == "3.0" and root.get("instantiationToken")
        assert root.find("ModelVariables/Float64[@causality='independent']") is not None  # time


def test_the_fmi3_description_keeps_every_variable_unit_and_range(fmi3_fmus: dict[str, NativeFmu],
                                                                   tmp_path: Path) -> None:
    """The Wheelchair's FMI 3.0 variables are its FMI 2.0 twin's: names, value references, causalities, units,
    ranges and starts; the enumeration is an Enumeration of the same items; the outputs are in ModelStructure."""
    from wcfmi.native.build import build_native_fmu

    two = read_model_description(str(build_native_fmu(Path("fmus/wheelchair.py"), tmp_path, portable=False)))
    three = read_model_description(str(fmi3_fmus["Wheelchair"].path))
    by_name = {v.name: v for v in three.modelVariables}
    for v in two.modelVariables:
        w = by_name[v.name]
        expected = {"Real": "Float64", "Integer": "Int32"}.get(v.type, v.type)
        assert (w.type, w.valueReference, w.causality, w.variability) == (expected, v.valueReference, v.causality,
                                                                           v.variability), v.name
        assert (w.unit, w.min, w.max, w.start) == (v.unit, v.min, v.max, v.start), v.name
    dynamics = by_name["dynamics"]
    assert [i.name for i in dynamics.declaredType.items] == ["WSC", "WSL", "IRE"]
    assert {u.variable.name for u in three.outputs} == {v.name for v in two.modelVariables if v.causality == "output"}
    assert three.coSimulation is not None and three.modelExchange is not None
    assert len(three.derivatives) == 7 and three.numberOfEventIndicators == 5
    assert three.instantiationToken != two.guid  # another FMU: a state of one is not the other's


def test_the_ergometer_on_fmi3_fmus_equals_the_fmi2_native_run_to_the_bit(
        ssp_dir: Path, fmi3_fmus: dict[str, NativeFmu], tmp_path: Path) -> None:
    # the master runs the FMI 3.0 twins itself (wcfmi.master.fmi3), from the same SSD and parameter sets
    system = load(ssp_dir)
    twins = native_twins(system, tmp_path / "native")
    assert sorted(fmu.stem for fmu in twins.values()) == ["Biofeedback", "CasterEstimator", "Compensator",
                                                         "MotorPlant", "User", "Wheelchair"]
    two = simulate(ssp_dir, stop_time=3.0, twins=twins).result
    fmi3 = {name: fmi3_fmus[fmu.stem].path for name, fmu in twins.items()}
    three = simulate(ssp_dir, stop_time=3.0, twins=fmi3).result
    assert two.names == three.names and len(two) == len(three) == 3001
    for name in two.names:
        assert np.array_equal(two[name], three[name]), f"{name}: first difference at row " \
            f"{int(np.argmax(two[name] != three[name]))}"
    assert np.ptp(two["chair.v"]) > 0.5  # the chair moved


def test_an_fmi3_error_names_the_fmi3_function_and_standard(fmi3_fmus: dict[str, NativeFmu],
                                                            tmp_path: Path) -> None:
    """The FMI 2.0 wrapper's entry check, under FMI 3.0's names: a step before initialization is refused."""
    fmu = fmi3_fmus["Wheelchair"].path
    md = read_model_description(str(fmu))
    messages: list[str] = []
    slave = FMU3Slave(guid=md.instantiationToken, unzipDirectory=extract(str(fmu), unzipdir=str(tmp_path / "w")),
                      modelIdentifier="Wheelchair", instanceName="chair")
    slave.instantiate(logMessage=lambda env, status, category, message: messages.append(message.decode()))
    with pytest.raises(Exception, match="fmi3DoStep failed"):
        slave.doStep(0.0, 1e-3)
    assert messages == ["Wheelchair 'chair': fmi3DoStep is not allowed in the state instantiated (FMI 3.0: only in "
                        "step complete)"]
    slave.freeInstance()


def test_wcfmi_build_native_says_what_it_built(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Item 3: one line per FMU: model, FMI version, CS or CS+ME, platforms, path (a model that is not continuous
    has no ``me/`` FMU and its FMI 3.0 one is CS: ``test_every_fmi3_fmu_passes_fmpy_validation``)."""
    out = tmp_path / "native"
    assert main(["build", "--native", "fmus/caster_estimator.py", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    platforms = [plan.platform for plan in plan_platforms() if plan.toolchain is not None]  # every one built here
    two, three = (" ".join(p.folder_for(standard) for p in platforms) for standard in ("2.0", "3.0"))
    assert lines == [f"CasterEstimator: FMI 2.0 CS {two} -> {out / 'CasterEstimator.fmu'}",
                     f"CasterEstimator: FMI 2.0 CS+ME {two} -> {out / 'me' / 'CasterEstimator.fmu'}",
                     f"CasterEstimator: FMI 3.0 CS+ME {three} -> {out / 'fmi3' / 'CasterEstimator.fmu'}"]
