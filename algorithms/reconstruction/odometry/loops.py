"""Appearance check and coarse alignment of loop-closure candidates (keyframe graph).

DVO-SLAM proposes loop edges between keyframes that are near each other by their estimated
poses, then runs dense odometry between them and keeps the edge when the estimate is not much
more uncertain than the odometry edge (the entropy-ratio test). Two things make that fragile
on a loop that closes after a long way round: the drifted poses may put dense odometry, whose
basin is a few centimetres, outside its reach; and two keyframes near each other may not see
the same surfaces. :func:`describe_keyframe` and :func:`match_keyframes` add what feature-based
systems (ORB-SLAM, RGBDSLAMv2) do for that: ORB features of each keyframe with their 3-D
points from the depth image; a candidate is kept when enough descriptors match (the appearance
check) and a 3-point RANSAC on the matched 3-D points finds a rigid motion that enough of them
agree with. That motion starts the dense odometry between the two keyframes.

References
----------
C. Kerl, J. Sturm, D. Cremers, "Dense visual SLAM for RGB-D cameras", IROS 2013. E. Rublee et
al., "ORB: an efficient alternative to SIFT or SURF", ICCV 2011 (OpenCV ``cv2.ORB``).
F. Endres et al., "3-D mapping with an RGB-D camera", IEEE T-RO 2014 (RGBDSLAMv2: feature
matches, RANSAC on 3-D points, then the graph). M. Fischler, R. Bolles, "Random sample
consensus", CACM 1981.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError
from algorithms.reconstruction.odometry.params import _check_int, _check_real
from algorithms.trajectory_metrics import umeyama_alignment
from algorithms.types import CameraIntrinsics

__all__ = ["AppearanceParams", "KeyframeAppearance", "LoopMatch", "describe_keyframe",
           "match_keyframes"]


@dataclass(frozen=True, kw_only=True)
class AppearanceParams:
    """ORB description of keyframes and the appearance check of loop candidates.

    Attributes
    ----------
    features : int
        ORB features per keyframe at most (OpenCV ``ORB.create(nfeatures)``, its default 500).
    ratio : float
        Lowe's ratio test on the two nearest Hamming distances (0.8, Lowe 2004).
    min_matches : int
        The appearance check: a candidate needs this many ratio-test matches with valid depth
        at both ends (20: the testbed's choice, a tenth of a typical match count between
        overlapping views).
    inlier_m : float
        RANSAC inlier distance between a moved 3-D point and its match (0.03 m: Kinect depth
        noise at 2-3 m, Nguyen et al. 2012).
    min_inliers : int
        A candidate is aligned when at least this many matches agree (12, the testbed's
        choice; RGBDSLAMv2 uses 10-20).
    iterations : int
        RANSAC samples of three matches (500: for an inlier share of 30 % this finds an
        all-inlier sample with probability 1 - (1 - 0.3^3)^500 > 0.9999).
    seed : int
        Seed of the RANSAC sampler (results are deterministic).
    """

    features: int = 500
    ratio: float = 0.8
    min_matches: int = 20
    inlier_m: float = 0.03
    min_inliers: int = 12
    iterations: int = 500
    seed: int = 0

    def __post_init__(self) -> None:
        o = "AppearanceParams"
        _check_int(o, "features", self.features, 10)
        _check_real(o, "ratio", self.ratio, strict=True)
        if self.ratio > 1:
            raise ValidationError(f"{o}.ratio: expected a number in (0, 1], got {self.ratio!r}")
        _check_int(o, "min_matches", self.min_matches, 3)
        _check_real(o, "inlier_m", self.inlier_m, strict=True)
        _check_int(o, "min_inliers", self.min_inliers, 3)
        _check_int(o, "iterations", self.iterations, 1)
        _check_int(o, "seed", self.seed, 0)


@dataclass(frozen=True, eq=False)
class KeyframeAppearance:
    """ORB descriptors of one keyframe and the camera-frame 3-D points of their keypoints.

    Attributes
    ----------
    descriptors : (N, 32) uint8 ndarray
    points : (N, 3) float64 ndarray
        Keypoints back-projected with the keyframe's depth (only keypoints with valid depth).
    """

    descriptors: NDArray[np.uint8]
    points: NDArray[np.float64]

    @property
    def nbytes(self) -> int:
        """Bytes held."""
        return int(self.descriptors.nbytes + self.points.nbytes)


@dataclass(frozen=True, eq=False)
class LoopMatch:
    """What :func:`match_keyframes` found between two keyframes.

    Attributes
    ----------
    matches : int
        Ratio-test matches.
    inliers : int
        Matches that agree with ``target_from_source`` (0 when no motion was found).
    target_from_source : (4, 4) float64 ndarray or None
        The rigid motion from RANSAC, refitted on its inliers; None when the appearance check
        or the alignment failed.
    """

    matches: int
    inliers: int
    target_from_source: NDArray[np.float64] | None

    def __bool__(self) -> bool:
        return self.target_from_source is not None


def describe_keyframe(gray: NDArray[np.floating], depth_m: NDArray[np.floating],
                      intrinsics: CameraIntrinsics,
                      params: AppearanceParams | None = None) -> KeyframeAppearance:
    """ORB features of a keyframe with the 3-D points of those that have depth.

    Parameters
    ----------
    gray : (H, W) float ndarray
        Intensity in [0, 1] (the odometry's own, at any pyramid level).
    depth_m : (H, W) float ndarray
        Depth in metres at the same level, NaN or 0 where missing.
    intrinsics : CameraIntrinsics
        Of that level.
    params : AppearanceParams, optional

    Returns
    -------
    KeyframeAppearance
    """
    params = params or AppearanceParams()
    img = np.clip(np.nan_to_num(gray) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    orb = cv2.ORB.create(nfeatures=params.features)
    keypoints, desc = orb.detectAndCompute(img, None)
    if desc is None or not keypoints:
        return KeyframeAppearance(np.zeros((0, 32), np.uint8), np.zeros((0, 3)))
    uv = np.array([kp.pt for kp in keypoints])
    iu = np.clip(np.rint(uv[:, 0]).astype(int), 0, depth_m.shape[1] - 1)
    iv = np.clip(np.rint(uv[:, 1]).astype(int), 0, depth_m.shape[0] - 1)
    z = np.asarray(depth_m, dtype=np.float64)[iv, iu]
    ok = np.isfinite(z) & (z > 0)
    z, uv = z[ok], uv[ok]
    pts = np.column_stack([(uv[:, 0] - intrinsics.cx) * z / intrinsics.fx,
                           (uv[:, 1] - intrinsics.cy) * z / intrinsics.fy, z])
    return KeyframeAppearance(np.ascontiguousarray(desc[ok]), pts)


def _rigid(src: NDArray, dst: NDArray) -> NDArray:
    rot, t, _ = umeyama_alignment(src, dst)
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = rot, t
    return g


def match_keyframes(source: KeyframeAppearance, target: KeyframeAppearance,
                    params: AppearanceParams | None = None) -> LoopMatch:
    """Appearance check and RANSAC alignment of two keyframes.

    Parameters
    ----------
    source, target : KeyframeAppearance
    params : AppearanceParams, optional

    Returns
    -------
    LoopMatch
        ``target_from_source`` maps source camera points into the target camera when at least
        ``min_matches`` descriptors match and at least ``min_inliers`` of them agree.
    """
    params = params or AppearanceParams()
    if len(source.descriptors) < 2 or len(target.descriptors) < 2:
        return LoopMatch(0, 0, None)
    knn = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(source.descriptors, target.descriptors, k=2)
    pairs = [(m[0].queryIdx, m[0].trainIdx) for m in knn
             if len(m) == 2 and m[0].distance < params.ratio * m[1].distance]
    if len(pairs) < params.min_matches:
        return LoopMatch(len(pairs), 0, None)
    idx = np.array(pairs)
    src, dst = source.points[idx[:, 0]], target.points[idx[:, 1]]
    rng = np.random.default_rng(params.seed)
    n = len(idx)
    # every sample's motion at once: batched Kabsch on the 3-point samples
    samples = np.argpartition(rng.random((params.iterations, n)), 3, axis=1)[:, :3]
    a, b = src[samples], dst[samples]                      # (K, 3, 3)
    a_c = a - a.mean(axis=1, keepdims=True)
    b_c = b - b.mean(axis=1, keepdims=True)
    # a degenerate (near-collinear) sample fixes no rotation
    area = np.linalg.norm(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]), axis=1)
    u, _, vt = np.linalg.svd(np.einsum("kni,knj->kij", b_c, a_c))
    d = np.sign(np.linalg.det(u) * np.linalg.det(vt))
    u[:, :, 2] *= d[:, None]
    rot = u @ vt
    trans = b.mean(axis=1) - np.einsum("kij,kj->ki", rot, a.mean(axis=1))
    moved = np.einsum("kij,nj->kni", rot, src) + trans[:, None, :]
    counts = np.sum(np.sum((moved - dst[None]) ** 2, axis=2) <= params.inlier_m ** 2, axis=1)
    counts[area < 1e-6] = 0
    best_count = int(counts.max())
    best: NDArray | None = None
    tol2 = params.inlier_m ** 2
    if best_count > 0:
        k = int(np.argmax(counts))
        best = np.sum((moved[k] - dst) ** 2, axis=1) <= tol2
    if best is None or best_count < params.min_inliers:
        return LoopMatch(n, best_count, None)
    g = _rigid(src[best], dst[best])
    # one refit round on the refitted motion's inliers
    d2 = np.sum((src @ g[:3, :3].T + g[:3, 3] - dst) ** 2, axis=1)
    inl = d2 <= tol2
    if int(inl.sum()) >= params.min_inliers:
        g = _rigid(src[inl], dst[inl])
        best_count = int(inl.sum())
    if not np.all(np.isfinite(g)):
        return LoopMatch(n, 0, None)
    return LoopMatch(n, best_count, g)
