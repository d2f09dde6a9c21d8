"""A run as one library call (:func:`wcfmi.simulation.simulate`), as a notebook would make it, against ``wcfmi run``.

Each system runs twice, through the call and through the command line writing every point to CSV (exact round
trips): the two give the same numbers to the bit, so the command adds nothing to the run but its printing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import needs

needs("lxml", "fmpy", "pythonfmu")

from wcfmi import checkout, cli, ergometer  # noqa: E402
from wcfmi.errors import MasterError  # noqa: E402
from wcfmi.results import Result  # noqa: E402
from wcfmi.simulation import plan, simulate  # noqa: E402
from wcfmi.ssp import load  # noqa: E402


def cli_result(argv: list[str], out: Path) -> Result:
    assert cli.main(["run", *argv, "--output", str(out)]) == 0
    return Result.from_csv(out)


def assert_bit_identical(a: Result, b: Result) -> None:
    assert a.names == b.names and len(a) == len(b) > 1
    different = [n for n in a.names if not np.array_equal(a[n], b[n])]
    assert different == []


def test_the_ergometer_demo_as_a_call_gives_wcfmi_runs_numbers(ssp_dir: Path, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """``wcfmi run`` (the demo: its left turn, its coupling checks) and the call: the turn is the system's own."""
    monkeypatch.setattr(checkout, "REPO_SSP", ssp_dir)
    outcome = simulate(ssp_dir, stop_time=1.5, parameters={"chair.m": "95"})
    assert outcome.complete and outcome.order[0] == "user" and outcome.warnings == ()
    assert outcome.scenario == "scenario: the system's own turn (user.turn_steer 0.3 from 6.667 to 13.33 s)"
    assert_bit_identical(outcome.result, cli_result(["--stop-time", "1.5", "--param", "chair.m=95"],
                                                    tmp_path / "demo.csv"))


def test_the_overground_system_with_a_parameter_set_as_a_call(ssp_dir: Path, tmp_path: Path) -> None:
    heavy = ssp_dir / "resources" / "heavy_chair.ssv"
    outcome = simulate(ssp_dir, "Overground", stop_time=1.0, step=2e-3, parameter_sets=[heavy])
    assert outcome.plan.step == 2e-3 and outcome.info.steps == 500
    assert_bit_identical(outcome.result, cli_result(
        [str(ssp_dir), "--variant", "Overground", "--stop-time", "1", "--step", "0.002", "--parameter-set",
         str(heavy)], tmp_path / "overground.csv"))


def test_a_bare_fmu_as_a_call_runs_its_own_experiment(built_fmus: dict[str, Path], tmp_path: Path) -> None:
    fmu = built_fmus["Wheelchair"]
    outcome = simulate(fmu, stop_time=0.5)
    assert outcome.order == ("Wheelchair",) and outcome.info.end_time == pytest.approx(0.5)
    assert_bit_identical(outcome.result, cli_result([str(fmu), "--stop-time", "0.5"], tmp_path / "fmu.csv"))


def test_the_plan_is_worked_out_once_from_the_systems_defaults(ssp_dir: Path) -> None:
    """The DefaultExperiment's values where none is given; the ergometer's step warning; no CLI flag named."""
    system = load(ssp_dir)
    planned = plan(system)
    experiment = system.default_experiment
    assert experiment is not None
    assert (planned.step, planned.start_time) == (experiment.step_size, experiment.start_time)
    assert planned.steps == round((planned.stop_time - planned.start_time) / planned.step)
    assert planned.warnings() == []
    coarse = plan(system, step=2 * ergometer.STABLE_STEP)
    assert [w for w in coarse.warnings() if "hand impedance of user" in w]
    with pytest.raises(MasterError, match=r"^SystemStructure\.ssd: stop time -1 s is before") as err:
        plan(system, stop_time=-1.0)
    assert "--" not in str(err.value)
