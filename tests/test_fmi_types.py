"""Anyone's FMUs on the master: every FMI 2.0 type, the standard's status semantics, legal call sequences only.

The FMUs are built here: tiny C FMUs (tests/data/fmi/*.c, compiled with gcc against fmpy's headers) that
track the standard's state machine and write every call to a trace file (``TINYFMU_TRACE``), and a pythonfmu
FMU with the four types pythonfmu has. Each runs through ``wcfmi run X.fmu`` and equals ``fmpy.simulate_fmu``
exactly on the same step and stop time, every recorded variable of every type compared.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmpy.util import read_csv  # noqa: E402

from wcfmi.errors import MasterError, StepError  # noqa: E402
from wcfmi.master import Execution, FmuComponent, Recorder, Scenario, open_system  # noqa: E402
from wcfmi.results import Result, strings_path, units_path  # noqa: E402

DATA = Path(__file__).parent / "data" / "fmi"
sys.path.insert(0, str(DATA))
from build import build  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="the C test FMUs need gcc")


@pytest.fixture(scope="session")
def c_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``Types.fmu`` and ``Stair.fmu`` (the same GUID), compiled once per session."""
    out = tmp_path_factory.mktemp("c_fmus")
    return {name: build(name, out) for name in ("Types", "Stair")}


@pytest.fixture(scope="session")
def py_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``PyTypes.fmu``, a pythonfmu FMU with Real, Integer, Boolean and String in and out."""
    pytest.importorskip("pythonfmu")
    from pythonfmu.builder import FmuBuilder

    return Path(FmuBuilder.build_FMU(DATA / "py_types.py", dest=tmp_path_factory.mktemp("py_fmu")))


def wcfmi_run(*args: str | Path, trace: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``wcfmi run ARGS`` in a new process (the FMUs' calls traced to ``trace``)."""
    env = dict(os.environ)
    if trace is not None:
        env["TINYFMU_TRACE"] = str(trace)
    return subprocess.run([sys.executable, "-m", "wcfmi.cli", "run", *map(str, args)], capture_output=True,
                          text=True, env=env, timeout=120)


def fmpy_run(fmu: Path, stop: float, step: float, **start: Any) -> tuple[np.ndarray, dict[str, list[str]]]:
    """fmpy.simulate_fmu's result and, read at the same points, the String outputs (fmpy records no Strings)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    strings = [v for v in md.modelVariables if v.causality == "output" and v.type == "String"]
    texts: dict[str, list[str]] = {v.name: [] for v in strings}

    def read(time: float, recorder: Any) -> bool:
        for v, text in zip(strings, recorder.fmu.getString([v.valueReference for v in strings]), strict=True):
            texts[v.name].append(text.decode() if isinstance(text, bytes) else text)
        return True

    result = fmpy.simulate_fmu(str(fmu), stop_time=stop, output_interval=step, start_values=start,
                               step_finished=read if strings else None)
    return result, texts


def assert_equal_to_fmpy(result: Result, component: str, reference: np.ndarray, texts: dict[str, list[str]]) -> None:
    """Every variable of ``reference`` (and every String) equal in ``result``, exactly, at the same times."""
    assert np.array_equal(result["time"], reference["time"])
    names = [n for n in reference.dtype.names if n != "time"]
    assert sorted([*names, *texts]) == sorted(n.partition(".")[2] for n in result.names[1:])
    for name in names:
        assert np.array_equal(result.array[f"{component}.{name}"], reference[name]), name
    for name, values in texts.items():
        # fmpy reads the strings after each step; its first point is the one after initialization
        assert list(result.array[f"{component}.{name}"][1:]) == values, name


def calls(trace: Path) -> list[str]:
    """The traced calls, ``instance function`` per line; none may be illegal."""
    lines = trace.read_text(encoding="utf-8").splitlines() if trace.is_file() else []
    illegal = [line for line in lines if "Illegal call sequence" in line]
    assert not illegal, illegal
    return lines


# --- every type ---------------------------------------------------------------------------------------------


def test_every_type_in_and_out_equals_fmpy(tmp_path, c_fmus):
    out = tmp_path / "out.csv"
    done = wcfmi_run(c_fmus["Types"], "--stop-time", "2", "--step", "0.1", "--output", out,
                     "--param", "Types.p_e=blue", "--param", "Types.p_s=q", "--param", "Types.p_b=true",
                     trace=tmp_path / "trace.txt")
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    reference, texts = fmpy_run(c_fmus["Types"], 2.0, 0.1, p_e=3, p_s="q", p_b=True)
    result = Result.from_csv(out)
    assert_equal_to_fmpy(result, "Types", reference, texts)
    assert result.array["Types.y_s"][-1] == "qu20"  # an unconnected String input keeps its start value "u"
    by_name = read_csv(out)  # fmpy reads the numbers by name; the texts are beside
    assert np.array_equal(by_name["Types.y_i"], reference["y_i"])
    assert strings_path(out).is_file()
    sequence = [line.split()[1] for line in calls(tmp_path / "trace.txt")]
    assert sequence[:3] == ["fmi2Instantiate", "fmi2SetupExperiment", "fmi2SetInteger"]
    assert sequence[-2:] == ["fmi2Terminate", "fmi2FreeInstance"]


def test_every_type_in_a_mat_file(tmp_path, c_fmus):
    out = tmp_path / "out.mat"
    done = wcfmi_run(c_fmus["Types"], "--stop-time", "1", "--step", "0.1", "--output", out)
    assert done.returncode == 0, done.stderr
    reference, texts = fmpy_run(c_fmus["Types"], 1.0, 0.1)
    result = Result.from_mat(out)
    assert_equal_to_fmpy(result, "Types", reference, texts)
    assert result.array.dtype["Types.y_i"] == np.int32 and result.array.dtype["Types.y_b"] == np.bool_


def test_pythonfmu_types_equal_fmpy_with_and_without_the_binary(tmp_path, py_fmu):
    reference, texts = fmpy_run(py_fmu, 1.0, 0.1)
    for flags in ((), ("--in-process",)):
        out = tmp_path / f"out{len(flags)}.csv"
        done = wcfmi_run(py_fmu, "--stop-time", "1", "--step", "0.1", "--output", out, *flags)
        assert done.returncode == 0, done.stderr
        assert_equal_to_fmpy(Result.from_csv(out), "PyTypes", reference, texts)


def test_connections_and_manipulators_carry_every_type(c_fmus):
    """a's outputs drive b's inputs, every type; a Scenario sets a's Integer, Boolean, String and Enumeration."""
    a, b = FmuComponent("a", c_fmus["Types"]), FmuComponent("b", c_fmus["Types"])
    links = [("a", f"y_{k}", "b", f"u_{k}") for k in "ribse"]
    scenario = Scenario(lambda t: {"a.u_i": 40, "a.u_b": 0.0, "a.u_s": "x", "a.u_e": 3} if t > 0.25 else {},
                        ["a.u_i", "a.u_b", "a.u_s", "a.u_e"])
    recorder = Recorder()
    with Execution([a, b], links, step=0.1) as execution:
        execution.run(0.5, observers=[recorder], manipulators=[scenario])
    r = recorder.result()
    n = np.arange(len(r))
    t_last = np.concatenate(([0.0], r["time"][:-1]))
    assert np.array_equal(r.array["b.y_r"], 2.0 * r["a.y_r"] + t_last)  # Gauss-Seidel: a's value at t_k+1
    assert np.array_equal(r.array["b.y_i"], r.array["a.y_i"] + 3 * n)
    assert np.array_equal(r.array["b.y_b"], r.array["a.y_b"] ^ (n % 2 == 1))
    assert np.array_equal(r.array["b.y_e"], 1 + (r.array["a.y_e"] + 2 + n) % 3)
    assert list(r.array["b.y_s"]) == [f"p{s}{k}" for k, s in enumerate(r.array["a.y_s"])]
    assert r.array["a.y_s"][-1] == "px5" and r.array["a.y_i"][-1] == 40 + 15  # the scenario's inputs


def test_a_string_output_to_a_real_input_is_refused(c_fmus):
    a, b = FmuComponent("a", c_fmus["Types"]), FmuComponent("b", c_fmus["Types"])
    try:
        with pytest.raises(MasterError, match="a String output to a Real input"):
            Execution([a, b], [("a", "y_s", "b", "u_r")], step=0.1)
    finally:
        a.close()
        b.close()


# --- status semantics and call sequences ---------------------------------------------------------------------


def test_discard_with_terminated_ends_the_run_normally_with_its_last_point(tmp_path, c_fmus):
    """The Reference FMU Stair's end: doStep returns Discard at 9 s with fmi2Terminated true."""
    out, trace = tmp_path / "out.csv", tmp_path / "trace.txt"
    done = wcfmi_run(c_fmus["Stair"], "--output", out, trace=trace)
    assert done.returncode == 0, done.stderr
    assert "Stair ended the run at t = 9 s (fmi2Terminated)" in done.stdout
    assert "Traceback" not in done.stderr and "failed" not in done.stderr
    reference, _ = fmpy_run(c_fmus["Stair"], 10.0, 0.2)
    result = Result.from_csv(out)
    assert_equal_to_fmpy(result, "Stair", reference, {})
    assert result["time"][-1] == 9.0 and result["Stair.counter"][-1] == 10
    decimated = tmp_path / "decimated.csv"
    assert wcfmi_run(c_fmus["Stair"], "--output", decimated, "--decimation", "4").returncode == 0
    assert list(Result.from_csv(decimated)["time"][-2:]) == [8.8, 9.0]  # every 0.8 s, and the end point
    assert [line.split()[1] for line in calls(trace)][-7:] == [  # the outputs read in the step-failed state
        "fmi2DoStep", "fmi2GetBooleanStatus", "fmi2GetRealStatus", "fmi2GetReal", "fmi2GetInteger", "fmi2Terminate",
        "fmi2FreeInstance"]


@pytest.mark.parametrize(("status", "name", "last_calls"), [
    (2, "Discard", ["fmi2DoStep", "fmi2GetBooleanStatus", "fmi2Terminate", "fmi2FreeInstance"]),
    (3, "Error", ["fmi2DoStep", "fmi2FreeInstance"]),  # no fmi2Terminate in the error state
    (4, "Fatal", ["fmi2DoStep"]),  # after Fatal the standard allows no call at all
])
def test_a_failed_step_ends_the_run_with_one_message_and_every_sample(tmp_path, c_fmus, status, name, last_calls):
    out, trace = tmp_path / "out.csv", tmp_path / "trace.txt"
    done = wcfmi_run(c_fmus["Types"], "--output", out, "--param", "Types.fail_at=0.25",
                     "--param", f"Types.fail_with={status}", trace=trace)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert (f"wcfmi: error: component 'Types' failed at t = 0.2 s with status {name}: fmi2DoStep: "
            f"failing on purpose in the step from t = 0.2 s") in done.stderr.splitlines()
    reference, texts = fmpy_run(c_fmus["Types"], 0.2, 0.1, fail_at=0.25)
    assert_equal_to_fmpy(Result.from_csv(out), "Types", reference, texts)  # every point up to the failed step
    assert [line.split()[1] for line in calls(trace)][-len(last_calls):] == last_calls


def test_cleanup_of_an_instance_only_instantiated_only_frees_it(tmp_path, c_fmus, monkeypatch):
    trace = tmp_path / "trace.txt"
    monkeypatch.setenv("TINYFMU_TRACE", str(trace))
    FmuComponent("types", c_fmus["Types"]).close()
    assert calls(trace) == ["types fmi2Instantiate", "types fmi2FreeInstance"]


def test_cleanup_after_a_refused_parameter_only_frees_the_instance(tmp_path, c_fmus, monkeypatch):
    """A setter that fails in initialization puts the instance in the error state: no fmi2Terminate."""
    trace = tmp_path / "trace.txt"
    monkeypatch.setenv("TINYFMU_TRACE", str(trace))
    component = FmuComponent("types", c_fmus["Types"], parameters={"p_r": 1.0})
    component.variables["p_r"].valueReference = 99  # out of the FMU's range: fmi2SetReal returns Error
    with Execution([component], [], step=0.1) as execution, pytest.raises(StepError, match="status Error"):
        execution.run(1.0)
    assert [line.split()[1] for line in calls(trace)][-2:] == ["fmi2SetReal", "fmi2FreeInstance"]


def test_two_fmus_sharing_a_guid_run_side_by_side(tmp_path, c_fmus, monkeypatch):
    """Types and Stair share a GUID: each instance keeps its own binary and equals its own fmpy run."""
    monkeypatch.setenv("TINYFMU_TRACE", str(tmp_path / "trace.txt"))
    recorder = Recorder()
    with Execution([FmuComponent("types", c_fmus["Types"]), FmuComponent("stair", c_fmus["Stair"])], [],
                   step=0.2) as execution:
        execution.run(4.0, observers=[recorder])
    result = recorder.result()
    for name, component in (("Types", "types"), ("Stair", "stair")):
        reference, texts = fmpy_run(c_fmus[name], 4.0, 0.2)
        assert np.array_equal(result["time"], reference["time"])
        for variable in reference.dtype.names[1:]:
            assert np.array_equal(result.array[f"{component}.{variable}"], reference[variable])
        for variable, values in texts.items():
            assert list(result.array[f"{component}.{variable}"][1:]) == values
    calls(tmp_path / "trace.txt")


def test_a_bare_fmu_opens_as_a_system_of_one_component(c_fmus):
    execution, system = open_system(c_fmus["Stair"])
    with execution:
        assert [c.name for c in system.elements] == ["Stair"]
        assert (system.default_experiment.stop_time, execution.step) == (10.0, 0.2)
        info = execution.run(10.0)
        with pytest.raises(MasterError, match="ended the run at t = 9 s"):
            execution.run(12.0)
    assert (info.ended_by, info.end_time) == ("Stair", 9.0)


@pytest.mark.parametrize(("content", "message"), [
    (None, "no such FMU"),
    (b"not a zip", "not a readable FMU"),
])
def test_a_bare_fmu_that_is_not_one_is_one_line(tmp_path, content, message):
    fmu = tmp_path / "X.fmu"
    if content is not None:
        fmu.write_bytes(content)
    done = wcfmi_run(fmu, "--output", tmp_path / "out.csv")
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1 and message in done.stderr
    assert not (tmp_path / "out.csv").exists()


def test_an_ssp_of_every_type_connected_and_a_second_fmu_of_the_same_guid(tmp_path, c_fmus):
    """``wcfmi run pkg.ssp``: a.y_* -> b.u_* for every type, and Stair (Types' GUID) beside; a and Stair equal fmpy."""
    from wcfmi.ssp import Component, Connection, Connector, DefaultExperiment, System, write_ssp

    def types(name: str) -> Component:
        ends = [Connector(f"{d}_{k}", kind, None) for d, kind in (("u", "input"), ("y", "output")) for k in "ribse"]
        return Component(name, "resources/Types.fmu", connectors=tuple(ends))

    stair = Component("stair", "resources/Stair.fmu", connectors=(Connector("counter", "output", None),))
    system = System("every_type", elements=(types("a"), types("b"), stair),
                    connections=tuple(Connection("a", f"y_{k}", "b", f"u_{k}") for k in "ribse"),
                    default_experiment=DefaultExperiment(0.0, 4.0, 0.2))
    package = write_ssp(tmp_path / "every_type.ssp", [system],
                        resources={f"resources/{n}.fmu": c_fmus[n] for n in ("Types", "Stair")})
    out = tmp_path / "out.csv"
    done = wcfmi_run(package, "--output", out, trace=tmp_path / "trace.txt")
    assert done.returncode == 0, done.stderr
    result = Result.from_csv(out)
    for name, component in (("Types", "a"), ("Stair", "stair")):
        reference, texts = fmpy_run(c_fmus[name], 4.0, 0.2)
        assert np.array_equal(result["time"], reference["time"])
        for variable in reference.dtype.names[1:]:
            assert np.array_equal(result[f"{component}.{variable}"], reference[variable]), variable
        for variable, values in texts.items():
            assert list(result[f"{component}.{variable}"][1:]) == values
    assert list(result["b.y_s"][:3]) == ["ppu00", "ppu11", "ppu22"]  # b's String input is a's output
    calls(tmp_path / "trace.txt")


def test_an_fmu_whose_binary_refuses_its_guid_is_one_line(tmp_path, c_fmus):
    import zipfile

    fmu = tmp_path / "Stair.fmu"
    with zipfile.ZipFile(c_fmus["Stair"]) as source, zipfile.ZipFile(fmu, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            target.writestr(item, data.replace(b"{8c4e810f", b"{00000000") if item.filename.endswith(".xml") else data)
    done = wcfmi_run(fmu)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.splitlines() == [f"wcfmi: error: component 'Stair': {fmu}: fmi2Instantiate failed "
                                        "(a GUID or platform the binary refuses?)"]


def test_an_fmu_message_goes_to_the_logger_of_its_own_instance(c_fmus, caplog):
    """fmpy's logger proxy keeps the last callback given: a's message came under b's logger, without a's detail."""
    a = FmuComponent("a", c_fmus["Types"], parameters={"fail_at": 0.15})
    b = FmuComponent("b", c_fmus["Types"])
    with Execution([a, b], [], step=0.1) as execution, pytest.raises(StepError) as caught:
        execution.run(1.0)
    assert caught.value.detail == "fmi2DoStep: failing on purpose in the step from t = 0.1 s"
    assert [(r.name, r.getMessage()) for r in caplog.records if r.levelno >= 40] == [
        ("wcfmi.master.fmu.a", "failing on purpose in the step from t = 0.1 s")]


def test_a_run_that_fails_at_its_first_step_leaves_no_file_behind(tmp_path, c_fmus):
    """Issue 22: a header-only ``out.strings.csv`` was left after a start that failed (the CSV and its units not)."""
    out = tmp_path / "out.csv"
    done = wcfmi_run(c_fmus["Types"], "--stop-time", "1", "--step", "0.1", "--output", out,
                     "--param", "Types.fail_at=0.05")
    assert done.returncode == 2, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_variable_without_a_unit_has_no_unit_in_the_units_file(tmp_path, c_fmus):
    """Issue 22: ``units.csv`` wrote ``1`` for Types' Integer and Boolean outputs, which declare no unit."""
    out = tmp_path / "out.csv"
    done = wcfmi_run(c_fmus["Types"], "--stop-time", "0.2", "--step", "0.1", "--output", out)
    assert done.returncode == 0, done.stderr
    units = dict(line.split(",") for line in units_path(out).read_text().splitlines()[1:])
    assert units["Types.y_r"] == "m" and units["Types.y_i"] == "" and units["Types.y_b"] == ""
