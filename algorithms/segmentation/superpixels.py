"""Superpixels and their adjacency graph (dissertation 4.2.3).

Quick-shift in CIELAB (Vedaldi and Soatto's mode seeking on (x, y, L, a, b); scikit-image's port
of VLFeat's ``vl_quickseg``, reimplemented in Numba in :mod:`algorithms.segmentation.quickshift`
with identical labels) with the chapter's ratio 0.5, kernel size 2 and maximum distance 6, and
SLIC as an option. :func:`superpixel_graph` gives the adjacency of the superpixels
(4-connected pixel neighbours with different labels), the length of each shared boundary in
pixels and each superpixel's mean CIELAB colour, which the neighbour histograms and the CRF use.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import cv2
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from algorithms.checks import check_rgb, coerce_enum
from algorithms.errors import ValidationError

__all__ = ["SuperpixelGraph", "SuperpixelMethod", "SuperpixelParams", "superpixel_graph",
           "superpixels"]


class SuperpixelMethod(enum.StrEnum):
    """The over-segmentation :func:`superpixels` runs."""

    #: Quick-shift mode seeking in (x, y, L, a, b), the chapter's (4.2.3).
    QUICKSHIFT = "quickshift"
    #: scikit-image's SLIC, superpixels of about ``slic_region_px`` pixels.
    SLIC = "slic"


@dataclass(frozen=True, kw_only=True)
class SuperpixelParams:
    """Over-segmentation settings.

    Attributes
    ----------
    method : SuperpixelMethod
        Quick-shift is the chapter's (4.2.3); SLIC gives superpixels of a set size.
    ratio : float
        Quick-shift's colour-versus-position weight (4.2.3: 0.5).
    kernel_size : float
        Quick-shift's Gaussian kernel width (4.2.3: 2).
    max_dist : float
        Quick-shift's cut-off distance for linking (4.2.3: 6).
    slic_region_px : int
        SLIC's target superpixel area in pixels (about quick-shift's at these settings).
    slic_compactness : float
        SLIC's colour-versus-space trade-off (scikit-image's default 10).
    """

    method: SuperpixelMethod = SuperpixelMethod.QUICKSHIFT
    ratio: float = 0.5
    kernel_size: float = 2.0
    max_dist: float = 6.0
    slic_region_px: int = 150
    slic_compactness: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "method",
                           coerce_enum("SuperpixelParams.method", self.method, SuperpixelMethod))
        for name in ("ratio", "kernel_size", "max_dist", "slic_compactness"):
            if not getattr(self, name) > 0:
                raise ValidationError(f"{name}: expected a positive number, got "
                                      f"{getattr(self, name)}")
        if self.slic_region_px < 4:
            raise ValidationError(f"slic_region_px: expected >= 4, got {self.slic_region_px}")


def _check_rgb(rgb: NDArray) -> None:
    check_rgb("rgb", rgb)
    if rgb.shape[0] < 2 or rgb.shape[1] < 2:
        raise ValidationError(f"rgb: expected an image of at least 2x2, got {rgb.shape}")


def superpixels(rgb: NDArray[np.uint8], params: SuperpixelParams = SuperpixelParams()
                ) -> NDArray[np.int32]:
    """Label image (H, W) int32 with superpixel ids ``0..K-1`` (every id used).

    Quick-shift is :func:`algorithms.segmentation.quickshift.quickshift` (seed 0), whose labels
    equal ``skimage.segmentation.quickshift(rgb, ratio, kernel_size, max_dist,
    convert2lab=True, rng=0)``'s; SLIC is scikit-image's.
    """
    _check_rgb(rgb)
    if params.method is SuperpixelMethod.QUICKSHIFT:
        from algorithms.segmentation.quickshift import quickshift

        # already 0..K-1, every id used
        return quickshift(rgb, ratio=params.ratio, kernel_size=params.kernel_size,
                          max_dist=params.max_dist, seed=0)
    from skimage.segmentation import slic

    n = max(1, rgb.shape[0] * rgb.shape[1] // params.slic_region_px)
    lab = slic(rgb, n_segments=n, compactness=params.slic_compactness, start_label=0,
               convert2lab=True)
    _, dense = np.unique(lab.ravel(), return_inverse=True)
    return dense.reshape(lab.shape).astype(np.int32)


@dataclass(frozen=True, eq=False)
class SuperpixelGraph:
    """Adjacency of ``n`` superpixels.

    Attributes
    ----------
    n : int
    adjacency : scipy.sparse.csr_matrix (n, n) bool
        Symmetric, no self-loops.
    boundary_px : scipy.sparse.csr_matrix (n, n) float64
        Shared boundary length in pixel edges (symmetric).
    mean_lab : (n, 3) float64
        Mean CIELAB colour (L in 0-100).
    size_px : (n,) int64
        Pixels per superpixel.
    """

    n: int
    adjacency: sp.csr_matrix
    boundary_px: sp.csr_matrix
    mean_lab: NDArray[np.float64]
    size_px: NDArray[np.int64]

    def within_hops(self, hops: int) -> sp.csr_matrix:
        """Boolean (n, n): superpixels reachable in at most ``hops`` steps (self included)."""
        if hops < 0:
            raise ValidationError(f"hops: expected a non-negative integer, got {hops}")
        step = (self.adjacency + sp.identity(self.n, format="csr", dtype=bool)).astype(np.int32)
        reach = sp.identity(self.n, format="csr", dtype=np.int32)
        for _ in range(hops):
            reach = (reach @ step).astype(bool).astype(np.int32)
        return reach.astype(bool).tocsr()


def superpixel_graph(labels: NDArray[np.int32], rgb: NDArray[np.uint8]) -> SuperpixelGraph:
    """The adjacency graph, boundary lengths and mean colours of a superpixel label image."""
    _check_rgb(rgb)
    if labels.shape != rgb.shape[:2]:
        raise ValidationError(f"labels: expected shape {rgb.shape[:2]}, got {labels.shape}")
    n = int(labels.max()) + 1
    pairs = []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        d = a != b
        pairs.append(np.stack([a[d], b[d]], axis=1))
    e = np.concatenate(pairs).astype(np.int64)
    e = np.concatenate([e, e[:, ::-1]])
    w = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    w.sum_duplicates()
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).reshape(-1, 3).astype(np.float64)
    lab[:, 0] *= 100.0 / 255.0
    lab[:, 1:] -= 128.0
    flat = labels.ravel()
    size = np.bincount(flat, minlength=n)
    mean = np.stack([np.bincount(flat, lab[:, k], minlength=n) for k in range(3)],
                    axis=1).astype(np.float64, copy=False)  # weighted counts: float64 already
    mean /= np.maximum(size, 1)[:, None]
    return SuperpixelGraph(n, (w > 0).tocsr(), w.astype(np.float64), mean, size.astype(np.int64))
