"""Pineapple field worlds: rows filmed by a ground robot, and the mock field of an RGB-D sequence.

Two layouts (:class:`FieldParams`):

``rows``
    Several parallel rows of plants along +x (row ``r`` at ``y ~ r * row_spacing_m``), on soil
    with dark mulch strips under the rows and weeds and stones between them, the set-up of the
    dissertation's segmentation experiments (4.3.1 young plants, 4.3.2 mature plants with fruit).
    :func:`row_pass` drives a ground robot's monocular camera (25 fps, 0.9 m high, looking down
    50 degrees at the row from its -y side) along one row. With the default camera and row
    spacing a pass over row ``r`` sees only row ``r``'s plants, so frames of different rows
    never share a plant: train on some rows, test on another, as 4.3.2 trains on rows 1, 2, 4, 5,
    6 and tests on row 3 (each frame's ``plant_ids`` lets a caller verify it).
``mock``
    The mock field of 6.3.1: a 4 m x 2 m bed, about 0.5 m tall, of leafy plants (mature without
    fruit, or young) with two fruits about 2 m apart (Table 6.1's fruits A and B), filmed by a
    hand-held PrimeSense Carmine 1.09 (640 x 480, 30 fps, 57.5 degrees horizontal field of view,
    0.35-1.4 m) on a smooth path past both fruits (:func:`handheld_pass`); depth is corrupted by
    :func:`sim.depth_noise.carmine_depth_noise`.

Frames and truth: every frame carries the RGB image, the exact depth, the noisy sensor depth (RGB-D
cameras only), the per-pixel label image (ids index :data:`FIELD_LABELS`), the index of the plant
seen at each pixel, ``world_from_camera`` (OpenCV camera axes: x right, y down, z forward; world
z up) and the intrinsics. :attr:`FieldWorld.fruits` holds each fruit's ellipsoid in the world frame
with its row and plant.

Every visual property is drawn from the ranges in :class:`FieldParams` (and its
:class:`~sim.pineapple.PineappleParams`) with one seed, split into independent streams (layout,
plants, light, ground clutter, robot motion), so one seed gives one field and identical frames.

The package's modules: :mod:`~sim.field.params` (:class:`FieldParams`,
:class:`FieldCameraParams`), :mod:`~sim.field.records` (:data:`FIELD_LABELS`, :class:`FieldFrame`,
:class:`PlantInfo`, :class:`LightInfo`), :mod:`~sim.field.world` (:class:`FieldWorld`),
:mod:`~sim.field.building` (:func:`build_field`) and :mod:`~sim.field.camera_paths`
(:func:`row_pass`, :func:`handheld_pass` and their poses). Everything public is importable from
``sim.field`` itself; pictures of the field are made by :mod:`sim.gallery`
(``python -m sim.gallery field``).
"""

from sim.field.building import build_field
from sim.field.camera_paths import (
    handheld_pass,
    handheld_poses,
    row_pass,
    row_poses,
    view_reach_m,
)
from sim.field.params import FieldCameraParams, FieldLayout, FieldLight, FieldParams
from sim.field.records import FIELD_LABELS, FieldFrame, LightInfo, PlantInfo
from sim.field.world import FieldWorld

__all__ = [
    "FIELD_LABELS",
    "FieldCameraParams",
    "FieldFrame",
    "FieldLayout",
    "FieldLight",
    "FieldParams",
    "FieldWorld",
    "LightInfo",
    "PlantInfo",
    "build_field",
    "handheld_pass",
    "handheld_poses",
    "row_pass",
    "row_poses",
    "view_reach_m",
]
