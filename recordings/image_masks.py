"""Image + mask folders, the form segmentation data sets come in.

- Images: every ``.png``, ``.jpg``, ``.jpeg``, ``.bmp`` or ``.tif(f)`` file of a folder (sorted
  by name), read as RGB.
- Masks: either a folder of mask images matched to the images by file stem (``img_001.jpg`` ->
  ``img_001.png``, also ``img_001_mask.png`` / ``img_001_L.png``), where a pixel is foreground
  when any channel is non-zero (or equals ``color`` when given, as in label images that code
  classes by colour); or a VIA annotation file (VGG Image Annotator JSON, ``polygon``, ``rect``,
  ``circle`` and ``ellipse`` regions; or its CSV export) that names the images.

Masks must have the image's size; an image without a mask is an error naming it.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from recordings.errors import RecordingFormatError
from recordings.text import read_text_file

__all__ = ["IMAGE_SUFFIXES", "LabeledImage", "MaskSource", "SkippedImage", "image_files",
           "jpeg_quality", "list_images", "read_image", "read_image_masks", "read_mask_for",
           "read_mask_image", "via_regions",
           "write_mask_png"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_MASK_SUFFIXES = ("", "_mask", "_L", "-mask", "_gt")


@dataclass(frozen=True)
class SkippedImage:
    """An image a command skipped (``--skip-bad``) and why."""

    path: Path
    reason: str

    def as_dict(self) -> dict[str, str]:
        """The JSON form written into a command's summary."""
        return {"image": str(self.path), "reason": self.reason}


@dataclass(frozen=True, eq=False)
class LabeledImage:
    """An image (H, W, 3) uint8 RGB, its foreground mask (H, W) bool and where it came from."""

    name: str
    rgb: NDArray[np.uint8]
    mask: NDArray[np.bool_]
    path: Path


def list_images(folder: str | os.PathLike[str]) -> list[Path]:
    """The image files of a folder, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise RecordingFormatError(f"{folder}: no such image folder")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise RecordingFormatError(f"{folder}: no image files ({', '.join(IMAGE_SUFFIXES)})")
    return files


def image_files(items: Sequence[str | os.PathLike[str]]) -> list[Path]:
    """Image files named on a command line: files as given, folders expanded by name order."""
    files: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            files += list_images(p)
        elif p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES:
            files.append(p)
        else:
            raise RecordingFormatError(f"{p}: not an image file or folder")
    return files


_JPEG_START, _JPEG_END = b"\xff\xd8", b"\xff\xd9"
_PNG_START, _PNG_END = b"\x89PNG\r\n\x1a\n", b"IEND\xaeB`\x82"


def _truncated(data: bytes) -> str | None:
    """Why an encoded JPEG or PNG is cut short (no end marker), or None.

    OpenCV decodes a truncated JPEG without an error, filling the missing rows with grey, so a
    partly copied photo would otherwise be counted or segmented as if it were whole.
    """
    tail = data.rstrip(b"\x00\r\n\t ")
    if data.startswith(_JPEG_START) and not tail.endswith(_JPEG_END):
        return "a truncated JPEG (no end-of-image marker)"
    if data.startswith(_PNG_START) and not tail.endswith(_PNG_END):
        return "a truncated PNG (no IEND chunk)"
    return None


def read_image(path: str | os.PathLike[str], *, colour: bool = False) -> NDArray[np.uint8]:
    """An image file as (H, W, 3) uint8 RGB (grayscale is replicated).

    Parameters
    ----------
    path : path
    colour : bool
        Refuse a greyscale image (every pixel with equal channels): the colour models of
        segmentation and counting would find no fruit in it, silently.

    Raises
    ------
    RecordingFormatError
        Naming the file: unreadable, not an image, a truncated JPEG or PNG, or (``colour``)
        greyscale.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingFormatError(f"{path}: cannot be read ({exc.strerror})") from None
    why = _truncated(data)
    if why is not None:
        raise RecordingFormatError(f"{path}: {why}")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise RecordingFormatError(f"{path}: not a readable image")
    if colour and np.array_equal(img[..., 0], img[..., 1]) and \
            np.array_equal(img[..., 1], img[..., 2]):
        raise RecordingFormatError(f"{path}: a greyscale image; segmentation and counting "
                                   "need colour")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def _mask_file(folder: Path, stem: str) -> Path | None:
    for suffix in _MASK_SUFFIXES:
        for ext in IMAGE_SUFFIXES:
            p = folder / f"{stem}{suffix}{ext}"
            if p.is_file():
                return p
    return None


def read_mask_image(path: Path, shape: tuple[int, int]) -> NDArray:
    """A mask or label image as stored (any depth, one or more channels).

    Checked to be readable and of its image's ``shape`` (H, W).
    """
    m = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if m is None:
        raise RecordingFormatError(f"{path}: not a readable mask image")
    if m.shape[:2] != shape:
        raise RecordingFormatError(f"{path}: mask is {m.shape[1]}x{m.shape[0]}, its image is "
                                   f"{shape[1]}x{shape[0]}")
    return m


def _read_mask(path: Path, shape: tuple[int, int], color: Sequence[int] | None
               ) -> NDArray[np.bool_]:
    m = read_mask_image(path, shape)
    if color is not None:
        if m.ndim != 3:
            raise RecordingFormatError(f"{path}: --mask-color needs a colour mask, got a "
                                       "single-channel image")
        rgb = cv2.cvtColor(m[..., :3], cv2.COLOR_BGR2RGB)
        return np.all(rgb == np.asarray(color, rgb.dtype), axis=2)
    return m.reshape(shape[0], shape[1], -1).any(axis=2)


def _via_csv(path: Path, text: str) -> dict[str, list[dict]]:
    import csv
    import io

    rows = list(csv.DictReader(io.StringIO(text)))
    need = {"filename", "region_shape_attributes"}
    if not rows or not need <= set(rows[0]):
        raise RecordingFormatError(f"{path}: expected a VIA CSV export with the columns "
                                   f"{', '.join(sorted(need))}")
    out: dict[str, list[dict]] = {}
    for n, row in enumerate(rows, 2):
        shapes = out.setdefault(row["filename"] or "", [])
        text_shape = (row["region_shape_attributes"] or "").strip()
        if text_shape in ("", "{}"):
            continue  # an image annotated as holding no region
        try:
            shape = json.loads(text_shape)
        except json.JSONDecodeError as exc:
            raise RecordingFormatError(f"{path}: line {n}: region_shape_attributes: not JSON "
                                       f"({exc.msg})") from None
        if not isinstance(shape, dict):
            raise RecordingFormatError(f"{path}: line {n}: region_shape_attributes: expected a "
                                       "JSON object")
        shapes.append(shape)
    return out


def via_regions(path: str | os.PathLike[str]) -> dict[str, list[dict]]:
    """The regions of a VIA annotation file: image file name -> ``shape_attributes`` dicts.

    Reads the JSON project file or region export (regions a list, or VIA 1.x's object) and the
    CSV export (one row per region, ``region_shape_attributes`` JSON).
    """
    path = Path(path)
    text = read_text_file(path, "a VIA annotation file (JSON or CSV)")
    if path.suffix.lower() == ".csv":
        return _via_csv(path, text)
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise RecordingFormatError(f"{path}: not a VIA annotation file ({exc})") from None
    if isinstance(data, dict) and "_via_img_metadata" in data:
        data = data["_via_img_metadata"]
    if not isinstance(data, dict):
        raise RecordingFormatError(f"{path}: expected a VIA JSON object of images")
    out: dict[str, list[dict]] = {}
    for key, entry in data.items():
        if not isinstance(entry, dict) or not isinstance(entry.get("filename"), str):
            raise RecordingFormatError(f"{path}: entry {key!r} has no 'filename' (a string)")
        regions = entry.get("regions", [])
        if isinstance(regions, dict):  # VIA 1.x stores regions as an object
            regions = list(regions.values())
        if not isinstance(regions, list):
            raise RecordingFormatError(f"{path}: entry {key!r}: 'regions' must be a list")
        shapes = []
        for i, r in enumerate(regions):
            attrs = r.get("shape_attributes") if isinstance(r, dict) else None
            if not isinstance(attrs, dict):
                raise RecordingFormatError(f"{path}: entry {key!r}, region {i}: expected an "
                                           "object with 'shape_attributes'")
            shapes.append(attrs)
        out[entry["filename"]] = shapes
    return out


#: the largest pixel coordinate a VIA region may have (beyond it a file is damaged)
_VIA_MAX_COORD = 1e6


def _via_number(s: dict, key: str, where: str) -> float:
    v = s[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not \
            abs(v) <= _VIA_MAX_COORD:
        raise RecordingFormatError(f"{where}: VIA {s.get('name')} region: {key} must be a "
                                   f"number within +-{_VIA_MAX_COORD:g}, got {v!r}")
    return float(v)


def _draw_via(shapes: list[dict], shape: tuple[int, int], where: str) -> NDArray[np.bool_]:
    m = np.zeros(shape, np.uint8)
    for s in shapes:
        kind = s.get("name")

        def num(key: str, s: dict = s) -> int:
            return int(round(_via_number(s, key, where)))
        try:
            if kind in ("polygon", "polyline"):
                xs, ys = s["all_points_x"], s["all_points_y"]
                if not isinstance(xs, list) or not isinstance(ys, list) or \
                        len(xs) != len(ys) or not xs:
                    raise RecordingFormatError(f"{where}: VIA {kind} region: all_points_x and "
                                               "all_points_y must be lists of equal length")
                pts = np.array([[round(_via_number({"name": kind, "x": x}, "x", where)),
                                 round(_via_number({"name": kind, "y": y}, "y", where))]
                                for x, y in zip(xs, ys)], np.int32)
                cv2.fillPoly(m, [pts], 1)
            elif kind == "rect":
                x, y, w, h = (num(k) for k in ("x", "y", "width", "height"))
                m[max(0, y):max(0, y + h), max(0, x):max(0, x + w)] = 1
            elif kind == "circle":
                cv2.circle(m, (num("cx"), num("cy")), max(0, num("r")), 1, -1)
            elif kind == "ellipse":
                theta = _via_number(s, "theta", where) if "theta" in s else 0.0
                cv2.ellipse(m, (num("cx"), num("cy")), (max(0, num("rx")), max(0, num("ry"))),
                            float(np.degrees(theta)), 0, 360, 1, -1)
            else:
                raise RecordingFormatError(f"{where}: unsupported VIA region shape {kind!r}")
        except KeyError as exc:
            raise RecordingFormatError(f"{where}: VIA {kind} region lacks {exc}") from None
    return m.astype(bool)


class MaskSource:
    """The masks of images, from a mask folder or a VIA JSON file, looked up one image at a time.

    Parameters
    ----------
    masks : path
        A folder of mask images (named after the images, see :func:`read_image_masks`) or a
        VIA annotation file.
    color : sequence of int, optional
        The label colour of colour-coded masks.
    """

    def __init__(self, masks: str | os.PathLike[str], *,
                 color: Sequence[int] | None = None) -> None:
        self.path = Path(masks)
        self.via = via_regions(self.path) if self.path.is_file() else None
        if self.via is None and not self.path.is_dir():
            raise RecordingFormatError(f"{self.path}: no such mask folder or VIA annotation "
                                       "file")
        self.color = color

    def mask(self, image: str | os.PathLike[str], shape: tuple[int, int]) -> NDArray[np.bool_]:
        """The (H, W) bool mask of the image file ``image`` of size ``shape``."""
        f = Path(image)
        if self.via is not None:
            if f.name not in self.via:
                raise RecordingFormatError(f"{self.path}: no annotation for image {f.name}")
            return _draw_via(self.via[f.name], shape, f"{self.path} ({f.name})")
        mp = _mask_file(self.path, f.stem)
        if mp is None:
            raise RecordingFormatError(f"{f}: no mask in {self.path} (looked for {f.stem}"
                                       "[_mask|_L|-mask|_gt].png/jpg/...)")
        return _read_mask(mp, shape, self.color)


def read_image_masks(images: str | os.PathLike[str], masks: str | os.PathLike[str], *,
                     color: Sequence[int] | None = None, colour_images: bool = False,
                     skipped: list[SkippedImage] | None = None) -> Iterator[LabeledImage]:
    """Yield each image of ``images`` with its mask from ``masks`` (folder or VIA JSON).

    ``color`` picks the mask colour that marks the foreground; ``colour_images`` refuses
    greyscale images (:func:`read_image`). A bad image or mask raises
    :class:`RecordingFormatError` naming the file, unless a ``skipped`` list is given: then it
    is appended there (file and reason) and the next image follows.
    """
    files = list_images(images)
    source = MaskSource(masks, color=color)
    for f in files:
        try:
            rgb = read_image(f, colour=colour_images)
            mask = source.mask(f, rgb.shape[:2])
        except RecordingFormatError as exc:
            if skipped is None:
                raise
            skipped.append(SkippedImage(f, str(exc)))
            continue
        yield LabeledImage(f.stem, rgb, mask, f)


def read_mask_for(masks: str | os.PathLike[str], stem: str, shape: tuple[int, int], *,
                  color: Sequence[int] | None = None) -> NDArray[np.bool_] | None:
    """The mask of the image named ``stem`` in a mask folder, or None when it has none.

    For recordings where only some frames are labelled (e.g. the frames of a TUM folder whose
    fruit masks exist); the naming rules are those of :func:`read_image_masks`.
    """
    folder = Path(masks)
    if not folder.is_dir():
        raise RecordingFormatError(f"{folder}: no such mask folder")
    path = _mask_file(folder, stem)
    return None if path is None else _read_mask(path, shape, color)


def jpeg_quality(path: str | Path) -> float:
    """The IJG quality (1-100) a JPEG's luminance quantisation table was scaled from.

    The table is compared with the standard table of Annex K scaled by each quality the way
    libjpeg scales it; the quality whose table is nearest (least squares) is returned. NaN for a
    file that is not a JPEG or has no luminance table.
    """
    from PIL import Image

    try:
        with Image.open(path) as im:
            q = getattr(im, "quantization", None)
    except OSError:
        return float("nan")
    if not q or 0 not in q:
        return float("nan")
    table = np.asarray(q[0], float)
    if table.size != 64:
        return float("nan")
    best, best_err = float("nan"), math.inf
    for quality in range(1, 101):
        s = 5000 / quality if quality < 50 else 200 - 2 * quality
        ref = np.clip(np.floor((_ANNEX_K_LUMA * s + 50) / 100), 1, 255)
        # PIL lists the table in zig-zag order; compare sorted values, which the order does not
        # change
        err = float(np.sum((np.sort(ref) - np.sort(table)) ** 2))
        if err < best_err:
            best, best_err = float(quality), err
    return best


_ANNEX_K_LUMA = np.array([
    16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55,
    14, 13, 16, 24, 40, 57, 69, 56, 14, 17, 22, 29, 51, 87, 80, 62,
    18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64, 81, 104, 113, 92,
    49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99], float)


def write_mask_png(path: str | os.PathLike[str], mask: NDArray) -> Path:
    """Write a mask as an 8-bit PNG (255 = foreground) atomically."""
    from recordings.atomic import atomic_path

    path = Path(path)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), np.asarray(mask, bool).astype(np.uint8) * 255):
            raise RecordingFormatError(f"{path}: could not write the PNG")
    return path
