"""Issue 21 items 1 and 2: `wcfmi pack` hands any system over as one `.ssp`, and the system carries its scenario.

"A test that packs each system in ssp/ and loads the archive back with our reader and with libcosimpy"; "a copy of
ssp/ in a tmp dir gives the demo's numbers" (it ran straight before: final heading 0.0 deg against 43.8). The
packed ergometer in libcosimpy against our Jacobi run, step by step, is in tests/test_jacobi.py.

OMSimulator is not run: its PyPI package (3.0.0.post198, an 8.9 kB sdist) downloads its binary from
build.openmodelica.org when it builds, which fails offline ("Failed to resolve 'build.openmodelica.org'").
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest

from conftest import needs

needs("fmpy", "pythonfmu", "lxml")

from wcfmi import cli, ergometer  # noqa: E402
from wcfmi.errors import InputError  # noqa: E402
from wcfmi.pack import Packed, pack  # noqa: E402
from wcfmi.ssp import DEFAULT_VARIANT, load  # noqa: E402

VARIANTS = ("SystemStructure", "Overground", "RealDrive", "Estimator")


@pytest.fixture(scope="module")
def folder(ssp_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """This module's copy of the SSP (its native twins are built beside its FMUs)."""
    copy = tmp_path_factory.mktemp("pack") / "ssp"
    shutil.copytree(ssp_dir, copy)
    return copy


@pytest.fixture(scope="module")
def packed(folder: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Packed]:
    """Every variant of ``folder`` packed with its native FMUs, once for the module."""
    out = tmp_path_factory.mktemp("packed")
    return {v: pack(folder / f"{v}.ssd", out / f"{v}.ssp", portable=False) for v in VARIANTS}


def contents(system: object) -> list[tuple[str, str, list[tuple[str, object]]]]:
    """Each component's name, source and bound values: what a pack must carry over unchanged."""
    return [(c.name, c.source, [(p.name, p.value) for b in c.parameter_bindings for p in b.parameter_set.parameters])
            for c in system.elements]  # type: ignore[attr-defined]


@pytest.mark.parametrize("variant", VARIANTS)
def test_each_system_packs_into_an_archive_that_our_reader_and_libcosimpy_load(
        folder: Path, packed: dict[str, Packed], variant: str, tmp_path: Path) -> None:
    result = packed[variant]
    original = load(folder, f"{variant}.ssd")
    with zipfile.ZipFile(result.path) as archive:
        names = archive.namelist()
        fmus = [n for n in names if n.endswith(".fmu")]
        for name in fmus:  # each a native twin: a binary for this machine, no Python slave module
            with zipfile.ZipFile(archive.open(name)) as fmu:
                inner = fmu.namelist()
            assert any(n.startswith("binaries/linux64/") and n.endswith(".so") for n in inner), name
            assert "resources/slavemodule.txt" not in inner, name
    assert names.count(DEFAULT_VARIANT) == 1 and [n for n in names if n.endswith(".ssd")] == [DEFAULT_VARIANT]
    assert sorted(fmus) == sorted({c.source for c in original.elements})
    read_back = load(result.path, workdir=tmp_path / "package")
    assert contents(read_back) == contents(original)
    assert read_back.connections == original.connections
    assert read_back.default_experiment == original.default_experiment
    assert read_back.annotations == original.annotations  # RealDrive's CAN-drive plant goes along
    assert result.native == tuple(c.name for c in original.elements) and result.python == ()
    assert result.problems == ()  # nothing libcosim or OMSimulator refuses (wcfmi.ssp.checks)

    needs("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(result.path))
    assert execution.num_slaves() == len(original.elements)
    assert execution.step(20)
    assert execution.status().current_time == 20 * 1_000_000


def test_the_pack_says_per_selector_what_libcosim_runs(packed: dict[str, Packed]) -> None:
    # libcosim drops Enumeration parameters: it runs each at its FMU's start, the same run but for the estimator's
    # playback, which it runs on the synthetic user.
    assert any("chair.dynamics = 'WSC'" in line and "the same run" in line
               for line in packed["SystemStructure"].selectors)
    assert all("the same run" in line for line in packed["SystemStructure"].selectors)
    (user,) = [line for line in packed["Estimator"].selectors if line.startswith("user.source")]
    assert user == ("user.source = 'playback': libcosim, which drops Enumeration parameters, runs the FMU's start "
                    "'synthetic': another run than wcfmi's")


def test_the_demos_turn_is_the_users_own_parameters(packed: dict[str, Packed], tmp_path: Path) -> None:
    system = load(packed["SystemStructure"].path, workdir=tmp_path / "package")
    (user,) = [c for c in system.elements if c.name == "user"]
    values = {p.name: p.value for p in user.parameter_bindings[0].parameter_set.parameters}
    assert {k: values[k] for k in ergometer.demo_turn()} == ergometer.demo_turn() == {
        "turn_steer": 0.3, "turn_start": 20.0 / 3, "turn_stop": 40.0 / 3}


def test_the_pack_verb_says_what_a_host_needs(folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                              ) -> None:
    out = tmp_path / "python.ssp"
    assert cli.main(["pack", "--host-only", str(folder), "-o", str(out), "--python"]) == 0
    printed = capsys.readouterr().out
    assert f"{out}: ergometer_simulated_plant as SystemStructure.ssd, 6 FMUs, 20 s at h = 0.001 s" in printed
    assert ("Python FMUs: user, biofeedback, chair, caster, compensator, plant; a host needs Python >= 3.10 with "
            "pythonfmu's runtime, numpy and scipy") in printed
    with zipfile.ZipFile(out) as archive, zipfile.ZipFile(archive.open("resources/User.fmu")) as fmu:
        assert "resources/slavemodule.txt" in fmu.namelist()
    native = tmp_path / "native.ssp"
    assert cli.main(["pack", "--host-only", str(folder), "-o", str(native)]) == 0
    printed = capsys.readouterr().out
    assert "native FMUs (any FMI 2.0 host, no Python): user, biofeedback, chair, caster, compensator, plant" in printed
    assert "Python FMUs" not in printed
    again = tmp_path / "again.ssp"  # an archive packs again, to the same bytes
    assert cli.main(["pack", "--host-only", str(native), "-o", str(again)]) == 0
    assert again.read_bytes() == native.read_bytes()


def test_the_pack_refuses_another_name_than_ssp_and_the_archive_itself(folder: Path, tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(InputError, match=r"out\.zip: the packed system is written as an \.ssp archive"):
        pack(folder, tmp_path / "out.zip", portable=False)
    assert cli.main(["pack", "--host-only", str(folder), "-o", str(tmp_path / "out.zip")]) == 2
    assert "give a file name ending in .ssp" in capsys.readouterr().err
    archive = pack(folder, tmp_path / "x.ssp", portable=False).path
    with pytest.raises(InputError, match="is the archive being packed"):
        pack(archive, archive, portable=False)


def test_a_copy_of_ssp_gives_the_demos_numbers(ssp_copy: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # Issue 21: "a copy of the SSP, OMSimulator and libcosim all run straight (final heading 0.0 deg against the
    # README's 43.9 deg)": the turn was the CLI's, for the repository's ssp/ only.
    assert cli.main(["run", str(ssp_copy), "--native"]) == 0
    printed = capsys.readouterr().out
    assert "scenario: the system's own turn (user.turn_steer 0.3 from 6.667 to 13.33 s)" in printed
    assert "virtual chair: 22.58 m in 20 s" in printed and "final heading 43.8 deg" in printed


def test_values_given_to_the_pack_are_carried_by_the_archive(folder: Path, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    # A user's own turn (right, 1 to 2 s), a selector, and a component that had no binding: the archive runs as
    # wcfmi run with the same --param on the folder does, to the bit.
    import numpy as np

    from wcfmi.checkout import prepare
    from wcfmi.simulation import simulate

    given = ["user.turn_steer=-0.4", "user.turn_start=1", "user.turn_stop=2", "chair.dynamics=IRE",
             "compensator.T_c=0.2"]
    out = tmp_path / "given.ssp"
    assert cli.main(["pack", "--host-only", str(folder), "-o", str(out),
                     *(a for g in given for a in ("--param", g))]) == 0
    assert ("carried in the bindings: user.turn_steer = -0.4, user.turn_start = 1.0, user.turn_stop = 2.0, "
            "chair.dynamics = 3, compensator.T_c = 0.2") in capsys.readouterr().out
    system = load(out, workdir=tmp_path / "package")
    bound = {c.name: {p.name: (p.value, p.type) for p in c.parameter_bindings[0].parameter_set.parameters}
             for c in system.elements if c.parameter_bindings}
    assert bound["chair"]["dynamics"] == (3, "Integer") and bound["compensator"] == {"T_c": (0.2, "Real")}
    assert bound["user"]["turn_steer"] == (-0.4, "Real") and bound["user"]["M_peak_L"] == (15.0, "Real")
    packed = simulate(system, stop_time=2.5).result
    original, twins, _ = prepare(folder, native=True)
    direct = simulate(original, stop_time=2.5, twins=twins,
                      parameters=dict(g.split("=") for g in given)).result
    assert packed is not None and direct is not None and packed.names == direct.names
    assert [n for n in packed.names if not np.array_equal(packed[n], direct[n])] == []
    assert packed["chair.psi"][-1] < -0.01  # it turned right


def test_integer_selectors_make_libcosim_run_the_estimators_playback_as_we_do(folder: Path, tmp_path: Path) -> None:
    # libcosim drops Enumeration parameters: the Estimator's user ran synthetic pushes there (30 N.m peaks against
    # the recording's 0.45 N.m over the first second). Declared as Integers, its selectors are applied: libcosim's
    # Jacobi run equals ours of the folder, on the same native FMUs, at every step.
    needs("libcosimpy")
    import numpy as np
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from wcfmi.checkout import prepare
    from wcfmi.simulation import simulate

    n = 1000
    original, twins, _ = prepare(folder / "Estimator.ssd", native=True)
    ours = simulate(original, stop_time=n * 1e-3, algorithm="jacobi", twins=twins).result
    assert ours is not None
    log_output_level(CosimLogLevel.ERROR)
    peaks = []
    for integer in (False, True):
        result = pack(folder / "Estimator.ssd", tmp_path / f"estimator_{integer}.ssp", integer_selectors=integer,
                      portable=False)
        assert (result.selectors == ()) is integer
        cosim = CosimExecution.from_ssp_file(str(result.path))
        observer = CosimObserver.create_last_value()
        cosim.add_observer(observer)
        slaves = {c.name: cosim.slave_index_from_instance_name(c.name) for c in original.elements}
        refs = {name: {v.name.decode(): v.reference for v in cosim.slave_variables(index)}
                for name, index in slaves.items()}
        reals = [n_ for n_ in ours.names[1:] if n_.partition(".")[2] in refs[n_.partition(".")[0]]
                 and ours.types[ours.names.index(n_)] == "Real"]
        got = {name: np.empty(n) for name in reals}
        for k in range(n):
            assert cosim.step()
            for name in reals:
                comp, _, var = name.partition(".")
                got[name][k] = observer.last_real_values(slaves[comp], [refs[comp][var]])[0]
        peaks.append(float(np.max(np.abs(got["user.M_L"]))))
        if integer:
            worst = max(float(np.max(np.abs(got[name] - ours[name][1:]))) for name in reals)
            assert worst <= 1e-9 and len(reals) > 20
    assert peaks[0] > 10.0 > 1.0 > peaks[1] == float(np.max(np.abs(ours["user.M_L"]))) > 0.1
