"""Open3D's RGB-D odometry as a baseline, in the result type of the DVO estimator.

**Open3D** (:func:`open3d_odometry`): the legacy ``compute_rgbd_odometry`` (colour term of
Steinbruecker et al. 2011 or the hybrid colour + depth term of Park et al. 2017) or the tensor
``rgbd_odometry_multi_scale``, returning the same :class:`OdometryResult`, so that
:func:`track_sequence` can run on either engine.

References
----------
F. Steinbruecker, J. Sturm, D. Cremers, "Real-time visual odometry from dense RGB-D images",
ICCV Workshops 2011. J. Park, Q.-Y. Zhou, V. Koltun, "Colored point cloud registration
revisited", ICCV 2017. Open3D 0.20 ``pipelines.odometry`` and ``t.pipelines.odometry``
(shared/reference/rgbd-notes.md, section 3).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from algorithms.checks import coerce_enum
from algorithms.errors import ValidationError
from algorithms.optional import require
from algorithms.reconstruction.odometry.dvo import _initial_transform, _orthonormalize
from algorithms.reconstruction.odometry.params import _check_real, _is_int
from algorithms.reconstruction.odometry.result import OdometryResult
from algorithms.results import FitFailure
from algorithms.types import CameraIntrinsics, RGBDFrame

__all__ = ["Open3dMethod", "Open3dOdometryParams", "open3d_odometry"]


class Open3dMethod(enum.StrEnum):
    """Open3D odometry variant (a ``str`` enum).

    ``HYBRID`` and ``COLOR`` are the legacy ``compute_rgbd_odometry`` with
    ``RGBDOdometryJacobianFromHybridTerm`` (Park, Zhou & Koltun 2017: intensity and depth) or
    ``...FromColorTerm`` (Steinbruecker, Sturm & Cremers 2011: intensity only).
    ``TENSOR_HYBRID``, ``TENSOR_INTENSITY`` and ``TENSOR_POINT_TO_PLANE`` are
    ``t.pipelines.odometry.rgbd_odometry_multi_scale`` with that ``Method``.
    """

    HYBRID = "hybrid"
    COLOR = "color"
    TENSOR_HYBRID = "tensor_hybrid"
    TENSOR_INTENSITY = "tensor_intensity"
    TENSOR_POINT_TO_PLANE = "tensor_point_to_plane"


@dataclass(frozen=True, kw_only=True)
class Open3dOdometryParams:
    """Parameters of the Open3D baseline (Open3D 0.20 defaults unless noted).

    Attributes
    ----------
    method : Open3dMethod
        Variant (default ``HYBRID``, the legacy hybrid term measured in rgbd-notes section 2).
    iterations_per_level : tuple of int
        Iterations per pyramid level in Open3D's order (legacy ``OdometryOption`` default
        ``[20, 10, 5]``); the tensor API gets one ``OdometryConvergenceCriteria`` per entry, as
        rgbd-notes measured it.
    depth_min_m, depth_max_m : float
        Depth range (``OdometryOption`` defaults 0 and 4 m; passed as ``depth_trunc`` when the
        RGBD image is created and as ``depth_max`` to the tensor API, whose own default is 3 m).
    depth_diff_max_m : float
        Largest depth difference of a correspondence (legacy ``OdometryOption`` default 0.03 m;
        the tensor API uses ``OdometryLossParams.depth_outlier_trunc`` 0.07 m, left at its
        default).
    point_noise_m : float
        Standard deviation of a correspondence's point, used to turn Open3D's unit-weight
        information matrix (``sum J^T J`` over correspondences, in metres) into a covariance:
        ``covariance = point_noise_m^2 info^-1``. Default 1.9 mm, Kinect v1 axial noise at 1 m
        (Nguyen et al. 2012, rgbd-notes section 8).
    """

    method: Open3dMethod = Open3dMethod.HYBRID
    iterations_per_level: tuple[int, ...] = (20, 10, 5)
    depth_min_m: float = 0.0
    depth_max_m: float = 4.0
    depth_diff_max_m: float = 0.03
    point_noise_m: float = 0.0019

    def __post_init__(self) -> None:
        o = "Open3dOdometryParams"
        object.__setattr__(self, "method", coerce_enum(f"{o}.method", self.method, Open3dMethod))
        its = tuple(self.iterations_per_level)
        if not its or not all(_is_int(i) and i >= 1 for i in its):
            raise ValidationError(f"{o}.iterations_per_level: expected a non-empty sequence of "
                                  f"integers >= 1, got {self.iterations_per_level!r}")
        object.__setattr__(self, "iterations_per_level", tuple(int(i) for i in its))
        _check_real(o, "depth_min_m", self.depth_min_m)
        _check_real(o, "depth_max_m", self.depth_max_m, strict=True)
        if self.depth_max_m <= self.depth_min_m:
            raise ValidationError(f"{o}: depth_max_m ({self.depth_max_m}) must exceed "
                                  f"depth_min_m ({self.depth_min_m})")
        _check_real(o, "depth_diff_max_m", self.depth_diff_max_m, strict=True)
        _check_real(o, "point_noise_m", self.point_noise_m, strict=True)


def _rgb_depth(frame: Any, role: str) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    if not isinstance(frame, RGBDFrame):
        raise ValidationError(f"{role}: the Open3D engine needs an RGBDFrame, got "
                              f"{type(frame).__name__}")
    return np.ascontiguousarray(frame.rgb), np.ascontiguousarray(frame.depth_m, np.float32)


def open3d_odometry(source: RGBDFrame, target: RGBDFrame,
                    intrinsics: CameraIntrinsics | None = None,
                    params: Open3dOdometryParams | None = None,
                    init: NDArray | None = None) -> OdometryResult | FitFailure:
    """Open3D's RGB-D odometry as a baseline, in the same result type as :func:`dvo_odometry`.

    Parameters
    ----------
    source, target : RGBDFrame
        Same size. Depth is handed to Open3D in metres (``depth_scale=1.0`` on float32
        images) and truncated at ``depth_max_m``; colour is converted to intensity by Open3D
        (``convert_rgb_to_intensity=True``).
    intrinsics : CameraIntrinsics, optional
        Default: the source frame's. Distortion is ignored (Open3D's pinhole model).
    params : Open3dOdometryParams, optional
    init : (4, 4) array_like, optional
        Initial ``target_from_source``.

    Returns
    -------
    OdometryResult or FitFailure
        ``target_from_source`` is Open3D's ``T`` unchanged: it maps source-camera points into
        the target camera (rgbd-notes section 3, verified against ground truth there). A falsy
        failure (method ``"open3d-<method>"``) when Open3D reported failure (legacy ``success``
        false, or no tensor correspondences).

    Raises
    ------
    ValidationError
        Frames that are not RGBDFrames or differ in size, or intrinsics of another size.
    """
    # imported here: it takes a second and most callers never need it
    with require("open3d", extra="recon", purpose="the Open3D odometry baseline"):
        import open3d as o3d

    params = params or Open3dOdometryParams()
    rgb_s, d_s = _rgb_depth(source, "source")
    rgb_t, d_t = _rgb_depth(target, "target")
    if rgb_s.shape != rgb_t.shape:
        raise ValidationError(f"source is {rgb_s.shape[1]}x{rgb_s.shape[0]} but target is "
                              f"{rgb_t.shape[1]}x{rgb_t.shape[0]}; both frames must have the "
                              "same size")
    k = intrinsics if intrinsics is not None else source.intrinsics
    if (k.height, k.width) != d_s.shape:
        raise ValidationError(f"intrinsics are for {k.width}x{k.height} but the images are "
                              f"{d_s.shape[1]}x{d_s.shape[0]}")
    g0 = _initial_transform(init)
    method = params.method
    n_valid = int(np.count_nonzero((d_s > params.depth_min_m) & (d_s <= params.depth_max_m)))
    if method in (Open3dMethod.HYBRID, Open3dMethod.COLOR):
        def rgbd(rgb: NDArray, depth: NDArray) -> Any:
            # Image takes a Buffer; numpy's stubs give ndarray __buffer__ only on Python 3.12+
            return o3d.geometry.RGBDImage.create_from_color_and_depth(
                o3d.geometry.Image(rgb),  # type: ignore[call-overload]
                o3d.geometry.Image(depth),  # type: ignore[call-overload]
                depth_scale=1.0, depth_trunc=params.depth_max_m, convert_rgb_to_intensity=True)

        cam = o3d.camera.PinholeCameraIntrinsic(k.width, k.height, k.fx, k.fy, k.cx, k.cy)
        option = o3d.pipelines.odometry.OdometryOption(
            iteration_number_per_pyramid_level=o3d.utility.IntVector(
                list(params.iterations_per_level)),
            depth_diff_max=params.depth_diff_max_m, depth_min=params.depth_min_m,
            depth_max=params.depth_max_m)
        jac = (o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm()
               if method is Open3dMethod.HYBRID
               else o3d.pipelines.odometry.RGBDOdometryJacobianFromColorTerm())
        ok, t, info = o3d.pipelines.odometry.compute_rgbd_odometry(
            rgbd(rgb_s, d_s), rgbd(rgb_t, d_t), cam, g0, jac, option)
        info = np.asarray(info, dtype=np.float64)
        if not ok:
            return FitFailure(f"open3d-{method.value}",
                              f"Open3D compute_rgbd_odometry ({method.value}) reported "
                              "failure: too few correspondences or a singular system", n_valid)
        rms = math.nan
        n_corr = float(info[3, 3])
    else:
        tmethod = {Open3dMethod.TENSOR_HYBRID: o3d.t.pipelines.odometry.Method.Hybrid,
                   Open3dMethod.TENSOR_INTENSITY: o3d.t.pipelines.odometry.Method.Intensity,
                   Open3dMethod.TENSOR_POINT_TO_PLANE:
                       o3d.t.pipelines.odometry.Method.PointToPlane}[method]

        # Open3D's generated stubs make Tensor's dtype and device required; both default
        # (to the array's dtype and the CPU) at run time
        def trgbd(rgb: NDArray, depth: NDArray) -> Any:
            return o3d.t.geometry.RGBDImage(
                o3d.t.geometry.Image(o3d.core.Tensor(rgb)),  # type: ignore[call-overload]
                o3d.t.geometry.Image(o3d.core.Tensor(depth)))  # type: ignore[call-overload]

        kt = o3d.core.Tensor(k.K, o3d.core.Dtype.Float64)  # type: ignore[call-overload]
        criteria = [o3d.t.pipelines.odometry.OdometryConvergenceCriteria(i)
                    for i in params.iterations_per_level]
        src_t, dst_t = trgbd(rgb_s, d_s), trgbd(rgb_t, d_t)
        res = o3d.t.pipelines.odometry.rgbd_odometry_multi_scale(
            src_t, dst_t, kt, o3d.core.Tensor(g0),  # type: ignore[call-overload]
            1.0, params.depth_max_m, criteria, tmethod)
        t = res.transformation.numpy()
        if not np.all(np.isfinite(t)) or res.fitness <= 0:
            return FitFailure(f"open3d-{method.value}",
                              f"Open3D rgbd_odometry_multi_scale ({method.value}) found no "
                              "correspondences", n_valid)
        info = o3d.t.pipelines.odometry.compute_odometry_information_matrix(
            src_t.depth, dst_t.depth, kt, res.transformation, params.depth_diff_max_m, 1.0,
            params.depth_max_m).numpy().astype(np.float64)
        rms = float(res.inlier_rmse)
        n_corr = float(info[3, 3])
    try:
        covariance = params.point_noise_m ** 2 * np.linalg.inv(info)
    except np.linalg.LinAlgError:
        covariance = np.full((6, 6), np.inf)
    return OdometryResult(
        target_from_source=_orthonormalize(np.asarray(t, dtype=np.float64)),
        covariance=0.5 * (covariance + covariance.T),
        iterations=int(sum(params.iterations_per_level)),
        residual_rms=rms,
        valid_fraction=min(1.0, n_corr / max(1, n_valid)),
        converged=True,
        reason=f"open3d {method.value}",
        engine=f"open3d-{method.value}",
    )
