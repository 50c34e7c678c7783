"""Method A: colour and smoothness filtering with blob labelling (Payne et al. 2014; 5.2.4).

The chain of 5.2.4 "Approach A", applied to the luma ``Y`` and the ``Cb``/``Cr`` planes
(BT.601, as Payne et al. 2013 used RGB and YCbCr):

1. variance filter: remove pixels whose local ``Y`` variance is high (many edges: leaves,
   stems);
2. border-limited local mean filter, window 125 x 150: remove areas whose mean grey level is
   higher than that of fruit (white signs, lit sky);
3. Hessian filter: remove high-texture pixels and thin ridges (fruit stems) where the largest
   scale-normalised Hessian eigenvalue is large;
4. three colour filters: the trunk filter (grey-pink trunk and thick branches have a high
   ``Cb`` for their brightness) and two more for extraneous regions (green foliage: low
   ``Cr``; dark background: low ``Y``);
5. a morphological opening, 8-connected labelling, and only regions with an area greater than
   1200 px (at the native 4752 px width) are counted.

Only the mean window (125 x 150) and the area (1200 px) are printed in the chapter; "filter
thresholds were manually adjusted to optimize segmentation of Calibration Set images", and so
are ours: the other defaults are the testbed's, adjusted on its calibration images, and say so.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import BYTE, NON_NEGATIVE, validated
from algorithms.counting import CountResult, check_mask, check_rgb, check_scale
from algorithms.counting.blobs import (
    disk,
    hessian_magnitude,
    label_blobs,
    local_mean,
    local_variance,
    odd_window,
    region_detections,
    ycbcr,
)
from algorithms.errors import ValidationError

__all__ = ["MethodAParams", "count_method_a", "method_a_mask"]


@dataclass(frozen=True, kw_only=True)
@validated(variance_max=NON_NEGATIVE, mean_max=BYTE, hessian_max=NON_NEGATIVE, trunk_cb_min=BYTE,
           foliage_cr_min=BYTE, dark_y_min=BYTE, opening_radius_px=NON_NEGATIVE)
class MethodAParams:
    """Method A's filters (5.2.4 "Approach A"). Lengths are native pixels (4752 px width).

    Attributes
    ----------
    variance_window_px : float
        Side of the variance filter's window (testbed; the chapter gives no size).
    variance_max : float
        Pixels whose local ``Y`` variance (grey levels squared) exceeds this are removed
        (testbed, adjusted on calibration images).
    mean_window_hw_px : tuple of float
        Local mean filter window, rows x columns: 125 x 150 (5.2.4).
    mean_max : float
        Pixels whose border-limited local mean ``Y`` exceeds this are removed: "areas with a
        mean gray scale value higher than that of fruit pixels" (5.2.4; value: testbed).
    hessian_sigma_px : float
        Scale of the Hessian filter (testbed).
    hessian_max : float
        Pixels whose largest absolute ``sigma^2``-normalised Hessian eigenvalue exceeds this are
        removed (testbed).
    trunk_cb_min : float
        Trunk colour filter: pixels with ``Cb`` above this are removed (grey-pink trunk and
        branches, white and grey objects; testbed).
    foliage_cr_min : float
        Second colour filter: pixels with ``Cr`` below this (green foliage) are removed
        (testbed).
    dark_y_min : float
        Third colour filter: pixels with ``Y`` below this (unlit background) are removed
        (testbed).
    opening_radius_px : float
        Radius of the opening that detaches thin bridges before labelling (testbed).
    min_area_px : float
        "Only remaining regions with an area greater than 1200 pixels were counted" (5.2.4).
    """

    variance_window_px: float = 15.0
    variance_max: float = 120.0
    mean_window_hw_px: tuple[float, float] = (125.0, 150.0)
    mean_max: float = 170.0
    hessian_sigma_px: float = 12.0
    hessian_max: float = 14.0
    trunk_cb_min: float = 108.0
    foliage_cr_min: float = 120.0
    dark_y_min: float = 45.0
    opening_radius_px: float = 12.0
    min_area_px: float = 1200.0

    def __post_init__(self) -> None:
        for name in ("variance_window_px", "hessian_sigma_px", "min_area_px"):
            if not float(getattr(self, name)) > 0:
                raise ValidationError(f"{name}: expected a positive number, got "
                                      f"{getattr(self, name)!r}")
        if len(self.mean_window_hw_px) != 2 or min(self.mean_window_hw_px) <= 0:
            raise ValidationError("mean_window_hw_px: expected (rows, cols) > 0, got "
                                  f"{self.mean_window_hw_px!r}")
        if self.opening_radius_px < 0:
            raise ValidationError(f"opening_radius_px: expected >= 0, got "
                                  f"{self.opening_radius_px}")

    def as_dict(self) -> dict:
        """The parameters as a plain dict (for ``config.yaml``)."""
        return asdict(self)


def method_a_mask(rgb: NDArray[np.uint8], scale: float, params: MethodAParams = MethodAParams(),
                  mask: NDArray | None = None) -> dict[str, NDArray[np.bool_]]:
    """The filter chain's masks, each the pixels a filter keeps (True = may be fruit).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
    scale : float
        Image width / 4752.
    params : MethodAParams
    mask : (H, W) bool ndarray, optional
        See :func:`count_method_a`.

    Returns
    -------
    dict of str to (H, W) bool ndarray
        ``variance``, ``mean``, ``hessian``, ``trunk_colour``, ``foliage_colour``,
        ``dark``, ``candidates`` (their conjunction, and ``mask``) and ``opened``.
    """
    rgb = check_rgb("rgb", rgb)
    s = check_scale(scale)
    if mask is not None:
        m = check_mask("mask", mask, rgb.shape[:2])
        rgb = np.where(m[..., None], rgb, 0).astype(np.uint8)
    y, cb, cr = ycbcr(rgb)
    p = params
    st: dict[str, NDArray[np.bool_]] = {}
    st["variance"] = local_variance(y, odd_window(p.variance_window_px, s, 3)) <= p.variance_max
    win = (odd_window(p.mean_window_hw_px[0], s, 3), odd_window(p.mean_window_hw_px[1], s, 3))
    st["mean"] = local_mean(y, win) <= p.mean_max
    st["hessian"] = hessian_magnitude(y, p.hessian_sigma_px * s) <= p.hessian_max
    st["trunk_colour"] = cb <= p.trunk_cb_min
    st["foliage_colour"] = cr >= p.foliage_cr_min
    st["dark"] = y >= p.dark_y_min
    cand = st["variance"] & st["mean"] & st["hessian"] & st["trunk_colour"] & \
        st["foliage_colour"] & st["dark"]
    if mask is not None:
        cand &= m
    st["candidates"] = cand
    r = p.opening_radius_px * s
    st["opened"] = cv2.morphologyEx(cand.astype(np.uint8), cv2.MORPH_OPEN, disk(r)
                                    ).astype(bool) if r >= 0.5 else cand.copy()
    return st


def count_method_a(rgb: NDArray[np.uint8], scale: float,
                   params: MethodAParams = MethodAParams(),
                   mask: NDArray | None = None) -> CountResult:
    """Count fruit with method A (Payne et al. 2014, as 5.2.4 applies it).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
        Night-time canopy image.
    scale : float
        Image width / 4752: lengths in ``params`` are multiplied by it, areas by its square.
    params : MethodAParams
    mask : (H, W) bool ndarray, optional
        Pixels allowed to be fruit. Method D (5.2.4) applies method C's mask to the image and
        runs method A on the masked image: the image is set to black outside ``mask`` before
        filtering (so the local mean sees the masked image, as in the chapter), and candidate
        pixels are restricted to ``mask``.

    Returns
    -------
    CountResult
        One detection per counted blob (centroid, pixel area, bounding box, moment ellipse,
        score 1); ``mask`` is the labelled fruit-pixel mask; ``stages`` holds the masks of
        :func:`method_a_mask` and ``blobs`` (the counted blobs).

    References
    ----------
    Dissertation 5.2.4 "Approach A"; Payne, Walsh, Subedi & Jarvis (2014), Comput. Electron.
    Agric. 100:160-167.

    Examples
    --------
    >>> import numpy as np
    >>> count_method_a(np.zeros((48, 72, 3), np.uint8), scale=72 / 4752).count
    0
    """
    st = method_a_mask(rgb, scale, params, mask)
    s = check_scale(scale)
    labels, keep = label_blobs(st["opened"], params.min_area_px * s * s)
    blobs = np.isin(labels, keep) if keep else np.zeros(labels.shape, bool)
    st["blobs"] = blobs
    return CountResult(detections=region_detections(labels, keep), mask=blobs, stages=st)
