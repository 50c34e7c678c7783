"""Absolute and relative trajectory errors (ATE, RPE) of an estimated camera path.

The two measures of the TUM RGB-D benchmark (Sturm et al. 2012), computed as ``evo_ape --align``
and ``evo_rpe`` compute them (Grupp, evo), in plain numpy:

- **Association.** Estimate and truth meet by time stamp, never by index
  (:func:`algorithms.timing.associate`: nearest stamps within ``max_diff_s``, each used once).
- **ATE.** The estimated positions are aligned onto the true ones by the rigid (SE(3), no
  scale) transform that minimises the squared position differences (Umeyama 1991,
  :func:`umeyama_alignment`); the ATE of a pose is the distance left between the two positions.
- **RPE.** For pose pairs ``delta_frames`` apart, ``E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`` compares
  the true relative motion ``Q_i^-1 Q_j`` with the estimated one; the translation error is
  ``|t(E)|`` (metres), the rotation error the angle of ``R(E)`` (degrees). The pairs are
  ``(0, d), (d, 2d), ...`` (evo's default, consecutive pairs without overlap). No alignment is
  needed: a rigid transform of either path leaves relative motions unchanged.

Statistics are evo's: RMSE ``sqrt(mean(e^2))``, mean and maximum. The differences from evo are
deliberate and small: the association is one-to-one (evo may give two estimate poses the same
truth pose); positions that are all collinear still give an ATE (the alignment's rotation about
the line is then not unique, but no error depends on it; evo refuses such input); angles near
zero are read with ``atan2`` rather than ``arccos``, so they keep their digits.

References
----------
J. Sturm, N. Engelhard, F. Endres, W. Burgard, D. Cremers, "A benchmark for the evaluation of
RGB-D SLAM systems", IROS 2012. S. Umeyama, "Least-squares estimation of transformation
parameters between two point patterns", IEEE PAMI 13(4), 1991 (Eqs. 34-43). M. Grupp, evo
(``evo/core/metrics.py``, ``evo/core/geometry.py``). Dissertation 6.4 (the trajectory errors of
the RGB-D experiments).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import check_array
from algorithms.errors import ValidationError
from algorithms.geometry import matrix_from_quaternion_wxyz, rotvec_from_matrix
from algorithms.timing import associate
from algorithms.types import Trajectory

__all__ = [
    "MIN_PAIRS",
    "TrajectoryErrors",
    "absolute_trajectory_errors",
    "end_drift_m",
    "relative_pose_errors",
    "rmse",
    "trajectory_errors",
    "transforms_from_trajectory",
    "umeyama_alignment",
]

#: Fewest associated poses for the errors: three non-collinear points fix a rigid alignment.
MIN_PAIRS = 3


@dataclass(frozen=True, slots=True)
class TrajectoryErrors:
    """ATE and RPE of an estimate against the truth (module docstring).

    Attributes
    ----------
    pairs : int
        Associated poses.
    ate_rmse_m, ate_mean_m, ate_max_m : float
        Statistics of :attr:`ate_m`.
    rpe_trans_rmse_m, rpe_rot_rmse_deg : float
        RMSE of :attr:`rpe_trans_m` and :attr:`rpe_rot_deg`.
    rpe_delta_frames : int
        Index distance of the RPE pairs.
    ate_m : (pairs,) float64 ndarray
        Position error of each associated pose after alignment, metres.
    rpe_trans_m, rpe_rot_deg : (K,) float64 ndarrays
        Translation (metres) and rotation (degrees) error of each RPE pair.
    """

    pairs: int
    ate_rmse_m: float
    ate_mean_m: float
    ate_max_m: float
    rpe_trans_rmse_m: float
    rpe_rot_rmse_deg: float
    rpe_delta_frames: int
    ate_m: NDArray[np.float64]
    rpe_trans_m: NDArray[np.float64]
    rpe_rot_deg: NDArray[np.float64]

    def summary(self) -> dict[str, float | int]:
        """The scalar fields, as written to ``metrics.json``."""
        return {"pairs": self.pairs, "ate_rmse_m": self.ate_rmse_m,
                "ate_mean_m": self.ate_mean_m, "ate_max_m": self.ate_max_m,
                "rpe_trans_rmse_m": self.rpe_trans_rmse_m,
                "rpe_rot_rmse_deg": self.rpe_rot_rmse_deg,
                "rpe_delta_frames": self.rpe_delta_frames}


def rmse(errors: ArrayLike) -> float:
    """Root mean square ``sqrt(mean(e^2))`` of a non-empty error vector."""
    e = np.asarray(errors, dtype=np.float64)
    return math.sqrt(float(np.mean(np.power(e, 2))))


def umeyama_alignment(source_m: ArrayLike, target_m: ArrayLike, *, with_scale: bool = False
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Least-squares similarity ``target ~ scale * rotation @ source + translation_m``.

    Parameters
    ----------
    source_m, target_m : (N, 3) array_like
        Corresponding points, metres (the estimated and the true positions).
    with_scale : bool
        Estimate the scale too (Sim(3), for a monocular estimate); otherwise it is 1 (SE(3)).

    Returns
    -------
    rotation : (3, 3) float64 ndarray
        A proper rotation, ``target_from_source``.
    translation_m : (3,) float64 ndarray
    scale : float

    Raises
    ------
    ValidationError
        Shapes differ, N is 0, or the values are not finite.

    Notes
    -----
    Umeyama's Eqs. 34-43: with the centred point sets, ``U D V^T = svd(cov)`` for
    ``cov = (1/N) sum (y_i - mu_y)(x_i - mu_x)^T``, ``R = U S V^T`` where ``S = diag(1, 1, -1)``
    if ``det(U) det(V) < 0`` (else the identity), ``c = trace(D S) / sigma_x^2`` and
    ``t = mu_y - c R mu_x``. When the points are collinear (or coincide) the rotation about
    their line is not unique; the residuals are.

    Examples
    --------
    >>> x = np.array([[0.0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]])
    >>> r, t, s = umeyama_alignment(x, x + [1.0, 2.0, 3.0])
    >>> np.allclose(r, np.eye(3)), t.round(12).tolist(), s
    (True, [1.0, 2.0, 3.0], 1.0)
    """
    x = check_array("source_m", source_m, (None, 3))
    y = check_array("target_m", target_m, (x.shape[0], 3))
    if x.shape[0] == 0:
        raise ValidationError("umeyama_alignment: expected at least one point pair, got none")
    mean_x, mean_y = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mean_x, y - mean_y
    cov = yc.T @ xc / x.shape[0]
    u, d, vt = np.linalg.svd(cov)
    s = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0.0:
        s[2] = -1.0  # a reflection would fit better; keep a right-handed frame (Eq. 43)
    rotation = (u * s) @ vt
    scale = 1.0
    if with_scale:
        var_x = float(np.sum(xc * xc)) / x.shape[0]
        scale = float(np.sum(d * s)) / var_x if var_x > 0 else 1.0
    translation = mean_y - scale * (rotation @ mean_x)
    return rotation, translation, scale


def absolute_trajectory_errors(truth_m: ArrayLike, estimate_m: ArrayLike, *,
                               with_scale: bool = False) -> NDArray[np.float64]:
    """Distance of each estimated position to the true one after Umeyama alignment.

    Parameters
    ----------
    truth_m, estimate_m : (N, 3) array_like
        Associated true and estimated positions, metres, in their own world frames.
    with_scale : bool
        Align with a similarity (scale too) rather than a rigid transform.

    Returns
    -------
    (N,) float64 ndarray
        ``|R p_i + t - q_i|`` (times the scale on ``p_i`` if ``with_scale``), metres.
    """
    q = check_array("truth_m", truth_m, (None, 3))
    p = check_array("estimate_m", estimate_m, (q.shape[0], 3))
    rotation, translation, scale = umeyama_alignment(p, q, with_scale=with_scale)
    aligned = scale * (p @ rotation.T) + translation
    return np.linalg.norm(aligned - q, axis=1)


def relative_pose_errors(world_from_truth: ArrayLike, world_from_estimate: ArrayLike, *,
                         delta_frames: int = 1
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Translation and rotation errors of the relative motions over ``delta_frames``.

    Parameters
    ----------
    world_from_truth, world_from_estimate : (N, 4, 4) array_like
        Associated true and estimated poses (body to world), in their own world frames.
    delta_frames : int
        Index distance of the compared poses; the pairs are ``(0, d), (d, 2d), ...``.

    Returns
    -------
    trans_m : (K,) float64 ndarray
        ``|t(E_k)|``, metres, ``K = (N - 1) // d``.
    rot_rad : (K,) float64 ndarray
        Rotation angle of ``R(E_k)`` in ``[0, pi]``, radians.

    Raises
    ------
    ValidationError
        Shapes differ or ``delta_frames`` is not a positive integer.
    """
    q = check_array("world_from_truth", world_from_truth, (None, 4, 4))
    p = check_array("world_from_estimate", world_from_estimate, (q.shape[0], 4, 4))
    if isinstance(delta_frames, bool) or int(delta_frames) != delta_frames or delta_frames < 1:
        raise ValidationError(f"delta_frames: expected a positive integer, got {delta_frames!r}")
    ids = np.arange(0, q.shape[0], int(delta_frames))
    i, j = ids[:-1], ids[1:]
    truth_rel = _inverse(q[i]) @ q[j]
    estimate_rel = _inverse(p[i]) @ p[j]
    error = _inverse(truth_rel) @ estimate_rel
    trans = np.linalg.norm(error[:, :3, 3], axis=1)
    if error.shape[0] == 0:
        return trans, np.zeros(0)
    rot = np.linalg.norm(rotvec_from_matrix(error[:, :3, :3]), axis=1)
    return trans, rot


def transforms_from_trajectory(trajectory: Trajectory) -> NDArray[np.float64]:
    """The poses of ``trajectory`` as (N, 4, 4) homogeneous ``world_from_body`` matrices."""
    n = len(trajectory)
    out = np.tile(np.eye(4), (n, 1, 1))
    for k in range(n):
        out[k, :3, :3] = matrix_from_quaternion_wxyz(trajectory.orientations_wxyz[k])
    out[:, :3, 3] = trajectory.positions_m
    return out


def end_drift_m(estimate: Trajectory, truth: Trajectory) -> float:
    """Distance between the estimate's last position and the truth at that time (unaligned).

    With both trajectories started at the same pose, the drift accumulated over the sequence;
    ``truth`` is interpolated at the estimate's last time stamp.
    """
    end = truth.interpolate(float(estimate.t_s[-1])).translation
    return float(np.linalg.norm(estimate.positions_m[-1] - end))


def trajectory_errors(estimate: Trajectory, truth: Trajectory, *, max_diff_s: float = 0.02,
                      delta_frames: int = 1) -> TrajectoryErrors:
    """ATE (SE(3) alignment) and RPE of ``estimate`` against ``truth`` (module docstring).

    Parameters
    ----------
    estimate, truth : Trajectory
        Time-stamped ``world_from_camera`` poses, each in its own world frame, on one clock.
    max_diff_s : float
        Largest time difference of an associated pair, seconds (evo's ``--t_max_diff``; 0.02 s
        is the TUM benchmark's choice).
    delta_frames : int
        Index distance of the RPE pairs.

    Returns
    -------
    TrajectoryErrors

    Raises
    ------
    ValidationError
        If no time stamps of the two trajectories lie within ``max_diff_s`` of each other (the
        message names both streams, their spans and the tolerance), or fewer than
        :data:`MIN_PAIRS` associate.

    Examples
    --------
    >>> t = np.arange(4) * 0.1
    >>> p = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 1]])
    >>> q = np.tile([1.0, 0, 0, 0], (4, 1))
    >>> e = trajectory_errors(Trajectory(t, p + 5.0, q), Trajectory(t, p, q))
    >>> e.pairs, round(e.ate_rmse_m, 12), round(e.rpe_trans_rmse_m, 12)
    (4, 0.0, 0.0)
    """
    pairs = associate(estimate.t_s, truth.t_s, max_diff_s, names=("estimate", "ground truth"))
    n = int(pairs.shape[0])
    if n < MIN_PAIRS:
        raise ValidationError(f"trajectory errors: only {n} poses of the estimate match the "
                              f"ground truth within {max_diff_s} s (need {MIN_PAIRS})")
    world_from_est = transforms_from_trajectory(estimate)[pairs[:, 0]]
    world_from_truth = transforms_from_trajectory(truth)[pairs[:, 1]]
    ate = absolute_trajectory_errors(world_from_truth[:, :3, 3], world_from_est[:, :3, 3])
    trans, rot_rad = relative_pose_errors(world_from_truth, world_from_est,
                                          delta_frames=delta_frames)
    if trans.size == 0:
        raise ValidationError(f"trajectory errors: {n} associated poses give no pair "
                              f"{delta_frames} frames apart")
    rot_deg = np.rad2deg(rot_rad)
    for a in (ate, trans, rot_deg):
        a.flags.writeable = False
    return TrajectoryErrors(pairs=n, ate_rmse_m=rmse(ate), ate_mean_m=float(np.mean(ate)),
                            ate_max_m=float(np.max(ate)), rpe_trans_rmse_m=rmse(trans),
                            rpe_rot_rmse_deg=rmse(rot_deg), rpe_delta_frames=int(delta_frames),
                            ate_m=ate, rpe_trans_m=trans, rpe_rot_deg=rot_deg)


def _inverse(g: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverses of rigid transforms (..., 4, 4): ``[R^T, -R^T t]``."""
    out = np.zeros_like(g)
    rt = np.swapaxes(g[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -(rt @ g[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out
