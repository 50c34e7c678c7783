"""The pursuit world: an AR.Drone, a walking person, scenes with occluders, sensors and truth.

:class:`PursuitWorld` advances the simulation one firmware step (200 Hz) at a time, emits navdata
samples as they arrive, renders the front camera when a frame is due (or, in box-sensor mode,
projects the target's box without rendering, as the dissertation's own simulation did), and gives
the ground truth of every camera frame as a separate :class:`FrameTruth` record.

Scenes: ``park`` (grass, trees, benches, paths and blob shadows), ``room`` (a large indoor room
with furniture and pillars) and ``corridor`` (a long hall with doors and columns). Occluders are
placed along the target's path on the side the follower flies, so that the target is hidden for
seconds at a time.

What real drone footage adds (issue 23: UAV123, DTB70), each a setting that is off by default:
a grey ``paving`` ground for the park, ``companions`` walking beside the target in look-alike
clothes, the camera tilted down from altitude (:attr:`sim.ardrone.ArDroneParams.camera_pitch_rad`),
gimbal shake (``camera_shake_rad``: the camera itself turns, so the truth boxes move with the
image), motion blur along a random direction (``motion_blur_px``) and JPEG compression at a
given quality (``jpeg_quality``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import cv2
import mujoco
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import NON_NEGATIVE, NON_NEGATIVE_INT, POSITIVE, Interval, validated
from algorithms.types import BoundingBox, CameraIntrinsics, NavdataSample, Pose
from sim import textures
from sim.ardrone import (
    ArDroneCommand,
    ArDroneFirmware,
    ArDroneParams,
    FirmwareState,
    add_ardrone,
)
from sim.human import (
    Clothing,
    PathKind,
    PersonParams,
    Walker,
    WalkPath,
    add_person,
    make_path,
)
from sim.render import Renderer, RenderOptions
from sim.scene import Scene, SceneBuilder
from sim.sensors import (
    SIM_CAMERA,
    BoxNoiseParams,
    BoxSensor,
    CameraPreset,
    DistortionWarp,
    NavdataNoiseParams,
    NavdataSensor,
    check_rate,
)

__all__ = ["FrameTruth", "PathParams", "PursuitFrame", "PursuitWorld", "PursuitWorldParams",
           "GroundKind", "SceneKind", "TruthSource", "WindParams", "build_pursuit_world"]


class SceneKind(enum.StrEnum):
    """The pursuit world's surroundings."""

    PARK = "park"
    ROOM = "room"
    CORRIDOR = "corridor"


class TruthSource(enum.StrEnum):
    """Where a rendered frame's truth box and visible fraction come from."""

    LABELS = "labels"      # a second render pass of the target alone: exact visible pixels
    GEOMETRY = "geometry"  # the projected bounding cylinder and 12 occlusion rays: no 2nd pass


class GroundKind(enum.StrEnum):
    """The park's ground."""

    GRASS = "grass"    # a lawn with a gravel footpath under the walk
    PAVING = "paving"  # grey concrete slabs everywhere (a plaza), no footpath


#: Visibility rays: (across, across, height) fractions of the target's width and height.
_RAY_OFFSETS = np.array([(ds, ds, dz) for dz in (-0.35, -0.1, 0.15, 0.4)
                         for ds in (-0.25, 0.0, 0.25)])
#: Geom groups the visibility rays can hit: everything but the target (group 2).
_RAY_GROUPS = np.array([1, 1, 0, 0, 0, 0], dtype=np.uint8)

#: Cameras no larger than this (pixels, longer side) get coarser tessellation.
SMALL_IMAGE_SIDE = 160
#: Render grid of the ground plane (m): the spacing the scenes are drawn with, and the
#: level-of-detail spacings for cameras of at most SMALL_IMAGE_SIDE px. MuJoCo draws a plane as a
#: grid of quads lit at their corners; the grid only shows under the indoor point lights (the
#: park's sun is directional), and at 0.1 m it was most of a 64x48 frame's render time
#: (benchmarks/bench_env.py).
GROUND_GRID_M = 0.1
GROUND_GRID_SMALL_M = {"park": 4.0, "room": 1.0, "corridor": 1.0}

LABELS = ("ground", "wall", "vegetation", "furniture", "occluder", "drone", "target", "bystander")
TARGET_GROUP = 2


@dataclass(frozen=True, kw_only=True)
@validated(length_m=POSITIVE, speed_mps=POSITIVE, zigzag_amplitude_m=NON_NEGATIVE,
           zigzag_period_m=POSITIVE, area_half_size_m=POSITIVE,
           stop_every_m=NON_NEGATIVE, stop_s=NON_NEGATIVE, start_pause_s=NON_NEGATIVE)
class PathParams:
    """The target's walk (see :func:`sim.human.make_path`).

    ``start_pause_s``: the person stands this long before walking off, so that the drone is
    in steady flight when the walk begins (the aerial views: a drone starting from rest at 20 m
    pitches the view 80 px in the first frames).
    """

    kind: PathKind = PathKind.STRAIGHT
    length_m: float = 40.0
    speed_mps: float = 1.2
    zigzag_amplitude_m: float = 2.0
    zigzag_period_m: float = 8.0
    area_half_size_m: float = 6.0
    stop_every_m: float = 6.0
    stop_s: float = 2.0
    start_pause_s: float = 0.0


@dataclass(frozen=True, kw_only=True)
@validated(gust_sigma_mps=NON_NEGATIVE, gust_tau_s=POSITIVE)
class WindParams:
    """Horizontal wind acting through the drone's drag: a mean and Gauss-Markov gusts.

    Attributes
    ----------
    mean_mps : (float, float)
        Mean wind velocity in the world frame (x, y).
    gust_sigma_mps : float
        Standard deviation of each gust component (0: steady wind).
    gust_tau_s : float
        Correlation time of the gusts.
    """

    mean_mps: tuple[float, float] = (0.0, 0.0)
    gust_sigma_mps: float = 0.0
    gust_tau_s: float = 2.0

    @property
    def calm(self) -> bool:
        """No wind at all."""
        return self.gust_sigma_mps == 0 and self.mean_mps[0] == 0 and self.mean_mps[1] == 0


@dataclass(frozen=True, kw_only=True)
@validated(start_distance_m=POSITIVE, start_altitude_m=POSITIVE,
           occluders=NON_NEGATIVE_INT, occluder_spacing_m=POSITIVE,
           bystanders=NON_NEGATIVE_INT, camera_blur_sigma_px=NON_NEGATIVE,
           camera_noise_sigma=NON_NEGATIVE, light_scale=NON_NEGATIVE, camera_gain=POSITIVE,
           companions=NON_NEGATIVE_INT, companion_offset_m=POSITIVE,
           camera_shake_rad=NON_NEGATIVE, camera_shake_tau_s=POSITIVE,
           motion_blur_px=NON_NEGATIVE, jpeg_quality=Interval(0, 100, integer=True),
           ground_grid_m=Interval(0.01, 100.0))
class PursuitWorldParams:
    """Everything that defines one pursuit world.

    Attributes
    ----------
    scene : {"park", "room", "corridor"}
    path : PathParams
    start_distance_m : float
        Initial distance from drone to target (drone behind the target, facing it).
    start_altitude_m : float
        Initial drone altitude.
    occluders : int
        Occluders placed along the path, ``occluder_offset_m`` to the right of it.
    occluder_offset_m : float
    occluder_spacing_m : float
    bystanders : int
        Other people walking random paths, dressed like the target when
        ``bystanders_similar`` is true.
    bystanders_similar : bool
    companions : int
        People walking the target's own path beside it (alternately left and right,
        ``companion_offset_m`` apart, each a little faster or slower, so they drift past it),
        dressed like the target with slightly different colours: UAV123's ``group``
        sequences.
    companion_offset_m : float
    ground : GroundKind
        The park's ground (``grass`` or ``paving``; indoor scenes ignore it).
    drone : ArDroneParams
    person : PersonParams
    camera : CameraPreset
    navdata : NavdataNoiseParams
    box : BoxNoiseParams
    shadows : bool
        Shadow mapping (costly on the software renderer; blob shadows are always drawn).
    camera_blur_sigma_px : float
        Optical blur of the front camera (renders are not anti-aliased).
    camera_noise_sigma : float
        Sensor noise, 8-bit grey levels (a bank of 8 seeded noise frames is cycled).
    truth_source : TruthSource
        ``labels`` (a second render pass: exact visible pixels) or ``geometry`` (projected
        bounding cylinder, ray-cast visibility: one pass, what fast environments use).
    wind : WindParams
    light_scale : float
        Multiplies every light's diffuse colour and the headlight (domain randomisation).
    camera_gain : float
        Exposure gain applied to the rendered image before blur and noise (1: none).
    camera_gimbal : bool
        The camera is held level by a gimbal: it turns with the drone's yaw only, not its roll
        and pitch (aerial footage is shot so; the AR.Drone's camera is fixed to the body, and
        chapter 3's filters model that fixed mount, so the pursuit runner reports no
        localization for a gimballed flight).
    camera_shake_rad : float
        Gimbal shake: standard deviation of the camera's jitter about its pitch and yaw axes, a
        Gauss-Markov process of correlation time ``camera_shake_tau_s`` (0: none). The camera
        turns in the simulation, so the truth boxes are those of the shaken view.
    camera_shake_tau_s : float
    motion_blur_px : float
        Mean length of a linear motion-blur kernel, drawn per frame (exponential length,
        uniform direction; 0: none).
    jpeg_quality : int
        Each frame JPEG-encoded and decoded at this quality (0: not compressed), for the block
        artefacts of a compressed video link.
    ground_grid_m : float or None
        Spacing of the ground plane's render grid (MuJoCo lights a plane at the corners of this
        grid; physics does not see it). None: ``GROUND_GRID_M`` (0.1 m), or for cameras of at
        most ``SMALL_IMAGE_SIDE`` px the level-of-detail spacing of ``GROUND_GRID_SMALL_M``
        (park 4 m: the same image, the sun being directional; indoors 1 m: the pools of lamp
        light on the floor coarser, about 1 grey level per pixel on average at 64x48).
    """

    scene: SceneKind = SceneKind.PARK
    path: PathParams = field(default_factory=PathParams)
    start_distance_m: float = 4.0
    start_altitude_m: float = 1.3
    occluders: int = 0
    occluder_offset_m: float = 1.6
    occluder_spacing_m: float = 7.0
    bystanders: int = 0
    bystanders_similar: bool = True
    companions: int = 0
    companion_offset_m: float = 1.2
    ground: GroundKind = GroundKind.GRASS
    drone: ArDroneParams = field(default_factory=ArDroneParams)
    person: PersonParams = field(default_factory=PersonParams)
    camera: CameraPreset = SIM_CAMERA
    navdata: NavdataNoiseParams = field(default_factory=NavdataNoiseParams)
    box: BoxNoiseParams = field(default_factory=BoxNoiseParams)
    shadows: bool = False
    camera_blur_sigma_px: float = 0.7
    camera_noise_sigma: float = 2.0
    truth_source: TruthSource = TruthSource.LABELS
    wind: WindParams = field(default_factory=WindParams)
    light_scale: float = 1.0
    camera_gain: float = 1.0
    camera_gimbal: bool = False
    camera_shake_rad: float = 0.0
    camera_shake_tau_s: float = 0.2
    motion_blur_px: float = 0.0
    jpeg_quality: int = 0
    ground_grid_m: float | None = None


@dataclass(frozen=True, eq=False)
class FrameTruth:
    """Ground truth at one camera frame (kept apart from the observation).

    Attributes
    ----------
    t_s : float
    world_from_drone : Pose
        Body frame x forward, y left, z up.
    world_from_camera : Pose
        OpenCV camera frame.
    target_world_m, target_velocity_world_mps : (3,) ndarray
        Centre of the target's bounding cylinder and its velocity.
    target_drone_m, target_velocity_drone_mps : (3,) ndarray
        The same in the drone's body frame (the dissertation's "robot frame").
    box : BoundingBox or None
        Box of the target's visible pixels (label render), or in box-sensor mode the projected
        bounding cylinder (Eq. 3.13) clipped to the image; None when nothing of it is visible.
    box_full : BoundingBox or None
        Box of the whole target ignoring occluders (clipped to the image).
    visible_fraction : float
        Visible target pixels / target pixels with occluders removed (same image bounds);
        0 when the target is out of view.
    in_view : bool
        The target's centre projects inside the image, in front of the camera.
    crashed : bool
    """

    t_s: float
    world_from_drone: Pose
    world_from_camera: Pose
    target_world_m: NDArray[np.float64]
    target_velocity_world_mps: NDArray[np.float64]
    target_drone_m: NDArray[np.float64]
    target_velocity_drone_mps: NDArray[np.float64]
    box: BoundingBox | None
    box_full: BoundingBox | None
    visible_fraction: float
    in_view: bool
    crashed: bool = False


@dataclass(frozen=True, eq=False)
class PursuitFrame:
    """One camera frame: the observation (image or sensor box) and its truth.

    Attributes
    ----------
    index : int
    t_s : float
    rgb : (H, W, 3) uint8 ndarray or None
        None in box-sensor mode.
    sensor_box : BoundingBox or None
        Box-sensor measurement (box-sensor mode only).
    truth : FrameTruth
    labels : (H, W) int32 ndarray or None
    """

    index: int
    t_s: float
    rgb: NDArray[np.uint8] | None
    sensor_box: BoundingBox | None
    truth: FrameTruth
    labels: NDArray[np.int32] | None = None


# --------------------------------------------------------------------------------------------
# scene construction
# --------------------------------------------------------------------------------------------


def _box(b: SceneBuilder, name: str, label: str, pos: list[float], size: list[float],
         rgba: list[float] | None = None, material: str | None = None, yaw: float = 0.0,
         collide: bool = True) -> None:
    kw: dict = dict(type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size,
                    euler=[0.0, 0.0, yaw])
    if material:
        kw["material"] = material
    else:
        kw["rgba"] = rgba or [0.5, 0.5, 0.5, 1]
    if not collide:
        kw.update(contype=0, conaffinity=0)
    b.add_geom(b.world, name=name, label=label, **kw)


def _blob_shadow(b: SceneBuilder, name: str, x: float, y: float, rx: float, ry: float) -> None:
    b.add_geom(b.world, name=name, label="ground", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
               pos=[x, y, 0.002], size=[rx, ry, 0.001], rgba=[0.05, 0.08, 0.03, 0.45],
               contype=0, conaffinity=0)


def _tree(b: SceneBuilder, k: int, x: float, y: float, rng: np.random.Generator) -> None:
    h = float(rng.uniform(2.5, 4.0))
    r = float(rng.uniform(0.12, 0.22))
    b.add_geom(b.world, name=f"tree{k}_trunk", label="vegetation",
               type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[x, y, h / 2], size=[r, h / 2],
               rgba=[0.35, 0.24, 0.14, 1])
    for j in range(3):
        cr = float(rng.uniform(0.9, 1.5))
        off = rng.uniform(-0.5, 0.5, 2)
        green = rng.uniform([0.10, 0.30, 0.06], [0.22, 0.50, 0.14])
        b.add_geom(b.world, name=f"tree{k}_crown{j}", label="vegetation",
                   type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                   pos=[x + off[0], y + off[1], h + float(rng.uniform(0.2, 0.9))],
                   size=[cr, cr * 0.9, cr * 0.8], rgba=[*green, 1], contype=0, conaffinity=0)
    _blob_shadow(b, f"tree{k}_shadow", x + 0.6, y - 0.5, 1.6, 1.4)


def _bench(b: SceneBuilder, k: int, x: float, y: float, yaw: float) -> None:
    wood = [0.45, 0.30, 0.16, 1]
    _box(b, f"bench{k}_seat", "furniture", [x, y, 0.45], [0.8, 0.22, 0.03], wood, yaw=yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    _box(b, f"bench{k}_back", "furniture", [x - 0.2 * s, y + 0.2 * c, 0.75], [0.8, 0.03, 0.2],
         wood, yaw=yaw)
    for i, dx in enumerate((-0.7, 0.7)):
        _box(b, f"bench{k}_leg{i}", "furniture", [x + dx * c, y + dx * s, 0.22],
             [0.04, 0.2, 0.22], [0.2, 0.2, 0.2, 1], yaw=yaw)
    _blob_shadow(b, f"bench{k}_shadow", x + 0.3, y - 0.3, 0.9, 0.35)


def _park(b: SceneBuilder, rng: np.random.Generator, path: WalkPath, clear: NDArray,
          ground: GroundKind = GroundKind.GRASS) -> None:
    paved = ground == GroundKind.PAVING
    if paved:  # 1.5 m slabs (a 6 x 6 texture tile of 9 m repeated)
        b.add_image_material("paving", textures.paving(rng), repeat=(18, 18))
    else:
        b.add_image_material("grass", textures.grass(rng), repeat=(60, 60))
    b.add_geom(b.world, name="ground", label="ground", type=mujoco.mjtGeom.mjGEOM_PLANE,
               size=[80, 80, 0.1], material="paving" if paved else "grass")
    b.spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                       builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.6, 0.75, 0.95],
                       rgb2=[0.2, 0.35, 0.6], width=64, height=64)
    # a gravel footpath under the walk (none on a plaza), trees and benches beside it
    w = path.waypoints_m
    for i in range(0 if paved else len(w) - 1):
        d = w[i + 1] - w[i]
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            continue
        mid = (w[i] + w[i + 1]) / 2
        _box(b, f"footpath{i}", "ground", [float(mid[0]), float(mid[1]), 0.001],
             [length / 2 + 0.6, 0.9, 0.001], [0.62, 0.57, 0.48, 1],
             yaw=math.atan2(d[1], d[0]), collide=False)
    lo, hi = w.min(0) - 15, w.max(0) + 15
    k = 0
    for _ in range(400):
        if k >= 28:
            break
        x, y = rng.uniform(lo, hi)
        # trees keep 4 m from the walk alone, as the shipped park worlds were built (unlike
        # the room's furniture, not from the drone's start: test_pursuit_world checks that
        # every walk kind starts clear)
        seg_d = _distance_to_path(np.array([x, y]), w)
        if seg_d < 4.0:
            continue
        _tree(b, k, float(x), float(y), rng)
        k += 1
    for j in range(6):
        i = int(rng.integers(len(w) - 1))
        a = float(rng.uniform(0, 1))
        p = w[i] + a * (w[i + 1] - w[i])
        d = w[i + 1] - w[i]
        n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9)
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        q = p + side * 2.2 * n
        _bench(b, j, float(q[0]), float(q[1]), math.atan2(d[1], d[0]))


def _distance_to_path(p: NDArray, w: NDArray) -> float:
    """Distance from point ``p`` to the polyline ``w`` (all segments at once; inf without one)."""
    if len(w) < 2:
        return math.inf
    a = w[:-1]
    d = w[1:] - a
    t = np.clip(((p - a) * d).sum(1) / ((d * d).sum(1) + 1e-12), 0, 1)
    r = p - (a + t[:, None] * d)
    return float(np.sqrt((r * r).sum(1)).min())


def _walls(b: SceneBuilder, cx: float, cy: float, half_x: float, half_y: float, height: float,
           material: str) -> None:
    t = 0.1
    for name, pos, size in (
            ("wall_n", [cx, cy + half_y + t, height / 2], [half_x + 2 * t, t, height / 2]),
            ("wall_s", [cx, cy - half_y - t, height / 2], [half_x + 2 * t, t, height / 2]),
            ("wall_e", [cx + half_x + t, cy, height / 2], [t, half_y, height / 2]),
            ("wall_w", [cx - half_x - t, cy, height / 2], [t, half_y, height / 2])):
        _box(b, name, "wall", pos, size, material=material)
    _box(b, "ceiling", "wall", [cx, cy, height + t], [half_x + 2 * t, half_y + 2 * t, t],
         [0.92, 0.92, 0.9, 1])


def _indoor_common(b: SceneBuilder, rng: np.random.Generator, floor: str) -> None:
    b.spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    b.add_image_material("floor", textures.planks(rng) if floor == "planks" else
                         textures.tiles(rng), repeat=(20, 20))
    b.add_image_material("plaster", textures.noise_texture(rng, 128, (0.85, 0.83, 0.78), 0.05),
                         repeat=(8, 2))
    b.add_geom(b.world, name="ground", label="ground", type=mujoco.mjtGeom.mjGEOM_PLANE,
               size=[60, 60, 0.1], material="floor")


def _room(b: SceneBuilder, rng: np.random.Generator, path: WalkPath, clear: NDArray) -> None:
    _indoor_common(b, rng, "planks")
    lo, hi = clear.min(0), clear.max(0)  # the walls enclose the drone's start too
    centre = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2 + [6.0, 4.0], [8.0, 6.0])
    _walls(b, float(centre[0]), float(centre[1]), float(half[0]), float(half[1]), 3.2, "plaster")
    for i in range(4):
        light_pos = [float(centre[0] + (i - 1.5) * half[0] / 2), float(centre[1]), 3.0]
        b.world.add_light(name=f"lamp{i}", pos=light_pos, dir=[0, 0, -1],
                          diffuse=[0.35, 0.35, 0.33], castshadow=False)
    k = 0
    for _ in range(200):
        if k >= 10:
            break
        x = float(rng.uniform(centre[0] - half[0] + 1, centre[0] + half[0] - 1))
        y = float(rng.uniform(centre[1] - half[1] + 1, centre[1] + half[1] - 1))
        if _distance_to_path(np.array([x, y]), clear) < 2.5:
            continue
        colour = [*rng.uniform(0.2, 0.8, 3), 1]
        if k % 3 == 0:  # table
            _box(b, f"table{k}", "furniture", [x, y, 0.74], [0.6, 0.4, 0.03], colour)
            for j, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
                _box(b, f"table{k}_leg{j}", "furniture", [x + 0.55 * sx, y + 0.35 * sy, 0.36],
                     [0.03, 0.03, 0.36], [0.25, 0.25, 0.25, 1])
        elif k % 3 == 1:  # shelf
            _box(b, f"shelf{k}", "furniture", [x, y, 0.9], [0.5, 0.2, 0.9], colour)
        else:  # pillar
            b.add_geom(b.world, name=f"pillar{k}", label="furniture",
                       type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[x, y, 1.6], size=[0.25, 1.6],
                       rgba=[0.8, 0.8, 0.78, 1])
        k += 1


def _corridor(b: SceneBuilder, rng: np.random.Generator, path: WalkPath,
              clear: NDArray) -> None:
    _indoor_common(b, rng, "tiles")
    lo, hi = clear.min(0), clear.max(0)  # the walls enclose the drone's start too
    centre = (lo + hi) / 2
    half = np.array([(hi[0] - lo[0]) / 2 + 8.0, max(1.4, (hi[1] - lo[1]) / 2 + 1.2)])
    _walls(b, float(centre[0]), float(centre[1]), float(half[0]), float(half[1]), 2.8, "plaster")
    n_lamps = int(2 * half[0] // 5)
    for i in range(n_lamps):
        x = float(centre[0] - half[0] + 2.5 + 5 * i)
        b.world.add_light(name=f"lamp{i}", pos=[x, float(centre[1]), 2.7], dir=[0, 0, -1],
                          diffuse=[0.3, 0.3, 0.3], castshadow=False, attenuation=[1, 0.05, 0])
        _box(b, f"lamp{i}_panel", "wall", [x, float(centre[1]), 2.79], [0.6, 0.15, 0.01],
             [1, 1, 0.95, 1], collide=False)
    x = float(centre[0] - half[0] + 2.0)
    k = 0
    while x < centre[0] + half[0] - 1:
        side = 1.0 if k % 2 == 0 else -1.0
        y = float(centre[1] + side * (half[1] - 0.02))
        colour = [*rng.uniform(0.3, 0.7, 3), 1]
        _box(b, f"door{k}", "wall", [x, y, 1.05], [0.45, 0.03, 1.05], colour, collide=False)
        if k % 3 == 2:
            _box(b, f"column{k}", "wall", [x + 1.5, float(centre[1] - side * (half[1] - 0.15)),
                                           1.4], [0.15, 0.15, 1.4], [0.75, 0.75, 0.72, 1])
        x += float(rng.uniform(3.0, 4.5))
        k += 1


def _occluders(b: SceneBuilder, params: PursuitWorldParams, path: WalkPath,
               rng: np.random.Generator) -> None:
    """Tall panels / hedges beside the path on the follower's (right) side."""
    w = path.waypoints_m
    seg = np.linalg.norm(np.diff(w, axis=0), axis=1)
    cum = np.r_[0, np.cumsum(seg)]
    total = float(cum[-1])
    for k in range(params.occluders):
        s = params.occluder_spacing_m * (k + 1)
        if s > total - 2:
            break
        i = int(np.searchsorted(cum, s, side="right")) - 1
        i = min(i, len(w) - 2)
        a = (s - cum[i]) / max(seg[i], 1e-9)
        p = w[i] + a * (w[i + 1] - w[i])
        d = (w[i + 1] - w[i]) / max(seg[i], 1e-9)
        right = np.array([d[1], -d[0]])
        q = p + params.occluder_offset_m * right
        yaw = math.atan2(d[1], d[0])
        if params.scene == "park":
            colour = [0.12, 0.32, 0.1, 1]  # a hedge
        else:
            colour = [*rng.uniform(0.35, 0.6, 3), 1]  # a partition panel
        length = float(rng.uniform(1.6, 2.4))
        _box(b, f"occluder{k}", "occluder", [float(q[0]), float(q[1]), 1.1],
             [length / 2, 0.15, 1.1], colour, yaw=yaw)


def build_pursuit_world(params: PursuitWorldParams, seeds: np.random.SeedSequence,
                        *, render: bool = True) -> PursuitWorld:
    """Build a world; ``seeds`` is spawned into scene, path, navdata, box and bystander streams.

    ``render=False`` gives the box-sensor mode: no renderer is created.
    """
    scene_ss, path_ss, nav_ss, box_ss, crowd_ss, cam_ss = seeds.spawn(6)
    scene_rng, path_rng = np.random.default_rng(scene_ss), np.random.default_rng(path_ss)
    crowd_rng = np.random.default_rng(crowd_ss)
    pp = params.path
    path = make_path(pp.kind, path_rng, start_m=(0.0, 0.0), heading_rad=0.0,
                     length_m=pp.length_m, speed_mps=pp.speed_mps,
                     zigzag_amplitude_m=pp.zigzag_amplitude_m,
                     zigzag_period_m=pp.zigzag_period_m, area_half_size_m=pp.area_half_size_m,
                     stop_every_m=pp.stop_every_m, stop_s=pp.stop_s)
    if pp.start_pause_s > 0:
        path = WalkPath(path.waypoints_m, path.speeds_mps,
                        path.pauses_s + np.r_[pp.start_pause_s, np.zeros(len(path.pauses_s) - 1)])
    warp = DistortionWarp(params.camera)
    size = (max(warp.source_width, 640), max(warp.source_height, 480))
    b = SceneBuilder(f"pursuit_{params.scene}", labels=LABELS,
                     timestep_s=1.0 / params.drone.physics_hz, offscreen_size=size)
    b.spec.visual.map.znear = 0.02
    b.spec.visual.map.zfar = 400.0
    q = b.spec.visual.quality
    q.shadowsize, q.numslices, q.numstacks, q.numquads = 2048, 16, 10, 1  # measured: 2x faster
    small = max(params.camera.width, params.camera.height) <= SMALL_IMAGE_SIDE
    if small:
        # level of detail: at 64x48 a crown spans a few pixels; coarser spheres and cylinders
        # render the park 1.6x faster (benchmarks/bench_env.py)
        q.numslices, q.numstacks = 8, 6
    d0 = path.waypoints_m[1] - path.waypoints_m[0]
    heading = math.atan2(d0[1], d0[0])
    start = path.waypoints_m[0] - params.start_distance_m * d0 / np.linalg.norm(d0)
    # trees and furniture keep clear of the walk and of the drone's start behind it
    clear = np.vstack([start, path.waypoints_m])
    if params.scene == "park":
        _park(b, scene_rng, path, clear, params.ground)
    else:
        {"room": _room, "corridor": _corridor}[params.scene](b, scene_rng, path, clear)
    if params.scene == "park":
        b.world.add_light(name="sun", pos=[0, 0, 30], dir=[-0.35, 0.3, -1.0],
                          type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                          diffuse=[0.75, 0.72, 0.65], castshadow=params.shadows)
    grid = params.ground_grid_m
    if grid is None:
        grid = GROUND_GRID_SMALL_M[params.scene] if small else GROUND_GRID_M
    b.spec.geom("ground").size[2] = grid
    _occluders(b, params, path, scene_rng)
    add_ardrone(b, params.drone, pos=[float(start[0]), float(start[1]),
                                      params.start_altitude_m], yaw_rad=heading)
    add_person(b, params.person, name="target", label="target", group=TARGET_GROUP,
               pos=[float(path.waypoints_m[0][0]), float(path.waypoints_m[0][1]), 0.0])
    walkers_spec = []
    for k in range(params.bystanders):
        if params.bystanders_similar:
            shirt = _look_alike(params.person.clothing.shirt, crowd_rng)
        else:
            shirt = tuple(crowd_rng.uniform(0.1, 0.9, 3))
        person = PersonParams(height_m=float(crowd_rng.uniform(1.6, 1.9)),
                              clothing=Clothing(shirt=shirt,  # type: ignore[arg-type]
                                                trousers=tuple(crowd_rng.uniform(0.05, 0.5, 3))))
        start_b = path.waypoints_m[int(crowd_rng.integers(len(path.waypoints_m)))] + \
            crowd_rng.uniform(-6, 6, 2)
        bpath = make_path("random", crowd_rng, start_m=start_b, length_m=pp.length_m * 1.5,
                          speed_mps=float(crowd_rng.uniform(0.6, 1.4)), area_half_size_m=7.0)
        add_person(b, person, name=f"bystander{k}", label="bystander", group=1,
                   pos=[float(start_b[0]), float(start_b[1]), 0.0])
        walkers_spec.append((f"bystander{k}", bpath, person))
    for k in range(params.companions):
        side = 1.0 if k % 2 == 0 else -1.0
        offset = side * params.companion_offset_m * (1 + k // 2)
        shirt = _look_alike(params.person.clothing.shirt, crowd_rng)
        trousers = _look_alike(params.person.clothing.trousers, crowd_rng)
        person = PersonParams(height_m=float(crowd_rng.uniform(1.6, 1.9)),
                              clothing=Clothing(shirt=shirt, trousers=trousers))
        cpath = _beside(path, offset, float(crowd_rng.uniform(0.9, 1.1)))
        start_c = cpath.waypoints_m[0]
        add_person(b, person, name=f"companion{k}", label="bystander", group=1,
                   pos=[float(start_c[0]), float(start_c[1]), 0.0])
        walkers_spec.append((f"companion{k}", cpath, person))
    chase = b.add_body(b.world, name="chase_rig", mocap=True, pos=[0, 0, 3])
    chase.add_camera(name="chase", fovy=55.0)
    scene = b.compile()
    if params.light_scale != 1.0:
        scene.model.light_diffuse[:] *= params.light_scale
        scene.model.vis.headlight.ambient[:] *= params.light_scale
        scene.model.vis.headlight.diffuse[:] *= params.light_scale
    wind_ss = cam_ss.spawn(1)[0]
    effects_ss = cam_ss.spawn(1)[0]  # after the wind's: the earlier streams stay as they were
    return PursuitWorld(scene, params, path, walkers_spec, warp,
                        NavdataSensor(params.navdata, params.drone.control_hz,
                                      np.random.default_rng(nav_ss)),
                        BoxSensor(params.box, np.random.default_rng(box_ss)),
                        np.random.default_rng(cam_ss), render=render,
                        wind_rng=np.random.default_rng(wind_ss),
                        effects_rng=np.random.default_rng(effects_ss))


def _look_alike(colour: tuple[float, float, float], rng: np.random.Generator
                ) -> tuple[float, float, float]:
    """A colour close to ``colour`` (each channel within 0.08): a look-alike's clothes."""
    r, g, b = np.clip(np.asarray(colour) + rng.uniform(-0.08, 0.08, 3), 0, 1).tolist()
    return (r, g, b)


def _beside(path: WalkPath, offset_m: float, speed_factor: float) -> WalkPath:
    """The walk moved ``offset_m`` to its left (negative: right), speeds scaled."""
    w = path.waypoints_m
    d = np.diff(w, axis=0)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.maximum(
        np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    # each waypoint moves along the mean of its legs' normals (the ends along their one leg)
    normals = np.vstack([n[:1], (n[:-1] + n[1:]) / 2, n[-1:]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-9)
    speeds = np.clip(path.speeds_mps * speed_factor, 0.05, 2.5)
    return WalkPath(w + offset_m * normals, speeds, path.pauses_s)


# --------------------------------------------------------------------------------------------
# the world
# --------------------------------------------------------------------------------------------


class PursuitWorld:
    """A running pursuit simulation. Build it with :func:`build_pursuit_world`."""

    def __init__(self, scene: Scene, params: PursuitWorldParams, path: WalkPath,
                 bystanders: list[tuple[str, WalkPath, PersonParams]], warp: DistortionWarp,
                 navdata: NavdataSensor, box_sensor: BoxSensor, camera_rng: np.random.Generator,
                 *, render: bool, wind_rng: np.random.Generator | None = None,
                 effects_rng: np.random.Generator | None = None) -> None:
        self.scene, self.params, self.path = scene, params, path
        self.firmware = ArDroneFirmware(scene, params.drone)
        self.target = Walker(scene, "target", path, params.person)
        self.bystanders = [Walker(scene, n, p, pp) for n, p, pp in bystanders]
        self.warp = warp
        self.navdata = navdata
        self.box_sensor = box_sensor
        self.camera = params.camera
        self.frame_every = check_rate("camera", params.camera.fps, params.drone.control_hz)
        self.control_dt = 1.0 / params.drone.control_hz
        self.render_mode = render
        self._step = 0
        self._frame = 0
        self.crashed = False
        m = scene.model
        self._cam_id = scene.camera_id("ardrone_front")
        m.cam_fovy[self._cam_id] = warp.source_fovy_deg
        self._src_intr = CameraIntrinsics.from_fovy(warp.source_width, warp.source_height,
                                                    math.radians(warp.source_fovy_deg))
        self._drone_geoms = set(int(g) for g in np.nonzero(m.geom_bodyid == self.firmware.body_id
                                                           )[0])
        self._target_label = scene.label_id("target")
        self._renderer: Renderer | None = None
        self._chase: Renderer | None = None
        k = params.camera
        self._noise_bank = [np.round(camera_rng.normal(0, params.camera_noise_sigma,
                                                       (k.height, k.width, 3))).astype(np.int16)
                            for _ in range(8 if params.camera_noise_sigma > 0 and render else 0)]
        self._noise_pick = camera_rng
        if render:
            self._renderer = Renderer(scene, warp.source_width, warp.source_height,
                                      RenderOptions(shadows=params.shadows))
        self._wind_rng = wind_rng or np.random.default_rng(0)
        self._effects_rng = effects_rng or np.random.default_rng(1)
        self._cam_quat0 = m.cam_quat[self._cam_id].copy()
        self._shake = np.zeros(2)  # camera pitch, yaw jitter (rad)
        self._gust = [0.0, 0.0]
        self._set_wind()
        self._update_people()
        scene.forward()
        self.last_state = self.firmware.state()
        self._apply_state: FirmwareState | None = None

    # -- time ---------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulation time."""
        return self.scene.time_s

    def _update_people(self) -> None:
        t = self.scene.time_s
        self.target.update(t)
        for w in self.bystanders:
            w.update(t)

    def _set_wind(self) -> None:
        wp = self.params.wind
        if wp.calm:
            return
        if wp.gust_sigma_mps > 0:  # Gauss-Markov gusts at the firmware rate
            a = math.exp(-self.control_dt / wp.gust_tau_s)
            b = wp.gust_sigma_mps * math.sqrt(1 - a * a)
            z = self._wind_rng.standard_normal(2)
            self._gust = [a * self._gust[0] + b * float(z[0]), a * self._gust[1] + b * float(z[1])]
        self.firmware.wind_mps = (wp.mean_mps[0] + self._gust[0], wp.mean_mps[1] + self._gust[1])

    @property
    def wind_mps(self) -> tuple[float, float]:
        """The horizontal wind acting on the drone now (world frame)."""
        return self.firmware.wind_mps

    def step(self, command: ArDroneCommand) -> tuple[NavdataSample | None, bool]:
        """Advance one firmware step (1 / control_hz) under ``command``.

        Returns
        -------
        navdata : NavdataSample or None
            The sample arriving at the end of the step, if one is due.
        frame_due : bool
            Whether a camera frame is due now (call :meth:`frame`).
        """
        self.firmware.set_command(command)
        self._set_wind()
        n = self.params.drone.steps_per_control
        for i in range(n):
            # the state read after the previous step, unless kinematics ran since (a frame)
            self.firmware.apply(self._apply_state if i == 0 else None)
            mujoco.mj_step(self.scene.model, self.scene.data)
        self._check_crash()
        self._step += 1
        st = self.last_state = self._apply_state = self.firmware.state()
        body_z = float(self.scene.data.xpos[self.firmware.body_id][2])
        sample = self.navdata.observe(self.time_s, st.roll_rad, st.pitch_rad, st.yaw_rad,
                                      body_z, st.velocity_world_mps)
        due = (self._step % self.frame_every) == 0
        if due:
            # people have no contacts: they are posed only when someone looks at them
            self._update_people()
            mujoco.mj_kinematics(self.scene.model, self.scene.data)
            self._apply_state = None
        return sample, due

    def _check_crash(self) -> None:
        d = self.scene.data
        for i in range(d.ncon):
            c = d.contact[i]
            if int(c.geom1) in self._drone_geoms or int(c.geom2) in self._drone_geoms:
                self.crashed = True
                return
        r = self.scene.data.xmat[self.firmware.body_id]
        if r[8] < 0.34:  # tilted more than 70 degrees
            self.crashed = True

    # -- truth --------------------------------------------------------------------------------
    def drone_pose(self) -> Pose:
        """``world_from_drone``."""
        return self.scene.body_pose("ardrone")

    def camera_pose(self) -> Pose:
        """``world_from_camera`` of the front camera (OpenCV frame)."""
        return self.scene.camera_pose("ardrone_front")

    def drone_position(self) -> tuple[float, float, float]:
        """World position of the drone, plain floats."""
        x, y, z = self.scene.data.xpos[self.firmware.body_id].tolist()
        return (x, y, z)

    def target_state_fast(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Target centre and velocity in the world, plain floats (for 200 Hz loops)."""
        (x, y), (vx, vy) = self.path.state_fast(self.time_s)
        return (x, y, 0.5 * self.params.person.height_m), (vx, vy, 0.0)

    def target_state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Target centre and velocity in the world, as arrays."""
        pos, vel = self.target_state_fast()
        return np.array(pos), np.array(vel)

    def projected_box(self, world_from_camera: Pose | None = None
                      ) -> tuple[BoundingBox | None, bool, NDArray[np.float64]]:
        """The target's bounding cylinder projected by Eq. 3.13.

        Returns the box clipped to the image (or None), whether the centre is in view, and the
        centre in the camera frame.
        """
        k = self.camera.intrinsics
        c_world, _ = self.target_state()
        wc = world_from_camera or self.camera_pose()
        c_cam = wc.rotation.T @ (c_world - wc.translation)
        if c_cam[2] <= 0.1:
            return None, False, c_cam
        u, v = k.project(c_cam[None, :])[0]
        w = k.fx * self.params.person.width_m / c_cam[2]
        h = k.fy * self.params.person.height_m / c_cam[2]
        in_view = 0 <= u < k.width and 0 <= v < k.height
        box = BoundingBox(u - w / 2, v - h / 2, w, h).clip(k.width, k.height)
        return (box if box.area > 0 else None), bool(in_view), c_cam

    def _ray_visibility(self, world_from_camera: Pose | None = None) -> float:
        """Fraction of rays from the camera to points on the target that reach it."""
        m, d = self.scene.model, self.scene.data
        cam = (world_from_camera or self.camera_pose()).translation
        c_world, _ = self.target_state()
        h, w = self.params.person.height_m, self.params.person.width_m
        fwd = c_world[:2] - cam[:2]
        n = np.linalg.norm(fwd)
        side = np.array([-fwd[1], fwd[0]]) / n if n > 1e-9 else np.array([0.0, 1.0])
        # 12 points on the target (4 heights x 3 across), all rays in one mj_multiRay call
        offsets = _RAY_OFFSETS * np.array([w, w, h])
        points = c_world + offsets * np.array([side[0], side[1], 1.0])
        vec = points - cam
        dist = np.linalg.norm(vec, axis=1)
        unit = np.ascontiguousarray((vec / dist[:, None]).ravel())
        n_rays = len(points)
        geomid = np.zeros(n_rays, dtype=np.int32)
        hit = np.zeros(n_rays, dtype=np.float64)
        mujoco.mj_multiRay(m, d, cam.astype(np.float64), unit, _RAY_GROUPS, 1,
                           self.firmware.body_id, geomid, hit, None, n_rays, mujoco.mjMAXVAL)
        reach = (hit < 0) | (hit >= dist - 0.05)
        return float(np.count_nonzero(reach)) / n_rays

    def truth(self, labels: NDArray[np.int32] | None = None,
              full_labels: NDArray[np.int32] | None = None) -> FrameTruth:
        """Ground truth now; boxes from label images when given, else from projection."""
        world_from_drone = self.drone_pose()
        drone_from_world = world_from_drone.inverse()
        c_world, v_world = self.target_state()
        world_from_camera = self.camera_pose()
        box_proj, in_view, _ = self.projected_box(world_from_camera)
        if labels is not None:
            box = _mask_box(labels == self._target_label)
            full = _mask_box(full_labels == self._target_label) if full_labels is not None \
                else box
            vis_px = int(np.sum(labels == self._target_label))
            full_px = int(np.sum(full_labels == self._target_label)) if full_labels is not None \
                else vis_px
            visible = vis_px / full_px if full_px else 0.0
        else:
            visible = self._ray_visibility(world_from_camera) \
                if (in_view and box_proj is not None) else 0.0
            box = box_proj if visible > 0 else None
            full = box_proj
        return FrameTruth(self.time_s, world_from_drone, world_from_camera, c_world, v_world,
                          drone_from_world.apply(c_world), world_from_drone.rotation.T @ v_world,
                          box, full, float(visible), in_view, self.crashed)

    # -- frames -------------------------------------------------------------------------------
    def frame(self, *, with_labels: bool = False) -> PursuitFrame:
        """The camera frame due now: a rendered image (or the box sensor) and its truth."""
        idx = self._frame
        self._frame += 1
        k = self.camera.intrinsics
        if not self.render_mode:
            tr = self.truth()
            sensed = self.box_sensor.measure(tr.box, tr.visible_fraction, k.width, k.height)
            return PursuitFrame(idx, self.time_s, None, sensed, tr)
        assert self._renderer is not None
        if self.params.camera_shake_rad > 0 or self.params.camera_gimbal:
            self._point_camera()
        if self.params.truth_source == TruthSource.GEOMETRY and not with_labels:
            rgb = self._camera_effects(self.warp.rgb(self._renderer.render_rgb("ardrone_front")))
            return PursuitFrame(idx, self.time_s, rgb, None, self.truth())
        # one normal pass (colour + scene depth) and one pass of the target alone: the target's
        # visible pixels are those where the scene's depth is the target's own
        rgb_src, depth_src = self._renderer.render_rgb_depth("ardrone_front")
        rgb = self._camera_effects(self.warp.rgb(rgb_src))
        t_depth, t_labels, _ = self._renderer.render_depth_labels("ardrone_front",
                                                                 geomgroups=(TARGET_GROUP,))
        full_src = t_labels == self._target_label
        visible_src = full_src & (np.abs(depth_src - t_depth) <= 0.01 + 0.002 * t_depth)
        full = self.warp.nearest(full_src.astype(np.int32) * self._target_label)
        vis = self.warp.nearest(visible_src.astype(np.int32) * self._target_label)
        labels = None
        if with_labels:
            _, lab_src, _ = self._renderer.render_depth_labels("ardrone_front")
            labels = self.warp.nearest(lab_src)
        tr = self.truth(vis, full)
        return PursuitFrame(idx, self.time_s, rgb, None, tr, labels)

    def _point_camera(self) -> None:
        """Orient the camera for this frame: level it (gimbal), then the next shake sample.

        Shake is a jitter about the image's x (pitch) and y (yaw) axes; the gimbal replaces
        the body's roll and pitch by none, keeping its yaw: camera-in-body =
        body^-1 * yaw(body) * mount.
        """
        p = self.params
        mount = self._cam_quat0
        m, d = self.scene.model, self.scene.data
        if p.camera_gimbal:
            body = d.xquat[self.firmware.body_id]
            w, x, y, z = (float(v) for v in body)
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            level, inv, tmp = np.zeros(4), np.zeros(4), np.zeros(4)
            mujoco.mju_axisAngle2Quat(level, np.array([0.0, 0.0, 1.0]), yaw)
            mujoco.mju_negQuat(inv, body)
            mujoco.mju_mulQuat(tmp, inv, level)
            mount = np.zeros(4)
            mujoco.mju_mulQuat(mount, tmp, self._cam_quat0)
        if p.camera_shake_rad > 0:
            a = math.exp(-1.0 / (p.camera.fps * p.camera_shake_tau_s))
            self._shake = a * self._shake + p.camera_shake_rad * math.sqrt(1 - a * a) * \
                self._effects_rng.standard_normal(2)
            qp, qy, q = np.zeros(4), np.zeros(4), np.zeros(4)
            mujoco.mju_axisAngle2Quat(qp, np.array([1.0, 0.0, 0.0]), float(self._shake[0]))
            mujoco.mju_axisAngle2Quat(qy, np.array([0.0, 1.0, 0.0]), float(self._shake[1]))
            mujoco.mju_mulQuat(q, qp, qy)
            shaken = np.zeros(4)
            mujoco.mju_mulQuat(shaken, mount, q)
            mount = shaken
        m.cam_quat[self._cam_id] = mount
        mujoco.mj_camlight(m, d)

    def _camera_effects(self, rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
        p = self.params
        g = p.camera_gain
        if g != 1.0:
            rgb = cv2.convertScaleAbs(rgb, alpha=g)
        s = p.camera_blur_sigma_px
        if s > 0:
            rgb = cv2.GaussianBlur(rgb, (0, 0), s)
        if p.motion_blur_px > 0:
            rgb = _motion_blur(rgb, float(self._effects_rng.exponential(p.motion_blur_px)),
                               float(self._effects_rng.uniform(0, math.pi)))
        if self._noise_bank:
            n = self._noise_bank[int(self._noise_pick.integers(len(self._noise_bank)))]
            rgb = np.clip(rgb.astype(np.int16) + n, 0, 255).astype(np.uint8)
        if p.jpeg_quality > 0:
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                                   [cv2.IMWRITE_JPEG_QUALITY, p.jpeg_quality])
            assert ok
            rgb = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        return np.asarray(rgb, np.uint8)

    def chase_view(self, width: int = 480, height: int = 360) -> NDArray[np.uint8]:
        """A third-person view from behind and above the drone."""
        if self._chase is None or (self._chase.width, self._chase.height) != (width, height):
            if self._chase is not None:
                self._chase.close()
            self._chase = Renderer(self.scene, width, height,
                                   RenderOptions(shadows=self.params.shadows))
        pd = self.drone_pose()
        yaw = math.atan2(pd.rotation[1, 0], pd.rotation[0, 0])
        fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        up = 1.4 if self.params.scene == "park" else 0.45  # stay under the ceiling indoors
        eye = pd.translation - 3.0 * fwd + np.array([0, 0, up])
        look = pd.translation + 2.5 * fwd - np.array([0, 0, 0.4])
        from sim.orbit_scene import look_at

        self.scene.place_camera_rig("chase_rig", "chase", look_at(eye, look))
        return self._chase.render_rgb("chase")

    def close(self) -> None:
        """Free the renderers."""
        for r in (self._renderer, self._chase):
            if r is not None:
                r.close()
        self._renderer = self._chase = None


def _motion_blur(rgb: NDArray[np.uint8], length_px: float, angle_rad: float
                 ) -> NDArray[np.uint8]:
    """A linear motion blur ``length_px`` long at ``angle_rad`` (none under one pixel)."""
    if length_px < 1.0:
        return rgb
    k = int(math.ceil(length_px)) | 1
    kernel = np.zeros((k, k), np.float32)
    c, dx, dy = k // 2, 0.5 * length_px * math.cos(angle_rad), 0.5 * length_px * math.sin(angle_rad)
    cv2.line(kernel, (int(round(c - dx)), int(round(c - dy))),
             (int(round(c + dx)), int(round(c + dy))), 1.0, 1, cv2.LINE_AA)
    kernel /= float(kernel.sum())
    return np.asarray(cv2.filter2D(rgb, -1, kernel, borderType=cv2.BORDER_REFLECT), np.uint8)


def _mask_box(mask: NDArray[np.bool_]) -> BoundingBox | None:
    ys = np.nonzero(mask.any(axis=1))[0]
    if ys.size == 0:
        return None
    xs = np.nonzero(mask.any(axis=0))[0]
    return BoundingBox.from_xyxy(float(xs[0]), float(ys[0]), float(xs[-1] + 1),
                                 float(ys[-1] + 1))

