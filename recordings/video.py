"""Video files (and camera URLs) through OpenCV, with frame time stamps.

Time stamps come, in order of preference, from a sidecar ``<video>.timestamps.csv``
(``frame,t_s``; the testbed writes one beside every video so variable-rate cameras keep their
exact times), from the container (``CAP_PROP_POS_MSEC``), or from ``index / fps``.

Decided behaviour on bad input:

- a path that does not exist, or that OpenCV cannot open: :class:`RecordingFormatError`;
- a video with no decodable frame: :class:`RecordingFormatError` on the first read;
- a truncated video (fewer frames than the container declares): iteration stops at the last
  decodable frame; :attr:`VideoReader.frames_read` and :attr:`VideoReader.truncated` say so;
- grayscale video: OpenCV decodes it to three equal channels, returned as RGB;
- frames that change size mid-stream: :class:`RecordingFormatError` naming the frame.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.types import ImageFrame
from recordings.atomic import atomic_path
from recordings.errors import RecordingFormatError
from recordings.text import read_text_file

__all__ = ["VideoReader", "VideoWriter", "read_timestamps", "timestamps_path"]


def timestamps_path(video: str | os.PathLike[str]) -> Path:
    """The sidecar time-stamp file of a video."""
    v = Path(video)
    return v.with_name(v.name + ".timestamps.csv")


def read_timestamps(path: str | os.PathLike[str]) -> NDArray[np.float64]:
    """Read a ``frame,t_s`` sidecar; frame indices must run 0, 1, 2, ... and times increase."""
    path = Path(path)
    with io.StringIO(read_text_file(path, "a frame,t_s time stamp file"), newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header != ["frame", "t_s"]:
            raise RecordingFormatError(f"{path}:1: expected header 'frame,t_s', got {header}")
        out: list[float] = []
        for lineno, row in enumerate(reader, start=2):
            try:
                idx, t = int(row[0]), float(row[1])
            except (ValueError, IndexError):
                raise RecordingFormatError(f"{path}:{lineno}: expected 'frame,t_s', got "
                                           f"{row}") from None
            if idx != len(out):
                raise RecordingFormatError(f"{path}:{lineno}: expected frame {len(out)}, got "
                                           f"{idx}")
            if not math.isfinite(t) or (out and t <= out[-1]):
                raise RecordingFormatError(f"{path}:{lineno}: time {t!r} is not finite and "
                                           "increasing")
            out.append(t)
    return np.array(out)


class VideoReader:
    """Iterate over a video's frames as :class:`ImageFrame` (RGB, with time stamps).

    Parameters
    ----------
    source : path or str
        A video file, or a camera URL (anything containing ``://``) that OpenCV opens.
    """

    def __init__(self, source: str | os.PathLike[str]) -> None:
        self.source = str(source)
        self.is_stream = "://" in self.source
        if not self.is_stream and not Path(self.source).is_file():
            raise RecordingFormatError(f"{self.source}: no such video file")
        self._cap = cv2.VideoCapture(self.source)
        if not self._cap.isOpened():
            raise RecordingFormatError(f"{self.source}: OpenCV cannot open it as a video "
                                       "(unknown container or codec, or not a video)")
        fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps: float | None = fps if math.isfinite(fps) and fps > 0 else None
        n = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.declared_frames: int | None = n if n > 0 and not self.is_stream else None
        self.width = int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        side = timestamps_path(self.source) if not self.is_stream else None
        self._stamps = read_timestamps(side) if side is not None and side.exists() else None
        self.frames_read = 0

    @property
    def truncated(self) -> bool:
        """True when iteration ended before the frame count the container declares."""
        return self.declared_frames is not None and self.frames_read < self.declared_frames

    def _stamp(self, index: int) -> float:
        if self._stamps is not None:
            if index >= self._stamps.size:
                raise RecordingFormatError(f"{timestamps_path(self.source)}: has "
                                           f"{self._stamps.size} time stamps but the video has "
                                           f"more frames (frame {index})")
            return float(self._stamps[index])
        pos = float(self._cap.get(cv2.CAP_PROP_POS_MSEC))
        if self.fps is not None and (not math.isfinite(pos) or (pos <= 0 and index > 0)):
            return index / self.fps
        return pos / 1000.0

    def __iter__(self) -> Iterator[ImageFrame]:
        size: tuple[int, int] | None = None
        last_t = -math.inf
        while True:
            ok, bgr = self._cap.read()
            if not ok or bgr is None:
                break
            if bgr.ndim == 2:
                bgr = cv2.cvtColor(bgr, cv2.COLOR_GRAY2BGR)
            if size is None:
                size = bgr.shape[:2]
            elif bgr.shape[:2] != size:
                raise RecordingFormatError(
                    f"{self.source}: frame {self.frames_read} is {bgr.shape[1]}x{bgr.shape[0]} "
                    f"but earlier frames are {size[1]}x{size[0]}")
            t = self._stamp(self.frames_read)
            if t <= last_t:  # containers without reliable stamps: fall back to index / fps
                t = last_t + (1.0 / self.fps if self.fps else 1e-3)
            last_t = t
            frame = ImageFrame(t, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), self.frames_read)
            self.frames_read += 1
            yield frame
        if self.frames_read == 0:
            raise RecordingFormatError(f"{self.source}: contains no decodable frame")

    def close(self) -> None:
        """Release the capture."""
        self._cap.release()

    def __enter__(self) -> VideoReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class VideoWriter:
    """Write RGB frames to a video file and its time-stamp sidecar, atomically on close.

    Parameters
    ----------
    path : path
        ``.mp4`` (codec ``mp4v``) or ``.avi`` (codec ``MJPG``).
    fps : float
        Nominal frame rate stored in the container.
    """

    _CODECS = {".mp4": "mp4v", ".avi": "MJPG"}

    def __init__(self, path: str | os.PathLike[str], fps: float) -> None:
        self.path = Path(path)
        codec = self._CODECS.get(self.path.suffix.lower())
        if codec is None:
            raise RecordingFormatError(f"{self.path}: unsupported video suffix; use one of "
                                       f"{sorted(self._CODECS)}")
        if not (fps > 0 and math.isfinite(fps)):
            raise RecordingFormatError(f"{self.path}: fps must be positive, got {fps!r}")
        self.fps = float(fps)
        self._codec = codec
        self._ctx = atomic_path(self.path)
        self._tmp = self._ctx.__enter__()
        self._writer: cv2.VideoWriter | None = None
        self._size: tuple[int, int] | None = None
        self._stamps: list[float] = []

    def write(self, frame: ImageFrame) -> None:
        """Append one frame (its ``t_s`` goes to the sidecar)."""
        h, w = frame.rgb.shape[:2]
        if self._writer is None:
            self._size = (w, h)
            self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*self._codec),
                                           self.fps, (w, h))
            if not self._writer.isOpened():
                raise RecordingFormatError(f"{self.path}: OpenCV cannot write codec "
                                           f"{self._codec}")
        elif (w, h) != self._size:
            raise RecordingFormatError(f"{self.path}: frame {len(self._stamps)} is {w}x{h}, "
                                       f"the video is {self._size[0]}x{self._size[1]}")
        if self._stamps and frame.t_s <= self._stamps[-1]:
            raise RecordingFormatError(f"{self.path}: frame {len(self._stamps)} time "
                                       f"{frame.t_s} does not increase")
        self._writer.write(cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR))
        self._stamps.append(float(frame.t_s))

    def write_all(self, frames: Iterable[ImageFrame]) -> None:
        """Append every frame of an iterable."""
        for f in frames:
            self.write(f)

    def close(self) -> None:
        """Finish the file and move it (and the sidecar) into place."""
        if self._writer is None:
            self._ctx.__exit__(RecordingFormatError, None, None)
            raise RecordingFormatError(f"{self.path}: no frame was written")
        self._writer.release()
        self._writer = None
        self._ctx.__exit__(None, None, None)
        with atomic_path(timestamps_path(self.path)) as tmp:
            with tmp.open("w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(["frame", "t_s"])
                for i, t in enumerate(self._stamps):
                    w.writerow([i, f"{t:.6f}"])

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if exc_type is None:
            self.close()
        elif self._writer is not None:
            self._writer.release()
            self._ctx.__exit__(exc_type, None, None)
