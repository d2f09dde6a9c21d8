"""FMI 3.0 co-simulation FMUs on the master: every type, arrays, Binary, and systems mixing FMI 2.0 and 3.0.

The FMUs are tiny C FMUs compiled here (tests/data/fmi: frame3.c with types3.c and ball3.c against fmpy's FMI 3.0
headers; types.c on the FMI 2.0 frame). Each runs through ``wcfmi run`` and equals ``fmpy.simulate_fmu`` to the bit
on the same grid; a mixed SSP equals the same system stepped by hand with fmpy's FMU2Slave and FMU3Slave.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from wcfmi.errors import MasterError, StepError  # noqa: E402
from wcfmi.master import Execution, FmuComponent, Recorder, Scenario  # noqa: E402
from wcfmi.master.fmi3 import Fmi3Component, scalars  # noqa: E402
from wcfmi.master.system import fmu_system  # noqa: E402
from wcfmi.results import Result  # noqa: E402

DATA = Path(__file__).parent / "data" / "fmi"
sys.path.insert(0, str(DATA))
from build import build  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="the C test FMUs need gcc")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``Types3.fmu``, ``Ball3.fmu`` (FMI 3.0) and ``Types.fmu`` (FMI 2.0), compiled once."""
    out = tmp_path_factory.mktemp("fmi3_fmus")
    return {name: build(name, out) for name in ("Types3", "Ball3", "Types")}


def wcfmi_run(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """``wcfmi run ARGS`` in a new process."""
    return subprocess.run([sys.executable, "-m", "wcfmi.cli", "run", *map(str, args)], capture_output=True,
                          text=True, env=dict(os.environ), timeout=120)


def fmpy_run(fmu: Path, stop: float, step: float, **start: Any) -> tuple[np.ndarray, dict[str, list[str]]]:
    """fmpy.simulate_fmu's result and, read after each step, the String and Binary outputs (fmpy records neither)."""
    md = fmpy.read_model_description(str(fmu))
    texts = [v for v in md.modelVariables if v.causality == "output" and v.type in ("String", "Binary")]
    read: dict[str, list[str]] = {v.name: [] for v in texts}

    def after(time: float, recorder: Any) -> bool:
        for v in texts:
            value = getattr(recorder.fmu, f"get{v.type}")([v.valueReference])[0]
            read[v.name].append(value.hex() if v.type == "Binary" else value)
        return True

    result = fmpy.simulate_fmu(str(fmu), stop_time=stop, output_interval=step, start_values=start,
                               step_finished=after if texts else None)
    return result, read


def assert_equal_to_fmpy(result: Result, component: str, reference: np.ndarray, texts: dict[str, list[str]]) -> None:
    """Every recorded value of ``reference`` (arrays element by element) and every text equal, exactly."""
    assert np.array_equal(result["time"], reference["time"])
    for name in reference.dtype.names[1:]:
        values = reference[name].reshape(len(reference), -1)
        columns = [c for c in result.names if c == f"{component}.{name}" or c.startswith(f"{component}.{name}[")]
        assert len(columns) == values.shape[1], name
        for j, column in enumerate(columns):  # row-major, as the FMU lays them out
            assert np.array_equal(result.array[column], values[:, j]), column
    for name, values in texts.items():
        assert list(result.array[f"{component}.{name}"][1:]) == values, name  # fmpy reads after each step


def test_every_fmi3_type_array_and_binary_equals_fmpy_to_the_bit(tmp_path, fmus):
    out = tmp_path / "out.csv"
    done = wcfmi_run(fmus["Types3"], "--stop-time", "2", "--step", "0.1", "--output", out,
                     "--param", "Types3.p_f64=3.5", "--param", "Types3.k=7", "--param", "Types3.p_s=q",
                     "--param", "Types3.p_bin=cdef", "--param", "Types3.u_u8=240", "--param", "Types3.u_e=green")
    assert done.returncode == 0, done.stderr
    reference, texts = fmpy_run(fmus["Types3"], 2.0, 0.1, p_f64=3.5, k=7, p_s="q", p_bin="cdef", u_u8=240,
                                u_e=2)
    result = Result.from_csv(out)
    assert_equal_to_fmpy(result, "Types3", reference, texts)
    assert [n for n in result.names if n.startswith("Types3.y_a")] == [
        f"Types3.y_a[{i},{j}]" for i in (1, 2) for j in (1, 2, 3)]
    assert result.array["Types3.y_u8"][-1] == 240 + 20 - 256  # a UInt8 wraps in the FMU, never in the master
    assert result.array["Types3.y_bin"][-1] == "cdef" + bytes([1 + 20, 2 + 20]).hex()
    assert result.array["Types3.y_u64"][-1] == 2 ** 50 + 20  # a UInt64 past int32, exact below 2^53


def test_every_fmi3_type_in_a_mat_file_with_its_dtype(tmp_path, fmus):
    out = tmp_path / "out.mat"
    done = wcfmi_run(fmus["Types3"], "--stop-time", "1", "--step", "0.1", "--output", out)
    assert done.returncode == 0, done.stderr
    reference, texts = fmpy_run(fmus["Types3"], 1.0, 0.1)
    result = Result.from_mat(out)
    assert_equal_to_fmpy(result, "Types3", reference, texts)
    for name in ("y_f32", "y_i8", "y_u16", "y_i64", "y_u64"):
        assert result.array.dtype[f"Types3.{name}"] == reference.dtype[name], name


def test_a_bouncing_ball_in_fmi3_equals_fmpy_to_the_bit(tmp_path, fmus):
    out = tmp_path / "ball.csv"
    done = wcfmi_run(fmus["Ball3"], "--output", out, "--param", "Ball3.e=0.8")
    assert done.returncode == 0, done.stderr
    reference, _ = fmpy_run(fmus["Ball3"], 3.0, 0.01, e=0.8)
    result = Result.from_csv(out)
    assert_equal_to_fmpy(result, "Ball3", reference, {})
    first = result["time"][np.argmax(result.array["Ball3.bounces"] > 0)]
    assert abs(first - np.sqrt(2 * 1.0 / 9.81)) < 0.011  # the first contact: h = 1 m fallen under g, within a step
    assert (result["Ball3.h"] >= 0).all()


def test_an_fmi3_fmu_that_asks_to_terminate_ends_the_run_at_that_step_as_in_fmpy(tmp_path, fmus):
    """Ball3 with max_bounces = 2: terminateSimulation in the step of the second bounce; the point at its end last."""
    out = tmp_path / "ball.csv"
    done = wcfmi_run(fmus["Ball3"], "--output", out, "--param", "Ball3.max_bounces=2")
    assert done.returncode == 0, done.stderr
    assert "Ball3 ended the run at t = " in done.stdout
    reference, _ = fmpy_run(fmus["Ball3"], 3.0, 0.01, max_bounces=2)
    result = Result.from_csv(out)
    assert_equal_to_fmpy(result, "Ball3", reference, {})
    assert result.array["Ball3.bounces"][-1] == 2 and result.array["Ball3.bounces"][-2] == 1
    assert result["time"][-1] < 2.0


def test_an_event_asked_for_is_said_once_and_an_early_return_not_allowed_fails_in_one_line(fmus, caplog):
    ball = Fmi3Component("ball", fmus["Ball3"], parameters={"protest": 1})
    with caplog.at_level("WARNING", logger="wcfmi.master.fmu.ball"), Execution([ball], [], step=0.01) as execution:
        execution.run(1.0)
    said = [r.getMessage() for r in caplog.records if "event handling" in r.getMessage()]
    assert len(said) == 1 and said[0].startswith("ball: fmi3DoStep asks for event handling at t = 0.46 s")
    ball = Fmi3Component("ball", fmus["Ball3"], parameters={"protest": 2})
    with (Execution([ball], [], step=0.01) as execution,
          pytest.raises(StepError, match=r"fmi3DoStep returned early at t = 0\.46 s: the master runs FMI 3\.0 "
                                         "co-simulation without clocks, scheduled execution, event mode or early")):
        execution.run(1.0)


def test_connections_and_a_scenario_carry_every_fmi3_type(fmus):
    """a's outputs drive b's inputs, every type and the array; a scenario sets a's Int8, UInt64, Binary, array."""
    a, b = Fmi3Component("a", fmus["Types3"]), Fmi3Component("b", fmus["Types3"])
    kinds = ["f64", "f32", "i8", "u8", "i16", "u16", "i32", "u32", "i64", "u64", "b", "e", "s", "bin"]
    links = [("a", f"y_{k}", "b", f"u_{k}") for k in kinds]
    links += [("a", f"y_a[{i},{j}]", "b", f"u_a[{i},{j}]") for i in (1, 2) for j in (1, 2, 3)]
    given = {"a.u_i8": -100, "a.u_u64": 2 ** 52, "a.u_bin": "ff", "a.u_a[2,3]": 0.25}
    scenario = Scenario(lambda t: given if t > 0.25 else {}, list(given))
    recorder = Recorder()
    with Execution([a, b], links, step=0.1) as execution:
        execution.run(0.5, observers=[recorder], manipulators=[scenario])
    r = recorder.result()
    n = np.arange(len(r))
    assert np.array_equal(r.array["b.y_i8"], r.array["a.y_i8"] - n)
    assert np.array_equal(r.array["b.y_u64"], r.array["a.y_u64"] + n.astype(np.uint64))
    assert np.array_equal(r.array["b.y_f32"], np.float32(1.5) * r.array["a.y_f32"] + n.astype(np.float32))
    assert np.array_equal(r.array["b.y_a[2,3]"], (n + 1) * r.array["a.y_a[2,3]"] + 3 + 2)
    assert r.array["a.y_i8"][-1] == -100 - 5 and r.array["a.y_u64"][-1] == 2 ** 52 + 5
    assert r.array["a.y_bin"][-1] == "ab" + bytes([0xff + 5 - 256]).hex()
    assert r.array["b.y_bin"][-1] == "ab" + bytes((x + 5) % 256 for x in bytes.fromhex(r.array["a.y_bin"][-1]))\
        .hex()
    assert r.array["a.y_a[2,3]"][-1] == 6 * 0.25 + 5


def test_fmi2_real_to_fmi3_float32_and_integers_convert_and_a_lossy_one_is_refused(fmus):
    """Real -> Float32 rounds to the nearest float32; Integer -> Int8 carries whole values; Real 1.1 -> UInt8 fails."""
    two, three = FmuComponent("two", fmus["Types"]), Fmi3Component("three", fmus["Types3"])
    recorder = Recorder()
    with Execution([two, three], [("two", "y_r", "three", "u_f32"), ("two", "y_i", "three", "u_i8")],
                   step=0.1) as execution:
        execution.run(0.5, observers=[recorder])
    r = recorder.result()
    n = np.arange(len(r))
    assert np.array_equal(r.array["three.y_f32"], np.float32(1.5) * r.array["two.y_r"].astype(np.float32)
                          + n.astype(np.float32))
    assert np.array_equal(r.array["three.y_i8"], r.array["two.y_i"] - n)
    two, three = FmuComponent("two", fmus["Types"]), Fmi3Component("three", fmus["Types3"])
    with (Execution([two, three], [("two", "y_r", "three", "u_u8")], step=0.1) as execution,
          pytest.raises(StepError, match=r"u_u8 = 1\.1 does not fit UInt8 \(whole numbers 0 to 255\)")):
        execution.run(0.5)  # y_r = 2 * 0.5 + t_last: 1.1 after the second step
    three = Fmi3Component("three", fmus["Types3"])  # 2^63 is past Int64's max, which float64 rounds up to it
    with (Execution([three], [], step=0.1) as execution,
          pytest.raises(StepError, match=r"u_i64 = 9\.223372036854776e\+18 does not fit Int64 \(whole numbers "
                                         r"-9223372036854775808 to 9223372036854775807\)")):
        execution.run(0.5, manipulators=[Scenario(lambda t: {"three.u_i64": 2.0 ** 63}, ["three.u_i64"])])


def test_a_string_to_a_binary_is_refused_and_an_array_flattens_row_major(fmus):
    a, b = Fmi3Component("a", fmus["Types3"]), Fmi3Component("b", fmus["Types3"])
    try:
        with pytest.raises(MasterError, match="a String output to a Binary input"):
            Execution([a, b], [("a", "y_s", "b", "u_bin")], step=0.1)
        assert [s.name for s in scalars([a.variables["u_a"]])] == ["u_a[1,1]", "u_a[1,2]", "u_a[1,3]", "u_a[2,1]",
                                                                   "u_a[2,2]", "u_a[2,3]"]
        assert list(a.inputs[[a.input_names.index(f"u_a[{i},{j}]") for i in (1, 2) for j in (1, 2, 3)]]) == [
            1, 2, 3, 4, 5, 6]
    finally:
        a.close()
        b.close()


def test_an_fmi3_fmu_with_a_clock_or_scheduled_execution_only_is_one_line(tmp_path, fmus):
    import zipfile

    with zipfile.ZipFile(fmus["Ball3"]) as archive:
        xml = archive.read("modelDescription.xml").decode()
        binary = archive.read("binaries/x86_64-linux/Ball3.so")
    cases = {"clock": xml.replace('<Int32 name="bounces"', '<Clock name="tick" valueReference="9" causality="input" '
                                  'intervalVariability="triggered"/>\n    <Int32 name="bounces"'),
             "scheduled": xml.replace("<CoSimulation", "<ScheduledExecution").replace(
                 'canHandleVariableCommunicationStepSize="true" hasEventMode="false"', "")}
    for case, text in cases.items():
        fmu = tmp_path / f"{case}.fmu"
        with zipfile.ZipFile(fmu, "w") as archive:
            archive.writestr("modelDescription.xml", text)
            archive.writestr("binaries/x86_64-linux/Ball3.so", binary)
        with pytest.raises(MasterError, match="without clocks, scheduled execution, event mode or early return"
                           ) as caught:
            fmu_system(fmu)
        assert ("clocks (tick)" if case == "clock" else "scheduled execution only") in str(caught.value)
    done = wcfmi_run(tmp_path / "clock.fmu", "--output", tmp_path / "clock.csv")
    assert done.returncode == 2 and "Traceback" not in done.stderr and done.stderr.count("\n") == 1, done.stderr


def _by_hand(fmus: dict[str, Path], stop: float, h: float) -> dict[str, list[float]]:
    """a3 (FMI 3.0) -> b2 (FMI 2.0) -> c3 (FMI 3.0), Gauss-Seidel in that order, stepped with fmpy's own classes."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    instances: dict[str, Any] = {}
    for name, fmu in (("a3", fmus["Types3"]), ("b2", fmus["Types"]), ("c3", fmus["Types3"])):
        md = fmpy.read_model_description(str(fmu))
        folder = fmpy.extract(str(fmu))
        cls = FMU3Slave if md.fmiVersion == "3.0" else FMU2Slave
        instances[name] = cls(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=name)
        instances[name].instantiate()
    a3, b2, c3 = instances["a3"], instances["b2"], instances["c3"]
    b2.setupExperiment(startTime=0.0)
    a3.setFloat64([1], [3.5])  # the SSP's parameter binding: ssv:Real on a Float64, ssv:Integer on an Int32
    a3.setInt32([26], [7])
    for fmu in (a3, b2, c3):
        fmu.enterInitializationMode()
    record: dict[str, list[float]] = {"b2.y_r": [], "b2.y_i": [], "c3.y_f32": [], "c3.y_i64": [], "c3.y_f64": []}

    def links() -> None:  # a3 -> b2 after a3, b2 -> c3 after b2 (Gauss-Seidel)
        b2.setReal([1], a3.getFloat64([3]))   # Float64 -> Real
        b2.setInteger([1], [int(v) for v in a3.getInt16([11])])  # Int16 -> Integer

    def links_c() -> None:
        c3.setFloat64([2], [a3.getFloat64([28], nValues=6)[5]])  # y_a[2,3]: an array's element
        c3.setFloat32([4], b2.getReal([2]))  # Real -> Float32, rounded as a C float
        c3.setInt64([18], b2.getInteger([2]))  # Integer -> Int64

    def sample() -> None:
        record["b2.y_r"] += b2.getReal([2])
        record["b2.y_i"] += b2.getInteger([2])
        record["c3.y_f32"] += c3.getFloat32([5])
        record["c3.y_i64"] += c3.getInt64([19])
        record["c3.y_f64"] += c3.getFloat64([3])

    a3.exitInitializationMode()
    links()
    b2.exitInitializationMode()
    links_c()
    c3.exitInitializationMode()
    sample()
    for k in range(round(stop / h)):
        t = k * h
        a3.doStep(t, h)
        links()
        b2.doStep(t, h)
        links_c()
        c3.doStep(t, h)
        sample()
    for fmu in (a3, b2, c3):
        fmu.terminate()
        fmu.freeInstance()
    return record


def test_a_mixed_ssp_of_fmi2_and_fmi3_equals_the_system_stepped_by_hand_with_fmpy(tmp_path, fmus):
    from wcfmi.ssp import (
        Component,
        Connection,
        Connector,
        DefaultExperiment,
        Parameter,
        ParameterBinding,
        ParameterSet,
        System,
        write_ssp,
    )

    def ends(names: list[tuple[str, str, str]]) -> tuple[Connector, ...]:  # SSP 1.0 types on FMI 3.0 variables
        return tuple(Connector(n, kind, kind_of) for n, kind, kind_of in names)

    binding = ParameterBinding(ParameterSet("a3", (Parameter("p_f64", 3.5, "Real"), Parameter("k", 7, "Integer"))))
    a3 = Component("a3", "resources/Types3.fmu", connectors=ends([("y_f64", "output", "Real"),
                                                                  ("y_i16", "output", "Integer"),
                                                                  ("y_a[2,3]", "output", "Real")]),
                   parameter_bindings=(binding,))
    b2 = Component("b2", "resources/Types.fmu", connectors=ends([("u_r", "input", "Real"), ("u_i", "input", "Integer"),
                                                                ("y_r", "output", "Real"),
                                                                ("y_i", "output", "Integer")]))
    c3 = Component("c3", "resources/Types3.fmu", connectors=ends([("u_f32", "input", "Real"),
                                                                  ("u_i64", "input", "Integer"),
                                                                  ("u_f64", "input", "Real")]))
    system = System("mixed", elements=(a3, b2, c3),
                    connections=(Connection("a3", "y_f64", "b2", "u_r"), Connection("a3", "y_i16", "b2", "u_i"),
                                 Connection("b2", "y_r", "c3", "u_f32"), Connection("b2", "y_i", "c3", "u_i64"),
                                 Connection("a3", "y_a[2,3]", "c3", "u_f64")),
                    default_experiment=DefaultExperiment(0.0, 1.0, 0.1))
    package = write_ssp(tmp_path / "mixed.ssp", [system],
                        resources={f"resources/{n}.fmu": fmus[n] for n in ("Types3", "Types")})
    out = tmp_path / "out.csv"
    done = wcfmi_run(package, "--output", out)
    assert done.returncode == 0, done.stderr
    result = Result.from_csv(out)
    expected = _by_hand(fmus, 1.0, 0.1)
    assert len(result) == 11
    for name, values in expected.items():
        assert np.array_equal(result[name], np.array(values, dtype=np.float64)), name
    assert ctypes.c_float(result["b2.y_r"][3]).value != result["b2.y_r"][3]  # the Float32 input did round


def test_an_array_parameter_is_its_values_and_a_wrong_count_is_one_line(fmus):
    a = Fmi3Component("a", fmus["Types3"], parameters={"u_a": "6 5 4 3 2 1"})
    recorder = Recorder()
    with Execution([a], [], step=0.1) as execution:
        execution.run(0.1, observers=[recorder])
    r = recorder.result()
    assert [r.array[f"a.y_a[{i},{j}]"][-1] for i in (1, 2) for j in (1, 2, 3)] == [
        2 * u + 3 * i + j for i, j, u in zip((0, 0, 0, 1, 1, 1), (0, 1, 2) * 2, (6, 5, 4, 3, 2, 1), strict=True)]
    with pytest.raises(MasterError, match=r"variable u_a: 6 values expected \(2x3\), got 2: '1 2'"):
        Fmi3Component("b", fmus["Types3"], parameters={"u_a": "1 2"})


def test_a_scenario_file_sets_fmi3_inputs_by_type_item_and_array_element(tmp_path, fmus):
    """The columns: an Int8 past its range in the FMU's own arithmetic, a Binary in hex, an array's element, an
    Enumeration by item, a UInt64, a Boolean; held from 0.25 s, so the step from 0.3 s takes the second row."""
    scenario = tmp_path / "scenario.csv"
    scenario.write_text('time,Types3.u_i8,Types3.u_bin,"Types3.u_a[1,2] [m]",Types3.u_e,Types3.u_u64,Types3.u_b\n'
                        "0,1,00,10,blue,5,false\n0.25,-128,ff,20.5,red,6,true\n", encoding="utf-8")
    out = tmp_path / "out.csv"
    done = wcfmi_run(fmus["Types3"], "--stop-time", "0.5", "--step", "0.1", "--scenario", scenario, "--output", out)
    assert done.returncode == 0, done.stderr
    r = Result.from_csv(out)
    n = np.arange(len(r))
    late = r["time"] > 0.35
    assert list(r["Types3.y_i8"]) == [int(np.int8(u - k)) for u, k in zip(np.where(late, -128, 1), n, strict=True)]
    assert list(r.array["Types3.y_bin"]) == ["ab" + bytes([(u + k) % 256]).hex()
                                             for u, k in zip(np.where(late, 0xff, 0), n, strict=True)]
    assert np.array_equal(r["Types3.y_a[1,2]"], (n + 1) * np.where(late, 20.5, 10.0) + 1)
    assert np.array_equal(r["Types3.y_e"], 1 + (np.where(late, 1, 3) + n) % 3)
    assert np.array_equal(r["Types3.y_u64"], np.where(late, 6, 5) + n)
    assert np.array_equal(r["Types3.y_b"], np.where(late, 1, 0) ^ (n % 2))


def test_a_parameter_set_file_sets_fmi3_parameters_binary_and_enumeration_items(tmp_path, fmus):
    ssv = tmp_path / "p.ssv"
    values = {"p_f64": ("Real", "4.5"), "k": ("Integer", "9"), "p_bin": ("Binary", "beef"),
              "u_e": ("Enumeration", "blue"), "p_s": ("String", "z")}
    ssv.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv='
                   '"http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">'
                   "<ssv:Parameters>" + "".join(f'<ssv:Parameter name="{n}"><ssv:{t} value="{v}"/></ssv:Parameter>'
                                                 for n, (t, v) in values.items())
                   + "</ssv:Parameters></ssv:ParameterSet>\n", encoding="utf-8")
    out = tmp_path / "out.csv"
    done = wcfmi_run(fmus["Types3"], "--stop-time", "1", "--step", "0.1", "--parameter-set", ssv, "--output", out)
    assert done.returncode == 0, done.stderr
    reference, texts = fmpy_run(fmus["Types3"], 1.0, 0.1, p_f64=4.5, k=9, p_bin="beef", u_e=3, p_s="z")
    assert_equal_to_fmpy(Result.from_csv(out), "Types3", reference, texts)
    assert texts["y_bin"][0].startswith("beef")


def test_a_uint64_past_2_to_the_53_is_rounded_and_said_once(fmus, caplog):
    a = Fmi3Component("a", fmus["Types3"], parameters={"u_u64": 2 ** 60})
    recorder = Recorder()
    with caplog.at_level("WARNING", logger="wcfmi.master.fmu.a"), Execution([a], [], step=0.1) as execution:
        execution.run(0.3, observers=[recorder])
    said = [r.getMessage() for r in caplog.records if "2^53" in r.getMessage()]
    assert said == ["a: a UInt64 value beyond 2^53 is recorded and passed on rounded to a float64"]
    assert list(recorder.result().array["a.y_u64"]) == [2 ** 60] * 4  # 2^60 + n rounds to 2^60


@pytest.mark.parametrize("name", ["Types3", "Ball3"])
def test_an_fmi3_co_simulation_state_restored_steps_again_to_the_bit(fmus, name):
    # before: no save_state on Fmi3Component (the test FMUs' state functions answered fmi3Error)
    component = Fmi3Component("c", fmus[name])
    try:
        component.enter_initialization(0.0)
        component.exit_initialization()
        for k in range(30):
            component.do_step(k * 0.01, 0.01)
        saved = component.save_state()
        first = []
        for k in range(30, 80):
            component.do_step(k * 0.01, 0.01)
            first.append(component.outputs.tolist())
        component.restore_state(saved)
        again = []
        for k in range(30, 80):
            component.do_step(k * 0.01, 0.01)
            again.append(component.outputs.tolist())
        assert again == first and first[0] != first[-1]
    finally:
        component.close()


def test_an_fmi3_end_of_run_names_fmi3_do_steps_flag(fmus):
    ball = Fmi3Component("ball", fmus["Ball3"], parameters={"max_bounces": 2})
    # before: "(terminateSimulation)" with no function; FMI 2.0's "(fmi2Terminated)" is no FMI 3.0 word
    with Execution([ball], [], step=0.01) as execution:
        execution.run(3.0)
    assert execution.ended is not None
    assert str(execution.ended).endswith("s (fmi3DoStep's terminateSimulation)")
