"""SmartWheel readers, raw channels → forces and moments, velocity, offsets on real recordings (§3, §4)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import PROPULSION_CSV, SMARTWHEEL
from wcfmi.errors import InputError, ParameterError, RecordingError
from wcfmi.recordings.smartwheel import (
    SMARTWHEEL_123,
    Calibration,
    PushrimRecording,
    forces_and_moments,
    read_smartwheel_csv,
    read_smartwheel_sd,
    wheel_velocity,
)

PROPULSION_SD = SMARTWHEEL / "pushrimkinetics_propulsion.txt"
OFFSETS_CSV = SMARTWHEEL / "pushrimkinetics_offsets_propulsion.csv"
BASELINE_CSV = SMARTWHEEL / "pushrimkinetics_offsets_baseline.csv"


@pytest.fixture(scope="module")
def propulsion_sd() -> PushrimRecording:
    return read_smartwheel_sd(PROPULSION_SD)


# --- reading ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("path", "rows"), [(PROPULSION_CSV, 7777), (OFFSETS_CSV, 7682), (BASELINE_CSV, 6562)])
def test_csv_read_with_either_separator(path: Path, rows: int) -> None:
    """';' with a leading empty line (propulsion), ',' with a trailing empty field (offsets, baseline)."""
    rec = read_smartwheel_csv(path)
    assert len(rec) == rows
    assert rec.channels.shape == (rows, 6) and rec.forces is not None and rec.forces.shape == (rows, 3)
    assert np.array_equal(rec.time, np.arange(rows) / 240.0)
    assert np.max(np.abs(np.diff(rec.angle))) < 0.05  # unwrapped: no 2π jumps left
    assert rec.angle[-1] - rec.angle[0] > 10 * 2 * math.pi  # the wheel made many turns
    assert rec.units["angle"] == "rad" and rec.units["moments"] == "N.m"


def test_first_csv_row_as_written(propulsion: PushrimRecording) -> None:
    """Row 1 of the ';' file: 1;1;55795;223.86;0;0;2103;2043;1989;2052;2081;2049;…;1;-1.14;0.71;0.04;0.01;0.18."""
    assert propulsion.angle[0] == pytest.approx(math.radians(223.86), abs=1e-12)
    assert propulsion.channels[0].tolist() == [2103, 2043, 1989, 2052, 2081, 2049]
    assert propulsion.kinetics[0].tolist() == [1.0, -1.14, 0.71, 0.04, 0.01, 0.18]


def test_csv_and_sd_card_files_of_the_same_trial_agree(propulsion: PushrimRecording,
                                                       propulsion_sd: PushrimRecording) -> None:
    n = len(propulsion)
    assert len(propulsion_sd) == n + 26  # the SD card goes on 26 samples after the CSV export ends
    assert np.array_equal(propulsion.channels, propulsion_sd.channels[:n])
    difference = propulsion.angle - propulsion_sd.angle[:n]
    assert np.std(difference) < 1e-4  # measured 4.9e-5 rad: the CSV's 0.01° rounding
    turns = np.mean(difference) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-5  # otherwise they differ by whole turns (here 13)


def test_sd_card_forces_from_its_channels_equal_those_of_the_csv(propulsion: PushrimRecording,
                                                                 propulsion_sd: PushrimRecording) -> None:
    n = len(propulsion)
    from_csv = propulsion.calculate_forces_and_moments(SMARTWHEEL_123).kinetics
    from_sd = propulsion_sd.calculate_forces_and_moments(SMARTWHEEL_123).kinetics[:n]
    assert np.array_equal(from_csv[:, [2, 5]], from_sd[:, [2, 5]])  # Fz, Mz: no angle involved
    assert np.max(np.abs(from_csv - from_sd)) < 0.05  # rounding of the CSV angle only


def test_sd_card_recording_has_no_forces_until_calculated(propulsion_sd: PushrimRecording) -> None:
    assert propulsion_sd.forces is None and propulsion_sd.moments is None
    with pytest.raises(InputError, match="calculate_forces_and_moments"):
        propulsion_sd.remove_offsets()
    assert propulsion_sd.to_result().names == ("time", "theta", "ch1", "ch2", "ch3", "ch4", "ch5", "ch6")


def test_to_result_carries_every_channel_with_its_unit(offsets_trial: PushrimRecording) -> None:
    result = offsets_trial.to_result()
    assert result.names == ("time", "theta", "ch1", "ch2", "ch3", "ch4", "ch5", "ch6",
                            "Fx", "Fy", "Fz", "Mx", "My", "Mz")
    assert [result.units[name] for name in ("time", "theta", "ch1", "Fx", "Mz")] == ["s", "rad", "1", "N", "N.m"]
    assert np.array_equal(result["Mz"], offsets_trial.moments[:, 2])
    assert np.array_equal(result["ch4"], offsets_trial.channels[:, 3])
    assert np.array_equal(result["theta"], offsets_trial.angle)


def test_recording_is_read_only_and_checks_shapes(offsets_trial: PushrimRecording) -> None:
    with pytest.raises(ValueError, match="read-only"):
        offsets_trial.moments[0, 2] = 0.0
    with pytest.raises(InputError, match=r"channels has shape \(2, 5\), expected \(2, 6\)"):
        PushrimRecording("x", np.zeros(2), np.zeros(2), np.zeros((2, 5), dtype=np.int64), None, None)


# --- raw channels → forces and moments ---------------------------------------------------------------------

def test_forces_and_moments_of_one_loaded_channel() -> None:
    """ch1 = +100 counts at θ = π/2: Fx = g0·100·sin(π/2), Fy = g1·100·cos(π/2) + 10, Mz = g5·100."""
    channels = np.array([[2148, 2048, 2048, 2048, 2048, 2048]])
    hub = forces_and_moments(channels, [math.pi / 2], SMARTWHEEL_123)
    assert hub[0] == pytest.approx([-10.6, 10.0, 0.0, 0.0, 0.0, 2.34999], abs=1e-12)
    wheel = forces_and_moments(channels, [math.pi / 2], SMARTWHEEL_123, frame="wheel")
    assert wheel[0] == pytest.approx([0.0, 20.6, 0.0, 0.0, 0.0, 2.34999], abs=1e-12)
    # ch4 = +100 (second gauge of the even set, at 2π/3): Mx = g3·100·sin(θ + 2π/3), Fz = g2·100
    channels = np.array([[2048, 2048, 2048, 2148, 2048, 2048]])
    hub = forces_and_moments(channels, [0.0], SMARTWHEEL_123)
    assert hub[0] == pytest.approx([0.0, 10.0, 9.4, 2.2 * math.sin(2 * math.pi / 3),
                                    -2.2 * math.cos(2 * math.pi / 3), 0.0], abs=1e-12)


@pytest.mark.parametrize("recording", ["offsets_trial", "propulsion"])
def test_recomputed_forces_match_the_files_own(recording: str, request: pytest.FixtureRequest) -> None:
    """Mean and spread of |F|, |M| (per axis and as vector norms) within 2 N and 2 N.m, hub frame."""
    rec: PushrimRecording = request.getfixturevalue(recording)
    own = rec.kinetics
    recomputed = rec.calculate_forces_and_moments(SMARTWHEEL_123).kinetics
    for stat in (np.mean, np.std):
        assert np.all(np.abs(stat(np.abs(recomputed), axis=0) - stat(np.abs(own), axis=0)) < 2.0)
        for cols in (slice(0, 3), slice(3, 6)):
            norms = [stat(np.linalg.norm(k[:, cols], axis=1)) for k in (recomputed, own)]
            assert abs(norms[0] - norms[1]) < 2.0
    # the hub rotation matters: in the wheel frame the same check fails on Fx, Fy
    wheel = rec.calculate_forces_and_moments(SMARTWHEEL_123, frame="wheel").kinetics
    assert np.max(np.abs(np.mean(np.abs(wheel[:, :2]), axis=0) - np.mean(np.abs(own[:, :2]), axis=0))) > 2.0


def test_calibration_and_frame_are_checked() -> None:
    with pytest.raises(ParameterError, match="6 finite numbers"):
        Calibration(gains=(1.0,) * 5, offsets=(0.0,) * 6)
    with pytest.raises(InputError, match="'hub' or 'wheel'"):
        forces_and_moments(np.full((1, 6), 2048), [0.0], SMARTWHEEL_123, frame="rim")  # type: ignore[arg-type]


# --- velocity ----------------------------------------------------------------------------------------------

def test_velocity_is_exact_on_a_quadratic_angle_edges_included() -> None:
    t = np.arange(100) / 240.0
    assert np.max(np.abs(wheel_velocity(1.0 + 2.0 * t + 3.0 * t**2) - (2.0 + 6.0 * t))) < 1e-9
    with pytest.raises(InputError, match="at least 21 samples"):
        wheel_velocity(np.zeros(20))


def test_velocity_reproduces_kinetics_toolkit(offsets_trial: PushrimRecording) -> None:
    """Kinetics Toolkit's own regression figures for this file (Savitzky-Golay, 2nd order, 21 samples)."""
    velocity = offsets_trial.velocity()
    assert np.mean(velocity) == pytest.approx(2.875997177730561, rel=1e-9)
    assert np.std(velocity) == pytest.approx(0.8584197191949383, rel=1e-9)


# --- offsets on the real trials ----------------------------------------------------------------------------

def test_offsets_from_recovery_and_from_baseline_agree(offsets_trial: PushrimRecording,
                                                       baseline: PushrimRecording) -> None:
    """Within 1 N and 0.1 N.m on every sample (measured: 0.58 N, 0.034 N.m)."""
    from_recovery = offsets_trial.remove_offsets().kinetics
    from_baseline = offsets_trial.remove_offsets(baseline=baseline).kinetics
    difference = np.abs(from_recovery - from_baseline)
    assert np.max(difference[:, :3]) < 1.0
    assert np.max(difference[:, 3:]) < 0.1
    assert np.max(np.abs(offsets_trial.kinetics[:, :2] - from_baseline[:, :2])) > 5.0  # there was much to remove


def test_baseline_trial_is_all_recovery(baseline: PushrimRecording, offsets_trial: PushrimRecording) -> None:
    """Nobody touches the pushrims in the baseline: detection keeps every sample, so both fits coincide."""
    everything = np.ones(len(baseline), dtype=bool)
    assert np.array_equal(baseline.offset_coefficients(recovery=everything),
                          offsets_trial.offset_coefficients(baseline=baseline))
    assert np.array_equal(baseline.offset_coefficients(), baseline.offset_coefficients(recovery=everything))
    with pytest.raises(InputError, match="not both"):
        offsets_trial.offset_coefficients(baseline=baseline, recovery=everything)
    with pytest.raises(InputError, match="boolean mask"):
        baseline.offset_coefficients(recovery=np.ones(len(baseline)))


# --- malformed files ---------------------------------------------------------------------------------------

HEAD = PROPULSION_CSV.read_text().split("\n")[:30]  # line 1 empty, then ';' rows of 25 fields


def _field_column(line: str, field: int, sep: str = ";") -> int:
    return 1 + sum(len(f) + 1 for f in line.split(sep)[:field])


def _with_field(lines: list[str], line: int, field: int, value: str) -> list[str]:
    fields = lines[line - 1].split(";")
    fields[field] = value
    return [*lines[: line - 1], ";".join(fields), *lines[line:]]


def _write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "trial.csv"
    path.write_text("\n".join(lines))
    return path


@pytest.mark.parametrize(("line", "field", "value", "what"), [
    (5, 9, "20x9", "'20x9' is not a finite number (field 9, raw channel 4)"),
    (12, 20, "", "'' is not a finite number (field 20, Fz [N])"),
    (8, 23, "nan", "'nan' is not a finite number (field 23, Mz [N.m])"),
    (3, 7, "4096", "field 7, raw channel 2 = '4096': expected a whole 12-bit count"),
    (20, 11, "2047.5", "field 11, raw channel 6 = '2047.5': expected a whole 12-bit count"),
    (9, 1, "9", "field 1, sample index = '9' follows '7': expected one more"),
])
def test_bad_field_named_by_file_line_and_column(tmp_path: Path, line: int, field: int, value: str,
                                                 what: str) -> None:
    lines = _with_field(HEAD, line, field, value)
    path = _write(tmp_path, lines)
    with pytest.raises(RecordingError) as caught:
        read_smartwheel_csv(path)
    assert str(caught.value).startswith(f"{path}, line {line}, column {_field_column(lines[line - 1], field)}: ")
    assert what in str(caught.value)


@pytest.mark.parametrize(("edit", "where", "what"), [
    (lambda h: [*h[:6], h[6].rsplit(";", 1)[0], *h[7:]], lambda h: (7, len(h[6].rsplit(";", 1)[0]) + 1),
     "24 fields, expected 25 as on line 2 (separator ';')"),
    (lambda h: [*h[:9], h[9] + ";0", *h[10:]], lambda h: (10, len(h[9]) + 2),
     "26 fields, expected 25 as on line 2"),
    (lambda h: [*h[:14], "", *h[14:]], lambda h: (15, 1), "empty line inside the data"),
    (lambda h: ["", ";".join(h[1].split(";")[:20])], lambda h: (2, len(";".join(h[1].split(";")[:20])) + 1),
     "20 fields, expected at least 24"),
    (lambda h: ["1 2 3"], lambda h: (1, 1), "no field separator"),
    (lambda h: [], lambda h: (1, 1), "empty file"),
    (lambda h: ["", "  ", "\r"], lambda h: (1, 1), "empty file"),
])
def test_malformed_csv_named_by_file_line_and_column(tmp_path: Path, edit: object, where: object,
                                                     what: str) -> None:
    path = _write(tmp_path, edit(HEAD))  # type: ignore[operator]
    line, column = where(HEAD)  # type: ignore[operator]
    with pytest.raises(RecordingError) as caught:
        read_smartwheel_csv(path)
    assert str(caught.value).startswith(f"{path}, line {line}, column {column}: ")
    assert what in str(caught.value)


def test_blank_lines_around_the_data_and_crlf_are_tolerated(tmp_path: Path) -> None:
    path = tmp_path / "crlf.csv"
    path.write_bytes(("\r\n".join(["", "", *HEAD[1:], "", ""])).encode())
    rec = read_smartwheel_csv(path)
    assert len(rec) == len(HEAD) - 1
    assert np.array_equal(rec.channels, read_smartwheel_csv(PROPULSION_CSV).channels[: len(rec)])


RECORD = 26


@pytest.mark.parametrize(("size", "line", "column", "what"), [
    (10 * RECORD + 14, 11, 15, "truncated SD-card record: 14 of 26 bytes (file of 274 bytes"),
    (RECORD - 1, 1, 26, "truncated SD-card record: 25 of 26 bytes"),
    (0, 1, 1, "empty file"),
    (RECORD, 2, 1, "a single record"),
])
def test_truncated_sd_card_file_named_by_file_record_and_byte(tmp_path: Path, size: int, line: int, column: int,
                                                              what: str) -> None:
    path = tmp_path / "trial.txt"
    path.write_bytes(PROPULSION_SD.read_bytes()[:size])
    with pytest.raises(RecordingError) as caught:
        read_smartwheel_sd(path)
    assert str(caught.value).startswith(f"{path}, line {line}, column {column}: ")
    assert what in str(caught.value)
    assert isinstance(caught.value, ValueError)


def test_short_sd_card_file_reads_its_whole_records(tmp_path: Path, propulsion_sd: PushrimRecording) -> None:
    path = tmp_path / "trial.txt"
    path.write_bytes(PROPULSION_SD.read_bytes()[: 11 * RECORD])
    rec = read_smartwheel_sd(path)
    assert len(rec) == 10
    assert np.array_equal(rec.channels, propulsion_sd.channels[:10])
    assert np.array_equal(rec.angle, propulsion_sd.angle[:10])
