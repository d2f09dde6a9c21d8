"""The master's stepping loop in C for an all-native system (wcfmi.native.loop), against the Python loop.

Issue 12: "for an all-native system a stepping loop in C ... results stay bit-equal to the Python master path";
"libcosimpy runs the native SSP and equals our master in Jacobi". The native SSP is a copy of the ergometer SSP
with every FMU replaced by its native twin (the same file name), so our master and libcosim load the same files.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pytest

from conftest import needs

needs("fmpy")

from wcfmi.errors import StepError  # noqa: E402
from wcfmi.master import Execution, Fault, FileRecorder, RealTime, Recorder, Scenario, Table, open_system  # noqa: E402
from wcfmi.master.component import FmuComponent  # noqa: E402
from wcfmi.native import loop  # noqa: E402
from wcfmi.native.build import build_all_native  # noqa: E402
from wcfmi.results import Result  # noqa: E402

H = 1e-3


@pytest.fixture(scope="module")
def native_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return {fmu.stem: fmu for fmu in build_all_native(tmp_path_factory.mktemp("loop_native"), portable=False)}


@pytest.fixture(scope="module")
def native_ssp(ssp_dir: Path, native_fmus: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ergometer SSP with each FMU's native twin in its place."""
    folder = tmp_path_factory.mktemp("native_ssp") / "ssp"
    shutil.copytree(ssp_dir, folder, ignore=shutil.ignore_patterns("native"))
    replaced = [fmu.name for fmu in native_fmus.values() if (folder / "resources" / fmu.name).is_file()]
    for name in replaced:
        shutil.copyfile(native_fmus[Path(name).stem], folder / "resources" / name)
    assert len(replaced) == 7  # the ergometer's six and the PushrimCompensator, which other systems use
    return folder


def record(ssp: Path, stop: float, *, c_loop: bool, algorithm: str = "gauss-seidel", folder: Path | None = None,
           observers: tuple[Any, ...] = (), **run: Any) -> tuple[list[np.ndarray[Any, Any]], Execution, int]:
    """Every point (and a decimated selection, and a CSV file) of a run, the execution and the C blocks run."""
    execution, _ = open_system(ssp, algorithm=algorithm)
    execution.native_loop = c_loop
    full, picked = Recorder(), Recorder(decimation=7, variables=["chair.v", "plant.omega_L", "user.contact_L"])
    observing: list[Any] = [full, picked, *observers]
    if folder is not None:
        observing.append(FileRecorder(folder / f"{c_loop}.csv", decimation=3))
    blocks = mock.patch.object(loop.Block, "run", autospec=True, side_effect=loop.Block.run)
    with execution, blocks as spy:
        execution.run(stop, observers=observing, **run)
        tables = [full.result()._rows(), picked.result()._rows()]
        if folder is not None:
            tables.append(Result.from_csv(folder / f"{c_loop}.csv")._rows())
        return tables, execution, spy.call_count


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_the_c_loop_equals_the_python_loop_bit_for_bit(native_ssp: Path, tmp_path: Path, algorithm: str) -> None:
    python, _, none = record(native_ssp, 3.0, c_loop=False, algorithm=algorithm, folder=tmp_path)
    native, execution, blocks = record(native_ssp, 3.0, c_loop=True, algorithm=algorithm, folder=tmp_path)
    assert none == 0 and blocks == -(-3000 // loop.BLOCK)  # the C loop ran, in blocks
    assert execution.k == 3000
    for a, b in zip(python, native, strict=True):
        assert a.shape == b.shape and np.array_equal(a, b)
    assert len(native[0]) == 3001 and len(native[1]) == 3000 // 7 + 1 and len(native[2]) == 1001
    assert np.ptp(native[0][:, execution.names.index("chair.v") + 1]) > 0.05  # the user pushed


class Steer:
    """A manipulator that does not say its values depend only on the step and its time (``ahead`` false)."""

    ahead = False

    def names(self) -> list[str]:
        return ["user.steer"]

    def values(self, k: int, t: float) -> dict[str, float]:
        return {"user.steer": 0.2}


def test_manipulators_of_time_are_applied_in_the_c_loop_as_in_python(native_ssp: Path) -> None:
    """A scenario and a table of user.steer (the later one wins), asked ahead for each block: the same run."""
    steer = Scenario(lambda t: {"user.steer": 0.3} if 0.2 <= t < 0.9 else {}, ["user.steer"])
    later = Table([0.0, 0.5, 0.6], {"user.steer": [0.0, -0.3, 0.0]})
    python, _, _ = record(native_ssp, 1.5, c_loop=False, manipulators=[steer, later])
    native, execution, blocks = record(native_ssp, 1.5, c_loop=True, manipulators=[steer, later])
    assert blocks == 2 and np.array_equal(python[0], native[0])
    psi = native[0][:, execution.names.index("chair.psi") + 1]
    assert np.ptp(psi) > 1e-3  # it turned


def test_what_needs_python_between_steps_steps_in_python(native_ssp: Path, ssp_dir: Path) -> None:
    """A manipulator of more than time, a pacer that waits, an observer called between steps, a Python FMU:
    the per-step loop."""
    per_step = Recorder()
    per_step.per_step = True
    cases: list[dict[str, Any]] = [{"manipulators": [Steer()]}, {"pacer": RealTime(100.0)},
                                   {"observers": (per_step,)}]
    for case in cases:
        _, _, blocks = record(native_ssp, 0.1, c_loop=True, **case)
        assert blocks == 0, case
    _, _, blocks = record(ssp_dir, 0.01, c_loop=True)
    assert blocks == 0  # the Python FMUs


def test_a_failed_step_in_the_c_loop_raises_as_the_python_loop(native_fmus: dict[str, Path],
                                                                tmp_path: Path) -> None:
    """The Compensator's state overflowing at t = 0.2 s: the same StepError, the same points observed before it,
    the same counter; the steps before it in the same block are kept."""
    outcomes = []
    for c_loop in (False, True):
        component = FmuComponent("comp", native_fmus["Compensator"], workdir=tmp_path / str(c_loop))
        component.inputs[:] = 1.0
        execution = Execution([component], [], step=H)
        execution.native_loop = c_loop
        recorder = Recorder()
        with execution:
            execution.run(0.15)
            execution.y[len(execution.outputs):][0] = 1e308
            with pytest.raises(StepError) as failed:
                execution.run(0.3, observers=[recorder])
            outcomes.append((str(failed.value), execution.k, recorder.result()._rows(), execution.y.copy()))
    (message, k, rows, y), (c_message, c_k, c_rows, c_y) = outcomes
    assert c_message == message and "state became non-finite" in message
    assert c_k == k == 150 and np.array_equal(c_rows, rows) and np.array_equal(c_y, y)


def test_a_fault_in_a_block_stops_it_where_the_python_loop_stops(native_ssp: Path) -> None:
    """A NaN steer from t = 0.4 s (in the middle of a block): the same Discard, every point before it observed."""
    outcomes = []
    for c_loop in (False, True):
        execution, _ = open_system(native_ssp)
        execution.native_loop = c_loop
        recorder = Recorder()
        with execution, pytest.raises(StepError) as failed:
            execution.run(1.0, observers=[recorder], manipulators=[Fault("user.steer", 0.4)])
        outcomes.append((str(failed.value), execution.k, recorder.result()._rows()))
    (message, k, rows), (c_message, c_k, c_rows) = outcomes
    assert c_message == message and "steer = nan" in message and "Discard" in message
    assert c_k == k == 400 and len(rows) == 401 and np.array_equal(c_rows, rows)


def test_libcosimpy_runs_the_native_ssp_and_equals_our_jacobi_over_20_s(native_ssp: Path) -> None:
    needs("libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    stop, n = 20.0, 20000
    (ours, *_), execution, blocks = record(native_ssp, stop, c_loop=True, algorithm="jacobi")
    assert blocks > 0
    names = execution.names
    cosim = CosimExecution.from_ssp_file(str(native_ssp))
    observer = CosimObserver.create_time_series(buffer_size=n + 10)
    cosim.add_observer(observer)
    columns = []
    for name, component in execution.components.items():
        index = cosim.slave_index_from_instance_name(name)
        variables = {v.name.decode(): v for v in cosim.slave_variables(index)}
        for output in component.output_names:
            if variables[output].type == CosimVariableType.REAL.value:
                observer.start_time_series(index, variables[output].reference, CosimVariableType.REAL)
                columns.append((names.index(f"{name}.{output}"), index, variables[output].reference))
    assert len(columns) >= 40
    assert cosim.simulate_until(round(stop * 1e9))
    gaps = []
    for column, index, reference in columns:
        _, steps, values = observer.time_series_real_samples(index, reference, from_step=1, sample_count=n)
        assert len(values) == n and list(steps) == list(range(1, n + 1))
        gaps.append(np.abs(np.array(values) - ours[1:, column + 1]))
    worst = np.max(gaps, axis=0)  # at each step
    # libcosim hands over steps from integer nanoseconds: ulps apart from k * 1e-3
    first = int(np.argmax(worst > 1e-9)) if np.any(worst > 1e-9) else n
    if first < n:
        where = names[columns[int(np.argmax([g[first] for g in gaps]))][0]]
        pytest.fail(f"from t = {(first + 1) * H:.3f} s on, {where} differs by {worst[first]}")
    assert np.ptp(ours[:, names.index("chair.v") + 1]) > 1.0  # it pushed, turned and cruised
