"""One pair's odometry estimate, shared by both engines, and the entropy of its covariance.

:class:`OdometryResult` holds ``target_from_source`` (it maps points of the source camera frame
into the target camera frame, Open3D's convention) and its covariance, left perturbation
``[omega, v]``; :func:`gaussian_entropy` is the keyframe criterion's entropy of that covariance
(Kerl et al. IROS 2013).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError

__all__ = ["OdometryResult", "gaussian_entropy"]

#: Differential entropy of a 6-D Gaussian: 0.5 ln det(2 pi e Sigma) = this + 0.5 ln det Sigma.
_ENTROPY_CONST_6D = 3.0 * math.log(2.0 * math.pi * math.e)


@dataclass(frozen=True, eq=False)
class OdometryResult:
    """One pair's motion estimate (either engine).

    Attributes
    ----------
    target_from_source : (4, 4) float64 ndarray
        Maps points in the source camera frame into the target camera frame (Open3D's
        convention); ``P_target^-1 P_source`` for camera-to-world poses.
    covariance : (6, 6) float64 ndarray
        Covariance of the estimate, left perturbation ``[omega (rad), v (m)]``. DVO: inverse of
        the Gauss-Newton matrix ``sum w J^T Sigma_r^-1 J`` at the solution. Open3D: inverse of
        its information matrix times ``point_noise_m^2``.
    iterations : int
        Gauss-Newton iterations over all levels (Open3D: the configured budget; it does not
        report its count).
    residual_rms : float
        DVO: RMS of the photometric residual ``r_I`` (intensity in [0, 1]) over the valid
        correspondences at the solution (NaN without the photometric term); Open3D tensor: its
        ``inlier_rmse``; NaN where the engine reports none (Open3D legacy).
    valid_fraction : float
        Share of the source points (selected pixels with valid depth at the finest level) that
        gave a valid correspondence at the solution; Open3D: correspondences over the source's
        valid depth pixels.
    converged : bool
        DVO: the finest level stopped on the increment or likelihood criterion, not on the
        iteration limit. Open3D: its success flag.
    reason : str
        How the finest level stopped (``"increment below precision"``, ``"likelihood
        increased"``, ``"iteration limit"``, ``"too few constraints"``), or the engine's note.
    depth_residual_rms_m : float
        DVO with the depth term: RMS of ``r_Z`` in metres; with the point-to-plane term but
        no depth term, of ``r_P``; NaN otherwise.
    residual_scale : (d, d) float64 ndarray or None
        DVO's final scale matrix ``Sigma_r``, in the order of ``DvoResiduals.channels``.
    engine : str
        ``"dvo"`` or ``"open3d-<method>"``.
    """

    target_from_source: NDArray[np.float64]
    covariance: NDArray[np.float64]
    iterations: int
    residual_rms: float
    valid_fraction: float
    converged: bool
    reason: str = ""
    depth_residual_rms_m: float = math.nan
    residual_scale: NDArray[np.float64] | None = None
    engine: str = "dvo"

    @property
    def information(self) -> NDArray[np.float64]:
        """Inverse of :attr:`covariance`."""
        return np.asarray(np.linalg.inv(self.covariance), dtype=np.float64)

    @property
    def entropy(self) -> float:
        """Differential entropy ``0.5 ln det(2 pi e Sigma)`` of the estimate, nats."""
        return gaussian_entropy(self.covariance)


def gaussian_entropy(covariance: NDArray[np.float64]) -> float:
    """Differential entropy ``0.5 ln det(2 pi e Sigma)`` of a 6-D Gaussian, in nats.

    Parameters
    ----------
    covariance : (6, 6) float ndarray
        Symmetric positive definite.

    Returns
    -------
    float
        ``inf`` when the covariance is not positive definite.

    References
    ----------
    Kerl et al. IROS 2013, keyframe selection by the entropy ratio.
    """
    c = np.asarray(covariance, dtype=np.float64)
    if c.shape != (6, 6):
        raise ValidationError(f"covariance: expected shape (6, 6), got {c.shape}")
    sign, logdet = np.linalg.slogdet(0.5 * (c + c.T))
    if sign <= 0 or not math.isfinite(logdet):
        return math.inf
    return _ENTROPY_CONST_6D + 0.5 * float(logdet)
