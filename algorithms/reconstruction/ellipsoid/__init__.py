"""Ellipsoid models of fruit from 3D points (dissertation 6.2.4, "Parametric Fruit Modeling").

Three pieces, as the chapter chains them:

* :func:`fit_direct` -- Li & Griffiths' (2004) direct least-squares ellipsoid-specific fit of
  the general quadric ``p^T Q p = 0`` (Eq. 6.17), the basic estimator of the chapter;
* :func:`orthogonal_distance` / :func:`closest_points_on_ellipsoid` -- the orthogonal
  point-to-surface distance of Eberly (2008/2013), vectorised over all points;
* :func:`fit_msac` -- the robust estimator of 6.2.4: random minimal samples of 10 points, the
  direct fit of each, Eberly distances of every point, and Torr & Zisserman's (2000) MSAC cost
  (Eq. 6.21), for a fixed number of iterations (steps 1-7 of the chapter), then direct refits on
  the consensus set (``MsacParams.refit_rounds``).

The package, in the order of the chain:

* :mod:`~algorithms.reconstruction.ellipsoid.params` -- :class:`FitMethod`,
  :class:`DirectFitParams`, :class:`MsacParams`, the result :class:`EllipsoidFit` and the input
  checks the fits share;
* :mod:`~algorithms.reconstruction.ellipsoid.eberly` -- orthogonal distances
  (:func:`orthogonal_distance`, :func:`closest_points_on_ellipsoid`);
* :mod:`~algorithms.reconstruction.ellipsoid.direct` -- Li & Griffiths' fit
  (:func:`fit_direct`);
* :mod:`~algorithms.reconstruction.ellipsoid.msac` -- MSAC (:func:`fit_msac`,
  :func:`msac_iterations`) and :func:`fit_ellipsoid`, which runs either by method.

Every fitting function returns an :class:`EllipsoidFit` or a falsy
:class:`~algorithms.results.FitFailure` that says why (coplanar points, no ellipsoid, every sample
degenerate); only malformed input raises :class:`~algorithms.errors.ValidationError`. Points are
(N, 3) arrays in metres in any frame; the fitted :class:`~algorithms.types.Ellipsoid` is in the
same frame.

References
----------
Li, Q. & Griffiths, J. G. (2004). Least squares ellipsoid specific fitting. Geometric Modeling and
Processing, 335-340.
Eberly, D. (2008, rev. 2013). Distance from a point to an ellipse, an ellipsoid, or a
hyperellipsoid. Geometric Tools.
Torr, P. H. S. & Zisserman, A. (2000). MLESAC: a new robust estimator with application to
estimating image geometry. CVIU 78, 138-156.
Zuliani, M. (2008). RANSAC for dummies (and the RANSAC toolbox for Matlab).
Chum, O., Matas, J. & Kittler, J. (2003). Locally optimized RANSAC. DAGM.
Hunyadi, L. (2011-2013). quadfit (Matlab): ``ellipsoidfit_simple`` / ``ellipsoidfit_iterative``,
an implementation of Li & Griffiths with the search on k.
Khoshelham, K. & Elberink, S. O. (2012). Accuracy and resolution of Kinect depth data for indoor
mapping applications. Sensors 12, 1437-1454.
More, J. J. & Sorensen, D. C. (1983). Computing a trust region step. SIAM J. Sci. Stat. Comput. 4,
553-572 (the reciprocal secular function used to speed up Eberly's root finding).
"""

from __future__ import annotations

from algorithms.reconstruction.ellipsoid.direct import fit_direct
from algorithms.reconstruction.ellipsoid.eberly import (
    closest_points_on_ellipsoid,
    ellipsoid_frame_points,
    orthogonal_distance,
)
from algorithms.reconstruction.ellipsoid.msac import fit_ellipsoid, fit_msac, msac_iterations
from algorithms.reconstruction.ellipsoid.params import (
    MIN_POINTS,
    DirectFitParams,
    EllipsoidFit,
    FitMethod,
    MsacParams,
    generator,
    points_array,
)

__all__ = [
    "MIN_POINTS",
    "DirectFitParams",
    "EllipsoidFit",
    "FitMethod",
    "MsacParams",
    "closest_points_on_ellipsoid",
    "ellipsoid_frame_points",
    "fit_direct",
    "fit_ellipsoid",
    "fit_msac",
    "generator",
    "msac_iterations",
    "orthogonal_distance",
    "points_array",
]
