"""MSAC over direct fits of minimal samples (6.2.4, steps 1-7; Eq. 6.21), and the dispatcher.

:func:`fit_msac` is the chapter's robust estimator (Torr & Zisserman's MSAC cost, a fixed number
of samples, then direct refits on the consensus set); :func:`msac_iterations` gives the number of
samples a confidence needs; :func:`fit_ellipsoid` runs either estimator by :class:`FitMethod`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import coerce_enum
from algorithms.errors import ValidationError
from algorithms.reconstruction.ellipsoid.direct import _direct, fit_direct
from algorithms.reconstruction.ellipsoid.eberly import _closest, orthogonal_distance
from algorithms.reconstruction.ellipsoid.params import (
    MIN_POINTS,
    DirectFitParams,
    EllipsoidFit,
    FitMethod,
    MsacParams,
    generator,
    points_array,
)
from algorithms.results import FitFailure
from algorithms.types import Ellipsoid

__all__ = ["fit_ellipsoid", "fit_msac", "msac_iterations"]

#: points in the first block of exact distances of the MSAC cost (blocks then double); a sample
#: is abandoned once its running cost reaches the best so far (exact: the same sample wins)
_COST_BLOCK = 4096


def msac_iterations(inlier_fraction: float, confidence: float = 0.99,
                    sample_size: int = MIN_POINTS) -> int:
    """Samples needed for one outlier-free sample with probability ``confidence``.

    ``log(1 - confidence) / log(1 - w^s)`` (Fischler & Bolles 1981; Zuliani 2008, Eq. 2.3).

    Parameters
    ----------
    inlier_fraction : float
        ``w`` in (0, 1].
    confidence : float
        In (0, 1).
    sample_size : int
        ``s``, 10 for the ellipsoid.

    Returns
    -------
    int

    Examples
    --------
    >>> msac_iterations(0.7), msac_iterations(0.5)
    (161, 4714)
    """
    if not (0.0 < inlier_fraction <= 1.0):
        raise ValidationError(f"inlier_fraction: expected a fraction in (0, 1], got "
                              f"{inlier_fraction!r}")
    if not (0.0 < confidence < 1.0):
        raise ValidationError(f"confidence: expected a probability in (0, 1), got "
                              f"{confidence!r}")
    good = inlier_fraction**sample_size
    if good >= 1.0:
        return 1
    return max(1, math.ceil(math.log(1.0 - confidence) / math.log(1.0 - good)))


def _msac_cost(points: NDArray, ell: Ellipsoid, t2: float, bound: float) -> float:
    """``sum_i min(e_i^2, T)`` (Eq. 6.21), or ``inf`` as soon as it must reach ``bound``.

    Exact, with a cheap lower bound first: a point at scaled radius ``r = |R^T (p - c) / axes|``
    is at least ``|r - 1| e_min`` from the surface (the ellipsoid grown by ``|r - 1| e_min`` in
    every direction lies inside ``r`` times it, and for ``r < 1`` the ball of that radius around
    the point lies inside the ellipsoid). The sum of ``min((|r - 1| e_min)^2, T)`` over all points
    bounds the cost from below; the Eberly distances of the points that may be inliers then
    replace their bounds block by block, and the sample is dropped once the running total reaches
    ``bound``. The points come in a fixed random order, so that early blocks are representative.
    """
    axes = ell.semi_axes
    local = (points - ell.center) @ (ell.rotation / axes)
    r = np.sqrt(np.einsum("ij,ij->i", local, local))
    lb = (np.abs(r - 1.0) * float(axes.min())) ** 2
    near = np.flatnonzero(lb < t2)
    cost = t2 * float(r.size - near.size)
    lb_near = lb[near]
    cost += float(np.sum(lb_near))
    if cost >= bound:
        return math.inf
    start, size = 0, _COST_BLOCK
    while start < near.size:
        block = near[start:start + size]
        _, d = _closest(local[block] * axes, axes, want_points=False)
        cost += float(np.sum(np.minimum(d * d, t2)) - np.sum(lb_near[start:start + size]))
        start += size
        size *= 2
        if cost >= bound:
            return math.inf
    return cost


def _refit_inliers(
    points: NDArray, ell: Ellipsoid, cost: float, k: float, t2: float, params: MsacParams,
    residuals: NDArray | None = None,
) -> tuple[Ellipsoid, float, float, NDArray]:
    """Direct refits on the consensus set while they do not raise the MSAC cost over ``points``.

    Returns the ellipsoid, its cost, its ``k`` and its residuals on ``points``.
    """
    if residuals is None:
        residuals = orthogonal_distance(points, ell)
    inliers = residuals**2 < t2
    for _ in range(params.refit_rounds):
        if np.count_nonzero(inliers) < MIN_POINTS:
            break
        refit, _, k_refit = _direct(points[inliers], params.direct)
        if isinstance(refit, str):
            break
        r_refit = orthogonal_distance(points, refit)
        cost_refit = float(np.sum(np.minimum(r_refit**2, t2)))
        if cost_refit > cost:
            break
        ell, cost, k, residuals = refit, cost_refit, k_refit, r_refit
        refit_inliers = residuals**2 < t2
        if np.array_equal(refit_inliers, inliers):
            break
        inliers = refit_inliers
    return ell, cost, k, residuals


def fit_msac(
    points: ArrayLike,
    params: MsacParams = MsacParams(),  # noqa: B008 - frozen, immutable default
    *,
    rng: np.random.Generator | int,
) -> EllipsoidFit | FitFailure:
    """Robust ellipsoid by MSAC over direct fits of minimal samples (6.2.4, steps 1-7).

    Each of ``params.iterations`` times: draw ``sample_size`` distinct points (step 1), fit them
    with :func:`fit_direct` (step 2; degenerate samples are skipped), move all points into the
    ellipsoid's frame (step 3), take their Eberly distances ``e_i`` (step 4), and score the sample
    with the MSAC cost ``sum_i min(e_i^2, T)`` (steps 5-6; Torr & Zisserman 2000, Eq. 6.21),
    keeping the lowest (step 7: a fixed number of iterations).

    Speed, without changing the result: the distances of all points are computed at once per
    sample, only for points that may be inliers (a cheap lower bound on the distance,
    ``|r - 1| e_min`` for scaled radius ``r``, prices the others at ``T``), and a sample is dropped
    as soon as its cost, accumulated block by block over the points in a fixed random order on
    top of that lower bound, reaches the best so far; this picks exactly the sample a full
    evaluation would. Then ``params.refit_rounds`` rounds of direct refits on the consensus set
    (``e_i^2 < T``), each kept only if it does not cost more.

    Parameters
    ----------
    points : (N, 3) float ndarray
        Metres, N >= 10, finite.
    params : MsacParams
    rng : numpy.random.Generator or int
        Source of the samples; the same seed gives the same result.

    Returns
    -------
    EllipsoidFit or FitFailure
        The fit carries the residuals of all points, the inlier mask of the returned ellipsoid,
        ``rms_m`` over the inliers and the MSAC cost. A failure when every sample was degenerate
        or the best ellipsoid has fewer than 10 inliers.

    Raises
    ------
    ValidationError
        For malformed ``points``, ``params`` or ``rng``.

    References
    ----------
    Dissertation 6.2.4, "Robust Parametric Shape Fitting", Eqs. 6.18-6.21.
    """
    p = points_array(points)
    if not isinstance(params, MsacParams):
        raise ValidationError(f"params: expected MsacParams, got {type(params).__name__}")
    gen = generator(rng)
    n = p.shape[0]
    if n < params.sample_size:
        raise ValidationError(f"points: expected at least sample_size={params.sample_size} "
                              f"points, got {n}")
    t2 = float(params.threshold_m) ** 2
    scored = p[gen.permutation(n)[:params.max_scored_points]]
    best: Ellipsoid | None = None
    best_cost = math.inf
    best_k = math.nan
    skipped = 0
    for _ in range(params.iterations):
        sample = p[gen.choice(n, size=params.sample_size, replace=False)]
        ell, _, k = _direct(sample, params.direct)
        if isinstance(ell, str):
            skipped += 1
            continue
        cost = _msac_cost(scored, ell, t2, best_cost)
        if cost < best_cost:
            best, best_cost, best_k = ell, cost, k
    if best is None:
        return FitFailure(FitMethod.MSAC, f"all {params.iterations} samples were degenerate", n)
    residuals = orthogonal_distance(p, best)
    cost_all = float(np.sum(np.minimum(residuals**2, t2)))
    best, cost_all, best_k, residuals = _refit_inliers(p, best, cost_all, best_k, t2, params,
                                                       residuals)
    inliers = residuals**2 < t2
    count = int(np.count_nonzero(inliers))
    if count < MIN_POINTS:
        return FitFailure(FitMethod.MSAC, f"the best ellipsoid has only {count} points within "
                          f"{params.threshold_m} m (need {MIN_POINTS})", n)
    return EllipsoidFit(best, FitMethod.MSAC, residuals,
                        float(np.sqrt(np.mean(residuals[inliers] ** 2))), inliers,
                        params.iterations, best_k, cost_all, skipped)


def fit_ellipsoid(
    points: ArrayLike,
    method: FitMethod | str = FitMethod.DIRECT,
    *,
    params: DirectFitParams | MsacParams | None = None,
    rng: np.random.Generator | int | None = None,
) -> EllipsoidFit | FitFailure:
    """Fit an ellipsoid with one of the estimators of 6.2.4.

    Parameters
    ----------
    points : (N, 3) float ndarray
        Metres.
    method : FitMethod or {'direct', 'msac'}
    params : DirectFitParams or MsacParams, optional
        Of the chosen method; its defaults when omitted.
    rng : numpy.random.Generator or int, optional
        Required by ``'msac'``.

    Returns
    -------
    EllipsoidFit or FitFailure
    """
    m = coerce_enum("fit_ellipsoid.method", method, FitMethod)
    if m is FitMethod.DIRECT:
        # a MsacParams here is rejected by fit_direct's own check, with its message
        return fit_direct(points, DirectFitParams() if params is None
                          else params)  # type: ignore[arg-type]
    if rng is None:
        raise ValidationError("rng: the 'msac' fit needs a numpy.random.Generator or a seed")
    # likewise a DirectFitParams is rejected by fit_msac's own check
    return fit_msac(points, MsacParams() if params is None else params,  # type: ignore[arg-type]
                    rng=rng)
