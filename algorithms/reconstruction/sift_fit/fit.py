"""The SIFT-differences fit's entry point, :func:`fit_sift_differences`, and its input checks.

It validates the key-frames, mask and poses, picks the fruit pixels (an even sub-lattice of at
most ``max_points``), builds the cost (:mod:`~algorithms.reconstruction.sift_fit.cost`) and
minimises it (:mod:`~algorithms.reconstruction.sift_fit.lm`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.errors import ValidationError
from algorithms.reconstruction.sift_fit.cost import _Problem
from algorithms.reconstruction.sift_fit.lm import _levenberg_marquardt
from algorithms.reconstruction.sift_fit.params import (
    METHOD,
    MIN_POINTS,
    SiftFit,
    SiftFitParams,
    _is_real,
)
from algorithms.reconstruction.sift_fit.spline import _DescriptorSpline
from algorithms.results import FitFailure
from algorithms.types import CameraIntrinsics, Ellipsoid, Pose

__all__ = ["fit_sift_differences"]


def fit_sift_differences(
    image_a: NDArray,
    mask_a: NDArray[np.bool_],
    world_from_camera_a: Pose | ArrayLike,
    image_b: NDArray,
    world_from_camera_b: Pose | ArrayLike,
    intrinsics: CameraIntrinsics,
    initial: Ellipsoid,
    cloud_mean_depth_m: float | None = None,
    params: SiftFitParams = SiftFitParams(),  # noqa: B008 - frozen, immutable default
) -> SiftFit | FitFailure:
    """Refine an ellipsoid by minimising dense-SIFT differences between two key-frames.

    Parameters
    ----------
    image_a, image_b : (H, W) ndarray of integers or floats, or (H, W, 3) uint8 ndarray
        The two key-frames (gray or RGB, as :func:`~algorithms.segmentation.dsift.dense_sift`
        takes them), the size given by ``intrinsics``. Not modified.
    mask_a : (H, W) bool ndarray
        Fruit pixels of ``image_a`` (the ``x_i``).
    world_from_camera_a, world_from_camera_b : Pose or (4, 4) array_like
        Camera poses (OpenCV camera frame: x right, y down, z forward), metres.
    intrinsics : CameraIntrinsics
        Of both key-frames (distortion, if any, is honoured).
    initial : Ellipsoid
        Starting ellipsoid in the world frame (6.2.4: the direct least-squares fit of the
        k-means-cleaned point cloud).
    cloud_mean_depth_m : float, optional
        Average depth (camera A's ``z``) of the fruit point cloud, metres, the reference of the
        ``zeta`` penalty. ``None``: the mean depth of the rays' points on ``initial``.
    params : SiftFitParams

    Returns
    -------
    SiftFit or FitFailure
        The fit, or a falsy failure when there are fewer than 10 usable fruit pixels, or no ray
        of them meets ``initial`` in front of camera A, or none of the points reprojects into
        B's descriptor area.

    Raises
    ------
    ValidationError
        For malformed input: images or mask of the wrong shape or type, a mask not the size of
        the images, non-finite or non-rigid poses, wrong argument types.

    References
    ----------
    Dissertation 6.2.4, Eqs. 6.22-6.23 and the 9-step summary; 6.3.1.
    """
    if not isinstance(params, SiftFitParams):
        raise ValidationError(f"params: expected SiftFitParams, got {type(params).__name__}")
    if not isinstance(intrinsics, CameraIntrinsics):
        raise ValidationError(f"intrinsics: expected CameraIntrinsics, got "
                              f"{type(intrinsics).__name__}")
    if not isinstance(initial, Ellipsoid):
        raise ValidationError(f"initial: expected an Ellipsoid, got {type(initial).__name__}")
    size = (intrinsics.height, intrinsics.width)
    _check_image("image_a", image_a, size)
    _check_image("image_b", image_b, size)
    if not isinstance(mask_a, np.ndarray) or mask_a.dtype != np.bool_:
        what = mask_a.dtype if isinstance(mask_a, np.ndarray) else type(mask_a).__name__
        raise ValidationError(f"mask_a: expected an (H, W) bool ndarray, got {what}")
    if mask_a.shape != size:
        raise ValidationError(f"mask_a: expected shape {size} to match the images and "
                              f"intrinsics, got {mask_a.shape}")
    pose_a = _pose("world_from_camera_a", world_from_camera_a)
    pose_b = _pose("world_from_camera_b", world_from_camera_b)
    if cloud_mean_depth_m is not None:
        if not (_is_real(cloud_mean_depth_m) and math.isfinite(cloud_mean_depth_m)
                and cloud_mean_depth_m > 0):
            raise ValidationError(f"cloud_mean_depth_m: expected None or a positive number of "
                                  f"metres, got {cloud_mean_depth_m!r}")

    b, step = params.dense_sift.bin_size, params.dense_sift.step
    grid_x0 = 2.0 * b - 0.5
    grid_w = (intrinsics.width - 4 * b) // step + 1
    grid_h = (intrinsics.height - 4 * b) // step + 1
    if grid_w < 1 or grid_h < 1:
        raise ValidationError(f"image_a: expected at least {4 * b}x{4 * b} pixels for dense "
                              f"SIFT with bin_size {b}, got {size}")
    grid_x1 = grid_x0 + (grid_w - 1) * step
    grid_y1 = grid_x0 + (grid_h - 1) * step

    vs, us = np.nonzero(_subsample(mask_a, params.max_points))
    keep = (us >= grid_x0) & (us <= grid_x1) & (vs >= grid_x0) & (vs <= grid_y1)
    uv_a = np.stack([us[keep], vs[keep]], axis=1).astype(np.float64)
    n = uv_a.shape[0]
    if n < MIN_POINTS:
        return FitFailure(METHOD, f"{n} usable fruit pixel(s) in mask_a (pixels with a dense-SIFT "
                          f"descriptor, after subsampling); need at least {MIN_POINTS}", n)

    field_a = _DescriptorSpline(image_a, params.dense_sift)
    desc_a = field_a.sample(uv_a)

    rays_cam = intrinsics.backproject(uv_a, np.ones(n))  # z = 1: ray parameter t is the depth
    problem = _Problem(
        origin=pose_a.translation.copy(),
        directions=rays_cam @ pose_a.rotation.T,
        desc_a=desc_a,
        camera_b_from_world=pose_b.inverse(),
        intrinsics=intrinsics,
        field_b=_DescriptorSpline(image_b, params.dense_sift),
        grid_limits=(grid_x0, grid_x1, grid_x0, grid_y1),
        center0=initial.center.copy(),
        log_axes0=np.log(initial.semi_axes),
        rotation0=initial.rotation.copy(),
        params=params,
        reference_depth_m=float("nan"),
    )
    theta0 = np.zeros(9)
    geometry0 = problem.geometry(theta0)
    n_hit = int(np.count_nonzero(geometry0.hit))
    if n_hit == 0:
        return FitFailure(METHOD, f"none of the {n} fruit-pixel rays of image A meets the initial "
                          "ellipsoid in front of camera A", n)
    if not np.any(geometry0.valid):
        return FitFailure(METHOD, f"{n_hit} ray(s) meet the initial ellipsoid, but none of the "
                          "points reprojects in front of camera B inside its descriptor area", n)
    problem.reference_depth_m = (float(cloud_mean_depth_m) if cloud_mean_depth_m is not None
                                 else float(np.mean(geometry0.depth_a[geometry0.hit])))
    problem.metres_per_px = (problem.reference_depth_m
                             / math.sqrt(intrinsics.fx * intrinsics.fy))

    theta, initial_cost, iterations, converged = _levenberg_marquardt(problem, theta0, params)
    residuals, ev = problem.residuals(theta)
    return SiftFit(
        ellipsoid=problem.ellipsoid(theta),
        cost=float(residuals @ residuals),
        initial_cost=initial_cost,
        iterations=iterations,
        n_points=n,
        n_missed=ev.n_missed,
        n_outside=ev.n_outside,
        ratio_penalty=ev.ratio_penalty,
        depth_penalty=ev.depth_penalty,
        mean_depth_m=ev.mean_depth_m,
        reference_depth_m=problem.reference_depth_m,
        converged=converged,
    )


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------


def _check_image(name: str, image: object, size: tuple[int, int]) -> None:
    if not isinstance(image, np.ndarray):
        raise ValidationError(f"{name}: expected an (H, W) or (H, W, 3) ndarray, got "
                              f"{type(image).__name__}")
    if not (image.ndim == 2 or image.ndim == 3 and image.shape[2] == 3):
        raise ValidationError(f"{name}: expected shape (H, W) or (H, W, 3), got {image.shape}")
    if image.shape[:2] != size:
        raise ValidationError(f"{name}: expected {size[0]}x{size[1]} (height x width) pixels to "
                              f"match the intrinsics, got shape {image.shape}")
    if image.dtype == np.bool_ or not (np.issubdtype(image.dtype, np.integer)
                                       or np.issubdtype(image.dtype, np.floating)):
        raise ValidationError(f"{name}: expected an integer or floating dtype, got {image.dtype}")
    if image.ndim == 3 and image.dtype != np.uint8:
        raise ValidationError(f"{name}: expected an (H, W, 3) image to be uint8 RGB, got "
                              f"{image.dtype}")
    if np.issubdtype(image.dtype, np.floating) and not np.all(np.isfinite(image)):
        raise ValidationError(f"{name}: contains NaN or infinite values")


def _pose(name: str, value: Pose | ArrayLike) -> Pose:
    if isinstance(value, Pose):
        return value
    try:
        return Pose.from_matrix(value)
    except ValidationError as exc:
        raise ValidationError(f"{name}: expected a Pose or a rigid (4, 4) matrix; {exc}") from None


def _subsample(mask: NDArray[np.bool_], max_points: int) -> NDArray[np.bool_]:
    """``mask`` thinned to at most ``max_points`` pixels on an even lattice.

    The kept rows and columns are ``floor(k s)`` pixels from the mask's bounding-box corner,
    ``k = 0, 1, ...``, for the smallest spacing ``s >= 1`` (grown by 2 % steps from
    ``sqrt(count / max_points)``) that leaves at most ``max_points`` pixels; the lattice does
    not depend on where the fruit sits in the image.
    """
    count = int(np.count_nonzero(mask))
    if count <= max_points:
        return mask
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    r0, c0 = int(rows[0]), int(cols[0])
    height, width = int(rows[-1]) - r0 + 1, int(cols[-1]) - c0 + 1
    spacing = math.sqrt(count / max_points)
    while True:
        keep_r = r0 + np.unique(np.floor(np.arange(0, height, spacing)).astype(np.intp))
        keep_c = c0 + np.unique(np.floor(np.arange(0, width, spacing)).astype(np.intp))
        sub = np.zeros_like(mask)
        sub[np.ix_(keep_r, keep_c)] = mask[np.ix_(keep_r, keep_c)]
        if np.count_nonzero(sub) <= max_points:
            return sub
        spacing *= 1.02
