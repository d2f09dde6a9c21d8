"""Results files as fmpy users read them (issue: ``fmpy.util.read_csv`` failed with ``no field of name time``
on our CSV, whose header was ``time [s]``; times printed as ``0.0030000000000000001``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from conftest import needs
from wcfmi.results import CsvWriter, Result, units_path

needs("fmpy")


def sample() -> Result:
    t = np.arange(6) * 1e-3  # k h: not all of them the doubles nearest to their decimals
    return Result.from_rows(t, ["chair.v", "plant.omega_L"], np.column_stack([np.sin(t), -np.pi * t]),
                            ["m/s", "rad/s"])


def test_fmpy_reads_our_csv_by_name_and_the_units_are_beside_it(tmp_path: Path) -> None:
    result = sample()
    path = result.write_csv(tmp_path / "run.csv")
    from fmpy.util import read_csv

    read = read_csv(str(path))
    assert read.dtype.names == ("time", "chair.v", "plant.omega_L")
    for name in read.dtype.names:
        np.testing.assert_array_equal(read[name], result[name])  # every double exactly
    assert units_path(path).read_text().splitlines() == ["name,unit", "time,s", "chair.v,m/s",
                                                         "plant.omega_L,rad/s"]
    back = Result.from_csv(path)
    assert back.units == result.units
    np.testing.assert_array_equal(back.array, result.array)


def test_values_are_the_shortest_decimals_that_read_back_exactly(tmp_path: Path) -> None:
    path = sample().write_csv(tmp_path / "run.csv")
    times = [line.split(",")[0] for line in path.read_text().splitlines()[1:]]
    assert times == [repr(k * 1e-3) for k in range(6)]
    assert "0.003" in times and not any(len(t) > 20 for t in times)


def test_a_streamed_file_cut_short_keeps_its_whole_rows(tmp_path: Path) -> None:
    path = tmp_path / "cut.csv"
    writer = CsvWriter(path, ["time", "a.x"], ["s", "m"], block=2)
    for k in range(5):
        writer.append([k * 0.5, float(k)])
    # no close(): a run killed outright; the two flushed blocks are there
    text = path.read_text()
    path.write_text(text + "2.0,4")  # and a last line cut in the middle
    back = Result.from_csv(path)
    assert list(back["time"]) == [0.0, 0.5, 1.0, 1.5] and back.units["a.x"] == "m"
    writer.close()


def test_files_of_the_earlier_format_still_read(tmp_path: Path) -> None:
    path = tmp_path / "old.csv"
    path.write_text("time [s],chair.v [m/s]\n0,1.5\n0.001,1.25\n")
    back = Result.from_csv(path)
    assert back.units == {"time": "s", "chair.v": "m/s"} and list(back["chair.v"]) == [1.5, 1.25]


def test_every_fmi_type_round_trips_through_csv_and_mat(tmp_path):
    """Integers, Booleans and Strings keep their values; Strings in the CSV beside, fmpy reads the numbers by name."""
    from fmpy.util import read_csv

    from wcfmi.results import STRINGS, strings_path

    rows = [[1.5, 3, 1, STRINGS.code("a, \"quoted\" text")], [2.5, -4, 0, STRINGS.code("")]]
    result = Result.from_rows([0.0, 0.1], ["c.r", "c.i", "c.b", "c.s"], rows, ["m", "1", "1", "1"],
                              types=["Real", "Integer", "Boolean", "String"])
    assert result.types == ("Real", "Real", "Integer", "Boolean", "String")
    assert list(result.array["c.s"]) == ['a, "quoted" text', ""]
    back = Result.from_csv(result.write_csv(tmp_path / "r.csv"))
    assert list(back.array["c.s"]) == list(result.array["c.s"]) and list(back["c.i"]) == [3.0, -4.0]
    assert read_csv(tmp_path / "r.csv").dtype.names == ("time", "c.r", "c.i", "c.b")
    assert strings_path(tmp_path / "r.csv").read_text(encoding="utf-8").splitlines()[0] == '"time","c.s"'
    mat = Result.from_mat(result.write_mat(tmp_path / "r.mat"))
    assert mat.types == result.types
    assert all(np.array_equal(mat.array[n], result.array[n]) for n in result.names)
