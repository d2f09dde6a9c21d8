"""Values given to unconnected inputs hold for the whole run, as in fmpy, OMSimulator and libcosim (issue 22).

An unconnected input of each FMI 2.0 type of the C test FMU ``Types`` (tests/data/fmi/types.c: every output
follows its input) is given a value by ``--param``, by an ``.ssv`` (``--parameter-set``) and by a binding in
an SSD; every recorded row equals ``fmpy.simulate_fmu`` with the same ``start_values``.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from wcfmi.results import Result  # noqa: E402
from wcfmi.ssp import (  # noqa: E402
    Component,
    DefaultExperiment,
    Parameter,
    ParameterBinding,
    ParameterSet,
    System,
    ssv_bytes,
    write_ssp,
)

DATA = Path(__file__).parent / "data" / "fmi"
sys.path.insert(0, str(DATA))
from build import build  # noqa: E402

from test_fmi_types import assert_equal_to_fmpy, fmpy_run, wcfmi_run  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="the C test FMUs need gcc")

GIVEN = {"u_r": 1.25, "u_i": 5, "u_b": False, "u_s": "zz", "u_e": 3}
"""A value for each input, none its start (0.5, 7, true, "u", 1)."""
TYPES = {"u_r": "Real", "u_i": "Integer", "u_b": "Boolean", "u_s": "String", "u_e": "Enumeration"}
TEXT = {"u_r": "1.25", "u_i": "5", "u_b": "false", "u_s": "zz", "u_e": "blue"}
"""The values as a user types them (the Enumeration as its item's name)."""


@pytest.fixture(scope="module")
def types_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build("Types", tmp_path_factory.mktemp("types"))


def given_set(*names: str) -> ParameterSet:
    """The values of ``names`` (all the inputs by default) as a parameter set of their FMI types."""
    return ParameterSet("inputs", tuple(Parameter(n, TEXT[n] if TYPES[n] == "Enumeration" else GIVEN[n], TYPES[n])
                                        for n in names or GIVEN))


def ssv_set(*names: str) -> ParameterSet:
    """:func:`given_set`, with the Enumeration as the ``ssv:Integer`` that libcosim and OMSimulator set."""
    return ParameterSet("inputs", tuple(Parameter(n, GIVEN[n], "Integer" if TYPES[n] == "Enumeration" else TYPES[n])
                                        for n in names or GIVEN))


def run_and_compare(tmp_path: Path, fmu: Path, *args: str | Path, names: tuple[str, ...] = tuple(GIVEN),
                    run: Path | None = None) -> Result:
    """``wcfmi run`` of ``run`` (default ``fmu``) with ``args`` equals fmpy's run of ``fmu`` given ``names``."""
    out = tmp_path / "out.csv"
    done = wcfmi_run(run or fmu, "--stop-time", "1", "--step", "0.1", "--output", out, *args)
    assert done.returncode == 0, done.stderr
    reference, texts = fmpy_run(fmu, 1.0, 0.1, **{n: GIVEN[n] for n in names})
    result = Result.from_csv(out)
    assert_equal_to_fmpy(result, "Types", reference, texts)
    return result


@pytest.mark.parametrize("name", list(GIVEN))
def test_a_param_on_an_unconnected_input_holds_for_the_whole_run(tmp_path, types_fmu, name):
    result = run_and_compare(tmp_path, types_fmu, "--param", f"Types.{name}={TEXT[name]}", names=(name,))
    if name == "u_r":  # the report of issue 22: 0.0 (the start) on every row, where fmpy has 1.25
        assert np.array_equal(result["Types.y_r"], 2 * 1.25 + np.concatenate(([0.0], result["time"][:-1])))


def test_a_parameter_set_file_gives_every_input_its_value(tmp_path, types_fmu):
    ssv = tmp_path / "inputs.ssv"
    ssv.write_bytes(ssv_bytes(ssv_set()))
    run_and_compare(tmp_path, types_fmu, "--parameter-set", ssv)
    ssv.write_bytes(ssv_bytes(given_set()))  # the same with ssv:Enumeration
    run_and_compare(tmp_path, types_fmu, "--parameter-set", f"Types={ssv}")


@pytest.mark.parametrize("source", [None, "resources/inputs.ssv"])
def test_an_ssd_binding_on_an_unconnected_input_holds_for_the_whole_run(tmp_path, types_fmu, source):
    """A binding inline or in an .ssv; the Enumeration as the ssv:Integer that libcosim and OMSimulator read."""
    component = Component("Types", "resources/Types.fmu",
                          parameter_bindings=(ParameterBinding(ssv_set(), source=source),))
    system = System("inputs", elements=(component,), default_experiment=DefaultExperiment(0.0, 1.0, 0.1))
    package = write_ssp(tmp_path / "inputs.ssp", [system], resources={"resources/Types.fmu": types_fmu})
    run_and_compare(tmp_path, types_fmu, run=package)
