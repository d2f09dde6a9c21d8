"""The default ergometer SSP in every master (issue 11, items 3 and 4): the same physics in Jacobi as in
Gauss-Seidel, and our master in Jacobi equal to libcosim over the whole 20 s run.

The user's hand impedance reaches the motor plant as its affine form M = M_free − K_h (θ − θ_ref) − B_h ω
− I_h ω̇ (docs/models.md §3, (P4)), applied by the plant with its own wheel's state, so the stiff hand-wheel loop
is closed inside one FMU whatever the master's coupling; the push clock reads the master's time and switches
within 1e-6 h of an event (models.base.EVENT_TOLERANCE), so libcosim's steps from integer nanoseconds switch on
our master's steps. One run per (algorithm, step) on the native twins, shared by the module.
"""

from __future__ import annotations

import math
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import needs

needs("lxml", "fmpy", "pythonfmu")

from wcfmi import ergometer  # noqa: E402
from wcfmi.checkout import native_twins  # noqa: E402
from wcfmi.master import Recorder, open_system  # noqa: E402
from wcfmi.models.merit import tracking_error  # noqa: E402
from wcfmi.results import Result  # noqa: E402
from wcfmi.ssp import load  # noqa: E402

STOP = 20.0


@pytest.fixture(scope="module")
def folder(ssp_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """This module's copy of the SSP (its native twins are built beside its FMUs)."""
    copy = tmp_path_factory.mktemp("jacobi") / "ssp"
    shutil.copytree(ssp_dir, copy)
    return copy


_RUNS: dict[tuple[str, float], Result] = {}


def run(folder: Path, algorithm: str, step: float) -> Result:
    """The 20 s turning demo on the native twins through our master, recorded at every step (once per module).

    The turn is the system's own (the User's ``turn_*`` parameters in ``adult_user.ssv``): no scenario.
    """
    if (algorithm, step) not in _RUNS:
        system = load(folder)
        twins = native_twins(system, folder / "resources" / "native")
        execution, _ = open_system(folder, algorithm=algorithm, step=step, twins=twins)
        recorder = Recorder()
        with execution:
            execution.run(STOP, observers=[recorder])
        _RUNS[algorithm, step] = recorder.result()
    return _RUNS[algorithm, step]


def errors(result: Result) -> list[float]:
    """Tracking error RMS(ω_wheel − ω*)/RMS(ω*) of each side [%] (models.md §3)."""
    return [100.0 * tracking_error(result[f"plant.omega_{s}"], result[f"chair.omega_{s}"]) for s in "LR"]


@pytest.mark.parametrize("step", [1e-3, 2e-3])
def test_gauss_seidel_and_jacobi_give_the_same_physics(folder: Path, step: float) -> None:
    # Issue 11: "Gauss-Seidel and Jacobi differ by less than 1 % in distance and tracking error; tracking error
    # <= 0.9 % under both" (at 1 ms and at 2 ms). Before the affine form Jacobi gave 11 % at 1 ms.
    gs, jacobi = run(folder, "gauss-seidel", step), run(folder, "jacobi", step)
    for result in (gs, jacobi):
        assert max(errors(result)) <= 0.9
        assert np.max(np.abs(result["user.M_L"])) < 60.0  # no hand-moment blow-up (it was > 130 N.m)
    distance = [float(r["chair.x"][-1] - r["chair.x"][0]) for r in (gs, jacobi)]
    assert distance[0] > 15.0  # it rolled: 20 s of cruising at 1.2 m/s with a turn
    assert abs(distance[1] - distance[0]) < 0.01 * distance[0]
    assert np.all(np.abs(np.subtract(errors(jacobi), errors(gs))) < 1.0)  # percentage points


def test_the_packed_ergometer_in_libcosimpy_equals_jacobi_at_every_step_and_gives_the_demos_numbers(
        folder: Path, tmp_path: Path) -> None:
    # Issue 11: "our master in Jacobi equals libcosimpy to 1e-9 at every step of the whole run" (it held only
    # until t = 4.6 s, where a push end fell one step apart). Issue 21: "the packed ergometer run by libcosimpy
    # (Jacobi) equals `wcfmi run --algorithm jacobi` at every step and reproduces the demo's distance and final
    # heading": the archive `wcfmi pack` writes (the native twins, the turn in the User's parameters), as it is.
    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from wcfmi.native.build import plan_platforms
    from wcfmi.pack import pack

    ours = run(folder, "jacobi", 1e-3)
    packed = pack(folder, tmp_path / "ergometer.ssp")  # as a user hands it over: every platform's binary
    assert packed.native == ergometer.ORDER and packed.python == () and packed.problems == ()
    platforms = {p.platform.folder for p in plan_platforms(portable=True) if p.toolchain is not None}
    with zipfile.ZipFile(packed.path) as archive:
        for member in (n for n in archive.namelist() if n.endswith(".fmu")):
            with zipfile.ZipFile(archive.open(member)) as fmu:
                carried = {n.split("/")[1] for n in fmu.namelist() if n.startswith("binaries/") and n.count("/") > 1}
            assert carried == platforms, member  # before: this machine's linux64 only
    log_output_level(CosimLogLevel.ERROR)
    cosim = CosimExecution.from_ssp_file(str(packed.path))
    observer = CosimObserver.create_last_value()
    cosim.add_observer(observer)
    plan = []
    for name in ergometer.ORDER:
        index = cosim.slave_index_from_instance_name(name)
        variables = {v.name.decode(): v for v in cosim.slave_variables(index)}
        outputs = [n.partition(".")[2] for n in ours.names if n.startswith(f"{name}.")]
        reals = [o for o in outputs if variables[o].type == 0]
        bools = [o for o in outputs if variables[o].type == 3]
        plan.append((name, index, reals, [variables[o].reference for o in reals], bools,
                     [variables[o].reference for o in bools]))
    n = round(STOP / 1e-3)
    got = {name: np.empty(n) for name in ours.names[1:]}
    for k in range(n):
        assert cosim.step()
        for name, index, reals, real_refs, bools, bool_refs in plan:
            for o, v in zip(reals, observer.last_real_values(index, real_refs), strict=True):
                got[f"{name}.{o}"][k] = v
            if bools:
                for o, b in zip(bools, observer.last_boolean_values(index, bool_refs), strict=True):
                    got[f"{name}.{o}"][k] = float(b)
    assert cosim.status().current_time == round(STOP * 1e9)
    assert np.array_equal(got["user.contact_L"], ours["user.contact_L"][1:])  # every switch on the same step
    worst = {name: float(np.max(np.abs(v - ours[name][1:]))) for name, v in got.items()}
    assert max(worst.values()) <= 1e-9, sorted(worst.items(), key=lambda kv: -kv[1])[:3]
    assert np.sum(np.diff(ours["user.contact_L"]) > 0.5) == 20  # the whole run pushed, at 1 Hz
    # the demo's figures (`make demo`, Gauss-Seidel: 22.58 m along the path, a final heading of 43.8 deg, which
    # tests/test_pack.py holds for a copy of ssp/); Jacobi's, here in libcosim: 22.58 m, 43.88 deg
    x = np.concatenate([ours["chair.x"][:1], got["chair.x"]])
    y = np.concatenate([ours["chair.y"][:1], got["chair.y"]])
    assert round(float(np.sum(np.hypot(np.diff(x), np.diff(y)))), 2) == 22.58
    assert abs(math.degrees(float(got["chair.psi"][-1])) - 43.8) < 0.1


def test_coupling_watch_warns_once_per_variable_and_of_a_tracking_error(caplog: pytest.LogCaptureFixture) -> None:
    # Issue 11: the run warns when a coupling diverges instead of exiting 0 quietly: one line naming the variable,
    # value, unit and time (the first time it passes its limit), and one per tracking error past its limit.
    from wcfmi.master import CouplingWatch

    watch = CouplingWatch({"user.M_L": 100.0, "absent.x": 1.0}, {("plant.omega_L", "chair.omega_L"): 0.009})
    watch.start(["user.M_L", "plant.omega_L", "chair.omega_L"], ["N.m", "rad/s", "rad/s"], 4)
    for k, row in enumerate([(0.0, 1.0, 1.0), (135.25, 1.1, 1.0), (150.0, 1.0, 1.0), (-20.0, 1.0, 1.0)]):
        watch.observe(k, k * 1e-3, np.array(row))
    watch.close()
    assert watch.warnings == [
        "coupling: user.M_L = 135.25 N.m at t = 0.001 s is past its limit 100 N.m: the coupling diverges",
        "coupling: plant.omega_L follows chair.omega_L with a tracking error of 5.000% over t = 0-0.003 s, past "
        "its limit 0.900%: the coupling diverges (the step or the coupling does not suit it)"]
    assert [r.getMessage() for r in caplog.records if r.levelname == "WARNING"] == watch.warnings
    quiet = CouplingWatch({"user.M_L": 100.0}, {("plant.omega_L", "chair.omega_L"): 0.009}, floor=1.0)
    quiet.start(["user.M_L", "plant.omega_L", "chair.omega_L"], ["N.m", "rad/s", "rad/s"], 2)
    quiet.observe(0, 0.0, np.array([99.0, 0.0, 0.0]))
    quiet.observe(1, 1e-3, np.array([99.0, 0.5, 0.1]))  # 400 % but below the floor: a start-up transient
    quiet.close()
    assert quiet.warnings == []


def test_a_run_on_the_explicit_hand_coupling_warns_that_it_diverges(ssp_copy: Path,
                                                                     caplog: pytest.LogCaptureFixture) -> None:
    # The ergometer wired as before (P4): the plant reads the user's evaluated M, the hand impedance goes through
    # the master. In Jacobi it diverges (11 % tracking error at 1 ms): the run says so in one line per side, with
    # the variable, its value and the limit, and still exits 0 (the results are the user's to judge).
    from wcfmi.cli import main

    ssd = ssp_copy / "SystemStructure.ssd"
    text = ssd.read_text(encoding="utf-8")
    for side in "LR":
        text = text.replace(f'startConnector="M_free_{side}" endElement="plant"', f'startConnector="M_{side}" '
                            'endElement="plant"')
        for name in ("K_h", "B_h", "I_h", "theta_ref"):
            line = (f'      <ssd:Connection startElement="user" startConnector="{name}_{side}" endElement="plant" '
                    f'endConnector="{name}_{side}"/>\n')
            assert line in text
            text = text.replace(line, "")
    ssd.write_text(text, encoding="utf-8")
    assert main(["run", str(ssp_copy), "--native", "--algorithm", "jacobi", "--stop-time", "6"]) == 0
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING" and "coupling:" in r.getMessage()]
    assert len(warned) == 4, warned
    for side, line in zip("LR", warned[:2], strict=True):  # the first time, with its value, unit and time
        assert line.startswith(f"coupling: user.M_{side} = 10") and " N.m at t = 0.3" in line
        assert line.endswith("s is past its limit 100 N.m: the coupling diverges")
    for side, line in zip("LR", warned[2:], strict=True):
        assert line.startswith(f"coupling: plant.omega_{side} follows chair.omega_{side} with a tracking error of 11.")
        assert "over t = 0-6 s, past its limit 2.000%: the coupling diverges" in line


def test_coupling_watch_warns_alike_point_by_point_and_in_the_c_loops_blocks() -> None:
    from wcfmi.master import CouplingWatch

    names, units = ["user.M_L", "plant.omega_L", "chair.omega_L"], ["N.m", "rad/s", "rad/s"]
    t = np.arange(3000) * 1e-3
    reference = 2.0 + np.sin(t)
    rows = np.column_stack([150.0 * np.sin(3 * t), reference * 1.05, reference])  # M past 100 N.m; 5 % tracking
    warned = []
    for blocks in (False, True):
        watch = CouplingWatch({"user.M_L": 100.0}, {("plant.omega_L", "chair.omega_L"): 0.02}, floor=1.0)
        watch.start(names, units, len(t))
        if blocks:
            for k in range(0, len(t), 1024):
                watch.observe_block(k, t[k:k + 1024], rows[k:k + 1024])
        else:
            for k in range(len(t)):
                watch.observe(k, float(t[k]), rows[k])
        watch.close()
        warned.append(watch.warnings)
    first = int(np.argmax(np.abs(rows[:, 0]) > 100.0))
    assert warned[0] == warned[1] and len(warned[0]) == 2
    assert f"user.M_L = {rows[first, 0]:.6g} N.m at t = {t[first]:.6g} s is past its limit 100 N.m" in warned[0][0]
    assert "tracking error of 5.000%" in warned[0][1]
