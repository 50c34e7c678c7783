"""The failure record every estimator returns in place of a result (``STYLE.md`` point 7).

An estimator that cannot produce an estimate from its data (coplanar points, every sample
degenerate, no ray meeting the initial ellipsoid, no valid correspondence between two frames)
returns a :class:`FitFailure` instead of its result type, in the manner of scikit-image's
``FailedEstimation``: a frozen record that is falsy and says why, so callers write
``if not fit: ...`` and report ``fit.reason``. Malformed input (wrong shapes, types, ranges) is
not a failure of the estimate; it raises :class:`~algorithms.errors.ValidationError`.
:class:`~algorithms.errors.EstimationFailure` remains for the few helpers that are not
estimators and whose result has no room for a failure record (choosing the key-frames of a fruit,
the mean depth of no points); each documents why it raises.

Examples
--------
>>> failure = FitFailure("direct", "the points are coplanar", 12)
>>> bool(failure), failure.reason
(False, 'the points are coplanar')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["FitFailure"]


@dataclass(frozen=True)
class FitFailure:
    """No estimate could be computed; falsy.

    Attributes
    ----------
    method : str
        The estimator that failed: an ellipsoid :class:`~algorithms.reconstruction.ellipsoid.
        FitMethod` value, ``"sift_differences"``, or the odometry engine (``"dvo"``,
        ``"open3d-<method>"``).
    reason : str
        Why, for a person.
    points : int
        Size of the data the estimator had: input points (ellipsoid fits), usable fruit pixels
        (SIFT differences), source points with valid depth (odometry).
    """

    method: str
    reason: str
    points: int = 0

    def __bool__(self) -> Literal[False]:
        return False
