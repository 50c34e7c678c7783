"""Quick-shift superpixels in Numba, label for label the same as scikit-image 0.26's.

Vedaldi and Soatto's quick shift on (x, y, ratio * L, ratio * a, ratio * b): each pixel's Parzen
density is a sum of Gaussians (width ``kernel_size``) over a square window of half-width
``ceil(3 * kernel_size)``, and each pixel links to the nearest pixel in that window with a
higher density, unless it is farther than ``max_dist``. The trees of links are the superpixels.

This is scikit-image's algorithm (``skimage.segmentation.quickshift`` with ``sigma=0`` and
``convert2lab=True``) step for step, down to the order of the floating-point sums, its
tie-breaking noise (``normal(scale=1e-5)`` from ``default_rng(seed)``, the densities' starting
values) and its CIELAB conversion (:func:`skimage.color.rgb2lab`, computed here by
:func:`algorithms.colour.skimage_lab_from_rgb`), so the labels are identical, not just similar.
Only the work is organised differently: the rows run in parallel
(``numba.prange``), the pixels of a row side by side (vectorised), and each Gaussian weight,
being symmetric in its two pixels, is computed once and used for both, which halves the
exponentials. The exponential is our own (:func:`_exp_scaled`: Cody-Waite reduction and a
polynomial, within 1 ulp of the C library's ``exp`` that scikit-image's Cython calls, tested),
because a call into the C library cannot be vectorised and was two thirds of the time. A
weight may thus differ from scikit-image's in its last bit; a label could change only where
two neighbouring densities agree to about 1e-14, against the 1e-5 noise that separates them,
and on every image tested (the tests' and the benchmark's 720x480 photo) the labels are
identical. On a 720x480 frame this takes about a quarter of scikit-image's time on one core,
and it scales with cores (``NUMBA_NUM_THREADS`` caps them; the sweeps set it per worker).
Numba may pick GNU OpenMP for its threads, which does not survive ``fork()`` after a parallel
call: start process pools with "spawn", as the sweeps do.
"""

from __future__ import annotations

import math
import os

import numba
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import check_rgb
from algorithms.colour import skimage_lab_from_rgb
from algorithms.errors import ValidationError

__all__ = ["quickshift", "quickshift_features"]

# Numba tries TBB first by default and warns when the TBB it finds is too old (as the one some
# wheels bring here); OpenMP, then Numba's own work queue, avoid that probe. A user's
# NUMBA_THREADING_LAYER or NUMBA_THREADING_LAYER_PRIORITY still decides.
if "NUMBA_THREADING_LAYER" not in os.environ and \
        "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ:
    # numba.config defines its options at run time, out of the type checker's sight
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]  # type: ignore[attr-defined]

#: scale of the tie-breaking noise added to the densities (scikit-image's)
NOISE_SCALE = 1e-5


def quickshift(rgb: NDArray[np.uint8], *, ratio: float = 0.5, kernel_size: float = 2.0,
               max_dist: float = 6.0, seed: int = 0) -> NDArray[np.int32]:
    """Quick-shift superpixels of an RGB image.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
        sRGB image.
    ratio : float
        Weight of colour (CIELAB, L in 0-100) against position (pixels).
    kernel_size : float
        Width of the Gaussian density kernel in pixels, at least 1.
    max_dist : float
        Longest link kept, in the scaled (x, y, L, a, b) space.
    seed : int
        Seed of :func:`numpy.random.default_rng` for the tie-breaking noise (scikit-image's
        ``rng``).

    Returns
    -------
    (H, W) int32
        Superpixel ids ``0..K-1``, every id used, numbered in raster order of each tree's root;
        identical to ``skimage.segmentation.quickshift(rgb, ratio=ratio,
        kernel_size=kernel_size, max_dist=max_dist, convert2lab=True, rng=seed)``.

    Examples
    --------
    >>> img = np.zeros((8, 8, 3), np.uint8)
    >>> img[:, 4:] = 255
    >>> np.unique(quickshift(img, kernel_size=1.0)).size > 1
    True
    """
    check_rgb("rgb", rgb)
    if not ratio > 0:
        raise ValidationError(f"ratio: expected a positive number, got {ratio}")
    features = np.ascontiguousarray(skimage_lab_from_rgb(rgb) * ratio)
    return quickshift_features(features, kernel_size=kernel_size, max_dist=max_dist, seed=seed)


def quickshift_features(features: NDArray[np.float64], *, kernel_size: float, max_dist: float,
                        seed: int = 0) -> NDArray[np.int32]:
    """Quick shift on an image of already scaled feature vectors.

    Parameters
    ----------
    features : (H, W, C) float64
        Per-pixel features in units of pixels (scikit-image's ``image * ratio``).
    kernel_size, max_dist, seed
        As in :func:`quickshift`.

    Returns
    -------
    (H, W) int32
        Superpixel ids ``0..K-1`` in raster order of the roots.
    """
    if not isinstance(features, np.ndarray) or features.ndim != 3 or \
            features.dtype != np.float64 or features.shape[2] < 1:
        raise ValidationError(f"features: expected an (H, W, C) float64 array, got "
                              f"{getattr(features, 'shape', None)} "
                              f"{getattr(features, 'dtype', '')}")
    if not kernel_size >= 1:
        raise ValidationError(f"kernel_size: expected a number >= 1, got {kernel_size}")
    if not max_dist > 0:
        raise ValidationError(f"max_dist: expected a positive number, got {max_dist}")
    kernel_size = float(kernel_size)  # scikit-image computes in float64
    h, w = features.shape[:2]
    kw = int(math.ceil(3 * kernel_size))
    # Each chunk of rows recomputes the kw rows of weights above it, so chunks are kept at
    # least 4 * kw rows tall; 4 chunks per thread even out a busy machine.
    n_chunks = max(1, min(4 * numba.get_num_threads(), h // (4 * kw)))
    noise = np.random.default_rng(seed).normal(scale=NOISE_SCALE, size=(h, w))
    feats = np.ascontiguousarray(features.transpose(2, 0, 1))  # (C, H, W): columns innermost
    density = _densities(feats, noise, -0.5 / (kernel_size * kernel_size), kw, n_chunks)
    parent = _parents(feats, density, kw, float(max_dist))
    return _roots_to_labels(parent).reshape(h, w)


# The kernels below are written for LLVM's loop vectoriser: the pixels of a row are handled
# side by side with the column loop innermost, over slices indexed from 0 (an index like
# ``c + dc`` defeats vectorisation, because Numba must allow for negative indices). Each pixel
# still takes its window in raster order, so every sum is scikit-image's, term for term.


@numba.njit(cache=True, nogil=True)
def _sq_dists(f: NDArray, r: int, rr: int, dr: int, dc: int, out: NDArray) -> None:
    """``out[c - c0] = d2((r, c), (rr, c + dc))`` for the columns where both are inside.

    ``d2`` sums the squared feature differences channel by channel, then ``dr**2``, then
    ``dc**2``, in scikit-image's order (the sum is symmetric in the two pixels, bit for bit).
    """
    w = f.shape[2]
    c0 = max(0, -dc)
    c1 = max(c0, min(w, w - dc))
    n = c1 - c0
    a = f[0, r, c0:c1]
    b = f[0, rr, c0 + dc:c1 + dc]
    for i in range(n):
        t = a[i] - b[i]
        out[i] = t * t
    for k in range(1, f.shape[0]):
        a = f[k, r, c0:c1]
        b = f[k, rr, c0 + dc:c1 + dc]
        for i in range(n):
            t = a[i] - b[i]
            out[i] += t * t
    tr = float(dr) * float(dr)
    tc = float(dc) * float(dc)
    for i in range(n):
        out[i] = (out[i] + tr) + tc


# exp(x) = 2**k * exp(r), k = round(x / ln 2), |r| <= ln(2) / 2 (Cody and Waite's reduction,
# ln 2 split in two so that k * LN2_HI is exact), exp(r) by its Taylor series to r**13 (the
# remainder is below 5e-18 of the result), 2**k added to the exponent bits. Within 1 ulp of the
# C library's exp (tested), and free of calls, so that LLVM vectorises it.
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
#: 1.5 * 2**52: adding it rounds to an integer held in the low mantissa bits
_ROUND = 6755399441055744.0
_ROUND_BITS = 0x4338000000000000
#: below this, exp(x) (under 1e-304) is taken as 0: it cannot change a density, which holds
#: the self weight 1 and the tie-breaking noise
_EXP_MIN = -700.0


@numba.njit(cache=True, nogil=True)
def _exp_scaled(d2: NDArray, scale: float, n: int, e: NDArray, e_bits: NDArray, t: NDArray,
                t_bits: NDArray) -> None:
    """``e[i] = exp(scale * d2[i])`` for ``i < n`` (``scale * d2 <= 0``), vectorised.

    ``e_bits`` and ``t_bits`` are int64 views of the scratch arrays ``e`` and ``t``.
    """
    for i in range(n):
        x = max(d2[i] * scale, _EXP_MIN)
        k = x * _LOG2E + _ROUND
        kf = k - _ROUND
        r = (x - kf * _LN2_HI) - kf * _LN2_LO
        p = 1.6059043836821613e-10
        p = p * r + 2.08767569878681e-09
        p = p * r + 2.505210838544172e-08
        p = p * r + 2.755731922398589e-07
        p = p * r + 2.7557319223985893e-06
        p = p * r + 2.48015873015873e-05
        p = p * r + 1.984126984126984e-04
        p = p * r + 1.388888888888889e-03
        p = p * r + 8.333333333333333e-03
        p = p * r + 4.1666666666666664e-02
        p = p * r + 0.16666666666666666
        p = p * r + 0.5
        p = p * r + 1.0
        e[i] = p * r + 1.0
        t[i] = k
    for i in range(n):
        e_bits[i] = e_bits[i] + ((t_bits[i] - _ROUND_BITS) << 52) \
            if d2[i] * scale > _EXP_MIN else 0


@numba.njit(parallel=True, cache=True, nogil=True)
def _densities(f: NDArray, noise: NDArray, inv: float, kw: int, n_chunks: int) -> NDArray:
    """Parzen densities, bit for bit scikit-image's.

    ``f`` is channel-first (C, H, W). A pixel's density starts at its noise and adds
    ``exp(inv * d2)`` over its window in raster order, self included (weight exactly 1). A
    weight is symmetric in its two pixels, so each row's "forward" weights (offsets (0, 1..kw)
    and (1..kw, -kw..kw)) are computed once into a ring of ``kw + 1`` rows, and both pixels add
    them in their own order. Chunks of rows run in parallel, each warming its ring on the ``kw``
    rows above it.
    """
    _, h, w = f.shape
    span = 2 * kw + 1
    n_fwd = kw + kw * span
    ring_rows = kw + 1
    density = np.empty((h, w))
    chunk = (h + n_chunks - 1) // n_chunks
    for ci in numba.prange(n_chunks):
        r_begin = ci * chunk
        r_end = min(h, r_begin + chunk)
        ring = np.empty((ring_rows, n_fwd, w))
        d2 = np.empty(w)
        acc = np.empty(w)
        e = np.empty(w)
        t = np.empty(w)
        e_bits = e.view(np.int64)
        t_bits = t.view(np.int64)
        for q in range(max(r_begin - kw, 0), r_end):
            slot = q % ring_rows
            # ring[slot, o, c]: weight of (q, c) with (q + dr, c + dc), o = forward offset index
            for o in range(n_fwd):
                if o < kw:
                    dr, dc = 0, o + 1
                else:
                    dr, dc = 1 + (o - kw) // span, (o - kw) % span - kw
                if q + dr >= h:
                    continue
                c0 = max(0, -dc)
                c1 = max(c0, min(w, w - dc))
                _sq_dists(f, q, q + dr, dr, dc, d2)
                _exp_scaled(d2, inv, c1 - c0, e, e_bits, t, t_bits)
                ring[slot, o, c0:c1] = e[:c1 - c0]
            if q < r_begin:
                continue
            r = q
            acc[:] = noise[r]
            for rr in range(max(r - kw, 0), min(r + kw + 1, h)):
                dr = rr - r
                for dc in range(-kw, kw + 1):
                    c0 = max(0, -dc)
                    c1 = max(c0, min(w, w - dc))
                    a = acc[c0:c1]
                    if dr < 0 or (dr == 0 and dc < 0):
                        # the pair is (rr, c + dc)'s forward offset (-dr, -dc)
                        o = -dc - 1 if dr == 0 else kw + (-dr - 1) * span + (kw - dc)
                        src = ring[rr % ring_rows, o, c0 + dc:c1 + dc]
                    elif dr == 0 and dc == 0:
                        for i in range(w):
                            acc[i] += 1.0  # self: exp(-0.0)
                        continue
                    else:
                        o = dc - 1 if dr == 0 else kw + (dr - 1) * span + (kw + dc)
                        src = ring[slot, o, c0:c1]
                    for i in range(c1 - c0):
                        a[i] += src[i]
            density[r] = acc
    return density


@numba.njit(parallel=True, cache=True, nogil=True)
def _parents(f: NDArray, density: NDArray, kw: int, max_dist: float) -> NDArray:
    """Flat index of each pixel's parent: the nearest denser pixel in its window.

    ``f`` is channel-first (C, H, W). Ties go to the first in the window's raster order; links
    longer than ``max_dist`` are cut (the pixel is its own parent, a root).
    """
    _, h, w = f.shape
    parent = np.empty(h * w, np.int64)
    for r in numba.prange(h):
        best = np.full(w, np.inf)
        par = np.arange(r * w, (r + 1) * w)
        d2 = np.empty(w)
        for rr in range(max(r - kw, 0), min(r + kw + 1, h)):
            for dc in range(-kw, kw + 1):
                c0 = max(0, -dc)
                c1 = max(c0, min(w, w - dc))
                _sq_dists(f, r, rr, rr - r, dc, d2)
                own = density[r, c0:c1]
                other = density[rr, c0 + dc:c1 + dc]
                b = best[c0:c1]
                p = par[c0:c1]
                first = rr * w + c0 + dc
                for i in range(c1 - c0):
                    # branch-free, so that it vectorises; same as "denser, then nearer"
                    take = (other[i] > own[i]) & (d2[i] < b[i])
                    b[i] = d2[i] if take else b[i]
                    p[i] = first + i if take else p[i]
        for c in range(w):
            parent[r * w + c] = r * w + c if math.sqrt(best[c]) > max_dist else par[c]
    return parent


@numba.njit(cache=True, nogil=True)
def _roots_to_labels(parent: NDArray) -> NDArray:
    """Label each pixel by its tree's root, roots numbered in index order.

    Links always go to a strictly denser pixel, so the only cycles are roots' self-links and
    following them ends; this equals scikit-image's ``parent = parent[parent]`` to a fixed point
    followed by ``np.unique(parent, return_inverse=True)``.
    """
    n = parent.size
    root = parent.copy()
    for i in range(n):
        j = root[i]
        while root[j] != j:
            j = root[j]
        # compress the path so later pixels on it finish at once
        k = i
        while root[k] != j:
            nxt = root[k]
            root[k] = j
            k = nxt
    rank = np.full(n, -1, np.int32)
    count = 0
    for i in range(n):
        if root[i] == i:
            rank[i] = count
            count += 1
    labels = np.empty(n, np.int32)
    for i in range(n):
        labels[i] = rank[root[i]]
    return labels
