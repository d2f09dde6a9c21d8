"""The sweep engine (issue 13 item 4): in-process and on Dask, the same table; failures are rows; seeded.

Acceptance (issue 13, "What it must show", Dask): "the same sweep on a LocalCluster of 2 workers and in one
process gives identical tables; a test starts a real scheduler and workers as separate processes on localhost
and runs the sweep through its address; a run that raises is reported and the others come back."
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from conftest import needs

needs("pandas", "distributed")

import pandas as pd  # noqa: E402

import sweep_runs  # noqa: E402
from wcfmi.cli import main  # noqa: E402
from wcfmi.errors import InputError  # noqa: E402
from wcfmi.studies import stability  # noqa: E402
from wcfmi.studies.sweep import open_client, seeded, sweep  # noqa: E402

TESTS = Path(__file__).resolve().parent
RUNS = [{"x": 3.0}, {"x": -1.0}, {"x": 0.5}, {"x": 2.0}, {"x": 7.0}]


@pytest.fixture
def worker_path(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """An environment whose PYTHONPATH lets worker processes import sweep_runs (and this worktree's wcfmi)."""
    path = os.pathsep.join([str(TESTS), *sys.path])
    monkeypatch.setenv("PYTHONPATH", path)
    return {**os.environ, "PYTHONPATH": path}


def test_in_process_table_has_parameters_outputs_and_errors() -> None:
    seen: list[tuple[int, int]] = []
    table = sweep(sweep_runs.noisy_square, RUNS, seed=11, progress=lambda d, n: seen.append((d, n)))
    assert list(table.columns) == ["run", "x", "seed", "square", "noise", "error"]
    assert table["run"].tolist() == [0, 1, 2, 3, 4]
    assert table["x"].tolist() == [r["x"] for r in RUNS]
    ok = table[table["error"] == ""]
    assert (ok["square"] == ok["x"] ** 2).all()
    # the failed run keeps its parameters and says why; its outputs are NaN; the others are there
    failed = table.iloc[1]
    assert failed["x"] == -1.0 and failed["error"] == "ValueError: x = -1.0: must be >= 0"
    assert pd.isna(failed["square"]) and pd.isna(failed["noise"])
    assert len(ok) == 4
    assert seen == [(k, 5) for k in range(1, 6)]
    # seeded: one seed per run, from the sweep's seed and the run's index only
    assert table["seed"].tolist() == [r["seed"] for r in seeded(RUNS, 11)]
    assert table["seed"].nunique() == 5
    assert sweep(sweep_runs.noisy_square, RUNS, seed=11).equals(table)
    assert not sweep(sweep_runs.noisy_square, RUNS, seed=12)["noise"].equals(table["noise"])
    assert "seed" not in sweep(sweep_runs.noisy_square, [{"x": 1.0, "seed": 5}]).columns[3:]


def test_a_parameter_named_like_an_output_is_refused() -> None:
    with pytest.raises(InputError, match="square named both"):
        sweep(sweep_runs.noisy_square, [{"x": 1.0, "square": 2.0}], seed=1)


def test_local_cluster_of_two_gives_the_in_process_table(worker_path: dict[str, str]) -> None:
    oracle = sweep(sweep_runs.noisy_square, RUNS * 4, seed=3)
    with open_client(workers=2) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        done: list[int] = []
        on_dask = sweep(sweep_runs.noisy_square, RUNS * 4, seed=3, client=client, progress=lambda d, n: done.append(d))
    pd.testing.assert_frame_equal(on_dask, oracle)
    assert done == list(range(1, 21))
    assert (on_dask["error"] != "").sum() == 4  # the run that raises, four times; the 16 others came back


@pytest.fixture
def dask_processes(worker_path: dict[str, str], tmp_path: Path) -> Iterator[str]:
    """A `dask scheduler` and two `dask worker` s as separate processes on localhost; yields the scheduler address."""
    dask = str(Path(sys.executable).with_name("dask"))
    info = tmp_path / "scheduler.json"
    common = {"env": worker_path, "cwd": tmp_path, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    # port 0: the system picks a free port, written to the scheduler file
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", str(info)], **common)  # type: ignore[call-overload]
    procs = [scheduler]
    try:
        address = scheduler_address(info)
        assert address.startswith("tcp://127.0.0.1:")
        procs += [subprocess.Popen([dask, "worker", address, "--no-nanny", "--nthreads", "1", "--no-dashboard",
                                    "--host", "127.0.0.1"], **common) for _ in range(2)]  # type: ignore[call-overload]
        yield address
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:  # a loaded machine: a worker still closing gracefully
                proc.kill()
                proc.wait(timeout=20)
        assert all(p.poll() is not None for p in procs)  # no leftover processes


def scheduler_address(info: Path, timeout: float = 30.0) -> str:
    """The address in the scheduler file, once the scheduler has written it whole."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return str(json.loads(info.read_text())["address"])
        except (OSError, ValueError, KeyError):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def test_a_sweep_through_a_running_schedulers_address(dask_processes: str, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    with open_client(dask_processes) as client:
        client.wait_for_workers(2, timeout=30)
        remote = sweep(sweep_runs.noisy_square, RUNS, seed=5, client=client)
    pd.testing.assert_frame_equal(remote, sweep(sweep_runs.noisy_square, RUNS, seed=5))
    # the CLI through the same address: the stability map equals the one computed in this process
    out = tmp_path / "map.csv"
    assert main(["study", "stability-map", "--scheduler", dask_processes, "--masses", "2:20:4",
                 "--yaw-inertias", "0.1:2:4", "--output", str(out)]) == 0
    printed = capsys.readouterr()
    assert "16 runs" in printed.out and "16/16 runs" in printed.err
    axes = (stability.log_grid(text, name=name, unit="") for text, name in (("2:20:4", "m"), ("0.1:2:4", "J")))
    oracle = sweep(stability.stability_point, stability.grid(*axes))
    pd.testing.assert_frame_equal(pd.read_csv(out, keep_default_na=False), oracle, check_exact=False, rtol=1e-12)


def test_study_identify_with_relative_paths_on_a_separate_scheduler(dask_processes: str, tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    # The workers run in tmp_path, the command in tmp_path/lab: a relative path resolved by a worker would miss
    # the recording (MissingFileError). Resolved before the runs are sent, the remote table is the in-process one.
    import shutil

    from conftest import PROPULSION_CSV

    lab = tmp_path / "lab"
    (lab / "trials").mkdir(parents=True)
    shutil.copy(PROPULSION_CSV, lab / "trials" / "a.csv")
    monkeypatch.chdir(lab)
    argv = ["study", "identify", "trials/a.csv", "--starts", "2", "--decimate", "16", "--seed", "3"]
    assert main([*argv, "--scheduler", dask_processes, "--output", "remote.csv", "--runs", "remote_runs.csv"]) == 0
    assert main([*argv, "--in-process", "--output", "local.csv"]) == 0
    remote = pd.read_csv("remote_runs.csv", keep_default_na=False)
    assert (remote["error"] == "").all() and (remote["recording"] == str(lab / "trials" / "a.csv")).all()
    pd.testing.assert_frame_equal(pd.read_csv("remote.csv"), pd.read_csv("local.csv"))
