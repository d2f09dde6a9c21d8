"""The run's summary summed up as the run goes (wcfmi.demo.Summary) equals the one of the whole recording.

Issue 19: 10 minutes of the native ergometer peaked at 644 MB because the summary needed the whole run in memory;
the streamed summary holds the pushes found so far and the samples since the last quiet stretch only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wcfmi import ergometer
from wcfmi.demo import Summary, summarize, summary_lines
from wcfmi.models.merit import tracking_error
from wcfmi.models.propulsion import push_metrics


@pytest.fixture(scope="module")
def run() -> ergometer.Run:
    """Six seconds of the ergometer (Python models, no FMI): six pushes a wheel."""
    return ergometer.run(stop_time=6.0)


def test_streamed_in_blocks_the_summary_is_the_whole_run_s(run: ergometer.Run) -> None:
    r = run.result
    names = r.names[1:]
    rows = np.column_stack([r[n] for n in names])
    streamed = Summary()
    streamed.start(names, [r.units[n] for n in names], len(r) - 1)
    streamed.observe(0, float(r["time"][0]), rows[0])
    for k in range(1, len(r), 700):  # blocks of the C loop's kind, and points one by one at the end
        streamed.observe_block(k, r["time"][k:k + 700], rows[k:k + 700])
    got = streamed.result().ergometer
    assert got is not None and streamed.result().points == len(r)
    for side in ("L", "R"):
        whole = push_metrics(r["time"], r[f"user.M_{side}"], Fx=r[f"user.Fx_{side}"], Fy=r[f"user.Fy_{side}"],
                             Fz=r[f"user.Fz_{side}"], theta=r[f"plant.theta_{side}"],
                             omega=r[f"plant.omega_{side}"]).table
        table = got.pushes[side].table
        assert len(table) == len(whole) >= 5
        for field in whole.dtype.names:  # the same samples: equal but for the rounding of the weighted sums
            np.testing.assert_allclose(table[field], whole[field], rtol=1e-13, atol=1e-13, err_msg=field)
        assert list(table["on"]) == list(whole["on"]) and list(table["off"]) == list(whole["off"])
        assert got.tracking[side] == pytest.approx(
            tracking_error(r[f"plant.omega_{side}"], r[f"chair.omega_{side}"]), rel=1e-12)
        assert got.biofeedback[side] == r[f"biofeedback.M_BF_{side}"].max()
    distance = float(np.sum(np.hypot(np.diff(r["chair.x"]), np.diff(r["chair.y"]))))
    assert streamed.result().distance == pytest.approx(distance, rel=1e-12)
    assert got.heading == r["chair.psi"][-1] and got.peak_speed == r["chair.v"].max()
    assert list(summary_lines(streamed.result(), 1.0)) == list(summary_lines(summarize(r), 1.0))


def test_a_push_across_a_block_boundary_is_one_push(run: ergometer.Run) -> None:
    """Blocks of one point each: every push begins in one block and ends in another."""
    r = run.result
    names = r.names[1:]
    rows = np.column_stack([r[n] for n in names])
    streamed = Summary(decimation=1)
    streamed.start(names, [""] * len(names), len(r) - 1)
    for k in range(len(r)):
        streamed.observe(k, float(r["time"][k]), rows[k])
    ours, whole = streamed.result().ergometer, summarize(r).ergometer
    assert ours is not None and whole is not None
    assert [len(ours.pushes[s]) for s in "LR"] == [len(whole.pushes[s]) for s in "LR"]
    assert np.array_equal(ours.pushes["L"]["t_on"], whole.pushes["L"]["t_on"])


def test_a_run_that_is_not_the_ergometer_sums_up_its_chair(run: ergometer.Run) -> None:
    r = run.result
    keep = [n for n in r.names[1:] if n.startswith("chair.")]
    streamed = Summary()
    streamed.start(keep, [""] * len(keep), len(r) - 1)
    streamed.observe_block(0, r["time"], np.column_stack([r[n] for n in keep]))
    lines = list(summary_lines(streamed.result(), 2.0))
    distance = float(np.sum(np.hypot(np.diff(r["chair.x"]), np.diff(r["chair.y"]))))
    assert lines[0] == f"chair: {distance:.2f} m in 6 s, mean speed {distance / 6:.2f} m/s"
    assert lines[1] == "run time 2.00 s, 3.0x real time" and not math.isnan(distance)


def test_a_run_not_kept_in_memory_sums_up_as_the_recorded_one(ssp_dir) -> None:
    """``simulate(..., record=False)`` (what ``wcfmi run`` does without --plot) keeps no points, same summary."""
    from wcfmi.simulation import simulate

    kept = simulate(ssp_dir, stop_time=2.5, in_process=True)
    bare = simulate(ssp_dir, stop_time=2.5, in_process=True, record=False)
    assert bare.result is None and kept.result is not None and len(kept.result) == 2501
    assert list(summary_lines(bare.summary, 1.0)) == list(summary_lines(summarize(kept.result), 1.0))
    assert "left pushes: 2," in list(summary_lines(bare.summary, 1.0))[1]
