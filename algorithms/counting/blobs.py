"""Image filters and blob helpers shared by the counting methods (chapter 5).

All filters are "border limited" (5.2.4, method A): a window that crosses the image border is
averaged over its part inside the image, not over padded values.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.counting import FruitDetection
from algorithms.cvtypes import f32, i32, u8

__all__ = ["disk", "ellipse_from_points", "hessian_magnitude", "label_blobs", "local_mean",
           "local_variance", "odd_window", "region_detections", "ycbcr"]


def odd_window(length_native_px: float, scale: float, minimum: int = 1) -> int:
    """An odd window size in pixels for a length given at the native 4752 px width."""
    n = max(int(round(length_native_px * scale)), minimum)
    return n if n % 2 else n + 1


def disk(radius_px: float) -> NDArray[np.uint8]:
    """Elliptical (disk) structuring element of the given radius (at least 1 x 1)."""
    r = max(int(round(radius_px)), 0)
    return u8(cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))


def local_mean(image: NDArray, size_hw: tuple[int, int]) -> NDArray[np.float32]:
    """Border-limited mean over a ``size_hw`` = (rows, cols) window centred on each pixel.

    Parameters
    ----------
    image : (H, W) ndarray
    size_hw : tuple of int
        Window height and width in pixels.

    Returns
    -------
    (H, W) float32 ndarray
        The mean of the window's pixels that lie inside the image.
    """
    img = np.asarray(image, np.float32)
    k = (max(int(size_hw[1]), 1), max(int(size_hw[0]), 1))  # OpenCV wants (width, height)
    s = f32(cv2.boxFilter(img, cv2.CV_32F, k, normalize=False, borderType=cv2.BORDER_CONSTANT))
    n = f32(cv2.boxFilter(np.ones_like(img), cv2.CV_32F, k, normalize=False,
                          borderType=cv2.BORDER_CONSTANT))
    return s / n


def local_variance(image: NDArray, size: int) -> NDArray[np.float32]:
    """Border-limited intensity variance in a ``size`` x ``size`` window (0 = flat).

    Parameters
    ----------
    image : (H, W) ndarray
    size : int
        Window side in pixels.

    Returns
    -------
    (H, W) float32 ndarray
        ``E[I^2] - E[I]^2`` over the window, clipped at 0.
    """
    img = np.asarray(image, np.float32)
    m = local_mean(img, (size, size))
    m2 = local_mean(img * img, (size, size))
    return np.maximum(m2 - m * m, 0.0)


def hessian_magnitude(image: NDArray, sigma_px: float) -> NDArray[np.float32]:
    """Largest absolute eigenvalue of the scale-normalised Hessian (``sigma^2 H``).

    Parameters
    ----------
    image : (H, W) ndarray
        Grey levels.
    sigma_px : float
        Gaussian scale in pixels. The ``sigma^2`` normalisation makes the response of a
        structure of a given relative size independent of the image resolution.

    Returns
    -------
    (H, W) float32 ndarray
    """
    img = np.asarray(image, np.float32)
    s = max(float(sigma_px), 0.5)
    g = cv2.GaussianBlur(img, (0, 0), s, borderType=cv2.BORDER_REFLECT)
    dxx = cv2.Sobel(g, cv2.CV_32F, 2, 0, ksize=3)
    dyy = cv2.Sobel(g, cv2.CV_32F, 0, 2, ksize=3)
    dxy = cv2.Sobel(g, cv2.CV_32F, 1, 1, ksize=3)
    half_tr = 0.5 * (dxx + dyy)
    root = np.sqrt(0.25 * (dxx - dyy) ** 2 + dxy * dxy)
    return (s * s) * np.maximum(np.abs(half_tr + root), np.abs(half_tr - root))


def ycbcr(rgb: NDArray[np.uint8]) -> tuple[NDArray[np.float32], ...]:
    """ITU-R BT.601 full-range ``(Y, Cb, Cr)`` planes of an RGB image, 0..255 floats."""
    f = rgb.astype(np.float32)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    y = 0.299 * r + 0.587 * g + 0.114 * b
    cb = 128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b
    cr = 128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b
    return y, cb, cr


def label_blobs(mask: NDArray[np.bool_], min_area_px: float = 0.0
                ) -> tuple[NDArray[np.int32], list[int]]:
    """8-connected components of ``mask`` and the labels of those larger than ``min_area_px``.

    Returns
    -------
    labels : (H, W) int32 ndarray
        0 = background, 1..N components.
    keep : list of int
        Labels whose area is greater than ``min_area_px``.
    """
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8),
                                                           connectivity=8, ltype=cv2.CV_32S)
    keep = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] > min_area_px]
    return i32(labels), keep


def ellipse_from_points(xs: NDArray, ys: NDArray) -> tuple[float, float, float, float, float]:
    """Ellipse with the first and second moments of a filled region's pixels.

    A uniformly filled ellipse of semi-axes ``a, b`` has variances ``a^2 / 4`` and ``b^2 / 4``
    along its axes, so ``a = 2 sqrt(lambda_max)``.

    Returns
    -------
    tuple of float
        ``(cx, cy, a, b, angle_deg)``, ``a >= b``.
    """
    x = np.asarray(xs, np.float64)
    y = np.asarray(ys, np.float64)
    cx, cy = float(x.mean()), float(y.mean())
    cov = np.cov(np.stack([x - cx, y - cy])) if x.size > 1 else np.zeros((2, 2))
    cov = cov + np.eye(2) / 12.0  # a pixel's own extent
    w, v = np.linalg.eigh(cov)
    a, b = 2.0 * np.sqrt(max(w[1], 0.0)), 2.0 * np.sqrt(max(w[0], 0.0))
    angle = float(np.degrees(np.arctan2(v[1, 1], v[0, 1])))
    return cx, cy, float(a), float(b), angle


def region_detections(labels: NDArray[np.int32], keep: list[int]) -> tuple[FruitDetection, ...]:
    """One :class:`FruitDetection` per kept label: centroid, area, bounding box, moment ellipse."""
    if not keep:
        return ()
    ys, xs = np.nonzero(labels)
    lab = labels[ys, xs]
    order = np.argsort(lab, kind="stable")
    ys, xs, lab = ys[order], xs[order], lab[order]
    starts = np.searchsorted(lab, keep)
    ends = np.searchsorted(lab, keep, side="right")
    out = []
    for s, e in zip(starts, ends):
        x, y = xs[s:e], ys[s:e]
        ell = ellipse_from_points(x, y)
        out.append(FruitDetection(centre_xy=np.array(ell[:2]), area_px=float(e - s),
                                  bbox=(int(x.min()), int(y.min()), int(x.max()) + 1,
                                        int(y.max()) + 1), ellipse=ell, score=1.0))
    return tuple(out)
