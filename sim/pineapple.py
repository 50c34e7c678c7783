"""Procedural pineapple plants (Ananas comosus) built through :class:`~sim.scene.SceneBuilder`.

A plant is a rosette of long, narrow, arching leaves around a short stem. Each leaf is one closed
mesh: a troughed ribbon, widest near its base and tapering to a point, whose elevation falls
linearly along its length so that it arches outward and down (:func:`leaf_mesh`). Leaves follow
the golden-angle spiral; the outer, older leaves are longer, flatter and arch more than the inner
ones. A mature plant may carry a fruit: an ellipsoid geom on a short peduncle in the centre of
the rosette, textured with the fruit's pattern of "eyes" (hexagonal fruitlets, each a shaded dome
with a dark seam and a small brown centre: :func:`sim.textures.fruit_texture`), and a crown of
short leaves on top.

Colour is chosen for the chapter's point (dissertation 4.3.2, Experiment II): the fruit's colour
lies close to the leaves' (:data:`FRUIT_LEAF_DELTA_E`), so a colour-only classifier cannot separate
them and only the texture (:func:`sim.textures.fruit_texture` against the smooth
:func:`sim.textures.leaf_texture`) can.

Every property is drawn from a range of :class:`PineappleParams` with the caller's generator.
"""

from __future__ import annotations

import enum
import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import NON_NEGATIVE, POSITIVE, Interval, coerce_enum, validated
from algorithms.colour import delta_e76
from algorithms.types import Ellipsoid
from sim.errors import SceneError
from sim.scene import SceneBuilder
from sim.textures import LEAF_TEXTURE_MEAN, fruit_texture

__all__ = [
    "FRUIT_BASE_RGB",
    "FRUIT_GROUP",
    "FRUIT_LEAF_DELTA_E",
    "FRUIT_LEAF_DELTA_E_MAX",
    "LEAF_BASE_RGB",
    "LeafMesh",
    "PineappleParams",
    "PlantBuild",
    "PlantStage",
    "add_leaf_geom",
    "add_pineapple",
    "leaf_mesh",
]

LEAF_BASE_RGB: tuple[float, float, float] = (0.34, 0.44, 0.24)
"""Mean albedo of a pineapple leaf (sRGB in [0, 1], as MuJoCo colours): a dull grey-green.

Each plant and each leaf scale it by ``1 + U(-j, j)`` per channel with
``j = PineappleParams.plant_colour_jitter`` and ``leaf_colour_jitter``."""

FRUIT_BASE_RGB: tuple[float, float, float] = (0.46, 0.48, 0.30)
"""Mean albedo of a mature fruit's skin: a green-yellow-grey, close to the leaves on purpose.

The eye pattern of :func:`~sim.textures.fruit_texture` modulates it (darker seams and centres,
shaded domes) with a mean equal to it; each fruit scales it by ``1 + U(-j, j)`` per channel,
``j = PineappleParams.fruit_colour_jitter``."""

FRUIT_LEAF_DELTA_E_MAX: float = 12.0
"""Design bound on the CIE76 colour difference Delta E*ab between the fruit and leaf base colours.

The dissertation's point (4.3.2) is that the fruit is textured but not coloured differently
from the leaves: colour alone cannot separate them. A Delta E of about 10-15 is visible side by
side, yet comparable to the spread that lighting, shading and per-plant jitter give each class:
in rendered rows frames the mean fruit and leaf colours differ by Delta E 5-11 and leaf pixels
alone spread by about 4-5 in L*. :data:`FRUIT_BASE_RGB` and :data:`LEAF_BASE_RGB` are chosen
below this bound (:data:`FRUIT_LEAF_DELTA_E`)."""

#: MuJoCo geom group of the fruit ellipsoids (all other field geoms are in group 0), so that a
#: pass restricted to it shows the fruits unoccluded.
FRUIT_GROUP = 1

FRUIT_LEAF_DELTA_E: float = delta_e76(FRUIT_BASE_RGB, LEAF_BASE_RGB)
"""CIE76 Delta E*ab between :data:`FRUIT_BASE_RGB` and :data:`LEAF_BASE_RGB` (11.0; below
:data:`FRUIT_LEAF_DELTA_E_MAX`)."""


class PlantStage(enum.StrEnum):
    """Growth stage of a pineapple plant (4.3.1: young plants; 4.3.2: mature, with fruit)."""

    YOUNG = "young"
    MATURE = "mature"


# --------------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(elevation_outer_deg=Interval(-90.0, 90.0), elevation_inner_deg=Interval(-90.0, 90.0),
           curvature_outer=NON_NEGATIVE, curvature_inner=NON_NEGATIVE, leaf_trough=NON_NEGATIVE,
           leaf_thickness_m=POSITIVE, plant_colour_jitter=NON_NEGATIVE,
           leaf_colour_jitter=NON_NEGATIVE, fruit_tilt_deg=NON_NEGATIVE,
           fruit_colour_jitter=NON_NEGATIVE, peduncle_radius_m=POSITIVE)
class PineappleParams:
    """Ranges of one plant's geometry and colour; each value is drawn uniformly from its range.

    Leaf ``k`` of ``n`` (``k = 0`` outermost, oldest) interpolates between the ``outer`` and
    ``inner`` ranges by ``k / (n - 1)``. Lengths in metres, angles in degrees, curvature in
    radians of elevation lost per metre of leaf.

    Attributes
    ----------
    leaf_count_mature, leaf_count_young : (int, int)
        Leaves per rosette (inclusive range).
    leaf_length_mature_m, leaf_length_young_m : (float, float)
        Length of the outermost leaves; inner leaves are shorter by ``inner_length_ratio``.
    inner_length_ratio : (float, float)
    leaf_width_mature_m, leaf_width_young_m : (float, float)
        Largest width of a leaf.
    elevation_outer_deg, elevation_inner_deg : (float, float)
        Angle of the leaf above the horizontal where it leaves the stem.
    curvature_outer, curvature_inner : (float, float)
        Loss of elevation per metre of leaf (the arch).
    leaf_trough : (float, float)
        Height of the leaf's edges above its midrib, as a fraction of the width (the channel).
    leaf_twist_rad : float
        Largest twist of a leaf about its midrib, root to tip.
    leaf_segments : int
        Stations along a leaf mesh (segments + 1 rows of vertices).
    leaf_thickness_m : float
    stem_height_m : (float, float)
        Height at which the leaves leave the stem.
    plant_colour_jitter, leaf_colour_jitter : float
        Relative per-channel jitter of :data:`LEAF_BASE_RGB` per plant and per leaf.
    fruit_vertical_semi_axis_m, fruit_horizontal_semi_axis_m : (float, float)
        Fruit semi-axes. Table 6.1: fruit A 8.9 x 5.1 x 5.1 cm, fruit B 7.8 x 5.2 x 5.2 cm.
    fruit_bottom_height_m : (float, float)
        Height of the fruit's lowest point above the ground.
    fruit_tilt_deg : float
        Largest tilt of the fruit's axis from the vertical.
    fruit_colour_jitter : float
        Relative per-channel jitter of :data:`FRUIT_BASE_RGB` per fruit.
    fruit_eyes_around : (int, int)
        Fruitlets around the fruit's equator (real fruit: 8 and 13 spirals, 100-200 eyes).
    fruit_texture_size : (int, int)
        ``(width, height)`` of each fruit's texture (longitude x latitude).
    crown_leaves : (int, int)
    crown_leaf_length_m, crown_leaf_width_m : (float, float)
    peduncle_radius_m : float
    """

    leaf_count_mature: tuple[int, int] = (28, 40)
    leaf_count_young: tuple[int, int] = (20, 28)
    leaf_length_mature_m: tuple[float, float] = (0.65, 0.9)
    leaf_length_young_m: tuple[float, float] = (0.25, 0.42)
    inner_length_ratio: tuple[float, float] = (0.6, 0.8)
    leaf_width_mature_m: tuple[float, float] = (0.04, 0.06)
    leaf_width_young_m: tuple[float, float] = (0.025, 0.04)
    elevation_outer_deg: tuple[float, float] = (35.0, 50.0)
    elevation_inner_deg: tuple[float, float] = (66.0, 80.0)
    curvature_outer: tuple[float, float] = (1.3, 2.2)
    curvature_inner: tuple[float, float] = (0.3, 0.9)
    leaf_trough: tuple[float, float] = (0.12, 0.3)
    leaf_twist_rad: float = 0.6
    leaf_segments: int = 8
    leaf_thickness_m: float = 0.003
    stem_height_m: tuple[float, float] = (0.04, 0.1)
    plant_colour_jitter: float = 0.06
    leaf_colour_jitter: float = 0.05
    fruit_vertical_semi_axis_m: tuple[float, float] = (0.078, 0.1)
    fruit_horizontal_semi_axis_m: tuple[float, float] = (0.045, 0.055)
    fruit_bottom_height_m: tuple[float, float] = (0.22, 0.32)
    fruit_tilt_deg: float = 6.0
    fruit_colour_jitter: float = 0.05
    fruit_eyes_around: tuple[int, int] = (12, 16)
    fruit_texture_size: tuple[int, int] = (256, 192)
    crown_leaves: tuple[int, int] = (12, 20)
    crown_leaf_length_m: tuple[float, float] = (0.07, 0.16)
    crown_leaf_width_m: tuple[float, float] = (0.012, 0.02)
    peduncle_radius_m: float = 0.012

    def __post_init__(self) -> None:
        for f in ("leaf_count_mature", "leaf_count_young", "crown_leaves", "fruit_eyes_around"):
            lo, hi = getattr(self, f)
            if not 1 <= lo <= hi:
                raise SceneError(f"PineappleParams.{f}: expected 1 <= low <= high, got "
                                 f"{getattr(self, f)}")
        for f in ("leaf_length_mature_m", "leaf_length_young_m", "inner_length_ratio",
                  "leaf_width_mature_m", "leaf_width_young_m", "fruit_vertical_semi_axis_m",
                  "fruit_horizontal_semi_axis_m", "crown_leaf_length_m", "crown_leaf_width_m",
                  "fruit_bottom_height_m", "stem_height_m"):
            lo, hi = getattr(self, f)
            if not 0 < lo <= hi:
                raise SceneError(f"PineappleParams.{f}: expected 0 < low <= high, got "
                                 f"{getattr(self, f)}")
        if self.leaf_count_mature[1] + self.crown_leaves[1] + 2 > 150:
            raise SceneError("PineappleParams: at most 150 geoms per plant (leaves + crown + "
                             "fruit + peduncle)")
        if self.leaf_segments < 2:
            raise SceneError(f"PineappleParams.leaf_segments: expected >= 2, got "
                             f"{self.leaf_segments}")


@dataclass(frozen=True)
class PlantBuild:
    """What :func:`add_pineapple` added.

    Attributes
    ----------
    geoms : tuple of str
        Names of the plant's geoms (leaves, peduncle, fruit, crown).
    fruit : Ellipsoid or None
        The fruit in the world frame; semi-axes ordered ``(vertical, horizontal, horizontal)``
        (major first, as Table 6.1 lists them).
    fruit_geom : str or None
    leaf_count : int
    bounds_m : (2, 3) float ndarray
        Lower and upper corner of the world-frame box holding the plant's leaves.
    """

    geoms: tuple[str, ...]
    fruit: Ellipsoid | None = None
    fruit_geom: str | None = None
    leaf_count: int = 0
    bounds_m: NDArray[np.float64] | None = None


# --------------------------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LeafMesh:
    """A closed leaf mesh.

    Attributes
    ----------
    vertices : (N, 3) float64 ndarray, metres
    faces : (F, 3) int ndarray
        Counter-clockwise seen from outside.
    texcoords : (N, 2) float64 ndarray
        ``u`` across the leaf (0 left edge, 0.5 midrib, 1 right edge), ``v`` root (0) to tip (1).
    centreline : (S, 3) float64 ndarray
        Midrib points, root to tip.
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    texcoords: NDArray[np.float64]
    centreline: NDArray[np.float64]


@functools.lru_cache(maxsize=8)
def _leaf_faces(segments: int) -> NDArray[np.int64]:
    n = segments + 1

    def top(i: int, j: int) -> int:
        return i * 3 + j

    def bot(i: int, j: int) -> int:
        return n * 3 + i * 3 + j

    faces: list[list[int]] = []
    for i in range(segments):
        for j in range(2):
            a, b, c, d = top(i, j), top(i, j + 1), top(i + 1, j + 1), top(i + 1, j)
            faces += [[a, b, c], [a, c, d]]
            a, b, c, d = bot(i, j), bot(i, j + 1), bot(i + 1, j + 1), bot(i + 1, j)
            faces += [[a, c, b], [a, d, c]]
        a, b, c, d = top(i, 0), top(i + 1, 0), bot(i + 1, 0), bot(i, 0)  # left edge
        faces += [[a, b, c], [a, c, d]]
        a, b, c, d = top(i, 2), top(i + 1, 2), bot(i + 1, 2), bot(i, 2)  # right edge
        faces += [[a, c, b], [a, d, c]]
    for j in range(2):
        a, b, c, d = top(0, j), top(0, j + 1), bot(0, j + 1), bot(0, j)  # root cap
        faces += [[a, c, b], [a, d, c]]
        a, b, c, d = top(segments, j), top(segments, j + 1), bot(segments, j + 1), bot(segments, j)
        faces += [[a, b, c], [a, c, d]]
    out = np.array(faces, dtype=np.int64)
    out.flags.writeable = False
    return out


def leaf_mesh(base: ArrayLike, azimuth_rad: float, elevation_rad: float, curvature: float,
              length_m: float, width_m: float, *, segments: int = 8, trough: float = 0.2,
              thickness_m: float = 0.003, twist_rad: float = 0.0) -> LeafMesh:
    """Mesh of one arching, troughed, tapering leaf.

    Parameters
    ----------
    base : (3,) array_like, metres
        Root of the midrib, in the frame the mesh will be placed in.
    azimuth_rad : float
        Horizontal direction of the leaf.
    elevation_rad : float
        Angle above the horizontal at the root.
    curvature : float
        Elevation lost per metre along the leaf (radians per metre): the arch.
    length_m, width_m : float
        Length along the midrib and largest width.
    segments : int
        Number of segments along the leaf.
    trough : float
        Height of the edges above the midrib, fraction of the local width.
    thickness_m : float
    twist_rad : float
        Rotation of the cross-section about the midrib at the tip (linear from 0 at the root).

    Returns
    -------
    LeafMesh
    """
    s = np.linspace(0.0, length_m, segments + 1)
    t = s / length_m
    alpha = elevation_rad - curvature * s
    tangent = np.stack([np.cos(alpha) * math.cos(azimuth_rad),
                        np.cos(alpha) * math.sin(azimuth_rad), np.sin(alpha)], axis=1)
    # midpoint integration of the tangent
    mid_alpha = elevation_rad - curvature * 0.5 * (s[:-1] + s[1:])
    step = np.stack([np.cos(mid_alpha) * math.cos(azimuth_rad),
                     np.cos(mid_alpha) * math.sin(azimuth_rad), np.sin(mid_alpha)], 1)
    centre = np.asarray(base, np.float64) + np.vstack(
        [np.zeros(3), np.cumsum(step * (length_m / segments), axis=0)])
    width = width_m * (1 - t**2.5) * (0.55 + 0.45 * np.minimum(1.0, t / 0.2)) + 0.0015
    side0 = np.array([-math.sin(azimuth_rad), math.cos(azimuth_rad), 0.0])
    normal0 = np.cross(tangent, side0)
    tw = (twist_rad * t)[:, None]
    side = side0[None, :] * np.cos(tw) + normal0 * np.sin(tw)
    normal = np.cross(tangent, side)
    lift = (trough * width)[:, None] * normal
    half = (0.5 * width)[:, None] * side
    top = np.stack([centre + half + lift, centre, centre - half + lift], axis=1)
    bottom = top - thickness_m * normal[:, None, :]
    vertices = np.concatenate([top.reshape(-1, 3), bottom.reshape(-1, 3)])
    uv = np.stack(np.meshgrid(np.array([0.0, 0.5, 1.0]), t, indexing="xy"), -1).reshape(-1, 2)
    return LeafMesh(vertices, _leaf_faces(segments), np.concatenate([uv, uv]), centre)


# --------------------------------------------------------------------------------------------
# the plant
# --------------------------------------------------------------------------------------------


def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(lo_hi[0], lo_hi[1]))


def add_leaf_geom(b: SceneBuilder, name: str, label: str, mesh: LeafMesh, pos: ArrayLike,
                  rgba: ArrayLike, material: str) -> str:
    """Add a leaf mesh (asset ``<name>_mesh``) as a visual-only geom at ``pos``; return ``name``."""
    b.spec.add_mesh(name=f"{name}_mesh", uservert=mesh.vertices.ravel().tolist(),
                    userface=mesh.faces.ravel().tolist(),
                    usertexcoord=mesh.texcoords.ravel().tolist())
    b.add_geom(b.world, name=name, label=label, type=mujoco.mjtGeom.mjGEOM_MESH,
               meshname=f"{name}_mesh", pos=[float(v) for v in pos],
               rgba=[float(c) for c in rgba] + [1.0], material=material, contype=0,
               conaffinity=0, group=0)
    return name


def _inside(points: NDArray, fruit: Ellipsoid, margin: float) -> bool:
    local = (points - fruit.center) @ fruit.rotation
    return bool(np.any(np.sum((local / (fruit.semi_axes + margin)) ** 2, axis=1) < 1))


def _tinted(base: ArrayLike, rng: np.random.Generator, jitter: float) -> NDArray[np.float64]:
    return np.clip(np.asarray(base, np.float64) * (1 + rng.uniform(-jitter, jitter, 3)), 0, 1)


def add_pineapple(b: SceneBuilder, name: str, position: ArrayLike, rng: np.random.Generator,
                  params: PineappleParams, *, stage: PlantStage | str = PlantStage.MATURE,
                  fruit: bool = False,
                  fruit_semi_axes_m: tuple[float, float, float] | None = None,
                  fruit_bottom_m: float | None = None, leaf_material: str = "leaf",
                  labels: tuple[str, str, str] = ("plant", "fruit", "crown"),
                  leaf_length_scale: float = 1.0) -> PlantBuild:
    """Add one pineapple plant to a scene.

    Parameters
    ----------
    b : SceneBuilder
        Its labels must include ``labels``; it must hold the material ``leaf_material`` (a
        :func:`~sim.textures.leaf_texture` image material).
    name : str
        Prefix of the plant's geom and asset names.
    position : (2,) or (3,) array_like, metres
        Ground point under the stem (world frame, z up).
    rng : numpy.random.Generator
    params : PineappleParams
    stage : PlantStage
        Young plants are smaller, have fewer leaves and never a fruit.
    fruit : bool
        Give a mature plant a fruit with a crown.
    fruit_semi_axes_m : (float, float, float), optional
        ``(vertical, horizontal, horizontal)`` semi-axes instead of drawing them (the mock
        field's fruits A and B of Table 6.1).
    fruit_bottom_m : float, optional
        Height of the fruit's lowest point instead of drawing it from
        ``params.fruit_bottom_height_m``.
    leaf_material : str
    labels : (str, str, str)
        Labels of the leaves and peduncle, the fruit, and the crown.
    leaf_length_scale : float
        Multiplies every leaf length (for leaves-only companion plants).

    Returns
    -------
    PlantBuild
    """
    stage = coerce_enum("stage", stage, PlantStage, error=SceneError)
    if fruit and stage != "mature":
        raise SceneError("a young plant carries no fruit")
    p3 = np.zeros(3)
    p3[: len(np.asarray(position))] = np.asarray(position, np.float64)
    mature = stage is PlantStage.MATURE
    geoms: list[str] = []
    leaf_label, fruit_label, crown_label = labels
    plant_tint = _tinted(LEAF_BASE_RGB, rng, params.plant_colour_jitter)

    fruit_e: Ellipsoid | None = None
    if fruit:
        if fruit_semi_axes_m is None:
            a = _u(rng, params.fruit_vertical_semi_axis_m)
            b1 = _u(rng, params.fruit_horizontal_semi_axis_m)
            b2 = float(np.clip(b1 * rng.uniform(0.95, 1.05), *params.fruit_horizontal_semi_axis_m))
        else:
            a, b1, b2 = (float(v) for v in fruit_semi_axes_m)
        tilt = math.radians(params.fruit_tilt_deg) * math.sqrt(float(rng.uniform()))
        tilt_dir = float(rng.uniform(0, 2 * math.pi))
        yaw = float(rng.uniform(0, 2 * math.pi))
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, [0.0, 0.0, yaw], "xyz")
        q_tilt = np.zeros(4)
        mujoco.mju_axisAngle2Quat(q_tilt, [math.cos(tilt_dir), math.sin(tilt_dir), 0.0], tilt)
        mujoco.mju_mulQuat(quat, q_tilt, quat)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        rot = rot.reshape(3, 3)
        bottom = _u(rng, params.fruit_bottom_height_m)
        if fruit_bottom_m is not None:
            bottom = float(fruit_bottom_m)
        # lowest point of a tilted ellipsoid: centre_z - sqrt(sum((R[2, i] * axis_i)^2))
        reach = math.sqrt((rot[2, 0] * b1) ** 2 + (rot[2, 1] * b2) ** 2 + (rot[2, 2] * a) ** 2)
        centre = p3 + np.array([0.0, 0.0, bottom + reach])
        # Ellipsoid record: major (vertical) axis first; (z, x, y) is a cyclic permutation
        fruit_e = Ellipsoid(centre, np.array([a, b1, b2]), rot[:, [2, 0, 1]])
        colour = _tinted(FRUIT_BASE_RGB, rng, params.fruit_colour_jitter)
        tex = fruit_texture(rng, colour, vertical_m=a, horizontal_m=0.5 * (b1 + b2),
                            eyes_around=int(rng.integers(params.fruit_eyes_around[0],
                                                         params.fruit_eyes_around[1] + 1)),
                            size=params.fruit_texture_size)
        mat = b.add_image_material(f"{name}_skin", tex)
        m = b.spec.material(mat)
        m.specular, m.shininess = 0.15, 0.2
        b.add_geom(b.world, name=f"{name}_fruit", label=fruit_label,
                   type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=[b1, b2, a],
                   pos=centre.tolist(), quat=quat.tolist(), material=mat, contype=0,
                   conaffinity=0, group=FRUIT_GROUP)
        geoms.append(f"{name}_fruit")
        stalk_top = centre[2] - reach + 0.01
        b.add_geom(b.world, name=f"{name}_peduncle", label=leaf_label,
                   type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                   size=[params.peduncle_radius_m, 0.5 * stalk_top],
                   pos=[p3[0], p3[1], p3[2] + 0.5 * stalk_top], rgba=[*plant_tint * 0.9, 1.0],
                   contype=0, conaffinity=0)
        geoms.append(f"{name}_peduncle")

    counts = params.leaf_count_mature if mature else params.leaf_count_young
    n_leaves = int(rng.integers(counts[0], counts[1], endpoint=True))
    outer_len = _u(rng, params.leaf_length_mature_m if mature else params.leaf_length_young_m)
    outer_len *= leaf_length_scale
    inner_ratio = _u(rng, params.inner_length_ratio)
    width = _u(rng, params.leaf_width_mature_m if mature else params.leaf_width_young_m)
    stem_h = _u(rng, params.stem_height_m) * (1.0 if mature else 0.6)
    phase = float(rng.uniform(0, 2 * math.pi))
    golden = math.pi * (3 - math.sqrt(5))
    lo, hi = p3.copy(), p3.copy()
    for k in range(n_leaves):
        frac = k / max(n_leaves - 1, 1)                 # 0 outermost .. 1 innermost
        az = phase + k * golden + float(rng.normal(0, 0.12))
        elev = math.radians((1 - frac) * _u(rng, params.elevation_outer_deg)
                            + frac * _u(rng, params.elevation_inner_deg))
        curv = (1 - frac) * _u(rng, params.curvature_outer) + frac * _u(rng,
                                                                       params.curvature_inner)
        length = outer_len * (1 - frac * (1 - inner_ratio)) * float(rng.uniform(0.9, 1.1))
        lw = width * float(rng.uniform(0.85, 1.1)) * (1 - 0.3 * frac)
        root = np.array([0.02 * math.cos(az), 0.02 * math.sin(az), stem_h * (0.6 + 0.4 * frac)])
        kw = dict(segments=params.leaf_segments, trough=_u(rng, params.leaf_trough),
                  thickness_m=params.leaf_thickness_m,
                  twist_rad=float(rng.uniform(-params.leaf_twist_rad, params.leaf_twist_rad)))
        mesh = leaf_mesh(root, az, elev, curv, length, lw, **kw)
        for _ in range(12):   # keep the tip above ground and the leaf outside the fruit
            lowest = float(mesh.centreline[:, 2].min())
            hits_fruit = fruit_e is not None and _inside(mesh.centreline + p3, fruit_e, 0.015)
            if lowest >= 0.015 and not hits_fruit:
                break
            if lowest < 0.015:
                curv *= 0.8
            if hits_fruit:
                elev -= math.radians(6)
            mesh = leaf_mesh(root, az, elev, curv, length, lw, **kw)
        colour = _tinted(plant_tint, rng, params.leaf_colour_jitter) / LEAF_TEXTURE_MEAN
        lo = np.minimum(lo, mesh.vertices.min(0) + p3)
        hi = np.maximum(hi, mesh.vertices.max(0) + p3)
        geoms.append(add_leaf_geom(b, f"{name}_leaf{k}", leaf_label, mesh, p3,
                                    np.clip(colour, 0, 1), leaf_material))

    if fruit_e is not None:
        top = fruit_e.center + fruit_e.rotation[:, 0] * fruit_e.semi_axes[0] * 0.93
        n_crown = int(rng.integers(params.crown_leaves[0], params.crown_leaves[1], endpoint=True))
        crown_len = _u(rng, params.crown_leaf_length_m)
        crown_w = _u(rng, params.crown_leaf_width_m)
        crown_phase = float(rng.uniform(0, 2 * math.pi))
        for k in range(n_crown):
            frac = k / max(n_crown - 1, 1)
            az = crown_phase + k * golden
            elev = math.radians(40 + 45 * frac + float(rng.normal(0, 4)))
            length = crown_len * (1 - 0.45 * frac) * float(rng.uniform(0.85, 1.1))
            mesh = leaf_mesh(np.array([0.006 * math.cos(az), 0.006 * math.sin(az), 0.0]), az,
                             elev, float(rng.uniform(2.0, 5.0)), length,
                             crown_w * (1 - 0.35 * frac), segments=5,
                             trough=_u(rng, params.leaf_trough), thickness_m=0.002,
                             twist_rad=float(rng.uniform(-0.4, 0.4)))
            colour = _tinted(plant_tint, rng, params.leaf_colour_jitter) / LEAF_TEXTURE_MEAN
            geoms.append(add_leaf_geom(b, f"{name}_crown{k}", crown_label, mesh, top,
                                        np.clip(colour, 0, 1), leaf_material))
    return PlantBuild(tuple(geoms), fruit_e, f"{name}_fruit" if fruit_e is not None else None,
                      n_leaves, np.stack([lo, hi]))
