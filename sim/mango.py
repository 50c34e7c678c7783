"""Mango canopies imaged at night under lamps: the image sets of dissertation chapter 5.

The world (5.2.1): a row of mango trees (:mod:`sim.mango_tree`) with intermeshing canopies, a
camera on a utility vehicle driven along the inter-row at a fixed distance from the trunks (2 m
or 4 m), and a frame around the camera carrying four or eight LED spotlights. Images are taken
after sunset: no sun, no ambient light, no headlight, a black sky; only the lamps light the
trees, and their light falls off with distance, so fruit deep in the canopy, on its margins and
on neighbouring trees are dimmer. The exposure (f-stop, 5.2.1: "-2 f-stop") scales the lamps'
brightness by ``2 ** (stops + 2)`` before the renderer clips colours at 1, as a sensor
saturates.

Shadows are off: the lamps sit beside the camera, so the shadows they cast fall mostly behind
the objects that cast them, out of the camera's view, and shadow mapping costs much on Mesa's
software renderer.

Resolution: the Canon 50D's native frame is 4752 x 3168 (5.2.1). Images are rendered at a
fraction of it, :attr:`MangoImagingParams.scale` = rendered width / 4752; every pixel-based
parameter is given at native resolution and multiplied by ``scale`` (areas by ``scale**2``).
The default is 1188 x 792 (scale 1/4). Measured on the 2-core CI machine with Mesa llvmpipe
(``benchmarks/bench_mango.py``), the two render passes (RGB, segmentation) take 0.10-0.16 s
at 1188 x 792 and 0.10 s at 720 x 480 for an Orchard 1 image (0.19-0.25 s for 4 m views of
Orchard 2), and a whole image with its scene build and truth takes about 0.9-1.3 s (0.9 s at
720 x 480): building the five trees dominates, so the quarter frame costs little more than
720 x 480 (scale 0.1515, the resolution Method C used, 5.4, :meth:`MangoImagingParams.method_c`)
and keeps four times the pixels on small, occluded fruit.

Ground truth per image (:class:`MangoImage`): the per-pixel fruit-id image (0 = no fruit, k =
fruit k) from MuJoCo's segmentation pass (geom ids mapped to fruit ids), the per-pixel class
image (:data:`MANGO_CLASSES`), and for every fruit whose outline falls in the frame a
:class:`MangoFruitTruth`. Its unoccluded size ``full_px`` is computed *analytically*: the
perspective image of an ellipsoid is the conic ``C* = P Q* P^T`` (``Q*`` the dual quadric,
``P = K [R | t]``), rasterised at the pixel centres and clipped to the frame. This is exact for
the ellipsoid (MuJoCo draws a slightly smaller inscribed polygon), needs no extra render pass,
and is not disturbed by other fruit of a bunch, which a "fruit alone" pass would still let
occlude each other.

The visibility rule (:func:`counted`) is what a careful human counting fruit in the image
would do (5.2.3): count every fruit, on any tree, in the foreground or background, that shows at
least a quarter of its outline, covers enough pixels to be recognised at native resolution, and
is lit well enough to be seen. See :class:`MangoImagingParams`.

The image sets (:data:`MANGO_SETS`, :func:`image_set`) mirror Table 5.1 and 5.2.2: the same
trees on another night, other trees of the same orchard, another orchard with larger trees,
the camera farther from the trunk, eight lamps instead of four, and another aperture with
larger, more blushed fruit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import find_objects

from algorithms.checks import (
    BYTE,
    IMAGE_SIDE,
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    POSITIVE,
    Interval,
    validated,
)
from algorithms.types import Ellipsoid, Pose
from sim.errors import SceneError
from sim.mango_tree import FruitInfo, MangoTreeParams, add_mango_tree
from sim.orbit_scene import look_at
from sim.render import Renderer, RenderOptions
from sim.scene import Scene, SceneBuilder
from sim.textures import orchard_ground_texture

__all__ = [
    "MANGO_CLASSES",
    "MANGO_SETS",
    "NATIVE_SIZE",
    "MangoFruitTruth",
    "MangoImage",
    "MangoImagingParams",
    "MangoSetSpec",
    "counted",
    "image_set",
    "projected_ellipse_mask",
    "render_tree_image",
    "set_table",
]

MANGO_CLASSES: tuple[str, ...] = ("none", "fruit", "leaf", "wood", "sign")
"""Pixel classes of :attr:`MangoImage.classes`; a pixel's class id is its index here. ``none``:
sky or ground (background); ``fruit``: fruit skin; ``leaf``; ``wood``: trunk, branches, twigs
and fruit stalks; ``sign``: the white tree-number signs."""

NATIVE_SIZE: tuple[int, int] = (4752, 3168)
"""Native ``(width, height)`` of the Canon 50D images (5.2.1)."""

#: Scene labels: the classes plus the ground, which :attr:`MangoImage.classes` maps to "none".
_SCENE_LABELS = ("fruit", "leaf", "wood", "sign", "ground")
_CAMERA = "cam"
_RIG = "rig"
#: Offset of tree indices in seed spawn keys (which must be non-negative; neighbours of tree 0
#: have indices -1 and -2).
_TREE_KEY = 16


# --------------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(width=IMAGE_SIDE, height=IMAGE_SIDE,
           hfov_deg=Interval(0.0, 180.0,
           low_open=True, high_open=True),
           camera_distance_m=POSITIVE, lamps=NON_NEGATIVE_INT, camera_height_m=POSITIVE,
           lamp_frame_m=NON_NEGATIVE, lamp_cutoff_deg=Interval(0.0, 180.0),
           lamp_exponent=NON_NEGATIVE, lamp_diffuse=NON_NEGATIVE, lamp_attenuation=NON_NEGATIVE,
           night_exposure_jitter_stops=NON_NEGATIVE, image_exposure_jitter_stops=NON_NEGATIVE,
           lamp_aim_jitter_deg=NON_NEGATIVE, position_jitter_m=NON_NEGATIVE,
           min_visible_px_native=NON_NEGATIVE, min_mean_luma=BYTE)
class MangoImagingParams:
    """The night imaging rig and the counting rule (dissertation 5.2.1, 5.2.3).

    Attributes
    ----------
    width, height : int
        Rendered image size; keep the native 3:2 aspect. Default 1188 x 792, a quarter of the
        native 4752 x 3168 (5.2.1).
    hfov_deg : float
        Horizontal field of view. The 28-135 mm zoom's setting is not reported; 70 degrees
        makes a whole Orchard 1 canopy fill the frame from 2 m (5.2.2) and gives fruit at the
        canopy front diameters of about 150-300 native pixels, the range of Method B's
        ``Dmin``-``Dmax`` and ``Rm`` (Table 5.3).
    camera_distance_m : float
        Distance from the camera to the row's trunk line (2 or 4 m, 5.2.1).
    camera_height_m : float
        Height of the camera on the vehicle; the optical axis is horizontal, square to the row.
    lamps : int
        Spotlights on the frame around the camera: 4 (2011) or 8 (2012 on), 5.2.1.
    lamp_frame_m : (float, float)
        Half width and half height of the lamp frame; four lamps sit at its corners, eight add
        the mid-points of its edges.
    lamp_cutoff_deg, lamp_exponent : float
        Spotlight cone half angle and fall-off exponent (6 x 3 W LED floods).
    lamp_diffuse : float
        Each lamp's diffuse intensity at exposure -2 stops, before distance attenuation.
    lamp_attenuation : (float, float, float)
        MuJoCo's constant, linear and quadratic distance attenuation.
    exposure_stops : float
        Exposure relative to the camera's metered value; the lamps' brightness is scaled by
        ``2 ** (exposure_stops + 2)``. 5.2.1: "-2 f-stop".
    night_exposure_jitter_stops : float
        Per night: standard deviation of an exposure offset (battery charge, lamp warm-up).
    image_exposure_jitter_stops : float
        Per image: standard deviation of an exposure offset.
    lamp_aim_jitter_deg : float
        Per night: standard deviation of each lamp's aim (lamps are remounted each night).
    position_jitter_m : float
        Per image: standard deviation of the vehicle's stop along the row and of its distance.
    min_visible_fraction : float
        Counting rule: a fruit is counted when at least this share of its outline is visible.
    min_visible_px_native : float
        Counting rule: and it covers at least this many pixels at native resolution (a disc of
        about 22 native pixels across, 5.5 px at 1188 x 792), times ``scale ** 2``.
    min_mean_luma : float
        Counting rule: and the mean luma (0.299 R + 0.587 G + 0.114 B, 0-255) of its visible
        pixels is at least this: dimly lit fruit on the canopy margin and in the background are
        the ones people disagree on (5.2.3) and miss.
    """

    width: int = 1188
    height: int = 792
    hfov_deg: float = 70.0
    camera_distance_m: float = 2.0
    camera_height_m: float = 1.5
    lamps: int = 4
    lamp_frame_m: tuple[float, float] = (0.5, 0.35)
    lamp_cutoff_deg: float = 50.0
    lamp_exponent: float = 3.0
    lamp_diffuse: float = 0.45
    lamp_attenuation: tuple[float, float, float] = (0.3, 0.25, 0.12)
    exposure_stops: float = -2.0
    night_exposure_jitter_stops: float = 0.15
    image_exposure_jitter_stops: float = 0.05
    lamp_aim_jitter_deg: float = 3.0
    position_jitter_m: float = 0.08
    min_visible_fraction: float = 0.25
    min_visible_px_native: float = 400.0
    min_mean_luma: float = 25.0

    @classmethod
    def method_c(cls, **overrides: object) -> MangoImagingParams:
        """720 x 480, the resolution Method C ran at (5.4)."""
        kw: dict = {"width": 720, "height": 480}
        kw.update(overrides)
        return cls(**kw)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise SceneError(f"MangoImagingParams: expected a positive image size, got "
                             f"{self.width} x {self.height}")
        if abs(self.width / self.height - 1.5) > 0.02:
            raise SceneError(f"MangoImagingParams: expected the native 3:2 aspect, got "
                             f"{self.width} x {self.height}")
        if self.lamps not in (4, 8):
            raise SceneError(f"MangoImagingParams.lamps: expected 4 or 8 (5.2.1), got "
                             f"{self.lamps}")
        if not 1 < self.hfov_deg < 170:
            raise SceneError(f"MangoImagingParams.hfov_deg: expected (1, 170), got "
                             f"{self.hfov_deg}")
        if self.camera_distance_m <= 0.5:
            raise SceneError(f"MangoImagingParams.camera_distance_m: expected > 0.5, got "
                             f"{self.camera_distance_m}")
        if not 0 <= self.min_visible_fraction <= 1:
            raise SceneError(f"MangoImagingParams.min_visible_fraction: expected [0, 1], got "
                             f"{self.min_visible_fraction}")

    @property
    def scale(self) -> float:
        """Rendered width / native width (4752)."""
        return self.width / NATIVE_SIZE[0]

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view of the square-pixel camera."""
        half = math.atan(math.tan(math.radians(self.hfov_deg) / 2) * self.height / self.width)
        return math.degrees(2 * half)

    @property
    def min_visible_px(self) -> float:
        """The counting rule's minimum area at the rendered resolution, pixels."""
        return self.min_visible_px_native * self.scale ** 2


def _bigger_trees() -> MangoTreeParams:
    """Orchard 2 (Sets 3, 3A, 3B): larger trees; from 2 m the image misses part of the canopy."""
    return MangoTreeParams(spacing_m=2.7, canopy_radius_m=(1.25, 1.45),
                           canopy_bottom_m=(0.6, 0.8), canopy_top_m=(3.2, 3.6),
                           trunk_height_m=(0.5, 0.7), trunk_radius_m=(0.1, 0.14),
                           main_branches=(4, 6), shoots=(220, 270), fruit_count=(55, 95))


def _blushed_trees() -> MangoTreeParams:
    """Orchard 3 (Sets 4, 4A): larger trees carrying larger, more blushed fruit (5.3.2)."""
    return MangoTreeParams(spacing_m=2.5, canopy_radius_m=(1.15, 1.35), canopy_top_m=(2.9, 3.3),
                           trunk_radius_m=(0.09, 0.13), shoots=(190, 240), fruit_count=(45, 80),
                           fruit_length_m=(0.10, 0.13), blush_probability=0.8,
                           blush_extent=(0.25, 0.55))


@dataclass(frozen=True, kw_only=True)
class MangoSetSpec:
    """One image set of Table 5.1, as this testbed renders it.

    Sets that share ``orchard`` and ``tree_block`` image the same trees (the same seed gives the
    same trees); sets that share ``orchard`` and ``night`` share the night's lamp aim and
    exposure offset.

    Attributes
    ----------
    name : str
        ``"calibration"``, ``"0"``, ``"1"``, ``"2"``, ``"3"``, ``"3A"``, ``"3B"``, ``"4"``,
        ``"4A"``.
    description : str
        What the set varies relative to the Calibration Set (5.2.2).
    season : int
        Year of collection (eight lamps from 2012 on, 5.2.1).
    orchard : int
        1 (Calibration orchard), 2 (larger trees), 3 (larger, more blushed fruit).
    night : int
        Night of collection within the orchard.
    tree_block : int
        Which trees of the orchard: block ``k`` holds trees ``1000 k, 1000 k + 1, ...``.
    side : float
        The camera's side of the row: -1 for the side the signs face, +1 for the other.
    camera_distance_m : float
    lamps : int
    exposure_stops : float
    whole_canopy : bool
        Whether one image holds a whole canopy (Table 5.1's proportion of canopy imaged).
    trees : MangoTreeParams
    default_images : int
        Images :func:`image_set` renders when not told otherwise (one per tree): 20. 5.2.5
        scored sensitivity, FER and F1 on the first 20 images of the larger sets (0, 2, 3, 3A,
        3B) and on all of the smaller ones (calibration, 1, 4, 4A), whose sizes Table 5.1's
        text does not give; 20 for those too. With 8 calibration images method B's calibrated
        count bias varied from orchard to orchard by 20 % (seeds 1-3; see the README).
    """

    name: str
    description: str
    season: int
    orchard: int
    night: int
    tree_block: int
    side: float
    camera_distance_m: float
    lamps: int
    exposure_stops: float
    whole_canopy: bool
    trees: MangoTreeParams = field(default_factory=MangoTreeParams)
    default_images: int = 20


MANGO_SETS: dict[str, MangoSetSpec] = {s.name: s for s in (
    MangoSetSpec(name="calibration", description="reference: Orchard 1, night 1, 2 m, 4 lamps",
                 season=2011, orchard=1, night=1, tree_block=0, side=-1.0,
                 camera_distance_m=2.0, lamps=4, exposure_stops=-2.0, whole_canopy=True),
    MangoSetSpec(name="0", description="same night and conditions as calibration; the same "
                 "trees imaged from the other side of the row", season=2011, orchard=1,
                 night=1, tree_block=0, side=1.0, camera_distance_m=2.0, lamps=4,
                 exposure_stops=-2.0, whole_canopy=True),
    MangoSetSpec(name="1", description="same trees and side as calibration, another night",
                 season=2011, orchard=1, night=2, tree_block=0, side=-1.0,
                 camera_distance_m=2.0, lamps=4, exposure_stops=-2.0, whole_canopy=True),
    MangoSetSpec(name="2", description="other trees of the same orchard, same night as "
                 "calibration", season=2011, orchard=1, night=1, tree_block=1, side=-1.0,
                 camera_distance_m=2.0, lamps=4, exposure_stops=-2.0, whole_canopy=True),
    MangoSetSpec(name="3", description="another season and orchard; larger trees, canopy "
                 "partly out of frame", season=2012, orchard=2, night=1, tree_block=0,
                 side=-1.0, camera_distance_m=2.0, lamps=4, exposure_stops=-2.0,
                 whole_canopy=False, trees=_bigger_trees()),
    MangoSetSpec(name="3A", description="trees of set 3 from 4 m: whole canopy, smaller fruit "
                 "in pixels", season=2012, orchard=2, night=1, tree_block=0, side=-1.0,
                 camera_distance_m=4.0, lamps=4, exposure_stops=-2.0, whole_canopy=True,
                 trees=_bigger_trees()),
    MangoSetSpec(name="3B", description="trees of set 3 with eight lamps instead of four "
                 "(another night)", season=2012, orchard=2, night=2, tree_block=0, side=-1.0,
                 camera_distance_m=2.0, lamps=8, exposure_stops=-2.0, whole_canopy=False,
                 trees=_bigger_trees()),
    MangoSetSpec(name="4", description="another season and orchard, eight lamps, another "
                 "aperture (-3 stops: assumed; the chapter gives no value); larger, more "
                 "blushed fruit", season=2013, orchard=3, night=1, tree_block=0, side=-1.0,
                 camera_distance_m=2.0, lamps=8, exposure_stops=-3.0, whole_canopy=False,
                 trees=_blushed_trees()),
    MangoSetSpec(name="4A", description="trees of set 4 from 4 m: whole canopy", season=2013,
                 orchard=3, night=1, tree_block=0, side=-1.0, camera_distance_m=4.0, lamps=8,
                 exposure_stops=-3.0, whole_canopy=True, trees=_blushed_trees()),
)}
"""The image sets of Table 5.1 (5.2.2), by name."""


def set_table() -> list[dict[str, object]]:
    """:data:`MANGO_SETS` as rows of plain values (for reports), tree parameters left out."""
    rows = []
    for spec in MANGO_SETS.values():
        row = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)
               if f.name != "trees"}
        row["fruit_length_m"] = spec.trees.fruit_length_m
        row["canopy_radius_m"] = spec.trees.canopy_radius_m
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------------------
# records
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MangoFruitTruth:
    """Ground truth of one fruit in one image.

    Attributes
    ----------
    id : int
        The fruit's value in :attr:`MangoImage.fruit_ids` (1, 2, ...; unique within the image).
    visible_px : int
        Pixels where the fruit is seen (equals ``(fruit_ids == id).sum()``).
    full_px : int
        Pixels its unoccluded outline covers in the frame (analytic projection, module notes).
    visible_fraction : float
        ``visible_px / full_px``, clipped to [0, 1].
    centre_xy : (float, float) or None
        Mean pixel position ``(x, y)`` of the visible region (OpenCV pixel centres); None when
        nothing is visible.
    ellipse : (cx, cy, a, b, angle_deg) or None
        ``cv2.fitEllipse`` on the outer contour points of the visible region (all its pieces
        together, so a fruit split by a leaf gets one ellipse): centre, semi-axes ``a >= b`` in
        pixels and the angle of the ``a`` axis from the image x axis towards y, degrees. None
        with fewer than five contour points.
    in_bunch : bool
    bunch_id : int or None
        Unique within the image; None for a single fruit.
    counted : bool
        Whether the visibility rule (:func:`counted`) counts it.
    tree : int
        Index of the tree carrying it (the number on that tree's sign).
    """

    id: int
    visible_px: int
    full_px: int
    visible_fraction: float
    centre_xy: tuple[float, float] | None
    ellipse: tuple[float, float, float, float, float] | None
    in_bunch: bool
    bunch_id: int | None
    counted: bool
    tree: int = -1


@dataclass(frozen=True, eq=False)
class MangoImage:
    """One night image of a mango canopy with its ground truth.

    Attributes
    ----------
    name : str
        ``"<set>/<index>"``.
    rgb : (H, W, 3) uint8 ndarray
    fruit_ids : (H, W) int32 ndarray
        0 = no fruit, k = the fruit whose :attr:`MangoFruitTruth.id` is k.
    classes : (H, W) uint8 ndarray
        Index into :data:`MANGO_CLASSES` per pixel.
    fruits : tuple of MangoFruitTruth
        Every fruit whose outline falls in the frame (visible or not), by id.
    true_count : int
        Number of counted fruit: the image's manual count.
    scale : float
        Rendered width / 4752.
    set_name : str
    camera_distance_m : float
    lamps : int
    exposure_stops : float
        The exposure actually used (set value plus night and image offsets).
    tree : int
        The tree the camera faces.
    world_from_camera : Pose
        OpenCV camera axes (x right, y down, z forward), world z up.
    """

    name: str
    rgb: NDArray[np.uint8]
    fruit_ids: NDArray[np.int32]
    classes: NDArray[np.uint8]
    fruits: tuple[MangoFruitTruth, ...]
    true_count: int
    scale: float
    set_name: str
    camera_distance_m: float
    lamps: int
    exposure_stops: float = -2.0
    tree: int = 0
    world_from_camera: Pose | None = None

    def __post_init__(self) -> None:
        h, w = self.fruit_ids.shape
        if self.rgb.shape != (h, w, 3) or self.rgb.dtype != np.uint8:
            raise SceneError(f"MangoImage.rgb: expected ({h}, {w}, 3) uint8, got "
                             f"{self.rgb.shape} {self.rgb.dtype}")
        if self.classes.shape != (h, w) or self.classes.dtype != np.uint8:
            raise SceneError(f"MangoImage.classes: expected ({h}, {w}) uint8, got "
                             f"{self.classes.shape} {self.classes.dtype}")
        if self.fruit_ids.dtype != np.int32:
            raise SceneError(f"MangoImage.fruit_ids: expected int32, got {self.fruit_ids.dtype}")


# --------------------------------------------------------------------------------------------
# the counting rule and the analytic projection
# --------------------------------------------------------------------------------------------


def counted(visible_px: int, visible_fraction: float, mean_luma: float,
            imaging: MangoImagingParams) -> bool:
    """The visibility rule of a careful human counting fruit in an image.

    A fruit is counted when ``visible_fraction >= min_visible_fraction`` (0.25), ``visible_px
    >= min_visible_px_native * scale**2`` (400 native pixels) and the mean luma of its visible
    pixels ``>= min_mean_luma`` (25 of 255). References: 5.2.3 (every fruit, on any tree;
    uncertainty around dim fruit on the canopy margin and around highly occluded fruit).
    """
    return bool(visible_fraction >= imaging.min_visible_fraction
                and visible_px >= imaging.min_visible_px
                and mean_luma >= imaging.min_mean_luma)


def projected_ellipse_mask(ellipsoid: Ellipsoid, world_from_camera: Pose,
                           K: NDArray[np.float64], width: int, height: int  # noqa: N803
                           ) -> tuple[NDArray[np.bool_], tuple[int, int]] | None:
    """The pixels inside the perspective image of an ellipsoid.

    Parameters
    ----------
    ellipsoid : Ellipsoid
        World frame.
    world_from_camera : Pose
        OpenCV camera axes.
    K : (3, 3) float ndarray
        Intrinsics, pixel centres at integer coordinates.
    width, height : int

    Returns
    -------
    (mask, (x0, y0)) or None
        ``mask`` is a boolean image of the bounding box clipped to the frame, whose top-left
        pixel is ``(x0, y0)``; None when the outline misses the frame or the ellipsoid is not
        wholly in front of the camera.

    Notes
    -----
    With ``Q* = H diag(a^2, b^2, c^2, -1) H^T`` (``H`` = world_from_ellipsoid) and ``P = K [R |
    t]`` (camera_from_world), the outline is the conic whose dual is ``C* = P Q* P^T``; a pixel
    centre ``x`` lies inside when ``x^T C x`` has the sign it has at the ellipse centre.
    """
    cam_from_world = world_from_camera.inverse()
    r, t = cam_from_world.rotation, cam_from_world.translation
    centre_c = r @ ellipsoid.center + t
    reach = float(np.max(ellipsoid.semi_axes))
    if centre_c[2] - reach <= 0.02:
        return None
    h = np.eye(4)
    h[:3, :3] = ellipsoid.rotation
    h[:3, 3] = ellipsoid.center
    q_dual = h @ np.diag([*(ellipsoid.semi_axes ** 2), -1.0]) @ h.T
    p = K @ np.hstack([r, t[:, None]])
    c_dual = p @ q_dual @ p.T
    c_dual /= np.abs(c_dual[2, 2])
    # tangent lines x = u, y = v give the bounding box
    bounds = []
    for i in (0, 1):
        disc = c_dual[i, 2] ** 2 - c_dual[i, i] * c_dual[2, 2]
        if disc < 0:
            return None
        root = math.sqrt(disc)
        lo = (c_dual[i, 2] - root) / c_dual[2, 2]
        hi = (c_dual[i, 2] + root) / c_dual[2, 2]
        bounds.append((min(lo, hi), max(lo, hi)))
    x0, x1 = max(0, math.ceil(bounds[0][0])), min(width - 1, math.floor(bounds[0][1]))
    y0, y1 = max(0, math.ceil(bounds[1][0])), min(height - 1, math.floor(bounds[1][1]))
    if x1 < x0 or y1 < y0:
        return None
    conic = np.linalg.inv(c_dual)
    centre_px = c_dual[:2, 2] / c_dual[2, 2]
    ch = np.array([*centre_px, 1.0])
    sign = -1.0 if ch @ conic @ ch > 0 else 1.0
    xs = np.arange(x0, x1 + 1, dtype=np.float64)[None, :]
    ys = np.arange(y0, y1 + 1, dtype=np.float64)[:, None]
    val = (conic[0, 0] * xs * xs + 2 * conic[0, 1] * xs * ys + conic[1, 1] * ys * ys
           + 2 * conic[0, 2] * xs + 2 * conic[1, 2] * ys + conic[2, 2])
    return sign * val <= 0, (x0, y0)


def _fit_ellipse(mask: NDArray[np.bool_]) -> tuple[float, float, float, float, float] | None:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    pts = np.concatenate(contours).reshape(-1, 2)
    if len(pts) < 5 or mask.shape[0] < 3 or mask.shape[1] < 3:
        return None   # a line of pixels: fitEllipse is degenerate (and not reproducible)
    (cx, cy), (w, h), ang = cv2.fitEllipse(pts)
    a, b = 0.5 * w, 0.5 * h
    if min(a, b) < 0.5:
        return None
    if b > a:
        a, b, ang = b, a, ang + 90.0
    return float(cx), float(cy), float(a), float(b), float(ang % 180.0)


# --------------------------------------------------------------------------------------------
# the world of one image
# --------------------------------------------------------------------------------------------


def _lamp_offsets(lamps: int, frame: tuple[float, float]) -> list[tuple[float, float]]:
    hx, hy = frame
    corners = [(-hx, -hy), (hx, -hy), (-hx, hy), (hx, hy)]
    if lamps == 4:
        return corners
    return corners + [(-hx, 0.0), (hx, 0.0), (0.0, -hy), (0.0, hy)]


@dataclass
class _Night:
    exposure_offset: float
    aim: NDArray[np.float64]      # (8, 2) lamp aim offsets, radians
    power: NDArray[np.float64]    # (8,) relative lamp output


def _night(seed: int, orchard: int, night: int, imaging: MangoImagingParams) -> _Night:
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(orchard, 1, night)))
    return _Night(float(rng.normal(0, imaging.night_exposure_jitter_stops)),
                  rng.normal(0, math.radians(imaging.lamp_aim_jitter_deg), (8, 2)),
                  rng.uniform(0.92, 1.08, 8))


def _tree_rng(seed: int, orchard: int, tree: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(
        seed, spawn_key=(orchard, 0, tree + _TREE_KEY)))


def _tree_x(seed: int, orchard: int, tree: int, spacing: float, origin: int = 0) -> float:
    jitter = np.random.default_rng(np.random.SeedSequence(
        seed, spawn_key=(orchard, 2, tree + _TREE_KEY)))
    # trees of another block (index 1000 b + i) are other trees, drawn from their own streams,
    # but placed from ``origin`` (the block's first tree): 1800 m away, MuJoCo's near plane
    # (relative to the scene's extent) grew to metres and set 2 rendered black
    return (tree - origin) * spacing + float(jitter.normal(0, 0.06 * spacing))


def _build(seed: int, spec: MangoSetSpec, tree: int, imaging: MangoImagingParams,
           night: _Night, exposure_stops: float
           ) -> tuple[Scene, list[tuple[int, FruitInfo]]]:
    """The scene around ``tree``: it and two neighbours on each side, ground, lamps, camera."""
    b = SceneBuilder(f"mango_o{spec.orchard}_t{tree}", labels=_SCENE_LABELS,
                     offscreen_size=(imaging.width, imaging.height))
    b.spec.visual.headlight.active = 0
    b.spec.visual.headlight.ambient = [0.0, 0.0, 0.0]
    b.spec.visual.headlight.diffuse = [0.0, 0.0, 0.0]
    b.spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    b.spec.visual.map.znear = 0.005
    params = spec.trees
    ground_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(spec.orchard, 3)))
    mat = b.add_image_material("ground", orchard_ground_texture(ground_rng), repeat=(12.0, 12.0))
    origin = 1000 * spec.tree_block
    x_c = _tree_x(seed, spec.orchard, tree, params.spacing_m, origin)
    b.add_geom(b.world, name="ground", label="ground", type=mujoco.mjtGeom.mjGEOM_PLANE,
               size=[20.0, 20.0, 0.1], pos=[x_c, 0.0, 0.0], material=mat, contype=0,
               conaffinity=0)
    fruits: list[tuple[int, FruitInfo]] = []
    for k in range(tree - 2, tree + 3):
        x = _tree_x(seed, spec.orchard, k, params.spacing_m, origin)
        build = add_mango_tree(b, f"t{k - tree + 2}", [x, 0.0], _tree_rng(seed, spec.orchard, k),
                               params, sign_number=k % 1000 + 1, sign_side=-1.0)
        fruits += [(k, f) for f in build.fruits]
    rig = b.add_body(b.world, name=_RIG, mocap=True, pos=[x_c, -2.0, 1.5])
    rig.add_camera(name=_CAMERA, fovy=imaging.fovy_deg)
    gain = 2.0 ** (exposure_stops + 2.0)
    aim_dist = imaging.camera_distance_m
    for i, (ox, oy) in enumerate(_lamp_offsets(imaging.lamps, imaging.lamp_frame_m)):
        # MuJoCo camera frame: x right, y up, looking along -z; lamps toe in towards the trunk
        d = np.array([-ox, -oy, -aim_dist])
        d /= np.linalg.norm(d)
        d = d + np.array([night.aim[i, 0], night.aim[i, 1], 0.0])
        level = imaging.lamp_diffuse * gain * night.power[i]
        rig.add_light(name=f"lamp{i}", type=mujoco.mjtLightType.mjLIGHT_SPOT,
                      pos=[ox, oy, 0.0], dir=(d / np.linalg.norm(d)).tolist(),
                      cutoff=imaging.lamp_cutoff_deg, exponent=imaging.lamp_exponent,
                      diffuse=[level, level, level * 0.97], ambient=[0.0, 0.0, 0.0],
                      specular=[0.3 * gain] * 3, attenuation=list(imaging.lamp_attenuation),
                      castshadow=False)
    return b.compile(), fruits


def render_tree_image(seed: int, spec: MangoSetSpec, tree: int,
                      imaging: MangoImagingParams | None = None, *, index: int = 0
                      ) -> MangoImage:
    """Render the image of one tree of a set, with its ground truth.

    Parameters
    ----------
    seed : int
        The orchard's seed: trees, night and vehicle stops are drawn from it.
    spec : MangoSetSpec
    tree : int
        Tree index in the orchard (the sign shows ``tree % 1000 + 1``).
    imaging : MangoImagingParams, optional
        Image size and counting rule; ``camera_distance_m``, ``lamps`` and ``exposure_stops``
        are taken from ``spec``.
    index : int
        Image number within the set (names the image).

    Returns
    -------
    MangoImage
    """
    base = imaging or MangoImagingParams()
    imaging = dataclasses.replace(base, camera_distance_m=spec.camera_distance_m,
                                  lamps=spec.lamps, exposure_stops=spec.exposure_stops)
    night = _night(seed, spec.orchard, spec.night, imaging)
    stop_rng = np.random.default_rng(np.random.SeedSequence(
        seed, spawn_key=(spec.orchard, 4, spec.night, int(spec.side > 0), tree + _TREE_KEY,
                         int(round(spec.camera_distance_m * 100)))))
    exposure = (imaging.exposure_stops + night.exposure_offset
                + float(stop_rng.normal(0, imaging.image_exposure_jitter_stops)))
    scene, fruits = _build(seed, spec, tree, imaging, night, exposure)
    x_c = _tree_x(seed, spec.orchard, tree, spec.trees.spacing_m, 1000 * spec.tree_block)
    dx, dd = stop_rng.normal(0, imaging.position_jitter_m, 2)
    side = 1.0 if spec.side > 0 else -1.0
    eye = np.array([x_c + dx, side * (imaging.camera_distance_m + dd), imaging.camera_height_m])
    world_from_camera = look_at(eye, eye + np.array([0.0, -side, 0.0]))
    renderer = Renderer(scene, imaging.width, imaging.height, RenderOptions(skybox=False))
    try:
        scene.place_camera_rig(_RIG, _CAMERA, world_from_camera)
        rgb = renderer.render_rgb(_CAMERA)
        _, labels, geom_ids = renderer.render_depth_labels(_CAMERA)
    finally:
        renderer.close()
    intr = scene.camera_intrinsics(_CAMERA, imaging.width, imaging.height)
    return _truth(f"{spec.name}/{index}", rgb, labels, geom_ids, scene, fruits, intr.K,
                  world_from_camera, imaging, spec, exposure, tree)


def _truth(name: str, rgb: NDArray[np.uint8], labels: NDArray[np.int32],
           geom_ids: NDArray[np.int32], scene: Scene, fruits: list[tuple[int, FruitInfo]],
           K: NDArray[np.float64], world_from_camera: Pose,  # noqa: N803
           imaging: MangoImagingParams, spec: MangoSetSpec, exposure: float,
           tree: int) -> MangoImage:
    h, w = labels.shape
    fruit_of_geom = np.zeros(scene.model.ngeom + 1, np.int32)   # index -1 -> 0
    for k, (_, f) in enumerate(fruits):
        fruit_of_geom[scene.model.geom(f.geom).id] = k + 1
    fruit_ids = fruit_of_geom[geom_ids]
    # scene label ids are (none, fruit, leaf, wood, sign, ground); ground -> none
    classes = np.array([0, 1, 2, 3, 4, 0], np.uint8)[labels]
    luma = rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    counts = np.bincount(fruit_ids.ravel(), minlength=len(fruits) + 1)
    luma_sum = np.bincount(fruit_ids.ravel(), weights=luma.ravel(), minlength=len(fruits) + 1)
    boxes = find_objects(fruit_ids, max_label=len(fruits))
    bunch_key: dict[tuple[int, int], int] = {}
    truths = []
    for k, (t, f) in enumerate(fruits):
        fid = k + 1
        proj = projected_ellipse_mask(f.ellipsoid, world_from_camera, K, w, h)
        full = int(proj[0].sum()) if proj is not None else 0
        vis = int(counts[fid])
        if full == 0 and vis == 0:
            continue
        full = max(full, vis)   # guards a few pixels of rasterisation difference on tiny fruit
        frac = min(1.0, vis / full) if full else 0.0
        centre = ellipse = None
        if vis:
            box = boxes[fid - 1]
            y0, x0 = box[0].start, box[1].start
            mask = fruit_ids[box] == fid
            ys, xs = np.nonzero(mask)
            centre = (float(xs.mean() + x0), float(ys.mean() + y0))
            e = _fit_ellipse(mask)
            if e is not None:
                ellipse = (e[0] + float(x0), e[1] + float(y0), e[2], e[3], e[4])
        bunch = None
        if f.bunch is not None:
            bunch = bunch_key.setdefault((t, f.bunch), len(bunch_key))
        mean_luma = float(luma_sum[fid] / vis) if vis else 0.0
        truths.append(MangoFruitTruth(fid, vis, full, float(frac), centre, ellipse,
                                      bunch is not None, bunch,
                                      counted(vis, frac, mean_luma, imaging), t % 1000 + 1))
    return MangoImage(name, rgb, fruit_ids.astype(np.int32), classes, tuple(truths),
                      sum(t.counted for t in truths), imaging.scale, spec.name,
                      imaging.camera_distance_m, imaging.lamps, float(exposure), tree % 1000 + 1,
                      world_from_camera)


def image_set(name: str, seed: int, images: int | None = None, *,
              imaging: MangoImagingParams | None = None,
              progress: Callable[[int, int], None] | None = None) -> list[MangoImage]:
    """Render an image set of Table 5.1.

    Parameters
    ----------
    name : str
        A key of :data:`MANGO_SETS`: ``"calibration"``, ``"0"``, ``"1"``, ``"2"``, ``"3"``,
        ``"3A"``, ``"3B"``, ``"4"``, ``"4A"``.
    seed : int
        The orchards' seed. With the same seed, sets that image the same trees
        (:class:`MangoSetSpec`) see identical trees; the same call gives identical images.
    images : int, optional
        Number of images (one per consecutive tree); default ``MangoSetSpec.default_images``.
    imaging : MangoImagingParams, optional
        Image size and counting rule (default 1188 x 792).
    progress : callable, optional
        Called as ``progress(done, total)`` after each image.

    Returns
    -------
    list of MangoImage

    References
    ----------
    Dissertation 5.2.1 (image collection), 5.2.2 and Table 5.1 (image sets).
    """
    if name not in MANGO_SETS:
        raise SceneError(f"no mango image set {name!r}; available: {list(MANGO_SETS)}")
    spec = MANGO_SETS[name]
    n = spec.default_images if images is None else int(images)
    if n < 0:
        raise SceneError(f"image_set: expected images >= 0, got {images}")
    out = []
    for i in range(n):
        out.append(render_tree_image(seed, spec, 1000 * spec.tree_block + i, imaging, index=i))
        if progress is not None:
            progress(i + 1, n)
    return out
