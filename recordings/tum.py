"""TUM RGB-D folders, exactly as the TUM benchmark lays them out.

Layout (Sturm et al., IROS 2012; https://cvg.cit.tum.de/data/datasets/rgbd-dataset/file_formats)::

    rgb/<t>.png          8-bit colour, 640x480 in the benchmark
    depth/<t>.png        16-bit depth, metres = value / 5000, 0 = no measurement
    rgb.txt, depth.txt   '# ...' header lines, then 'timestamp filename'
    groundtruth.txt      '# ...' header lines, then 'timestamp tx ty tz qx qy qz qw'
                         (camera optical centre -> world, quaternion x y z w)

Colour and depth are not synchronous in real recordings: they are paired by nearest time stamp
within a tolerance (:func:`algorithms.timing.associate`, as TUM's ``associate.py``, default
0.02 s). The benchmark does not store intrinsics; the testbed adds an optional
``intrinsics.txt`` (``fx fy cx cy width height``) when it writes a folder, and the reader takes
intrinsics from the caller, then from that file.

Conversions happen here once: quaternions ``x y z w`` in the files become ``w x y z`` in
:class:`algorithms.types.Trajectory`; depth ``uint16 / depth_scale`` becomes float32 metres.
"""

from __future__ import annotations

import enum
import math
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import coerce_enum
from algorithms.errors import ValidationError
from algorithms.timing import associate
from algorithms.types import CameraIntrinsics, RGBDFrame, Trajectory
from recordings.atomic import atomic_dir, atomic_path
from recordings.errors import RecordingFormatError
from recordings.text import read_text_file

__all__ = [
    "DEFAULT_DEPTH_SCALE",
    "DEFAULT_MAX_DIFF_S",
    "MissingImagePolicy",
    "TumRgbdSequence",
    "read_tum_trajectory",
    "write_tum_rgbd",
    "write_tum_trajectory",
]

#: Depth PNG units per metre in the TUM benchmark.
DEFAULT_DEPTH_SCALE = 5000.0
#: ``associate.py``'s default ``--max_difference``.
DEFAULT_MAX_DIFF_S = 0.02


# --------------------------------------------------------------------------------------------
# text files
# --------------------------------------------------------------------------------------------


def _data_lines(path: Path) -> Iterator[tuple[int, list[str]]]:
    text = read_text_file(path, "a TUM text file (one record per line, '#' comments)")
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        yield lineno, s.replace(",", " ").split()


def _read_file_list(path: Path) -> tuple[NDArray[np.float64], list[str]]:
    stamps, names = [], []
    for lineno, parts in _data_lines(path):
        if len(parts) != 2:
            raise RecordingFormatError(f"{path}:{lineno}: expected 'timestamp filename', got "
                                       f"{len(parts)} fields")
        try:
            t = float(parts[0])
        except ValueError:
            raise RecordingFormatError(f"{path}:{lineno}: timestamp {parts[0]!r} is not a "
                                       "number") from None
        if not math.isfinite(t):
            raise RecordingFormatError(f"{path}:{lineno}: timestamp {parts[0]!r} is not finite")
        if stamps and t <= stamps[-1]:
            raise RecordingFormatError(f"{path}:{lineno}: timestamp {t:.6f} does not increase "
                                       f"(previous {stamps[-1]:.6f})")
        stamps.append(t)
        names.append(parts[1])
    if not stamps:
        raise RecordingFormatError(f"{path}: lists no images (only comments or empty)")
    return np.array(stamps), names


def read_tum_trajectory(path: str | os.PathLike[str]) -> Trajectory:
    """Read a TUM trajectory file (``timestamp tx ty tz qx qy qz qw`` per line).

    Rows with equal time stamps (seen in mocap exports) keep the first row.

    Returns
    -------
    Trajectory
        ``world_from_camera`` poses, quaternions converted to ``w x y z``.
    """
    path = Path(path)
    rows = []
    for lineno, parts in _data_lines(path):
        if len(parts) != 8:
            raise RecordingFormatError(f"{path}:{lineno}: expected 8 fields 'timestamp tx ty tz "
                                       f"qx qy qz qw', got {len(parts)}")
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            raise RecordingFormatError(f"{path}:{lineno}: non-numeric field in "
                                       f"{' '.join(parts)!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise RecordingFormatError(f"{path}:{lineno}: NaN or infinite value")
        if abs(np.linalg.norm(vals[4:]) - 1.0) > 1e-3:
            raise RecordingFormatError(f"{path}:{lineno}: quaternion qx qy qz qw is not unit "
                                       f"(norm {np.linalg.norm(vals[4:]):.6g})")
        if rows and vals[0] < rows[-1][0]:
            raise RecordingFormatError(f"{path}:{lineno}: timestamp {vals[0]:.6f} goes backwards")
        if rows and vals[0] == rows[-1][0]:
            continue
        rows.append(vals)
    if not rows:
        raise RecordingFormatError(f"{path}: contains no poses")
    a = np.array(rows)
    # the one place where TUM's x y z w becomes our w x y z
    q_wxyz = np.roll(a[:, 4:8], 1, axis=1)
    return Trajectory(a[:, 0], a[:, 1:4], q_wxyz)


def write_tum_trajectory(path: str | os.PathLike[str], trajectory: Trajectory, *,
                         comment: str = "trajectory") -> Path:
    """Write a trajectory in TUM format (atomically), readable by ``evo``."""
    q_xyzw = np.roll(trajectory.orientations_wxyz, -1, axis=1)
    lines = [f"# {comment}", "# file: written by the vismon testbed",
             "# timestamp tx ty tz qx qy qz qw"]
    for t, p, q in zip(trajectory.t_s, trajectory.positions_m, q_xyzw):
        lines.append(f"{t:.6f} " + " ".join(f"{v:.9f}" for v in (*p, *q)))
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return Path(path)


# --------------------------------------------------------------------------------------------
# reading a folder
# --------------------------------------------------------------------------------------------


class MissingImagePolicy(enum.StrEnum):
    """What :class:`TumRgbdSequence` does with a listed image that the folder lacks."""

    #: Raise :class:`~recordings.errors.RecordingFormatError` naming the first missing file.
    ERROR = "error"
    #: Drop the image before association (counted in ``skipped_missing``), e.g. for a partial
    #: copy of a sequence whose lists still name every frame.
    SKIP = "skip"


@dataclass(frozen=True)
class _Pair:
    t_rgb: float
    rgb: Path
    t_depth: float
    depth: Path


class TumRgbdSequence:
    """A TUM RGB-D folder opened for reading.

    Parameters
    ----------
    folder : path
    intrinsics : CameraIntrinsics, optional
        Overrides ``intrinsics.txt``; one of the two is required to build frames.
    depth_scale : float
        Depth PNG units per metre (5000 for TUM, 1000 for ICL-NUIM's Open3D copies).
    max_diff_s : float
        Colour/depth association tolerance.
    offset_s : float
        Added to depth time stamps before association.
    missing : MissingImagePolicy
        What to do when a listed image file does not exist: raise naming the file (default), or
        drop the pair (counted in :attr:`skipped_missing`), e.g. for a partial copy of a
        sequence whose lists still name every frame.

    Attributes
    ----------
    pairs : list
        Associated (colour, depth) files, in time order.
    groundtruth : Trajectory or None
        From ``groundtruth.txt`` when present.

    Examples
    --------
    >>> seq = TumRgbdSequence("rgbd_dataset_freiburg1_desk")       # doctest: +SKIP
    >>> for frame in seq: ...
    """

    def __init__(self, folder: str | os.PathLike[str], *,
                 intrinsics: CameraIntrinsics | None = None,
                 depth_scale: float = DEFAULT_DEPTH_SCALE,
                 max_diff_s: float = DEFAULT_MAX_DIFF_S, offset_s: float = 0.0,
                 missing: MissingImagePolicy | str = MissingImagePolicy.ERROR) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise RecordingFormatError(f"{self.folder}: not a folder (expected a TUM RGB-D "
                                       "folder with rgb.txt, depth.txt, rgb/ and depth/)")
        if not (depth_scale > 0 and math.isfinite(depth_scale)):
            raise RecordingFormatError(f"depth_scale must be a positive number, got "
                                       f"{depth_scale!r}")
        self.depth_scale = float(depth_scale)
        t_rgb, rgb = _read_file_list(self.folder / "rgb.txt")
        t_depth, depth = _read_file_list(self.folder / "depth.txt")
        missing = coerce_enum("TumRgbdSequence.missing", missing, MissingImagePolicy)
        have_rgb = self._existing(rgb, "rgb.txt", missing)
        have_depth = self._existing(depth, "depth.txt", missing)
        if missing is MissingImagePolicy.SKIP:
            t_rgb, rgb = t_rgb[have_rgb], [n for n, ok in zip(rgb, have_rgb) if ok]
            t_depth, depth = t_depth[have_depth], [n for n, ok in zip(depth, have_depth) if ok]
            if not rgb or not depth:
                raise RecordingFormatError(f"{self.folder}: none of the images listed in "
                                           f"{'rgb.txt' if not rgb else 'depth.txt'} exists")
        self.skipped_missing = int(np.sum(~have_rgb) + np.sum(~have_depth))
        try:
            idx = associate(t_rgb, t_depth, max_diff_s, offset_s, names=("rgb.txt", "depth.txt"))
        except ValidationError as exc:
            raise RecordingFormatError(f"{self.folder}: {exc}") from None
        self.pairs = [_Pair(float(t_rgb[i]), self.folder / rgb[i], float(t_depth[j]),
                            self.folder / depth[j]) for i, j in idx]
        self.unmatched_rgb = len(t_rgb) - len(self.pairs)
        gt = self.folder / "groundtruth.txt"
        self.groundtruth: Trajectory | None = read_tum_trajectory(gt) if gt.exists() else None
        self.intrinsics = intrinsics if intrinsics is not None else self._read_intrinsics()

    def _existing(self, names: list[str], listing: str, missing: MissingImagePolicy
                  ) -> NDArray[np.bool_]:
        have = np.array([(self.folder / n).is_file() for n in names], dtype=bool)
        if missing is MissingImagePolicy.ERROR and not have.all():
            first = names[int(np.argmin(have))]
            raise RecordingFormatError(
                f"{self.folder / first}: listed in {listing} but missing ({int(np.sum(~have))} of "
                f"{have.size} listed files are missing; to drop their frames pass --skip-missing "
                "to testbed reconstruct, missing='skip' from Python)")
        return have

    def _read_intrinsics(self) -> CameraIntrinsics | None:
        path = self.folder / "intrinsics.txt"
        if not path.exists():
            return None
        rows = list(_data_lines(path))
        if len(rows) != 1 or len(rows[0][1]) != 6:
            raise RecordingFormatError(f"{path}: expected one line 'fx fy cx cy width height'")
        lineno, parts = rows[0]
        try:
            fx, fy, cx, cy = (float(v) for v in parts[:4])
            w, h = int(parts[4]), int(parts[5])
            return CameraIntrinsics(w, h, fx, fy, cx, cy)
        except (ValueError, ValidationError) as exc:
            raise RecordingFormatError(f"{path}:{lineno}: {exc}") from None

    def __len__(self) -> int:
        return len(self.pairs)

    def read_rgb(self, i: int) -> NDArray[np.uint8]:
        """Colour image of pair ``i``, (H, W, 3) uint8 RGB."""
        path = self.pairs[i].rgb
        img = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if img is None:
            raise RecordingFormatError(f"{path}: missing or not a readable image")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def read_depth(self, i: int) -> NDArray[np.float32]:
        """Depth of pair ``i`` in metres, (H, W) float32, 0 = missing."""
        path = self.pairs[i].depth
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise RecordingFormatError(f"{path}: missing or not a readable image")
        if raw.ndim != 2 or raw.dtype != np.uint16:
            kind = f"{raw.dtype} with {1 if raw.ndim == 2 else raw.shape[2]} channel(s)"
            raise RecordingFormatError(f"{path}: depth must be a 16-bit single-channel PNG "
                                       f"(units of 1/{self.depth_scale:g} m), got {kind}")
        return (raw.astype(np.float32) / np.float32(self.depth_scale)).astype(np.float32)

    def frame(self, i: int) -> RGBDFrame:
        """Pair ``i`` as an :class:`RGBDFrame` stamped with the colour time."""
        if self.intrinsics is None:
            raise RecordingFormatError(
                f"{self.folder}: no intrinsics: pass intrinsics=CameraIntrinsics(...) (for TUM "
                "fr1: fx 517.3, fy 516.5, cx 318.6, cy 255.3) or add intrinsics.txt")
        rgb, depth = self.read_rgb(i), self.read_depth(i)
        if rgb.shape[:2] != depth.shape:
            raise RecordingFormatError(f"{self.pairs[i].rgb} ({rgb.shape[1]}x{rgb.shape[0]}) and "
                                       f"{self.pairs[i].depth} ({depth.shape[1]}x"
                                       f"{depth.shape[0]}) differ in size")
        k = self.intrinsics
        if (k.height, k.width) != depth.shape:
            raise RecordingFormatError(f"{self.pairs[i].rgb}: image is {depth.shape[1]}x"
                                       f"{depth.shape[0]} but the intrinsics are for "
                                       f"{k.width}x{k.height}")
        return RGBDFrame(self.pairs[i].t_rgb, rgb, depth, k)

    def __iter__(self) -> Iterator[RGBDFrame]:
        for i in range(len(self)):
            yield self.frame(i)


# --------------------------------------------------------------------------------------------
# writing a folder
# --------------------------------------------------------------------------------------------


def write_tum_rgbd(folder: str | os.PathLike[str], frames: Iterable[RGBDFrame], *,
                   groundtruth: Trajectory | None = None,
                   depth_scale: float = DEFAULT_DEPTH_SCALE,
                   depth_time_offset_s: float = 0.0, write_intrinsics: bool = True) -> int:
    """Write frames as a TUM RGB-D folder (atomically: the folder appears complete or not at all).

    Parameters
    ----------
    folder : path
        Created, or replaced when it exists.
    frames : iterable of RGBDFrame
        In time order.
    groundtruth : Trajectory, optional
        Written as ``groundtruth.txt``.
    depth_scale : float
        Units per metre in the depth PNGs; depths beyond ``65535 / depth_scale`` are written as 0
        (missing), as a real sensor would drop them.
    depth_time_offset_s : float
        Added to each depth image's time stamp (real sensors are not synchronous).
    write_intrinsics : bool
        Also write the testbed's ``intrinsics.txt``.

    Returns
    -------
    int
        Number of frames written.
    """
    rgb_lines = ["# color images", "# file: written by the vismon testbed", "# timestamp filename"]
    depth_lines = ["# depth maps", "# file: written by the vismon testbed", "# timestamp filename"]
    n = 0
    intr: CameraIntrinsics | None = None
    with atomic_dir(folder) as tmp:
        (tmp / "rgb").mkdir()
        (tmp / "depth").mkdir()
        last_t = -math.inf
        for frame in frames:
            if frame.t_s <= last_t:
                raise RecordingFormatError(f"write_tum_rgbd: frame {n} time {frame.t_s:.6f} does "
                                           f"not increase (previous {last_t:.6f})")
            last_t = frame.t_s
            t_d = frame.t_s + depth_time_offset_s
            rgb_name, depth_name = f"rgb/{frame.t_s:.6f}.png", f"depth/{t_d:.6f}.png"
            if not cv2.imwrite(str(tmp / rgb_name), cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)):
                raise RecordingFormatError(f"{folder}/{rgb_name}: could not be written")
            scaled = np.round(frame.depth_m.astype(np.float64) * depth_scale)
            scaled[(scaled > 65535) | (scaled < 0)] = 0
            cv2.imwrite(str(tmp / depth_name), scaled.astype(np.uint16))
            rgb_lines.append(f"{frame.t_s:.6f} {rgb_name}")
            depth_lines.append(f"{t_d:.6f} {depth_name}")
            intr = frame.intrinsics
            n += 1
        (tmp / "rgb.txt").write_text("\n".join(rgb_lines) + "\n", encoding="utf-8")
        (tmp / "depth.txt").write_text("\n".join(depth_lines) + "\n", encoding="utf-8")
        if groundtruth is not None:
            write_tum_trajectory(tmp / "groundtruth.txt", groundtruth,
                                 comment="ground truth trajectory")
        if write_intrinsics and intr is not None:
            (tmp / "intrinsics.txt").write_text(
                "# camera intrinsics (testbed extension of the TUM layout)\n"
                "# fx fy cx cy width height\n"
                f"{intr.fx:.9f} {intr.fy:.9f} {intr.cx:.9f} {intr.cy:.9f} {intr.width} "
                f"{intr.height}\n", encoding="utf-8")
    return n
