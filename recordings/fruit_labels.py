"""Fruit labels in the forms counting data sets come in: one instance per labelled fruit.

:class:`FruitLabelSource` reads a label file, or a folder of per-image label files matched to
the images by file stem (``img_001.jpg`` -> ``img_001.txt`` / ``.csv`` / ``.json`` / ``.xml`` /
mask image), and gives each image's :class:`ImageFruitLabels`. Formats (``format="auto"`` tells
them apart by the file names and their first line):

``yolo``
    Folder of ``<stem>.txt``; one line per fruit, ``class xc yc w h`` normalised to [0, 1]
    (YOLO detection) or ``class x1 y1 x2 y2 ...`` (YOLO segmentation polygons).
``via``
    VGG Image Annotator JSON (project file or region export) or CSV export; ``polygon``,
    ``circle``, ``ellipse``, ``rect`` and ``point`` regions.
``coco``
    COCO instances JSON (``images``, ``annotations`` with ``bbox`` and, when present, polygon
    ``segmentation``); images matched by the file name of ``file_name``.
``voc``
    Folder of Pascal VOC XML files (``<object><name>``, ``<bndbox>``).
``acfr-circles``
    Per-image CSV ``#item,c-x,c-y,radius,label`` (ACFR multi-fruit 2016, apples).
``acfr-boxes``
    Per-image CSV ``#item,x,y,dx,dy,label``, ``x, y`` the top-left corner (ACFR mangoes).
``points``
    Per-image CSV with ``x`` and ``y`` columns, or one CSV with ``image``, ``x``, ``y``.
``polygons-json``
    Per-image JSON ``{"image": ..., "polygons": [{"x": [...], "y": [...]}, ...]}``, one polygon
    per fruit.
``masks``
    Folder of mask images named after the images (as :mod:`recordings.image_masks`): an
    instance-id image (16-bit, or 8-bit with values 1..k, each id one fruit) or a binary mask
    whose 8-connected components are taken as the fruit (fruit that touch merge into one: an
    approximate count, said by :attr:`ImageFruitLabels.approximate_count`).

Boxes and points do not outline a fruit: rasterised (:meth:`ImageFruitLabels.instance_ids`), a
box becomes the ellipse inscribed in it and a point a disc of ``point_radius_px``; both are weak
pixel labels (:attr:`ImageFruitLabels.weak`). The count and the centres are exact in every
format. An image with no label file is an error naming it, unless ``allow_unlabelled`` takes it
as an image without fruit (YOLO's convention for background images).
"""

from __future__ import annotations

import csv
import io
import json
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from recordings.errors import RecordingFormatError
from recordings.image_masks import (
    IMAGE_SUFFIXES,
    SkippedImage,
    _mask_file,
    read_image,
    read_mask_image,
    via_regions,
)
from recordings.text import read_text_file

__all__ = ["FORMATS", "FruitInstance", "FruitLabelSource", "ImageFruitLabels",
           "read_labelled_images"]

FORMATS = ("auto", "yolo", "via", "coco", "voc", "acfr-circles", "acfr-boxes", "points",
           "polygons-json", "masks")
#: a coordinate beyond this is a damaged file
_MAX_COORD = 1e6
_KINDS = ("polygon", "circle", "ellipse", "box", "point", "mask")


@dataclass(frozen=True, eq=False)
class FruitInstance:
    """One labelled fruit.

    Attributes
    ----------
    kind : {"polygon", "circle", "ellipse", "box", "point", "mask"}
    centre_xy : (float, float)
        Pixel position of the fruit (the polygon's or mask's centroid, the circle's, ellipse's or
        box's centre, the point).
    size_px : float
        Longest extent in pixels (polygon or box side, circle or ellipse diameter, mask
        component extent); NaN for a point.
    geometry : ndarray
        polygon: (N, 2) vertices; circle: (cx, cy, r); ellipse: (cx, cy, rx, ry, angle_deg);
        box: (x0, y0, x1, y1); point: (x, y); mask: (M, 2) pixel coordinates (x, y).
    label : str
        The class as the file names it ("" when it has none).
    """

    kind: str
    centre_xy: tuple[float, float]
    size_px: float
    geometry: NDArray[np.float64]
    label: str = ""

    def draw(self, canvas: NDArray, value: int, point_radius_px: float) -> None:
        """Paint the instance into ``canvas`` (H, W) with ``value``.

        A box is drawn as its inscribed ellipse, a point as a disc of ``point_radius_px``.
        """
        g = self.geometry
        if self.kind == "polygon":
            cv2.fillPoly(canvas, [np.round(g).astype(np.int32)], int(value))
        elif self.kind == "circle":
            cv2.circle(canvas, (round(g[0]), round(g[1])), max(0, round(g[2])), int(value), -1)
        elif self.kind in ("ellipse", "box"):
            if self.kind == "box":
                cx, cy = (g[0] + g[2]) / 2, (g[1] + g[3]) / 2
                rx, ry, ang = (g[2] - g[0]) / 2, (g[3] - g[1]) / 2, 0.0
            else:
                cx, cy, rx, ry, ang = g
            cv2.ellipse(canvas, (round(cx), round(cy)), (max(0, round(rx)), max(0, round(ry))),
                        float(ang), 0, 360, int(value), -1)
        elif self.kind == "point":
            cv2.circle(canvas, (round(g[0]), round(g[1])), max(1, round(point_radius_px)),
                       int(value), -1)
        else:
            xy = g.astype(np.int64)
            inside = (xy[:, 0] >= 0) & (xy[:, 1] >= 0) & (xy[:, 0] < canvas.shape[1]) & \
                (xy[:, 1] < canvas.shape[0])
            canvas[xy[inside, 1], xy[inside, 0]] = value


@dataclass(frozen=True, eq=False)
class ImageFruitLabels:
    """The labelled fruit of one image.

    Attributes
    ----------
    image : str
        The image's file name.
    instances : tuple of FruitInstance
    source : Path
        The label file (or mask image) read.
    format : str
        One of :data:`FORMATS` (never "auto").
    approximate_count : bool
        True when the count comes from the connected components of a binary mask.
    """

    image: str
    instances: tuple[FruitInstance, ...]
    source: Path
    format: str
    approximate_count: bool = False

    @property
    def count(self) -> int:
        """Number of labelled fruit."""
        return len(self.instances)

    @property
    def weak(self) -> bool:
        """Whether some fruit are boxes or points (pixel labels drawn, not outlined)."""
        return any(f.kind in ("box", "point") for f in self.instances)

    def centres(self) -> NDArray[np.float64]:
        """(N, 2) fruit centres ``(x, y)``."""
        return np.array([f.centre_xy for f in self.instances], float).reshape(-1, 2)

    def median_size_px(self) -> float:
        """Median longest extent of the fruit (NaN when none has a size)."""
        s = [f.size_px for f in self.instances if np.isfinite(f.size_px)]
        return float(np.median(s)) if s else float("nan")

    def instance_ids(self, shape: tuple[int, int], point_radius_px: float = 10.0
                     ) -> NDArray[np.int32]:
        """(H, W) int32 image: 0 no fruit, k the k-th instance (1-based).

        Larger fruit are drawn first, so a small fruit in front of a larger one keeps its
        pixels; a fruit wholly covered by others keeps none.
        """
        ids = np.zeros(shape, np.int32)
        sizes = [f.size_px if np.isfinite(f.size_px) else 2 * point_radius_px
                 for f in self.instances]
        for k in sorted(range(len(self.instances)), key=lambda i: -sizes[i]):
            self.instances[k].draw(ids, k + 1, point_radius_px)
        return ids


# --------------------------------------------------------------------------------------------
# instances from numbers, checked
# --------------------------------------------------------------------------------------------


def _num(v: object, where: str, what: str) -> float:
    if isinstance(v, str):
        try:
            v = float(v)
        except ValueError:
            raise RecordingFormatError(f"{where}: {what}: expected a number, got {v!r}") \
                from None
    if isinstance(v, bool) or not isinstance(v, int | float) or not abs(v) <= _MAX_COORD:
        raise RecordingFormatError(f"{where}: {what}: expected a pixel coordinate (a finite "
                                   f"number within +-{_MAX_COORD:g}), got {v!r}")
    return float(v)


def _polygon(xs: object, ys: object, where: str, label: str = "") -> FruitInstance:
    if not isinstance(xs, list) or not isinstance(ys, list) or len(xs) != len(ys) or \
            len(xs) < 3:
        raise RecordingFormatError(f"{where}: polygon: expected x and y lists of equal length "
                                   "(3 points or more)")
    p = np.array([[_num(x, where, "polygon x"), _num(y, where, "polygon y")]
                  for x, y in zip(xs, ys)], float)
    m = cv2.moments(p.astype(np.float32))
    c = (m["m10"] / m["m00"], m["m01"] / m["m00"]) if abs(m["m00"]) > 1e-9 else \
        tuple(p.mean(axis=0))
    return FruitInstance("polygon", (float(c[0]), float(c[1])), float(np.ptp(p, axis=0).max()),
                         p, label)


def _circle(cx: float, cy: float, r: float, where: str, label: str = "") -> FruitInstance:
    if not r > 0:
        raise RecordingFormatError(f"{where}: circle radius: expected > 0, got {r}")
    return FruitInstance("circle", (cx, cy), 2 * r, np.array([cx, cy, r]), label)


def _box(x0: float, y0: float, x1: float, y1: float, where: str, label: str = ""
         ) -> FruitInstance:
    if not (x1 > x0 and y1 > y0):
        raise RecordingFormatError(f"{where}: box: expected a positive width and height, got "
                                   f"({x0:g}, {y0:g}) to ({x1:g}, {y1:g})")
    return FruitInstance("box", ((x0 + x1) / 2, (y0 + y1) / 2), max(x1 - x0, y1 - y0),
                         np.array([x0, y0, x1, y1]), label)


def _point(x: float, y: float, label: str = "") -> FruitInstance:
    return FruitInstance("point", (x, y), float("nan"), np.array([x, y]), label)


def _via_instance(s: dict, where: str) -> FruitInstance:
    kind = s.get("name")
    try:
        if kind in ("polygon", "polyline"):
            return _polygon(s["all_points_x"], s["all_points_y"], where)
        if kind == "rect":
            x, y, w, h = (_num(s[k], where, f"rect {k}") for k in ("x", "y", "width", "height"))
            return _box(x, y, x + w, y + h, where)
        if kind == "circle":
            return _circle(*(_num(s[k], where, f"circle {k}") for k in ("cx", "cy", "r")), where)
        if kind == "ellipse":
            cx, cy, rx, ry = (_num(s[k], where, f"ellipse {k}") for k in ("cx", "cy", "rx", "ry"))
            ang = float(np.degrees(_num(s.get("theta", 0.0), where, "ellipse theta")))
            if not (rx > 0 and ry > 0):
                raise RecordingFormatError(f"{where}: ellipse: expected rx, ry > 0")
            return FruitInstance("ellipse", (cx, cy), 2 * max(rx, ry),
                                 np.array([cx, cy, rx, ry, ang]))
        if kind == "point":
            return _point(_num(s["cx"], where, "point cx"), _num(s["cy"], where, "point cy"))
    except KeyError as exc:
        raise RecordingFormatError(f"{where}: VIA {kind} region lacks {exc}") from None
    raise RecordingFormatError(f"{where}: unsupported VIA region shape {kind!r} (expected "
                               "polygon, rect, circle, ellipse or point)")


# --------------------------------------------------------------------------------------------
# per-image files
# --------------------------------------------------------------------------------------------


def _csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    text = read_text_file(path, "a label CSV file")
    rows = [r for r in csv.reader(io.StringIO(text)) if r and any(c.strip() for c in r)]
    if not rows:
        return [], []
    head = [c.strip().lstrip("#").strip().lower() for c in rows[0]]
    return head, rows[1:]


def _sniff_csv(path: Path) -> str:
    head, _ = _csv_rows(path)
    if head[:4] == ["item", "c-x", "c-y", "radius"]:
        return "acfr-circles"
    if head[:5] == ["item", "x", "y", "dx", "dy"]:
        return "acfr-boxes"
    if "region_shape_attributes" in head:
        return "via"
    if "x" in head and "y" in head:
        return "points"
    raise RecordingFormatError(f"{path}: unknown label CSV (header {','.join(head)!r}; expected "
                               "'#item,c-x,c-y,radius,label', '#item,x,y,dx,dy,label', a VIA CSV "
                               "export or x,y columns)")


def _acfr(path: Path, kind: str, labels: set[str] | None) -> list[FruitInstance]:
    head, rows = _csv_rows(path)
    n_cols = 5 if kind == "acfr-circles" else 6
    out = []
    for n, r in enumerate(rows, 2):
        where = f"{path}: line {n}"
        if len(r) < n_cols - 1:
            raise RecordingFormatError(f"{where}: expected {n_cols} columns "
                                       f"({','.join(head)}), got {len(r)}")
        label = r[n_cols - 1].strip() if len(r) >= n_cols else ""
        if labels is not None and label not in labels:
            continue
        if kind == "acfr-circles":
            cx, cy, rad = (_num(v, where, k) for v, k in zip(r[1:4], ("c-x", "c-y", "radius")))
            out.append(_circle(cx, cy, rad, where, label))
        else:
            x, y, dx, dy = (_num(v, where, k) for v, k in zip(r[1:5], ("x", "y", "dx", "dy")))
            out.append(_box(x, y, x + dx, y + dy, where, label))
    return out


def _points(path: Path, image: str | None) -> list[FruitInstance]:
    head, rows = _csv_rows(path)
    ix, iy = head.index("x"), head.index("y")
    ii = head.index("image") if "image" in head else None
    il = head.index("label") if "label" in head else None
    out = []
    for n, r in enumerate(rows, 2):
        if ii is not None and image is not None and r[ii].strip() != image:
            continue
        where = f"{path}: line {n}"
        if len(r) <= max(ix, iy):
            raise RecordingFormatError(f"{where}: expected the columns {','.join(head)}")
        label = r[il].strip() if il is not None and il < len(r) else ""
        out.append(_point(_num(r[ix], where, "x"), _num(r[iy], where, "y"), label))
    return out


def _yolo(path: Path, shape: tuple[int, int], labels: set[str] | None) -> list[FruitInstance]:
    h, w = shape
    out = []
    for n, line in enumerate(read_text_file(path, "a YOLO label file").splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        where = f"{path}: line {n}"
        if len(parts) < 5 or (len(parts) > 5 and len(parts) % 2 == 0):
            raise RecordingFormatError(f"{where}: expected 'class xc yc w h' or 'class x1 y1 x2 "
                                       f"y2 ...' (normalised), got {line.strip()!r}")
        vals = [_num(v, where, "coordinate") for v in parts[1:]]
        if not all(-0.01 <= v <= 1.01 for v in vals):
            raise RecordingFormatError(f"{where}: YOLO coordinates must be normalised to [0, 1] "
                                       f"(divided by the image size), got {line.strip()!r}")
        if labels is not None and parts[0] not in labels:
            continue
        if len(parts) == 5:
            xc, yc, bw, bh = vals
            out.append(_box((xc - bw / 2) * w, (yc - bh / 2) * h, (xc + bw / 2) * w,
                            (yc + bh / 2) * h, where, parts[0]))
        else:
            out.append(_polygon([v * w for v in vals[0::2]], [v * h for v in vals[1::2]], where,
                                parts[0]))
    return out


def _voc(path: Path, labels: set[str] | None) -> list[FruitInstance]:
    try:
        root = ET.fromstring(read_text_file(path, "a Pascal VOC XML file"))
    except ET.ParseError as exc:
        raise RecordingFormatError(f"{path}: not an XML file ({exc})") from None
    out = []
    for i, obj in enumerate(root.iter("object")):
        where = f"{path}: object {i}"
        name = (obj.findtext("name") or "").strip()
        if labels is not None and name not in labels:
            continue
        box = obj.find("bndbox")
        if box is None:
            raise RecordingFormatError(f"{where}: no <bndbox>")
        x0, y0, x1, y1 = (_num((box.findtext(k) or "").strip(), where, k)
                          for k in ("xmin", "ymin", "xmax", "ymax"))
        out.append(_box(x0, y0, x1, y1, where, name))
    return out


def _polygons_json(path: Path) -> list[FruitInstance]:
    try:
        d = json.loads(read_text_file(path, "a polygon label file (JSON)"))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise RecordingFormatError(f"{path}: not JSON ({exc})") from None
    polys = d.get("polygons") if isinstance(d, dict) else None
    if not isinstance(polys, list):
        raise RecordingFormatError(f"{path}: expected an object with 'polygons': a list of "
                                   "{'x': [...], 'y': [...]}")
    out = []
    for i, p in enumerate(polys):
        where = f"{path}: polygon {i}"
        if not isinstance(p, dict):
            raise RecordingFormatError(f"{where}: expected {{'x': [...], 'y': [...]}}")
        out.append(_polygon(p.get("x", p.get("all_points_x")), p.get("y", p.get("all_points_y")),
                            where))
    return out


def _mask_instances(path: Path, shape: tuple[int, int]) -> tuple[list[FruitInstance], bool]:
    m = read_mask_image(path, shape)
    if m.ndim == 3:
        m = m.reshape(shape[0], shape[1], -1).max(axis=2)
    values = np.unique(m)
    values = values[values != 0]
    # an instance-id image: 16-bit, or 8-bit with ids 1..k (a binary mask has one value)
    # (never a JPEG: its compression noise spreads a binary mask over many values)
    lossless = path.suffix.lower() in (".png", ".tif", ".tiff", ".bmp")
    instance = lossless and (m.dtype == np.uint16 or (len(values) > 1 and
                                                       values.max() == len(values)))
    if instance:
        labels = np.zeros(shape, np.int32)
        for k, v in enumerate(values, 1):
            labels[m == v] = k
        n = len(values)
    else:
        n, labels = cv2.connectedComponents((m > 0).astype(np.uint8), connectivity=8)
        n -= 1
    out = []
    for k in range(1, n + 1):
        ys, xs = np.nonzero(labels == k)
        if xs.size == 0:
            continue
        xy = np.stack([xs, ys], 1).astype(float)
        size = float(max(np.ptp(xs), np.ptp(ys)) + 1)
        out.append(FruitInstance("mask", (float(xs.mean()), float(ys.mean())), size, xy))
    return out, not instance


# --------------------------------------------------------------------------------------------
# whole-set files
# --------------------------------------------------------------------------------------------


def _coco(path: Path, labels: set[str] | None) -> dict[str, list[FruitInstance]]:
    try:
        d = json.loads(read_text_file(path, "a COCO annotation file (JSON)"))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise RecordingFormatError(f"{path}: not JSON ({exc})") from None
    try:
        names = {im["id"]: Path(str(im["file_name"])).name for im in d["images"]}
        cats = {c["id"]: str(c.get("name", c["id"])) for c in d.get("categories", [])}
        anns = d["annotations"]
    except (KeyError, TypeError) as exc:
        raise RecordingFormatError(f"{path}: not a COCO instances file (expected 'images' with "
                                   f"id and file_name, and 'annotations'; {exc!r})") from None
    out: dict[str, list[FruitInstance]] = {n: [] for n in names.values()}
    for i, a in enumerate(anns):
        where = f"{path}: annotation {i}"
        image_id = a.get("image_id") if isinstance(a, dict) else None
        if not isinstance(image_id, int | str) or image_id not in names:
            raise RecordingFormatError(f"{where}: image_id names no image of 'images'")
        cat = a.get("category_id", "")
        if not isinstance(cat, int | str):
            raise RecordingFormatError(f"{where}: category_id: expected a number or name, got "
                                       f"{cat!r}")
        label = cats.get(cat, str(cat))
        if labels is not None and label not in labels and str(cat) not in labels:
            continue
        seg = a.get("segmentation")
        polys = [p for p in seg if isinstance(p, list) and len(p) >= 6] \
            if isinstance(seg, list) else []
        if polys:
            poly = max(polys, key=len)
            inst = _polygon(poly[0::2], poly[1::2], where, label)
        else:
            bb = a.get("bbox")
            if not isinstance(bb, list) or len(bb) != 4:
                raise RecordingFormatError(f"{where}: expected 'bbox': [x, y, w, h] or a "
                                           "polygon 'segmentation'")
            x, y, w, h = (_num(v, where, "bbox") for v in bb)
            inst = _box(x, y, x + w, y + h, where, label)
        out[names[image_id]].append(inst)
    return out


def _sniff_json(path: Path) -> str:
    try:
        d = json.loads(read_text_file(path, "a label file (JSON)"))
    except (json.JSONDecodeError, RecursionError) as exc:
        raise RecordingFormatError(f"{path}: not JSON ({exc})") from None
    if isinstance(d, dict) and "images" in d and "annotations" in d:
        return "coco"
    if isinstance(d, dict) and "polygons" in d:
        return "polygons-json"
    return "via"


_PER_IMAGE = {"yolo": (".txt",), "voc": (".xml",), "acfr-circles": (".csv",),
              "acfr-boxes": (".csv",), "points": (".csv",), "polygons-json": (".json",)}


class FruitLabelSource:
    """The fruit labels of images, from one file or a folder of per-image files.

    Parameters
    ----------
    path : path
        A label file (COCO JSON, VIA JSON or CSV, a points CSV with an ``image`` column) or a
        folder of per-image files matched by stem (module docstring).
    format : str
        One of :data:`FORMATS`; "auto" tells them apart.
    labels : iterable of str, optional
        Keep only fruit of these classes (YOLO class ids, COCO category names or ids, VOC
        names, the ACFR label column); default all.
    allow_unlabelled : bool
        An image with no label file has no fruit (default: an error naming it).
    """

    def __init__(self, path: str | os.PathLike[str], format: str = "auto",  # noqa: A002
                 labels: Iterable[str | int] | None = None, allow_unlabelled: bool = False
                 ) -> None:
        if format not in FORMATS:
            raise RecordingFormatError(f"label format {format!r}: expected one of "
                                       f"{', '.join(FORMATS)}")
        self.path = Path(path)
        self.labels = None if labels is None else {str(v) for v in labels}
        self.allow_unlabelled = allow_unlabelled
        self._whole: dict[str, list[FruitInstance]] | None = None
        if self.path.is_file():
            fmt = format
            if fmt == "auto":
                suf = self.path.suffix.lower()
                fmt = _sniff_json(self.path) if suf == ".json" else \
                    _sniff_csv(self.path) if suf == ".csv" else ""
            if fmt == "coco":
                self._whole = _coco(self.path, self.labels)
            elif fmt == "via":
                regions = via_regions(self.path)
                self._whole = {name: [_via_instance(s, f"{self.path} ({name}), region {i}")
                                      for i, s in enumerate(shapes)]
                               for name, shapes in regions.items()}
            elif fmt != "points":
                raise RecordingFormatError(f"{self.path}: a single label file must be COCO JSON, "
                                           "VIA JSON/CSV or a points CSV with an image column; "
                                           f"per-image {fmt or 'label'} files go in a folder")
            self.format = fmt
        elif self.path.is_dir():
            self.format = self._sniff_folder() if format == "auto" else format
            if self.format in ("coco", "via"):
                raise RecordingFormatError(f"{self.path}: {self.format} labels are one file; "
                                           "name the file, not its folder")
        else:
            raise RecordingFormatError(f"{self.path}: no such label file or folder")

    def _sniff_folder(self) -> str:
        files = sorted(p for p in self.path.iterdir() if p.is_file())
        by_suffix = {p.suffix.lower() for p in files}
        if ".txt" in by_suffix:
            return "yolo"
        if ".xml" in by_suffix:
            return "voc"
        if ".csv" in by_suffix:
            return _sniff_csv(next(p for p in files if p.suffix.lower() == ".csv"))
        if ".json" in by_suffix:
            return "polygons-json"
        if by_suffix & set(IMAGE_SUFFIXES):
            return "masks"
        raise RecordingFormatError(f"{self.path}: no label files (.txt YOLO, .xml VOC, .csv, "
                                   ".json or mask images)")

    def _file_for(self, stem: str) -> Path | None:
        if self.format == "masks":
            return _mask_file(self.path, stem)
        for suf in _PER_IMAGE[self.format]:
            p = self.path / f"{stem}{suf}"
            if p.is_file():
                return p
        return None

    def for_image(self, image: str | os.PathLike[str], shape: tuple[int, int]
                  ) -> ImageFruitLabels:
        """The labels of the image file ``image`` whose size is ``shape`` (H, W)."""
        f = Path(image)
        approx = False
        if self._whole is not None:
            if f.name not in self._whole:
                if not self.allow_unlabelled:
                    raise RecordingFormatError(f"{self.path}: no labels for image {f.name}")
                return ImageFruitLabels(f.name, (), self.path, self.format)
            inst, src = self._whole[f.name], self.path
        elif self.path.is_file():  # one points CSV with an image column
            inst, src = _points(self.path, f.name), self.path
        else:
            src = self._file_for(f.stem)
            if src is None:
                if not self.allow_unlabelled:
                    want = "[_mask|_L|...].png" if self.format == "masks" else \
                        "/".join(_PER_IMAGE[self.format])
                    raise RecordingFormatError(f"{f}: no label file in {self.path} (looked for "
                                               f"{f.stem}{want})")
                return ImageFruitLabels(f.name, (), self.path, self.format)
            if self.format == "yolo":
                inst = _yolo(src, shape, self.labels)
            elif self.format == "voc":
                inst = _voc(src, self.labels)
            elif self.format in ("acfr-circles", "acfr-boxes"):
                inst = _acfr(src, self.format, self.labels)
            elif self.format == "points":
                inst = _points(src, None)
            elif self.format == "polygons-json":
                inst = _polygons_json(src)
            else:
                inst, approx = _mask_instances(src, shape)
        h, w = shape
        for fi in inst:
            x, y = fi.centre_xy
            if not (-0.5 * w <= x <= 1.5 * w and -0.5 * h <= y <= 1.5 * h):
                raise RecordingFormatError(f"{src}: a fruit at ({x:.0f}, {y:.0f}) lies far "
                                           f"outside the {w}x{h} image {f.name} (labels of "
                                           "another image, or another image size?)")
        return ImageFruitLabels(f.name, tuple(inst), src, self.format, approx)


def read_labelled_images(files: Sequence[Path], source: FruitLabelSource, *,
                         skipped: list[SkippedImage] | None = None
                         ) -> Iterator[tuple[Path, NDArray[np.uint8], ImageFruitLabels]]:
    """Yield each image file (read as RGB) with its labels from ``source``.

    A bad image or label file raises :class:`RecordingFormatError` naming it, unless a
    ``skipped`` list is given: then it is appended there (file and reason) and the next image
    follows (as :func:`recordings.image_masks.read_image_masks`).
    """
    for f in files:
        try:
            rgb = read_image(f, colour=True)
            lab = source.for_image(f, rgb.shape[:2])
        except RecordingFormatError as exc:
            if skipped is None:
                raise
            skipped.append(SkippedImage(f, str(exc)))
            continue
        yield f, rgb, lab
