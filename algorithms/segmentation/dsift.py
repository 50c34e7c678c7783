"""Dense SIFT at one fixed scale and orientation, VLFeat's ``vl_dsift`` (dissertation 4.2).

Chapter 4.2 follows Fulkerson et al. (2009) and computes, with VLFeat's dense SIFT, one
descriptor per pixel: spatial bins of 3x3 pixels, so 4x4 bins span 12x12 pixels, step 1, upright.
:func:`dense_sift` computes the same descriptor with whole-image array operations:

1. gray image in float32, central-difference gradient (one-sided on the image border, as VLFeat),
   each component smoothed with a Gaussian of ``smoothing_sigma`` (the same as smoothing the
   image first, except on the border);
2. magnitude and orientation; the magnitude is split between the two nearest of 8 orientation
   bins, linearly in angle (8 gradient planes);
3. each plane is pooled with the separable triangular kernel ``1 - |d| / bin_size`` (bilinear
   assignment of a sample to the spatial bins around it) and a Gaussian window of
   ``window_size`` bins around the descriptor centre (:class:`DenseSiftWindow`);
4. the 16 bin centres of every descriptor are read from the pooled planes by slicing, then the
   descriptor is L2-normalised, clamped at ``clamp`` and L2-normalised again (done in blocks of
   rows, in place in the output).

Geometry. Pixel ``(x, y)`` is the centre of column ``x``, row ``y`` (OpenCV's ``KeyPoint``
convention). Only descriptors whose ``4b x 4b`` square of bins (``b = bin_size``) lies inside the
image are returned, so the first centre is ``x0 = y0 = 2 b - 0.5`` (5.5 px for ``b = 3``) and the
grid is ``Hg = (H - 4 b) // step + 1`` by ``Wg = (W - 4 b) // step + 1``. For odd ``b`` the bin
centres fall on pixels (1, 4, 7, 10 for the first descriptor, ``b = 3``), for even ``b`` between
them. The bilinear kernel of an outer bin reaches ``b // 2`` pixels past that square; beyond the
image the gradient planes are continued by replication, as VLFeat pads. VLFeat places its first
frame at ``1.5 b`` (0-based; 4.5 px for ``b = 3``: the first bin is centred on pixel 0 and hangs
over the border) and so returns ``W - 3 b`` columns at step 1; our descriptor ``(i, j)`` is its
frame ``(i + 1, j + 1)`` for ``b = 3`` and step 1. VLBlocks, the authors' code, drops those border
frames anyway: it keeps centres ``6 <= x <= W - 7`` (0-based), all of which are on our grid.

Layout: ``descriptors[i, j].reshape(4, 4, 8)[r, c, o]`` is spatial row ``r`` (top to bottom, image
y down), column ``c`` (left to right), orientation ``o``. Orientation bin ``o`` collects gradients
whose direction is ``o * 45`` degrees counter-clockwise from +x **as the image is displayed**
(y up): 0 = intensity increasing to the right, 2 = increasing upwards, 4 = to the left,
6 = downwards. That is OpenCV's SIFT layout for an upright keypoint, so
``cv2.SIFT_create().compute`` with ``KeyPoint(x, y, size=2 * b / 3, angle=0)`` (OpenCV's bin
width is ``3 * size / 2``) gives nearly the same vectors, up to its x512 scale: mean cosine 0.98
on a textured test image with OpenCV's smoothing (``smoothing_sigma = sqrt(1.6^2 - 0.5^2)``),
0.945 with the defaults, although OpenCV rounds keypoints to whole pixels and so sits half a
pixel off our half-pixel centres. VLFeat measures
angles with y down: its orientation bin ``t`` is our bin ``(-t) mod 8``, with the same spatial
order (``vl_dsift`` called from MATLAB transposes x and y on top of that).

References
----------
Dissertation chapter 4.2. B. Fulkerson, A. Vedaldi, S. Soatto, "Class segmentation and object
localization with superpixel neighborhoods", ICCV 2009. A. Vedaldi, B. Fulkerson, VLFeat
``vl_dsift`` (dsift.c) and its documentation of the ``dsift``/``sift`` equivalence. D. Lowe,
"Distinctive image features from scale-invariant keypoints", IJCV 2004.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import coerce_enum
from algorithms.cvtypes import f32
from algorithms.errors import ValidationError

__all__ = ["DenseSift", "DenseSiftParams", "DenseSiftWindow", "dense_sift", "grid_centres"]

NUM_SPATIAL_BINS = 4  # per axis: 4x4 spatial bins
NUM_ORIENTATION_BINS = 8
DESCRIPTOR_SIZE = NUM_SPATIAL_BINS * NUM_SPATIAL_BINS * NUM_ORIENTATION_BINS  # 128

# Descriptor rows are filled and normalised in blocks of about this many bytes of output, so that
# a block is still in cache when it is normalised (sizes tuned at 720x480 on the 2-core machine).
_FAST_BLOCK_BYTES = 4 << 20
_GAUSSIAN_BLOCK_BYTES = 8 << 20


def _is_real(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


class DenseSiftWindow(enum.StrEnum):
    """How the Gaussian window of SIFT weights the gradient samples of a descriptor.

    A ``str`` enum: ``DenseSiftParams(window="fast")`` is accepted, and a params dataclass
    turned into a dict with :func:`dataclasses.asdict` serialises to JSON or YAML as the value.

    ``FAST`` is VLFeat's ``vl_dsift(..., 'fast')``, the call VLBlocks (Fulkerson et al.'s code)
    makes: the planes are pooled with the triangular kernel alone and every spatial bin is then
    scaled by the mean of the Gaussian window over the kernel's taps. ``GAUSSIAN`` weights every
    sample by the window at its own position, as Lowe's SIFT, OpenCV and ``vl_dsift`` without
    ``'fast'`` do; it costs 16 pooling passes instead of one.
    """

    FAST = "fast"
    GAUSSIAN = "gaussian"


@dataclass(frozen=True, kw_only=True)
class DenseSiftParams:
    """Dense SIFT (dissertation 4.2; VLFeat dsift as in Fulkerson et al. 2009).

    Attributes
    ----------
    bin_size : int
        Pixels per spatial bin, ``b`` (4.2: 3, so 4x4 bins span 12x12 pixels; VLBlocks'
        ``dsift_size``).
    step : int
        Grid step in pixels, in x and y (4.2: 1, a descriptor at every pixel away from the border).
    smoothing_sigma : float or None
        Standard deviation in pixels of the Gaussian pre-smoothing. ``None`` gives
        ``sqrt((b / 3)^2 - 0.25)`` (0.866 px for ``b = 3``), the VLFeat documentation's rule for
        ``vl_dsift`` to match ``vl_sift`` at magnification 3; ``0`` smooths nothing, which is what
        VLBlocks does (it passes the unsmoothed image).
    clamp : float
        SIFT's normalise-clamp-renormalise threshold (Lowe 2004, VLFeat and OpenCV: 0.2).
    window : DenseSiftWindow
        How the Gaussian window is applied (VLBlocks: ``FAST``).
    window_size : float
        Standard deviation of the Gaussian window in spatial bins (VLFeat's ``WindowSize`` 2, and
        OpenCV's half descriptor width: both 2).
    """

    bin_size: int = 3
    step: int = 1
    smoothing_sigma: float | None = None
    clamp: float = 0.2
    window: DenseSiftWindow = DenseSiftWindow.FAST
    window_size: float = 2.0

    def __post_init__(self) -> None:
        for name in ("bin_size", "step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValidationError(f"Expected {name} to be an integer >= 1 pixel, got {value!r}")
        s = self.smoothing_sigma
        if s is not None and not (_is_real(s) and math.isfinite(s) and s >= 0):
            raise ValidationError(
                f"Expected smoothing_sigma to be None or a finite number >= 0 pixels, got {s!r}"
            )
        if not (_is_real(self.clamp) and math.isfinite(self.clamp) and self.clamp > 0):
            raise ValidationError(f"Expected clamp to be a finite number > 0, got {self.clamp!r}")
        object.__setattr__(self, "window",
                           coerce_enum("DenseSiftParams.window", self.window, DenseSiftWindow))
        ws = self.window_size
        if not (_is_real(ws) and math.isfinite(ws) and ws > 0):
            raise ValidationError(f"Expected window_size to be a finite number > 0, got {ws!r}")

    @property
    def resolved_sigma(self) -> float:
        """The pre-smoothing actually applied, in pixels (``smoothing_sigma`` or the default)."""
        if self.smoothing_sigma is not None:
            return float(self.smoothing_sigma)
        return math.sqrt(max((self.bin_size / 3.0) ** 2 - 0.25, 0.0))


@dataclass(frozen=True)
class DenseSift:
    """Dense SIFT descriptors on a regular grid.

    Attributes
    ----------
    descriptors : (Hg, Wg, 128) float32 ndarray
        One descriptor per grid point, L2-normalised after the clamp; a descriptor whose
        support has no gradient at all is all zeros. Layout in the module docstring.
    x0, y0 : float
        Centre of ``descriptors[0, 0]`` in image pixels (pixel centres at integers).
    step : int
        Grid step in pixels: ``descriptors[i, j]`` is centred at ``(x0 + j step, y0 + i step)``.
    """

    descriptors: NDArray[np.float32]
    x0: float
    y0: float
    step: int

    def centres(self) -> NDArray[np.float32]:
        """Descriptor centres ``(x, y)`` in pixels, in the row-major order of :meth:`flat`.

        Returns
        -------
        (Hg * Wg, 2) float32 ndarray
        """
        hg, wg = self.descriptors.shape[:2]
        return _centres(hg, wg, self.x0, self.y0, self.step)

    def flat(self) -> NDArray[np.float32]:
        """The descriptors as rows, row-major over the grid (a view, not a copy).

        Returns
        -------
        (Hg * Wg, 128) float32 ndarray
        """
        return self.descriptors.reshape(-1, DESCRIPTOR_SIZE)


def _centres(hg: int, wg: int, x0: float, y0: float, step: int) -> NDArray[np.float32]:
    x = x0 + step * np.arange(wg, dtype=np.float32)
    y = y0 + step * np.arange(hg, dtype=np.float32)
    out = np.empty((hg, wg, 2), np.float32)
    out[..., 0] = x[None, :]
    out[..., 1] = y[:, None]
    return out.reshape(-1, 2)


def grid_centres(height: int, width: int, params: DenseSiftParams = DenseSiftParams()
                 ) -> NDArray[np.float32]:
    """The centres :func:`dense_sift` gives an ``height`` x ``width`` image, without computing it.

    Returns
    -------
    (Hg * Wg, 2) float32 ndarray
        ``(x, y)`` in the row-major order of :meth:`DenseSift.flat`.
    """
    _check_support((height, width), NUM_SPATIAL_BINS * params.bin_size)
    hg, wg, c0 = _grid(height, width, params)
    return _centres(hg, wg, c0, c0, params.step)


def _grid(height: int, width: int, params: DenseSiftParams) -> tuple[int, int, float]:
    """Rows and columns of the descriptor grid and the first centre (module docstring)."""
    support = NUM_SPATIAL_BINS * params.bin_size
    return ((height - support) // params.step + 1, (width - support) // params.step + 1,
            2.0 * params.bin_size - 0.5)


def dense_sift(image: NDArray, params: DenseSiftParams = DenseSiftParams()) -> DenseSift:
    """Dense SIFT descriptors of an image on a regular grid (``vl_dsift`` equivalent).

    Parameters
    ----------
    image : (H, W) ndarray of integers or floats, or (H, W, 3) uint8 ndarray
        Gray image in any intensity unit (descriptors are scale-invariant), or an RGB image,
        converted to gray with the ITU-R 601 weights. Not modified. Must be at least
        ``4 bin_size`` pixels on each side.
    params : DenseSiftParams
        Bin size, step, smoothing, clamp and window.

    Returns
    -------
    DenseSift
        ``(Hg, Wg, 128)`` float32 descriptors with ``Hg = (H - 4 b) // step + 1``,
        ``Wg = (W - 4 b) // step + 1`` for ``b = bin_size``, the first centred at
        ``(2 b - 0.5, 2 b - 0.5)`` pixels.

    Raises
    ------
    ValidationError
        If ``image`` has the wrong shape or dtype, is empty or smaller than one descriptor, or
        holds non-finite values.

    References
    ----------
    Dissertation 4.2; VLFeat ``vl_dsift``; Fulkerson et al. (2009).

    Examples
    --------
    >>> import numpy as np
    >>> img = np.random.default_rng(0).integers(0, 256, (40, 50), dtype=np.uint8)
    >>> d = dense_sift(img, DenseSiftParams(step=4))
    >>> d.descriptors.shape, d.x0
    ((8, 10, 128), 5.5)
    """
    gray = _gray_float32(image, NUM_SPATIAL_BINS * params.bin_size)
    height, width = gray.shape
    hg, wg, c0 = _grid(height, width, params)

    planes = _orientation_planes(gray, params.resolved_sigma)
    out = np.empty((hg, wg, DESCRIPTOR_SIZE), np.float32)
    if params.window is DenseSiftWindow.FAST:
        _pool_fast(planes, out, params)
    else:
        _pool_gaussian(planes, out, params)
    return DenseSift(descriptors=out, x0=c0, y0=c0, step=int(params.step))


# --------------------------------------------------------------------------------------------
# steps
# --------------------------------------------------------------------------------------------


def _check_support(shape: tuple[int, ...], support: int) -> None:
    if shape[0] < support or shape[1] < support:
        raise ValidationError(
            f"Expected image of at least {support}x{support} pixels (4x4 bins of bin_size), "
            f"got shape {shape}"
        )


def _gray_float32(image: NDArray, support: int) -> NDArray[np.float32]:
    """Validate ``image`` and return it as an (H, W) float32 gray image (a new array)."""
    if not isinstance(image, np.ndarray):
        raise ValidationError(
            f"Expected image to be a numpy array (H, W) gray or (H, W, 3) uint8 RGB, "
            f"got {type(image).__name__}"
        )
    shape = image.shape
    if image.ndim == 3 and shape[2] == 3:
        if image.dtype != np.uint8:
            raise ValidationError(
                f"Expected an (H, W, 3) image to be uint8 RGB, got dtype {image.dtype}"
            )
    elif image.ndim != 2:
        raise ValidationError(
            f"Expected image with shape (H, W) or (H, W, 3), got shape {shape}"
        )
    if image.dtype == np.bool_ or not (
        np.issubdtype(image.dtype, np.integer) or np.issubdtype(image.dtype, np.floating)
    ):
        raise ValidationError(
            f"Expected image of an integer or floating dtype, got dtype {image.dtype}"
        )
    if image.size == 0:
        raise ValidationError(f"Expected a non-empty image, got shape {shape}")
    _check_support(shape, support)
    if image.ndim == 3:
        return f32(cv2.cvtColor(image.astype(np.float32), cv2.COLOR_RGB2GRAY))
    gray = image.astype(np.float32)  # a copy, C-contiguous
    if np.issubdtype(image.dtype, np.floating) and not np.isfinite(gray).all():
        raise ValidationError(
            "Expected a finite image (within float32 range), got NaN or infinite values"
        )
    return gray


def _orientation_planes(gray: NDArray[np.float32], sigma: float) -> NDArray[np.float32]:
    """Gradient magnitude split over 8 orientation bins: (H, W, 8) float32.

    The gradient is differenced first and smoothed after (both linear, so the same as smoothing
    the image first away from the border); a constant image thus has exactly zero gradient.
    Orientation is measured with y up (OpenCV's SIFT), bin ``o`` centred at ``o * 45`` degrees.
    """
    h, w = gray.shape
    gx = np.empty_like(gray)
    gy_up = np.empty_like(gray)  # -dI/dy: y axis pointing up
    np.subtract(gray[:, 2:], gray[:, :-2], out=gx[:, 1:-1])
    gx[:, 1:-1] *= 0.5
    gx[:, 0] = gray[:, 1] - gray[:, 0]
    gx[:, -1] = gray[:, -1] - gray[:, -2]
    np.subtract(gray[:-2], gray[2:], out=gy_up[1:-1])
    gy_up[1:-1] *= 0.5
    gy_up[0] = gray[0] - gray[1]
    gy_up[-1] = gray[-2] - gray[-1]
    if sigma > 0:
        gx = f32(cv2.GaussianBlur(gx, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE))
        gy_up = f32(cv2.GaussianBlur(gy_up, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE))
    mag, angle = cv2.cartToPolar(gx, gy_up)  # angle in [0, 2 pi) radians
    t = f32(angle).ravel()
    t *= NUM_ORIENTATION_BINS / (2.0 * math.pi)
    o0 = t.astype(np.intp)  # floor, t >= 0
    frac = t - o0
    o0 &= NUM_ORIENTATION_BINS - 1  # t == 8 after rounding wraps to bin 0
    m = mag.ravel()
    w1 = m * frac
    planes = np.zeros((h * w, NUM_ORIENTATION_BINS), np.float32)
    idx = np.arange(h * w)
    planes[idx, o0] = m - w1
    planes[idx, (o0 + 1) & (NUM_ORIENTATION_BINS - 1)] = w1
    return planes.reshape(h, w, NUM_ORIENTATION_BINS)


def _bin_geometry(b: int) -> tuple[NDArray[np.float64], NDArray[np.float32], list[int]]:
    """Pooling taps, triangular kernel and the plane index of each bin of the first descriptor.

    For odd ``b`` the bin centres of a descriptor centred at ``2 b - 0.5 + i step`` fall on
    pixels and the kernel has ``2 b - 1`` taps centred on its anchor; for even ``b`` they fall
    between pixels, and the ``2 b``-tap kernel gives plane index ``p`` the value at ``p + 0.5``.
    Returns the taps' offsets from the bin centre in pixels, the kernel ``1 - |d| / b``, and
    ``first[k]``, the plane index of bin ``k`` for descriptor 0.
    """
    phase = 0.0 if b % 2 else 0.5
    n_taps = 2 * b - 1 if b % 2 else 2 * b
    offsets = np.arange(n_taps, dtype=np.float64) - (b - 1) - phase
    tri = (1.0 - np.abs(offsets) / b).astype(np.float32)
    centre0 = 2 * b - 0.5
    first = [int(round(centre0 + (k - 1.5) * b - phase)) for k in range(NUM_SPATIAL_BINS)]
    return offsets, tri, first


def _window(offsets: NDArray[np.float64], b: int, window_size: float) -> NDArray[np.float64]:
    """Gaussian window at every tap of every bin: (4, taps), one axis of the separable window."""
    centres = (np.arange(NUM_SPATIAL_BINS) - 1.5) * b  # bin centre - descriptor centre, pixels
    z = (centres[:, None] + offsets[None, :]) / (window_size * b)
    return np.exp(-0.5 * z * z)


def _pool_fast(planes: NDArray[np.float32], out: NDArray[np.float32],
               params: DenseSiftParams) -> None:
    """Fill ``out`` (Hg, Wg, 128) with normalised descriptors, ``DenseSiftWindow.FAST``."""
    b, step = params.bin_size, params.step
    hg, wg = out.shape[:2]
    offsets, tri, first = _bin_geometry(b)
    pooled = cv2.sepFilter2D(planes, cv2.CV_32F, tri, tri, anchor=(b - 1, b - 1),
                             borderType=cv2.BORDER_REPLICATE)
    bin_weight = _window(offsets, b, params.window_size).mean(axis=1)  # VLFeat's window mean
    weight = np.repeat(np.outer(bin_weight, bin_weight).ravel(), NUM_ORIENTATION_BINS)
    weight = weight.astype(np.float32)
    # grid[i, j, ky, kx] = pooled[first[ky] + i step, first[kx] + j step]: one strided view, as
    # the bins of a descriptor are b pixels apart (read only; in bounds since the last index
    # first[3] + (Hg - 1) step <= H - 1)
    sy, sx, sc = pooled.strides
    grid = np.lib.stride_tricks.as_strided(
        pooled[first[0]:, first[0]:],
        shape=(hg, wg, NUM_SPATIAL_BINS, NUM_SPATIAL_BINS, NUM_ORIENTATION_BINS),
        strides=(step * sy, step * sx, b * sy, b * sx, sc),
        writeable=False,
    )
    out5 = out.reshape(grid.shape)
    block = max(1, _FAST_BLOCK_BYTES // (wg * DESCRIPTOR_SIZE * 4))
    for r0 in range(0, hg, block):
        r1 = min(r0 + block, hg)
        np.copyto(out5[r0:r1], grid[r0:r1])
        desc = out[r0:r1].reshape(-1, DESCRIPTOR_SIZE)
        desc *= weight
        _normalise_clamp(desc, params.clamp)


def _pool_gaussian(planes: NDArray[np.float32], out: NDArray[np.float32],
                   params: DenseSiftParams) -> None:
    """Fill ``out`` (Hg, Wg, 128) with normalised descriptors, ``DenseSiftWindow.GAUSSIAN``.

    Bin ``(ky, kx)`` pools with its own separable kernel (triangle times the window at each
    tap), over slabs of rows just tall enough for one block of descriptor rows.
    """
    b, step = params.bin_size, params.step
    hg, wg = out.shape[:2]
    offsets, tri, first = _bin_geometry(b)
    kernels = (tri[None, :] * _window(offsets, b, params.window_size)).astype(np.float32)
    # replicated margins stand in for the image border; pad >= the kernel's reach on each side
    pad = b
    padded = cv2.copyMakeBorder(planes, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    last_col = (wg - 1) * step + 1
    block = max(1, _GAUSSIAN_BLOCK_BYTES // (wg * DESCRIPTOR_SIZE * 4))
    for r0 in range(0, hg, block):
        r1 = min(r0 + block, hg)
        # padded rows [lo, hi) hold every tap of every bin of descriptor rows r0 .. r1 - 1
        lo = first[0] + r0 * step + pad - (b - 1)
        hi = first[-1] + (r1 - 1) * step + pad + b + 1
        slab = padded[lo:hi]
        sources: list[NDArray[np.float32]] = []
        for ky in range(NUM_SPATIAL_BINS):
            y = first[ky] + r0 * step + pad - lo
            for kx in range(NUM_SPATIAL_BINS):
                x = first[kx] + pad
                pooled = cv2.sepFilter2D(slab, cv2.CV_32F, kernels[kx], kernels[ky],
                                         anchor=(b - 1, b - 1), borderType=cv2.BORDER_CONSTANT)
                sources.append(f32(pooled)[y:y + (r1 - r0 - 1) * step + 1:step,
                                           x:x + last_col:step])
        desc = _merge_into(sources, out[r0:r1]).reshape(-1, DESCRIPTOR_SIZE)
        _normalise_clamp(desc, params.clamp)


def _merge_into(sources: list[NDArray[np.float32]], dst: NDArray[np.float32]
                ) -> NDArray[np.float32]:
    """Interleave 16 (R, Wg, 8) arrays into the (R, Wg, 128) block ``dst``; returns ``dst``."""
    merged = cv2.merge(sources, dst=dst)
    if not np.shares_memory(merged, dst):  # OpenCV allocated a new array after all
        dst[...] = merged
    return dst


def _normalise_clamp(desc: NDArray[np.float32], clamp: float) -> None:
    """SIFT normalisation of (N, 128) descriptors, in place.

    ``v -> c / |c|`` with ``c = min(v / |v|, clamp)``, computed as OpenCV does, ``c = min(v,
    clamp |v|)``, which differs only by the scale the second normalisation removes. All-zero
    rows stay zero.
    """
    tiny = np.finfo(np.float32).tiny
    norm = np.sqrt(np.einsum("ij,ij->i", desc, desc))
    norm *= clamp
    np.minimum(desc, norm[:, None], out=desc)
    norm = np.sqrt(np.einsum("ij,ij->i", desc, desc))
    np.maximum(norm, tiny, out=norm)
    np.reciprocal(norm, out=norm)
    desc *= norm[:, None]
