"""A small textured table-top scene and an orbiting RGB-D camera (the ``rgbd-orbit`` world).

The scene: a checkered floor and a few textured primitives (boxes, spheres, cylinders, capsules,
ellipsoids) placed without overlap around the origin; a mocap rig carries the camera ``rgbd``.
Every visual property is drawn from the ranges in :class:`OrbitSceneParams` with the caller's
generator, so one seed gives one scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from algorithms.checks import POSITIVE, validated
from algorithms.types import Pose
from sim.errors import SceneError
from sim.scene import Scene, SceneBuilder

__all__ = ["OBJECT_KINDS", "OrbitSceneParams", "build_orbit_scene", "look_at", "orbit_poses"]

OBJECT_KINDS = ("box", "sphere", "cylinder", "capsule", "ellipsoid")
_GEOM_TYPE = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}


@dataclass(frozen=True, kw_only=True)
@validated(spread_m=POSITIVE, floor_half_size_m=POSITIVE)
class OrbitSceneParams:
    """Ranges of the table-top scene.

    Attributes
    ----------
    objects : int
        Number of primitives.
    spread_m : float
        Objects are placed within this radius of the origin.
    size_range_m : (float, float)
        Range of each object's half-size.
    floor_half_size_m : float
        Half side of the floor.
    camera_fovy_deg : float
        Vertical field of view of the ``rgbd`` camera (58 x 45 deg is the PrimeSense/Kinect
        v1 field of view; 45 deg vertical).
    offscreen_size : (int, int)
        Largest render size.
    """

    objects: int = 6
    spread_m: float = 0.6
    size_range_m: tuple[float, float] = (0.05, 0.14)
    floor_half_size_m: float = 3.0
    camera_fovy_deg: float = 45.0
    offscreen_size: tuple[int, int] = (640, 480)

    def __post_init__(self) -> None:
        if self.objects < 0 or self.objects > 40:
            raise SceneError(f"objects: expected 0..40, got {self.objects}")
        lo, hi = self.size_range_m
        if not 0 < lo <= hi:
            raise SceneError(f"size_range_m: expected 0 < low <= high, got {self.size_range_m}")
        if not 0 < self.camera_fovy_deg < 180:
            raise SceneError(f"camera_fovy_deg: expected (0, 180), got {self.camera_fovy_deg}")


def build_orbit_scene(params: OrbitSceneParams, rng: np.random.Generator) -> Scene:
    """Build the table-top scene; object kinds, sizes, colours and places come from ``rng``."""
    b = SceneBuilder("rgbd_orbit", labels=["floor", *OBJECT_KINDS],
                     offscreen_size=params.offscreen_size)
    b.spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    b.spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]
    b.spec.visual.map.znear = 0.01
    b.spec.visual.map.zfar = 50.0
    b.spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                       builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.55, 0.7, 0.9],
                       rgb2=[0.1, 0.15, 0.25], width=64, height=64)
    floor_mat = b.add_checker_material("floor", [0.55, 0.55, 0.52], [0.3, 0.3, 0.32],
                                       repeat=(8, 8))
    h = params.floor_half_size_m
    b.add_geom(b.world, name="floor", label="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
               size=[h, h, 0.05], material=floor_mat)
    b.world.add_light(name="sun", pos=[1.0, -1.0, 3.0], dir=[-0.3, 0.3, -1.0],
                      diffuse=[0.7, 0.7, 0.7], castshadow=False)
    placed: list[tuple[float, float, float]] = []
    for k in range(params.objects):
        kind = OBJECT_KINDS[int(rng.integers(len(OBJECT_KINDS)))]
        size = float(rng.uniform(*params.size_range_m))
        for _ in range(200):
            r = params.spread_m * math.sqrt(float(rng.uniform()))
            a = float(rng.uniform(0, 2 * math.pi))
            x, y = r * math.cos(a), r * math.sin(a)
            if all(math.hypot(x - px, y - py) > size + ps + 0.03 for px, py, ps in placed):
                break
        else:
            raise SceneError(f"could not place object {k} without overlap; reduce objects or "
                             "size_range_m, or raise spread_m")
        placed.append((x, y, size))
        c1 = rng.uniform(0.15, 0.95, 3)
        c2 = np.clip(c1 * rng.uniform(0.3, 0.7), 0, 1)
        mat = b.add_checker_material(f"obj{k}", c1, c2, repeat=(float(rng.integers(2, 6)),) * 2,
                                     texture_size=64)
        if kind == "box":
            sz = [size, size * rng.uniform(0.6, 1.4), size * rng.uniform(0.6, 1.4)]
            half_height = sz[2]
        elif kind == "sphere":
            sz, half_height = [size], size
        elif kind == "cylinder":
            sz, half_height = [size * 0.7, size], size
        elif kind == "capsule":
            sz, half_height = [size * 0.7, size], 1.7 * size
        else:
            sz = [size, size * rng.uniform(0.6, 1.0), size * rng.uniform(0.5, 1.0)]
            half_height = sz[2]
        yaw = float(rng.uniform(0, math.pi))
        b.add_geom(b.world, name=f"obj{k}_{kind}", label=kind, type=_GEOM_TYPE[kind],
                   size=[float(v) for v in sz], pos=[x, y, float(half_height)],
                   material=mat,
                   euler=[0.0, 0.0, yaw])
    rig = b.add_body(b.world, name="rig", mocap=True, pos=[0, -2, 1])
    rig.add_camera(name="rgbd", fovy=float(params.camera_fovy_deg))
    return b.compile()


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> Pose:
    """``world_from_camera`` (OpenCV camera frame) of a camera at ``eye`` looking at ``target``."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    n = np.linalg.norm(z)
    if n == 0:
        raise SceneError("look_at: eye and target coincide")
    z /= n
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise SceneError("look_at: viewing direction is parallel to up")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return Pose(np.stack([x, y, z], axis=1), eye)


def orbit_poses(n: int, radius_m: float, height_m: float, target: ArrayLike,
                start_rad: float = 0.0, sweep_rad: float = 2 * math.pi) -> list[Pose]:
    """Camera poses on a horizontal circle around ``target``, looking at it."""
    target = np.asarray(target, dtype=np.float64)
    angles = start_rad + sweep_rad * np.arange(n) / max(n, 1)
    return [look_at(target + [radius_m * math.cos(a), radius_m * math.sin(a), height_m - target[2]],
                    target) for a in angles]
