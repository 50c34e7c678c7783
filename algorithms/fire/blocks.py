"""The blocks of QuickBlaze (dissertation 2.2, Figure 2.1), each a pure function or small class.

Colour balancing (2.2.1), motion maps with the flame stream's adaptive background and threshold
and the smoke stream's static ones (2.2.2, Eqs. 2.1-2.3), the flame and smoke colour models
(2.2.3), morphology (2.2.4), region birth and association (2.2.5), flame growth-rate and
flow-rate analysis (2.2.6, Eqs. 2.4-2.6) and smoke colour-change and turbulence analysis
(2.2.7). Parameters default to Table 2.1.

Images are (H, W, 3) uint8 RGB; masks are (H, W) bool.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import BYTE, NON_NEGATIVE, POSITIVE_INT, UNIT, Interval, check_rgb, validated
from algorithms.cvtypes import f32, i32, u8
from algorithms.types import BoundingBox

__all__ = [
    "FlameColorParams",
    "FlameMorphologyParams",
    "FlowRateParams",
    "GrowthParams",
    "MotionParams",
    "RegionTracker",
    "SmokeColorParams",
    "SmokeMorphologyParams",
    "SmokeTurbulenceParams",
    "TrackedRegion",
    "flame_color_mask",
    "flame_color_pixels",
    "flame_morphology",
    "frame_difference",
    "gray_world",
    "hsi_saturation",
    "mask_window",
    "motion_map",
    "smoke_color_mask",
    "smoke_color_pixels",
    "smoke_morphology",
    "update_flame_background",
    "update_flame_background_inplace",
]


# --------------------------------------------------------------------------------------------
# parameters (Table 2.1)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(flame_initial_threshold=BYTE, smoke_threshold=BYTE,
           alpha=Interval(0.0, 1.0, low_open=True), flame_min_threshold=BYTE)
class MotionParams:
    """Motion detection (2.2.2).

    Attributes
    ----------
    flame_initial_threshold : float
        ``T(x, y, 0)`` of the flame stream's adaptive threshold (Table 2.1 row 1: 40).
    smoke_threshold : float
        The smoke stream's constant threshold ``tau`` (row 2: 40).
    alpha : float
        Background and threshold update ratio of Eqs. 2.2-2.3 (row 3: 0.02).
    flame_min_threshold : float
        Our addition (0: the chapter): a floor under the adaptive threshold where Eq. 2.1 is
        applied. Eq. 2.3 drives ``T`` towards the frame-to-background difference, which on a
        static sky or wall is almost zero, so that compression noise, a slow pan or a slow
        lighting change then count as motion; the floor keeps a minimum change.
    """

    flame_initial_threshold: float = 40.0
    smoke_threshold: float = 40.0
    alpha: float = 0.02
    flame_min_threshold: float = 0.0


@dataclass(frozen=True, kw_only=True)
@validated(red_threshold=BYTE, saturation_threshold=UNIT, intensity_threshold=BYTE)
class FlameColorParams:
    """Flame colour model (2.2.3, after Chen et al. 2006).

    Attributes
    ----------
    red_threshold : int
        ``R_T`` (Table 2.1 row 4: 230).
    saturation_threshold : float
        ``S_T`` (row 5: 0.7), HSI saturation in [0, 1].
    intensity_threshold : int
        ``I_T`` (row 6: 150), HSI intensity ``(R + G + B) / 3``.
    """

    red_threshold: int = 230
    saturation_threshold: float = 0.7
    intensity_threshold: int = 150


@dataclass(frozen=True, kw_only=True)
@validated(channel_difference=BYTE)
class SmokeColorParams:
    """Smoke colour model (Celik et al. 2007): all channel differences below ``T`` (row 8: 10)."""

    channel_difference: int = 10


@dataclass(frozen=True, kw_only=True)
@validated(close_size=POSITIVE_INT, open_size=POSITIVE_INT,
           min_perimeter_px=NON_NEGATIVE)
class FlameMorphologyParams:
    """2.2.4: closing with a 5x5 vertical element, opening with 3x3, small-perimeter removal."""

    close_size: int = 5
    open_size: int = 3
    min_perimeter_px: float = 16.0


@dataclass(frozen=True, kw_only=True)
@validated(size=POSITIVE_INT, min_perimeter_px=NON_NEGATIVE)
class SmokeMorphologyParams:
    """2.2.4: 3x3 dilation then erosion, small-perimeter removal."""

    size: int = 3
    min_perimeter_px: float = 16.0


@dataclass(frozen=True, kw_only=True)
@validated(frames=POSITIVE_INT)
class GrowthParams:
    """Growth-rate analysis (2.2.6): ``n`` frames after a flame region's birth.

    Attributes
    ----------
    frames : int
        The window ``n``.
    repeat_windows : bool
        The chapter analyses the ``n`` frames after a region's birth and leaves open what
        becomes of a region that is not confirmed then but lives on (a small fire that grew
        slowly in its first ``n`` frames). True: analyse it again over each following window
        of ``n`` frames, from its box at the window's start. False: judge it once, as the
        text can also be read.
    """

    frames: int = 8
    repeat_windows: bool = True


@dataclass(frozen=True, kw_only=True)
@validated(growth_threshold=NON_NEGATIVE, frames=POSITIVE_INT, max_corners=POSITIVE_INT,
           quality=Interval(0.0, 1.0, low_open=True), min_distance_px=NON_NEGATIVE)
class FlowRateParams:
    """Flow-rate analysis (2.2.6, Eqs. 2.4-2.6).

    Attributes
    ----------
    growth_threshold : float
        ``F_T`` (Table 2.1 row 7: 10): ``F_v`` of Eq. 2.6, the mean growth of the average
        feature flow over the window (pixels per frame at the analysis size), must exceed it.
    frames : int
        The window ``n``.
    max_corners, quality, min_distance_px : Shi-Tomasi feature parameters.
    """

    growth_threshold: float = 10.0
    frames: int = 8
    max_corners: int = 50
    quality: float = 0.01
    min_distance_px: float = 2.0


@dataclass(frozen=True, kw_only=True)
@validated(max_color_change=NON_NEGATIVE, omega_threshold=NON_NEGATIVE,
           window_frames=POSITIVE_INT, min_area_px=NON_NEGATIVE)
class SmokeTurbulenceParams:
    """Smoke colour change and turbulence (2.2.7).

    Attributes
    ----------
    max_color_change : int
        ``C_max`` (row 9: 60).
    omega_threshold : float
        Threshold of the cumulative ``dOmega/dt`` (row 10: 2.0).
    window_frames : int
        ``Delta t`` (row 11: 3).
    min_area_px : float
        ``Delta A`` (row 12: 100).
    """

    max_color_change: int = 60
    omega_threshold: float = 2.0
    window_frames: int = 3
    min_area_px: float = 100.0


# --------------------------------------------------------------------------------------------
# pixel blocks
# --------------------------------------------------------------------------------------------


def gray_world(rgb: NDArray[np.uint8], min_mean: float = 1.0) -> NDArray[np.uint8]:
    """Gray-world colour balance (2.2.1): scale each plane so its mean equals the frame's mean.

    Values are clamped at 255. A plane whose mean is below ``min_mean`` (an all-dark frame or
    an absent channel) is left unscaled rather than divided by almost zero.
    """
    check_rgb("rgb", rgb)
    means = np.array(cv2.mean(rgb)[:3])
    gray = float(means.mean())
    if gray < min_mean:
        return rgb.copy()
    scale = np.where(means >= min_mean, gray / np.maximum(means, 1e-9), 1.0)
    # per-channel scaling with saturation at 255 (cv2.multiply saturates and rounds)
    return u8(cv2.transform(rgb, np.diag(scale).astype(np.float32)))  # saturates at 255


def frame_difference(i0: NDArray, i1: NDArray, i2: NDArray) -> NDArray[np.float32]:
    """``min(|I_t - I_{t-1}|, |I_t - I_{t-2}|)``, the frame-difference half of Eq. 2.1."""
    i0, i1, i2 = (np.asarray(a, np.float32) for a in (i0, i1, i2))
    return f32(cv2.min(cv2.absdiff(i0, i1), cv2.absdiff(i0, i2)))


def motion_map(i0: NDArray, i1: NDArray, i2: NDArray, background: NDArray,
               threshold: NDArray | float, *, frame_diff: NDArray[np.float32] | None = None
               ) -> NDArray[np.bool_]:
    """Motion map F of Eq. 2.1.

    Moving where ``|I_t - I_{t-1}|``, ``|I_t - I_{t-2}|`` and ``|I_t - B|`` all exceed ``T``
    (intensity images, float), i.e. where the smallest of the three exceeds it.
    ``frame_diff``: :func:`frame_difference` of the same three frames, when the caller has it
    (QuickBlaze's two streams share it; their backgrounds differ).
    """
    i0, background = (np.asarray(a, np.float32) for a in (i0, background))
    if frame_diff is None:
        frame_diff = frame_difference(i0, i1, i2)
    return cv2.min(frame_diff, cv2.absdiff(i0, background)) > threshold


def update_flame_background(background: NDArray[np.float32], threshold: NDArray[np.float32],
                            intensity: NDArray, moving: NDArray[np.bool_], alpha: float
                            ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Eqs. 2.2-2.3: the flame stream's background and threshold, updated where stationary.

    The text says the background "is dynamically updated for pixels considered stationary";
    the printed condition of Eq. 2.2 reads ``F = 1``. We follow the text (and Collins et al.'s
    VSAM model the equation comes from): ``B <- alpha B + (1 - alpha) I`` and
    ``T <- alpha T + (1 - alpha) |I - B|`` where the pixel is not moving, unchanged elsewhere.
    Returns new arrays (the inputs are not modified).
    """
    b = np.array(background, np.float32)
    t = np.array(threshold, np.float32)
    update_flame_background_inplace(b, t, intensity, moving, alpha)
    return b, t


def update_flame_background_inplace(background: NDArray[np.float32],
                                    threshold: NDArray[np.float32], intensity: NDArray,
                                    moving: NDArray[np.bool_], alpha: float) -> None:
    """:func:`update_flame_background` into ``background`` and ``threshold`` themselves.

    They must be contiguous float32 arrays the caller owns (the flame stream's: two copies a
    frame saved).
    """
    i = np.asarray(intensity, np.float32)
    still = (~np.asarray(moving, bool)).view(np.uint8)
    # accumulateWeighted: dst <- (1 - a) dst + a src where mask, with a = 1 - alpha
    cv2.accumulateWeighted(i, background, 1.0 - alpha, still)
    cv2.accumulateWeighted(cv2.absdiff(i, background), threshold, 1.0 - alpha, still)


def hsi_saturation(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """HSI saturation ``1 - 3 min(R, G, B) / (R + G + B)`` in [0, 1] (0 for black)."""
    r, g, b = (c.astype(np.float32) for c in cv2.split(rgb))
    s = r + g + b
    m = np.minimum(np.minimum(r, g), b)
    return np.where(s > 0, 1.0 - 3.0 * m / np.maximum(s, 1e-6), 0.0).astype(np.float32)


def flame_color_pixels(px: NDArray[np.uint8], p: FlameColorParams) -> NDArray[np.bool_]:
    """The flame colour rules of 2.2.3 on an ``(N, 3)`` array of RGB pixels."""
    r, g, b = (px[:, k].astype(np.float32) for k in range(3))
    total = r + g + b
    # S = 1 - 3 min / (R + G + B) >= (255 - R) S_T / R_T, written without the division
    k = p.saturation_threshold / p.red_threshold
    m = np.minimum(np.minimum(r, g), b)
    sat_ok = (total - 3.0 * m) >= k * (255.0 - r) * total
    return ((r >= g) & (g > b) & (r > p.red_threshold) & sat_ok
            & (total > 3 * p.intensity_threshold) & (total > 0))


def flame_color_mask(rgb: NDArray[np.uint8], p: FlameColorParams) -> NDArray[np.bool_]:
    """2.2.3: ``R >= G > B``, ``R > R_T``, ``S >= (255 - R) S_T / R_T`` and ``I > I_T``."""
    return flame_color_pixels(rgb.reshape(-1, 3), p).reshape(rgb.shape[:2])


def smoke_color_pixels(px: NDArray[np.uint8], p: SmokeColorParams) -> NDArray[np.bool_]:
    """The smoke colour rule of 2.2.3 on an ``(N, 3)`` array of RGB pixels."""
    c = px.astype(np.int16)
    t = p.channel_difference
    return ((np.abs(c[:, 0] - c[:, 1]) < t) & (np.abs(c[:, 1] - c[:, 2]) < t)
            & (np.abs(c[:, 0] - c[:, 2]) < t))


def smoke_color_mask(rgb: NDArray[np.uint8], p: SmokeColorParams) -> NDArray[np.bool_]:
    """2.2.3 (Celik et al. 2007): ``|R - G|, |G - B|, |R - B| < T``."""
    r, g, b = cv2.split(rgb)
    t = p.channel_difference
    return ((cv2.absdiff(r, g) < t) & (cv2.absdiff(g, b) < t) & (cv2.absdiff(r, b) < t))


def _vertical_element(n: int) -> NDArray[np.uint8]:
    """An n x n element favouring vertical connections.

    The centre column plus a central 3-wide band in the middle rows (flames spread vertically).
    """
    k = np.zeros((n, n), np.uint8)
    k[:, n // 2] = 1
    k[n // 4: n - n // 4, max(0, n // 2 - 1): n // 2 + 2] = 1
    return k


def _remove_small_perimeter(mask: NDArray[np.uint8], min_perimeter: float) -> NDArray[np.bool_]:
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = np.zeros_like(mask)
    keep = [c for c in contours if cv2.arcLength(c, True) >= min_perimeter]
    if keep:
        cv2.drawContours(out, keep, -1, 1, thickness=cv2.FILLED)
    return out.astype(bool) & mask.astype(bool)


def mask_window(m8: NDArray[np.uint8], margin: int) -> tuple[slice, slice] | None:
    """Rows and columns of a mask's bounding rectangle grown by ``margin`` (within the image).

    None when the mask is empty.
    """
    x, y, w, h = cv2.boundingRect(m8)
    if w == 0:
        return None
    hh, ww = m8.shape
    return (slice(max(0, y - margin), min(hh, y + h + margin)),
            slice(max(0, x - margin), min(ww, x + w + margin)))


def flame_morphology(mask: NDArray[np.bool_], p: FlameMorphologyParams) -> NDArray[np.bool_]:
    """2.2.4 for flame: closing (5x5 vertical element), opening (3x3), small-perimeter removal.

    Run on the candidates' bounding rectangle grown by twice the elements' sizes: a closing and
    an opening reach no further (and the contour pass needs a clear one-pixel border), so the
    result equals the whole frame's.
    """
    m = np.ascontiguousarray(mask).astype(np.uint8)
    out = np.zeros(mask.shape, bool)
    win = mask_window(m, 2 * (p.close_size + p.open_size))
    if win is None:
        return out
    rows, cols = win
    sub = u8(cv2.morphologyEx(m[rows, cols], cv2.MORPH_CLOSE, _vertical_element(p.close_size)))
    sub = u8(cv2.morphologyEx(sub, cv2.MORPH_OPEN, np.ones((p.open_size, p.open_size),
                                                           np.uint8)))
    out[rows, cols] = _remove_small_perimeter(sub, p.min_perimeter_px)
    return out


def smoke_morphology(mask: NDArray[np.bool_], p: SmokeMorphologyParams) -> NDArray[np.bool_]:
    """2.2.4 for smoke: 3x3 dilation then erosion, small-perimeter removal.

    On the candidates' bounding rectangle grown by twice the element's size, as
    :func:`flame_morphology` (the same result as the whole frame's).
    """
    m = np.ascontiguousarray(mask).astype(np.uint8)
    out = np.zeros(mask.shape, bool)
    win = mask_window(m, 2 * p.size + 2)
    if win is None:
        return out
    rows, cols = win
    k = np.ones((p.size, p.size), np.uint8)
    sub = u8(cv2.erode(cv2.dilate(m[rows, cols], k), k))
    out[rows, cols] = _remove_small_perimeter(sub, p.min_perimeter_px)
    return out


# --------------------------------------------------------------------------------------------
# regions (2.2.5)
# --------------------------------------------------------------------------------------------


@dataclass
class TrackedRegion:
    """A candidate region followed from its birth.

    Attributes
    ----------
    id : int
    born : int
        Frame index of its birth.
    birth_box : BoundingBox
    local_mask : (h, w) bool ndarray
        Its pixels in the latest frame, inside ``rect``.
    age : int
        Frames it has been associated since birth.
    history : dict
        Per-analysis state (growth counts, flow rates, irregularity).
    rect : (int, int, int, int)
        ``(x, y, w, h)`` of the current pixels.
    frame_shape : (int, int)
        ``(H, W)`` of the frames.
    """

    id: int
    born: int
    birth_box: BoundingBox
    local_mask: NDArray[np.bool_]
    age: int = 0
    history: dict = field(default_factory=dict)
    rect: tuple[int, int, int, int] = (0, 0, 0, 0)
    frame_shape: tuple[int, int] = (0, 0)

    @property
    def box(self) -> BoundingBox:
        """Bounding box of the current pixels."""
        return BoundingBox(*(float(v) for v in self.rect))

    @property
    def mask(self) -> NDArray[np.bool_]:
        """Its pixels in the latest frame, a whole-frame (H, W) mask (made when asked for)."""
        out = np.zeros(self.frame_shape, bool)
        x, y, w, h = self.rect
        out[y:y + h, x:x + w] = self.local_mask
        return out

    def crop(self, margin: int = 1) -> NDArray[np.bool_]:
        """The mask inside the current rectangle grown by ``margin`` (within the image)."""
        x, y, w, h = self.rect
        hh, ww = self.frame_shape
        x0, y0 = max(0, x - margin), max(0, y - margin)
        out = np.zeros((min(hh, y + h + margin) - y0, min(ww, x + w + margin) - x0), bool)
        out[y - y0:y - y0 + h, x - x0:x - x0 + w] = self.local_mask
        return out


class RegionTracker:
    """Birth and association of candidate regions by mask overlap (2.2.5).

    A component of the current mask that overlaps (logical AND) the previous mask of a tracked
    region continues it; one that overlaps none is newly born. Regions not seen in a frame end.
    """

    def __init__(self) -> None:
        self.regions: list[TrackedRegion] = []
        self._next = 0
        # the previous frame's region ids (-1: none) inside its mask's bounding rectangle
        self._prev_ids: NDArray[np.int32] | None = None
        self._prev_rect = (0, 0, 0, 0)

    def _previous_ids(self, rx: int, ry: int, rw: int, rh: int) -> NDArray[np.int32] | None:
        """The previous frame's region ids inside this rectangle (None: no overlap at all)."""
        if self._prev_ids is None:
            return None
        px, py, pw, ph = self._prev_rect
        x0, y0 = max(rx, px), max(ry, py)
        x1, y1 = min(rx + rw, px + pw), min(ry + rh, py + ph)
        if x0 >= x1 or y0 >= y1:
            return None
        prev = np.full((rh, rw), -1, np.int32)
        prev[y0 - ry:y1 - ry, x0 - rx:x1 - rx] = self._prev_ids[y0 - py:y1 - py, x0 - px:x1 - px]
        return prev

    def update(self, mask: NDArray[np.bool_], frame: int) -> list[TrackedRegion]:
        """Associate this frame's components; returns the live regions."""
        m8 = mask.view(np.uint8) if mask.dtype == np.bool_ else mask.astype(np.uint8)
        # label inside the mask's bounding rectangle only (candidates are local; OpenCV's
        # statistics pass costs time in proportion to the image it is given). The rectangle
        # starts on even coordinates: OpenCV labels 2x2 blocks, and this alignment keeps the
        # label order, hence region ids and ties, those of labelling the whole frame.
        rx, ry, rw, rh = cv2.boundingRect(m8)
        if rw == 0:  # nothing this frame: every region ends
            self.regions, self._prev_ids = [], None
            return []
        rw, rh, rx, ry = rw + rx % 2, rh + ry % 2, rx - rx % 2, ry - ry % 2
        n, cc_labels, stats, _ = cv2.connectedComponentsWithStats(m8[ry:ry + rh, rx:rx + rw],
                                                                  connectivity=8)
        labels = i32(cc_labels)
        # overlaps of this frame's components with the previous regions, in one pass
        prev = self._previous_ids(rx, ry, rw, rh)
        owner_of: dict[int, int] = {}
        if prev is not None and n > 1:
            both = (labels > 0) & (prev >= 0)
            if both.any():  # the lowest previous id each component overlaps wins
                none = np.iinfo(np.int32).max
                lowest = np.full(n, none, np.int32)
                np.minimum.at(lowest, labels[both], prev[both])
                owner_of = {k: rid for k, rid in enumerate(lowest.tolist()) if rid != none}
        by_id = {r.id: r for r in self.regions}
        live: list[TrackedRegion] = []
        used: set[int] = set()
        ids = np.full((rh, rw), -1, np.int32)
        shape = (int(mask.shape[0]), int(mask.shape[1]))
        for k, (x, y, w, h, _) in enumerate(stats.tolist()[1:], start=1):
            comp = labels[y:y + h, x:x + w] == k
            rid = owner_of.get(k)
            if rid is not None and rid in by_id and rid not in used:
                owner = by_id[rid]
                owner.local_mask = comp
                owner.age += 1
            else:
                owner = TrackedRegion(self._next, frame, BoundingBox(x + rx, y + ry, w, h), comp,
                                      frame_shape=shape)
                self._next += 1
            owner.rect = (x + rx, y + ry, w, h)
            used.add(owner.id)
            live.append(owner)
            ids[y:y + h, x:x + w][comp] = owner.id
        self.regions = live
        self._prev_ids, self._prev_rect = ids, (rx, ry, rw, rh)
        return live


# --------------------------------------------------------------------------------------------
# flame analyses (2.2.6)
# --------------------------------------------------------------------------------------------


def growth_counts(candidates: NDArray[np.bool_], birth_box: BoundingBox, step: int
                  ) -> dict[str, int]:
    """Candidate pixels in the ring ``step`` pixels around the birth box, by direction.

    The ring is the birth box grown by ``step`` pixels minus the box grown by ``step - 1``;
    pixels above the box count as up, below as down, and beside it (within its rows) as left or
    right; corners go to up or down.
    """
    h, w = candidates.shape
    x0, y0, x1, y1 = (int(round(v)) for v in birth_box.xyxy)
    out = {"up": 0, "down": 0, "left": 0, "right": 0}
    ox0, oy0, ox1, oy1 = x0 - step, y0 - step, x1 + step, y1 + step
    ix0, iy0, ix1, iy1 = x0 - step + 1, y0 - step + 1, x1 + step - 1, y1 + step - 1

    def count(a: int, b: int, c: int, d: int) -> int:
        a, b, c, d = max(0, a), max(0, b), min(w, c), min(h, d)
        return int(candidates[b:d, a:c].sum()) if a < c and b < d else 0

    out["up"] = count(ox0, oy0, ox1, iy0)
    out["down"] = count(ox0, iy1, ox1, oy1)
    out["left"] = count(ox0, iy0, ix0, iy1)
    out["right"] = count(ix1, iy0, ox1, iy1)
    return out


def mean_flow(prev_gray: NDArray[np.uint8], gray: NDArray[np.uint8], mask: NDArray[np.bool_],
              p: FlowRateParams, rect: tuple[int, int, int, int] | None = None) -> float | None:
    """The F(t) of Eqs. 2.4-2.5.

    Average pyramidal Lucas-Kanade flow magnitude of Shi-Tomasi features in ``mask``, or None
    when no feature is found or tracked. ``rect`` (``x, y, w, h`` of the mask's pixels) saves
    searching for them.
    """
    if rect is None:
        ys, xs = np.nonzero(mask)
        if ys.size == 0:
            return None
        rect = (int(xs.min()), int(ys.min()), int(xs.max() - xs.min()) + 1,
                int(ys.max() - ys.min()) + 1)
    h, w = mask.shape
    m = 12  # room for the flow window and two pyramid levels
    x0, y0 = max(0, rect[0] - m), max(0, rect[1] - m)
    x1, y1 = min(w, rect[0] + rect[2] + m), min(h, rect[1] + rect[3] + m)
    a, b = prev_gray[y0:y1, x0:x1], gray[y0:y1, x0:x1]
    pts = cv2.goodFeaturesToTrack(a, p.max_corners, p.quality, p.min_distance_px,
                                  mask=mask[y0:y1, x0:x1].astype(np.uint8))
    if pts is None or len(pts) == 0:
        return None
    nxt, status, _ = cv2.calcOpticalFlowPyrLK(a, b, pts, None, winSize=(9, 9), maxLevel=2)
    ok = status.ravel() == 1
    if not ok.any():
        return None
    d = (nxt[ok] - pts[ok]).reshape(-1, 2)
    return float(np.mean(np.hypot(d[:, 0], d[:, 1])))


def irregularity(mask: NDArray[np.bool_]) -> tuple[float, float, float]:
    """``(Omega, P, A)``: ``Omega = P / (2 sqrt(pi A))`` of the largest contour (2.2.7)."""
    m8 = mask.astype(np.uint8)
    contours, _ = cv2.findContours(m8, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return 0.0, 0.0, 0.0
    c = max(contours, key=cv2.contourArea)
    a = float(cv2.countNonZero(m8))
    per = float(cv2.arcLength(c, True))
    return (per / (2.0 * math.sqrt(math.pi * a)) if a > 0 else 0.0), per, a
