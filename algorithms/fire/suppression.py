"""False-alarm suppression on top of QuickBlaze: our additions, each behind a switch.

Chapter 2 raises the alarm in the frame in which either stream confirms a region. On real CCTV
footage that rule flags moving grey cars (Eq. 2.1 with a small ``tau`` passes any moving grey
surface; the smoke colour rule passes grey asphalt), lighting changes and panning cameras. Three
documented additions answer what users of video fire detectors ask for first; all are off by
default, so :class:`~algorithms.fire.quickblaze.QuickBlazeParams` with its defaults is the
chapter's detector exactly.

- :class:`PersistenceFilter` (``persistence``): an alarm needs a region confirmed, at about the
  same place, in ``k`` of the last ``n`` frames (temporal persistence; de Venancio et al. 2023
  report a temporal check after a detector removing about 60 % of its false positives).
- :class:`SmokeDynamicsParams` (``smoke_dynamics``, used by the smoke stream): a smoke region is
  confirmed only if, over a window, it rises or spreads and it softens the background's edges
  (semi-transparent smoke lowers the gradient energy of what is behind it, as in Toreyin et al.'s
  wavelet-energy test; a car keeps or adds edges and neither rises nor spreads).
- :class:`GlobalChangeGuard` (``global_change``): a frame in which most of the image changes at
  once (lights switched, auto-exposure, a cloud) or the camera moves (panning, swaying,
  shaking: the median motion of a grid of tracked points), and the few frames after it, raise
  no alarm.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import BYTE, NON_NEGATIVE, NON_NEGATIVE_INT, POSITIVE_INT, UNIT, validated
from algorithms.errors import ValidationError
from algorithms.types import BoundingBox

__all__ = ["GlobalChangeGuard", "GlobalChangeParams", "PersistenceFilter", "PersistenceParams",
           "SmokeDynamicsParams", "SuppressionParams", "box_cells", "box_edge_energy", "cell_grid",
           "edge_energy"]


@dataclass(frozen=True, kw_only=True)
@validated(frames=POSITIVE_INT, window=POSITIVE_INT, cell_px=POSITIVE_INT)
class PersistenceParams:
    """Alarm persistence: a region confirmed in ``frames`` of the last ``window`` frames.

    Attributes
    ----------
    enabled : bool
        Off: the chapter's rule (an alarm in every frame with a confirmed region).
    frames, window : int
        ``k`` and ``n`` (k <= n). A region counts for a place when its box covers the place's
        grid cell or a neighbouring one, so a flickering flame that shifts by a few pixels
        still persists.
    cell_px : int
        Side of the grid cells, analysis-size pixels.
    """

    enabled: bool = False
    frames: int = 5
    window: int = 8
    cell_px: int = 16

    def __post_init__(self) -> None:
        if self.frames > self.window:
            raise ValidationError(f"PersistenceParams.frames: expected at most window "
                                  f"({self.window}), got {self.frames}")


@dataclass(frozen=True, kw_only=True)
@validated(window_frames=POSITIVE_INT, min_growth=NON_NEGATIVE, min_rise_px=NON_NEGATIVE,
           max_edge_ratio=NON_NEGATIVE, texture_min=NON_NEGATIVE, textured_fraction=UNIT,
           background_rate=UNIT)
class SmokeDynamicsParams:
    """Smoke must rise or spread, and soften edges, over a window (our addition).

    Attributes
    ----------
    enabled : bool
        Off: the chapter's turbulence test alone confirms a smoke region (2.2.7).
    window_frames : int
        Frames of the region's life the test looks back over (the region must have lived that
        long; this is the delay the test adds).
    min_growth : float
        Spread: the median area of the region's box over the window's second half, divided by
        that over its first half, minus 1, must reach this ...
    min_rise_px : float
        ... or the median top of the box must have moved up by this many pixels between the
        halves (analysis size).
    max_edge_ratio : float
        Edge softening (Toreyin et al.'s drop of high-frequency energy where the background has
        edges): over the pixels of the region's box where a slowly updated background is
        textured, the mean gradient magnitude of the frame divided by the background's must
        not exceed this (averaged over the window). Smoke veils the edges behind it; a car or
        a person brings its own.
    texture_min : float
        A background pixel is textured when its gradient magnitude reaches this (grey levels
        per pixel).
    textured_fraction : float
        The edge test abstains (passes) where less of the box than this is textured: over a
        plain sky or wall there are no edges to veil.
    background_rate : float
        Update rate of the edge background where no smoke candidate lies.
    """

    enabled: bool = False
    window_frames: int = 8
    min_growth: float = 0.15
    min_rise_px: float = 2.0
    max_edge_ratio: float = 1.0
    texture_min: float = 4.0
    textured_fraction: float = 0.1
    background_rate: float = 0.05


@dataclass(frozen=True, kw_only=True)
@validated(pixel_change=BYTE, max_changed_fraction=UNIT, max_mean_shift=BYTE,
           hold_frames=NON_NEGATIVE_INT, max_camera_shift_px=NON_NEGATIVE,
           camera_grid_px=POSITIVE_INT, camera_min_textured=UNIT)
class GlobalChangeParams:
    """Guard against changes of the whole image (our addition).

    Attributes
    ----------
    enabled : bool
    pixel_change : float
        A pixel changed when its intensity moved by more than this since the previous frame.
    max_changed_fraction : float
        A frame with more changed pixels than this fraction of the image is a global change.
    max_mean_shift : float
        ... as is one whose mean intensity moved by more than this (grey levels).
    hold_frames : int
        Frames after a global change that raise no alarm either (the streams' motion maps need
        two frames to settle).
    max_camera_shift_px : float
        ... as is one in which the camera moved: the median displacement of a grid of points
        tracked from the previous frame (pyramidal Lucas-Kanade at half the analysis size)
        exceeds this many analysis-size pixels. QuickBlaze assumes a fixed camera; on a
        panning, swaying or shaking one every edge moves. A fixed camera's traffic moves few
        of the grid's points, so their median stays near 0. 0 switches this test off.
    camera_grid_px : int
        Spacing of the tracked points (half-size pixels).
    camera_min_textured : float
        The camera test abstains unless this fraction of the grid's points is textured enough
        to track (a flat scene shows no camera motion; its few textured points may be the fire).
    """

    enabled: bool = False
    pixel_change: float = 15.0
    max_changed_fraction: float = 0.25
    max_mean_shift: float = 6.0
    hold_frames: int = 5
    max_camera_shift_px: float = 0.5
    camera_grid_px: int = 12
    camera_min_textured: float = 0.25


@dataclass(frozen=True, kw_only=True)
class SuppressionParams:
    """The three additions (all off by default: the chapter's detector)."""

    persistence: PersistenceParams = field(default_factory=PersistenceParams)
    smoke_dynamics: SmokeDynamicsParams = field(default_factory=SmokeDynamicsParams)
    global_change: GlobalChangeParams = field(default_factory=GlobalChangeParams)


def cell_grid(size: tuple[int, int], cell_px: int) -> tuple[int, int]:
    """``(rows, cols)`` of the persistence grid over an image of ``size = (width, height)``."""
    return math.ceil(size[1] / cell_px), math.ceil(size[0] / cell_px)


def box_cells(box: BoundingBox, cell_px: int, shape: tuple[int, int]) -> tuple[slice, slice]:
    """The grid cells a box covers, grown by one cell on every side (clipped to the grid)."""
    x0, y0, x1, y1 = box.xyxy
    gh, gw = shape
    return (slice(max(0, int(y0 // cell_px) - 1), min(gh, math.ceil(y1 / cell_px) + 1)),
            slice(max(0, int(x0 // cell_px) - 1), min(gw, math.ceil(x1 / cell_px) + 1)))


class PersistenceFilter:
    """Keeps the regions that persisted ``k`` of the last ``n`` frames at their place.

    Parameters
    ----------
    params : PersistenceParams
    size : (int, int)
        ``(width, height)`` of the images the boxes are in.
    """

    def __init__(self, params: PersistenceParams, size: tuple[int, int]) -> None:
        self.p = params
        self._shape = cell_grid(size, params.cell_px)
        self._marks: deque[NDArray[np.int32]] = deque()
        self._counts = np.zeros(self._shape, np.int32)

    def update(self, boxes: list[BoundingBox]) -> list[bool]:
        """Record this frame's confirmed boxes; for each, whether it has persisted."""
        mark = np.zeros(self._shape, np.int32)
        cells = [box_cells(b, self.p.cell_px, self._shape) for b in boxes]
        for ys, xs in cells:
            mark[ys, xs] = 1
        self._marks.append(mark)
        self._counts += mark
        if len(self._marks) > self.p.window:
            self._counts -= self._marks.popleft()
        return [bool(self._counts[ys, xs].max(initial=0) >= self.p.frames) for ys, xs in cells]


class GlobalChangeGuard:
    """Says which frames follow a change of the whole image (see :class:`GlobalChangeParams`)."""

    def __init__(self, params: GlobalChangeParams) -> None:
        self.p = params
        self._prev: NDArray[np.float32] | None = None
        self._prev_half: NDArray[np.uint8] | None = None
        self._points: NDArray[np.float32] | None = None
        self._hold = 0

    def camera_shift(self, half: NDArray[np.uint8]) -> float:
        """Median displacement (analysis-size pixels) of the grid points since the last frame."""
        prev, self._prev_half = self._prev_half, half
        if prev is None:
            return 0.0
        if self._points is None:
            g = self.p.camera_grid_px
            ys, xs = np.mgrid[g // 2:half.shape[0]:g, g // 2:half.shape[1]:g]
            self._points = np.stack([xs.ravel(), ys.ravel()], 1).astype(
                np.float32).reshape(-1, 1, 2)
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(prev, half, self._points, None,
                                                  winSize=(9, 9), maxLevel=2,
                                                  minEigThreshold=1e-3)
        ok = status.ravel() == 1  # textured points only (the eigenvalue test)
        if ok.mean() < self.p.camera_min_textured:  # too little to see: no evidence of motion
            return 0.0
        d = (nxt - self._points).reshape(-1, 2)[ok]
        return 2.0 * float(np.hypot(*np.median(d, axis=0)))

    def update(self, intensity: NDArray[np.float32]) -> bool:
        """True when this frame must raise no alarm."""
        p = self.p
        prev, self._prev = self._prev, intensity
        moved = 0.0
        if p.max_camera_shift_px > 0:
            h, w = intensity.shape
            half = cv2.resize(intensity, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
            moved = self.camera_shift(half.astype(np.uint8))
        if prev is None:
            return False
        d = cv2.absdiff(intensity, prev)
        changed = cv2.countNonZero((d > p.pixel_change).view(np.uint8)) / d.size
        shift = abs(float(cv2.mean(intensity)[0]) - float(cv2.mean(prev)[0]))
        if changed > p.max_changed_fraction or shift > p.max_mean_shift or \
                (p.max_camera_shift_px > 0 and moved > p.max_camera_shift_px):
            self._hold = p.hold_frames
            return True
        if self._hold > 0:
            self._hold -= 1
            return True
        return False


def box_edge_energy(intensity: NDArray[np.float32], x: int, y: int, w: int, h: int
                    ) -> NDArray[np.float32]:
    """:func:`edge_energy` of the whole image, cut to the box ``x, y, w, h``.

    Computed on the box and a one-pixel margin only; the 3x3 Sobel needs no more, so the result
    is the same.
    """
    ih, iw = intensity.shape
    x0, y0, x1, y1 = max(0, x - 1), max(0, y - 1), min(iw, x + w + 1), min(ih, y + h + 1)
    e = edge_energy(intensity[y0:y1, x0:x1])
    return e[y - y0:y - y0 + h, x - x0:x - x0 + w]


def edge_energy(intensity: NDArray[np.float32]) -> NDArray[np.float32]:
    """Gradient magnitude ``|dI/dx| + |dI/dy|`` (3x3 Sobel, scaled to grey levels per pixel)."""
    gx = cv2.Sobel(intensity, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(intensity, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    return np.abs(gx) + np.abs(gy)
