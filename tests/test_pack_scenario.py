"""Issue 21 item 2: a user's `--scenario` carried by the packed system itself (`wcfmi pack --scenario F`).

"the demo's turn, and a user's --scenario, carried by the system itself ... so that wcfmi run, a copy of ssp/ and
the packed SSP in another tool all give the same run": before, `wcfmi pack` took no scenario (a scenario file
stayed an input of `wcfmi run`). The scenario is one more component, a native Scenario FMU whose outputs drive the
inputs it names (wcfmi.native.scenario); `wcfmi run ssp --scenario F`, `wcfmi run X.ssp` (Gauss-Seidel and Jacobi)
and libcosimpy's Jacobi run of the archive agree at every step.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from conftest import needs

needs("fmpy", "pythonfmu", "lxml")

from wcfmi import cli, ergometer  # noqa: E402
from wcfmi.errors import MasterError  # noqa: E402
from wcfmi.master.manipulators import Table  # noqa: E402
from wcfmi.native.build import zig  # noqa: E402
from wcfmi.pack import Packed, pack  # noqa: E402
from wcfmi.ssp import load  # noqa: E402

STOP = 3.0
TURNS = "time,user.steer [1]\n0,0\n0.5,0.25\n1.5,-0.15\n1.5,-0.3\n2.5,0\n"
"""Left from 0.5 s, right from 1.5 s (a time given twice: the later row holds), straight from 2.5 s."""


@pytest.fixture(scope="module")
def folder(ssp_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """This module's copy of the SSP, the scenario file beside it."""
    copy = tmp_path_factory.mktemp("scenario") / "ssp"
    shutil.copytree(ssp_dir, copy)
    (copy.parent / "turns.csv").write_text(TURNS, encoding="utf-8")
    return copy


@pytest.fixture(scope="module")
def packed(folder: Path) -> Packed:
    """The ergometer packed with the scenario."""
    return pack(folder, folder.parent / "turns.ssp", scenario=folder.parent / "turns.csv", portable=False)


def test_the_scenario_fmu_gives_what_the_scenario_gives_at_every_step(folder: Path, packed: Packed,
                                                                      tmp_path: Path) -> None:
    # The oracle is the manipulator wcfmi run --scenario binds (Table): the Scenario FMU, stepped by fmpy, outputs
    # at each point what the table gives the step from there; before the first time, the input's start value.
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    with zipfile.ZipFile(packed.path) as archive:
        fmu = tmp_path / "Scenario.fmu"
        fmu.write_bytes(archive.read("resources/Scenario.fmu"))
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as inner:
        names = inner.namelist()
    assert {"binaries/linux64/Scenario.so", "resources/scenario.wctable", "sources/scenario.c"} <= set(names)
    table = Table.read(packed.path.parent / "turns.csv")
    late = tmp_path / "late.csv"  # its first row at 0.5 s: the start value (0) before
    late.write_text(TURNS.replace("0,0\n", "", 1), encoding="utf-8")
    for oracle, source in ((table, fmu), (Table.read(late), None)):
        if source is None:
            system = load(pack(folder, tmp_path / "late.ssp", scenario=late, portable=False).path,
                          workdir=tmp_path / "late")
            source = system.source_path(system.elements[-1])
        result = simulate_fmu(str(source), stop_time=STOP, step_size=1e-3, output_interval=1e-3)
        expected = [oracle.values(0, float(x)).get("user.steer", 0.0) for x in result["time"]]
        assert np.array_equal(result["user_steer"], expected)
    assert set(np.unique(result["user_steer"])) == {0.0, 0.25, -0.3}  # -0.15 never holds: the step's later row
    readelf = shutil.which("readelf")
    if readelf is not None and zig() is not None:  # built as every native FMU: it loads on glibc 2.17 on
        extracted = tmp_path / "extracted"
        with zipfile.ZipFile(fmu) as inner:
            inner.extractall(extracted)
        shown = subprocess.run([readelf, "-V", "-W", str(extracted / "binaries/linux64/Scenario.so")],
                               capture_output=True, text=True, check=True).stdout
        versions = {tuple(map(int, v.split("."))) for v in re.findall(r"Name: GLIBC_([0-9.]+)", shown)}
        assert versions and max(versions) <= (2, 17)
        assert {"binaries/win64/Scenario.dll", "binaries/darwin64/Scenario.dylib"} <= set(names)


def test_a_packed_scenario_runs_as_wcfmi_run_scenario_at_every_step(folder: Path, packed: Packed,
                                                                   tmp_path: Path) -> None:
    # Gauss-Seidel too: the Scenario FMU has no inputs, so it steps last and the user reads it at t_k, as the
    # manipulator sets it (stepped first, the chair ran one step ahead at each change of the steer).
    from wcfmi.checkout import prepare
    from wcfmi.simulation import simulate

    assert packed.scenario == ("user.steer: driven by scenario.user_steer, 5 rows held from each time to the next",)
    assert packed.native[-1] == "scenario" and packed.problems == ()
    system = load(packed.path, workdir=tmp_path / "package")
    original, twins, _ = prepare(folder, native=True)
    for algorithm in ("gauss-seidel", "jacobi"):
        ours = simulate(original, stop_time=STOP, twins=twins, scenario=folder.parent / "turns.csv",
                        algorithm=algorithm).result
        outcome = simulate(system, stop_time=STOP, algorithm=algorithm)
        assert outcome.order == (*ergometer.ORDER, "scenario")
        theirs = outcome.result
        assert ours is not None and theirs is not None
        assert [n for n in ours.names if n not in theirs.names] == []
        assert [n for n in ours.names if not np.array_equal(ours[n], theirs[n])] == [], algorithm
    straight = simulate(original, stop_time=STOP, twins=twins).result
    assert straight is not None and abs(float(straight["chair.psi"][-1])) < 1e-12
    assert float(ours["chair.psi"][-1]) > 0.01  # it turned: left more than right


def test_the_packed_scenario_in_libcosimpy_equals_our_jacobi_run_at_every_step(folder: Path, packed: Packed) -> None:
    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from wcfmi.checkout import prepare
    from wcfmi.simulation import simulate

    original, twins, _ = prepare(folder, native=True)
    ours = simulate(original, stop_time=STOP, twins=twins, scenario=folder.parent / "turns.csv",
                    algorithm="jacobi").result
    assert ours is not None
    log_output_level(CosimLogLevel.ERROR)
    cosim = CosimExecution.from_ssp_file(str(packed.path))
    observer = CosimObserver.create_last_value()
    cosim.add_observer(observer)
    names = [c.name for c in packed.system.elements]
    slaves = {name: cosim.slave_index_from_instance_name(name) for name in names}
    refs = {name: {v.name.decode(): (v.reference, v.type) for v in cosim.slave_variables(index)}
            for name, index in slaves.items()}
    reals = [n for n in ours.names[1:] if refs[n.partition(".")[0]].get(n.partition(".")[2], (0, -1))[1] == 0]
    n = round(STOP / 1e-3)
    got = {name: np.empty(n) for name in [*reals, "scenario.user_steer"]}
    for k in range(n):
        assert cosim.step()
        for name in got:
            comp, _, var = name.partition(".")
            got[name][k] = observer.last_real_values(slaves[comp], [refs[comp][var][0]])[0]
    assert len(reals) > 40
    worst = {name: float(np.max(np.abs(got[name] - ours[name][1:]))) for name in reals}
    assert max(worst.values()) <= 1e-9, sorted(worst.items(), key=lambda kv: -kv[1])[:3]
    t = np.arange(1, n + 1) * 1e-3
    assert np.array_equal(got["scenario.user_steer"], [Table.read(folder.parent / "turns.csv").values(
        0, float(x))["user.steer"] for x in t])
    assert math.degrees(float(got["chair.psi"][-1])) > 0.5


def test_what_a_connection_cannot_carry_is_said_per_input(folder: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    # A connected input the scenario drives from the start: its connection is replaced. One it leaves alone at
    # first: the connection drives it then, which the archive cannot do: said, and left out.
    scenario = tmp_path / "mixed.json"
    scenario.write_text('{"user.steer": [[0, 0.1]], "chair.M_L": [[0, 1.0], [1, 2.0]], '
                        '"plant.M_L": [[1, 3.0]]}', encoding="utf-8")
    out = tmp_path / "mixed.ssp"
    assert cli.main(["pack", "--host-only", str(folder), "-o", str(out), "--scenario", str(scenario)]) == 0
    printed = capsys.readouterr().out
    assert "  scenario: user.steer: driven by scenario.user_steer, 2 rows held from each time to the next\n" in printed
    assert ("  scenario: chair.M_L: driven by scenario.chair_M_L, 2 rows held from each time to the next, in place "
            "of its connection from biofeedback.M_eff_L\n") in printed
    assert ("  scenario: plant.M_L: connected from user.M_free_L, which drives it where the scenario leaves it "
            "alone: not in the archive (wcfmi run --scenario drives it)\n") in printed
    system = load(out, workdir=tmp_path / "package")
    ends = {(c.end_element, c.end_connector): (c.start_element, c.start_connector) for c in system.connections}
    assert ends["chair", "M_L"] == ("scenario", "chair_M_L") and ends["plant", "M_L"] == ("user", "M_free_L")
    assert ends["user", "steer"] == ("scenario", "user_steer")
    again = tmp_path / "again.ssp"  # the Scenario FMU, its binaries included, is rebuilt to the same bytes
    assert cli.main(["pack", "--host-only", str(folder), "-o", str(again), "--scenario", str(scenario)]) == 0
    assert again.read_bytes() == out.read_bytes()


def test_a_scenario_naming_no_input_is_refused_naming_the_file(folder: Path, tmp_path: Path) -> None:
    scenario = tmp_path / "typo.csv"
    scenario.write_text("time,user.stear\n0,0.1\n", encoding="utf-8")
    with pytest.raises(MasterError, match=r"typo\.csv: 'user\.stear' is not an input of the system; inputs are"):
        pack(folder, tmp_path / "typo.ssp", scenario=scenario, portable=False)


def test_a_component_without_inputs_steps_last_in_gauss_seidel() -> None:
    from wcfmi.master.ordering import dependency_order

    edges = [("table", "a"), ("a", "b"), ("b", "a")]
    assert dependency_order(["table", "a", "b"], edges) == ("table", "a", "b")  # a source first: read a step ahead
    assert dependency_order(["table", "a", "b"], edges, last=["table"]) == ("a", "b", "table")
    assert dependency_order(["b", "table", "a"], edges, last=["table"]) == ("b", "a", "table")  # the loop as before


def test_wcfmi_run_of_the_archive_prints_the_folders_run_with_its_scenario(folder: Path, packed: Packed,
                                                                           capsys: pytest.CaptureFixture[str]) -> None:
    # What a user sees: `wcfmi run ssp --scenario F` and `wcfmi run X.ssp` (another machine: no scenario file).
    summaries = []
    for argv in (["run", str(folder), "--native", "--scenario", str(folder.parent / "turns.csv")],
                 ["run", str(packed.path)]):
        assert cli.main([*argv, "--stop-time", str(STOP)]) == 0
        summaries.append([line for line in capsys.readouterr().out.splitlines() if line.startswith("virtual chair")])
    assert summaries[0] == summaries[1] and len(summaries[0]) == 1
    assert "final heading 0.0 deg" not in summaries[0][0]
