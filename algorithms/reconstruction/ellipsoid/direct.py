"""Li & Griffiths' (2004) direct least-squares ellipsoid-specific fit (6.2.4, Eq. 6.17).

:func:`fit_direct` minimises the algebraic distance of the general quadric under the constraint
``kJ - I^2 = 1``, searching for the largest ``k`` whose fit is still an ellipsoid
(:class:`~algorithms.reconstruction.ellipsoid.params.DirectFitParams`). ``_direct``, the fit
without input checks, is what MSAC runs on every sample.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.errors import ValidationError
from algorithms.reconstruction.ellipsoid.eberly import orthogonal_distance
from algorithms.reconstruction.ellipsoid.params import (
    _K_GUARANTEED,
    DirectFitParams,
    EllipsoidFit,
    FitMethod,
    points_array,
)
from algorithms.results import FitFailure
from algorithms.types import Ellipsoid

__all__ = ["fit_direct"]

#: smallest axis-ratio of the (normalised) point covariance below which points count as coplanar
_COPLANAR_TOL = 1e-10
#: relative size of the second-smallest singular value of the design matrix below which more than
#: one quadric passes through the points (a pencil of quadrics: no unique fit)
_PENCIL_TOL = 1e-9
#: sub-intervals per round of the multisection on k
_SECTIONS = 16


def _design(p: NDArray) -> NDArray:
    """Design matrix rows ``[x^2, y^2, z^2, 2yz, 2xz, 2xy, 2x, 2y, 2z, 1]`` (Li & Griffiths)."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    return np.column_stack([x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y,
                            2 * x, 2 * y, 2 * z, np.ones_like(x)])


_C_J = np.block([[0.5 * (np.ones((3, 3)) - np.eye(3)), np.zeros((3, 3))],
                 [np.zeros((3, 3)), -np.eye(3)]])
_C_I = np.block([[-np.ones((3, 3)), np.zeros((3, 3))], [np.zeros((3, 3)), np.zeros((3, 3))]])
_P3 = np.full((3, 3), 1.0 / 3.0)
_E_ONES = np.block([[_P3, np.zeros((3, 3))], [np.zeros((3, 3)), np.zeros((3, 3))]])
_E_REST = np.block([[np.eye(3) - _P3, np.zeros((3, 3))], [np.zeros((3, 3)), np.zeros((3, 3))]])
_E_LOWER = np.block([[np.zeros((3, 3)), np.zeros((3, 3))], [np.zeros((3, 3)), np.eye(3)]])


def _constraint(k: float) -> NDArray:
    """6x6 ``C1`` with ``v1^T C1 v1 = kJ - I^2`` for ``v1 = (a, b, c, f, g, h)``.

    ``-1`` on the first three diagonal entries, ``k/2 - 1`` off the diagonal of that block, and
    ``-k`` on the last three diagonal entries.
    """
    return k * _C_J + _C_I


def _constraint_inverse(k: float) -> NDArray:
    """``C1^-1`` in closed form.

    The 3x3 block of ``C1`` has eigenvalue ``k - 3`` on (1, 1, 1) and ``-k / 2`` twice on its
    orthogonal complement; the other block is ``-k I``.
    """
    return _E_ONES / (k - 3.0) - (2.0 / k) * _E_REST - _E_LOWER / k


#: entries of ``v = (a, b, c, f, g, h, p, q, r, d)`` in ``Q = [[a h g p], [h b f q], [g f c r],
#: [p q r d]]``
_Q_INDEX = np.array([0, 5, 4, 6, 5, 1, 3, 7, 4, 3, 2, 8, 6, 7, 8, 9])


def _quadric(v: NDArray) -> NDArray:
    """The 4x4 quadric(s) of coefficient vector(s) ``v`` (..., 10)."""
    return v[..., _Q_INDEX].reshape(*v.shape[:-1], 4, 4)


def _is_ellipsoid(v: NDArray) -> NDArray[np.bool_]:
    """Which rows of coefficients ``v`` (n, 10) are real, non-degenerate ellipsoids.

    With the sign chosen so that ``tr A > 0``: ``A`` positive definite (Sylvester's leading
    minors; ``det A > 1e-12 tr(A)^3`` also rejects nearly singular ones) and the constant at the
    centre, ``det Q / det A``, negative: the test of ``Ellipsoid.from_quadric``.
    """
    sign = np.where(v[:, 0] + v[:, 1] + v[:, 2] > 0, 1.0, -1.0)
    a, b, c, f, g, h = (sign * v[:, j] for j in range(6))
    det_a = a * (b * c - f * f) - h * (h * c - f * g) + g * (h * f - b * g)
    tr = a + b + c
    # (the determinant of a 4x4 matrix is even in its sign)
    return ((a > 0) & (a * b - h * h > 0) & (det_a > 1e-12 * tr**3)
            & (np.linalg.det(_quadric(v)) < 0))


def _solve_k(m: NDArray, t: NDArray, ks: list[float]) -> list[NDArray | None]:
    """Ellipsoid coefficients of the fits under ``kJ - I^2 = 1`` for each k, or ``None``.

    Li & Griffiths, Sec. 3: ``C1^-1 M v1 = lambda v1`` with ``M = S11 - S12 S22^-1 S12^T`` (their
    Eq. 15); ``v1`` is the eigenvector of the one non-negative eigenvalue (the only one with
    ``v1^T C1 v1 > 0``; with noise-free points it is 0 up to rounding, hence the largest rather
    than "the positive" one), and ``v2 = -S22^-1 S12^T v1``. ``None`` where that is not an
    ellipsoid. The eigenproblems of all ``ks`` are solved in one batched call.
    """
    kk = np.asarray(ks, dtype=np.float64)[:, None, None]
    c_inv = _E_ONES / (kk - 3.0) - (2.0 / kk) * _E_REST - _E_LOWER / kk
    lam, vec = np.linalg.eig(c_inv @ m)
    rows = np.arange(len(ks))
    v1 = vec[rows, :, np.argmax(lam.real, axis=1)].real
    constraint = np.einsum("ni,nij,nj->n", v1, kk * _C_J + _C_I, v1)
    v = np.concatenate([v1, -v1 @ t.T], axis=1)
    ok = np.all(np.isfinite(v), axis=1) & (constraint > 0)
    ok[ok] = _is_ellipsoid(v[ok])
    return [v[i] if ok[i] else None for i in range(len(ks))]


def _direct(p: NDArray, params: DirectFitParams) -> tuple[Ellipsoid | str, int, float]:
    """The direct fit on normalised points; an ellipsoid or the reason it failed."""
    mu = p.mean(axis=0)
    centred = p - mu
    scale = math.sqrt(float(np.mean(np.sum(centred * centred, axis=1))))
    if scale == 0.0:
        return "all points coincide", 0, math.nan
    pn = centred / scale
    cov_w = np.linalg.eigvalsh(pn.T @ pn / pn.shape[0])
    if cov_w[1] < _COPLANAR_TOL * cov_w[2]:
        return "the points are collinear", 0, math.nan
    if cov_w[0] < _COPLANAR_TOL * cov_w[2]:
        return "the points are coplanar", 0, math.nan
    d = _design(pn)
    sv = np.linalg.svd(d, compute_uv=False)
    if sv[-2] < _PENCIL_TOL * sv[0]:
        return ("more than one quadric passes through the points (degenerate configuration, "
                "e.g. points on two plane curves)"), 0, math.nan
    s = d.T @ d
    try:
        t = np.linalg.solve(s[6:, 6:], s[:6, 6:].T)
    except np.linalg.LinAlgError:
        return "the linear block S22 of the scatter matrix is singular", 0, math.nan
    m = s[:6, :6] - s[:6, 6:] @ t

    # Li & Griffiths Sec. 4: the largest k (<= k_max) whose fit is still an ellipsoid.
    k = float(params.k_max)
    (v,) = _solve_k(m, t, [k])
    solves = 1
    if v is None:
        # halve k down to the guaranteed 4 (all at once), take the first ellipsoid ...
        ks = []
        while k > _K_GUARANTEED:
            k = max(k / 2.0, _K_GUARANTEED)
            ks.append(k)
        fits = _solve_k(m, t, ks)
        solves += len(ks)
        first = next((i for i, f in enumerate(fits) if f is not None), None)
        if first is None:
            return ("no ellipsoid: the k = 4 fit is not a real ellipsoid (imaginary or "
                    "degenerate quadric)"), solves, _K_GUARANTEED
        v, lo = fits[first], ks[first]
        hi = float(params.k_max) if first == 0 else ks[first - 1]
        # ... and narrow the bracket between it and the last k that failed to the largest k
        # giving an ellipsoid: multisection, 15 interior k per round solved at once (a 16-fold
        # narrowing per round where bisection gives 2-fold, for the same answer on an interval)
        while hi - lo > params.k_rel_tol * lo:
            grid = np.linspace(lo, hi, _SECTIONS + 1)[1:-1].tolist()
            fits = _solve_k(m, t, grid)
            solves += len(grid)
            ok = [i for i, f in enumerate(fits) if f is not None]
            if ok:
                top = ok[-1]
                lo, v = grid[top], fits[top]
                hi = grid[top + 1] if top + 1 < len(grid) else hi
            else:
                hi = grid[0]
        k = lo
    assert v is not None  # every path above that gets here holds an ellipsoid's coefficients
    try:
        unit = Ellipsoid.from_quadric(_quadric(v))
    except ValidationError as exc:
        return f"no ellipsoid: {exc}", solves, k
    try:
        ell = Ellipsoid(mu + scale * unit.center, scale * unit.semi_axes, unit.rotation)
    except ValidationError as exc:
        return f"no ellipsoid: {exc}", solves, k
    return ell, solves, k


def fit_direct(points: ArrayLike,
               params: DirectFitParams = DirectFitParams(),  # noqa: B008 - frozen, immutable
               ) -> EllipsoidFit | FitFailure:
    """Li & Griffiths' (2004) direct least-squares ellipsoid-specific fit.

    Minimises the algebraic distance ``|D v|^2`` of the general quadric (Eq. 6.17,
    ``a x^2 + b y^2 + c z^2 + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0``) under
    ``kJ - I^2 = 1`` with ``I = a + b + c`` and ``J = ab + bc + ca - f^2 - g^2 - h^2``: the
    generalised eigenproblem on the 6x6 quadratic block with the Schur complement eliminating the
    4 linear terms. ``k`` is searched as in :class:`DirectFitParams`. The points are centred and
    scaled to unit RMS radius before the fit, and the result mapped back.

    Parameters
    ----------
    points : (N, 3) float ndarray
        Metres, N >= 10, finite.
    params : DirectFitParams

    Returns
    -------
    EllipsoidFit or FitFailure
        A failure (falsy, with a reason) for degenerate points (coincident, collinear, coplanar,
        on a pencil of quadrics) or when no real ellipsoid results.

    Raises
    ------
    ValidationError
        If ``points`` is not an (N, 3) array of finite numbers with N >= 10.

    References
    ----------
    Dissertation 6.2.4 ("Li and Griffiths' direct least squares method"), Eq. 6.17.
    """
    p = points_array(points)
    if not isinstance(params, DirectFitParams):
        raise ValidationError(f"params: expected DirectFitParams, got {type(params).__name__}")
    ell, solves, k = _direct(p, params)
    if isinstance(ell, str):
        return FitFailure(FitMethod.DIRECT, ell, p.shape[0])
    residuals = orthogonal_distance(p, ell)
    return EllipsoidFit(ell, FitMethod.DIRECT, residuals, float(np.sqrt(np.mean(residuals**2))),
                        None, solves, k)
