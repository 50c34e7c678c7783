"""Navdata CSV: one header line naming each column with its unit, one sample per line.

The file uses the AR.Drone's own units (degrees, millimetres, millimetres per second), as its
firmware and ``ardrone_autonomy`` report them; :class:`algorithms.types.NavdataSample` holds SI
units, and the conversion happens here only::

    t_s,roll_deg,pitch_deg,yaw_deg,altitude_mm,vx_mm_s,vy_mm_s,vz_mm_s
    0.000000,0.5500,-2.9740,1.9330,0.0,58.5,-881.8,0.0

Angles and velocities follow the conventions documented on :class:`NavdataSample` (body frame x
forward, y left, z up; velocities in the heading frame).

Decided behaviour on bad input: a wrong or missing header, a non-numeric field, a NaN or infinite
value, or time that does not increase raises :class:`RecordingFormatError` naming the file, line
and column. ``invalid="drop"`` instead skips rows with NaN values (counted in the result), for
logs where the drone reported no estimate.
"""

from __future__ import annotations

import csv
import enum
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from algorithms.checks import coerce_enum
from algorithms.errors import ValidationError
from algorithms.types import NavdataSample
from recordings.atomic import atomic_path
from recordings.errors import RecordingFormatError
from recordings.text import read_text_file

__all__ = ["NAVDATA_COLUMNS", "InvalidRowPolicy", "NavdataCsv", "read_navdata_csv",
           "write_navdata_csv"]

#: (column, factor from the SI field to the file's unit, SI field)
_COLUMNS: tuple[tuple[str, float, str], ...] = (
    ("t_s", 1.0, "t_s"),
    ("roll_deg", 180.0 / math.pi, "roll_rad"),
    ("pitch_deg", 180.0 / math.pi, "pitch_rad"),
    ("yaw_deg", 180.0 / math.pi, "yaw_rad"),
    ("altitude_mm", 1000.0, "altitude_m"),
    ("vx_mm_s", 1000.0, "vx_mps"),
    ("vy_mm_s", 1000.0, "vy_mps"),
    ("vz_mm_s", 1000.0, "vz_mps"),
)
NAVDATA_COLUMNS: tuple[str, ...] = tuple(c for c, _, _ in _COLUMNS)
_FORMATS = ("{:.6f}", "{:.6f}", "{:.6f}", "{:.6f}", "{:.3f}", "{:.3f}", "{:.3f}", "{:.3f}")


@dataclass(frozen=True)
class NavdataCsv:
    """What :func:`read_navdata_csv` read.

    Attributes
    ----------
    samples : list of NavdataSample
    dropped_rows : int
        Rows skipped with ``invalid="drop"``.
    """

    samples: list[NavdataSample]
    dropped_rows: int = 0


def write_navdata_csv(path: str | os.PathLike[str], samples: Sequence[NavdataSample]) -> Path:
    """Write samples (atomically) in the AR.Drone's units."""
    with atomic_path(path) as tmp:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(NAVDATA_COLUMNS)
            last = -math.inf
            for i, s in enumerate(samples):
                if s.t_s <= last:
                    raise RecordingFormatError(f"{path}: sample {i} time {s.t_s} does not "
                                               f"increase (previous {last})")
                last = s.t_s
                w.writerow([f.format(getattr(s, name) * k)
                            for (_, k, name), f in zip(_COLUMNS, _FORMATS)])
    return Path(path)


class InvalidRowPolicy(enum.StrEnum):
    """What :func:`read_navdata_csv` does with a row holding NaN or infinite values."""

    #: Raise :class:`~recordings.errors.RecordingFormatError` naming the line and column.
    ERROR = "error"
    #: Skip the row (counted in :attr:`NavdataCsv.dropped_rows`).
    DROP = "drop"


def read_navdata_csv(path: str | os.PathLike[str], *,
                     invalid: InvalidRowPolicy | str = InvalidRowPolicy.ERROR) -> NavdataCsv:
    """Read a navdata CSV into SI :class:`NavdataSample` records.

    Parameters
    ----------
    path : path
    invalid : InvalidRowPolicy
        What to do with a row holding NaN or infinite values (``"error"`` and ``"drop"`` are
        accepted).
    """
    path = Path(path)
    invalid = coerce_enum("read_navdata_csv.invalid", invalid, InvalidRowPolicy)
    fh = io.StringIO(read_text_file(path, f"a navdata CSV ({','.join(NAVDATA_COLUMNS)})"),
                     newline="")
    samples: list[NavdataSample] = []
    dropped = 0
    with fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise RecordingFormatError(f"{path}: empty file; expected the header "
                                       f"{','.join(NAVDATA_COLUMNS)}")
        header = [h.strip() for h in header]
        if header != list(NAVDATA_COLUMNS):
            missing = [c for c in NAVDATA_COLUMNS if c not in header]
            extra = [c for c in header if c not in NAVDATA_COLUMNS]
            raise RecordingFormatError(
                f"{path}:1: header must be {','.join(NAVDATA_COLUMNS)}; missing {missing}, "
                f"unexpected {extra}")
        for lineno, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(NAVDATA_COLUMNS):
                raise RecordingFormatError(f"{path}:{lineno}: expected {len(NAVDATA_COLUMNS)} "
                                           f"fields, got {len(row)}")
            values = []
            bad = None
            for (col, k, _), cell in zip(_COLUMNS, row):
                try:
                    v = float(cell)
                except ValueError:
                    raise RecordingFormatError(f"{path}:{lineno}: column {col}: {cell!r} is not "
                                               "a number") from None
                if not math.isfinite(v):
                    bad = col
                values.append(v / k)
            if bad is not None:
                if invalid is InvalidRowPolicy.DROP:
                    dropped += 1
                    continue
                raise RecordingFormatError(f"{path}:{lineno}: column {bad} is NaN or infinite "
                                           "(repair or remove the row; from Python, invalid='drop' "
                                           "skips such rows)")
            if samples and values[0] <= samples[-1].t_s:
                raise RecordingFormatError(f"{path}:{lineno}: column t_s: {values[0]:.6f} does "
                                           f"not increase (previous {samples[-1].t_s:.6f})")
            try:
                samples.append(NavdataSample(*values))
            except ValidationError as exc:
                raise RecordingFormatError(f"{path}:{lineno}: {exc}") from None
    if not samples:
        raise RecordingFormatError(f"{path}: contains no samples")
    return NavdataCsv(samples, dropped)
