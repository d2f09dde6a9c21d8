"""The C++ block formatter of results CSV files (issue 19: ``--output run.csv`` cost 1.5-2.3x the native demo's run
time, orjson formatting under the GIL): every value as ``repr`` writes it, so exactly the double it was, and a run's
CSV the same bytes as the Python formatter writes."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import wcfmi.results as results

_csvformat = pytest.importorskip("wcfmi._csvformat", reason="built by setup.py unless WCFMI_PURE=1")

BITS = st.integers(0, 2**64 - 1).map(lambda b: struct.unpack("<d", struct.pack("<Q", b))[0])
"""Every double alike by its bit pattern: subnormals, huge and tiny exponents, inf and nan among them."""
DOUBLES = st.one_of(BITS, st.floats(allow_subnormal=True), st.floats(-1e6, 1e6),
                    st.integers(-2**63, 2**63).map(float), st.sampled_from([1e-300, 1e300, -1e300, 1e-4, 1e-5,
                                                                             1e15, 1e16, 9007199254740993.0]))


def lines(rows: list[list[float]], integral: list[bool] | None = None) -> list[str]:
    flags = None if integral is None else np.array(integral, dtype=np.bool_)
    text = _csvformat.format_block(np.array(rows, dtype=np.float64).reshape(len(rows), -1), flags)
    assert text is not None
    return text.decode("ascii").splitlines()


@settings(max_examples=1000, deadline=None)
@given(st.lists(DOUBLES, min_size=1, max_size=64))
@example([5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 0.0, -0.0, 0.1 + 0.2, np.inf,
          -np.inf, np.nan, 1e16, 1e-5, 0.0001, 123456789012345680.0])
def test_every_value_is_written_as_repr_and_reads_back_bit_for_bit(values: list[float]) -> None:
    (line,) = lines([values])
    cells = line.split(",")
    assert cells == [repr(v) for v in values]
    back = np.array([float(c) for c in cells])
    sent = np.array(values)
    numbers = ~np.isnan(sent)
    assert np.array_equal(np.isnan(back), ~numbers)
    assert np.array_equal(back[numbers].view(np.int64), sent[numbers].view(np.int64))


@settings(max_examples=500, deadline=None)
@given(st.lists(st.tuples(st.integers(-2**53, 2**53), DOUBLES.filter(lambda x: not abs(x) >= 2**63)), min_size=1,
                max_size=32))
def test_integral_columns_are_written_as_int_writes_their_whole_values(pairs: list[tuple[int, float]]) -> None:
    """An Integer column as ``7``; a value that is not whole (or inf, nan) as ``repr`` writes it."""
    rows = [[float(i), x, x] for i, x in pairs]
    for (i, x), line in zip(pairs, lines(rows, [True, True, False]), strict=True):
        whole = math.isfinite(x) and x == int(x)
        assert line.split(",") == [str(i), str(int(x)) if whole else repr(x), repr(x)]


def test_an_integral_whole_number_past_int64_is_left_to_python() -> None:
    """int(1e19) has digits int64 cannot hold: the block goes to ``repr`` and ``int``, the same bytes."""
    rows = np.array([[1.0, 1e19], [2.5, 3.0]])
    integral = np.array([False, True])
    assert _csvformat.format_block(rows, integral) is None
    assert results.format_rows(rows, integral) == b"1.0,10000000000000000000\n2.5,3\n"


def test_the_block_must_be_a_2d_float64_array() -> None:
    with pytest.raises(ValueError, match="2-D float64"):
        _csvformat.format_block(np.zeros(3))
    with pytest.raises(ValueError, match="2 flags for 3 columns"):
        _csvformat.format_block(np.zeros((1, 3)), np.zeros(2, dtype=np.bool_))


def test_a_block_written_to_a_file_is_the_block_formatted(tmp_path: Path) -> None:
    """write_block formats and writes with the GIL released: the same bytes; a failed write is an OSError."""
    rows = np.random.default_rng(3).normal(size=(300, 5)) * 1e3
    rows[:, 4] = np.round(rows[:, 4])
    integral = np.array([False] * 4 + [True])
    path = tmp_path / "block.csv"
    with path.open("wb") as stream:
        assert _csvformat.write_block(stream.fileno(), rows, integral) is True
        assert _csvformat.write_block(stream.fileno(), np.array([[1e19]]), np.array([True])) is None
    assert path.read_bytes() == _csvformat.format_block(rows, integral)
    with path.open("rb") as stream, pytest.raises(OSError):
        _csvformat.write_block(stream.fileno(), rows)


def test_a_run_csv_is_the_bytes_of_the_python_formatter(ssp_dir: Path, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """The native demo's first 2 s streamed to a CSV: the C++ formatter's file is byte for byte the one ``repr``
    writes (the pure install's fallback), and reads back to the doubles of orjson's (the same digits)."""
    from wcfmi.cli import main

    files = {}
    for kind, patches in {"c++": {}, "repr": {"_csvformat": None, "orjson": None},
                          "orjson": {"_csvformat": None}}.items():
        with monkeypatch.context() as patched:
            for name, value in patches.items():
                patched.setattr(results, name, value)
            files[kind] = tmp_path / f"{kind}.csv"
            assert main(["run", str(ssp_dir), "--native", "--stop-time", "2", "--output", str(files[kind])]) == 0
    text = files["c++"].read_bytes()
    assert text.count(b"\n") == 2002 and text == files["repr"].read_bytes()
    ours, theirs = results.Result.from_csv(files["c++"]), results.Result.from_csv(files["orjson"])
    assert ours.names == theirs.names
    assert all(np.array_equal(ours[n].view(np.int64), theirs[n].view(np.int64)) for n in ours.names)
