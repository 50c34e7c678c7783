"""CAMSHIFT tracking with an adaptive similarity threshold and redetection (dissertation 3.2.2).

The method of Basit, Dailey et al. (2014) as the chapter outlines it:

1. initialise CAMSHIFT from a user box: the appearance model is the hue-saturation histogram
   of the box, with low-value and low-saturation pixels masked out;
2. track with CAMSHIFT on the back-projection of the model; at each frame measure the
   Bhattacharyya distance between the model and the tracked region's histogram, and keep a
   running mean and standard deviation of it;
3. suspend tracking when the distance exceeds the adaptive threshold ``mean + k std``;
4. redetect over the whole frame: threshold the back-projection, take connected regions as
   candidates, rank them by similarity to the model and by size against the last tracked size;
5. stop redetection when the best candidate is similar and large enough;
6. run CAMSHIFT from it to confirm; if confirmed, re-initialise tracking, else keep redetecting.

Per frame :meth:`CamshiftTracker.step` returns the phase, the box or ``None`` and the
similarity. The per-frame math (histograms, distance, candidate extraction) is in pure
functions that the tests call directly.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import (
    BYTE_INT,
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    UNIT,
    Interval,
    validated,
)
from algorithms.cvtypes import f32, u8
from algorithms.errors import ValidationError
from algorithms.types import BoundingBox

__all__ = [
    "CamshiftParams",
    "CamshiftTracker",
    "Phase",
    "TrackResult",
    "bhattacharyya",
    "hs_histogram",
    "redetection_candidates",
]


class Phase(enum.Enum):
    """What the tracker is doing this frame."""

    TRACKING = "tracking"
    REDETECTING = "redetecting"
    CONFIRMING = "confirming"


@dataclass(frozen=True, kw_only=True)
@validated(hue_bins=Interval(1, 180, integer=True), sat_bins=Interval(1, 256, integer=True),
           min_value=BYTE_INT, min_saturation=BYTE_INT, background_margin=NON_NEGATIVE,
           backprojection_gain=POSITIVE, backprojection_blur_px=NON_NEGATIVE_INT,
           camshift_iterations=POSITIVE_INT, threshold_k=NON_NEGATIVE, threshold_floor=UNIT,
           threshold_ceiling=UNIT, warmup_frames=NON_NEGATIVE_INT,
           backprojection_threshold=BYTE_INT, min_candidate_area_px=NON_NEGATIVE_INT,
           size_weight=NON_NEGATIVE, confirm_frames=POSITIVE_INT,
           max_box_growth=Interval(1.0), refine_margin=NON_NEGATIVE,
           refine_margin_vertical=NON_NEGATIVE, refine_level=BYTE_INT, refine_min_fill=UNIT,
           confirm_tolerance=Interval(1.0), redetection_threshold=UNIT)
class CamshiftParams:
    """Parameters of the tracker (dissertation 3.2.2; Basit, Dailey et al. 2014).

    Attributes
    ----------
    hue_bins, sat_bins : int
        Bins of the hue-saturation appearance histogram.
    min_value, min_saturation : int
        Pixels darker or greyer than this (0..255) are masked out of histograms and
        back-projections: their hue is meaningless.
    backprojection_gain : float
        The back-projection is the model scaled so that bins holding at least
        ``1 / gain`` of the largest bin saturate: every colour of the target (shirt, trousers)
        counts fully, so the CAMSHIFT window covers the whole person and not its dominant colour.
    backprojection_blur_px : int
        Box filter over the back-projection against sensor-noise speckle (0 = none).
    background_margin : float
        The back-projection model is background-weighted (Comaniciu, Ramesh & Meer 2003): bins
        common in a ring this many box sizes around the initial box are down-weighted, so that
        the background inside the user's box (grass between the legs) is not tracked.
    camshift_iterations : int
        Mean-shift iterations per frame.
    threshold_k : float
        Tracking is suspended when the Bhattacharyya distance exceeds ``mean + k std`` of the
        distances seen while tracking.
    threshold_floor, threshold_ceiling : float
        Bounds of the adaptive threshold (distances are in [0, 1]).
    warmup_frames : int
        Frames of tracking before the adaptive threshold is used (the floor applies before).
    backprojection_threshold : int
        Back-projection level (0..255) that makes a pixel part of a redetection candidate.
    min_candidate_area_px : int
        Smaller candidate regions are ignored.
    size_weight : float
        Weight of the size term in the candidate ranking (0 = similarity only).
    confirm_frames : int
        Consecutive CAMSHIFT frames whose distance must stay under the threshold to confirm.
    max_box_growth : float
        A tracked box growing by more than this factor in one frame is treated as drift.
    refine_margin, refine_margin_vertical, refine_level, refine_min_fill : float, int
        The reported box is the extent of back-projection above ``refine_level`` inside the
        CAMSHIFT window grown by ``refine_margin`` (sides) and ``refine_margin_vertical`` (top,
        bottom) of its size, counting rows and columns with at least ``refine_min_fill`` of
        the window's width or height set: CAMSHIFT's own window follows the colour mass and
        under-covers a person's limbs. CAMSHIFT itself keeps its window.
    confirm_tolerance : float
        While confirming a redetected region the larger of the adaptive and the redetection
        threshold is multiplied by this.
    redetection_threshold : float
        A candidate is accepted when its distance is below the larger of this and the adaptive
        threshold (CAMSHIFT confirmation follows, so redetection may be lenient).
    """

    hue_bins: int = 16
    sat_bins: int = 16
    min_value: int = 15
    min_saturation: int = 25
    background_margin: float = 1.0
    backprojection_gain: float = 8.0
    backprojection_blur_px: int = 5
    camshift_iterations: int = 10
    threshold_k: float = 3.0
    threshold_floor: float = 0.5
    threshold_ceiling: float = 0.7
    warmup_frames: int = 20
    backprojection_threshold: int = 40
    min_candidate_area_px: int = 60
    size_weight: float = 0.3
    confirm_frames: int = 1
    max_box_growth: float = 1.8
    refine_margin: float = 0.5
    refine_margin_vertical: float = 0.8
    refine_level: int = 30
    refine_min_fill: float = 0.1
    confirm_tolerance: float = 1.1
    redetection_threshold: float = 0.65

    def __post_init__(self) -> None:
        if self.threshold_floor > self.threshold_ceiling:
            raise ValidationError(f"CamshiftParams.threshold_floor ({self.threshold_floor:g}) "
                                  f"must not exceed threshold_ceiling "
                                  f"({self.threshold_ceiling:g})")


@dataclass(frozen=True)
class TrackResult:
    """One frame's output.

    Attributes
    ----------
    phase : Phase
        The phase the tracker was in while processing this frame.
    box : BoundingBox or None
        The target's box when tracking, else ``None``.
    distance : float or None
        Bhattacharyya distance of the tracked or candidate region to the model (0 = identical).
    threshold : float
        The adaptive threshold in force.
    elapsed_ms : float
        Processing time of this frame.
    """

    phase: Phase
    box: BoundingBox | None
    distance: float | None
    threshold: float
    elapsed_ms: float


def _hsv_mask(hsv: NDArray[np.uint8], p: CamshiftParams) -> NDArray[np.uint8]:
    return u8(cv2.inRange(hsv, (0, p.min_saturation, p.min_value), (180, 256, 256)))


def _hsv(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """OpenCV HSV (hue 0..179) of an RGB image."""
    return u8(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV))


def hs_histogram(hsv: NDArray[np.uint8], mask: NDArray[np.uint8] | None,
                 p: CamshiftParams) -> NDArray[np.float32]:
    """Normalised hue-saturation histogram (sums to 1; all zeros if no pixel is usable).

    Parameters
    ----------
    hsv : (H, W, 3) uint8 ndarray
        OpenCV HSV (hue 0..179).
    mask : (H, W) uint8 ndarray or None
        Pixels to count (in addition to the value/saturation mask).
    """
    m = _hsv_mask(hsv, p)
    if mask is not None:
        m = u8(cv2.bitwise_and(m, mask))
    hist = f32(cv2.calcHist([hsv], [0, 1], m, [p.hue_bins, p.sat_bins], [0, 180, 0, 256]))
    s = float(hist.sum())
    return hist / s if s > 0 else hist


def bhattacharyya(h1: NDArray[np.float32], h2: NDArray[np.float32]) -> float:
    """Bhattacharyya (Hellinger) distance of two histograms in [0, 1]; 1 if either is empty."""
    if float(h1.sum()) <= 0 or float(h2.sum()) <= 0:
        return 1.0
    return float(cv2.compareHist(h1, h2, cv2.HISTCMP_BHATTACHARYYA))


def _backprojection(hsv: NDArray[np.uint8], model: NDArray[np.float32],
                    p: CamshiftParams) -> NDArray[np.uint8]:
    scaled = np.minimum(255.0, model * (255.0 * p.backprojection_gain
                                        / max(float(model.max()), 1e-12))).astype(np.float32)
    bp = u8(cv2.calcBackProject([hsv], [0, 1], scaled, [0, 180, 0, 256], 1))
    bp = u8(cv2.bitwise_and(bp, _hsv_mask(hsv, p)))
    if p.backprojection_blur_px > 1:
        bp = u8(cv2.blur(bp, (p.backprojection_blur_px, p.backprojection_blur_px)))
    return bp


def background_weighted(hsv: NDArray[np.uint8], box: tuple[int, int, int, int],
                        model: NDArray[np.float32], p: CamshiftParams) -> NDArray[np.float32]:
    """Background-weighted model ``q_u * min(1, b* / b_u)``.

    ``b`` is the histogram of a ring around the box and ``b*`` its smallest non-zero bin
    (Comaniciu, Ramesh & Meer 2003).
    """
    x, y, w, h = box
    H, W = hsv.shape[:2]
    mx, my = int(p.background_margin * w), int(p.background_margin * h)
    x0, y0, x1, y1 = max(0, x - mx), max(0, y - my), min(W, x + w + mx), min(H, y + h + my)
    ring = np.zeros((H, W), np.uint8)
    ring[y0:y1, x0:x1] = 255
    ring[y:y + h, x:x + w] = 0
    bg = hs_histogram(hsv, ring, p)
    nz = bg[bg > 0]
    if nz.size == 0:
        return model
    weight = np.minimum(1.0, float(nz.min()) / np.maximum(bg, 1e-12))
    weighted = (model * weight).astype(np.float32)
    s = float(weighted.sum())
    return weighted / s if s > 0 else model


def _region_hist(hsv: NDArray[np.uint8], box: tuple[int, int, int, int],
                 p: CamshiftParams) -> NDArray[np.float32]:
    x, y, w, h = box
    return hs_histogram(hsv[y:y + h, x:x + w], None, p)


def redetection_candidates(backprojection: NDArray[np.uint8], p: CamshiftParams
                           ) -> list[tuple[int, int, int, int]]:
    """Connected regions of the thresholded back-projection, as ``(x, y, w, h)`` boxes.

    The mask is closed with a vertical element first, so that a person's shirt and trousers
    join into one region.
    """
    _, mask = cv2.threshold(backprojection, p.backprojection_threshold, 255, cv2.THRESH_BINARY)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE,
                            cv2.getStructuringElement(cv2.MORPH_RECT, (5, 11)))
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = []
    for i in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[i])
        if area >= p.min_candidate_area_px:
            out.append((x, y, w, h))
    return out


def _int_box(box: BoundingBox, width: int, height: int) -> tuple[int, int, int, int] | None:
    b = box.clip(width, height)
    x0, y0 = int(math.floor(b.x)), int(math.floor(b.y))
    x1, y1 = int(math.ceil(b.x + b.w)), int(math.ceil(b.y + b.h))
    if x1 - x0 < 2 or y1 - y0 < 2:
        return None
    return (x0, y0, x1 - x0, y1 - y0)


@dataclass
class _Stats:
    """Welford running mean and variance of the tracking distance."""

    n: int = 0
    mean: float = 0.0
    m2: float = 0.0

    def add(self, x: float) -> None:
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self.m2 += d * (x - self.mean)

    @property
    def std(self) -> float:
        return math.sqrt(self.m2 / (self.n - 1)) if self.n > 1 else 0.0


@dataclass
class _State:
    phase: Phase = Phase.TRACKING
    window: tuple[int, int, int, int] = (0, 0, 1, 1)
    last_size: tuple[float, float] = (1.0, 1.0)
    confirm_left: int = 0
    stats: _Stats = field(default_factory=_Stats)


class CamshiftTracker:
    """The tracker. Create it with the first frame and the user's box, then call :meth:`step`.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
        First frame.
    box : BoundingBox
        The target in the first frame; must lie (mostly) inside the image and be at least
        4x4 pixels.
    params : CamshiftParams
    """

    def __init__(self, rgb: NDArray[np.uint8], box: BoundingBox,
                 params: CamshiftParams | None = None) -> None:
        self.params = p = params or CamshiftParams()
        _check_frame(rgb)
        h, w = rgb.shape[:2]
        self.size = (w, h)
        if box.w < 4 or box.h < 4:
            raise ValidationError(f"initial box {box}: expected at least 4x4 pixels")
        inside = box.clip(w, h)
        if inside.area < 0.5 * box.area:
            raise ValidationError(f"initial box {box}: less than half of it lies inside the "
                                  f"{w}x{h} image")
        ib = _int_box(inside, w, h)
        assert ib is not None
        hsv = _hsv(rgb)
        self.model = _region_hist(hsv, ib, p)
        if float(self.model.sum()) == 0:
            raise ValidationError(f"initial box {box}: no pixel is bright and saturated enough "
                                  f"(value >= {p.min_value}, saturation >= {p.min_saturation}) "
                                  "to build a colour model")
        self.bp_model = background_weighted(hsv, ib, self.model, p)
        self.state = _State(window=ib, last_size=(float(ib[2]), float(ib[3])))
        # The reported box follows the target's colours (a person's clothes, not the hair or
        # shoes); learn once how the user's box relates to it, so that boxes keep the user's
        # definition of the target (the h0, w0 the localization assumes).
        self._calibration = (0.0, 0.0, 1.0, 1.0)
        bp = _backprojection(hsv, self.bp_model, p)
        win = self._camshift(bp, ib) or ib
        ref = self._refine(bp, win)
        if ref.w >= 2 and ref.h >= 2:
            (rcx, rcy), (icx, icy) = ref.center, inside.center
            self._calibration = ((icx - rcx) / ref.w, (icy - rcy) / ref.h,
                                 min(1.6, max(0.7, inside.w / ref.w)),
                                 min(1.6, max(0.7, inside.h / ref.h)))

    @property
    def threshold(self) -> float:
        """The adaptive suspension threshold now."""
        p, st = self.params, self.state.stats
        if st.n < p.warmup_frames:
            return p.threshold_ceiling
        return float(min(p.threshold_ceiling, max(p.threshold_floor,
                                                  st.mean + p.threshold_k * st.std)))

    def _camshift(self, bp: NDArray[np.uint8], window: tuple[int, int, int, int]
                  ) -> tuple[int, int, int, int] | None:
        crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, self.params.camshift_iterations,
                1)
        _, win = cv2.CamShift(bp, window, crit)
        x, y, w, h = (int(v) for v in win)
        if w < 2 or h < 2:
            return None
        return (x, y, w, h)

    def step(self, rgb: NDArray[np.uint8]) -> TrackResult:
        """Process one frame."""
        t0 = time.perf_counter()
        _check_frame(rgb)
        if rgb.shape[1::-1] != self.size:
            raise ValidationError(f"frame is {rgb.shape[1]}x{rgb.shape[0]}, the tracker was "
                                  f"initialised on {self.size[0]}x{self.size[1]}")
        p, s = self.params, self.state
        phase = s.phase
        thr = self.threshold
        box: BoundingBox | None = None
        dist: float | None = None
        if phase in (Phase.TRACKING, Phase.CONFIRMING):
            # only a region around the window is needed: CAMSHIFT moves at most a window
            x, y, w, h = s.window
            H, W = rgb.shape[:2]
            m = max(w, h)
            rx0, ry0 = max(0, x - m), max(0, y - m)
            rx1, ry1 = min(W, x + w + m), min(H, y + h + m)
            hsv = _hsv(rgb[ry0:ry1, rx0:rx1])
            bp = _backprojection(hsv, self.bp_model, p)
            local = self._camshift(bp, (x - rx0, y - ry0, w, h))
            ok = False
            if local is not None:
                win = (local[0] + rx0, local[1] + ry0, local[2], local[3])
                grown = (win[2] * win[3]) / max(1.0, s.last_size[0] * s.last_size[1])
                d = bhattacharyya(self.model, _region_hist(hsv, local, p))
                dist = d
                if phase == Phase.TRACKING:
                    ok = d <= thr and grown <= p.max_box_growth ** 2
                else:  # confirming: at least as lenient as the redetection that proposed it
                    ok = d <= min(1.0, max(thr, p.redetection_threshold) * p.confirm_tolerance)
            if local is not None and ok and phase == Phase.TRACKING:
                s.window = win
                s.last_size = (float(win[2]), float(win[3]))
                s.stats.add(d)
                box = self._report(self._refine(bp, local, (rx0, ry0)))
            elif local is not None and ok:  # confirming a redetected region
                s.window = win
                s.confirm_left -= 1
                if s.confirm_left <= 0:
                    s.phase = Phase.TRACKING
                    s.last_size = (float(win[2]), float(win[3]))
                    box = self._report(self._refine(bp, local, (rx0, ry0)))
            else:
                s.phase = Phase.REDETECTING
        else:
            hsv = _hsv(rgb)
            best = self._redetect(hsv, _backprojection(hsv, self.bp_model, p))
            if best is not None:
                cand, dist = best
                s.window = cand
                s.phase = Phase.CONFIRMING
                s.confirm_left = p.confirm_frames
        return TrackResult(phase, box, dist, thr, 1000 * (time.perf_counter() - t0))

    def _refine(self, bp: NDArray[np.uint8], win: tuple[int, int, int, int],
                offset: tuple[int, int] = (0, 0)) -> BoundingBox:
        """Extent of the back-projection around the CAMSHIFT window (see ``refine_margin``).

        ``bp`` and ``win`` are in a region whose top-left corner is ``offset`` in the image.
        """
        p = self.params
        ox, oy = offset
        x, y, w, h = win
        H, W = bp.shape
        mx, my = int(p.refine_margin * w), int(p.refine_margin_vertical * h)
        x0, y0, x1, y1 = max(0, x - mx), max(0, y - my), min(W, x + w + mx), min(H, y + h + my)
        sub = bp[y0:y1, x0:x1] > p.refine_level
        rows = np.nonzero(sub.sum(axis=1) >= max(2, p.refine_min_fill * w))[0]
        cols = np.nonzero(sub.sum(axis=0) >= max(2, p.refine_min_fill * h))[0]
        if rows.size == 0 or cols.size == 0:
            return BoundingBox(x + ox, y + oy, w, h)
        return BoundingBox.from_xyxy(ox + x0 + float(cols[0]), oy + y0 + float(rows[0]),
                                     ox + x0 + float(cols[-1] + 1), oy + y0 + float(rows[-1] + 1))

    def _report(self, box: BoundingBox) -> BoundingBox:
        """The refined box mapped to the user's definition of the target (see __init__)."""
        dx, dy, sx, sy = getattr(self, "_calibration", (0.0, 0.0, 1.0, 1.0))
        cx, cy = box.center
        cx, cy = cx + dx * box.w, cy + dy * box.h
        w, h = box.w * sx, box.h * sy
        return BoundingBox(cx - w / 2, cy - h / 2, w, h)

    def _redetect(self, hsv: NDArray[np.uint8], bp: NDArray[np.uint8]
                  ) -> tuple[tuple[int, int, int, int], float] | None:
        p, s = self.params, self.state
        thr = max(self.threshold, p.redetection_threshold)
        lw, lh = s.last_size
        best, best_score, best_d = None, math.inf, 1.0
        for cand in redetection_candidates(bp, p):
            d = bhattacharyya(self.model, _region_hist(hsv, cand, p))
            if d > thr:
                continue
            size_err = abs(math.log(max(cand[2] * cand[3], 1) / max(lw * lh, 1.0)))
            score = d + p.size_weight * size_err
            if score < best_score:
                best, best_score, best_d = cand, score, d
        if best is None:
            return None
        # candidates too small against the last size are noise, not the target coming back
        if best[2] * best[3] < 0.1 * lw * lh:
            return None
        return best, best_d


def _check_frame(rgb: NDArray[np.uint8]) -> None:
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or \
            rgb.shape[2] != 3 or rgb.shape[0] == 0 or rgb.shape[1] == 0:
        shape = getattr(rgb, "shape", None)
        dtype = getattr(rgb, "dtype", type(rgb).__name__)
        raise ValidationError(f"frame: expected a non-empty (H, W, 3) uint8 RGB image, got "
                              f"shape {shape} dtype {dtype}")
