"""Fruit point clouds cut out of depth images by 2D fruit masks (dissertation 6.2.3).

A fruit mask of a colour image (from the dense segmentation of chapter 4, or any other source)
selects the pixels whose depth becomes fruit points. The same function serves both clouds of
6.3.1: *raw* clouds from the sensor's registered depth, and *model-based* clouds from depth
rendered from the fused mesh at the same camera pose (:class:`~.fusion.MeshRenderer`: each
pixel's ray meets the visible mesh surface, the chapter's 3D-2D correspondence).

:func:`choose_keyframes` picks, per fruit, the two frames the fits use (the chapter picked them
by hand): the frame where the fruit's mask is largest, and the largest one at least
``min_baseline_m`` of camera travel away, so that the SIFT-differences fit sees the fruit from
two distinct viewpoints.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from algorithms.errors import EstimationFailure, ValidationError
from algorithms.types import CameraIntrinsics

__all__ = ["choose_keyframes", "masked_points", "mean_depth_m"]


def masked_points(depth_m: NDArray[np.floating], mask: NDArray[np.bool_],
                  intrinsics: CameraIntrinsics,
                  world_from_camera: NDArray[np.float64] | None = None, *,
                  depth_min_m: float = 0.0, depth_max_m: float = np.inf) -> NDArray[np.float64]:
    """The 3D points of the masked pixels with valid depth.

    Parameters
    ----------
    depth_m : (H, W) ndarray
        Depth along the optical axis in metres, 0 = missing.
    mask : (H, W) bool ndarray
        Fruit pixels.
    intrinsics : CameraIntrinsics
    world_from_camera : (4, 4) ndarray, optional
        Returns world coordinates when given, camera coordinates otherwise.
    depth_min_m, depth_max_m : float
        Depths outside ``[min, max]`` are dropped.

    Returns
    -------
    (N, 3) float64 ndarray, metres
    """
    depth = np.asarray(depth_m)
    mask = np.asarray(mask)
    shape = (intrinsics.height, intrinsics.width)
    if depth.shape != shape or mask.shape != shape:
        raise ValidationError(f"depth_m/mask: expected shape {shape} (the intrinsics' size), "
                              f"got {depth.shape} and {mask.shape}")
    if mask.dtype != bool:
        raise ValidationError(f"mask: expected a bool array, got {mask.dtype}")
    ok = mask & np.isfinite(depth) & (depth > 0) & (depth >= depth_min_m) & (depth <= depth_max_m)
    v, u = np.nonzero(ok)
    z = depth[v, u].astype(np.float64)
    pts = np.stack([(u - intrinsics.cx) / intrinsics.fx * z,
                    (v - intrinsics.cy) / intrinsics.fy * z, z], axis=1)
    if world_from_camera is None:
        return pts
    pose = np.asarray(world_from_camera, np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValidationError("world_from_camera: expected a finite (4, 4) matrix")
    return pts @ pose[:3, :3].T + pose[:3, 3]


def mean_depth_m(points_world: NDArray[np.float64], world_from_camera: NDArray[np.float64]
                 ) -> float:
    """Mean depth of world points seen from a camera (the ``zeta`` reference of Eq. 6.23).

    Parameters
    ----------
    points_world : (N, 3) float ndarray
        Metres, world frame.
    world_from_camera : (4, 4) float ndarray

    Returns
    -------
    float
        Mean camera ``z`` of the points, metres.

    Raises
    ------
    EstimationFailure
        If there are no points. This is a plain statistic, not an estimator, and its result is
        a float with no room for a failure record; callers pass the cloud a fit succeeded on.
    """
    pose = np.asarray(world_from_camera, np.float64)
    cam = (np.asarray(points_world) - pose[:3, 3]) @ pose[:3, :3]
    if len(cam) == 0:
        raise EstimationFailure("mean_depth_m: no points")
    return float(cam[:, 2].mean())


def choose_keyframes(mask_areas: Sequence[int], camera_positions: NDArray[np.float64], *,
                     min_baseline_m: float = 0.05, min_area_px: int = 100) -> tuple[int, int]:
    """Two frames of one fruit for the fits (module docstring).

    Parameters
    ----------
    mask_areas : sequence of int
        The fruit's mask area in each candidate frame (0 where unseen).
    camera_positions : (F, 3) ndarray
        Camera centres of the same frames.
    min_baseline_m : float
        Least distance between the two camera centres.
    min_area_px : int
        Frames with a smaller mask are not considered.

    Returns
    -------
    (int, int)
        Indices into ``mask_areas``, the larger mask first.

    Raises
    ------
    EstimationFailure
        If no frame, or no second frame far enough away, shows the fruit. This selection is
        not an estimator (it picks the inputs of the fits, and its result is a pair of indices
        to unpack), so it raises rather than returning a
        :class:`~algorithms.results.FitFailure`; the caller reports the fruit as not fitted.
    """
    areas = np.asarray(mask_areas, dtype=np.int64)
    pos = np.asarray(camera_positions, np.float64)
    if pos.shape != (len(areas), 3):
        raise ValidationError(f"camera_positions: expected ({len(areas)}, 3), got {pos.shape}")
    ok = areas >= min_area_px
    if not ok.any():
        raise EstimationFailure(f"no frame shows the fruit with at least {min_area_px} mask "
                                "pixels")
    first = int(np.argmax(np.where(ok, areas, -1)))
    far = ok & (np.linalg.norm(pos - pos[first], axis=1) >= min_baseline_m)
    if not far.any():
        raise EstimationFailure(f"no second frame shows the fruit from at least "
                                f"{min_baseline_m} m away from frame {first}")
    return first, int(np.argmax(np.where(far, areas, -1)))
