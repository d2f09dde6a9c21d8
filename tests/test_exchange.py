"""Model Exchange FMUs in the master (issue 20): the C test FMUs of tests/data/fmi/me against fmpy.simulate_fmu.

With fmpy's Euler (one step per communication step) a run equals fmpy's to the bit; with CVode at relative
1e-8 on both sides, within 1e-6 of each output's range, event times included. A mixed SSP (one ME, one
co-simulation FMU) equals the same system stepped by hand with fmpy.
"""

from __future__ import annotations

import itertools
import math
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wcfmi.errors import MasterError, SspError, StepError
from wcfmi.master.exchange import Integration, ModelExchangeComponent, integrations, wants_model_exchange
from wcfmi.simulation import open_simulation
from wcfmi.ssp import Component, Connection, Connector, DefaultExperiment, System, load, ssd_bytes
from wcfmi.ssp.vendor import IntegrationSettings, integration_annotation

sys.path.insert(0, str(Path(__file__).parent / "data" / "fmi"))
from build import build as build_cs  # the C test FMUs' builders, beside their sources
from me.build import MODELS, build


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The ME test FMUs, FMI 2.0 by name, FMI 3.0 as ``NAME@3`` (same file name in another folder); Types (CS)."""
    out = tmp_path_factory.mktemp("me_fmus")
    jobs = {name: lambda n=name: build(n, out) for name in MODELS if not MODELS[name].fmi3_only}
    jobs |= {f"{name}@3": lambda n=name: build(n, out, fmi3=True) for name in MODELS if not MODELS[name].cosimulation}
    jobs["Types"] = lambda: build_cs("Types", out)
    with ThreadPoolExecutor(4) as pool:  # gcc runs apart: the builds overlap
        return dict(zip(jobs, pool.map(lambda job: job(), jobs.values()), strict=True))


VERSIONS = pytest.mark.parametrize("version", ["", "@3"], ids=["fmi2", "fmi3"])


def reference(fmu: Path, solver: str, step: float, stop: float, rtol: float | None = None) -> Any:
    """fmpy.simulate_fmu's result on the grid of ``step``: every row (events recorded twice, before and after)."""
    from fmpy import simulate_fmu

    return simulate_fmu(str(fmu), solver=solver, step_size=step, output_interval=step, stop_time=stop,
                        relative_tolerance=rtol, fmi_type="ModelExchange")


def grid_rows(result: Any, times: np.ndarray) -> Any:
    """The last row at each time of ``times`` (after an event there), as fmpy records it."""
    last = {float(t): i for i, t in enumerate(result["time"])}
    return result[[last[float(t)] for t in times if float(t) in last]]


def event_times(result: Any, stop: float) -> list[float]:
    """fmpy's event times: a time recorded twice in a row (before the event iteration, then after), and the last
    time of a run that ended before its stop time (an event that terminated it: recorded before only)."""
    t = result["time"]
    ended = [float(t[-1])] if t[-1] < stop and not math.isclose(t[-1], stop) else []
    return [float(a) for a, b in itertools.pairwise(t) if a == b] + ended


def run(fmu: Path, step: float, stop: float, integration: Integration, **options: Any) -> tuple[Any, Any]:
    """``wcfmi run FMU`` as a call: the recorded points and the ME component (its events)."""
    name = fmu.stem
    with open_simulation(fmu, stop_time=stop, step=step, integration={name: integration}, **options) as simulation:
        outcome = simulation.run()
        component = simulation.execution.components[name]
    return outcome, component


@VERSIONS
@pytest.mark.parametrize(("name", "stop"), [("Bouncing", 3.0), ("Pulses", 2.0), ("Limit", 2.0)])
def test_euler_equals_fmpy_euler_to_the_bit(fmus: dict[str, Path], name: str, stop: float, version: str) -> None:
    step, fmu = MODELS[name].experiment[2], fmus[name + version]
    outcome, component = run(fmu, step, stop, Integration("euler"))
    ours = outcome.result.array
    theirs = grid_rows(reference(fmu, "Euler", step, stop), ours["time"])
    assert len(theirs) == len(ours) > 3
    for output in component.output_names:
        assert np.array_equal(ours[f"{name}.{output}"], theirs[output]), output
    # the events at the same times: state events at the step's end, time events where announced. fmpy's
    # ForwardEuler keeps the indicators of before an event (its reset does nothing), so it sees the same crossing
    # again one step later: a second event iteration that changes nothing, which the master does not make
    theirs_events = event_times(reference(fmu, "Euler", step, stop), stop)
    repeats = [b for a, b in itertools.pairwise(theirs_events) if math.isclose(b - a, step)]
    assert [t for t, _ in component.events] == [t for t in theirs_events if t not in repeats]


def test_the_bouncing_ball_bounces_and_comes_to_rest(fmus: dict[str, Path]) -> None:
    outcome, component = run(fmus["Bouncing"], 0.01, 3.0, Integration("cvode", 1e-8))
    h, v = outcome.result.array["Bouncing.h"], outcome.result.array["Bouncing.v"]
    assert h.min() > -1e-6 and h.max() == 1.0
    bounces = [t for t, kind in component.events if kind == "state"]
    # first impact of a drop from 1 m: t = sqrt(2 / 9.81); then each flight is e = 0.7 times the one before
    assert bounces[0] == pytest.approx(math.sqrt(2 / 9.81), abs=1e-7)
    assert bounces[1] - bounces[0] == pytest.approx(2 * 0.7 * math.sqrt(2 * 9.81) / 9.81, rel=1e-6)
    assert v[-1] == 0.0 and h[-1] == 0.0


@VERSIONS
@pytest.mark.parametrize(("name", "stop"), [("Bouncing", 3.0), ("Pulses", 2.0), ("Robertson", 40.0),
                                            ("Limit", 2.0)])
def test_cvode_equals_fmpy_cvode_within_the_tolerance(fmus: dict[str, Path], name: str, stop: float,
                                                      version: str) -> None:
    step, fmu = MODELS[name].experiment[2], fmus[name + version]
    outcome, component = run(fmu, step, stop, Integration("cvode", 1e-8))
    ours = outcome.result.array
    full = reference(fmu, "CVode", step, stop, rtol=1e-8)
    theirs = grid_rows(full, ours["time"])
    assert len(theirs) == len(ours) > 3
    for output in component.output_names:
        a, b = ours[f"{name}.{output}"], theirs[output].astype(float)
        span = max(float(b.max() - b.min()), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-6 * span, output
    theirs_events = event_times(full, stop)
    ours_events = [t for t, _ in component.events]
    assert len(ours_events) == len(theirs_events)
    assert np.allclose(ours_events, theirs_events, rtol=0, atol=1e-6 * stop)


def test_rk4_converges_to_the_exact_solution_at_fourth_order(fmus: dict[str, Path]) -> None:
    errors = []
    for max_step in (0.1, 0.05):
        outcome, _ = run(fmus["Limit"], 0.1, 0.6, Integration("rk4", max_step=max_step))
        a = outcome.result.array
        errors.append(abs(a["Limit.x"][-1] - math.exp(a["time"][-1])))
    assert errors[1] < 1e-7 and errors[0] / errors[1] == pytest.approx(16, rel=0.1)


def test_a_step_event_ends_the_run_where_the_fmu_asks(fmus: dict[str, Path]) -> None:
    outcome, component = run(fmus["Limit"], 0.1, 2.0, Integration("cvode", 1e-8))
    # x = e^t passes x_max = 2 at ln 2 = 0.693 s: the step event at the next communication point, 0.7 s
    assert outcome.info.ended_by == "Limit"
    assert outcome.info.end_time == pytest.approx(0.7)
    assert component.events == [(outcome.info.end_time, "step")]
    assert outcome.result.array["Limit.x"][-1] == pytest.approx(math.exp(0.7), rel=1e-6)  # CVode's global error


def test_which_interface_runs(fmus: dict[str, Path]) -> None:
    assert wants_model_exchange(fmus["Bouncing"]) and not wants_model_exchange(fmus["Types"])
    assert not wants_model_exchange(fmus["PulsesBoth"]) and wants_model_exchange(fmus["PulsesBoth"], forced=True)
    assert wants_model_exchange(fmus["PulsesBoth"], "ModelExchange")
    assert not wants_model_exchange(fmus["Bouncing"], "CoSimulation")
    with pytest.raises(MasterError, match="implementation='ModelExchange' asked, and the FMU has no Model Exchange"):
        wants_model_exchange(fmus["Types"], "ModelExchange")


def test_settings_come_from_the_ssd_annotation_and_the_flags_on_top(fmus: dict[str, Path]) -> None:
    annotation = integration_annotation(IntegrationSettings("ball", "euler", max_step=0.005))
    system = System("s", elements=(Component("ball", "resources/Bouncing.fmu"),), annotations=(annotation,))
    assert integrations(system) == {"ball": Integration("euler", 1e-5, 0.005)}
    assert integrations(system, relative_tolerance={None: 1e-9}) == {"ball": Integration("euler", 1e-9, 0.005)}
    assert integrations(system, solver={"ball": "cvode"}, max_step={None: 1.0}) == {
        "ball": Integration("cvode", 1e-5, 1.0)}
    with pytest.raises(MasterError, match=r"solver settings for \['bal'\], which name no component"):
        integrations(system, solver={"bal": "rk4"})
    with pytest.raises(MasterError, match="solver 'heun': one of cvode, euler, rk4"):
        Integration("heun")


def mixed_system(folder: Path, fmus: dict[str, Path], version: str = "", **extra: Any) -> System:
    """A system of Pulses (Model Exchange, FMI 2.0 or 3.0) and Types (FMI 2.0 co-simulation), Jacobi:
    Types.y_r -> Pulses.gain, Pulses.x -> Types.u_r, Pulses.count -> Types.u_i; its FMUs copied into ``folder``."""
    resources = folder / "resources"
    resources.mkdir(parents=True)
    for name in ("Pulses", "Types"):
        (resources / f"{name}.fmu").write_bytes(fmus[name + (version if name == "Pulses" else "")].read_bytes())
    pulses = Component("pulses", "resources/Pulses.fmu", implementation="ModelExchange", connectors=(
        Connector("gain", "input"), Connector("x", "output"), Connector("count", "output", type="Integer")))
    types = Component("types", "resources/Types.fmu", connectors=(
        Connector("u_r", "input", unit="m"), Connector("u_i", "input", type="Integer"),
        Connector("y_r", "output", unit="m")))
    return System("mixed", elements=(pulses, types), connections=(
        Connection("types", "y_r", "pulses", "gain"), Connection("pulses", "x", "types", "u_r"),
        Connection("pulses", "count", "types", "u_i")),
        default_experiment=DefaultExperiment(0.0, 2.0, 0.1, algorithm="jacobi"), root=folder, **extra)


def write_mixed(folder: Path, fmus: dict[str, Path], **extra: Any) -> Path:
    """The FMI 2.0 :func:`mixed_system` as an SSP folder."""
    (folder / "SystemStructure.ssd").write_bytes(ssd_bytes(mixed_system(folder, fmus, **extra)))
    return folder


def by_hand(fmus: dict[str, Path], tmp_path: Path, order: tuple[str, ...], stop: float,
            step: float, version: str = "") -> list[list[float]]:
    """The mixed system stepped by hand with fmpy: rows of (time, pulses.x, pulses.count, types.y_r).

    Jacobi; Types with fmpy's FMU2Slave, Pulses with fmpy's FMU2Model and ForwardEuler, its time events as
    fmpy's simulateME handles them.
    """
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model
    from fmpy.simulation import ForwardEuler

    fmi3 = version == "@3"
    made = {}
    for name, cls in (("pulses", FMU3Model if fmi3 else FMU2Model), ("types", FMU2Slave)):
        fmu = fmus["Pulses" + version if name == "pulses" else "Types"]
        md = read_model_description(str(fmu))
        folder = extract(str(fmu), unzipdir=str(tmp_path / f"hand-{name}"))
        interface = md.modelExchange if name == "pulses" else md.coSimulation
        made[name] = cls(guid=md.guid, unzipDirectory=folder, modelIdentifier=interface.modelIdentifier,
                         instanceName=name)
        made[name].instantiate()
        if name == "pulses" and fmi3:
            made[name].enterInitializationMode(startTime=0.0)
        else:
            made[name].setupExperiment(startTime=0.0)
            made[name].enterInitializationMode()
    p, c = made["pulses"], made["types"]
    # value references (me/build.py, Types.xml): pulses x 0, gain 2, count 0 (FMI 3.0: 100); types u_r 1, y_r 2, u_i 1
    get_real, set_real = (p.getFloat64, p.setFloat64) if fmi3 else (p.getReal, p.setReal)
    outputs = {"pulses": lambda: [get_real([0])[0], float(p.getInt32([100])[0] if fmi3 else p.getInteger([0])[0])],
               "types": lambda: c.getReal([2])}
    y = {name: outputs[name]() for name in made}

    def feed(name: str) -> None:
        if name == "pulses":
            set_real([2], y["types"])
        else:
            c.setReal([1], y["pulses"][:1])
            c.setInteger([1], [int(y["pulses"][1])])

    def event_iteration() -> float | None:
        needed, when = True, None
        while needed:
            needed, _, _, _, defined, when = p.updateDiscreteStates() if fmi3 else p.newDiscreteStates()
            when = when if defined else None
        return when

    next_event = None
    for name in order:
        feed(name)
        if name == "pulses":
            p.exitInitializationMode()
            next_event = event_iteration()
            p.enterContinuousTimeMode()
        else:
            c.exitInitializationMode()
        y[name] = outputs[name]()
    solver = ForwardEuler(nx=1, nz=0, get_x=p.getContinuousStates, set_x=p.setContinuousStates,
                          get_dx=p.getContinuousStateDerivatives if fmi3 else p.getDerivatives,
                          get_z=p.getEventIndicators, input=None)
    rows = [[0.0, *y["pulses"], *y["types"]]]
    for k in range(round(stop / step)):
        t, end = k * step, (k + 1) * step
        for name in made:
            feed(name)
        c.doStep(currentCommunicationPoint=t, communicationStepSize=step)
        while t < end and not math.isclose(t, end):
            target = end if next_event is None or next_event > end or math.isclose(next_event, end) else next_event
            time_event = next_event is not None and math.isclose(target, next_event)
            _, _, t = solver.step(t, target)
            p.setTime(t)
            if time_event:
                p.enterEventMode()
                next_event = event_iteration()
                p.enterContinuousTimeMode()
        y = {name: outputs[name]() for name in made}
        rows.append([end, *y["pulses"], *y["types"]])
    for fmu in made.values():
        fmu.terminate()
        fmu.freeInstance()
    return rows


@VERSIONS
def test_a_mixed_ssp_equals_the_same_system_stepped_by_hand_with_fmpy(fmus: dict[str, Path], tmp_path: Path,
                                                                      version: str) -> None:
    annotations = (integration_annotation(IntegrationSettings("pulses", "euler")),)
    # both through the SSD written and read back (SSP's Real and Integer connectors on FMI 3.0's Float64 and Int32)
    folder = tmp_path / "mixed"
    (folder / "SystemStructure.ssd").parent.mkdir(parents=True)
    ssd = ssd_bytes(mixed_system(folder, fmus, version, annotations=annotations))
    (folder / "SystemStructure.ssd").write_bytes(ssd)
    with open_simulation(folder) as simulation:
        outcome = simulation.run()
        kinds = {name: type(c).__name__ for name, c in simulation.execution.components.items()}
        order = simulation.order
    assert kinds == {"pulses": "ModelExchangeComponent", "types": "FmuComponent"}
    a = outcome.result.array
    ours = np.column_stack([a["time"], a["pulses.x"], a["pulses.count"], a["types.y_r"]])
    theirs = np.array(by_hand(fmus, tmp_path, order, 2.0, 0.1, version))
    assert ours.shape == theirs.shape == (21, 4)
    assert np.array_equal(ours, theirs)
    assert ours[-1, 2] == 4  # the four time events passed


def test_an_unknown_implementation_is_one_problem_naming_it(fmus: dict[str, Path], tmp_path: Path) -> None:
    folder = write_mixed(tmp_path / "mixed", fmus)
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text(encoding="utf-8").replace('implementation="ModelExchange"',
                                                           'implementation="Exchange"'), encoding="utf-8")
    with pytest.raises(SspError, match=r"SystemStructure.ssd:5: not valid SSP 1.0: .*'implementation'.*'Exchange'"):
        load(folder)
    assert load(write_mixed(tmp_path / "again", fmus)).component("pulses").implementation == "ModelExchange"


def test_a_failing_solver_is_a_step_error_naming_the_component(fmus: dict[str, Path]) -> None:
    component = ModelExchangeComponent("rob", fmus["Robertson"], integration=Integration("cvode", 1e-8))
    try:
        component.enter_initialization(0.0)
        component.exit_initialization()
        with pytest.raises(StepError, match=r"component 'rob' failed at t = 0 s with status Error.*CVode"):
            component.do_step(0.0, 1e5)  # more than CVode's 500 steps to the communication point
    finally:
        component.close()


def test_wcfmi_run_takes_a_model_exchange_fmu_and_its_solver_flags(fmus: dict[str, Path], tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from fmpy.util import read_csv

    from wcfmi import cli

    # before issue 20: "the master runs FMI 2.0 co-simulation FMUs; this is FMI 2.0 without co-simulation"
    out = tmp_path / "ball.csv"
    assert cli.main(["run", str(fmus["Bouncing"]), "--solver", "euler", "--output", str(out)]) == 0
    assert "\nBouncing: Model Exchange (FMI 2.0), euler\n" in capsys.readouterr().out
    ours = read_csv(str(out))
    theirs = grid_rows(reference(fmus["Bouncing"], "Euler", 0.01, 3.0), ours["time"])
    assert len(ours) == 301 and np.array_equal(ours["Bouncing.h"], theirs["h"])
    with pytest.raises(SystemExit):
        cli.main(["run", str(fmus["Bouncing"]), "--solver", "Bouncing=heun"])
    assert "'Bouncing=heun': expected [component=]value ('heun': the solver is one of cvode, euler, rk4)" in (
        capsys.readouterr().err)
    assert cli.main(["run", str(fmus["Bouncing"]), "--rtol", "ball=1e-8"]) == 2
    assert "wcfmi: error: solver settings for ['ball'], which name no component of Bouncing.fmu" in (
        capsys.readouterr().err)


def test_an_fmu_with_both_interfaces_runs_co_simulation_and_model_exchange_when_asked(fmus: dict[str, Path]) -> None:
    both = fmus["PulsesBoth"]
    with open_simulation(both) as simulation:
        assert type(simulation.execution.components["PulsesBoth"]).__name__ == "FmuComponent"
        cs = simulation.run().result.array
    outcome, component = run(both, 0.1, 2.0, Integration("euler"), model_exchange=True)
    assert isinstance(component, ModelExchangeComponent)
    me = outcome.result.array
    theirs = grid_rows(reference(both, "Euler", 0.1, 2.0), me["time"])
    assert np.array_equal(me["PulsesBoth.x"], theirs["x"])
    # the frame's fmi2DoStep handles the mid-step time events at the step's end: another trajectory
    assert cs["PulsesBoth.count"][-1] == me["PulsesBoth.count"][-1] == 4
    assert not np.array_equal(cs["PulsesBoth.x"], me["PulsesBoth.x"])


def decay_reference(fmu: Path, solver: str, step: float, stop: float, rtol: float | None = None,
                    **start: Any) -> tuple[Any, list[str]]:
    """fmpy.simulate_fmu on Decay: its rows on the grid and, read after the last solver step at each grid time,
    the Binary output ``echo`` in hex (fmpy records no Binary)."""
    from fmpy import simulate_fmu

    echo: dict[float, str] = {}

    def after(time: float, recorder: Any) -> bool:
        echo[round(time / step) * step if math.isclose(time / step, round(time / step)) else time] = (
            recorder.fmu.getBinary([301])[0].hex())
        return True

    result = simulate_fmu(str(fmu), solver=solver, step_size=step, output_interval=step, stop_time=stop,
                          relative_tolerance=rtol, fmi_type="ModelExchange", start_values=start, step_finished=after)
    return result, [echo[k] for k in sorted(echo) if any(math.isclose(k, t) for t in result["time"])]


def columns_of(result: Any, name: str) -> np.ndarray:
    """fmpy's column ``name``, an array's values flattened row-major as the master's ``name[i,j]`` columns."""
    return np.asarray(result[name]).reshape(len(result), -1)


@pytest.mark.parametrize("solver", ["euler", "cvode"])
def test_fmi3_arrays_and_binary_in_model_exchange_equal_fmpy(fmus: dict[str, Path], solver: str) -> None:
    # before: "variable 'x' is an array (Float64); the master runs FMI 3.0 Model Exchange FMUs of scalar ..."
    fmu, step, stop = fmus["Decay@3"], 0.1, 2.0
    integration = Integration("euler") if solver == "euler" else Integration("cvode", 1e-8)
    outcome, component = run(fmu, step, stop, integration, parameters={"Decay.tag": "10ff", "Decay.rate": "2 0.25"})
    ours = outcome.result.array
    assert component.output_names == ("x[1]", "x[2]", "xx[1,1]", "xx[1,2]", "xx[2,1]", "xx[2,2]", "count", "echo")
    assert component.output_types[:2] == ("Float64", "Float64") and component.output_types[-1] == "Binary"
    full, echo = decay_reference(fmu, "Euler" if solver == "euler" else "CVode", step, stop,
                                 1e-8 if solver == "cvode" else None, tag="10ff", rate=[2.0, 0.25])
    theirs = grid_rows(full, ours["time"])
    assert len(theirs) == len(ours) == 21
    for name, width in (("x", 2), ("xx", 4), ("count", 1)):
        columns = [c for c in component.output_names if c == name or c.startswith(f"{name}[")]
        expected = columns_of(theirs, name)
        assert len(columns) == width == expected.shape[1]
        for j, column in enumerate(columns):
            a, b = ours[f"Decay.{column}"].astype(float), expected[:, j].astype(float)
            if solver == "euler":
                assert np.array_equal(a, b), column
            else:
                assert np.max(np.abs(a - b)) <= 1e-6 * max(float(b.max() - b.min()), 1e-300), column
    assert list(ours["Decay.echo"][1:]) == echo[-20:]  # fmpy reads after each step; four time events passed
    assert ours["Decay.echo"][-1] == bytes([0x10 + 4, (0xff + 4) % 256]).hex() and ours["Decay.count"][-1] == 4
    if solver == "cvode":  # x1' = -2 x1 from 1 (u = 0)
        assert ours["Decay.x[1]"][-1] == pytest.approx(math.exp(-2 * stop), rel=1e-6)


def test_an_fmi3_clock_is_refused_in_one_line_naming_it(fmus: dict[str, Path], tmp_path: Path) -> None:
    import zipfile

    fmu = tmp_path / "Pulses.fmu"
    with zipfile.ZipFile(fmus["Pulses@3"]) as source, zipfile.ZipFile(fmu, "w") as target:
        for item in source.namelist():
            data = source.read(item)
            if item == "modelDescription.xml":
                data = data.replace(b"  </ModelVariables>", b'    <Clock name="tick" valueReference="9" '
                                    b'causality="input" variability="discrete" intervalVariability="triggered"/>\n'
                                    b"  </ModelVariables>")
            target.writestr(item, data)
    with pytest.raises(MasterError, match=r"component 'p': .*Pulses.fmu: variable 'tick' is of type Clock; "
                                          "the master runs FMI 3.0 Model Exchange FMUs without clocks"):
        ModelExchangeComponent("p", fmu)


@pytest.mark.parametrize("step", [0.05, 0.2])
def test_rk4_locates_the_bounces_inside_its_steps_and_euler_keeps_them_at_the_step_end(fmus: dict[str, Path],
                                                                                       step: float) -> None:
    # the fall h = 1 - g t^2 / 2 is a quadratic, which RK4 integrates exactly: what is left is the root finding's
    # error. Before: every bounce at the end of its step (up to a step off the closed form), and once a flight
    # was shorter than a step the ball fell through the floor
    g, e, v_min = 9.81, 0.7, 0.1
    outcome, component = run(fmus["Bouncing"], step, 3.0, Integration("rk4"))
    bounces = [t for t, kind in component.events if kind == "state"]
    speeds = [math.sqrt(2 * g)]  # the speed at each impact, e times the one before; at rest once below v_min
    while e * speeds[-1] >= v_min:
        speeds.append(e * speeds[-1])
    exact = np.cumsum([math.sqrt(2 / g), *(2 * e * v / g for v in speeds[:-1])])
    assert len(bounces) == len(exact) == 11
    assert np.max(np.abs(np.array(bounces) - exact)) < 1e-9 * step
    assert all(not math.isclose(t / step, round(t / step)) for t in bounces)  # inside steps, not at their ends
    assert [kind for _, kind in component.events] == ["state"] * len(bounces)  # no time event made up
    h = outcome.result.array["Bouncing.h"]
    assert h.min() >= 0 and h[-1] == 0
    _, component = run(fmus["Bouncing"], step, 3.0, Integration("euler"))  # euler: fmpy's, at the step's end
    assert all(math.isclose(t / step, round(t / step)) for t, _ in component.events)


def steps(component: Any, start: float, step: float, count: int) -> list[list[float]]:
    """``count`` steps from ``start``: the outputs after each."""
    rows = []
    for k in range(count):
        component.do_step(start + k * step, step)
        rows.append(component.outputs.tolist())
    return rows


@pytest.mark.parametrize(("name", "solver"), [("Bouncing", "cvode"), ("Bouncing@3", "cvode"), ("Bouncing@3", "rk4"),
                                              ("Decay@3", "euler"), ("Pulses", "euler")])
def test_a_restored_state_steps_again_to_the_bit(fmus: dict[str, Path], name: str, solver: str) -> None:
    # before: no save_state (is_stateful false); a ball saved in flight bounces again after the restore
    from wcfmi.master import is_stateful

    component = ModelExchangeComponent("c", fmus[name], integration=Integration(solver, 1e-8))
    try:
        component.enter_initialization(0.0)
        with pytest.raises(MasterError, match=r"the state is saved between two steps .*not in state 'initialization'"):
            component.save_state()
        component.exit_initialization()
        assert is_stateful(component)
        steps(component, 0.0, 0.1, 3)
        saved, events = component.save_state(), list(component.events)
        first = steps(component, 0.3, 0.1, 12)
        after_first = list(component.events)
        assert after_first != events  # events (bounces, time events) came after the save
        component.restore_state(saved)
        assert component.events == events
        again = steps(component, 0.3, 0.1, 12)
        assert again == first and component.events == after_first  # to the bit, the same events at the same times
    finally:
        component.close()


@VERSIONS
def test_the_end_of_a_run_is_said_in_the_fmus_own_words(fmus: dict[str, Path], version: str,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    from wcfmi import cli

    # before: "(fmi2Terminated)", a co-simulation status, for a Model Exchange FMU of either version
    assert cli.main(["run", str(fmus["Limit" + version]), "--solver", "cvode", "--rtol", "1e-8"]) == 0
    update = "fmi3UpdateDiscreteStates" if version else "fmi2NewDiscreteStates"
    assert f"Limit ended the run at t = 0.7 s ({update}' terminateSimulation)" in capsys.readouterr().out
