"""Counting methods C and D (dissertation 5.2.4, "Approach C" and "Approach D").

**C**: chapter 4's dense segmentation (superpixels, dense SIFT words, SVM, CRF;
:class:`algorithms.segmentation.dense.DenseSegmenter`) on the image down-sampled to 720x480 with
one neighbouring superpixel in the histograms (5.2.4: "a single nearest neighbor was used"),
then the colour filters of 5.2.4: the blue plane (pixels below 20 % of the plane's maximum are
dropped: dark green leaves) and the Cb plane (pixels above a threshold are dropped: brown trunk
and stems; the chapter gives no value, :func:`calibrate_cb_threshold` picks it on the
calibration set), range filtering (each pixel replaced by max - min of its 3x3 neighbourhood) to
separate the blobs' boundaries, labelling, and blobs of at least 25 pixels (at 720x480).

Our reading of the range-filter step: the range of the binary fruit mask is 1 exactly on blob
boundaries; removing those boundary pixels before labelling splits blobs that touch along a
thin neck (two fruit in contact) while leaving isolated blobs whole (up to their outline).

**D**: C's mask scaled back to the full image and applied to it, then method A on the masked
image (:func:`algorithms.counting.method_a.count_method_a` with ``mask``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.counting import CountResult, FruitDetection, check_rgb
from algorithms.cvtypes import u8
from algorithms.errors import ValidationError
from algorithms.segmentation.dense import DenseSegmenter

__all__ = ["MethodCParams", "calibrate_cb_threshold", "count_method_c", "count_method_d",
           "method_c_mask"]


@dataclass(frozen=True, kw_only=True)
class MethodCParams:
    """Parameters of method C (5.2.4).

    Attributes
    ----------
    width, height : int
        Processing size (5.2.4: "all images were down-sampled to a resolution of 720x480").
    blue_fraction : float
        Pixels whose blue value is below this fraction of the image's maximum blue are dropped
        (5.2.4: 20 %).
    cb_max : float
        Pixels with YCbCr Cb (0-255, OpenCV's ``COLOR_RGB2YCrCb``) above this are dropped
        (trunk and stems); fitted on the calibration set by :func:`calibrate_cb_threshold`.
    range_size : int
        Range-filter neighbourhood (5.2.4: 3x3).
    min_blob_px : int
        Smallest blob kept, in pixels at ``width`` x ``height`` (5.2.4: 25).
    """

    width: int = 720
    height: int = 480
    blue_fraction: float = 0.20
    cb_max: float = 130.0
    range_size: int = 3
    min_blob_px: int = 25

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise ValidationError(f"MethodCParams.width/height: expected >= 16, got "
                                  f"{self.width}x{self.height}")
        if not 0 <= self.blue_fraction < 1:
            raise ValidationError(f"MethodCParams.blue_fraction: expected [0, 1), got "
                                  f"{self.blue_fraction}")
        if not 0 <= self.cb_max <= 255:
            raise ValidationError(f"MethodCParams.cb_max: expected 0..255, got {self.cb_max}")
        if self.range_size < 1 or self.range_size % 2 == 0 or self.min_blob_px < 1:
            raise ValidationError("MethodCParams.range_size/min_blob_px: expected an odd size "
                                  f">= 1 and >= 1 px, got {self.range_size}, "
                                  f"{self.min_blob_px}")


def _small(rgb: NDArray[np.uint8], params: MethodCParams) -> NDArray[np.uint8]:
    if rgb.shape[:2] == (params.height, params.width):
        return rgb
    return u8(cv2.resize(rgb, (params.width, params.height), interpolation=cv2.INTER_AREA))


def colour_filter(small: NDArray[np.uint8], params: MethodCParams) -> NDArray[np.bool_]:
    """The blue-plane and Cb-plane filters of 5.2.4 (True = may be fruit)."""
    blue = small[..., 2].astype(np.float32)
    keep = blue >= params.blue_fraction * float(blue.max())
    cb = cv2.cvtColor(small, cv2.COLOR_RGB2YCrCb)[..., 2].astype(np.float32)
    return keep & (cb <= params.cb_max)


def method_c_mask(rgb: NDArray[np.uint8], segmenter: DenseSegmenter | None,
                  params: MethodCParams = MethodCParams(),
                  segmentation: NDArray[np.bool_] | None = None
                  ) -> tuple[NDArray[np.bool_], dict]:
    """Fruit mask of method C at the processing size, and the named intermediate masks.

    ``segmentation`` (the segmenter's mask at the processing size) replaces running
    ``segmenter``, e.g. to try several filter settings on one segmentation.
    """
    small = _small(check_rgb("rgb", rgb), params)
    if segmentation is not None:
        seg = segmentation
    elif segmenter is not None:
        seg = segmenter.predict(small).mask
    else:
        raise ValidationError("segmenter: expected a DenseSegmenter when no segmentation is "
                              "given, got None")
    colour = colour_filter(small, params)
    mask = seg & colour
    k = np.ones((params.range_size, params.range_size), np.uint8)
    m8 = mask.astype(np.uint8)
    boundary = (cv2.dilate(m8, k) - cv2.erode(m8, k)) > 0          # 3x3 range of the mask
    return mask & ~boundary, {"segmentation": seg, "colour_filter": colour, "filtered": mask}


def _blobs(mask: NDArray[np.bool_], min_px: int, to_full: float) -> list[FruitDetection]:
    n, lab, stats, cent = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    out = []
    for i in range(1, n):
        x, y, w, h, area = (int(v) for v in stats[i])
        if area < min_px:
            continue
        ellipse = None
        contours, _ = cv2.findContours((lab[y:y + h, x:x + w] == i).astype(np.uint8),
                                       cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        pts = (max(contours, key=len).reshape(-1, 2) + (x, y)).astype(np.float32)
        if len(pts) >= 5:
            (cx, cy), (d1, d2), ang = cv2.fitEllipse(pts)
            if d1 < d2:  # a >= b, angle of a
                d1, d2, ang = d2, d1, ang + 90.0
            ellipse = (cx * to_full, cy * to_full, d1 / 2 * to_full, d2 / 2 * to_full,
                       ang % 180.0)
        out.append(FruitDetection(centre_xy=np.array(cent[i]) * to_full,
                                  area_px=float(area * to_full ** 2),
                                  bbox=(int(x * to_full), int(y * to_full),
                                        int(np.ceil((x + w) * to_full)),
                                        int(np.ceil((y + h) * to_full))),
                                  ellipse=ellipse, score=1.0))
    return out


def count_method_c(rgb: NDArray[np.uint8], segmenter: DenseSegmenter | None,
                   params: MethodCParams = MethodCParams(),
                   segmentation: NDArray[np.bool_] | None = None) -> CountResult:
    """Method C on one image (any size; detections in the input image's pixels)."""
    rgb = check_rgb("rgb", rgb)
    mask, stages = method_c_mask(rgb, segmenter, params, segmentation)
    to_full = rgb.shape[1] / params.width
    dets = _blobs(mask, params.min_blob_px, to_full)
    full = cv2.resize(mask.astype(np.uint8), (rgb.shape[1], rgb.shape[0]),
                      interpolation=cv2.INTER_NEAREST).astype(bool)
    return CountResult(detections=tuple(dets), mask=full, stages=stages)


def count_method_d(rgb: NDArray[np.uint8], scale: float, segmenter: DenseSegmenter,
                   params: MethodCParams = MethodCParams(), method_a_params=None) -> CountResult:
    """Method D: C's mask at full size applied to the image, then method A (5.2.4)."""
    from algorithms.counting.method_a import MethodAParams, count_method_a

    rgb = check_rgb("rgb", rgb)
    mask, stages = method_c_mask(rgb, segmenter, params)
    # the chapter's D uses C's segmentation mask before blob separation
    full = cv2.resize(stages["filtered"].astype(np.uint8), (rgb.shape[1], rgb.shape[0]),
                      interpolation=cv2.INTER_NEAREST).astype(bool)
    masked = np.where(full[..., None], rgb, 0).astype(np.uint8)
    res = count_method_a(masked, scale, method_a_params or MethodAParams(), mask=full)
    return CountResult(detections=res.detections, mask=res.mask,
                       stages={**stages, **res.stages, "method_c_mask": full})


def calibrate_cb_threshold(images: Sequence[NDArray[np.uint8]],
                           fruit_masks: Sequence[NDArray[np.bool_]],
                           params: MethodCParams = MethodCParams(),
                           candidates: Sequence[float] = (*range(100, 161, 2), 255),
                           segmentation_masks: Sequence[NDArray[np.bool_]] | None = None
                           ) -> float:
    """The Cb threshold that best separates fruit pixels from the rest on calibration images.

    Chooses, among ``candidates``, the value maximising the pixel F1 of "Cb <= T and blue
    filter" (and the segmentation, when ``segmentation_masks`` are given: the filter's job in
    5.2.4 is to remove the segmenter's false detections on trunk and stems) against the truth
    masks, all at the processing size; 5.2.4 states the filter's purpose but not its value.
    255 keeps every pixel, so the filter is only used where it helps.
    """
    if len(images) == 0 or len(images) != len(fruit_masks):
        raise ValidationError("images/fruit_masks: expected equally many, at least one")
    if segmentation_masks is not None and len(segmentation_masks) != len(images):
        raise ValidationError("segmentation_masks: expected one per image")
    cbs: list[NDArray[np.float32]] = []
    blues: list[NDArray[np.bool_]] = []
    truths: list[NDArray[np.bool_]] = []
    for k, (rgb, m) in enumerate(zip(images, fruit_masks)):
        small = _small(check_rgb("rgb", rgb), params)
        t = cv2.resize(np.asarray(m, np.uint8), (params.width, params.height),
                       interpolation=cv2.INTER_NEAREST).astype(bool)
        blue = small[..., 2].astype(np.float32)
        keep = blue >= params.blue_fraction * float(blue.max())
        if segmentation_masks is not None:
            keep &= np.asarray(segmentation_masks[k], bool)
        blues.append(keep)
        cbs.append(cv2.cvtColor(small, cv2.COLOR_RGB2YCrCb)[..., 2].astype(np.float32))
        truths.append(t)
    cb = np.concatenate([a.ravel() for a in cbs])
    blue_ok = np.concatenate([a.ravel() for a in blues])
    truth = np.concatenate([a.ravel() for a in truths])
    best, best_f1 = float(candidates[0]), -1.0
    for c in candidates:
        pred = blue_ok & (cb <= c)
        tp = float(np.sum(pred & truth))
        f1 = 2 * tp / max(float(pred.sum() + truth.sum()), 1.0)
        if f1 > best_f1:
            best, best_f1 = float(c), f1
    return best
