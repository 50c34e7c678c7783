"""Contours, arcs and the elliptical fruit model of method B (5.2.4 (c)-(d)).

:func:`split_contour_into_arcs` cuts a blob's contour at its concavities and along the image
border, :func:`fit_arcs_ellipse` fits an ellipse to a group of arcs, and :func:`model_distance`
scores the group against the reference fruit (``Delta_T``, :class:`ArcGroupScore`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.counting.method_b.params import MethodBParams

__all__ = ["ArcGroupScore", "fit_arcs_ellipse", "model_distance", "split_contour_into_arcs"]

_TWO_PI = 2.0 * np.pi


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
