"""Results files as fmpy users read them (issue: ``fmpy.util.read_csv`` failed with ``no field of name time``
on our CSV, whose header was ``time [s]``; times printed as ``0.0030000000000000001``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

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
    writer.flush()  # the five rows on the disk (the writer thread has written them)
    writer.append([2.5, 5.0])  # buffered: a run killed outright now loses it
    text = path.read_text()
    path.write_text(text + "3.0,6")  # and a last line cut in the middle
    back = Result.from_csv(path)
    assert list(back["time"]) == [0.0, 0.5, 1.0, 1.5, 2.0] and back.units["a.x"] == "m"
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


def test_every_double_reads_back_bit_for_bit(tmp_path: Path) -> None:
    """Random bit patterns (subnormals, huge and tiny exponents, -0.0) through the block formatter and a
    block with inf and nan (formatted by repr): what is read back is what was recorded, bit for bit."""
    from fmpy.util import read_csv

    rng = np.random.default_rng(19)
    bits = rng.integers(0, 2**63, size=(3000, 4), dtype=np.int64) * rng.choice([1, -1], size=(3000, 4))
    values = bits.view(np.float64)
    values[~np.isfinite(values)] = 1.5  # the first blocks: finite only
    values[:8, 1] = [5e-324, -5e-324, 2.2250738585072014e-308, -0.0, 0.0, 1e16, 1e-5, 0.1 + 0.2]
    values[2990:, 2] = [np.inf, -np.inf, np.nan, 1.0, -2.0, 3.0, np.inf, 0.5, -0.0, np.nan]  # the last block
    t = np.arange(len(values)) * 1e-3
    writer = CsvWriter(tmp_path / "bits.csv", ["time", "a.w", "a.x", "a.y", "a.z"], ["s", "", "", "", ""],
                       block=1000)
    with writer:
        writer.append_rows(t, values)
    read = read_csv(str(writer.path))
    back = np.column_stack([read[n] for n in ("a.w", "a.x", "a.y", "a.z")])
    numbers = ~np.isnan(values)
    assert np.array_equal(np.isnan(back), ~numbers)
    assert np.array_equal(back[numbers].view(np.int64), values[numbers].view(np.int64))
    assert np.array_equal(read["time"], t)


def test_without_orjson_the_same_bytes_by_repr(monkeypatch: pytest.MonkeyPatch) -> None:
    """An FMU carries results.py but not orjson nor the C formatter (its requirements stay numpy and scipy):
    formatted by ``repr``, value by value, a block reads back to the same doubles, bit for bit, its integral
    columns as integers; as in a pure install (orjson). (The texts differ in form only: ``1.5e-07`` against
    orjson's ``1.5e-7``.)"""
    import wcfmi.results as results

    rng = np.random.default_rng(7)
    rows = rng.normal(size=(500, 4)) * 10.0 ** rng.integers(-300, 300, size=(500, 4))
    rows[:, 3] = rng.integers(-5, 5, size=500)
    integral = np.array([False, False, False, True])
    fast = results.format_rows(rows, integral)
    monkeypatch.setattr(results, "_csvformat", None)  # the pure install's: orjson
    middle = results.format_rows(rows, integral)
    monkeypatch.setattr(results, "orjson", None)
    slow = results.format_rows(rows, integral)
    for text in (fast, middle, slow):
        cells = [line.split(",") for line in text.decode().splitlines()]
        assert all("." not in row[3] and "e" not in row[3] for row in cells)
        back = np.array([[float(c) for c in row] for row in cells])
        assert np.array_equal(back.view(np.int64), rows.view(np.int64))


def test_integers_and_booleans_are_written_as_integers(tmp_path: Path) -> None:
    """Issue 22: ``7.0`` and ``1.0`` for an Integer 7 and a Boolean true; a variable without a unit has none."""
    result = Result.from_rows([0.0, 0.25], ["c.i", "c.b", "c.r"], [[7, 1, 7.0], [-2147483648, 0, 0.5]],
                              ["", "", "m"], types=["Integer", "Boolean", "Real"])
    path = result.write_csv(tmp_path / "ints.csv")
    assert path.read_text().splitlines() == ["time,c.i,c.b,c.r", "0.0,7,1,7.0", "0.25,-2147483648,0,0.5"]
    assert units_path(path).read_text().splitlines() == ["name,unit", "time,s", "c.i,", "c.b,", "c.r,m"]


def test_the_dsres_mat_reads_with_dymat_equal_to_the_csv(tmp_path: Path) -> None:
    """The .mat is in the dsres layout (OpenModelica, Dymola): DyMat reads every variable, as the CSV has it."""
    import DyMat  # the test extra's
    from fmpy.util import read_csv

    t = np.arange(2500) * 1e-3
    rows = np.column_stack([np.sin(t), -np.pi * t, (t > 1.0).astype(float), np.round(100 * np.cos(t))])
    result = Result.from_rows(t, ["chair.v", "plant.omega_L", "user.contact_L", "c.n"], rows,
                              ["m/s", "rad/s", "", ""], types=["Real", "Real", "Boolean", "Integer"])
    csv = read_csv(str(result.write_csv(tmp_path / "run.csv")))
    mat = DyMat.DyMatFile(str(result.write_mat(tmp_path / "run.mat")))
    assert sorted(mat.names()) == sorted(result.names[1:])
    assert np.array_equal(mat.abscissa(2)[0], csv["time"])
    for name in result.names[1:]:
        assert np.array_equal(mat.data(name), csv[name]), name
    assert mat.description("plant.omega_L").endswith("[rad/s]")
    back = Result.from_mat(tmp_path / "run.mat")
    assert back.types == result.types and back.units == result.units
    assert all(np.array_equal(back.array[n], result.array[n]) for n in result.names)


def test_rows_appended_one_by_one_and_in_blocks_of_any_size_are_written_in_order(tmp_path: Path) -> None:
    """The writer thread reuses its block buffers; partial blocks (flush) are copies, never reused as whole ones."""
    path = tmp_path / "mixed.csv"
    t = np.arange(1000) * 0.25
    writer = CsvWriter(path, ["time", "a.x"], ["s", "m"], block=64)
    done = 0
    for size in (1, 63, 2, 200, 0, 7, 300, 1):  # and a flush (a partial block) between some of them
        writer.append_rows(t[done:done + size], -t[done:done + size, None])
        done += size
        if size == 7:
            writer.flush()
    for k in range(done, len(t)):
        writer.append([t[k], -t[k]])
    writer.close()
    back = Result.from_csv(path)
    assert np.array_equal(back["time"], t) and np.array_equal(back["a.x"], -t)


def test_a_mat_file_of_a_run_killed_outright_holds_every_block_written(tmp_path: Path) -> None:
    """data_2's column count and data_1's time span follow each block, so a file never closed still reads."""
    from wcfmi.results import MatWriter

    path = tmp_path / "cut.mat"
    writer = MatWriter(path, ["time", "a.x"], ["s", "m"], block=4)
    t = np.arange(10) * 0.5
    writer.append_rows(t, 2 * t[:, None])
    writer.flush()
    writer.append([5.0, 10.0])  # buffered: a run killed now loses it
    killed = tmp_path / "killed.mat"
    killed.write_bytes(path.read_bytes())
    back = Result.from_mat(killed)
    assert np.array_equal(back["time"], t) and np.array_equal(back["a.x"], 2 * t)
    import DyMat

    assert list(DyMat.DyMatFile(str(killed)).abscissa(2)[0]) == list(t)
    writer.close()
    assert len(Result.from_mat(path)) == 11


def test_the_csv_writer_formats_a_little_at_a_time(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 18: without the C formatter (which releases the GIL), the writer thread formats a block in calls of at
    most GIL_VALUES values (each holds the GIL: one whole block's call stalled a paced 1 kHz cycle 3-6 ms), and the
    file is the same as in one call."""
    import wcfmi.results as results

    rng = np.random.default_rng(3)
    names = ["time", *(f"c.x{j}" for j in range(57))]
    rows = rng.normal(size=(256, 58))
    monkeypatch.setattr(results, "_csvformat", None)  # the Python fallback (inside FMUs, or where it did not build)
    whole = results.format_rows(rows, np.zeros(58, dtype=np.bool_))
    calls: list[int] = []
    format_rows = results.format_rows

    def counting(block: np.ndarray, integral: np.ndarray | None = None) -> bytes:
        calls.append(block.size)
        return format_rows(block, integral)

    monkeypatch.setattr(results, "format_rows", counting)
    with results.CsvWriter(tmp_path / "r.csv", names, ["s"] * 58, block=256) as writer:
        for row in rows:
            writer.append(row)
    assert calls and max(calls) <= results.GIL_VALUES and sum(calls) == rows.size
    assert (tmp_path / "r.csv").read_bytes() == (",".join(names) + "\n").encode() + whole
