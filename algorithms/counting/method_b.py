"""Method B: KNN colour-smoothness pixels, contour arcs and an elliptical fruit model (5.2.4).

An extension of Linker, Cohen & Naor (2012) from circular apples to elliptical mangoes, as the
dissertation's 5.2.4 "Approach B" describes it:

(a) pixel classification by k nearest neighbours on ``R, G, B`` and the smoothness ``S``, the
    intensity variance in an ``Rs x Rs`` window (0 = perfectly smooth), trained on calibration
    images with fruit / non-fruit ground truth;
(b) connected fruit pixels form blobs (seeds), which are extended to neighbouring pixels with
    similar properties (a lower KNN fruit fraction, within a short distance);
(c) each blob's contour is segmented into arcs at its concavities (where touching or occluding
    objects meet) and where it runs along the image border;
(d) arcs are grouped into ellipses, and every group is compared with the reference object by
    the model distance ``Delta_T``; the best-scoring ellipses that overlap earlier ones by less
    than ``Omega_max`` and use no arc twice are the detections.

Trunk rejection: colour histograms of fruit and of trunk pixels (labelled in calibration
images) give, per blob, ``sigma = mean_i [P(I_i | fruit) - P(I_i | trunk)]``; a blob with
``sigma < tau`` is more likely trunk than fruit and is dropped.

The model distance (5.2.4, extended from Linker et al. 4.4.3) is

``Delta_T = sqrt((dR/dR50)^2 + (dV/dV50)^2 + (dA/dA50)^2
+ (sum_i theta_i dr_i / (dr50 Pv))^2 + (sum_i theta_i da_i / (da50 Pv))^2)``

with, for a group of arcs ``i`` and its fitted ellipse ``(a, b)``:

- ``dR = sqrt(a b) - Rm``, native pixels (the expected radius ``Rm`` of Table 5.3);
- ``Pv = sum_i theta_i / 2 pi``: the visible part of the contour, where ``theta_i`` is the
  angle arc ``i`` subtends at the ellipse centre (``theta_2i - theta_1i``);
- ``dV = 1 - Pv``: the contour missing relative to a fully visible fruit;
- ``dA = a / b - A_object``;
- ``dr_i``: arc ``i``'s mean radial deviation from the ellipse, relative to ``sqrt(a b)``;
- ``da_i``: arc ``i``'s mean angle (radians) between the contour's and the ellipse's tangents.

Interpretations (the chapter gives the formula, not the units): Table 5.3 lists ``dr50`` in
pixels and ``dV50`` in radians; with ``dr_i`` in pixels a normaliser of 0.4 px would reject any
real contour, and with ``dV`` in radians 0.8 rad of missing contour would reject most occluded
fruit, so both deviations are taken as fractions (of the radius and of the full contour). With
these, each ``delta_50`` is, as the chapter says, the deviation at which its term reaches 1.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.counting import (
    CountResult,
    FruitDetection,
    check_mask,
    check_rgb,
    check_scale,
)
from algorithms.counting.blobs import disk, local_variance, odd_window
from algorithms.errors import ValidationError
from algorithms.model_files import load_npz_model, save_npz_model

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "ArcGroupScore", "MethodB", "MethodBParams",
           "colour_histogram_probability", "fit_arcs_ellipse", "model_distance",
           "pixel_features", "split_contour_into_arcs"]

#: what a method-B model file says it is, and the version of its layout
MODEL_FORMAT = "vismon-mango-method-b"
MODEL_VERSION = 1

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True, kw_only=True)
class MethodBParams:
    """Method B's parameters. Lengths are native pixels (4752 px width), scaled at run time.

    Attributes
    ----------
    smoothness_window_px : float
        ``Rs``, side of the window of the smoothness ``S`` (5.2.4; the value is not printed in
        the chapter: testbed, 21 native px = 5 px at 1188 x 792).
    k_neighbours : int
        ``k`` of the KNN pixel classifier (testbed; odd, so a majority is defined).
    samples_per_class : int
        Training pixels drawn per image and class (fruit, non-fruit), uniformly without
        replacement (testbed: keeps the KNN small and fast).
    colour_bins : int
        Bins per RGB channel of the fruit and trunk colour histograms of ``sigma`` (testbed;
        Linker et al. 4.1.2 use colour histograms).
    extend_fraction : float
        Blob extension: pixels whose KNN fruit fraction is at least this (below the 0.5 of a
        seed pixel) join an adjacent blob (testbed).
    extension_px : float
        Blob extension reaches at most this far from the seed blob (testbed).
    opening_radius_px : float
        Opening of the seed pixels before labelling (testbed).
    concavity_depth_px : float
        A contour is split into arcs at convexity defects deeper than this (testbed).
    a_object : float
        ``A_object``, expected aspect ratio ``a / b`` of a mango: 1.3 (Table 5.3).
    delta_a50 : float
        ``dA50``: 0.6 (Table 5.3).
    d_min_px : float
        ``Dmin``: blobs whose equal-area diameter is below 60 px are not analysed (Table 5.3;
        the role is our reading).
    d_max_px : float
        ``Dmax``: arcs are grouped only if their own ellipse centres lie within 250 px of the
        group's ellipse centre (Table 5.3; the role is our reading).
    l_int_px : float
        ``Lint``: arcs shorter than 40 px are dropped (Table 5.3; the role is our reading).
    r_min_px, r_max_px : float
        ``Rmin``, ``Rmax``: 20 and 250 px, bounds on an accepted ellipse's semi-axes
        (``b >= Rmin``, ``a <= Rmax``; Table 5.3).
    delta_ang50_rad : float
        ``da50``: 1.9 rad (Table 5.3).
    delta_v50 : float
        ``dV50``: 0.8 (Table 5.3; as a fraction of the contour, see the module notes).
    delta_r50 : float
        ``dr50``: 0.4 (Table 5.3; relative radial deviation, see the module notes).
    r_model_px : float
        ``Rm``: expected fruit radius, 75 px (Table 5.3).
    delta_big_r50_px : float
        ``dR50``: not in Table 5.3 (the chapter keeps Linker et al.'s, which was for apples);
        testbed 100 px, so that ``Rmin`` and ``Rmax`` lie 0.55 and 1.75 from ``Rm``.
    overlap_max : float
        ``Omega_max``: 0.3 (Table 5.3), the largest overlap (intersection over the smaller
        ellipse) of an accepted ellipse with those accepted before it.
    tau : float
        ``tau``: 0 (Table 5.3); a blob is rejected when ``sigma < tau`` ("rejected if sigma
        is negative", 5.2.4).
    distance_max : float
        Ellipses with ``Delta_T`` above this are rejected (testbed: 1, the value at which each
        normalised term reaches its ``delta_50``).
    min_fill : float
        Fraction of an ellipse's pixels that must be blob pixels (testbed; rejects ellipses
        fitted to short arcs that bulge outside the blob).
    max_arcs : int
        Largest number of arcs grouped into one ellipse (testbed).
    """

    smoothness_window_px: float = 21.0
    k_neighbours: int = 5
    samples_per_class: int = 4000
    colour_bins: int = 16
    extend_fraction: float = 0.2
    extension_px: float = 24.0
    opening_radius_px: float = 8.0
    concavity_depth_px: float = 16.0
    a_object: float = 1.3
    delta_a50: float = 0.6
    d_min_px: float = 60.0
    d_max_px: float = 250.0
    l_int_px: float = 40.0
    r_min_px: float = 20.0
    r_max_px: float = 250.0
    delta_ang50_rad: float = 1.9
    delta_v50: float = 0.8
    delta_r50: float = 0.4
    r_model_px: float = 75.0
    delta_big_r50_px: float = 100.0
    overlap_max: float = 0.3
    tau: float = 0.0
    distance_max: float = 1.0
    min_fill: float = 0.6
    max_arcs: int = 3

    def __post_init__(self) -> None:
        positive = ("smoothness_window_px", "a_object", "delta_a50", "d_max_px", "r_max_px",
                    "delta_ang50_rad", "delta_v50", "delta_r50", "r_model_px",
                    "delta_big_r50_px", "distance_max")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise ValidationError(f"{name}: expected a positive number, got {v!r}")
        for name in ("k_neighbours", "samples_per_class", "colour_bins", "max_arcs"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValidationError(f"{name}: expected a positive integer, got {v!r}")
        for name in ("extend_fraction", "overlap_max", "min_fill"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValidationError(f"{name}: expected a number in [0, 1], got {v!r}")
        if not 0 <= self.r_min_px < self.r_max_px:
            raise ValidationError(f"r_min_px, r_max_px: expected 0 <= r_min_px < r_max_px, "
                                  f"got {self.r_min_px}, {self.r_max_px}")


# --------------------------------------------------------------------------------------------
# pixel features and colour histograms
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# contours, arcs and the ellipse model
# --------------------------------------------------------------------------------------------


def split_contour_into_arcs(contour_xy: NDArray, image_shape: tuple[int, int],
                            concavity_depth_px: float, min_length_px: float
                            ) -> list[NDArray[np.float64]]:
    """Arcs of a closed contour: split at deep concavities and along the image border.

    Parameters
    ----------
    contour_xy : (N, 2) ndarray
        Closed contour, consecutive pixels (``cv2.CHAIN_APPROX_NONE``).
    image_shape : tuple of int
        ``(H, W)``; contour points on the border are not fruit outline and are removed.
    concavity_depth_px : float
        Convexity defects deeper than this split the contour at their deepest point.
    min_length_px : float
        Arcs with fewer points are dropped (``Lint``).

    Returns
    -------
    list of (M, 2) float64 ndarray
        The arcs, in contour order. A contour with no split is returned whole, as one arc.
    """
    c = np.asarray(contour_xy).reshape(-1, 2)
    n = len(c)
    if n < 5:
        return []
    cuts: set[int] = set()
    try:
        hull = cv2.convexHull(c.reshape(-1, 1, 2).astype(np.int32), returnPoints=False)
        if hull is not None and len(hull) > 3:
            defects = cv2.convexityDefects(c.reshape(-1, 1, 2).astype(np.int32), hull)
            if defects is not None:
                for _, _, far, depth in np.asarray(defects).reshape(-1, 4):
                    if depth / 256.0 > concavity_depth_px:
                        cuts.add(int(far))
    except cv2.error:  # self-touching contours can make the hull non-monotonic
        pass
    h, w = image_shape
    on_border = (c[:, 0] <= 0) | (c[:, 1] <= 0) | (c[:, 0] >= w - 1) | (c[:, 1] >= h - 1)
    keep = ~on_border
    for k in cuts:
        keep[k] = False
    if keep.all():
        return [c.astype(np.float64)] if n >= min_length_px else []
    # rotate so that the contour starts at a removed point, then take the runs of kept points
    start = int(np.flatnonzero(~keep)[0])
    order = np.roll(np.arange(n), -start)
    kk = keep[order]
    arcs = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], kk.astype(np.int8), [0]])))
    for s, e in zip(edges[::2], edges[1::2]):
        if e - s >= max(min_length_px, 5):
            arcs.append(c[order[s:e]].astype(np.float64))
    return arcs


def fit_arcs_ellipse(points_xy: NDArray) -> tuple[float, float, float, float, float] | None:
    """Least-squares ellipse through (N >= 6, 2) points: ``(cx, cy, a, b, angle_deg)``, ``a >= b``.

    ``angle_deg`` is the direction of ``a`` from the x axis towards y; ``None`` when the fit
    is degenerate.
    """
    p = np.asarray(points_xy, np.float32).reshape(-1, 2)
    if len(p) < 6:
        return None
    try:
        (cx, cy), (d1, d2), ang = cv2.fitEllipse(p)
    except cv2.error:
        return None
    if not np.all(np.isfinite([cx, cy, d1, d2, ang])) or min(d1, d2) <= 1e-6:
        return None
    if d1 >= d2:
        a, b, angle = d1 / 2.0, d2 / 2.0, ang
    else:
        a, b, angle = d2 / 2.0, d1 / 2.0, ang + 90.0
    angle = (angle + 90.0) % 180.0 - 90.0
    return float(cx), float(cy), float(a), float(b), float(angle)


@dataclass(frozen=True, slots=True)
class ArcGroupScore:
    """``Delta_T`` of a group of arcs and its terms (each already divided by its delta_50).

    Attributes
    ----------
    distance : float
        ``Delta_T``.
    radius, visible, aspect, radial, angular : float
        The five normalised terms (``dR/dR50`` etc.; signed for ``radius`` and ``aspect``).
    visible_fraction : float
        ``Pv``.
    """

    distance: float
    radius: float
    visible: float
    aspect: float
    radial: float
    angular: float
    visible_fraction: float


def _ellipse_frame(points: NDArray, ell: tuple[float, ...]) -> tuple[NDArray, NDArray]:
    cx, cy, a, b, ang = ell
    t = np.radians(ang)
    dx, dy = points[:, 0] - cx, points[:, 1] - cy
    u = dx * np.cos(t) + dy * np.sin(t)
    v = -dx * np.sin(t) + dy * np.cos(t)
    return u, v


def model_distance(arcs: Sequence[NDArray], ell: tuple[float, float, float, float, float],
                   scale: float, params: MethodBParams) -> ArcGroupScore:
    """The model distance ``Delta_T`` (5.2.4) of arcs against their fitted ellipse.

    Parameters
    ----------
    arcs : sequence of (M, 2) ndarray
        Arc points in contour order, image pixels.
    ell : tuple of float
        ``(cx, cy, a, b, angle_deg)`` in image pixels.
    scale : float
        Image width / 4752 (``dR`` is measured in native pixels).
    params : MethodBParams

    Returns
    -------
    ArcGroupScore
    """
    cx, cy, a, b, _ = ell
    r_mean = np.sqrt(a * b)
    thetas, drs, das = [], [], []
    for arc in arcs:
        u, v = _ellipse_frame(arc, ell)
        phi = np.unwrap(np.arctan2(v / b, u / a))
        thetas.append(min(float(phi.max() - phi.min()), _TWO_PI))
        rho = np.sqrt((u / a) ** 2 + (v / b) ** 2)
        dist = np.hypot(u, v)
        drs.append(float(np.mean(np.abs(1.0 - 1.0 / np.maximum(rho, 1e-9)) * dist)) / r_mean)
        # contour tangent by central differences over a few points; ellipse tangent from the
        # gradient of (u/a)^2 + (v/b)^2
        k = max(2, len(arc) // 20)
        if len(arc) > 2 * k:
            tu = np.roll(u, -k) - np.roll(u, k)
            tv = np.roll(v, -k) - np.roll(v, k)
            tu, tv, uu, vv = tu[k:-k], tv[k:-k], u[k:-k], v[k:-k]
            nu, nv = uu / (a * a), vv / (b * b)
            cosang = np.abs(tu * (-nv) + tv * nu) / np.maximum(
                np.hypot(tu, tv) * np.hypot(nu, nv), 1e-12)
            das.append(float(np.mean(np.arccos(np.clip(cosang, 0.0, 1.0)))))
        else:
            das.append(0.0)
    th = np.array(thetas)
    pv = min(float(th.sum()) / _TWO_PI, 1.0)
    pv_safe = max(pv, 1e-6)
    p = params
    radius = (r_mean / scale - p.r_model_px) / p.delta_big_r50_px
    visible = (1.0 - pv) / p.delta_v50
    aspect = (a / b - p.a_object) / p.delta_a50
    radial = float(np.sum(th * np.array(drs))) / _TWO_PI / (p.delta_r50 * pv_safe)
    angular = float(np.sum(th * np.array(das))) / _TWO_PI / (p.delta_ang50_rad * pv_safe)
    d = float(np.sqrt(radius ** 2 + visible ** 2 + aspect ** 2 + radial ** 2 + angular ** 2))
    return ArcGroupScore(d, radius, visible, aspect, radial, angular, pv)


def _ellipse_mask(ell: tuple[float, ...], box: tuple[int, int, int, int]) -> NDArray[np.bool_]:
    """Filled ellipse rasterised inside ``box`` = (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = box
    m = np.zeros((max(y1 - y0, 1), max(x1 - x0, 1)), np.uint8)
    cx, cy, a, b, ang = ell
    sh = 4  # sub-pixel precision of cv2.ellipse
    cv2.ellipse(m, (int(round((cx - x0) * 16)), int(round((cy - y0) * 16))),
                (int(round(a * 16)), int(round(b * 16))), ang, 0, 360, 1, -1, cv2.LINE_8, sh)
    return m.astype(bool)


def _ellipse_box(ell: tuple[float, ...], shape: tuple[int, int]) -> tuple[int, int, int, int]:
    cx, cy, a, b, ang = ell
    t = np.radians(ang)
    ex = np.sqrt((a * np.cos(t)) ** 2 + (b * np.sin(t)) ** 2)
    ey = np.sqrt((a * np.sin(t)) ** 2 + (b * np.cos(t)) ** 2)
    h, w = shape
    return (max(int(np.floor(cx - ex)), 0), max(int(np.floor(cy - ey)), 0),
            min(int(np.ceil(cx + ex)) + 1, w), min(int(np.ceil(cy + ey)) + 1, h))


# --------------------------------------------------------------------------------------------
# the method
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Candidate:
    score: ArcGroupScore
    ellipse: tuple[float, float, float, float, float]
    arcs: frozenset
    box: tuple[int, int, int, int]
    mask: NDArray[np.bool_]


def _scales(scale: float | Sequence[float], n: int) -> list[float]:
    if isinstance(scale, int | float | np.floating | np.integer):
        return [check_scale(scale)] * n
    s = list(scale)
    if len(s) != n:
        raise ValidationError(f"scale: expected one number or {n} (one per image), got {len(s)}")
    return [check_scale(v) for v in s]


class MethodB:
    """Train on calibration images, then count fruit in new images (5.2.4 "Approach B").

    Parameters
    ----------
    params : MethodBParams

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((40, 60, 3), np.uint8); img[10:30, 20:45] = (200, 190, 80)
    >>> fruit = np.zeros((40, 60), bool); fruit[10:30, 20:45] = True
    >>> m = MethodB().fit([img], [fruit], [None], scale=60 / 4752,
    ...                   rng=np.random.default_rng(0))
    >>> m.count(np.zeros((40, 60, 3), np.uint8), scale=60 / 4752).count
    0
    """

    def __init__(self, params: MethodBParams | None = None) -> None:
        self.params = params or MethodBParams()
        self.samples: NDArray[np.float32] | None = None   # (N, 4) R, G, B, sqrt(S)
        self.labels: NDArray[np.bool_] | None = None      # (N,) True = fruit
        self.feature_mean: NDArray[np.float64] | None = None
        self.feature_std: NDArray[np.float64] | None = None
        self.fruit_hist: NDArray[np.float64] | None = None
        self.trunk_hist: NDArray[np.float64] | None = None
        self.training: dict = {}
        self._knn = None

    # ---------------------------------------------------------------- training
    def fit(self, images: Sequence[NDArray[np.uint8]], fruit_masks: Sequence[NDArray],
            trunk_masks: Sequence[NDArray | None], scale: float | Sequence[float],
            rng: np.random.Generator) -> MethodB:
        """Train the KNN pixel classifier and the fruit and trunk colour histograms.

        Parameters
        ----------
        images : sequence of (H, W, 3) uint8 ndarray
            Calibration images.
        fruit_masks : sequence of (H, W) bool ndarray
            Ground truth fruit pixels (everything else is non-fruit).
        trunk_masks : sequence of (H, W) bool ndarray or None
            Trunk pixels where labelled (the chapter labelled 8 of the 20 images), else None.
            With no trunk pixels at all the trunk histogram is zero and ``sigma`` rejects
            nothing.
        scale : float or sequence of float
            Image width / 4752, one for all or one per image.
        rng : numpy.random.Generator
            Draws the training pixels: per image, ``samples_per_class`` fruit and as many
            non-fruit pixels (all of a class when it has fewer), uniformly without replacement.

        Returns
        -------
        MethodB
            ``self``.
        """
        n = len(images)
        if n == 0 or len(fruit_masks) != n or len(trunk_masks) != n:
            raise ValidationError(f"images, fruit_masks, trunk_masks: expected equal non-empty "
                                  f"sequences, got {n}, {len(fruit_masks)}, {len(trunk_masks)}")
        if not isinstance(rng, np.random.Generator):
            raise ValidationError(f"rng: expected a numpy.random.Generator, got "
                                  f"{type(rng).__name__}")
        scales = _scales(scale, n)
        p = self.params
        xs, ys, fruit_px, trunk_px = [], [], [], []
        for i, (im, fm, tm, s) in enumerate(zip(images, fruit_masks, trunk_masks, scales)):
            check_rgb(f"images[{i}]", im)
            f = check_mask(f"fruit_masks[{i}]", fm, im.shape[:2])
            feat = pixel_features(im, s, p).reshape(-1, 4)
            flat = f.ravel()
            for want in (True, False):
                idx = np.flatnonzero(flat == want)
                if idx.size:
                    pick = rng.choice(idx, size=min(p.samples_per_class, idx.size),
                                      replace=False)
                    xs.append(feat[pick])
                    ys.append(np.full(pick.size, want))
            fruit_px.append(im[f])
            if tm is not None:
                trunk_px.append(im[check_mask(f"trunk_masks[{i}]", tm, im.shape[:2])])
        y = np.concatenate(ys)
        if y.all() or not y.any():
            raise ValidationError("fruit_masks: training needs both fruit and non-fruit pixels")
        x = np.concatenate(xs).astype(np.float32)
        self.samples, self.labels = x, y
        self.feature_mean = x.mean(axis=0).astype(np.float64)
        self.feature_std = np.maximum(x.std(axis=0), 1e-6).astype(np.float64)
        self.fruit_hist = colour_histogram_probability(np.concatenate(fruit_px), p.colour_bins)
        tp = np.concatenate(trunk_px) if trunk_px else np.zeros((0, 3), np.uint8)
        self.trunk_hist = colour_histogram_probability(tp, p.colour_bins)
        self.training = {"images": n, "samples": int(len(y)), "fruit_samples": int(y.sum()),
                         "trunk_pixels": int(len(tp)), "fruit_pixels":
                         int(sum(len(f) for f in fruit_px)),
                         # the samples' S feature depends on it: later params must agree
                         "smoothness_window_px": p.smoothness_window_px}
        self._knn = None
        return self

    def _check_params(self) -> None:
        """Reject parameters the trained arrays were not made with (they need a refit).

        The samples' smoothness feature was computed over the fit-time window and the colour
        histograms have the fit-time bin count; ``k_neighbours`` may change freely (the KNN is
        rebuilt).
        """
        p = self.params
        fitted = self.training.get("smoothness_window_px")
        if fitted is not None and int(fitted) != p.smoothness_window_px:
            raise ValidationError(f"MethodB.params.smoothness_window_px: the model was trained "
                                  f"with S over {fitted} px windows, got "
                                  f"{p.smoothness_window_px}; fit again with the new value")
        if self.fruit_hist is not None and self.fruit_hist.shape != (p.colour_bins ** 3,):
            raise ValidationError(f"MethodB.params.colour_bins: the model's histograms have "
                                  f"{len(self.fruit_hist)} cells, got colour_bins "
                                  f"{p.colour_bins} ({p.colour_bins ** 3} cells); fit again")

    def _classifier(self):
        if self.samples is None:
            raise ValidationError("model: not trained (call fit or load a model file)")
        self._check_params()
        k = min(self.params.k_neighbours, len(self.samples))
        if self._knn is None or self._knn.n_neighbors != k:  # params may change after fit
            from sklearn.neighbors import KNeighborsClassifier

            self._knn = KNeighborsClassifier(n_neighbors=k, algorithm="kd_tree").fit(
                (self.samples - self.feature_mean) / self.feature_std, self.labels)
        return self._knn

    # ---------------------------------------------------------------- pixels
    def fruit_fraction(self, rgb: NDArray[np.uint8], scale: float) -> NDArray[np.float32]:
        """(H, W) fraction of the ``k`` nearest training pixels that are fruit.

        Features are quantised (RGB in steps of 4 grey levels, ``sqrt(S)`` in steps of 1) and
        the KNN is evaluated once per distinct cell present in the image, at its centre: exact
        KNN on the quantised features, and far fewer queries than pixels.
        """
        rgb = check_rgb("rgb", rgb)
        s = check_scale(scale)
        knn = self._classifier()
        codes = _quantise(pixel_features(rgb, s, self.params)).ravel()
        uniq, inverse = np.unique(codes, return_inverse=True)
        cells = (_cell_centres(uniq) - self.feature_mean) / self.feature_std
        prob = knn.predict_proba(cells)
        fruit_col = list(knn.classes_).index(True) if True in knn.classes_ else None
        frac = prob[:, fruit_col] if fruit_col is not None else np.zeros(len(uniq))
        return frac[inverse].reshape(rgb.shape[:2]).astype(np.float32)

    def trunk_index(self, rgb_pixels: NDArray[np.uint8]) -> float:
        """``sigma = mean_i [P(I_i | fruit) - P(I_i | trunk)]`` of (N, 3) blob pixels (5.2.4)."""
        if self.fruit_hist is None or self.trunk_hist is None:
            raise ValidationError("model: not trained (call fit or load a model file)")
        self._check_params()
        b = _colour_bin(np.asarray(rgb_pixels).reshape(-1, 3), self.params.colour_bins)
        return float(np.mean(self.fruit_hist[b] - self.trunk_hist[b])) if b.size else 0.0

    # ---------------------------------------------------------------- counting
    def count(self, rgb: NDArray[np.uint8], scale: float,
              fraction: NDArray[np.floating] | None = None) -> CountResult:
        """Count fruit in one image.

        Parameters
        ----------
        rgb : (H, W, 3) uint8 ndarray
        scale : float
            Image width / 4752.
        fraction : (H, W) float ndarray, optional
            :meth:`fruit_fraction` of this image by this model, when already computed (a
            calibration that varies only the later stages' parameters reuses it).

        Returns
        -------
        CountResult
            Detections are the accepted ellipses (centre, ``pi a b``, bounding box, ellipse,
            score ``1 / (1 + Delta_T)``). ``mask``: the extended blobs that passed the trunk
            test. ``stages``: ``fruit_pixels`` (KNN majority), ``seeds`` (opened),
            ``extended``, ``trunk_rejected`` (blobs with ``sigma < tau``) and ``ellipses``.

        References
        ----------
        Dissertation 5.2.4 "Approach B" and Table 5.3; Linker, Cohen & Naor (2012), Comput.
        Electron. Agric. 81:45-57.
        """
        rgb = check_rgb("rgb", rgb)
        s = check_scale(scale)
        p = self.params
        h, w = rgb.shape[:2]
        if fraction is None:
            frac = self.fruit_fraction(rgb, s)
        else:
            frac = np.asarray(fraction)
            if frac.shape != (h, w):
                raise ValidationError(f"fraction: expected the image's shape {(h, w)}, got "
                                      f"{frac.shape}")
        st: dict[str, NDArray] = {"fruit_pixels": frac > 0.5}
        r_open = p.opening_radius_px * s
        seeds = st["fruit_pixels"].astype(np.uint8)
        if r_open >= 0.5:
            seeds = cv2.morphologyEx(seeds, cv2.MORPH_OPEN, disk(r_open))
        st["seeds"] = seeds.astype(bool)
        reach = cv2.dilate(seeds, disk(p.extension_px * s)).astype(bool)
        grow = ((frac >= p.extend_fraction) & reach) | st["seeds"]
        n, labels = cv2.connectedComponents(grow.astype(np.uint8), connectivity=8)
        has_seed = np.zeros(n, bool)
        has_seed[np.unique(labels[st["seeds"]])] = True
        has_seed[0] = False
        extended = has_seed[labels]
        st["extended"] = extended
        labels = np.where(extended, labels, 0)
        rejected = np.zeros((h, w), bool)
        accepted_blobs = np.zeros((h, w), bool)
        candidates: list[_Candidate] = []
        min_area = np.pi * (p.d_min_px * s / 2.0) ** 2
        objs = _label_slices(labels, n)
        for lab, (ys, xs) in objs.items():
            if len(ys) < min_area:
                continue
            if self.trunk_index(rgb[ys, xs]) < p.tau:
                rejected[ys, xs] = True
                continue
            accepted_blobs[ys, xs] = True
            candidates.extend(self._blob_candidates(lab, ys, xs, labels, s, (h, w)))
        st["trunk_rejected"] = rejected
        dets, ell_mask = self._select(candidates, (h, w))
        st["ellipses"] = ell_mask
        return CountResult(detections=dets, mask=accepted_blobs, stages=st)

    def _blob_candidates(self, lab: int, ys: NDArray, xs: NDArray, labels: NDArray,
                         s: float, shape: tuple[int, int]) -> list[_Candidate]:
        p = self.params
        h, w = shape
        pad = 2
        x0, y0 = max(int(xs.min()) - pad, 0), max(int(ys.min()) - pad, 0)
        x1, y1 = min(int(xs.max()) + pad + 1, w), min(int(ys.max()) + pad + 1, h)
        blob = (labels[y0:y1, x0:x1] == lab)
        contours, _ = cv2.findContours(blob.astype(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_NONE)
        if not contours:
            return []
        c = max(contours, key=len).reshape(-1, 2) + np.array([x0, y0])
        arcs = split_contour_into_arcs(c, shape, max(p.concavity_depth_px * s, 1.5),
                                       p.l_int_px * s)
        arcs = sorted(arcs, key=len, reverse=True)[:8]
        single: dict[int, tuple | None] = {}
        out = []
        for size in range(1, min(p.max_arcs, len(arcs)) + 1):
            for group in itertools.combinations(range(len(arcs)), size):
                pts = np.concatenate([arcs[i] for i in group])
                ell = fit_arcs_ellipse(pts)
                if size == 1:
                    single[group[0]] = ell
                if ell is None:
                    continue
                cx, cy, a, b, _ = ell
                if b < p.r_min_px * s or a > p.r_max_px * s:
                    continue
                if size > 1 and any(single.get(i) is not None and np.hypot(
                        single[i][0] - cx, single[i][1] - cy) > p.d_max_px * s for i in group):
                    continue
                box = _ellipse_box(ell, shape)
                em = _ellipse_mask(ell, box)
                if not em.any():
                    continue
                inside = labels[box[1]:box[3], box[0]:box[2]] == lab
                if (em & inside).sum() < p.min_fill * em.sum():
                    continue
                score = model_distance([arcs[i] for i in group], ell, s, p)
                if score.distance <= p.distance_max:
                    out.append(_Candidate(score, ell, frozenset((lab, i) for i in group),
                                          box, em))
        return out

    def _select(self, cands: list[_Candidate], shape: tuple[int, int]
                ) -> tuple[tuple[FruitDetection, ...], NDArray[np.bool_]]:
        p = self.params
        chosen: list[_Candidate] = []
        used: set = set()
        for c in sorted(cands, key=lambda c: c.score.distance):
            if c.arcs & used:
                continue
            ok = True
            for o in chosen:
                ix0, iy0 = max(c.box[0], o.box[0]), max(c.box[1], o.box[1])
                ix1, iy1 = min(c.box[2], o.box[2]), min(c.box[3], o.box[3])
                if ix1 <= ix0 or iy1 <= iy0:
                    continue
                a = c.mask[iy0 - c.box[1]:iy1 - c.box[1], ix0 - c.box[0]:ix1 - c.box[0]]
                b = o.mask[iy0 - o.box[1]:iy1 - o.box[1], ix0 - o.box[0]:ix1 - o.box[0]]
                inter = int((a & b).sum())
                if inter > p.overlap_max * min(c.mask.sum(), o.mask.sum()):
                    ok = False
                    break
            if ok:
                chosen.append(c)
                used |= c.arcs
        ell_mask = np.zeros(shape, bool)
        dets = []
        for c in chosen:
            x0, y0, x1, y1 = c.box
            ell_mask[y0:y1, x0:x1] |= c.mask
            cx, cy, a, b, ang = c.ellipse
            dets.append(FruitDetection(centre_xy=np.array([cx, cy]), area_px=float(np.pi * a * b),
                                       bbox=c.box, ellipse=c.ellipse,
                                       score=1.0 / (1.0 + c.score.distance)))
        return tuple(dets), ell_mask

    # ---------------------------------------------------------------- files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model as ``.npz`` (arrays and a JSON header, no pickle), atomically."""
        if self.samples is None:
            raise ValidationError("model: not trained")
        header = {"format": MODEL_FORMAT, "version": MODEL_VERSION,
                  "params": asdict(self.params), "training": self.training}
        return save_npz_model(path, header, {
            "samples": self.samples, "labels": self.labels, "feature_mean": self.feature_mean,
            "feature_std": self.feature_std, "fruit_hist": self.fruit_hist,
            "trunk_hist": self.trunk_hist})

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MethodB:
        """Read a model written by :meth:`save`; a wrong file gives an error naming it."""
        path = Path(path)
        names = ("samples", "labels", "feature_mean", "feature_std", "fruit_hist",
                 "trunk_hist")
        header, arrays = load_npz_model(path, names, model_format=MODEL_FORMAT,
                                        version=MODEL_VERSION,
                                        what="method-B model written by MethodB.save")
        known = {f.name for f in fields(MethodBParams)}
        raw = header.get("params", {})
        unknown = sorted(set(raw) - known)
        if unknown:
            raise ValidationError(f"{path}: unknown parameters {unknown}")
        params = MethodBParams(**raw)
        x, y = arrays["samples"], arrays["labels"]
        nb = params.colour_bins ** 3
        if x.ndim != 2 or x.shape[1] != 4 or y.shape != (len(x),) or y.dtype != np.bool_ or \
                arrays["feature_mean"].shape != (4,) or arrays["feature_std"].shape != (4,) or \
                arrays["fruit_hist"].shape != (nb,) or arrays["trunk_hist"].shape != (nb,):
            raise ValidationError(f"{path}: inconsistent arrays (samples {x.shape}, labels "
                                  f"{y.shape} {y.dtype}, histograms "
                                  f"{arrays['fruit_hist'].shape}; expected (N, 4), (N,) bool, "
                                  f"({nb},))")
        m = cls(params)
        m.samples, m.labels = x.astype(np.float32), y
        m.feature_mean, m.feature_std = arrays["feature_mean"], arrays["feature_std"]
        m.fruit_hist, m.trunk_hist = arrays["fruit_hist"], arrays["trunk_hist"]
        m.training = header.get("training", {})
        return m


def _label_slices(labels: NDArray[np.int32], n: int) -> dict[int, tuple[NDArray, NDArray]]:
    """Pixel coordinates ``(ys, xs)`` of each non-zero label."""
    ys, xs = np.nonzero(labels)
    lab = labels[ys, xs]
    order = np.argsort(lab, kind="stable")
    ys, xs, lab = ys[order], xs[order], lab[order]
    bounds = np.flatnonzero(np.diff(lab)) + 1
    out = {}
    for seg_y, seg_x, seg_l in zip(np.split(ys, bounds), np.split(xs, bounds),
                                   np.split(lab, bounds)):
        if seg_l.size:
            out[int(seg_l[0])] = (seg_y, seg_x)
    return out
