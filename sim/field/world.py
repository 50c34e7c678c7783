"""A built pineapple field (:mod:`sim.field`): its ground truth, and frames rendered from poses."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from algorithms.types import Ellipsoid, Pose
from sim import pineapple
from sim.depth_noise import carmine_depth_noise
from sim.errors import SceneError
from sim.field.params import FieldCameraParams, FieldParams
from sim.field.records import FIELD_LABELS, FieldFrame, LightInfo, PlantInfo
from sim.render import Renderer, RenderOptions
from sim.scene import Scene

__all__ = ["FieldWorld"]

_CAMERA = "cam"
_RIG = "rig"


class FieldWorld:
    """A built pineapple field and its ground truth. Build it with :func:`build_field`.

    Attributes
    ----------
    params : FieldParams
    scene : Scene
    plants : list of PlantInfo
    fruits : list of (int, int, Ellipsoid)
        ``(row, plant, ellipsoid)`` of every fruit, ellipsoid in the world frame with its
        semi-axes ordered ``(vertical, horizontal, horizontal)``; volume via ``volume_m3``.
    light : LightInfo
    rows : int
    handheld_targets : (2, 3) float ndarray
        Mock layout: the points the hand-held path looks at (fruits A and B, or where they
        would be on a young field).
    """

    def __init__(self, scene: Scene, params: FieldParams, plants: list[PlantInfo],
                 fruits: list[tuple[int, int, Ellipsoid]], fruit_geoms: list[int],
                 geom_plant: NDArray[np.int32], light: LightInfo,
                 row_lines: list[tuple[float, float, float]], targets: NDArray[np.float64],
                 motion_seed: np.random.SeedSequence) -> None:
        self.scene = scene
        self.params = params
        self.plants = plants
        self.fruits = fruits
        self.light = light
        self.rows = params.rows
        self.handheld_targets = targets
        self._row_lines = row_lines
        self._motion_seed = motion_seed
        self._geom_plant = np.r_[geom_plant, np.int32(-1)].astype(np.int32)
        fruit_of_geom = np.full(scene.model.ngeom + 1, -1, np.int32)
        for k, g in enumerate(fruit_geoms):
            fruit_of_geom[g] = k
        self._fruit_of_geom = fruit_of_geom
        self._cam_id = scene.camera_id(_CAMERA)
        self._renderers: dict[tuple[int, int], Renderer] = {}
        self._fruit_label = FIELD_LABELS.index("fruit")

    # -- geometry ---------------------------------------------------------------------------
    def row_line(self, row: int) -> tuple[float, float, float]:
        """``(x_start, x_end, y)`` of a row's centre line, metres (first to last plant)."""
        if not 0 <= row < len(self._row_lines):
            raise SceneError(f"row {row} out of range; the field has rows 0..{self.rows - 1}")
        return self._row_lines[row]

    def plants_in_row(self, row: int) -> list[PlantInfo]:
        """The plants of one row, in order along it."""
        return [p for p in self.plants if p.row == row]

    def next_row_gap_m(self, row: int) -> float:
        """How far beyond ``row``'s centre line (+y) the nearest leaf of the next row reaches.

        ``inf`` for the last row.
        """
        y = self.row_line(row)[2]
        nxt = [p.bounds_m[0, 1] for p in self.plants if p.row == row + 1]
        return float(min(nxt) - y) if nxt else math.inf

    # -- rendering --------------------------------------------------------------------------
    def _renderer(self, width: int, height: int) -> Renderer:
        key = (int(width), int(height))
        if key not in self._renderers:
            self._renderers[key] = Renderer(self.scene, *key,
                                            RenderOptions(shadows=self.params.shadows))
        return self._renderers[key]

    def _place(self, world_from_camera: Pose, camera: FieldCameraParams) -> Renderer:
        r = self._renderer(camera.width, camera.height)
        self.scene.model.cam_fovy[self._cam_id] = camera.fovy_deg
        self.scene.place_camera_rig(_RIG, _CAMERA, world_from_camera)
        return r

    def render(self, world_from_camera: Pose, camera: FieldCameraParams, *, index: int = 0,
               t_s: float = 0.0, row: int | None = None,
               rng: np.random.Generator | None = None) -> FieldFrame:
        """Render one frame from a camera pose.

        Parameters
        ----------
        world_from_camera : Pose
            Camera pose, OpenCV camera axes (x right, y down, z forward), world z up.
        camera : FieldCameraParams
        index, t_s, row
            Copied into the frame.
        rng : numpy.random.Generator, optional
            Needed when ``camera.depth_noise`` is set: draws the sensor noise.

        Returns
        -------
        FieldFrame
        """
        if camera.depth_noise is not None and rng is None:
            raise SceneError("render: an RGB-D camera needs rng= for its depth noise")
        r = self._place(world_from_camera, camera)
        rgb = r.render_rgb(_CAMERA)
        depth, labels, geom_ids = r.render_depth_labels(_CAMERA)
        plant_ids = self._geom_plant[geom_ids]
        fruit_px = geom_ids[labels == self._fruit_label]
        visible = tuple(int(k) for k in np.unique(self._fruit_of_geom[fruit_px]) if k >= 0)
        noisy = (carmine_depth_noise(depth, labels, rng, camera.depth_noise)
                 if camera.depth_noise is not None else None)
        intr = self.scene.camera_intrinsics(_CAMERA, camera.width, camera.height)
        return FieldFrame(int(index), float(t_s), rgb, noisy, depth, labels, world_from_camera,
                          intr, row, plant_ids, visible, tuple(self.fruits[k] for k in visible))

    def fruit_silhouettes(self, world_from_camera: Pose,
                          camera: FieldCameraParams) -> NDArray[np.int32]:
        """Fruits rendered alone (nothing occludes them), as an index image.

        Returns
        -------
        (H, W) int32 ndarray
            Index into :attr:`fruits` of the nearest fruit at each pixel, -1 elsewhere.
        """
        r = self._place(world_from_camera, camera)
        _, _, geom_ids = r.render_depth_labels(_CAMERA, geomgroups=(pineapple.FRUIT_GROUP,))
        return self._fruit_of_geom[geom_ids]

    def close(self) -> None:
        """Free the renderers (idempotent)."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __enter__(self) -> FieldWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
