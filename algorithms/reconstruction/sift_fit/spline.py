"""Dense SIFT of a key-frame as a cubic B-spline field (6.2.4, steps 3-4).

``_DescriptorSpline`` computes dense SIFT on a padded crop of the image (equal to the whole
image's descriptors there), prefilters it into cubic B-spline coefficients (Unser 1999) and reads
descriptors at sub-pixel positions; the crop grows when the samples near an inner edge.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.ndimage
from numpy.typing import NDArray

from algorithms.segmentation.dsift import DESCRIPTOR_SIZE, DenseSiftParams, dense_sift

__all__: list[str] = []

# Dense-SIFT grid samples kept between an evaluated point and an edge of the spline window that
# is not the image's own edge: the cubic B-spline prefilter's boundary error decays as
# 0.268^k (its pole), 0.268^10 = 2e-6 relative.
_SPLINE_GUARD = 10


class _DescriptorSpline:
    """Dense SIFT of one image, readable at sub-pixel positions by cubic B-spline interpolation.

    Descriptors are computed on a crop of the image padded so that they equal the whole image's,
    then prefiltered once (``scipy.ndimage.spline_filter1d`` along rows and columns, mirror
    boundary; the 128 channels are independent) into B-spline coefficients. A sample gathers the
    4x4 neighbouring coefficient vectors and weights them with the cubic B-spline basis. The
    window grows (is rebuilt) when a sample comes within ``_SPLINE_GUARD`` grid samples of an
    edge that is not the image's.
    """

    def __init__(self, image: NDArray, params: DenseSiftParams) -> None:
        self._image = image
        self._params = params
        b, step = params.bin_size, params.step
        h, w = image.shape[:2]
        self._x0 = 2.0 * b - 0.5
        self._step = step
        self._grid_shape = ((h - 4 * b) // step + 1, (w - 4 * b) // step + 1)
        # pixels of context beyond a descriptor's 4b support that change it: the bilinear bin
        # kernel (b), the smoothing (4 sigma) and the central difference (1), rounded up to the
        # grid step so that the crop's grid stays aligned with the image's
        reach = b + int(math.ceil(4.0 * params.resolved_sigma)) + 2
        self._pad = int(math.ceil(reach / step)) * step
        # grid rows i0..i1, cols j0..j1 of the window, and its B-spline coefficients
        self._window: tuple[tuple[int, int, int, int], NDArray[np.float32]] | None = None

    def sample(self, uv: NDArray[np.float64]) -> NDArray[np.float32]:
        """Interpolated descriptors at pixel positions ``uv`` (N, 2) inside the grid: (N, 128)."""
        gx = (uv[:, 0] - self._x0) / self._step
        gy = (uv[:, 1] - self._x0) / self._step
        if len(gx) == 0:
            return np.zeros((0, DESCRIPTOR_SIZE), np.float32)
        (i0, _, j0, _), coeffs = self._ensure(float(gy.min()), float(gy.max()),
                                              float(gx.min()), float(gx.max()))
        return _bspline_gather(coeffs, gy - i0, gx - j0)

    def _ensure(self, y_lo: float, y_hi: float, x_lo: float, x_hi: float
                ) -> tuple[tuple[int, int, int, int], NDArray[np.float32]]:
        """The window covering the grid box, rebuilt when the box nears an inner edge."""
        hg, wg = self._grid_shape
        if self._window is not None:
            i0, i1, j0, j1 = self._window[0]
            g = _SPLINE_GUARD
            if ((i0 == 0 or y_lo >= i0 + g) and (i1 == hg - 1 or y_hi <= i1 - g)
                    and (j0 == 0 or x_lo >= j0 + g) and (j1 == wg - 1 or x_hi <= j1 - g)):
                return self._window
            # grow to cover the old window too, so that repeated samples settle on one window
            y_lo, y_hi = min(y_lo, i0 + g), max(y_hi, i1 - g)
            x_lo, x_hi = min(x_lo, j0 + g), max(x_hi, j1 - g)
        my = _SPLINE_GUARD + 0.25 * (y_hi - y_lo)
        mx = _SPLINE_GUARD + 0.25 * (x_hi - x_lo)
        i0 = max(0, int(math.floor(y_lo - my)))
        i1 = min(hg - 1, int(math.ceil(y_hi + my)))
        j0 = max(0, int(math.floor(x_lo - mx)))
        j1 = min(wg - 1, int(math.ceil(x_hi + mx)))
        self._window = ((i0, i1, j0, j1), self._build(i0, i1, j0, j1))
        return self._window

    def _build(self, i0: int, i1: int, j0: int, j1: int) -> NDArray[np.float32]:
        b, step, pad = self._params.bin_size, self._step, self._pad
        h, w = self._image.shape[:2]
        r0, c0 = max(0, i0 * step - pad), max(0, j0 * step - pad)
        r1 = min(h, i1 * step + 4 * b + pad)
        c1 = min(w, j1 * step + 4 * b + pad)
        desc = dense_sift(self._image[r0:r1, c0:c1], self._params).descriptors
        gi, gj = i0 - r0 // step, j0 - c0 // step
        desc = desc[gi:gi + i1 - i0 + 1, gj:gj + j1 - j0 + 1]
        coeffs = scipy.ndimage.spline_filter1d(desc, 3, axis=0, output=np.float32, mode="mirror")
        coeffs = scipy.ndimage.spline_filter1d(coeffs, 3, axis=1, output=np.float32,
                                               mode="mirror")
        # two more samples on each side, continued as the prefilter's mirror boundary assumes,
        # so that the 4x4 support of any point of the window is in the array
        return np.pad(coeffs, ((2, 2), (2, 2), (0, 0)), mode="reflect")


def _bspline_weights(t: NDArray[np.float64]) -> NDArray[np.float32]:
    """Cubic B-spline weights of the taps ``floor - 1 .. floor + 2`` at fraction ``t``: (N, 4)."""
    t2, t3 = t * t, t * t * t
    u = 1.0 - t
    return np.stack([u * u * u, 3 * t3 - 6 * t2 + 4, -3 * t3 + 3 * t2 + 3 * t + 1, t3],
                    axis=1).astype(np.float32) / np.float32(6.0)


def _bspline_gather(coeffs: NDArray[np.float32], gy: NDArray[np.float64],
                    gx: NDArray[np.float64]) -> NDArray[np.float32]:
    """Evaluate the spline with padded coefficients (H + 4, W + 4, C) at window coords (N,)."""
    hp, wp, c = coeffs.shape
    fy, fx = np.floor(gy), np.floor(gx)
    wy, wx = _bspline_weights(gy - fy), _bspline_weights(gx - fx)
    # tap k (0..3) of floor index f sits at padded index f - 1 + k + 2; clip guards the last
    # sample of the window (f = n - 1 still reads index n + 3 < n + 4)
    iy = np.clip(fy.astype(np.intp) + 1, 0, hp - 4)
    ix = np.clip(fx.astype(np.intp) + 1, 0, wp - 4)
    k = np.arange(4)
    flat = (iy[:, None, None] + k[None, :, None]) * wp + (ix[:, None, None] + k[None, None, :])
    taps = np.take(coeffs.reshape(-1, c), flat.reshape(len(gy), 16), axis=0)  # (N, 16, C)
    weights = (wy[:, :, None] * wx[:, None, :]).reshape(len(gy), 16)
    return np.einsum("nk,nkc->nc", weights, taps)
