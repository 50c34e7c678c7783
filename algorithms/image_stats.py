"""Image statistics that decide whether a simulated fruit image looks like a real one.

:func:`image_statistics` measures, on one RGB image and its fruit mask, what domain
randomisation must cover: the colour of fruit and background in chapter 5's YCbCr (the methods'
thresholds are on Y, Cb and Cr) and chapter 4's CIELAB, the fruit length in pixels, sharpness
and noise at a common fruit scale, exposure (luma percentiles, clipped and black pixels) and,
for a JPEG file, the encoder's quality (read by :func:`recordings.image_masks.jpeg_quality`).
:func:`summarise_statistics` gives the median and the 5th-95th percentile range of each over a
set: the measured ranges a randomised world is drawn from.

Sharpness is the variance of the Laplacian of the luma after resizing the image so that the
median fruit is :data:`FRUIT_SCALE_PX` long, so that a sim image and a real one of different
resolutions compare at the same fruit size; noise is the estimate of the
luma's Gaussian noise sigma at the image's own resolution by Immerkaer's method
(:func:`noise_sigma`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["FRUIT_SCALE_PX", "STAT_KEYS", "image_statistics", "noise_sigma", "sharpness",
           "summarise_statistics"]

#: fruit length the sharpness is measured at (pixels)
FRUIT_SCALE_PX = 40.0

STAT_KEYS = ("fruit_y", "fruit_cb", "fruit_cr", "fruit_l", "fruit_a", "fruit_b",
             "background_y", "background_cb", "background_cr", "fruit_px", "fruit_fraction",
             "sharpness", "noise_sigma", "luma_p1", "luma_p50", "luma_p99", "clipped_fraction",
             "black_fraction", "jpeg_quality")


_IMMERKAER = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float64)


def noise_sigma(gray: NDArray) -> float:
    """Gaussian noise sigma of a grey image (Immerkaer 1996, "Fast noise variance estimation").

    ``sqrt(pi / 2) / (6 (W - 2) (H - 2)) * sum |I * N|`` with ``N`` the difference of two
    Laplacian masks, which cancels image structure up to second order; edges still add a
    little, so textured images read slightly noisier than they are.
    """
    g = np.asarray(gray, np.float64)
    h, w = g.shape
    if h < 3 or w < 3:
        return math.nan
    r = cv2.filter2D(g, -1, _IMMERKAER, borderType=cv2.BORDER_REFLECT)[1:-1, 1:-1]
    return float(math.sqrt(math.pi / 2) * np.abs(r).sum() / (6 * (w - 2) * (h - 2)))


def sharpness(gray: NDArray, fruit_px: float) -> float:
    """Variance of the Laplacian of ``gray`` at the common fruit scale.

    The image is resized so that a ``fruit_px``-long fruit is :data:`FRUIT_SCALE_PX` long (NaN
    ``fruit_px``: measured at the image's own scale).
    """
    s = FRUIT_SCALE_PX / fruit_px if np.isfinite(fruit_px) and fruit_px > 0 else 1.0
    g = np.asarray(gray, np.float32)
    if s != 1.0:
        g = np.asarray(cv2.resize(g, (max(8, round(g.shape[1] * s)),
                                      max(8, round(g.shape[0] * s))),
                                  interpolation=cv2.INTER_AREA), np.float32)
    return float(cv2.Laplacian(g, cv2.CV_32F).var())


def image_statistics(rgb: NDArray[np.uint8], fruit: NDArray[np.bool_], fruit_px: float,
                     jpeg_quality: float = math.nan) -> dict[str, float]:
    """The statistics of one image (module docstring); NaN where undefined.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    fruit : (H, W) bool
        Fruit pixels (labels drawn, or the simulator's truth).
    fruit_px : float
        Median fruit length in pixels (NaN: sharpness at the image's own scale).
    jpeg_quality : float
        The file's JPEG quality (:func:`recordings.image_masks.jpeg_quality`), passed through;
        NaN for an image that was never a JPEG.
    """
    ycc = cv2.cvtColor(rgb, cv2.COLOR_RGB2YCrCb).astype(np.float64)  # Y, Cr, Cb
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(np.float64)
    y = ycc[..., 0]
    out: dict[str, float] = {}
    for name, m in (("fruit", fruit), ("background", ~fruit)):
        have = bool(m.any())
        out[f"{name}_y"] = float(y[m].mean()) if have else math.nan
        out[f"{name}_cb"] = float(ycc[..., 2][m].mean()) if have else math.nan
        out[f"{name}_cr"] = float(ycc[..., 1][m].mean()) if have else math.nan
    have = bool(fruit.any())
    # OpenCV's 8-bit Lab: L * 255 / 100, a and b offset by 128
    out["fruit_l"] = float(lab[..., 0][fruit].mean() * 100 / 255) if have else math.nan
    out["fruit_a"] = float(lab[..., 1][fruit].mean() - 128) if have else math.nan
    out["fruit_b"] = float(lab[..., 2][fruit].mean() - 128) if have else math.nan
    out["fruit_px"] = float(fruit_px)
    out["fruit_fraction"] = float(fruit.mean())
    out["sharpness"] = sharpness(y, fruit_px)
    out["noise_sigma"] = noise_sigma(y)
    p1, p50, p99 = np.percentile(y, [1, 50, 99])
    out["luma_p1"], out["luma_p50"], out["luma_p99"] = float(p1), float(p50), float(p99)
    out["clipped_fraction"] = float((rgb >= 250).any(axis=2).mean())
    out["black_fraction"] = float((y < 10).mean())
    out["jpeg_quality"] = float(jpeg_quality)
    return out


def summarise_statistics(rows: Iterable[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Per statistic over a set: ``median``, ``p05``, ``p95`` and ``n`` (finite values only)."""
    rows = list(rows)
    out = {}
    for k in STAT_KEYS:
        v = np.array([r.get(k, math.nan) for r in rows], float)
        v = v[np.isfinite(v)]
        out[k] = ({"median": float(np.median(v)), "p05": float(np.percentile(v, 5)),
                   "p95": float(np.percentile(v, 95)), "n": int(v.size)} if v.size else
                  {"median": math.nan, "p05": math.nan, "p95": math.nan, "n": 0})
    return out
