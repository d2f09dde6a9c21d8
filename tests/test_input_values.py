"""Values given to unconnected inputs hold for the whole run, as in fmpy, OMSimulator and libcosim (issue 22).

An unconnected input of each FMI 2.0 type of the C test FMU ``Types`` (tests/data/fmi/types.c: every output
follows its input) is given a value by ``--param``, by an ``.ssv`` (``--parameter-set``) and by a binding in
an SSD; every recorded row equals ``fmpy.simulate_fmu`` with the same ``start_values``. A scenario of every
type (CSV and JSON, read as each input's type) overrides them from its first row on, the t = 0 row included, as
fmpy's ``input`` does; a value an input cannot take is one line naming file, line and value.
"""

from __future__ import annotations

import json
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


def test_an_ssv_enumeration_names_an_item_of_the_fmu(tmp_path, types_fmu):
    from wcfmi.ssp import validate

    bad = ParameterSet("inputs", (Parameter("u_e", "purple", "Enumeration"), Parameter("u_i", "blue", "Enumeration")))
    component = Component("Types", "resources/Types.fmu", parameter_bindings=(ParameterBinding(bad),))
    system = System("inputs", elements=(component,), default_experiment=DefaultExperiment(0.0, 1.0, 0.1))
    package = write_ssp(tmp_path / "inputs", [system], resources={"resources/Types.fmu": types_fmu})
    assert [p.message for p in validate(package)] == [
        "parameter 'u_e' of component 'Types': 'purple' is none of the items of the FMU's Enumeration "
        "(red, green, blue)",
        "parameter 'u_i' of component 'Types': the value is Enumeration but the FMU's variable is Integer"]


def test_a_pythonfmu_input_takes_its_value_with_and_without_the_binary(tmp_path):
    """The same through the pythonfmu slave in-process (PythonSlaveComponent) and through its binary."""
    pytest.importorskip("pythonfmu")
    from pythonfmu.builder import FmuBuilder

    fmu = Path(FmuBuilder.build_FMU(DATA / "py_types.py", dest=tmp_path))
    given = {"u_r": 1.25, "u_i": 5, "u_b": False, "u_s": "zz"}
    reference, texts = fmpy_run(fmu, 1.0, 0.1, **given)
    params = [a for n in given for a in ("--param", f"PyTypes.{n}={TEXT[n]}")]
    for flags in ((), ("--in-process",)):
        out = tmp_path / f"out{len(flags)}.csv"
        done = wcfmi_run(fmu, "--stop-time", "1", "--step", "0.1", "--output", out, *params, *flags)
        assert done.returncode == 0, done.stderr
        assert_equal_to_fmpy(Result.from_csv(out), "PyTypes", reference, texts)


# --- scenarios of every type, from the first row -------------------------------------------------------------

STEPS = {"u_r": (1.25, -0.5), "u_i": (5, -2), "u_b": (False, True), "u_e": (3, 2), "u_s": ("007", "world")}
"""Each input's value from t = 0 and from t = 0.5 s (a String that looks like a number stays text)."""
ITEMS = {3: "blue", 2: "green"}
"""The Enumeration's items by value (Types.xml), as the CSV scenario names them."""


def scenario_file(folder: Path, form: str) -> Path:
    """:data:`STEPS` as a scenario file: JSON, or CSV with Booleans as true/false and the Enumeration's items."""
    path = folder / f"steps.{form}"
    if form == "json":
        path.write_text(json.dumps({f"Types.{n}": [[0, a], [0.5, b]] for n, (a, b) in STEPS.items()}))
        return path

    def cell(name: str, value: object) -> str:
        return ITEMS[value] if name == "u_e" else str(value).lower() if isinstance(value, bool) else str(value)

    rows = [["time", *(f"Types.{n}" for n in STEPS)]]
    rows += [[t, *(cell(n, values[i]) for n, values in STEPS.items())] for i, t in enumerate(("0", "0.5"))]
    path.write_text("".join(",".join(row) + "\n" for row in rows))
    return path


@pytest.mark.parametrize("form", ["csv", "json"])
def test_a_scenario_of_every_type_equals_fmpy_from_the_first_row(tmp_path, types_fmu, form):
    """The scenario's values at t = 0 are in the t = 0 row, as fmpy's input; the String column as text."""
    out = tmp_path / "out.csv"
    done = wcfmi_run(types_fmu, "--stop-time", "1", "--step", "0.1", "--output", out,
                     "--scenario", scenario_file(tmp_path, form))
    assert done.returncode == 0, done.stderr
    numbers = [n for n in STEPS if n != "u_s"]
    dtype = [("time", np.float64), *((n, {"u_b": np.bool_, "u_r": np.float64}.get(n, np.int32)) for n in numbers)]
    signals = np.array([(t, *(STEPS[n][i] for n in numbers)) for t, i in ((0.0, 0), (0.5, 0), (0.5, 1), (1.0, 1))],
                       dtype=dtype)  # a step at 0.5 s (fmpy interpolates a continuous Real between two times)
    reference = fmpy.simulate_fmu(str(types_fmu), stop_time=1.0, output_interval=0.1, input=signals)
    result = Result.from_csv(out)
    assert np.array_equal(result["time"], reference["time"])
    for name in ("y_r", "y_i", "y_b", "y_e"):
        assert np.array_equal(result[f"Types.{name}"], reference[name]), name
    assert result["Types.y_i"][0] == 5 and result["Types.y_e"][0] == 1 + (3 + 2) % 3  # the t = 0 row
    held = [STEPS["u_s"][int(t > 0.5 - 1e-9)] for t in np.concatenate(([0.0], result["time"][:-1]))]
    assert list(result.array["Types.y_s"]) == [f"p{u}{n}" for n, u in enumerate(held)]  # y_s = p_s u_s n


def test_a_given_value_holds_until_a_scenario_changes_it(tmp_path, types_fmu):
    scenario = tmp_path / "later.csv"
    scenario.write_text("time,Types.u_r,Types.u_s\n0.5,-0.5,later\n")
    out = tmp_path / "out.csv"
    done = wcfmi_run(types_fmu, "--stop-time", "1", "--step", "0.1", "--output", out, "--scenario", scenario,
                     "--param", "Types.u_r=1.25", "--param", "Types.u_s=zz")
    assert done.returncode == 0, done.stderr
    result = Result.from_csv(out)
    t_last = np.concatenate(([0.0], result["time"][:-1]))  # the start of the step that made each row
    u = np.where(t_last < 0.5 - 1e-9, 1.25, -0.5)
    assert np.array_equal(result["Types.y_r"], 2 * u + t_last)  # y_r = p_r u_r + t
    assert list(result.array["Types.y_s"]) == [f"p{'zz' if t < 0.5 - 1e-9 else 'later'}{n}"
                                               for n, t in enumerate(t_last)]


@pytest.mark.parametrize(("name", "data", "expected"), [
    ("steps.csv", "time,Types.u_i\n0,2.5\n",
     "steps.csv:2: Types.u_i = '2.5' is not a whole number (the input is an Integer)"),
    ("steps.csv", "time,Types.u_b\n0,1\n1,maybe\n",
     "steps.csv:3: Types.u_b = 'maybe' is not a Boolean (true, false, 1 or 0)"),
    ("steps.csv", "time,Types.u_r\n0,hello\n", "steps.csv:2: Types.u_r = 'hello' is not a number"),
    ("steps.json", '{"Types.u_b": [[0, true], [1, null]]}',
     "steps.json: Types.u_b = None at t = 1 s is not a number or a text"),
    ("steps.json", '{"Types.u_e": [[0, "purple"]]}',
     "steps.json: Types.u_e = 'purple' at t = 0 s is not a number nor an item (red, green, blue)"),
])
def test_a_scenario_value_its_input_cannot_take_is_one_line(tmp_path, types_fmu, name, data, expected):
    scenario = tmp_path / name
    scenario.write_text(data)
    done = wcfmi_run(types_fmu, "--output", tmp_path / "out.csv", "--scenario", scenario)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.splitlines() == [f"wcfmi: error: {tmp_path / expected}"]
    assert not (tmp_path / "out.csv").exists()
