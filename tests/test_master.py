"""The master on the repository's SSP systems: against the direct-wired reference, libcosimpy, failures, files."""

from __future__ import annotations

import json
import logging
import math
import sys
import zipfile
from pathlib import Path
from time import sleep

import numpy as np
import pytest

from conftest import needs

needs("lxml")

from wcfmi import ergometer  # noqa: E402
from wcfmi.errors import SspError  # noqa: E402
from wcfmi.master import (  # noqa: E402
    Component,
    Execution,
    Fault,
    FileRecorder,
    MasterError,
    Overrides,
    RealTime,
    Recorder,
    Scenario,
    StepError,
    Table,
    open_system,
    read_parameter_set,
)
from wcfmi.pacing import SUMMARY_RE  # noqa: E402
from wcfmi.results import Result, units_path  # noqa: E402
from wcfmi.ssp import validate  # noqa: E402

SSP = Path(__file__).resolve().parents[1] / "ssp"

H = 1e-3


def run_master(ssp_dir: Path, stop: float, *, algorithm: str = "gauss-seidel", variant: str | None = None,
               overrides: Overrides | None = None, manipulators=(), observers=(),
               in_process: bool = False) -> tuple[Result, Execution]:
    execution, _ = open_system(ssp_dir, variant, algorithm=algorithm, overrides=overrides, in_process=in_process)
    recorder = Recorder()
    with execution:
        execution.run(stop, observers=[recorder, *observers], manipulators=manipulators)
    return recorder.result(), execution


def worst_difference(a: Result, b: Result) -> float:
    assert a.names == b.names and len(a) == len(b)
    return max(float(np.max(np.abs(a[n] - b[n]))) for n in a.names)


# --- the reference and libcosimpy ---------------------------------------------------------------------------


@pytest.mark.parametrize(("algorithm", "in_process"), [("gauss-seidel", False), ("jacobi", False),
                                                       ("gauss-seidel", True)])
def test_master_reproduces_the_direct_wired_ergometer(ssp_dir: Path, algorithm: str, in_process: bool) -> None:
    stop = 3.0
    scenario = ergometer.turning_scenario(stop)
    reference = ergometer.run(stop_time=stop, step=H, scenario=scenario, algorithm=algorithm).result
    result, execution = run_master(ssp_dir, stop, algorithm=algorithm, in_process=in_process,
                                   manipulators=[Scenario(scenario, ["user.steer"])])
    assert execution.order == ergometer.ORDER
    booleans = {n for n, kind in zip(result.names, result.types, strict=True) if kind == "Boolean"}
    assert booleans and result.units == {n: "" if n in booleans else u for n, u in reference.units.items()}
    assert worst_difference(result, reference) <= 1e-9  # (a Boolean has no unit in FMI 2.0; the models say "1")
    assert np.ptp(result["chair.psi"]) > 0.01 and np.max(result["chair.v"]) > 0.05  # it did push and turn


def test_jacobi_matches_libcosimpy_on_the_same_ssp(ssp_dir: Path) -> None:
    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    stop, n = 1.0, 1000
    scenario = ergometer.turning_scenario(0.9)  # steer from 0.3 s to 0.6 s
    ours, execution = run_master(ssp_dir, stop, algorithm="jacobi", manipulators=[Scenario(scenario, ["user.steer"])])
    cosim = CosimExecution.from_ssp_file(str(ssp_dir))
    observer, manipulator = CosimObserver.create_last_value(), CosimManipulator.create_override()
    cosim.add_observer(observer)
    cosim.add_manipulator(manipulator)
    plan = []
    for name, component in execution.components.items():
        index = cosim.slave_index_from_instance_name(name)
        variables = {v.name.decode(): v for v in cosim.slave_variables(index)}
        reals = [o for o in component.output_names if variables[o].type == 0]
        bools = [o for o in component.output_names if variables[o].type == 3]
        plan.append((name, index, reals, [variables[o].reference for o in reals], bools,
                     [variables[o].reference for o in bools]))
    user = cosim.slave_index_from_instance_name("user")
    steer = {v.name.decode(): v for v in cosim.slave_variables(user)}["steer"].reference
    got: dict[str, list[float]] = {name: [] for name in ours.names[1:]}
    for k in range(n):
        manipulator.slave_real_values(user, [steer], [scenario(k * H)["user.steer"]])
        assert cosim.step()
        for name, index, reals, real_refs, bools, bool_refs in plan:
            for o, v in zip(reals, observer.last_real_values(index, real_refs), strict=True):
                got[f"{name}.{o}"].append(v)
            if bools:
                for o, b in zip(bools, observer.last_boolean_values(index, bool_refs), strict=True):
                    got[f"{name}.{o}"].append(float(b))
    assert cosim.status().current_time == round(stop * 1e9)
    worst = max(float(np.max(np.abs(np.array(v) - ours[name][1:]))) for name, v in got.items())
    assert worst <= 1e-9  # libcosim hands over steps from integer nanoseconds: ulps apart from k * 1e-3
    assert np.max(np.abs(ours["chair.omega_L"])) > 0.05


# --- the files of ssp/ ----------------------------------------------------------------------------------------


def test_every_system_in_ssp_validates(ssp_dir: Path) -> None:
    assert sorted(p.name for p in ssp_dir.glob("*.ssd")) == ["Estimator.ssd", "Overground.ssd", "RealDrive.ssd",
                                                             "SystemStructure.ssd"]
    assert [str(p) for p in validate(ssp_dir)] == []
    for ssv in sorted((ssp_dir / "resources").glob("*.ssv")):
        assert read_parameter_set(ssv).parameters


def test_cli_validate_exits_zero_on_ssp_and_nonzero_on_a_broken_copy(ssp_dir: Path, ssp_copy: Path) -> None:
    from wcfmi.cli import main

    assert main(["validate", str(ssp_dir)]) == 0
    broken = ssp_copy
    ssd = broken / "Overground.ssd"
    ssd.write_text(ssd.read_text().replace('startElement="caster"', 'startElement="castor"'))
    assert main(["validate", str(broken)]) == 1


def test_generated_files_are_the_committed_ones(ssp_dir: Path, tmp_path: Path, monkeypatch) -> None:
    sys.path.insert(0, str(SSP))
    try:
        import generate  # ssp/generate.py
    finally:
        sys.path.remove(str(SSP))
    out = tmp_path / "out"
    (out / "resources").mkdir(parents=True)
    for fmu in (ssp_dir / "resources").glob("*.fmu"):
        (out / "resources" / fmu.name).symlink_to(fmu)
    # generate reads the FMUs' interfaces from its RESOURCES, and builds them there if missing: here, not ssp/
    monkeypatch.setattr(generate, "RESOURCES", out / "resources")
    written = generate.generate(out)
    assert written
    for path in written:
        committed = SSP / path.relative_to(out)
        assert committed.is_file(), f"{committed} is not committed"
        assert path.read_bytes() == committed.read_bytes(), f"{committed} differs: run python ssp/generate.py"


def test_overground_and_estimator_systems_run(ssp_dir: Path) -> None:
    overground, execution = run_master(ssp_dir, 2.0, variant="Overground")
    assert execution.order == ("user", "biofeedback", "chair", "caster")
    assert overground["chair.x"][-1] > 0.1
    estimator, execution = run_master(ssp_dir, 8.0, variant="Estimator")
    assert np.ptp(estimator["user.M_L"]) > 0.3  # the recording is played back
    assert np.all(np.isfinite(estimator["caster.phi_L"]))


# --- parameters -------------------------------------------------------------------------------------------------


def test_parameter_sets_and_values_override_in_order(ssp_dir: Path) -> None:
    heavy = read_parameter_set(ssp_dir / "resources" / "heavy_chair.ssv")
    carpet = read_parameter_set(ssp_dir / "resources" / "carpet.ssv")
    overrides = Overrides(sets=[(None, heavy), ("chair", carpet)], values={"chair.mu_r": "0.03", "user.M_peak_L": 5})
    execution, _ = open_system(ssp_dir, overrides=overrides)
    with execution:
        chair = execution.components["chair"]
        assert chair.parameters["m"] == 125.0 and chair.parameters["mu_c"] == 0.06  # type: ignore[attr-defined]
        assert chair.parameters["mu_r"] == 0.03  # type: ignore[attr-defined]
        assert execution.components["user"].parameters["M_peak_L"] == 5.0  # type: ignore[attr-defined]
        assert execution.components["user"].parameters["hand_impedance"] is True  # type: ignore[attr-defined]


def test_an_unknown_parameter_is_refused_naming_it(ssp_dir: Path) -> None:
    with pytest.raises(MasterError, match=r"chair\.no_such"):
        open_system(ssp_dir, overrides=Overrides(values={"chair.no_such": 1.0}))
    with pytest.raises(SspError):
        open_system(ssp_dir / "nowhere")


# --- failures ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("suffix", "in_process"), [(".csv", False), (".mat", False), (".csv", True)])
def test_nan_injected_at_5_s_stops_naming_component_variable_time_and_status(ssp_dir: Path, tmp_path: Path,
                                                                              suffix: str, in_process: bool,
                                                                              caplog) -> None:
    caplog.set_level(logging.DEBUG, logger="wcfmi.master.fmu")
    path = tmp_path / f"failed{suffix}"
    execution, _ = open_system(ssp_dir, in_process=in_process)
    with execution, pytest.raises(StepError) as caught:
        execution.run(8.0, observers=[FileRecorder(path, block=700)], manipulators=[Fault("plant.M_L", 5.0)])
    err = caught.value
    assert (err.component, err.variable, err.status) == ("plant", "M_L", "Discard")
    forwarded = [r for r in caplog.records if r.name == "wcfmi.master.fmu.plant"]
    assert any("M_L" in r.getMessage() and r.levelno == logging.WARNING for r in forwarded)
    assert err.time == pytest.approx(5.0, abs=1e-12)
    assert "'plant'" in str(err) and "M_L" in str(err) and "t = 5 s" in str(err) and "Discard" in str(err)
    if suffix == ".csv":
        result = Result.from_csv(path)
    else:
        result = Result.from_mat(path)
        assert result.names[:2] == ("time", "user.M_L") and result.units["plant.omega_L"] == "rad/s"
    assert len(result) == 5001 and result["time"][-1] == pytest.approx(5.0)
    assert np.all(np.isfinite(result["time"]))


class Failing(Component):
    """A component (not an FMU) that fails with status Error at t = 5 s: the interface of wcfmi.master.component."""

    name = "failing"
    input_names = ("u",)
    input_units = ("1",)
    input_types = ("Real",)
    output_names = ("y",)
    output_units = ("1",)
    output_types = ("Real",)

    def __init__(self) -> None:
        self.inputs = np.zeros(1)
        self.outputs = np.zeros(1)
        self.closed = 0

    def enter_initialization(self, start_time: float) -> None:
        self.outputs[0] = 0.0

    def exit_initialization(self) -> None:
        self.outputs[0] = self.inputs[0]

    def do_step(self, time: float, step: float) -> None:
        if time >= 5.0 - 1e-9:
            raise StepError(self.name, "y", time, "Error", "the drive refused the command")
        self.outputs[0] = self.outputs[0] + step

    def close(self) -> None:
        self.closed += 1


def test_a_component_error_at_5_s_keeps_every_sample_in_the_csv(tmp_path: Path) -> None:
    component = Failing()
    path = tmp_path / "run.csv"
    execution = Execution([component], [("failing", "y", "failing", "u")], step=0.01)
    with execution, pytest.raises(StepError, match=r"'failing' failed at t = 5 s with status Error \(variable 'y'\)"):
        execution.run(10.0, observers=[FileRecorder(path, block=64)])
    result = Result.from_csv(path)
    assert len(result) == 501 and result["failing.y"][-1] == pytest.approx(5.0)
    assert result.units["failing.y"] == "1"
    assert component.closed == 1


def test_a_nonfinite_output_is_a_step_error() -> None:
    component = Failing()
    component.do_step = lambda time, step: component.outputs.__setitem__(0, math.nan if time > 0.5 else 1.0)
    execution = Execution([component], [], step=0.1)
    with pytest.raises(StepError, match="non-finite") as caught:
        execution.run(1.0)
    assert caught.value.variable == "y"


# --- manipulators, pacer, results -----------------------------------------------------------------------------


def test_scenario_tables_from_csv_and_json_hold_values(tmp_path: Path) -> None:
    csv_file = tmp_path / "s.csv"
    csv_file.write_text("time [s],user.steer [1]\n0,0\n1.0,0.3\n2.0,0\n")
    json_file = tmp_path / "s.json"
    json_file.write_text(json.dumps({"user.steer": [[0, 0], [1.0, 0.3], [2.0, 0.0]]}))
    for table in (Table.read(csv_file), Table.read(json_file)):
        assert table.names() == ("user.steer",)
        assert [table.values(0, t)["user.steer"] for t in (0.0, 0.999, 1.0, 1.5, 2.0, 9.0)] == [0, 0, 0.3, 0.3, 0, 0]
    with pytest.raises(MasterError, match="time"):
        bad = tmp_path / "bad.csv"
        bad.write_text("t,user.steer\n0,0\n")
        Table.read(bad)


class Sleepy(Failing):
    """A component whose steps number ``slow`` (0-based) take ``pause`` [s] of wall-clock time."""

    def __init__(self, slow: set[int], pause: float) -> None:
        super().__init__()
        self.slow, self.pause, self.steps = slow, pause, 0

    def do_step(self, time: float, step: float) -> None:
        if self.steps in self.slow:
            sleep(self.pause)
        self.steps += 1
        super().do_step(time, step)


@pytest.mark.parametrize("slow", [set(), {2, 5}])
def test_real_time_pacer_keeps_the_wall_clock_and_counts_the_slow_steps(slow: set[int]) -> None:
    # 8 steps of 0.1 s at twice real time: 50 ms each on the wall clock; a slow step takes 75 ms, so the pacer
    # wakes 25 ms past its deadline (a miss beyond 20 ms of tolerance) and the next step is on time again.
    pacer = RealTime(2.0, tolerance=0.02)
    info = Execution([Sleepy(slow, 0.075)], [], step=0.1).run(0.8, pacer=pacer)
    assert info.steps == pacer.stats().cycles == 8  # one wait per step
    assert 0.4 <= info.wall_time < 0.8
    assert pacer.stats().misses >= len(slow)
    if not slow:
        assert pacer.stats().misses == 0


def test_csv_and_mat_writers_round_trip(tmp_path: Path) -> None:
    result = Result.from_rows([0.0, 0.5], ["a.x", "b.y"], [[1.0, 2.0], [3.0, 4.5]], ["m", "rad/s"])
    result.write_csv(tmp_path / "r.csv")
    again = Result.from_csv(tmp_path / "r.csv")
    assert again.units == result.units and np.array_equal(again.array, result.array)
    from scipy.io import loadmat

    path = result.write_mat(tmp_path / "r.mat")
    assert loadmat(path)["data_2"][2].tolist() == [2.0, 4.5]  # dsres: one row per variable, time first
    again = Result.from_mat(path)
    assert again.units == result.units and np.array_equal(again.array, result.array)


def test_demo_plot_has_labelled_axes_with_units(ssp_dir: Path, tmp_path: Path) -> None:
    needs("matplotlib")
    from wcfmi.plot import ergometer_figure, plot_ergometer

    result, _ = run_master(ssp_dir, 2.0, manipulators=[Scenario(ergometer.turning_scenario(2.0), ["user.steer"])])
    path = plot_ergometer(result, tmp_path / "demo.png")
    assert path.read_bytes()[:4] == b"\x89PNG" and path.stat().st_size > 10_000
    axes = ergometer_figure(result).axes
    assert len(axes) == 11  # four rows of left and right wheel panels; the chair: path, speed, yaw rate
    for ax in axes:
        assert ax.get_title() and ax.lines
        for label in (ax.get_xlabel(), ax.get_ylabel()):
            assert "[" in label and label.endswith("]"), label


# --- the command line -------------------------------------------------------------------------------------------


def test_wcfmi_run_without_ssp_runs_the_ergometer_demo(ssp_dir: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    needs("matplotlib")
    from wcfmi import checkout, cli

    monkeypatch.setattr(checkout, "REPO_SSP", ssp_dir)  # not ssp/ of the working tree: it would build FMUs there
    out, png = tmp_path / "demo.csv", tmp_path / "demo.png"
    assert cli.main(["run", "--stop-time", "4", "--output", str(out), "--plot", str(png), "--progress"]) == 0
    text = capsys.readouterr().out
    for expected in ("virtual chair:", "m in 4 s, mean speed", "left pushes:", "tracking error", "x real time"):
        assert expected in text, text
    header = out.read_text().splitlines()[0]
    assert header.startswith("time,user.M_L,") and "plant.omega_L" in header.split(",")
    units = dict(line.split(",") for line in units_path(out).read_text().splitlines()[1:])
    assert units["time"] == "s" and units["user.M_L"] == "N.m" and units["plant.omega_L"] == "rad/s"
    assert len(Result.from_csv(out)) == 4001 and png.stat().st_size > 10_000


def test_wcfmi_run_with_options_and_a_failure_exits_2(ssp_dir: Path, tmp_path: Path, capsys) -> None:
    from wcfmi import cli

    sports = ssp_dir / "resources" / "sports_chair.ssv"
    scenario = tmp_path / "steer.csv"
    scenario.write_text("time,user.steer\n0,0.2\n")
    args = ["run", str(ssp_dir), "--variant", "Overground", "--stop-time", "1", "--step", "0.002",
            "--parameter-set", str(sports), "--parameter-set", f"chair={ssp_dir / 'resources' / 'carpet.ssv'}",
            "--param", "user.M_peak_R=12", "--scenario", str(scenario), "--algorithm", "jacobi",
            "--real-time", "20", "--output", str(tmp_path / "o.mat")]
    assert cli.main(args) == 0
    text = capsys.readouterr().out
    assert "overground: user, biofeedback, chair, caster (jacobi, h = 0.002 s, 1 s)" in text
    summary = [m for m in map(SUMMARY_RE.match, text.splitlines()) if m]
    assert len(summary) == 1 and summary[0]["steps"] == "500"  # the paced run's line, in its exact form
    assert len(Result.from_mat(tmp_path / "o.mat")) == 501
    assert cli.main(["run", str(ssp_dir), "--stop-time", "1", "--param", "chair.m=-1"]) == 2
    assert "chair" in capsys.readouterr().err


def test_wcfmi_info_describes_ssp_and_fmu(ssp_dir: Path, capsys) -> None:
    from wcfmi import cli

    assert cli.main(["info", str(ssp_dir)]) == 0
    text = capsys.readouterr().out
    assert "Gauss-Seidel order user -> biofeedback -> chair -> caster -> compensator -> plant" in text
    assert "one-step delays: caster->chair, plant->biofeedback, plant->user" in text
    assert cli.main(["info", str(ssp_dir / "resources" / "MotorPlant.fmu")]) == 0
    assert "omega_cmd_L" in capsys.readouterr().out
    assert cli.main(["validate", str(ssp_dir / "resources" / "MotorPlant.fmu")]) == 0


def test_an_fmu_component_saves_and_restores_its_state_and_a_run_continues(ssp_dir: Path) -> None:
    from wcfmi.master import FmuComponent, is_stateful

    chair = FmuComponent("chair", ssp_dir / "resources" / "Wheelchair.fmu")
    try:
        assert is_stateful(chair)
        chair.enter_initialization(0.0)
        chair.inputs[:] = [5.0, 4.0, 0.0, 0.0]
        chair.exit_initialization()
        for k in range(100):
            chair.do_step(k * H, H)
        saved = chair.save_state()
        after = [chair.do_step((100 + k) * H, H) or chair.outputs.copy() for k in range(10)]
        chair.restore_state(saved)
        again = [chair.do_step((100 + k) * H, H) or chair.outputs.copy() for k in range(10)]
        assert np.array_equal(np.array(after), np.array(again)) and after[-1][0] > 0
    finally:
        chair.close()
        chair.close()


def test_a_run_in_two_parts_equals_one_run(ssp_dir: Path) -> None:
    whole, _ = run_master(ssp_dir, 1.0, variant="Overground")
    execution, _ = open_system(ssp_dir, "Overground")
    first, second = Recorder(), Recorder()
    with execution:
        execution.run(0.4, observers=[first])
        info = execution.run(1.0, observers=[second])
    assert info.steps == 1000 and info.simulated_time == pytest.approx(0.6)
    assert np.array_equal(second.result().array, whole.array[400:])


def test_system_level_bindings_win_over_component_level(ssp_copy: Path) -> None:
    from dataclasses import replace

    from wcfmi.ssp import Parameter, ParameterBinding, ParameterSet, load, write_ssp

    folder = ssp_copy
    system = load(folder)
    binding = ParameterBinding(ParameterSet("system", (Parameter("chair.m", 100.0, unit="kg"),)))
    write_ssp(folder, [replace(system, parameter_bindings=(binding,), variant="SysLevel.ssd", structure_name="sys")])
    execution, _ = open_system(folder, "SysLevel")
    with execution:
        assert execution.components["chair"].parameters["m"] == 100.0  # type: ignore[attr-defined]
        assert execution.components["chair"].parameters["J_G"] == 5.0  # type: ignore[attr-defined]


def test_missing_fmus_are_built_into_a_folder_package(ssp_dir: Path, tmp_path: Path) -> None:
    import shutil

    from wcfmi.checkout import ensure_fmus

    folder = tmp_path / "fresh"
    shutil.copytree(ssp_dir, folder, ignore=shutil.ignore_patterns("*.fmu"))
    built = ensure_fmus(folder, "Estimator")
    assert sorted(p.name for p in built) == ["CasterEstimator.fmu", "User.fmu", "Wheelchair.fmu"]
    assert ensure_fmus(folder, "Estimator") == []
    assert validate(folder, "Estimator") == []


def test_a_substitute_replaces_the_plant_fmu_and_the_master_does_not_notice(ssp_dir: Path) -> None:
    from wcfmi.master import ModelComponent
    from wcfmi.models.motor import MotorPlant

    stop = 1.0
    scenario = ergometer.turning_scenario(stop)
    reference = ergometer.run(stop_time=stop, step=H, scenario=scenario).result
    execution, _ = open_system(ssp_dir, substitutes={"plant": ModelComponent("plant", MotorPlant())})
    recorder = Recorder()
    with execution:
        assert type(execution.components["plant"]).__name__ == "ModelComponent"
        execution.run(stop, observers=[recorder], manipulators=[Scenario(scenario, ["user.steer"])])
    assert worst_difference(recorder.result(), reference) <= 1e-9
    with pytest.raises(MasterError, match="motor"):
        open_system(ssp_dir, substitutes={"motor": ModelComponent("motor", MotorPlant())})


def test_an_fmu_built_from_other_sources_is_rebuilt(ssp_copy: Path) -> None:
    from wcfmi.checkout import ensure_fmus

    folder = ssp_copy
    fmu = folder / "resources" / "Wheelchair.fmu"
    with zipfile.ZipFile(fmu) as archive:
        members = {i.filename: archive.read(i) for i in archive.infolist()}
    module = members["resources/slavemodule.txt"].decode().strip()
    members[f"resources/{module}.py"] += b"\n# edited since\n"
    with zipfile.ZipFile(fmu, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    assert ensure_fmus(folder, "Estimator") == [fmu]
    assert ensure_fmus(folder, "Estimator") == []


def test_in_process_slaves_run_on_the_installed_wcfmi_when_their_sources_are_its_own(ssp_dir: Path,
                                                                                      tmp_path: Path) -> None:
    """This checkout's FMUs embed exactly the installed sources: in-process, they run the installed (compiled)
    build; an FMU whose embedded copy differs in one byte runs its own files, with the same results."""
    from wcfmi.fmi.slave import ModelSlave
    from wcfmi.master.pyslave import PythonSlaveComponent

    execution, _ = open_system(ssp_dir, in_process=True)
    with execution:
        assert all(isinstance(c._slave, ModelSlave) for c in execution.components.values())
    edited = tmp_path / "chair"
    with zipfile.ZipFile(ssp_dir / "resources" / "Wheelchair.fmu") as archive:
        archive.extractall(edited)
    units = next(p for p in (edited / "resources").glob("wcfmi_*") if p.is_dir()) / "units.py"
    units.write_text(units.read_text(encoding="utf-8") + "# edited\n", encoding="utf-8")
    script = edited / "resources" / ((edited / "resources" / "slavemodule.txt").read_text().strip() + ".py")
    script.rename(script.with_name("edited_wheelchair.py"))  # a module name of its own, as a foreign FMU has
    (edited / "resources" / "slavemodule.txt").write_text("edited_wheelchair")
    own = PythonSlaveComponent("chair", edited)
    installed = PythonSlaveComponent("chair", ssp_dir / "resources" / "Wheelchair.fmu")
    assert not isinstance(own._slave, ModelSlave) and isinstance(installed._slave, ModelSlave)
    for component in (own, installed):
        component.enter_initialization(0.0)
        component.exit_initialization()
        component.inputs[:2] = (10.0, 12.0)
        for k in range(200):
            component.do_step(k * H, H)
    np.testing.assert_array_equal(own.outputs, installed.outputs)
    assert installed.outputs[0] > 0.0
    own.close()
    installed.close()
