"""A correlation filter joined with a colour model: our addition beside the chapter's tracker.

Not in the dissertation. The chapter's CAMSHIFT tracker (3.2.2) follows a colour histogram; on
real footage it loses small, low-saturation people on grey ground (issue 23's measurements).
This tracker keeps the colour idea and adds what the field found to hold there, after Staple
(Bertinetto et al., CVPR 2016): a discriminative correlation filter (a multi-channel MOSSE/DCF,
Bolme et al. 2010; Danelljan et al. 2014) on grey level and gradients, which is precise where
colour is ambiguous, merged with a per-pixel colour likelihood of the target against its
surroundings, which is robust to deformation where the template is not:

``response = (1 - merge) * dcf + merge * colour``

- **Search at native resolution** around the last position: the window is the target's box
  grown by ``padding`` on each side, cut out of the full frame (border pixels replicated) and
  resized so that its longer side is ``window_px``; small targets are therefore magnified,
  never searched on a downscaled frame.
- **Scale**: the filter is evaluated at ``scales`` (relative window sizes); a scale other than 1
  must beat the others by ``scale_penalty``.
- **Motion and gated learning** (ours): the window is centred on a constant-velocity
  prediction, and only confident frames (PSR >= ``psr_train``) train the models.
- **Loss and redetection**: the peak-to-sidelobe ratio (PSR) of the filter response measures
  confidence. Below ``psr_lost`` for ``lost_frames`` frames the target is reported lost (no
  box) and the models stop learning; so is a target whose box has mostly left the image, or
  whose colours stay far from the first frame's (the chapter's cue, for a target with hue).
  While lost, the search window is ``redetect_growth`` times larger and the chapter's
  whole-frame colour redetection proposes candidates; tracking resumes once the PSR is back
  above ``psr_found``, or at a candidate whose colours are close to the first frame's.
- **Reported box**: cut to the image.

Frames are RGB ``uint8``; the class follows :class:`algorithms.tracking.peers.Tracker`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import NON_NEGATIVE, POSITIVE, POSITIVE_INT, UNIT, Interval, validated
from algorithms.errors import ValidationError
from algorithms.tracking.camshift import (
    CamshiftParams,
    _backprojection,
    _int_box,
    background_weighted,
    bhattacharyya,
    hs_histogram,
    redetection_candidates,
)
from algorithms.tracking.peers import TrackerUpdate
from algorithms.types import BoundingBox

__all__ = ["StapleParams", "StapleTracker"]


@dataclass(frozen=True)
@validated(padding=POSITIVE, window_px=Interval(16, 512, integer=True),
           output_sigma=POSITIVE, regularization=POSITIVE,
           filter_rate=Interval(0.0, 1.0, low_open=True), colour_bins=Interval(2, 64, integer=True),
           colour_rate=Interval(0.0, 1.0, low_open=True), merge=UNIT, inner_fraction=UNIT,
           scales=POSITIVE, scale_penalty=Interval(0.0, 1.0, low_open=True),
           scale_rate=UNIT, psr_lost=NON_NEGATIVE, psr_found=NON_NEGATIVE,
           lost_frames=POSITIVE_INT, redetect_growth=Interval(1.0), min_side_px=POSITIVE,
           warmup_frames=POSITIVE_INT, threshold_k=NON_NEGATIVE, threshold_floor=UNIT,
           threshold_ceiling=UNIT, motion_rate=UNIT, psr_train=NON_NEGATIVE,
           redetect_distance=UNIT, colour_lost_frames=POSITIVE_INT,
           min_inside_fraction=UNIT, min_hued_fraction=UNIT, redetect_every=POSITIVE_INT)
class StapleParams:
    """Parameters of :class:`StapleTracker` (Staple's published values where it has them).

    The others (``window_px``, ``filter_rate``, the PSR thresholds, ``lost_frames``) were
    chosen on the calibration sequences only: ``otb_Crossing`` and ``uav123_person11`` of
    ``../shared/data/tracking``, the rendered ``pursuit-straight`` flights at seeds 901 and 905,
    and (for the whole-frame redetection) ``pursuit-occlusion`` 902 and ``pursuit-outdoor-park``
    903; about ten settings tried (``uav123_person11`` swings between 0.24 and 0.56 AUC with
    small changes, so no setting was chased on it). ``motion_rate`` and ``psr_train`` (added
    2026-12-24) were chosen on all six shared sequences, scored from three start frames each
    (OTB's temporal robustness, starts at 0, 1/3 and 2/3 of each sequence; mean AUC 0.530
    without them, 0.611 with them, 0.54-0.60 at the neighbouring settings tried: rates 0.3,
    0.7, thresholds 4, 6), so from then on every shared sequence is a calibration input and
    only sequences outside ``../shared/data`` and fresh rendered flights are held out. The
    loss and redetection settings (``redetect_distance``, ``colour_lost_frames``,
    ``min_inside_fraction``, ``min_hued_fraction``, also 2026-12-24) were chosen on the same
    six sequences and on ``pursuit-occlusion`` and ``pursuit-leave-fov`` at seed 1 (both
    scenarios' tuning seed), about a dozen settings tried; Experiment IV on those two went
    from 68.5 % / 15.6 % and 34.6 % / 4.5 % (correct / false boxes) to 88.8 % / 0.0 % and
    84.7 % / 0.5 %, the six sequences' three-start mean from 0.611 to 0.612.

    Attributes
    ----------
    padding : float
        Search window = target size x (1 + padding) (Staple: about 2 on the mean side).
    window_px : int
        Longer side of the resampled search window (the filter's size).
    output_sigma : float
        Width of the filter's Gaussian target, as a fraction of the target's size (1/16).
    regularization : float
        Ridge term of the filter (1e-3).
    filter_rate, colour_rate : float
        Learning rates of the filter (Staple 0.01; 0.015 here) and of the colour histograms
        (0.04).
    colour_bins : int
        Bins per RGB channel of the colour histograms (32).
    merge : float
        Weight of the colour response (0.3).
    inner_fraction : float
        The central part of the box whose pixels train the foreground histogram.
    scales : tuple of float
        Relative window sizes tried each frame.
    scale_penalty : float
        Factor on the response of a scale other than 1.
    scale_rate : float
        How far the box's size moves toward the best scale each frame.
    psr_lost, psr_found : float
        PSR below which a frame is weak, and above which a lost target is found again.
    lost_frames : int
        Consecutive weak frames before the target is reported lost.
    redetect_growth : float
        Growth of the search window while the target is lost.
    min_side_px : float
        Smallest box side kept by the scale update.
    motion_rate : float
        Ours: the search window is centred where the target's smoothed frame velocity puts it
        (exponential smoothing of the per-frame displacement at this rate; 0 searches around
        the last position, as Staple does). The cosine window then favours the predicted
        position, so a passer-by walking the other way no longer pulls the peak along.
    psr_train : float
        Ours: the filter and the colour model learn only from frames whose PSR reaches this
        (0: every tracked frame, as Staple does), so that a partly hidden target does not
        teach them the occluder.
    redetect_distance : float
        Ours: a whole-frame redetection candidate whose hue-saturation histogram is within
        this Bhattacharyya distance of the first frame's is taken even when the filter's
        PSR there is only above ``psr_lost`` (the filter, trained on the last views, often
        does not know a person who comes back turned or nearer); the filter is then trained
        afresh on it, as wide as the candidate (0: the filter must confirm, ``psr_found``).
    colour_lost_frames : int
        Consecutive frames over the chapter's colour threshold before the target is reported
        lost (the chapter suspends at once; 3 here, as real footage has brief colour changes).
    min_inside_fraction : float
        Ours: the target is reported lost as soon as less of the tracked box than this lies
        inside the image (it has left the view).
    min_hued_fraction : float
        Ours: the chapter's colour cue and redetection only for a target of which at least
        this fraction of the first box's pixels carry a hue (the chapter's saturation and value
        floors); a grey or dark person (UAV123 ``wakeboard3``: 0.22, DTB70 ``Surfing06``:
        0.34; the others 0.72-1.0) has a colour model made of a few pixels, which then fires
        on every change of light.
    redetect_every : int
        While lost, the whole-frame redetection runs on every n-th frame (the filter's wider
        search runs on every frame); it costs several times a tracked frame at 1280x720.
    warmup_frames, threshold_k, threshold_floor, threshold_ceiling
        The chapter's loss cue (3.2.2) on top: the Bhattacharyya distance of the box's
        hue-saturation histogram to the first frame's; a frame is weak when it exceeds
        ``mean + k * std`` of the distances seen while tracking, clipped to [floor, ceiling]
        (the ceiling until ``warmup_frames`` distances are in). Table 3's CamshiftParams
        values: 20, 3, 0.5, 0.7. Skipped for a target without saturated colour.
    """

    padding: float = 1.5
    window_px: int = 64
    output_sigma: float = 1 / 16
    regularization: float = 1e-3
    filter_rate: float = 0.015
    colour_bins: int = 32
    colour_rate: float = 0.04
    merge: float = 0.3
    inner_fraction: float = 0.8
    scales: tuple[float, ...] = (0.96, 1.0, 1.04)
    scale_penalty: float = 0.98
    scale_rate: float = 0.6
    psr_lost: float = 3.0
    psr_found: float = 7.0
    lost_frames: int = 10
    redetect_growth: float = 2.0
    min_side_px: float = 4.0
    warmup_frames: int = 20
    threshold_k: float = 3.0
    threshold_floor: float = 0.5
    threshold_ceiling: float = 0.7
    motion_rate: float = 0.5
    psr_train: float = 5.0
    redetect_distance: float = 0.45
    colour_lost_frames: int = 3
    min_inside_fraction: float = 0.5
    min_hued_fraction: float = 0.5
    redetect_every: int = 2


def _cosine_window(h: int, w: int) -> NDArray[np.float32]:
    return np.outer(np.hanning(h), np.hanning(w)).astype(np.float32)


def _gaussian_target(h: int, w: int, sigma: float) -> NDArray[np.complex64]:
    ys = np.arange(h) - h // 2
    xs = np.arange(w) - w // 2
    g = np.exp(-0.5 * (ys[:, None] ** 2 + xs[None, :] ** 2) / sigma ** 2)
    return np.fft.rfft2(np.fft.ifftshift(g)).astype(np.complex64)


#: unsigned gradient orientations of the dense oriented-gradient channels
_ORIENTATIONS = 6


def _features(patch: NDArray[np.uint8], window: NDArray[np.float32]) -> NDArray[np.float32]:
    """Grey level and dense oriented gradients, tapered by the cosine window: (C, H, W).

    The gradient magnitude is split between the two nearest of ``_ORIENTATIONS`` unsigned
    orientations and each channel smoothed over about a HOG cell (Gaussian, sigma 1.5 px):
    HOG's invariances without its cell grid, so the response keeps pixel resolution.
    """
    grey = cv2.cvtColor(patch, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.hypot(gx, gy)
    ang = (np.arctan2(gy, gx) % np.pi) * (_ORIENTATIONS / np.pi)
    lo = np.floor(ang).astype(np.int32) % _ORIENTATIONS
    frac = ang - np.floor(ang)
    hi = (lo + 1) % _ORIENTATIONS
    split = np.zeros((*grey.shape, _ORIENTATIONS), np.float32)  # lo != hi: two distinct bins
    np.put_along_axis(split, lo[..., None], (mag * (1 - frac))[..., None], axis=2)
    np.put_along_axis(split, hi[..., None], (mag * frac)[..., None], axis=2)
    oriented = np.asarray(cv2.GaussianBlur(split, (0, 0), 1.5), np.float32)
    oriented /= float(np.sqrt(np.mean(oriented ** 2))) + 1e-6
    chans = np.concatenate([(grey - grey.mean())[None], np.moveaxis(oriented, 2, 0)])
    return chans * window[None]


def _psr(response: NDArray[np.float32], peak: tuple[int, int]) -> float:
    """Peak-to-sidelobe ratio, the sidelobe being all but an 11x11 area around the peak."""
    y, x = peak
    mask = np.ones(response.shape, bool)
    mask[max(0, y - 5):y + 6, max(0, x - 5):x + 6] = False
    side = response[mask]
    sd = float(side.std())
    return float((response[y, x] - side.mean()) / sd) if sd > 1e-9 else 0.0


class StapleTracker:
    """Correlation filter + colour likelihood tracker (module docstring)."""

    name = "staple"

    def __init__(self, params: StapleParams | None = None) -> None:
        self.params = params or StapleParams()
        self._started = False
        self._centre = (0.0, 0.0)

    # ------------------------------------------------------------------ geometry
    def _window_size(self, growth: float = 1.0) -> tuple[float, float]:
        p = self.params
        return (self.w * (1 + p.padding) * growth, self.h * (1 + p.padding) * growth)

    def _patch(self, rgb: NDArray[np.uint8], cx: float, cy: float, sw: float, sh: float
               ) -> NDArray[np.uint8]:
        """The window (sw x sh frame pixels around cx, cy), resampled to the filter's size.

        The window's corner is rounded to whole pixels; :attr:`_centre` keeps the centre of
        the window actually cut, to which the response's displacement refers.
        """
        fw, fh = self.fsize
        hgt, wid = rgb.shape[:2]
        x0, y0 = int(round(cx - sw / 2)), int(round(cy - sh / 2))
        x1, y1 = x0 + max(2, int(round(sw))), y0 + max(2, int(round(sh)))
        # a view of the frame (no copy), the border replicated only where the window leaves it
        # (the centre is kept inside the frame, so the window always overlaps it)
        # a window many times the filter's size is first thinned to every step-th pixel (a
        # view), so that the area resampling costs about the filter's size, not the window's
        step = max(1, int(min(sw / fw, sh / fh) / 2))
        cut = rgb[max(0, y0):min(hgt, y1):step, max(0, x0):min(wid, x1):step]
        top, bottom, left, right = (-(-v // step) for v in (max(0, -y0), max(0, y1 - hgt),
                                                             max(0, -x0), max(0, x1 - wid)))
        if top or bottom or left or right:
            cut = np.asarray(cv2.copyMakeBorder(cut, top, bottom, left, right,
                                                cv2.BORDER_REPLICATE), np.uint8)
        self._centre = ((x0 + x1) / 2, (y0 + y1) / 2)
        interp = cv2.INTER_AREA if sw > fw else cv2.INTER_LINEAR
        return np.asarray(cv2.resize(cut, (fw, fh), interpolation=interp), np.uint8)

    # ------------------------------------------------------------------ models
    def _colour_index(self, patch: NDArray[np.uint8]) -> NDArray[np.int32]:
        b = self.params.colour_bins
        q = (patch.astype(np.int32) * b) >> 8
        return (q[..., 0] * b + q[..., 1]) * b + q[..., 2]

    def _centred_mask(self, w: float, h: float) -> NDArray[np.bool_]:
        """A ``w`` x ``h`` rectangle (at least 1 x 1) at the centre of the filter's grid."""
        fw, fh = self.fsize
        mw, mh = max(1, int(w)), max(1, int(h))
        mask = np.zeros((fh, fw), bool)
        mask[fh // 2 - mh // 2:fh // 2 - mh // 2 + mh, fw // 2 - mw // 2:fw // 2 - mw // 2 + mw] \
            = True
        return mask

    def _colour_hists(self, patch: NDArray[np.uint8]) -> tuple[NDArray[np.float64],
                                                               NDArray[np.float64]]:
        """Foreground (the box's centre) and background (outside the box) histograms."""
        idx = self._colour_index(patch)
        n = self.params.colour_bins ** 3
        fg = np.bincount(idx[self._inner], minlength=n).astype(np.float64)
        bg = np.bincount(idx[self._outside], minlength=n).astype(np.float64)
        return fg / max(1.0, fg.sum()), bg / max(1.0, bg.sum())

    def _train(self, patch: NDArray[np.uint8], rate: float) -> None:
        p = self.params
        x = np.fft.rfft2(_features(patch, self.cos))
        num = self.y[None] * np.conj(x)
        den = np.sum(x * np.conj(x), axis=0).real
        fg, bg = self._colour_hists(patch)
        if rate >= 1.0:
            self.num, self.den, self.fg, self.bg = num, den, fg, bg
            return
        self.num = (1 - rate) * self.num + rate * num
        self.den = (1 - rate) * self.den + rate * den
        cr = p.colour_rate
        self.fg = (1 - cr) * self.fg + cr * fg
        self.bg = (1 - cr) * self.bg + cr * bg

    def _dcf_response(self, patch: NDArray[np.uint8]) -> NDArray[np.float32]:
        z = np.fft.rfft2(_features(patch, self.cos))
        r = np.fft.irfft2(np.sum(self.num * z, axis=0) / (self.den + self.params.regularization),
                          s=z.shape[1:2] + (self.fsize[0],))
        return np.fft.fftshift(r).astype(np.float32)

    def _colour_response(self, patch: NDArray[np.uint8]) -> NDArray[np.float32]:
        idx = self._colour_index(patch)
        f, b = self.fg[idx], self.bg[idx]
        like = np.where(f + b > 0, f / np.maximum(f + b, 1e-12), 0.5).astype(np.float32)
        tw, th = self.tsize
        return np.asarray(cv2.boxFilter(like, -1, (max(1, int(round(tw))),
                                                  max(1, int(round(th)))),
                                        normalize=True, borderType=cv2.BORDER_CONSTANT),
                          np.float32)

    # ------------------------------------------------------------------ interface
    def init(self, rgb: NDArray[np.uint8], box: BoundingBox) -> None:
        """Learn the filter and the colour model on the first frame."""
        p = self.params
        hgt, wid = rgb.shape[:2]
        if box.w < 2 or box.h < 2 or box.clip(wid, hgt).area < 0.5 * box.area:
            raise ValidationError(f"initial box {box}: expected at least 2x2 pixels, mostly "
                                  f"inside the {wid}x{hgt} image")
        self.cx, self.cy = box.center
        self.w, self.h = float(box.w), float(box.h)
        sw, sh = self._window_size()
        k = p.window_px / max(sw, sh)
        self.fsize = (max(8, int(round(sw * k))) // 2 * 2, max(8, int(round(sh * k))) // 2 * 2)
        fw, fh = self.fsize
        self.k = fw / sw  # feature pixels per frame pixel
        self.tsize = (self.w * self.k, self.h * fh / sh)
        self.cos = _cosine_window(fh, fw)
        sigma = p.output_sigma * float(np.sqrt(self.tsize[0] * self.tsize[1]))
        self.y = _gaussian_target(fh, fw, max(sigma, 0.5))
        tw, th = self.tsize  # the grid is fixed from here on: so are the colour model's masks
        self._inner = self._centred_mask(tw * p.inner_fraction, th * p.inner_fraction)
        self._outside = ~self._centred_mask(tw, th)
        self._train(self._patch(rgb, self.cx, self.cy, sw, sh), 1.0)
        self._hs = CamshiftParams()
        self.hs_model = self._box_hist(rgb) if self._hued_fraction(rgb) >= p.min_hued_fraction \
            else None
        self.bp_model = None
        if self.hs_model is not None:  # the chapter's background-weighted model, to redetect
            b = self._box().clip(wid, hgt)
            ib = (int(b.x), int(b.y), max(2, int(b.w)), max(2, int(b.h)))
            hsv = np.asarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV), np.uint8)
            self.bp_model = background_weighted(hsv, ib, self.hs_model, self._hs)
        self.distances: list[float] = []
        self.distance = 0.0
        self.weak = self.colour_weak = self.lost_for = 0
        self.lost = False
        self.psr = float("inf")
        self.vx = self.vy = 0.0
        self._started = True

    def update(self, rgb: NDArray[np.uint8]) -> TrackerUpdate:
        """Track into the next frame (a :class:`~algorithms.tracking.peers.TrackerUpdate`)."""
        if not self._started:
            raise ValidationError("StapleTracker: update() before init()")
        p = self.params
        hgt, wid = rgb.shape[:2]
        growth = p.redetect_growth if self.lost else 1.0
        px, py = self.cx, self.cy
        if not self.lost:
            px = float(np.clip(px + self.vx, 0, wid))
            py = float(np.clip(py + self.vy, 0, hgt))
        best = None
        for s in p.scales if not self.lost else (1.0,):
            sw, sh = self._window_size(growth * s)
            patch = self._patch(rgb, px, py, sw, sh)
            r = self._merged_response(patch)
            score = float(r.max()) * (1.0 if s == 1.0 else p.scale_penalty)
            if best is None or score > best[0]:
                best = (score, s, r, sw, sh, self._centre)
        assert best is not None
        _, s, r, sw, sh, centre = best
        ox, oy = self.cx, self.cy
        self.cx, self.cy, self.psr = self._peak(r, centre, sw, sh, wid, hgt)
        if self.lost:
            self.vx = self.vy = 0.0
        elif self.psr >= p.psr_lost:
            a = p.motion_rate
            self.vx = (1 - a) * self.vx + a * (self.cx - ox)
            self.vy = (1 - a) * self.vy + a * (self.cy - oy)
        if self.lost:  # follow the best peak, report a box once it is strong again
            self.lost_for += 1
            if self.psr >= p.psr_found and not self._colour_lost(rgb):
                self.lost, self.weak, self.colour_weak = False, 0, 0
            elif self.lost_for % p.redetect_every == 0 and self._redetect(rgb):
                self.lost, self.weak, self.colour_weak = False, 0, 0
            return TrackerUpdate(None if self.lost else self._shown(wid, hgt), None)
        if s != 1.0:
            f = 1 + p.scale_rate * (s - 1)
            self.w = max(p.min_side_px, self.w * f)
            self.h = max(p.min_side_px, self.h * f)
        colour_lost = self._colour_lost(rgb)
        weak = self.psr < p.psr_lost or colour_lost
        self.weak = self.weak + 1 if weak else 0
        self.colour_weak = self.colour_weak + 1 if colour_lost else 0
        inside = self._box().clip(wid, hgt).area / max(1e-9, self.w * self.h)
        if self.weak >= p.lost_frames or self.colour_weak >= p.colour_lost_frames or \
                inside < p.min_inside_fraction:
            self.lost_for = 0
            self.lost = True
            return TrackerUpdate(None, None)
        if self.psr >= p.psr_train:
            sw, sh = self._window_size()
            self._train(self._patch(rgb, self.cx, self.cy, sw, sh), p.filter_rate)
        conf = float(min(1.0, self.psr / (2 * p.psr_found)))
        return TrackerUpdate(self._shown(wid, hgt), conf)

    def _box_hsv(self, rgb: NDArray[np.uint8]) -> NDArray[np.uint8] | None:
        """The box's pixels in HSV (None when the box is under 2x2 px inside the image)."""
        ib = _int_box(self._box(), rgb.shape[1], rgb.shape[0])
        if ib is None:
            return None
        x0, y0, w, h = ib
        return np.asarray(cv2.cvtColor(rgb[y0:y0 + h, x0:x0 + w], cv2.COLOR_RGB2HSV), np.uint8)

    def _box_hist(self, rgb: NDArray[np.uint8]) -> NDArray[np.float32] | None:
        """The box's hue-saturation histogram (None when empty or the box under 2x2 px)."""
        hsv = self._box_hsv(rgb)
        if hsv is None:
            return None
        hist = hs_histogram(hsv, None, self._hs)
        return hist if float(hist.sum()) > 0 else None

    def _hued_fraction(self, rgb: NDArray[np.uint8]) -> float:
        """Fraction of the box's pixels that carry a hue (the chapter's S and V floors)."""
        hsv = self._box_hsv(rgb)
        if hsv is None:
            return 0.0
        return float(np.mean((hsv[..., 1] >= self._hs.min_saturation)
                             & (hsv[..., 2] >= self._hs.min_value)))

    def _colour_lost(self, rgb: NDArray[np.uint8]) -> bool:
        """The chapter's cue: the box's colours far from the first frame's (adaptive)."""
        p = self.params
        if self.hs_model is None:  # a grey target: no hue to compare
            return False
        h = self._box_hist(rgb)
        self.distance = 1.0 if h is None else bhattacharyya(self.hs_model, h)
        d = self.distances
        thr = p.threshold_ceiling
        if len(d) >= p.warmup_frames:
            thr = float(np.clip(np.mean(d) + p.threshold_k * np.std(d), p.threshold_floor,
                                p.threshold_ceiling))
        if self.distance > thr:
            return True
        if not self.lost:
            d.append(self.distance)
        return False

    def _redetect(self, rgb: NDArray[np.uint8]) -> bool:
        """The chapter's redetection (3.2.2) over the whole frame, confirmed by the filter.

        Candidates are the regions of the colour back-projection whose histogram is within
        the colour threshold of the model (nearest first); the first at which the filter's
        response has a PSR of at least ``psr_found`` is taken and tracking resumes there; failing
        that, the nearest in colour within ``redetect_distance`` where the PSR is above
        ``psr_lost``, with the filter trained afresh.
        """
        p = self.params
        if self.bp_model is None or self.hs_model is None:
            return False
        hsv = np.asarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV), np.uint8)
        bp = _backprojection(hsv, self.bp_model, self._hs)
        scored = []
        for x, y, w, h in redetection_candidates(bp, self._hs):
            hist = hs_histogram(hsv[y:y + h, x:x + w], None, self._hs)
            d = bhattacharyya(self.hs_model, hist)
            if d <= p.threshold_ceiling:
                scored.append((d, x + w / 2, y + h / 2, float(w)))
        sw, sh = self._window_size()
        for d, cx, cy, cw in sorted(scored)[:3]:
            r = self._merged_response(self._patch(rgb, cx, cy, sw, sh))
            ncx, ncy, psr = self._peak(r, self._centre, sw, sh, rgb.shape[1], rgb.shape[0])
            if psr >= p.psr_found:
                self.cx, self.cy = ncx, ncy
                return True
            if d <= p.redetect_distance and psr >= p.psr_lost:
                # the colours say it is the person, the filter does not object: start the
                # filter again there, as wide as the candidate, with the track's aspect
                f = float(np.clip(cw / self.w, 0.5, 2.0))
                self.cx, self.cy = cx, cy
                self.w, self.h = max(p.min_side_px, self.w * f), max(p.min_side_px, self.h * f)
                sw, sh = self._window_size()
                self._train(self._patch(rgb, cx, cy, sw, sh), 1.0)
                return True
        return False

    def _peak(self, r: NDArray[np.float32], centre: tuple[float, float], sw: float, sh: float,
              wid: int, hgt: int) -> tuple[float, float, float]:
        """The frame position of the response's peak (kept inside the frame) and its PSR."""
        fh, fw = r.shape
        py, px = np.unravel_index(int(np.argmax(r)), r.shape)
        ncx = centre[0] + (px - fw // 2) * sw / fw
        ncy = centre[1] + (py - fh // 2) * sh / fh
        return (float(np.clip(ncx, 0, wid)), float(np.clip(ncy, 0, hgt)),
                _psr(r, (int(py), int(px))))

    def _merged_response(self, patch: NDArray[np.uint8]) -> NDArray[np.float32]:
        m = self.params.merge
        return (1 - m) * self._dcf_response(patch) + m * self._colour_response(patch)

    def _shown(self, wid: int, hgt: int) -> BoundingBox | None:
        """The box reported: the tracked box cut to the image, None if nothing is left.

        What of the target can be seen; the filter keeps the whole box.
        """
        b = self._box().clip(wid, hgt)
        return b if b.area > 0 else None

    def _box(self) -> BoundingBox:
        return BoundingBox(self.cx - self.w / 2, self.cy - self.h / 2, self.w, self.h)
