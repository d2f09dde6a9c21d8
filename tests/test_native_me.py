"""Issue 20, item 4: the continuous native models as Model Exchange (Wheelchair, CasterEstimator; FMI 2.0 and 3.0).

The kernels' derivative functions are the Python models' ODEs to the bit (models.md §1 (C1), §2 (W1), (W2)), the
ones their co-simulation steps integrate. Under fmpy's CVode (relative tolerance 1e-8) on the demo's inputs, held
over each step, the ME FMUs equal a tight solve_ivp of the Python ODE (the chair: within 5e-5 of each output's
range, ten times closer than its co-simulation twin's backward Euler), and so their co-simulation twins within the
twins' own error (the caster's exact step: within 1e-6 rad); their event indicators put a wheel reversing and a caster
passing +-pi at the solve_ivp event times (within 1e-6 s).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import needs

needs("fmpy")

from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from native_twins import Twins  # noqa: E402
from wcfmi.checkout import native_twins  # noqa: E402
from wcfmi.master.parameters import parameter_values, typed_parameters  # noqa: E402
from wcfmi.models.caster import caster_rate  # noqa: E402
from wcfmi.models.wheelchair import derivatives  # noqa: E402
from wcfmi.native.build import NativeFmu, build_variant  # noqa: E402
from wcfmi.simulation import simulate  # noqa: E402
from wcfmi.ssp import load  # noqa: E402

H = 0.01
"""The communication step of the comparisons [s]: the demo's inputs sampled and held over it."""
STOP = 8.0
"""The demo's first seconds compared [s]: pushes from rest, then the left turn's start."""


@pytest.fixture(scope="module")
def me_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, NativeFmu]:
    """The two continuous models as FMI 2.0 CS+ME (``<Name>``) and FMI 3.0 CS+ME (``<Name>3``)."""
    out = tmp_path_factory.mktemp("me")
    built = {}
    for script in ("wheelchair.py", "caster_estimator.py"):
        for variant in ("fmi2-me", "fmi3"):
            fmu = build_variant(Path("fmus") / script, out, variant=variant, portable=False)
            built[fmu.model + ("3" if variant == "fmi3" else "")] = fmu
    return built


def test_the_kernel_derivatives_are_the_python_odes_to_the_bit() -> None:
    rng = np.random.default_rng(20)
    chair = Twins("wheelchair.py")
    kernel = chair.compile()
    for dynamics in ("WSC", "WSL", "IRE"):
        model, _, _ = chair.make(kernel, {"dynamics": dynamics}, (0.0,) * 4)
        for _ in range(100):
            v, omega, psi = rng.normal(0.0, 1.0, 3) * (1.0, 0.0 if dynamics == "WSL" else 1.0, 3.0)
            inputs = model.Inputs(*rng.normal(0.0, 20.0, 2), *rng.uniform(-math.pi, math.pi, 2))
            dx, _, z = kernel.derivatives((v, omega, 0.3, -0.2, psi, 1.0, 2.0), inputs)
            c = model.coefficients
            assert dx[:2] == derivatives(c, v, omega, inputs)
            assert dx[2:] == (v * math.cos(psi), v * math.sin(psi), omega, (v - c.b * omega) / c.r,
                              (v + c.b * omega) / c.r)
            if dynamics == "WSL":  # one resistance, at the chair's speed; the other slots never cross 0
                assert z == (v, 1.0, 1.0, 1.0, 1.0)
            else:  # the rear wheels' ground speeds first
                assert z[:2] == (v - c.b * omega, v + c.b * omega) and len(z) == 5
    caster = Twins("caster_estimator.py")
    kernel = caster.compile()
    model, _, _ = caster.make(kernel, {}, (0.0,) * 4)
    p = model.params
    for _ in range(100):
        phi = tuple(rng.uniform(-4.0, 4.0, 2))
        w_l, w_r = rng.normal(0.0, 3.0, 2)
        dx, state, z = kernel.derivatives((*phi, 0.0, 0.0, 0.0, 0.0), (w_l, w_r, 0.5, 0.7))
        v, omega = p.r * (w_r + w_l) / 2.0, p.r * (w_r - w_l) / (2.0 * p.b)
        assert dx == (caster_rate(phi[0], v, omega, p.x_s, p.y_s, p.d), caster_rate(phi[1], v, omega, p.x_s, -p.y_s,
                                                                                    p.d))
        assert state[2:4] == (0.5, 0.7) and z == (math.cos(phi[0] / 2), math.cos(phi[1] / 2))


def python_values(twins: Twins, typed: dict[str, Any]) -> dict[str, Any]:
    """FMU parameter values as the Python model takes them: an Enumeration's value as its item's name."""
    return {k: twins.layout.choices[k][v - 1] if k in twins.layout.choices else v for k, v in typed.items()}


def held(t: np.ndarray, names: Sequence[str], u: np.ndarray) -> np.ndarray:
    """fmpy's input table of ``u[k]`` held over [t_k, t_k+1): each step's row twice, at its start and its end."""
    table = np.zeros(2 * (len(t) - 1), dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
    table["time"][0::2], table["time"][1::2] = t[:-1], t[1:]
    for j, name in enumerate(names):
        table[name][0::2] = table[name][1::2] = u[:-1, j]
    return table


def me_run(fmu: Path, t: np.ndarray, names: Sequence[str], u: np.ndarray, params: dict[str, Any]) -> Any:
    """fmpy's Model Exchange simulation by CVode at relative tolerance 1e-8, output every H and at each event."""
    return simulate_fmu(str(fmu), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-8,
                        stop_time=float(t[-1]), output_interval=H, input=held(t, names, u), start_values=params)


def cs_run(fmu: Path, t: np.ndarray, names: Sequence[str], u: np.ndarray, params: dict[str, Any],
           outputs: Sequence[str], folder: Path) -> np.ndarray:
    """The co-simulation twin stepped by fmpy's FMU2Slave with ``u[k]`` held from t_k: the outputs at every t_k."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(folder)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="twin")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    for name, value in params.items():
        (slave.setInteger if isinstance(value, int) and not isinstance(value, bool) else slave.setReal)(
            [vr[name]], [value])
    slave.enterInitializationMode()
    slave.setReal([vr[n] for n in names], list(u[0]))
    slave.exitInitializationMode()
    rows = [slave.getReal([vr[n] for n in outputs])]
    for k in range(len(t) - 1):
        slave.setReal([vr[n] for n in names], list(u[k]))
        slave.doStep(t[k], t[k + 1] - t[k])
        rows.append(slave.getReal([vr[n] for n in outputs]))
    slave.terminate()
    slave.freeInstance()
    return np.array(rows)


def reference(rhs: Callable[[np.ndarray, np.ndarray], list[float]], x0: Sequence[float], t: np.ndarray,
              u: np.ndarray, events: Sequence[Callable[[float, np.ndarray], float]] = (),
              ) -> tuple[np.ndarray, list[float]]:
    """A tight solve_ivp (DOP853, rtol 1e-11) of ``rhs(x, u_k)`` over each step: the states at every t_k, and the
    times where any of ``events`` crosses 0, sorted."""
    rows, found, x = [np.asarray(x0, float)], [], np.asarray(x0, float)
    for k in range(len(t) - 1):
        solution = solve_ivp(lambda _, x, k=k: rhs(x, u[k]), (t[k], t[k + 1]), x, method="DOP853", rtol=1e-11,
                             atol=1e-12, events=list(events) or None)
        x = solution.y[:, -1]
        rows.append(x)
        found += [float(time) for times in (solution.t_events or []) for time in times]
    return np.array(rows), sorted(found)


def at_grid(result: Any, t: np.ndarray) -> Any:
    """The rows of an fmpy result at the grid's times (an event adds rows between them)."""
    keep = [int(np.flatnonzero(np.isclose(result["time"], tk, rtol=0, atol=1e-9))[-1]) for tk in t]
    return result[keep]


def event_times(result: Any) -> list[float]:
    """The times of the events fmpy recorded: a time off the output grid, twice."""
    times = result["time"]
    off = ~np.isclose(np.round(times / H) * H, times, rtol=0, atol=1e-9)
    return sorted({float(x) for x in times[off]})


@pytest.fixture(scope="module")
def demo(ssp_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, dict[str, Any]], Any]:
    """The native ergometer's first 8 s with the system's own left turn (from 6.7 s): the demo's inputs of chair and
    caster; and their parameters."""
    system = load(ssp_dir)
    twins = native_twins(system, tmp_path_factory.mktemp("demo_native"))
    values = parameter_values(system)
    params = {name: typed_parameters(name, values.get(name, {}), twins[name]) for name in ("chair", "caster")}
    return params, simulate(ssp_dir, stop_time=STOP, twins=twins).result  # the turn: the User's own parameters


@pytest.mark.parametrize("name", ["Wheelchair", "Wheelchair3"])
def test_the_me_wheelchair_on_the_demo_equals_a_tight_solve_and_its_cs_twin(
        name: str, me_fmus: dict[str, NativeFmu], demo: tuple[dict[str, dict[str, Any]], Any],
        tmp_path: Path) -> None:
    params, result = demo
    t = np.round(np.arange(0.0, STOP + H / 2, H), 9)
    rows = np.searchsorted(result["time"], t - 1e-9)
    inputs = ("M_L", "M_R", "phi_L", "phi_R")
    u = np.column_stack([result[source][rows] for source in ("biofeedback.M_eff_L", "biofeedback.M_eff_R",
                                                               "caster.phi_L", "caster.phi_R")])
    chair = Twins("wheelchair.py")
    model, state0, _ = chair.make(chair.compile(), python_values(chair, params["chair"]), (0.0,) * 4)
    c = model.coefficients

    def rhs(x: np.ndarray, uk: np.ndarray) -> list[float]:
        dv, dw = derivatives(c, x[0], x[1], model.Inputs(*uk))
        return [dv, dw, x[0] * math.cos(x[4]), x[0] * math.sin(x[4]), x[1]]

    exact, _ = reference(rhs, (state0.v, state0.omega, state0.x, state0.y, state0.psi), t, u)
    outputs = ("v", "omega", "x", "y", "psi")
    me = at_grid(me_run(me_fmus[name].path, t, inputs, u, params["chair"]), t)
    cs = cs_run(me_fmus["Wheelchair"].path, t, inputs, u, params["chair"], outputs, tmp_path / "cs")
    assert np.ptp(exact[:, 0]) > 0.5 and np.ptp(exact[:, 4]) > 0.05  # pushed, and turning
    for j, output in enumerate(outputs):
        span = np.ptp(exact[:, j])
        me_error = np.max(np.abs(me[output] - exact[:, j])) / span
        cs_error = np.max(np.abs(cs[:, j] - exact[:, j])) / span
        # measured: ME 1.3e-6 (v) to 1.7e-5 (y, whose range is 5 mm), CS 2.3e-5 (v) to 7.1e-4 (omega)
        assert me_error < 5e-5 and me_error < cs_error / 10, (output, me_error, cs_error)
        assert cs_error < 2e-3, (output, cs_error)  # backward Euler, O(h_max)
        assert np.max(np.abs(me[output] - cs[:, j])) / span <= cs_error + me_error, output


@pytest.mark.parametrize("name", ["CasterEstimator", "CasterEstimator3"])
def test_the_me_caster_on_the_demo_equals_its_exact_cs_twin(
        name: str, me_fmus: dict[str, NativeFmu], demo: tuple[dict[str, dict[str, Any]], Any],
        tmp_path: Path) -> None:
    params, result = demo
    t = np.round(np.arange(0.0, STOP + H / 2, H), 9)
    rows = np.searchsorted(result["time"], t - 1e-9)
    inputs = ("omega_L", "omega_R")
    u = np.column_stack([result[f"chair.{n}"][rows] for n in inputs])
    me = at_grid(me_run(me_fmus[name].path, t, inputs, u, params["caster"]), t)
    cs = cs_run(me_fmus["CasterEstimator"].path, t, inputs, u, params["caster"], ("phi_L", "phi_R"), tmp_path)
    for j, output in enumerate(("phi_L", "phi_R")):
        assert np.max(np.abs(me[output] - cs[:, j])) < 1e-6, output  # [rad]; measured 1.2e-7


@pytest.mark.parametrize("name", ["CasterEstimator", "CasterEstimator3"])
def test_the_caster_passing_pi_is_an_event_at_the_solve_ivp_time(name: str, me_fmus: dict[str, NativeFmu],
                                                                 tmp_path: Path) -> None:
    """A pivot spin from phi = 2.8 rad drags both casters round through +-pi (models.md §1): the output angle
    flips from pi to -pi there, an event of the ME FMU at the time solve_ivp finds; the CS twin flips in that
    step."""
    t = np.round(np.arange(0.0, 2.0 + H / 2, H), 9)
    u = np.tile([2.0, -2.0], (len(t), 1))
    params = {"phi_L0": 2.8, "phi_R0": 2.8}
    caster = Twins("caster_estimator.py")
    model, _, _ = caster.make(caster.compile(), params, (0.0,) * 4)
    p = model.params

    def rhs(x: np.ndarray, uk: np.ndarray) -> list[float]:
        v, omega = p.r * (uk[1] + uk[0]) / 2.0, p.r * (uk[1] - uk[0]) / (2.0 * p.b)
        return [caster_rate(x[0], v, omega, p.x_s, p.y_s, p.d), caster_rate(x[1], v, omega, p.x_s, -p.y_s, p.d)]

    _, expected = reference(rhs, (2.8, 2.8), t, u, (lambda _, x: math.cos(x[0] / 2),
                                                    lambda _, x: math.cos(x[1] / 2)))
    assert len(expected) == 2  # each caster once
    result = me_run(me_fmus[name].path, t, ("omega_L", "omega_R"), u, params)
    found = event_times(result)
    assert len(found) == len(expected) and np.allclose(found, expected, rtol=0, atol=1e-6), (found, expected)
    cs = cs_run(me_fmus["CasterEstimator"].path, t, ("omega_L", "omega_R"), u, params, ("phi_L", "phi_R"), tmp_path)
    flips = sorted(float(t[k + 1]) for k, j in zip(*np.nonzero(np.abs(np.diff(cs, axis=0)) > math.pi), strict=True))
    assert len(flips) == len(expected) and all(0 < f - e <= H for f, e in zip(flips, expected, strict=True))
    assert np.max(np.abs(at_grid(result, t)["phi_L"] - cs[:, 0])) < 1e-5  # [rad]: 1.0e-6 measured, swinging fast


@pytest.mark.parametrize("name", ["Wheelchair", "Wheelchair3"])
def test_the_chair_rolling_back_is_an_event_at_the_solve_ivp_time(name: str, me_fmus: dict[str, NativeFmu],
                                                                 tmp_path: Path) -> None:
    """Pushed forward 1 s, then braked: the rear wheels' ground speed v crosses 0 when the chair starts rolling
    back, where the Coulomb resistance reverses (models.md §2): an event at the time solve_ivp finds."""
    t = np.round(np.arange(0.0, 2.0 + H / 2, H), 9)
    u = np.array([[20.0, 20.0, 0.0, 0.0] if tk < 1.0 else [-30.0, -30.0, 0.0, 0.0] for tk in t])
    params = {"dynamics": 3}  # IRE: two wheels, indicators v -+ b omega
    chair = Twins("wheelchair.py")
    model, state0, _ = chair.make(chair.compile(), {"dynamics": "IRE"}, (0.0,) * 4)
    c = model.coefficients

    def rhs(x: np.ndarray, uk: np.ndarray) -> list[float]:
        return list(derivatives(c, x[0], x[1], model.Inputs(*uk)))

    exact, events = reference(rhs, (state0.v, state0.omega), t, u, (lambda _, x: x[0],))
    expected = [e for e in events if e > 0.0]  # not the start at rest
    assert len(expected) == 1 and 1.0 < expected[0] < 2.0
    result = me_run(me_fmus[name].path, t, ("M_L", "M_R", "phi_L", "phi_R"), u, params)
    found = event_times(result)
    assert np.allclose(found, expected, rtol=0, atol=1e-6), (found, expected)
    assert np.max(np.abs(at_grid(result, t)["v"] - exact[:, 0])) < 1e-6 * np.ptp(exact[:, 0])


def test_the_angle_fed_caster_refuses_model_exchange_saying_why(me_fmus: dict[str, NativeFmu],
                                                                 tmp_path: Path) -> None:
    """The angle feed differentiates its inputs over a step: an ME instance fails initialization, naming it."""
    import ctypes

    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import (
        FMU2Model,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    libc = ctypes.CDLL(None)
    libc.calloc.restype, libc.calloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t, ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    messages: list[str] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, text: messages.append(text.decode()))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
    fmu = me_fmus["CasterEstimator"].path
    md = read_model_description(str(fmu))
    feed = next(v for v in md.modelVariables if v.name == "feed")
    model = FMU2Model(guid=md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(tmp_path)),
                      modelIdentifier=md.modelExchange.modelIdentifier, instanceName="caster")
    model.instantiate(callbacks=callbacks)
    model.setInteger([feed.valueReference], [[i.name for i in feed.declaredType.items].index("angle") + 1])
    model.setupExperiment(startTime=0.0)
    model.enterInitializationMode()
    with pytest.raises(FMICallException):
        model.exitInitializationMode()
    assert messages == ["CasterEstimator 'caster': initialization failed: CasterParams.feed = angle: the angle feed "
                        "differentiates its inputs over a step, so it has no Model Exchange form: use feed = speed"]
    model.freeInstance()


@pytest.mark.parametrize("name", ["Wheelchair", "Wheelchair3"])
def test_our_master_integrates_the_native_me_chair_as_fmpy_does(me_fmus: dict[str, NativeFmu], name: str) -> None:
    # The chair rolling and turning from v0 = 1.5 m/s, omega0 = 0.3 rad/s, no hands, until its wheels stop (the
    # Coulomb contacts' event indicators): wcfmi's CVode and fmpy's, both at relative 1e-8, within 1e-6 of each
    # output's range over 14 s, the stop included.
    from wcfmi.master.exchange import Integration

    fmu = str(me_fmus[name].path)
    start = {"v0": 1.5, "omega0": 0.3}
    ours = simulate(fmu, stop_time=14.0, step=H, model_exchange=True, parameters={f"Wheelchair.{k}": v for k, v in
                                                                               start.items()},
                    integration={"Wheelchair": Integration("cvode", 1e-8)}).result
    theirs = simulate_fmu(fmu, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-8, stop_time=14.0,
                          output_interval=H, start_values=start, output=["v", "omega", "x", "y", "psi"])
    t = theirs["time"]  # fmpy also records each event's time, and twice an event on the grid: its grid points only
    keep = np.isclose(t, np.round(t / H) * H, rtol=0, atol=1e-9) & np.r_[t[1:] != t[:-1], True]
    theirs = theirs[keep]
    assert len(ours) == len(theirs) == 1401 and len(t) > 1401  # events were met
    for out in ("v", "omega", "x", "y", "psi"):
        mine, span = ours[f"Wheelchair.{out}"], float(np.ptp(theirs[out]))
        assert span > 0.1, out
        np.testing.assert_allclose(mine, theirs[out], rtol=0, atol=1e-6 * span, err_msg=out)
    assert abs(ours["Wheelchair.v"][-1]) < 1e-6 and ours["Wheelchair.v"][700] > 0.3  # it rolled, then stopped
