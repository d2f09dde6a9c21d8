"""The figures a newcomer reads: sides told apart, the run named in the title, the chair found in any system."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import needs

needs("matplotlib")

from matplotlib.colors import to_rgba  # noqa: E402

from wcfmi import ergometer  # noqa: E402
from wcfmi.plot import (  # noqa: E402
    LEFT,
    RIGHT,
    RunMetadata,
    chair_components,
    ergometer_figure,
    plot_run,
    result_figure,
)
from wcfmi.results import Result  # noqa: E402

METADATA = RunMetadata("ssp/SystemStructure.ssd", "ergometer_simulated_plant", "jacobi", 0.001, 2.0,
                       ("user: adult_user.ssv", "chair.m=80 (given)"))


@pytest.fixture(scope="module")
def turning_run() -> Result:
    """Two seconds of the ergometer turning left in the middle (the right wheel faster then: the sides differ)."""
    return ergometer.run(stop_time=2.0, scenario=ergometer.turning_scenario(2.0)).result


def legend_texts(ax: Any) -> list[str]:
    legend = ax.get_legend()
    assert legend is not None, f"panel {ax.get_title()!r} has no legend"
    return [text.get_text() for text in legend.get_texts()]


def sides_drawn(ax: Any) -> set[str]:
    colours = {to_rgba(line.get_color())[:3] for line in ax.lines}
    return {name for name, colour in (("left", LEFT), ("right", RIGHT)) if to_rgba(colour)[:3] in colours}


def path_axes(fig: Any) -> Any:
    [ax] = [a for a in fig.axes if a.get_xlabel() == "x [m]" and a.get_ylabel() == "y [m]"]
    return ax


def assert_start_and_end_marked(ax: Any, x: np.ndarray, y: np.ndarray) -> None:
    texts = legend_texts(ax)
    marks = {label: line for line in ax.lines if (label := str(line.get_label())).startswith(("start", "end"))}
    start, end = (next(line for label, line in marks.items() if label.startswith(k)) for k in ("start", "end"))
    assert start.get_marker() != "None" and end.get_marker() != "None"
    assert (start.get_xdata()[0], start.get_ydata()[0]) == (x[0], y[0])
    assert (end.get_xdata()[0], end.get_ydata()[0]) == (x[-1], y[-1])
    assert any(t.startswith("start") for t in texts) and any(t.startswith("end") for t in texts)
    assert ax.get_aspect() == 1.0  # equal axes: a turn of the path looks like one


def test_the_ergometer_figure_tells_left_from_right_in_every_panel(turning_run: Result) -> None:
    r = turning_run
    assert np.max(r["chair.omega_R"] - r["chair.omega_L"]) > 0.05  # a left turn: the sides do differ
    fig = ergometer_figure(r, METADATA)
    named = set()
    for ax in fig.axes:
        texts = legend_texts(ax)
        drawn = sides_drawn(ax)
        assert len(drawn) <= 1, f"{ax.get_title()!r} draws both sides in one panel, one over the other"
        for side in drawn:  # a panel of one side says which in its legend and title
            assert all(t.startswith(side) for t in texts), texts
            assert side in ax.get_title().lower()
        named |= drawn
    assert named == {"left", "right"}
    for ax in fig.axes:  # the left and right panels of a quantity share their y axis: heights compare
        if "left" in sides_drawn(ax):
            twin = [a for a in fig.axes if "right" in sides_drawn(a) and a.get_ylabel() == ax.get_ylabel()]
            assert twin and ax.get_ylim() == twin[0].get_ylim()


def test_the_ergometer_figure_names_the_run_and_marks_the_path(turning_run: Result) -> None:
    fig = ergometer_figure(turning_run, METADATA)
    title = fig.get_suptitle()
    for part in ("ergometer_simulated_plant", "ssp/SystemStructure.ssd", "jacobi", "h = 0.001 s", "stop time 2 s",
                 "adult_user.ssv", "chair.m=80", "wcfmi 0.1.0"):
        assert part in title, title
    assert_start_and_end_marked(path_axes(fig), turning_run["chair.x"], turning_run["chair.y"])
    rendered = [line for ax in fig.axes for line in ax.lines if "rendered" in str(line.get_label())]
    virtual = [line for ax in fig.axes for line in ax.lines if "virtual" in str(line.get_label())]
    assert len(rendered) == len(virtual) == 2  # one of each per wheel, told apart by line style
    assert {line.get_linestyle() for line in rendered} == {"--"} and {line.get_linestyle() for line in virtual} == {"-"}


def test_the_generic_figure_finds_the_chair_whatever_it_is_called(turning_run: Result) -> None:
    renamed = Result.from_rows(turning_run["time"], [n.replace("chair.", "vc1.") for n in turning_run.names[1:]],
                               np.column_stack([turning_run[n] for n in turning_run.names[1:]]),
                               [turning_run.units[n] for n in turning_run.names[1:]])
    assert chair_components(renamed) == ["vc1"]
    fig = result_figure(renamed, metadata=METADATA)
    assert "jacobi" in fig.get_suptitle() and "h = 0.001 s" in fig.get_suptitle()
    assert_start_and_end_marked(path_axes(fig), renamed["vc1.x"], renamed["vc1.y"])
    [speed] = [ax for ax in fig.axes if ax.get_title() == "vc1: speed"]
    assert np.array_equal(speed.lines[0].get_ydata(), renamed["vc1.v"])
    [wheels] = [ax for ax in fig.axes if ax.get_title() == "vc1: wheel speeds"]
    texts = legend_texts(wheels)
    assert sides_drawn(wheels) == {"left", "right"} and texts[0].startswith("left") and texts[1].startswith("right")
    left, right = wheels.lines  # neither hides the other: the broad light left line shows under the dashed right
    assert left.get_linewidth() > 2 * right.get_linewidth() and right.get_linestyle() == "--"
    pairs = [ax for ax in fig.axes if ax.get_title() == "user.M_L, user.M_R"]
    assert len(pairs) == 1 and sides_drawn(pairs[0]) == {"left", "right"}
    for ax in fig.axes:
        legend_texts(ax)


def test_an_overground_run_is_drawn_with_its_chairs_speed_and_path(ssp_dir: Path, tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """``wcfmi run ssp/Overground.ssd --plot``: the generic figure, with the run's metadata the CLI passes in."""
    import wcfmi.plot
    from wcfmi import cli

    drawn: list[tuple[Result, RunMetadata | None]] = []

    def spy(result: Result, path: str | Path, metadata: RunMetadata | None = None) -> Path:
        drawn.append((result, metadata))
        return plot_run(result, path, metadata)

    monkeypatch.setattr(wcfmi.plot, "plot_run", spy)
    png = tmp_path / "overground.png"
    argv = ["run", str(ssp_dir / "Overground.ssd"), "--stop-time", "0.5", "--algorithm", "jacobi", "--in-process",
            "--param", "chair.m=80", "--plot", str(png)]
    assert cli.main(argv) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    [(result, metadata)] = drawn
    assert metadata is not None
    assert (metadata.algorithm, metadata.step, metadata.stop_time, metadata.variant) == ("jacobi", 0.001, 0.5,
                                                                                          "overground")
    assert metadata.system.endswith("Overground.ssd")
    assert "chair: everyday_chair.ssv" in metadata.parameter_sets and "chair.m=80 (given)" in metadata.parameter_sets
    fig = result_figure(result, metadata=metadata)
    assert [ax for ax in fig.axes if ax.get_title() == "chair: speed"]
    assert_start_and_end_marked(path_axes(fig), result["chair.x"], result["chair.y"])


def test_a_result_without_variables_still_draws(tmp_path: Path) -> None:
    from wcfmi.plot import plot_result

    empty = Result.from_rows([0.0, 0.1], [], np.zeros((2, 0)), [])
    assert plot_result(empty, tmp_path / "empty.png").read_bytes()[:4] == b"\x89PNG"


def test_the_yaw_rate_is_drawn_in_the_results_unit_in_both_figures(turning_run: Result) -> None:
    """The demo's figure drew it in deg/s, Overground's (the generic figure) in rad/s, as the CSV has it."""
    r = turning_run
    drawn = []
    for fig in (ergometer_figure(r, METADATA), result_figure(r)):
        [ax] = [a for a in fig.axes if "yaw rate" in a.get_title()]
        [line] = ax.lines
        drawn.append((ax.get_ylabel(), np.asarray(line.get_ydata())))
    assert drawn[0][0] == drawn[1][0] == f"yaw rate [{r.units['chair.omega']}]" == "yaw rate [rad/s]"
    assert np.array_equal(drawn[0][1], r["chair.omega"]) and np.array_equal(drawn[1][1], r["chair.omega"])
    casters = [a for a in ergometer_figure(r).axes if "caster" in a.get_title()]  # so are the casters (deg before)
    assert [a.get_ylabel() for a in casters] == ["caster angle [rad]"] * 2
    assert np.array_equal(casters[0].lines[0].get_ydata(), r["caster.phi_L"])
