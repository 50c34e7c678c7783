import math

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.types import NavdataSample, navdata_array
from recordings.errors import RecordingFormatError
from recordings.navdata_csv import NAVDATA_COLUMNS, read_navdata_csv, write_navdata_csv


def samples(n=50):
    t = np.arange(n) * 0.005
    return [NavdataSample(ti, 0.01 * i, -0.02, math.pi - 0.01 * i, 1.0 + 0.001 * i, 0.3, -0.1,
                          0.02) for i, ti in enumerate(t)]


def test_round_trip_in_ardrone_units(tmp_path):
    s = samples()
    p = write_navdata_csv(tmp_path / "nav.csv", s)
    lines = p.read_text().splitlines()
    assert lines[0] == ",".join(NAVDATA_COLUMNS) == \
        "t_s,roll_deg,pitch_deg,yaw_deg,altitude_mm,vx_mm_s,vy_mm_s,vz_mm_s"
    row = [float(v) for v in lines[2].split(",")]
    assert row[1] == pytest.approx(math.degrees(0.01), abs=1e-6) and row[4] == pytest.approx(1001)
    back = read_navdata_csv(p).samples
    np.testing.assert_allclose(navdata_array(back), navdata_array(s), atol=1e-6)


def test_header_errors(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("t,roll,pitch\n0,0,0\n")
    with pytest.raises(RecordingFormatError, match=r"a.csv:1: header must be .*missing"):
        read_navdata_csv(p)
    p.write_text("")
    with pytest.raises(RecordingFormatError, match="empty file"):
        read_navdata_csv(p)
    with pytest.raises(RecordingFormatError, match="file not found"):
        read_navdata_csv(tmp_path / "nope.csv")
    with pytest.raises(ValidationError, match=r"read_navdata_csv.invalid: expected an "
                       r"InvalidRowPolicy or one of 'error', 'drop', got 'skip'"):
        read_navdata_csv(tmp_path / "nope.csv", invalid="skip")


def test_nan_rows_error_or_drop(tmp_path):
    p = write_navdata_csv(tmp_path / "n.csv", samples(5))
    lines = p.read_text().splitlines()
    parts = lines[3].split(",")
    parts[5] = "nan"
    lines[3] = ",".join(parts)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingFormatError,
                       match=r"n.csv:4: column vx_mm_s is NaN.*repair or remove the row"):
        read_navdata_csv(p)
    r = read_navdata_csv(p, invalid="drop")
    assert len(r.samples) == 4 and r.dropped_rows == 1


def test_time_going_backwards_and_bad_numbers(tmp_path):
    p = write_navdata_csv(tmp_path / "b.csv", samples(5))
    lines = p.read_text().splitlines()
    lines[2], lines[3] = lines[3], lines[2]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingFormatError, match=r"b.csv:4: column t_s: .* does not increase"):
        read_navdata_csv(p)
    lines = write_navdata_csv(tmp_path / "c.csv", samples(3)).read_text().splitlines()
    lines[1] = lines[1].replace(lines[1].split(",")[4], "high", 1)
    (tmp_path / "c.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingFormatError, match=r"c.csv:2: column altitude_mm: 'high'"):
        read_navdata_csv(tmp_path / "c.csv")
    with pytest.raises(RecordingFormatError, match="does not increase"):
        write_navdata_csv(tmp_path / "d.csv", samples(3)[::-1])
