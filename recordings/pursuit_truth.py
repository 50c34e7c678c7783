"""Pursuit ground truth CSV: one row per camera frame of a (simulated or motion-captured) flight.

Columns (metres, metres per second; quaternion ``w x y z`` of ``world_from_drone``; the box in
pixels, empty when the target is not visible; the "robot frame" columns are the target in the
drone's body frame, x forward, y left, z up)::

    frame,t_s,drone_x_m,drone_y_m,drone_z_m,drone_qw,drone_qx,drone_qy,drone_qz,
    target_x_m,target_y_m,target_z_m,target_vx_mps,target_vy_mps,target_vz_mps,
    target_rx_m,target_ry_m,target_rz_m,box_x,box_y,box_w,box_h,visible_fraction,in_view
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError
from algorithms.types import BoundingBox, Pose
from recordings.atomic import atomic_path
from recordings.errors import RecordingFormatError
from recordings.text import read_text_file

__all__ = ["TRUTH_COLUMNS", "TruthRow", "read_pursuit_truth", "write_pursuit_truth"]

TRUTH_COLUMNS = (
    "frame", "t_s", "drone_x_m", "drone_y_m", "drone_z_m", "drone_qw", "drone_qx", "drone_qy",
    "drone_qz", "target_x_m", "target_y_m", "target_z_m", "target_vx_mps", "target_vy_mps",
    "target_vz_mps", "target_rx_m", "target_ry_m", "target_rz_m", "box_x", "box_y", "box_w",
    "box_h", "visible_fraction", "in_view")


@dataclass(frozen=True, eq=False)
class TruthRow:
    """One row of the truth file."""

    frame: int
    t_s: float
    world_from_drone: Pose
    target_world_m: NDArray[np.float64]
    target_velocity_world_mps: NDArray[np.float64]
    target_drone_m: NDArray[np.float64]
    box: BoundingBox | None
    visible_fraction: float
    in_view: bool


def write_pursuit_truth(path: str | os.PathLike[str], rows: Sequence[TruthRow]) -> Path:
    """Write truth rows (atomically)."""
    with atomic_path(path) as tmp:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(TRUTH_COLUMNS)
            for r in rows:
                q = r.world_from_drone.quaternion_wxyz
                box = ["", "", "", ""] if r.box is None else [
                    f"{v:.3f}" for v in (r.box.x, r.box.y, r.box.w, r.box.h)]
                w.writerow([r.frame, f"{r.t_s:.6f}",
                            *(f"{v:.6f}" for v in r.world_from_drone.translation),
                            *(f"{v:.9f}" for v in q),
                            *(f"{v:.6f}" for v in r.target_world_m),
                            *(f"{v:.6f}" for v in r.target_velocity_world_mps),
                            *(f"{v:.6f}" for v in r.target_drone_m),
                            *box, f"{r.visible_fraction:.4f}", int(r.in_view)])
    return Path(path)


def read_pursuit_truth(path: str | os.PathLike[str]) -> list[TruthRow]:
    """Read a truth file; errors name the line and column."""
    path = Path(path)
    fh = io.StringIO(read_text_file(path, f"a truth CSV ({','.join(TRUTH_COLUMNS)})"),
                     newline="")
    rows: list[TruthRow] = []
    with fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != TRUTH_COLUMNS:
            raise RecordingFormatError(f"{path}:1: header must be {','.join(TRUTH_COLUMNS)}")
        for lineno, row in enumerate(reader, start=2):
            if not row:
                continue
            if len(row) != len(TRUTH_COLUMNS):
                raise RecordingFormatError(f"{path}:{lineno}: expected {len(TRUTH_COLUMNS)} "
                                           f"fields, got {len(row)}")
            vals: dict[str, float | None] = {}
            for col, cell in zip(TRUTH_COLUMNS, row):
                if cell == "" and col.startswith("box_"):
                    vals[col] = None
                    continue
                try:
                    v = float(cell)
                except ValueError:
                    raise RecordingFormatError(f"{path}:{lineno}: column {col}: {cell!r} is not "
                                               "a number") from None
                if not math.isfinite(v):
                    raise RecordingFormatError(f"{path}:{lineno}: column {col} is NaN or "
                                               "infinite")
                vals[col] = v
            try:
                pose = Pose.from_quaternion_wxyz(
                    [vals["drone_qw"], vals["drone_qx"], vals["drone_qy"], vals["drone_qz"]],
                    [vals["drone_x_m"], vals["drone_y_m"], vals["drone_z_m"]])
                box = None if vals["box_x"] is None else BoundingBox(
                    vals["box_x"], vals["box_y"], vals["box_w"], vals["box_h"])  # type: ignore
            except ValidationError as exc:
                raise RecordingFormatError(f"{path}:{lineno}: {exc}") from None
            rows.append(TruthRow(
                int(vals["frame"]), float(vals["t_s"]), pose,  # type: ignore[arg-type]
                np.array([vals["target_x_m"], vals["target_y_m"], vals["target_z_m"]]),
                np.array([vals["target_vx_mps"], vals["target_vy_mps"], vals["target_vz_mps"]]),
                np.array([vals["target_rx_m"], vals["target_ry_m"], vals["target_rz_m"]]),
                box, float(vals["visible_fraction"]), bool(vals["in_view"])))  # type: ignore
    if not rows:
        raise RecordingFormatError(f"{path}: contains no rows")
    return rows
