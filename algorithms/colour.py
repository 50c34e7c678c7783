"""CIELAB from sRGB, in the three variants the testbed relies on, and the CIE76 difference.

All three compute CIELAB (D65 white, 2 degree observer) of gamma-encoded sRGB, but they are not
interchangeable: each is pinned, bit for bit, to what a part of the testbed was built and
checked against, and their results differ in the last digits (float variants) or are quantised
(the 8-bit variant). Keep them apart; do not swap one for another.

:func:`lab_from_rgb`
    Float sRGB in [0, 1] of any shape ``(..., 3)`` -> float64 ``L*, a*, b*``, from the textbook
    definitions (Lindbloom's sRGB matrix, exact ``6/29`` constants). Used for design constants
    such as the fruit-leaf colour difference of the scenes (:func:`delta_e76`). It agrees with
    scikit-image to about 0.01 but not bit for bit.
:func:`skimage_lab_from_rgb`
    A uint8 image -> float64 ``L*`` (0-100), ``a*``, ``b*``, bit for bit
    ``skimage.color.rgb2lab(img_as_float(rgb))``, faster. Quick shift uses it so that its
    superpixels are label for label scikit-image's.
:func:`opencv_lab_from_rgb`
    A uint8 image -> uint8 Lab as OpenCV's ``COLOR_RGB2LAB`` stores it (``L * 255 / 100``,
    ``a + 128``, ``b + 128``, rounded), for colour histograms over 8-bit bins.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.cvtypes import u8

__all__ = ["delta_e76", "lab_from_rgb", "opencv_lab_from_rgb", "skimage_lab_from_rgb"]


def lab_from_rgb(rgb: ArrayLike) -> NDArray[np.float64]:
    """CIELAB (D65) of sRGB colours, from the textbook formulas.

    Parameters
    ----------
    rgb : (..., 3) array_like
        sRGB values in [0, 1] (gamma-encoded, as stored in images and in MuJoCo colours).

    Returns
    -------
    (..., 3) float64 ndarray
        ``L*, a*, b*``.

    Notes
    -----
    Not bit for bit :func:`skimage.color.rgb2lab` (that is :func:`skimage_lab_from_rgb`): the
    sRGB matrix and the linear segment's constants differ in the last digits, so the two agree
    to about 0.01. The scenes' colour-difference constants are computed with this one.
    """
    c = np.asarray(rgb, dtype=np.float64)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124564, 0.3575761, 0.1804375],
                  [0.2126729, 0.7151522, 0.0721750],
                  [0.0193339, 0.1191920, 0.9503041]])
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    eps = (6 / 29) ** 3
    f = np.where(xyz > eps, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]),
                     200 * (f[..., 1] - f[..., 2])], axis=-1)


def delta_e76(rgb_a: ArrayLike, rgb_b: ArrayLike) -> float:
    """CIE76 colour difference Delta E*ab between two sRGB colours.

    Parameters
    ----------
    rgb_a, rgb_b : (3,) array_like
        sRGB values in [0, 1].

    Returns
    -------
    float
        Euclidean distance of their :func:`lab_from_rgb` values.
    """
    return float(np.linalg.norm(lab_from_rgb(rgb_a) - lab_from_rgb(rgb_b)))


def skimage_lab_from_rgb(rgb: NDArray[np.uint8]) -> NDArray[np.float64]:
    """CIELAB (D65, 2 degree observer; L in 0-100) of an sRGB uint8 image, float64.

    Bit for bit :func:`skimage.color.rgb2lab` of ``img_as_float(rgb)`` (checked on all
    2**24 colours), in about 30 ms instead of 55 ms for 720x480: the sRGB decoding, the slow
    ``np.power`` half, is the same NumPy expression evaluated once on the 256 possible values
    and looked up; the matrix product and :func:`skimage.color.xyz2lab` are scikit-image's own.

    Parameters
    ----------
    rgb : (..., 3) uint8 ndarray
        sRGB image.

    Returns
    -------
    (..., 3) float64 ndarray
        ``L*, a*, b*``.
    """
    from skimage.color import xyz2lab
    from skimage.color.colorconv import xyz_from_rgb

    linear = _srgb_decoding_table()[rgb]
    return xyz2lab(linear @ xyz_from_rgb.T.astype(linear.dtype))


@functools.cache
def _srgb_decoding_table() -> NDArray[np.float64]:
    """Linear value of each uint8 sRGB level, computed as :func:`skimage.color.rgb2xyz` does."""
    from skimage.util import img_as_float

    v = img_as_float(np.arange(256, dtype=np.uint8))
    mask = v > 0.04045
    v[mask] = np.power((v[mask] + 0.055) / 1.055, 2.4)
    v[~mask] /= 12.92
    v.flags.writeable = False
    return v


def opencv_lab_from_rgb(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """8-bit CIELAB of an sRGB uint8 image, as OpenCV computes and stores it.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
        sRGB image.

    Returns
    -------
    (H, W, 3) uint8 ndarray
        ``L * 255 / 100``, ``a + 128``, ``b + 128``, rounded (``cv2.COLOR_RGB2LAB``); OpenCV's
        own fixed-point arithmetic, so it differs from the float variants by its quantisation.
    """
    return u8(cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB))
