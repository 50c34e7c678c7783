"""Redwood / Open3D RGB-D folders and ``.log`` trajectories (ICL-NUIM augmented, Redwood scans).

Layout (Choi, Zhou, Koltun, CVPR 2015, and Open3D's reconstruction system)::

    image/ or color/ or rgb/   8-bit colour images (jpg or png), sorted by name
    depth/                     16-bit depth PNGs, metres = value / depth_scale (1000), 0 = none
    *.log                      trajectory: per frame one metadata line 'id id id+1' and four
                               lines of the 4x4 camera-to-world matrix

Colour and depth are paired by position in the sorted file lists (the convention of Open3D's
``make_fragments``): the folder must hold as many depth images as colour images. There are no
time stamps; frame ``i`` gets ``t = i / fps``. Intrinsics come from the caller or from an
Open3D ``PinholeCameraIntrinsic`` JSON file (``camera*.json``: ``width``, ``height`` and the
column-major ``intrinsic_matrix``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError
from algorithms.types import CameraIntrinsics, Pose, RGBDFrame, Trajectory
from recordings.errors import RecordingFormatError
from recordings.text import read_text_file
from recordings.tum import TumRgbdSequence

__all__ = ["RedwoodPair", "RedwoodSequence", "is_redwood_folder", "open_rgbd_folder",
           "read_open3d_intrinsics", "read_redwood_log"]

#: Depth PNG units per metre in Redwood and augmented ICL-NUIM.
REDWOOD_DEPTH_SCALE = 1000.0
_COLOUR_DIRS = ("image", "color", "rgb")
_IMAGE_EXT = (".jpg", ".jpeg", ".png")


class RedwoodPair(NamedTuple):
    """One colour/depth pair of a Redwood folder (the fields of a TUM pair)."""

    t_rgb: float
    rgb: Path
    t_depth: float
    depth: Path


def is_redwood_folder(folder: str | os.PathLike[str]) -> bool:
    """The folder has ``depth/`` and a colour folder, and neither of TUM's file lists."""
    f = Path(folder)
    return ((f / "depth").is_dir() and any((f / d).is_dir() for d in _COLOUR_DIRS)
            and not (f / "rgb.txt").is_file() and not (f / "depth.txt").is_file())


def read_redwood_log(path: str | os.PathLike[str], *, fps: float = 30.0) -> Trajectory:
    """A Redwood ``.log`` trajectory: camera-to-world of frames ``0 .. N-1`` at ``t = id / fps``.

    Parameters
    ----------
    path : path-like
    fps : float
        Frame rate that turns the frame ids of the metadata lines into time stamps.

    Returns
    -------
    Trajectory

    Raises
    ------
    RecordingFormatError
        The file is not blocks of five lines, a number does not parse, a matrix is not a rigid
        transform, or frame ids do not increase; the message names the file and line.
    """
    path = Path(path)
    text = read_text_file(path, "a Redwood .log trajectory")
    lines = [(n, ln.split()) for n, ln in enumerate(text.splitlines(), 1) if ln.strip()]
    if not lines or len(lines) % 5:
        raise RecordingFormatError(f"{path}: expected blocks of 5 non-empty lines (metadata "
                                   f"'id id id+1' and 4 matrix rows), got {len(lines)} lines")
    stamps, poses = [], []
    for b in range(0, len(lines), 5):
        n, meta = lines[b]
        if len(meta) != 3 or not all(m.lstrip("-").isdigit() for m in meta):
            raise RecordingFormatError(f"{path}:{n}: expected a metadata line of three integers "
                                       f"'id id id+1', got {' '.join(meta)!r}")
        frame_id = int(meta[0])
        if stamps and frame_id / fps <= stamps[-1]:
            raise RecordingFormatError(f"{path}:{n}: frame id {frame_id} does not increase")
        rows = []
        for n_row, row in lines[b + 1:b + 5]:
            try:
                values = [float(x) for x in row]
            except ValueError:
                raise RecordingFormatError(f"{path}:{n_row}: expected 4 numbers, got "
                                           f"{' '.join(row)!r}") from None
            if len(values) != 4 or not np.all(np.isfinite(values)):
                raise RecordingFormatError(f"{path}:{n_row}: expected 4 finite numbers, got "
                                           f"{' '.join(row)!r}")
            rows.append(values)
        m = np.array(rows)
        try:
            poses.append(Pose.from_matrix(m))
        except ValidationError as exc:
            raise RecordingFormatError(f"{path}:{n + 1}-{n + 4}: {exc}") from None
        stamps.append(frame_id / fps)
    return Trajectory.from_poses(stamps, poses)


def read_open3d_intrinsics(path: str | os.PathLike[str]) -> CameraIntrinsics:
    """An Open3D ``PinholeCameraIntrinsic`` JSON (``width``, ``height``, ``intrinsic_matrix``)."""
    path = Path(path)
    try:
        data = json.loads(read_text_file(path, "Open3D intrinsics JSON"))
        w, h = int(data["width"]), int(data["height"])
        k = np.array(data["intrinsic_matrix"], dtype=np.float64).reshape(3, 3).T  # column-major
    except (ValueError, KeyError, TypeError) as exc:
        raise RecordingFormatError(f"{path}: expected Open3D intrinsics JSON with 'width', "
                                   f"'height' and a 9-number 'intrinsic_matrix' ({exc})") from None
    return CameraIntrinsics(w, h, float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]))


def _images(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in _IMAGE_EXT)


class RedwoodSequence:
    """An RGB-D folder in the Redwood / Open3D layout (module docstring), read lazily.

    Parameters
    ----------
    folder : path-like
        Holds ``depth/`` and one of ``image/``, ``color/``, ``rgb/``.
    intrinsics : CameraIntrinsics, optional
        Otherwise read from a ``camera*.json`` in the folder or up to two folders above it.
    depth_scale : float
        Depth PNG units per metre (1000).
    fps : float
        Time stamps ``i / fps``.
    groundtruth : path-like, optional
        A ``.log`` trajectory of the frames (Redwood format), e.g. the data set's reference.

    Attributes
    ----------
    pairs : list of RedwoodPair
        Colour and depth files with their time stamps, as a TUM sequence lists them.
    groundtruth : Trajectory or None
    """

    def __init__(self, folder: str | os.PathLike[str], *,
                 intrinsics: CameraIntrinsics | None = None,
                 depth_scale: float = REDWOOD_DEPTH_SCALE, fps: float = 30.0,
                 groundtruth: str | os.PathLike[str] | None = None) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise RecordingFormatError(f"{self.folder}: not a folder")
        colour = next((self.folder / d for d in _COLOUR_DIRS if (self.folder / d).is_dir()),
                      None)
        if colour is None or not (self.folder / "depth").is_dir():
            raise RecordingFormatError(f"{self.folder}: expected a depth/ folder and one of "
                                       f"{', '.join(d + '/' for d in _COLOUR_DIRS)}")
        self.colour_files = _images(colour)
        self.depth_files = [p for p in _images(self.folder / "depth")
                            if p.suffix.lower() == ".png"]
        if len(self.colour_files) != len(self.depth_files) or not self.colour_files:
            raise RecordingFormatError(
                f"{self.folder}: {len(self.colour_files)} colour and {len(self.depth_files)} "
                "depth images; Redwood folders pair them by position, so both counts must be "
                "equal and non-zero")
        if not (depth_scale > 0 and fps > 0):
            raise RecordingFormatError(f"{self.folder}: depth_scale and fps must be positive")
        self.depth_scale = float(depth_scale)
        self.fps = float(fps)
        self.pairs = [RedwoodPair(i / self.fps, c, i / self.fps, d)
                      for i, (c, d) in enumerate(zip(self.colour_files, self.depth_files))]
        self.groundtruth: Trajectory | None = (None if groundtruth is None else
                                               read_redwood_log(groundtruth, fps=self.fps))
        if intrinsics is None:
            # the folder, then up to two above it (Open3D's example data keeps it there)
            found = next((sorted(d.glob("camera*.json")) for d in
                          (self.folder, self.folder.parent, self.folder.parent.parent)
                          if any(d.glob("camera*.json"))), None)
            if not found:
                raise RecordingFormatError(f"{self.folder}: no intrinsics given and no "
                                           "camera*.json in it or the two folders above")
            intrinsics = read_open3d_intrinsics(found[0])
        self.intrinsics = intrinsics

    def __len__(self) -> int:
        return len(self.colour_files)

    def read_depth(self, i: int) -> NDArray[np.float32]:
        """Depth of frame ``i`` in metres (0 = missing)."""
        path = self.depth_files[i]
        d = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if d is None or d.dtype != np.uint16 or d.ndim != 2:
            raise RecordingFormatError(f"{path}: expected a 16-bit single-channel depth PNG, got "
                                       f"{'an unreadable file' if d is None else d.dtype}")
        return (d.astype(np.float32) / np.float32(self.depth_scale))

    def read_rgb(self, i: int) -> NDArray[np.uint8]:
        """Colour of frame ``i``, RGB."""
        path = self.colour_files[i]
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise RecordingFormatError(f"{path}: not a readable colour image")
        return np.ascontiguousarray(bgr[..., ::-1])

    def frame(self, i: int) -> RGBDFrame:
        """Frame ``i`` as an :class:`~algorithms.types.RGBDFrame`."""
        rgb, depth = self.read_rgb(i), self.read_depth(i)
        k = self.intrinsics
        for name, img in (("colour", rgb), ("depth", depth)):
            if img.shape[:2] != (k.height, k.width):
                path = (self.colour_files if name == "colour" else self.depth_files)[i]
                raise RecordingFormatError(f"{path}: {name} image is {img.shape[1]}x"
                                           f"{img.shape[0]}, the intrinsics are for "
                                           f"{k.width}x{k.height}")
        return RGBDFrame(i / self.fps, rgb, depth, k)

    def __iter__(self) -> Iterator[RGBDFrame]:
        for i in range(len(self)):
            yield self.frame(i)


def open_rgbd_folder(folder: str | os.PathLike[str], *,
                     pinhole: Sequence[float] | None = None, depth_scale: float | None = None,
                     groundtruth: str | os.PathLike[str] | None = None,
                     missing: str = "error") -> TumRgbdSequence | RedwoodSequence:
    """A TUM RGB-D or Redwood / Open3D folder, told apart by its layout.

    Parameters
    ----------
    folder : path-like
    pinhole : (fx, fy, cx, cy), optional
        Intrinsics for the folder's image size (read from its first colour image), instead of
        its own ``intrinsics.txt`` or ``camera*.json``.
    depth_scale : float, optional
        Depth PNG units per metre; default the reader's (TUM 5000, Redwood 1000).
    groundtruth : path-like, optional
        Redwood folders only: a ``.log`` trajectory (a TUM folder's is its ``groundtruth.txt``).
    missing : str
        TUM folders: what a listed but absent image does (:class:`~recordings.tum.TumRgbdSequence`).

    Raises
    ------
    ValidationError
        ``pinhole`` is not four numbers, or ``groundtruth`` is given for a TUM folder.
    RecordingFormatError
        The folder is not readable as either layout.
    """
    redwood = is_redwood_folder(folder)
    if groundtruth is not None and not redwood:
        raise ValidationError("groundtruth: only for Redwood folders; a TUM folder's ground "
                              "truth is its groundtruth.txt")
    scale = {} if depth_scale is None else {"depth_scale": depth_scale}

    def open_(k: CameraIntrinsics | None) -> TumRgbdSequence | RedwoodSequence:
        if redwood:
            return RedwoodSequence(folder, intrinsics=k, groundtruth=groundtruth, **scale)
        return TumRgbdSequence(folder, intrinsics=k, missing=missing, **scale)

    if pinhole is None:
        return open_(None)
    try:
        fx, fy, cx, cy = (float(v) for v in pinhole)
    except (TypeError, ValueError):
        given = ",".join(map(str, pinhole)) if isinstance(pinhole, list | tuple) else pinhole
        raise ValidationError(f"intrinsics: expected 'fx,fy,cx,cy' (four numbers), got "
                              f"{given!r}") from None
    # the image size, from the first colour image (a Redwood folder may lack its json)
    if redwood:
        colour = next(Path(folder) / d for d in _COLOUR_DIRS if (Path(folder) / d).is_dir())
        first = _images(colour)
        if not first:
            raise RecordingFormatError(f"{colour}: no colour images")
        bgr = cv2.imread(str(first[0]), cv2.IMREAD_COLOR)
        if bgr is None:
            raise RecordingFormatError(f"{first[0]}: not a readable colour image")
        h, w = bgr.shape[:2]
    else:
        probe = TumRgbdSequence(folder, missing=missing, **scale)
        if len(probe) == 0:
            raise RecordingFormatError(f"{folder}: no colour/depth pairs associate")
        h, w = probe.read_rgb(0).shape[:2]
    return open_(CameraIntrinsics(w, h, fx, fy, cx, cy))
