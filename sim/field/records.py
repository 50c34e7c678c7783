"""Records of a pineapple field (:mod:`sim.field`): label names, frames and truth, plants, light."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from algorithms.types import CameraIntrinsics, Ellipsoid, Pose, RGBDFrame
from sim.errors import SceneError

__all__ = ["FIELD_LABELS", "FieldFrame", "LightInfo", "PlantInfo"]

FIELD_LABELS: tuple[str, ...] = ("none", "fruit", "crown", "plant", "soil", "other")
"""Semantic labels of the field; a pixel's label id is its index here. ``none``: nothing hit
(sky); ``fruit``: the fruit's skin; ``crown``: the fruit's crown of leaves; ``plant``: leaves and
peduncles; ``soil``: soil and mulch; ``other``: weeds and stones."""


@dataclass(frozen=True, eq=False)
class FieldFrame:
    """One rendered frame with its ground truth.

    Attributes
    ----------
    index : int
        Frame number in its pass (``t_s = index / fps``).
    t_s : float
    rgb : (H, W, 3) uint8 ndarray
    depth_m : (H, W) float32 ndarray or None
        Noisy sensor depth in metres, 0 = missing; RGB-D cameras only.
    depth_true_m : (H, W) float32 ndarray
        Exact depth along the optical axis, metres, 0 where nothing was hit.
    labels : (H, W) int32 ndarray
        Label id per pixel, ``FIELD_LABELS[id]``.
    world_from_camera : Pose
        Camera pose; camera axes follow OpenCV (x right, y down, z forward), world is z up.
    intrinsics : CameraIntrinsics
    row : int or None
        The row the robot drives along (:func:`row_pass`), else None.
    plant_ids : (H, W) int32 ndarray
        Index into :attr:`FieldWorld.plants` of the plant seen at each ``fruit``, ``crown`` or
        ``plant`` pixel; -1 elsewhere.
    visible_fruits : tuple of int
        Indices into :attr:`FieldWorld.fruits` of the fruits with at least one ``fruit`` pixel.
    fruits : tuple of (int, int, Ellipsoid)
        ``(row, plant, ellipsoid)`` of those fruits, in the same order (world frame).
    """

    index: int
    t_s: float
    rgb: NDArray[np.uint8]
    depth_m: NDArray[np.float32] | None
    depth_true_m: NDArray[np.float32]
    labels: NDArray[np.int32]
    world_from_camera: Pose
    intrinsics: CameraIntrinsics
    row: int | None = None
    plant_ids: NDArray[np.int32] | None = None
    visible_fruits: tuple[int, ...] = ()
    fruits: tuple[tuple[int, int, Ellipsoid], ...] = ()

    def as_rgbd(self) -> RGBDFrame:
        """The observation as an :class:`~algorithms.types.RGBDFrame` (noisy sensor depth)."""
        if self.depth_m is None:
            raise SceneError("this frame comes from a colour camera and has no sensor depth; "
                             "render with FieldCameraParams.carmine() for RGB-D")
        return RGBDFrame(self.t_s, self.rgb, self.depth_m, self.intrinsics)


@dataclass(frozen=True)
class PlantInfo:
    """One plant of the field.

    Attributes
    ----------
    index : int
        Position in :attr:`FieldWorld.plants` (the value in :attr:`FieldFrame.plant_ids`).
    row, plant : int
        Row and place in the row.
    position_m : (3,) float ndarray
        Ground point under the stem, world frame.
    stage : str
        :class:`~sim.pineapple.PlantStage`.
    fruit : int or None
        Index into :attr:`FieldWorld.fruits`, when the plant carries one.
    bounds_m : (2, 3) float ndarray
        Lower and upper corner of the world-frame box holding the plant's leaves.
    """

    index: int
    row: int
    plant: int
    position_m: NDArray[np.float64]
    stage: str
    fruit: int | None = None
    bounds_m: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class LightInfo:
    """The light drawn for a field.

    Attributes
    ----------
    kind : str
        :class:`~sim.field.params.FieldLight` (never ``auto``).
    direction : (3,) float ndarray
        Unit direction the light travels, world frame.
    diffuse : (3,) float ndarray
    ambient : (3,) float ndarray
    """

    kind: str
    direction: NDArray[np.float64]
    diffuse: NDArray[np.float64]
    ambient: NDArray[np.float64]
