"""QuickBlaze (Figure 2.1) and its two single-stream detectors.

- :class:`FlameStream`: adaptive background and threshold (Eqs. 2.1-2.3), flame colour model,
  flame morphology, region association, growth-rate and flow-rate analysis over ``n`` frames
  after a region's birth (2.2.6). Used alone it is the "Mongkol" detector.
- :class:`SmokeStream`: static background and constant threshold, smoke colour model, absolute
  colour change, smoke morphology, region association, turbulence over ``Delta t`` frames
  (2.2.7). Used alone it is the "Anton" detector.
- :class:`QuickBlaze`: gray-world balance, then both streams; the alarm is raised when either
  confirms a region.

Our false-alarm suppression (:mod:`algorithms.fire.suppression`: alarm persistence, smoke
dynamics, a global-change guard) sits on top, each part behind a switch that is off by default.

Frames are downsampled to 320x240 first, as in the paper; regions are reported in the input
frame's pixel coordinates.
"""

from __future__ import annotations

import enum
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import Interval, coerce_enum, validated
from algorithms.cvtypes import u8
from algorithms.errors import ValidationError
from algorithms.fire.blocks import (
    FlameColorParams,
    FlameMorphologyParams,
    FlowRateParams,
    GrowthParams,
    MotionParams,
    RegionTracker,
    SmokeColorParams,
    SmokeMorphologyParams,
    SmokeTurbulenceParams,
    flame_color_pixels,
    flame_morphology,
    frame_difference,
    gray_world,
    growth_counts,
    irregularity,
    mask_window,
    mean_flow,
    motion_map,
    smoke_morphology,
    update_flame_background_inplace,
)
from algorithms.fire.suppression import (
    GlobalChangeGuard,
    PersistenceFilter,
    SuppressionParams,
    box_edge_energy,
)
from algorithms.types import BoundingBox

__all__ = ["FireDetector", "FireFrameResult", "FireKind", "FireRegion", "FlameStream",
           "FrameFeatures", "QuickBlaze", "QuickBlazeParams", "SmokeStream", "anton_detector",
           "flame_candidates", "mongkol_detector", "smoke_candidates"]


class FireKind(enum.StrEnum):
    """What a stream detects, and so the kind of region it confirms."""

    #: :class:`FlameStream`'s regions (2.2.6).
    FLAME = "flame"
    #: :class:`SmokeStream`'s regions (2.2.7).
    SMOKE = "smoke"


class FireDetector(enum.StrEnum):
    """Chapter 2's three detectors: both streams (QuickBlaze, Fig. 2.1) or one of them."""

    QUICKBLAZE = "quickblaze"
    FLAME = "flame"
    SMOKE = "smoke"

    @property
    def streams(self) -> tuple[FireKind, ...]:
        """The streams this detector runs (``QuickBlaze(params, detector.streams)``)."""
        if self is FireDetector.QUICKBLAZE:
            return (FireKind.FLAME, FireKind.SMOKE)
        return (FireKind(self.value),)


@dataclass(frozen=True, kw_only=True)
@validated(analysis_size=Interval(16, 8192, integer=True))
class QuickBlazeParams:
    """All of QuickBlaze's parameters (defaults: Table 2.1).

    Attributes
    ----------
    analysis_size : (int, int)
        Frames are resized to this ``(width, height)`` first (320x240 in the paper).
    color_balance : bool
        Gray-world balancing (2.2.1).
    suppression : SuppressionParams
        Our false-alarm suppression (all off by default: the chapter's detector).
    """

    analysis_size: tuple[int, int] = (320, 240)
    color_balance: bool = True
    motion: MotionParams = field(default_factory=MotionParams)
    flame_color: FlameColorParams = field(default_factory=FlameColorParams)
    smoke_color: SmokeColorParams = field(default_factory=SmokeColorParams)
    flame_morphology: FlameMorphologyParams = field(default_factory=FlameMorphologyParams)
    smoke_morphology: SmokeMorphologyParams = field(default_factory=SmokeMorphologyParams)
    growth: GrowthParams = field(default_factory=GrowthParams)
    flow: FlowRateParams = field(default_factory=FlowRateParams)
    turbulence: SmokeTurbulenceParams = field(default_factory=SmokeTurbulenceParams)
    suppression: SuppressionParams = field(default_factory=SuppressionParams)


@dataclass(frozen=True)
class FireRegion:
    """A confirmed region: its box (input-frame pixels), kind and stream-local id."""

    box: BoundingBox
    kind: FireKind
    region_id: int


@dataclass(frozen=True, eq=False)
class FireFrameResult:
    """One frame's output.

    Attributes
    ----------
    alarm : bool
        A region was confirmed in this frame (and kept by the suppression, when it is on).
    regions : list of FireRegion
    flame_candidates, smoke_candidates : (h, w) bool ndarray or None
        Candidate masks after morphology, at the analysis size (None for a stream not run).
    elapsed_ms : float
    confirmed : list of FireRegion
        What the streams confirmed, before the global-change guard and alarm persistence
        (equal to ``regions`` when both are off).
    global_change : bool
        The global-change guard held this frame's alarm back.
    """

    alarm: bool
    regions: list[FireRegion]
    flame_candidates: NDArray[np.bool_] | None
    smoke_candidates: NDArray[np.bool_] | None
    elapsed_ms: float
    confirmed: list[FireRegion] = field(default_factory=list)
    global_change: bool = False


_THIRD = np.full((1, 3), 1.0 / 3.0, np.float32)


def _intensity(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """HSI intensity ``(R + G + B) / 3``, rounded to an 8-bit image, as float32.

    The float transform and ``rint`` equal OpenCV's 8-bit transform rounded back to float (a
    sum of three levels over 3 is never a half), at less than half its time.
    """
    out = cv2.transform(rgb.astype(np.float32), _THIRD)
    return np.rint(out, out=out)


Planes = tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.uint8]]


@dataclass(frozen=True, eq=False)
class FrameFeatures:
    """What both streams compute from one analysis-size frame, made once by :class:`QuickBlaze`.

    Attributes
    ----------
    planes : (R, G, B) uint8 planes (``cv2.split``)
    intensity : (h, w) float32
        :func:`_intensity` of the frame.
    frame_diff : (h, w) float32 or None
        :func:`algorithms.fire.blocks.frame_difference` against the last two frames (None
        before there are two): the part of Eq. 2.1 the streams share.
    """

    planes: Planes
    intensity: NDArray[np.float32]
    frame_diff: NDArray[np.float32] | None = None

    @classmethod
    def of(cls, rgb: NDArray[np.uint8], previous: Sequence[NDArray[np.float32]] = ()
           ) -> FrameFeatures:
        """The features of one frame.

        ``previous``: the intensities of the frames before it (oldest first); the last two
        give ``frame_diff``.
        """
        i = _intensity(rgb)
        diff = frame_difference(i, previous[-1], previous[-2]) if len(previous) >= 2 else None
        return cls(tuple(cv2.split(rgb)), i, diff)  # type: ignore[arg-type]


def flame_candidates(rgb: NDArray[np.uint8], moving: NDArray[np.bool_], p: FlameColorParams,
                     planes: Planes | None = None) -> NDArray[np.bool_]:
    """``moving & flame_color_mask(rgb)``, computed fast.

    The cheap hue and red rules (``R >= G > B``, ``R > R_T``) run on the whole frame with
    OpenCV; all the rules then run only on the moving pixels that pass them. ``planes``: the
    frame's ``cv2.split``, when the caller has it.
    """
    r, g, b = cv2.split(rgb) if planes is None else planes
    pre = cv2.bitwise_and(cv2.compare(r, g, cv2.CMP_GE), cv2.compare(g, b, cv2.CMP_GT))
    # OpenCV's stub lacks compare's scalar overload for src2
    pre = cv2.bitwise_and(pre, cv2.compare(r, p.red_threshold,  # type: ignore[call-overload]
                                           cv2.CMP_GT))
    pre = cv2.bitwise_and(pre, np.ascontiguousarray(moving).view(np.uint8))
    out = np.zeros(moving.shape, bool)
    idx = np.flatnonzero(pre.view(bool))  # pre is 0 or 1 (moving's bytes); bool's is the fast path
    if idx.size:
        out.reshape(-1)[idx] = flame_color_pixels(rgb.reshape(-1, 3)[idx], p)
    return out


def smoke_candidates(rgb: NDArray[np.uint8], prev_rgb: NDArray[np.uint8] | None,
                     moving: NDArray[np.bool_], p: SmokeColorParams, max_color_change: int,
                     planes: Planes | None = None, prev_planes: Planes | None = None
                     ) -> NDArray[np.bool_]:
    """Moving pixels of smoke colour that changed by less than ``C_max`` in every channel.

    The colour rule of 2.2.3 and the absolute colour change test of 2.2.7 against
    ``prev_rgb`` (skipped on the first frame, when it is None): ``moving &
    smoke_color_mask(rgb) & all(|rgb - prev_rgb| < C_max)``, on 8-bit planes with OpenCV,
    inside the moving pixels' bounding rectangle (the smoke stream's static background and
    constant threshold keep them local). ``planes``, ``prev_planes``: the two frames'
    ``cv2.split``, when the caller has them.
    """
    m8 = np.ascontiguousarray(moving).view(np.uint8)
    out = np.zeros(moving.shape, bool)
    # 4 pixels more each side: at least 5 x 5 (OpenCV takes a 1 x 1 to 4 x 1 array for a scalar)
    win = mask_window(m8, 4)
    if win is None:
        return out
    r, g, b = cv2.split(rgb[win]) if planes is None else (c[win] for c in planes)
    spread = cv2.max(cv2.max(cv2.absdiff(r, g), cv2.absdiff(g, b)), cv2.absdiff(r, b))
    # |R - G|, |G - B|, |R - B| < T: 255 where so; & moving's bytes: 0 or 1
    cand = cv2.bitwise_and(cv2.compare(spread, p.channel_difference,  # type: ignore[call-overload]
                                       cv2.CMP_LT), m8[win])
    if prev_rgb is not None:
        if prev_planes is None:
            dr, dg, db = cv2.split(cv2.absdiff(rgb[win], prev_rgb[win]))
        else:
            dr, dg, db = (cv2.absdiff(c, pc[win]) for c, pc in zip((r, g, b), prev_planes))
        change = cv2.max(cv2.max(dr, dg), db)
        cand = cv2.bitwise_and(cand, cv2.compare(change, max_color_change,  # type: ignore[call-overload]
                                                 cv2.CMP_LT))
    out[win] = cand.view(bool)
    return out


class _Stream:
    """What both streams share.

    The two previous intensity frames of Eq. 2.1, a background, the region tracker and the set
    of confirmed regions.
    """

    def __init__(self, params: QuickBlazeParams) -> None:
        self.p = params
        self.tracker = RegionTracker()
        self._hist: list[NDArray[np.float32]] = []
        self.background: NDArray[np.float32] | None = None
        self.confirmed: set[int] = set()

    def _motion(self, i: NDArray[np.float32], background: NDArray[np.float32],
                threshold: NDArray | float, frame_diff: NDArray[np.float32] | None = None
                ) -> NDArray[np.bool_]:
        """Eq. 2.1 against the last two frames (nothing moves before there are two).

        ``frame_diff``: :func:`frame_difference` of ``i`` and the last two frames, when the
        caller has it.
        """
        if len(self._hist) < 2:
            moving = np.zeros(i.shape, bool)
        else:
            moving = motion_map(i, self._hist[-1], self._hist[-2], background, threshold,
                                frame_diff=frame_diff)
        self._hist = (self._hist + [i])[-2:]
        return moving

    def _result(self, cand: NDArray[np.bool_], regions: list
                ) -> tuple[NDArray[np.bool_], list[int], list]:
        """Forget confirmations of regions that ended; the stream's output."""
        self.confirmed &= {r.id for r in regions}
        return cand, [r.id for r in regions if r.id in self.confirmed], regions


class FlameStream(_Stream):
    """The flame pipeline on balanced frames at the analysis size."""

    def __init__(self, params: QuickBlazeParams) -> None:
        super().__init__(params)
        self._gray_prev: NDArray[np.uint8] | None = None
        self.threshold: NDArray[np.float32] | None = None

    def step(self, rgb: NDArray[np.uint8], frame: int, features: FrameFeatures | None = None
             ) -> tuple[NDArray[np.bool_], list[int], list]:
        """Candidate mask, confirmed region ids and live regions for this frame.

        ``features``: the frame's :class:`FrameFeatures`, when the caller has them (their
        ``frame_diff`` must be against the frames this stream saw last).
        """
        p = self.p
        feats = FrameFeatures.of(rgb) if features is None else features
        i, frame_diff = feats.intensity, feats.frame_diff
        gray = i.astype(np.uint8)
        if self.background is None or self.threshold is None:   # both set on the first frame
            self.background = np.array(i, np.float32)  # owned: updated in place below
            self.threshold = np.full(i.shape, p.motion.flame_initial_threshold, np.float32)
        floor = p.motion.flame_min_threshold
        moving = self._motion(i, self.background, self.threshold if floor <= 0 else
                              np.maximum(self.threshold, np.float32(floor)), frame_diff)
        update_flame_background_inplace(self.background, self.threshold, i, moving,
                                        p.motion.alpha)
        cand = flame_morphology(flame_candidates(rgb, moving, p.flame_color, feats.planes),
                                p.flame_morphology)
        regions = self.tracker.update(cand, frame)
        n = p.growth.frames
        window = max(n, p.flow.frames)
        for r in regions:
            if r.id in self.confirmed or r.age == 0:
                continue
            h = r.history
            start = h.get("start", 0)  # the age at which the current window began
            step = r.age - start
            if step <= 0:
                continue
            if step <= n:
                c = growth_counts(cand, h.get("ref_box", r.birth_box), step)
                for k, v in c.items():
                    h[k] = h.get(k, 0) + v
            if self._gray_prev is not None and step <= p.flow.frames:
                f = mean_flow(self._gray_prev, gray, r.mask, p.flow, r.rect)
                if f is not None:
                    if "f0" not in h:
                        h["f0"] = f
                    else:
                        h.setdefault("flows", []).append(f - h["f0"])
            if step == window:
                up = h.get("up", 0)
                grows_up = up > max(h.get("down", 0), h.get("left", 0), h.get("right", 0))
                flows = h.get("flows", [])
                fv = float(np.mean(flows)) if flows else 0.0  # Eq. 2.6
                h["fv"] = fv
                if grows_up and fv > p.flow.growth_threshold:
                    self.confirmed.add(r.id)
                elif p.growth.repeat_windows:  # a new window from the region's box now
                    r.history = {"start": r.age, "ref_box": r.box}
        self._gray_prev = gray
        return self._result(cand, regions)


class SmokeStream(_Stream):
    """The smoke pipeline on balanced frames at the analysis size."""

    def __init__(self, params: QuickBlazeParams) -> None:
        super().__init__(params)
        self._rgb_prev: NDArray[np.uint8] | None = None
        self._planes_prev: Planes | None = None
        self._edge_bg: NDArray[np.float32] | None = None  # smoke dynamics' background

    def _dynamics_ok(self, r: object, edges: NDArray[np.float32],
                     edges_bg: NDArray[np.float32]) -> bool:
        # edges, edges_bg: the frame's and the background's intensity (their edge energy is
        # computed on the region's box only)
        """The smoke-dynamics test of one region (:class:`SmokeDynamicsParams`).

        Records the region's box area, top and edge ratio; True when over the window it rose
        or spread and did not sharpen the background's edges.
        """
        d = self.p.suppression.smoke_dynamics
        x, y, w, h = r.rect  # type: ignore[attr-defined]
        area = float(w * h)  # the box: a noisy mask's pixel count grows and shrinks anyway
        bg = box_edge_energy(edges_bg, x, y, w, h)
        textured = bg >= d.texture_min
        ratio = None  # abstain over a flat background (sky, a plain wall)
        if textured.mean() >= d.textured_fraction:
            ratio = (float(box_edge_energy(edges, x, y, w, h)[textured].mean())
                     / max(float(bg[textured].mean()), 1e-6))
        hist = r.history.setdefault("dyn", [])  # type: ignore[attr-defined]
        hist.append((area, float(y), ratio))
        del hist[:-(d.window_frames + 1)]
        if len(hist) <= d.window_frames:
            return False
        half = (len(hist) + 1) // 2  # medians of the window's halves: a region that splits
        early, late = hist[:half], hist[-half:]  # for a frame does not look like a spread
        # statistics.median: np.median's values (the middle one, or the mean of the two
        # middle ones) without its overhead on a handful of numbers
        a0, a1 = (float(statistics.median([a for a, _, _ in part])) for part in (early, late))
        top0, top1 = (float(statistics.median([t for _, t, _ in part])) for part in (early, late))
        spread = a0 > 0 and a1 / a0 - 1.0 >= d.min_growth
        rise = top0 - top1 >= d.min_rise_px
        ratios = [e for _, _, e in hist if e is not None]
        soft = not ratios or float(np.mean(ratios)) <= d.max_edge_ratio
        return bool((spread or rise) and soft)

    def step(self, rgb: NDArray[np.uint8], frame: int, features: FrameFeatures | None = None
             ) -> tuple[NDArray[np.bool_], list[int], list]:
        """Candidate mask, confirmed region ids and live regions for this frame.

        ``features``: the frame's :class:`FrameFeatures`, when the caller has them (their
        ``frame_diff`` must be against the frames this stream saw last).
        """
        p = self.p
        feats = FrameFeatures.of(rgb) if features is None else features
        i, frame_diff = feats.intensity, feats.frame_diff
        if self.background is None:
            self.background = i.copy()  # static background: the first frame
        moving = self._motion(i, self.background, p.motion.smoke_threshold, frame_diff)
        cand = smoke_candidates(rgb, self._rgb_prev, moving, p.smoke_color,
                                p.turbulence.max_color_change, feats.planes, self._planes_prev)
        self._rgb_prev, self._planes_prev = rgb, feats.planes
        cand = smoke_morphology(cand, p.smoke_morphology)
        regions = self.tracker.update(cand, frame)
        t = p.turbulence
        dyn = p.suppression.smoke_dynamics
        edges = edges_bg = None
        if dyn.enabled:
            if self._edge_bg is None:
                self._edge_bg = i.copy()
            if any(r.id not in self.confirmed for r in regions):
                edges, edges_bg = i, self._edge_bg.copy()  # before this frame's update
            still = (~cand).view(np.uint8)
            cv2.accumulateWeighted(i, self._edge_bg, dyn.background_rate, still)
        for r in regions:
            if r.id in self.confirmed:
                continue
            omega, _, area = irregularity(r.crop())
            h = r.history
            if "omega" in h:
                h.setdefault("domega", []).append(omega - h["omega"])
            h["omega"] = omega
            d = h.get("domega", [])
            turbulent = (len(d) >= t.window_frames and sum(d[-t.window_frames:])
                         > t.omega_threshold and area > t.min_area_px)
            if edges is not None and edges_bg is not None:
                moves_like_smoke = self._dynamics_ok(r, edges, edges_bg)
                turbulent = turbulent and moves_like_smoke
            if turbulent:
                self.confirmed.add(r.id)
        return self._result(cand, regions)


class QuickBlaze:
    """QuickBlaze: colour balance, then the flame and smoke streams.

    Parameters
    ----------
    params : QuickBlazeParams
    streams : sequence of FireKind
        Both for QuickBlaze; one for the single-stream detectors (``"flame"`` and ``"smoke"``
        are accepted).
    """

    def __init__(self, params: QuickBlazeParams | None = None,
                 streams: Sequence[FireKind | str] = (FireKind.FLAME, FireKind.SMOKE)) -> None:
        self.params = params or QuickBlazeParams()
        kinds = {coerce_enum("QuickBlaze.streams", s, FireKind) for s in streams}
        if not kinds:
            raise ValidationError(f"QuickBlaze.streams: expected 'flame' and/or 'smoke', got "
                                  f"{streams}")
        self.flame = FlameStream(self.params) if FireKind.FLAME in kinds else None
        self.smoke = SmokeStream(self.params) if FireKind.SMOKE in kinds else None
        self.frame = 0
        self._size: tuple[int, int] | None = None
        self._intensities: list[NDArray[np.float32]] = []  # the last two frames'
        sup = self.params.suppression
        self._guard = GlobalChangeGuard(sup.global_change) if sup.global_change.enabled else None
        self._persistence = (PersistenceFilter(sup.persistence, self.params.analysis_size)
                             if sup.persistence.enabled else None)

    def step(self, rgb: NDArray[np.uint8]) -> FireFrameResult:
        """Process one frame (any size; all frames of a video must have the same size)."""
        t0 = time.perf_counter()
        if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or \
                rgb.shape[2] != 3 or rgb.size == 0:
            raise ValidationError(f"frame: expected a non-empty (H, W, 3) uint8 RGB image, got "
                                  f"{getattr(rgb, 'shape', None)} "
                                  f"{getattr(rgb, 'dtype', type(rgb).__name__)}")
        h, w = rgb.shape[:2]
        if self._size is None:
            self._size = (w, h)
        elif (w, h) != self._size:
            raise ValidationError(f"frame {self.frame} is {w}x{h}, earlier frames are "
                                  f"{self._size[0]}x{self._size[1]}")
        aw, ah = self.params.analysis_size
        small = rgb if (w, h) == (aw, ah) else u8(cv2.resize(rgb, (aw, ah),
                                                             interpolation=cv2.INTER_AREA))
        if self.params.color_balance:
            small = gray_world(small)
        sx, sy = w / aw, h / ah
        found: list[tuple[FireKind, BoundingBox, int]] = []  # analysis-size boxes
        fc = sc = None
        # Eq. 2.1's frame differences are the same for both streams: computed once
        features = FrameFeatures.of(small, self._intensities)
        intensity = features.intensity
        self._intensities = [*self._intensities, intensity][-2:]
        held = self._guard.update(intensity) if self._guard is not None else False
        streams: tuple[tuple[FireKind, FlameStream | SmokeStream | None], ...]
        streams = ((FireKind.FLAME, self.flame), (FireKind.SMOKE, self.smoke))
        for kind, stream in streams:
            if stream is None:
                continue
            cand, confirmed, live = stream.step(small, self.frame, features)
            if kind is FireKind.FLAME:
                fc = cand
            else:
                sc = cand
            found += [(kind, r.box, r.id) for r in live if r.id in confirmed]

        def scaled(items: list[tuple[FireKind, BoundingBox, int]]) -> list[FireRegion]:
            return [FireRegion(BoundingBox(b.x * sx, b.y * sy, b.w * sx, b.h * sy), kind, rid)
                    for kind, b, rid in items]

        kept = [] if held else found
        if self._persistence is not None:
            persisted = self._persistence.update([b for _, b, _ in kept])
            kept = [f for f, ok in zip(kept, persisted) if ok]
        regions = scaled(kept)
        self.frame += 1
        return FireFrameResult(bool(regions), regions, fc, sc,
                               1000 * (time.perf_counter() - t0),
                               regions if kept is found else scaled(found), held)


def mongkol_detector(params: QuickBlazeParams | None = None) -> QuickBlaze:
    """The flame stream alone (the chapter's "Mongkol" method)."""
    return QuickBlaze(params, (FireKind.FLAME,))


def anton_detector(params: QuickBlazeParams | None = None) -> QuickBlaze:
    """The smoke stream alone (the chapter's "Anton" method)."""
    return QuickBlaze(params, (FireKind.SMOKE,))
