"""Method B's pixel features and colour histograms (5.2.4 (a) and the trunk test).

:func:`pixel_features` gives ``R, G, B`` and the square root of the local intensity variance
``S`` of every pixel, which the KNN classifier quantises; :func:`colour_histogram_probability`
is the normalised colour histogram that the fruit-versus-trunk index ``sigma`` compares.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from algorithms.counting.blobs import local_variance, odd_window
from algorithms.counting.method_b.params import MethodBParams

__all__ = ["colour_histogram_probability", "pixel_features"]


def pixel_features(rgb: NDArray[np.uint8], scale: float, params: MethodBParams
                   ) -> NDArray[np.float32]:
    """(H, W, 4) features ``R, G, B, sqrt(S)`` of every pixel.

    ``S`` is the border-limited variance of the intensity ``(R + G + B) / 3`` in an
    ``Rs x Rs`` window (5.2.4). The KNN uses its square root, the local standard deviation in
    grey levels, so that its spread is comparable to that of the colour channels; the order of
    pixels by smoothness is unchanged.
    """
    f = rgb.astype(np.float32)
    intensity = f.mean(axis=2)
    s = local_variance(intensity, odd_window(params.smoothness_window_px, scale, 3))
    return np.concatenate([f, np.sqrt(s)[..., None]], axis=2)


def _quantise(feat: NDArray[np.float32]) -> NDArray[np.int64]:
    """Cell code of each feature vector: RGB in steps of 4, sqrt(S) in steps of 1 (to 63)."""
    q = np.empty(feat.shape[:-1] + (4,), np.int64)
    q[..., :3] = np.clip(feat[..., :3] // 4, 0, 63)
    q[..., 3] = np.clip(np.round(feat[..., 3]), 0, 63)
    return ((q[..., 0] * 64 + q[..., 1]) * 64 + q[..., 2]) * 64 + q[..., 3]


def _cell_centres(codes: NDArray[np.int64]) -> NDArray[np.float32]:
    out = np.empty((codes.size, 4), np.float32)
    c = codes.copy()
    out[:, 3] = c % 64
    c //= 64
    for j in (2, 1, 0):
        out[:, j] = (c % 64) * 4 + 1.5
        c //= 64
    return out


def _colour_bin(rgb_flat: NDArray[np.uint8], bins: int) -> NDArray[np.int64]:
    q = (rgb_flat.astype(np.int64) * bins) // 256
    return (q[:, 0] * bins + q[:, 1]) * bins + q[:, 2]


def colour_histogram_probability(rgb_pixels: NDArray[np.uint8], bins: int
                                 ) -> NDArray[np.float64]:
    """(bins**3,) normalised RGB histogram of (N, 3) pixels: ``P(I | class)`` per colour bin."""
    h = np.bincount(_colour_bin(rgb_pixels.reshape(-1, 3), bins), minlength=bins ** 3)
    total = h.sum()
    return h / total if total else h.astype(np.float64)
