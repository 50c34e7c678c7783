"""Parameters, the fit record and the input checks of the ellipsoid estimators (6.2.4).

:class:`FitMethod` names the estimators, :class:`DirectFitParams` and :class:`MsacParams` hold
their settings, :class:`EllipsoidFit` is what a successful fit returns, and
:func:`points_array` / :func:`generator` validate the inputs every fit shares.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.errors import ValidationError
from algorithms.types import Ellipsoid

__all__ = ["MIN_POINTS", "DirectFitParams", "EllipsoidFit", "FitMethod", "MsacParams",
           "generator", "points_array"]

#: fewest points a fit accepts: the general quadric has 10 coefficients (9 up to scale), and the
#: chapter's minimal sample is 10 points (6.2.4, step 1)
MIN_POINTS = 10
#: Li & Griffiths' k for which ``kJ - I^2 > 0`` guarantees an ellipsoid
_K_GUARANTEED = 4.0


class FitMethod(enum.StrEnum):
    """The ellipsoid estimators of 6.2.4 (the LM "SIFT differences" fit lives elsewhere)."""

    DIRECT = "direct"
    MSAC = "msac"


@dataclass(frozen=True, kw_only=True)
class DirectFitParams:
    """Li & Griffiths' direct ellipsoid-specific least squares (dissertation 6.2.4).

    Attributes
    ----------
    k_max : float
        First ``k`` of the search on the constraint ``kJ - I^2 = 1`` (Li & Griffiths 2004).
        ``k = 4`` always gives an ellipsoid but only reaches ellipsoids whose shortest semi-axis
        is at least half the longest (prolate spheroids such as fruit A of Table 6.1 are reached
        for any ratio; flattened ones such as 3 x 2 x 1 are not); a larger ``k`` reaches more
        elongated ones but no longer guarantees an ellipsoid, and Li & Griffiths look for the
        largest ``k`` whose fit still is one. The search halves ``k`` from ``k_max`` until the
        fit is an ellipsoid (at worst at ``k = 4``) and then narrows the bracket between that
        ``k`` and the last failing one (twice it) to the largest ``k`` giving an ellipsoid, by
        multisection (a bisection that tests 15 interior values per round in one batched
        eigen-solve).
        ``2**20`` is the start of Hunyadi's implementation of the paper (quadfit,
        ``ellipsoidfit_iterative``); ``k_max = 4`` is the plain ``k = 4`` fit.
    k_rel_tol : float
        The search stops when the bracket on ``k`` is narrower than this fraction of ``k``
        (Hunyadi uses an absolute 1e-3; relative keeps the number of steps bounded for large k).
    """

    k_max: float = 2.0**20
    k_rel_tol: float = 1e-3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k_max) and self.k_max >= _K_GUARANTEED):
            raise ValidationError(f"DirectFitParams.k_max: expected a finite number >= 4 "
                                  f"(Li & Griffiths' guaranteed k), got {self.k_max!r}")
        if not (0.0 < self.k_rel_tol < 1.0):
            raise ValidationError(f"DirectFitParams.k_rel_tol: expected a fraction in (0, 1), "
                                  f"got {self.k_rel_tol!r}")


@dataclass(frozen=True, kw_only=True)
class MsacParams:
    """MSAC ellipsoid estimation (dissertation 6.2.4, steps 1-7; Eq. 6.21).

    Attributes
    ----------
    iterations : int
        Samples drawn; the chapter stops "after a fixed number of iterations" (as Zuliani's
        toolbox with a fixed budget). 500 minimal samples of 10 points contain at least one
        outlier-free sample with 99 % probability when at least 63 % of the points are inliers
        (:func:`msac_iterations`), i.e. up to about 35 % outliers left after the k-means cleanup;
        beyond that more iterations are needed (``msac_iterations(0.5)`` is 4714).
    threshold_m : float
        Distance threshold on the orthogonal point-to-surface distance ``e``; the ``T`` of Eqs.
        6.20-6.21 is its square (the equations threshold ``e^2``). 5 mm is 2.5 sigma of a 2 mm
        depth noise, the few millimetres of a structured-light sensor such as the chapter's
        PrimeSense Carmine 1.09 (6.3.1) at about 1 m (Kinect-type random depth error grows with
        the square of the range, to about 4 cm at 5 m; Khoshelham & Elberink 2012); it keeps
        about 99 % of true surface points and is under a tenth of fruit A's minor semi-axis
        (5.1 cm, Table 6.1).
    sample_size : int
        Points per random sample (6.2.4, step 1: 10, the quadric's coefficient count).
    refit_rounds : int
        After the loop, refit the direct fit on the consensus set of the best model, keep the
        refit if its MSAC cost over all points is not larger, and repeat with its consensus set,
        at most this many times or until the set stops changing. One round is the final
        re-estimation on all inliers of Zuliani's toolbox; repeating it is the inner loop of
        locally optimised RANSAC (Chum, Matas & Kittler 2003): a 10-point sample fits the noise
        of its points, and its consensus set misses good points on the far side of the fruit,
        which the next refit recovers (one synthetic fruit A, 20k points, 30 % outliers: volume
        error 8.8 % after the sample, 2.4 % after one refit, 0.6 % after the rounds). 0 is the
        chapter's step list, which ends at the best sample.
    max_scored_points : int or None
        Score each sample on a fixed random subset of at most this many points instead of all of
        them (the consensus set, the refit and the residuals always use all points). ``None``, the
        chapter's procedure, scores on all points; the cost is exact and samples are dropped
        early (see :func:`fit_msac`), so this only matters for very dense clouds.
    direct : DirectFitParams
        Parameters of the direct fit of each sample and of the refit.
    """

    iterations: int = 500
    threshold_m: float = 0.005
    sample_size: int = 10
    refit_rounds: int = 5
    max_scored_points: int | None = None
    direct: DirectFitParams = field(default_factory=DirectFitParams)

    def __post_init__(self) -> None:
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, int | np.integer) \
                or self.iterations < 1:
            raise ValidationError(f"MsacParams.iterations: expected a positive integer, got "
                                  f"{self.iterations!r}")
        if not (isinstance(self.threshold_m, int | float) and math.isfinite(self.threshold_m)
                and self.threshold_m > 0):
            raise ValidationError(f"MsacParams.threshold_m: expected a positive distance in "
                                  f"metres, got {self.threshold_m!r}")
        if isinstance(self.refit_rounds, bool) or not isinstance(self.refit_rounds, int) \
                or self.refit_rounds < 0:
            raise ValidationError(f"MsacParams.refit_rounds: expected a non-negative integer, got "
                                  f"{self.refit_rounds!r}")
        if isinstance(self.sample_size, bool) or not isinstance(self.sample_size, int) \
                or self.sample_size < MIN_POINTS:
            raise ValidationError(f"MsacParams.sample_size: expected an integer >= {MIN_POINTS} "
                                  f"(coefficients of the quadric), got {self.sample_size!r}")
        if self.max_scored_points is not None and (
                isinstance(self.max_scored_points, bool)
                or not isinstance(self.max_scored_points, int)
                or self.max_scored_points < MIN_POINTS):
            raise ValidationError(f"MsacParams.max_scored_points: expected None or an integer >= "
                                  f"{MIN_POINTS}, got {self.max_scored_points!r}")
        if not isinstance(self.direct, DirectFitParams):
            raise ValidationError(f"MsacParams.direct: expected DirectFitParams, got "
                                  f"{type(self.direct).__name__}")


@dataclass(frozen=True, eq=False)
class EllipsoidFit:
    """A fitted ellipsoid and how well it explains the points.

    Attributes
    ----------
    ellipsoid : Ellipsoid
        In the frame of the input points; semi-axes sorted longest first.
    method : str
        A :class:`FitMethod` value (or the name of another estimator).
    residuals_m : (N,) float ndarray
        Unsigned orthogonal distance of every input point to the surface, metres.
    rms_m : float
        Root mean square of ``residuals_m`` over the inliers (all points when ``inliers`` is
        ``None``).
    inliers : (N,) bool ndarray or None
        Consensus set of the returned ellipsoid (``residual < threshold``); ``None`` for
        non-robust fits.
    iterations : int
        Direct fit: eigenproblems solved in the search on ``k``; MSAC: samples drawn.
    constraint_k : float or None
        The ``k`` of ``kJ - I^2 = 1`` of the final direct fit.
    cost_m2 : float or None
        MSAC cost (Eq. 6.21) of the returned ellipsoid over all points, square metres.
    skipped_samples : int
        MSAC samples whose direct fit failed (degenerate), skipped.
    """

    ellipsoid: Ellipsoid
    method: str
    residuals_m: NDArray[np.float64]
    rms_m: float
    inliers: NDArray[np.bool_] | None = None
    iterations: int = 1
    constraint_k: float | None = None
    cost_m2: float | None = None
    skipped_samples: int = 0

    def __bool__(self) -> Literal[True]:
        return True

    @property
    def axes_m(self) -> NDArray[np.float64]:
        """Semi-axes (major, minor 1, minor 2) in metres, as the rows of Table 6.1."""
        return self.ellipsoid.semi_axes

    @property
    def volume_m3(self) -> float:
        """Volume ``4/3 pi a b c``, cubic metres."""
        return self.ellipsoid.volume_m3

    @property
    def axis_ratio(self) -> float:
        """Major semi-axis over the mean of the two minor ones (Table 6.1's "Major/Minor")."""
        a = self.ellipsoid.semi_axes
        return float(a[0] / (0.5 * (a[1] + a[2])))

    @property
    def inlier_count(self) -> int:
        """Number of inliers (all points when ``inliers`` is ``None``)."""
        return int(self.residuals_m.size if self.inliers is None else np.count_nonzero(
            self.inliers))


def points_array(points: ArrayLike, name: str = "points", min_points: int = MIN_POINTS) -> NDArray:
    """``points`` as a finite (N, 3) float64 array of >= ``min_points`` rows, or an error."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name}: expected an (N, 3) array of metres, got "
                              f"{type(points).__name__} ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValidationError(f"{name}: expected shape (N, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise ValidationError(f"{name}: contains NaN or infinite values (first at row {bad})")
    if arr.shape[0] < min_points:
        raise ValidationError(f"{name}: expected at least {min_points} points, got "
                              f"{arr.shape[0]}")
    return arr


def generator(rng: Any, name: str = "rng") -> np.random.Generator:
    """A numpy Generator from a Generator or an integer seed (ValidationError otherwise)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise ValidationError(f"{name}: expected a numpy.random.Generator or an integer seed, got "
                          f"{type(rng).__name__}")
