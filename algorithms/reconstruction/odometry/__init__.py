"""Dense RGB-D odometry in the manner of DVO, keyframe tracking, and an Open3D baseline (6.2.1).

**Convention.** Every odometry result holds ``target_from_source``: the rigid transform that maps
points given in the *source* camera frame into the *target* camera frame, as Open3D's
``compute_rgbd_odometry`` returns it. For camera-to-world poses ``P`` it is
``P_target^-1 P_source``. In Eq. 6.4 the source is the frame F (image I, depth Z, the pixels x
the sum of Eq. 6.8 runs over) and the target is F' (images I', Z'), and ``G(xi) =
target_from_source``. Twists, covariances and information matrices are ``[omega, v]``, rotation
first, on the left of ``target_from_source`` (a pose near G is ``exp(eps) G``;
:mod:`algorithms.geometry` holds the SE(3) maps).

The package, in the order of the pipeline:

* :mod:`~algorithms.reconstruction.odometry.params` -- :class:`DvoParams`, the dense odometry's
  parameters;
* :mod:`~algorithms.reconstruction.odometry.result` -- :class:`OdometryResult`, one pair's
  estimate from either engine, and :func:`gaussian_entropy`;
* :mod:`~algorithms.reconstruction.odometry.frames` -- intensity, pyramids and point clouds of
  one frame (:func:`prepare_frame`, :class:`DvoFrame`);
* :mod:`~algorithms.reconstruction.odometry.dvo` -- the DVO estimator between two frames
  (:func:`dvo_odometry`, :func:`dvo_residual_images`);
* :mod:`~algorithms.reconstruction.odometry.open3d_baseline` -- Open3D's odometry in the same
  result type (:func:`open3d_odometry`);
* :mod:`~algorithms.reconstruction.odometry.loops` -- ORB appearance check and RANSAC start of
  loop-closure candidates (:func:`describe_keyframe`, :func:`match_keyframes`);
* :mod:`~algorithms.reconstruction.odometry.tracking` -- keyframe tracking (:class:`DvoTracker`)
  and the sequence pipeline with its pose graph (:func:`track_sequence`,
  :class:`CameraTrackingParams`).

Failure. When a pair offers no constraint at all (the source has no valid depth in range, or no
source point lands on valid target data at any level), :func:`dvo_odometry` returns a falsy
:class:`~algorithms.results.FitFailure` naming the cause instead of an :class:`OdometryResult`:
there is no estimate to return. :func:`open3d_odometry` does the same when Open3D reports
failure. When DVO ran but the finest level stopped on the iteration limit, the result has
``converged=False`` and its ``reason`` says so. The tracker records a failure and keeps the
frame's pose at the previous estimate.

References
----------
Dissertation 6.2.1, Eqs. 6.1-6.9. C. Kerl, J. Sturm, D. Cremers, "Robust odometry estimation
for RGB-D cameras", ICRA 2013, and "Dense visual SLAM for RGB-D cameras", IROS 2013
(tum-vision/dvo_slam: ``DenseTracker::Config`` FirstLevel 3, LastLevel 1,
MaxIterationsPerLevel 100, Precision 5e-7, t-distribution with 5 dof; ``KeyframeTrackerConfig``
MinEntropyRatio 0.91, MaxTranslationalDistance 0.2 m, MinEquationSystemConstraintRatio 0.33;
``KeyframeGraphConfig`` NewConstraintSearchRadius 1.0 m, NewConstraintMinEntropyRatioFine 0.9,
MinEquationSystemConstraintRatio 0.2). C. V. Nguyen, S. Izadi, D. Lovell, "Modeling Kinect
sensor noise for improved 3D reconstruction and tracking", 3DIMPVT 2012. Open3D 0.20
``pipelines.odometry`` and ``t.pipelines.odometry`` (shared/reference/rgbd-notes.md, section 3).
"""

from __future__ import annotations

from algorithms.reconstruction.odometry.dvo import (
    ResidualImages,
    dvo_odometry,
    dvo_residual_images,
)
from algorithms.reconstruction.odometry.frames import (
    CompactDvoFrame,
    DvoFrame,
    compact_frame,
    expand_frame,
    intensity_from_rgb,
    prepare_frame,
)
from algorithms.reconstruction.odometry.loops import (
    AppearanceParams,
    KeyframeAppearance,
    LoopMatch,
    describe_keyframe,
    match_keyframes,
)
from algorithms.reconstruction.odometry.open3d_baseline import (
    Open3dMethod,
    Open3dOdometryParams,
    open3d_odometry,
)
from algorithms.reconstruction.odometry.params import DvoParams, DvoResiduals
from algorithms.reconstruction.odometry.result import OdometryResult, gaussian_entropy
from algorithms.reconstruction.odometry.tracking import (
    CameraTrackingParams,
    DvoTracker,
    KeyframeParams,
    MotionPrior,
    OdometryEngine,
    TrackingResult,
    TrackStep,
    track_sequence,
)

__all__ = [
    "AppearanceParams",
    "CameraTrackingParams",
    "CompactDvoFrame",
    "DvoFrame",
    "DvoParams",
    "DvoResiduals",
    "DvoTracker",
    "KeyframeAppearance",
    "KeyframeParams",
    "MotionPrior",
    "LoopMatch",
    "OdometryEngine",
    "OdometryResult",
    "Open3dMethod",
    "Open3dOdometryParams",
    "ResidualImages",
    "TrackStep",
    "TrackingResult",
    "compact_frame",
    "describe_keyframe",
    "dvo_odometry",
    "dvo_residual_images",
    "expand_frame",
    "gaussian_entropy",
    "intensity_from_rgb",
    "match_keyframes",
    "open3d_odometry",
    "prepare_frame",
    "track_sequence",
]

