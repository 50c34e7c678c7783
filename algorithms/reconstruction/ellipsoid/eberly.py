"""Orthogonal distance from points to an ellipsoid's surface (Eberly 2008/2013; 6.2.4, step 4).

:func:`closest_points_on_ellipsoid` finds the closest surface point of each point of an
axis-aligned, centred ellipsoid by Newton's method on the reciprocal of Eberly's secular function
(More & Sorensen 1983), vectorised over all points; :func:`orthogonal_distance` applies it to an
:class:`~algorithms.types.Ellipsoid` in any pose, and :func:`ellipsoid_frame_points` moves points
into the ellipsoid's own frame (step 3).
"""

from __future__ import annotations

from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.errors import ValidationError
from algorithms.reconstruction.ellipsoid.params import points_array
from algorithms.types import Ellipsoid

__all__ = ["closest_points_on_ellipsoid", "ellipsoid_frame_points", "orthogonal_distance"]

#: Eberly distances: coordinates below this fraction of the smallest semi-axis are set to zero
#: (the distance is 1-Lipschitz in the point, so this changes it by at most that much) so that the
#: degenerate cases of Eberly's paper are taken exactly and nothing overflows
_AXIS_PLANE_TOL = 1e-12
#: Newton iterations on the secular equation stop when the step is below this relative size
_NEWTON_RTOL = 1e-14
_NEWTON_MAX_ITER = 60
_TINY = 1e-300


def ellipsoid_frame_points(points: ArrayLike, ellipsoid: Ellipsoid) -> NDArray[np.float64]:
    """Points in the ellipsoid's own frame (6.2.4, step 3).

    Parameters
    ----------
    points : (N, 3) float ndarray
        Metres, in the frame of ``ellipsoid``.
    ellipsoid : Ellipsoid

    Returns
    -------
    (N, 3) float ndarray
        ``ellipsoid_from_world`` applied: ``R^T (p - c)``; axis i along semi-axis i.
    """
    p = points_array(points, min_points=0)
    return (p - ellipsoid.center) @ ellipsoid.rotation


def closest_points_on_ellipsoid(
    points_local: ArrayLike, semi_axes: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closest surface points and orthogonal distances for an axis-aligned centred ellipsoid.

    Eberly's method: by symmetry reduce every point to the first octant and sort the axes
    (``e0 >= e1 >= e2``); the closest point is ``x_i = e_i^2 y_i / (t + e_i^2)`` where ``t`` is
    the largest root of ``F(t) = sum_i (e_i y_i / (t + e_i^2))^2 - 1``, in ``(-e2^2, -e2^2 +
    |e * y|]``. Eberly brackets that root and bisects; here the same root is found by Newton's
    method on the reciprocal form ``F(t)^(-1/2) - 1`` (More & Sorensen 1983), which is concave and
    increasing, so that Newton started at Eberly's lower bound ``max_i(-e_i^2 + e_i y_i)`` climbs
    monotonically to the root (about 5 iterations, at most about 12 for points next to the rim
    of a flat ellipsoid) and is clamped to Eberly's upper bound. Eberly's degenerate cases are
    handled exactly: when ``y2 = 0`` (the point lies in the plane of the two longer axes, e.g. at
    the centre or on an axis) and ``sum_{i: e_i > e2} (e_i y_i / (e_i^2 - e2^2))^2 <= 1``, the
    closest point leaves that plane (``t = -e2^2``, ``x2 = e2 sqrt(1 - sum)``); equal semi-axes
    (spheroids, spheres) are covered by the same formulas.

    Parameters
    ----------
    points_local : (N, 3) float ndarray
        Points in the ellipsoid frame (:func:`ellipsoid_frame_points`), metres.
    semi_axes : (3,) float ndarray
        Positive semi-axis lengths along the frame's x, y, z, metres, in any order.

    Returns
    -------
    closest : (N, 3) float ndarray
        Closest surface point of each point, ellipsoid frame, metres. Where it is not unique
        (points on the medial set, e.g. the centre), one of them.
    distance : (N,) float ndarray
        Unsigned orthogonal distance, metres.

    References
    ----------
    Dissertation 6.2.4, step 4 (David Eberly, 2008). Eberly, "Distance from a point to an ellipse,
    an ellipsoid, or a hyperellipsoid" (the ellipsoid, with its degenerate cases).
    """
    y = points_array(points_local, "points_local", min_points=0)
    e = np.asarray(semi_axes, dtype=np.float64)
    if e.shape != (3,) or not np.all(np.isfinite(e)) or np.any(e <= 0):
        raise ValidationError(f"semi_axes: expected three positive finite lengths, got "
                              f"{np.asarray(semi_axes).tolist()}")
    closest, distance = _closest(y, e)
    return cast(NDArray[np.float64], closest), distance


def _closest(y: NDArray, e: NDArray, want_points: bool = True) -> tuple[NDArray | None, NDArray]:
    """:func:`closest_points_on_ellipsoid` without the input checks (column-wise for speed)."""
    order = np.argsort(-e, kind="stable")
    es = e[order]
    unit = float(es[2])
    et = es / unit                                  # scaled semi-axes, et[2] == 1
    # e_i^2 - e2^2 in units of e2^2 (exactly 0 for an axis equal to the smallest)
    m0, m1 = ((es[:2] * es[:2] - unit * unit) / (unit * unit)).tolist()
    e0, e1 = float(et[0]), float(et[1])
    cols = [np.abs(y[:, j]) / unit for j in order]
    for c in cols:
        c[c < _AXIS_PLANE_TOL] = 0.0
    y0, y1, y2 = cols

    # Degenerate case (Eberly, y2 = 0): t = -e2^2 when the off-plane closest point exists, i.e.
    # when sum over the longer axes of (e_i y_i / (e_i^2 - e2^2))^2 <= 1 and y is 0 on any axis
    # as short as e2.
    f_low = np.where(y2 > 0, np.inf, 0.0)
    for yi, ei, mi in ((y0, e0, m0), (y1, e1, m1)):
        if mi > 0:
            f_low = f_low + (ei * yi / mi) ** 2
        else:
            f_low = np.where(yi > 0, np.inf, f_low)
    interior = f_low <= 1.0
    x0 = np.empty_like(y0)
    x1 = np.empty_like(y0)
    x2 = np.empty_like(y0)
    if interior.any():
        x0[interior] = e0 * e0 * y0[interior] / m0 if m0 > 0 else 0.0
        x1[interior] = e1 * e1 * y1[interior] / m1 if m1 > 0 else 0.0
        x2[interior] = np.sqrt(np.maximum(0.0, 1.0 - f_low[interior]))
    regular = np.flatnonzero(~interior)
    if regular.size:
        # Newton on s = t + e2^2 (scaled), from Eberly's lower bound, clamped to his upper one
        c0, c1, c2 = e0 * y0[regular], e1 * y1[regular], y2[regular]
        # Eberly's bracket; s > 0 even where y2 == 0, so that 0 / s is 0 (F there is still > 1)
        s_lo = np.maximum(np.maximum(c0 - m0, c1 - m1), np.maximum(c2, _TINY))
        s_hi = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        # Warm start: one Newton step from the surface's own root s = 1 (t = 0). By concavity a
        # Newton step from anywhere lands at or left of the root, so the start is still a lower
        # bound, and close to the root for points near the surface (the MSAC inliers).
        w0, w1, w2 = c0 / (1.0 + m0), c1 / (1.0 + m1), c2
        w0, w1, w2 = w0 * w0, w1 * w1, w2 * w2
        f = w0 + w1 + w2
        g = w0 / (1.0 + m0) + w1 / (1.0 + m1) + w2
        s = np.minimum(np.maximum(1.0 + f * (np.sqrt(f) - 1.0) / g, s_lo), s_hi)
        idx = np.arange(regular.size)
        s_out = s.copy()
        for _ in range(_NEWTON_MAX_ITER):
            d0, d1 = s + m0, s + m1
            w0, w1, w2 = c0 / d0, c1 / d1, c2 / s
            w0, w1, w2 = w0 * w0, w1 * w1, w2 * w2
            f = w0 + w1 + w2
            g = w0 / d0 + w1 / d1 + w2 / s
            step = f * (np.sqrt(f) - 1.0) / g
            s_new = np.minimum(s + step, s_hi)
            s_out[idx] = s_new
            go = (step > _NEWTON_RTOL * s_new) & (s_new < s_hi)
            if not go.any():
                break
            if 2 * np.count_nonzero(go) < go.size:
                idx, s, s_hi, c0, c1, c2 = idx[go], s_new[go], s_hi[go], c0[go], c1[go], c2[go]
            else:
                s = s_new
        x0[regular] = e0 * e0 * y0[regular] / (s_out + m0)
        x1[regular] = e1 * e1 * y1[regular] / (s_out + m1)
        x2[regular] = y2[regular] / s_out
    distance = np.sqrt((x0 - y0) ** 2 + (x1 - y1) ** 2 + (x2 - y2) ** 2) * unit
    if not want_points:
        return None, distance
    closest = np.empty_like(y)
    for j, xj in zip(order, (x0, x1, x2)):
        closest[:, j] = np.copysign(xj * unit, y[:, j])
    return closest, distance


def orthogonal_distance(
    points: ArrayLike, ellipsoid: Ellipsoid, *, signed: bool = False
) -> NDArray[np.float64]:
    """Orthogonal distance of points to an ellipsoid's surface (6.2.4, steps 3-4).

    Parameters
    ----------
    points : (N, 3) float ndarray
        Metres, in the frame of ``ellipsoid``.
    ellipsoid : Ellipsoid
    signed : bool
        If true, negative for points inside the ellipsoid.

    Returns
    -------
    (N,) float ndarray
        Distance in metres (see :func:`closest_points_on_ellipsoid` for the method).

    Examples
    --------
    >>> from algorithms.types import Ellipsoid
    >>> e = Ellipsoid(np.zeros(3), np.array([0.09, 0.05, 0.05]))
    >>> orthogonal_distance([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]], e, signed=True).round(6)
    array([-0.05,  0.01])
    """
    local = ellipsoid_frame_points(points, ellipsoid)
    _, d = _closest(local, ellipsoid.semi_axes, want_points=False)
    if signed:
        inside = np.sum((local / ellipsoid.semi_axes) ** 2, axis=1) < 1.0
        d = np.where(inside, -d, d)
    return d
