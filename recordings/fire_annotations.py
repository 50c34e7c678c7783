"""Per-frame fire regions of a clip: VIA polygon CSV files and OpenCV FileStorage box files.

- VIA CSV (VGG Image Annotator export, as the region-based annotation of the VisiFire clips by
  Wahyono et al. 2022): one row per region, ``filename`` naming the frame as ``..._Frame_KKK.jpg``
  with ``KKK`` the 1-based frame index; ``region_shape_attributes`` a JSON polygon
  (``all_points_x``, ``all_points_y``) or rectangle (``x, y, width, height``); a row with
  ``region_count`` 0 is a frame annotated as showing no fire.
- OpenCV FileStorage XML (the FURG fire dataset): ``<frames><_><frameNumber>k</frameNumber>
  <annotations><_>x y w h</_>...`` with 0-based ``k``.

:func:`read_fire_annotations` returns, for every annotated frame (0-based index), the truth
mask drawn at the size asked for (coordinates scaled from the clip's own size).
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from recordings.errors import RecordingFormatError
from recordings.text import read_text_file

__all__ = ["read_fire_annotations"]

_FRAME = re.compile(r"_Frame_(\d+)\.\w+$", re.IGNORECASE)
#: a coordinate beyond this is a damaged file
_MAX_COORD = 1e6


def _scaled(points: list[tuple[float, float]], sx: float, sy: float) -> NDArray[np.int32]:
    return np.array([[round(x * sx), round(y * sy)] for x, y in points], np.int32)


def _number(v: object, where: str, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not abs(v) <= _MAX_COORD:
        raise RecordingFormatError(f"{where}: {key}: expected a pixel coordinate, got {v!r}")
    return float(v)


def _via_regions(text: str, path: Path) -> dict[int, list[list[tuple[float, float]]]]:
    rows = list(csv.DictReader(io.StringIO(text)))
    need = {"filename", "region_count", "region_shape_attributes"}
    if not rows or not need <= set(rows[0]):
        raise RecordingFormatError(f"{path}: expected a VIA CSV export with the columns "
                                   f"{', '.join(sorted(need))}")
    out: dict[int, list[list[tuple[float, float]]]] = {}
    for n, row in enumerate(rows, 2):
        where = f"{path}: line {n}"
        m = _FRAME.search(row["filename"] or "")
        if m is None or int(m.group(1)) < 1:
            raise RecordingFormatError(f"{where}: filename: expected ..._Frame_KKK.jpg with a "
                                       f"1-based frame number, got {row['filename']!r}")
        frame = int(m.group(1)) - 1
        regions = out.setdefault(frame, [])
        if (row["region_count"] or "0").strip() == "0":
            continue
        try:
            shape = json.loads(row["region_shape_attributes"] or "{}")
        except json.JSONDecodeError as exc:
            raise RecordingFormatError(f"{where}: region_shape_attributes: not JSON "
                                       f"({exc.msg})") from None
        kind = shape.get("name") if isinstance(shape, dict) else None
        if kind == "polygon":
            xs, ys = shape.get("all_points_x"), shape.get("all_points_y")
            if not isinstance(xs, list) or not isinstance(ys, list) or len(xs) != len(ys) \
                    or not xs:
                raise RecordingFormatError(f"{where}: polygon: all_points_x and all_points_y "
                                           "must be lists of equal length")
            regions.append([(_number(x, where, "all_points_x"), _number(y, where,
                                                                        "all_points_y"))
                            for x, y in zip(xs, ys)])
        elif kind == "rect":
            x, y, w, h = (_number(shape.get(k), where, k) for k in ("x", "y", "width", "height"))
            regions.append([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])
        else:
            raise RecordingFormatError(f"{where}: region_shape_attributes: expected a polygon "
                                       f"or rect region, got {kind!r}")
    return out


def _opencv_boxes(text: str, path: Path) -> dict[int, list[list[tuple[float, float]]]]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RecordingFormatError(f"{path}: not an XML file ({exc})") from None
    frames = root.find("frames")
    if frames is None:
        raise RecordingFormatError(f"{path}: expected an OpenCV FileStorage file with "
                                   "<frames> of <frameNumber> and <annotations>")
    out: dict[int, list[list[tuple[float, float]]]] = {}
    for i, item in enumerate(frames.findall("_")):
        where = f"{path}: frames entry {i}"
        num = item.findtext("frameNumber")
        try:
            frame = int((num or "").strip())
        except ValueError:
            raise RecordingFormatError(f"{where}: frameNumber: expected a 0-based frame index, "
                                       f"got {num!r}") from None
        regions = out.setdefault(frame, [])
        for box in item.findall("annotations/_"):
            parts = (box.text or "").split()
            try:
                x, y, w, h = (float(v) for v in parts)
            except ValueError:
                raise RecordingFormatError(f"{where}: annotation: expected 'x y w h', got "
                                           f"{box.text!r}") from None
            regions.append([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])
    return out


def read_fire_annotations(path: str | os.PathLike[str], clip_size: tuple[int, int],
                          out_size: tuple[int, int]) -> dict[int, NDArray[np.bool_]]:
    """Truth masks per annotated frame (0-based), drawn at ``out_size`` (width, height).

    ``clip_size`` is the clip's own (width, height), in which the file's coordinates are.

    Raises
    ------
    RecordingFormatError
        An unknown file kind (``.csv`` VIA export or ``.xml`` OpenCV FileStorage), or a row or
        entry not in the form above (the message names the line or entry).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".xml"):
        raise RecordingFormatError(f"{path}: expected a VIA CSV export (.csv) or an OpenCV "
                                   "FileStorage box file (.xml)")
    text = read_text_file(path, "fire annotations (VIA CSV or OpenCV FileStorage XML)")
    regions = _via_regions(text, path) if suffix == ".csv" else _opencv_boxes(text, path)
    sx, sy = out_size[0] / clip_size[0], out_size[1] / clip_size[1]
    out: dict[int, NDArray[np.bool_]] = {}
    for frame, polys in regions.items():
        m = np.zeros((out_size[1], out_size[0]), np.uint8)
        if polys:
            cv2.fillPoly(m, [_scaled(p, sx, sy) for p in polys], 1)
        out[frame] = m.astype(bool)
    return out
