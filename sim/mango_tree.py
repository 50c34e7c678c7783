"""Procedural mango trees (Mangifera indica) built through :class:`~sim.scene.SceneBuilder`.

A tree is a grey-pink trunk that forks into a few thick main branches, each carrying thinner
secondary branches; thin twigs end at *shoots* scattered in the outer shell of an ellipsoidal
canopy. Each shoot carries a whorl of long, narrow, glossy leaves (mango leaves cluster at the
shoot tips), so the canopy is a dense shell of leaves around a sparse woody interior. All leaves
of one tree are a single mesh whose texture is an atlas of leaf colours (mostly greens, a few
reddish young leaves and purplish old leaves, dissertation 5.3.3), which keeps the geom count
low: a tree is about 60 wood geoms, one leaf mesh, a sign and its fruit.

Fruit hang below shoots on stalks, singly or in bunches of 2-4 sharing one peduncle. A fruit is
an ellipsoid geom (length 8-12 cm) with a green skin texture, lenticels and, on some fruit, a red
blush; fruit are green at stone hardening (5.2.1). Trunk and thick branches are given a grey-pink
colour close to the fruit's (5.2.4, Method A: "Trunks and thick branches had a gray-pink color
similar to that of the fruits"), with :data:`WOOD_FRUIT_DELTA_E` below
:data:`WOOD_FRUIT_DELTA_E_MAX`. A white sign with a dark tree number is nailed to the trunk
facing the camera's side of the row (5.3.3, false positives from "white signs labeling the
tree number").

Every property is drawn from a range of :class:`MangoTreeParams` with the caller's generator; the
image textures (leaf atlas, skins, bark, sign) come from :mod:`sim.textures`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import NON_NEGATIVE, POSITIVE, validated
from algorithms.colour import delta_e76
from algorithms.types import Ellipsoid
from sim.errors import SceneError
from sim.scene import SceneBuilder
from sim.textures import (
    LEAF_ATLAS_CELLS,
    bark_texture,
    fruit_skin_texture,
    leaf_atlas,
    sign_texture,
)

__all__ = [
    "BLUSH_RGB",
    "FRUIT_GROUP",
    "FRUIT_RGB",
    "LEAF_GREEN_RGB",
    "OLD_LEAF_RGB",
    "WOOD_FRUIT_DELTA_E",
    "WOOD_FRUIT_DELTA_E_MAX",
    "WOOD_RGB",
    "YOUNG_LEAF_RGB",
    "FruitInfo",
    "MangoTreeParams",
    "TreeBuild",
    "add_mango_tree",
]

FRUIT_RGB: tuple[float, float, float] = (0.55, 0.56, 0.40)
"""Mean albedo of a green mango at stone hardening (sRGB in [0, 1]): a pale grey-green, as the
fruit look under white LED lamps at night."""

BLUSH_RGB: tuple[float, float, float] = (0.62, 0.27, 0.25)
"""Albedo at the centre of a fruit's red blush."""

WOOD_RGB: tuple[float, float, float] = (0.57, 0.53, 0.46)
"""Mean albedo of trunk and thick branches: grey-pink, close to :data:`FRUIT_RGB` on purpose."""

LEAF_GREEN_RGB: tuple[float, float, float] = (0.13, 0.27, 0.09)
"""Mean albedo of a mature (dark, glossy) green leaf."""

YOUNG_LEAF_RGB: tuple[float, float, float] = (0.48, 0.24, 0.14)
"""Mean albedo of reddish-bronze young foliage (a flush), a false-positive cause in 5.3.3."""

OLD_LEAF_RGB: tuple[float, float, float] = (0.33, 0.17, 0.27)
"""Mean albedo of purplish old leaves, a false-positive cause in 5.3.3."""

WOOD_FRUIT_DELTA_E_MAX: float = 15.0
"""Design bound on the CIE76 Delta E*ab between :data:`WOOD_RGB` and :data:`FRUIT_RGB`.

Delta E about 10-15 is plainly visible side by side, but comparable to the spread that lamp
fall-off and shading give each class, so a colour filter separates trunk from fruit poorly, as
the dissertation reports for Method A (5.2.4)."""

WOOD_FRUIT_DELTA_E: float = delta_e76(WOOD_RGB, FRUIT_RGB)
"""CIE76 Delta E*ab between :data:`WOOD_RGB` and :data:`FRUIT_RGB` (13.7)."""

#: MuJoCo geom group of the fruit ellipsoids (everything else is in group 0).
FRUIT_GROUP = 1

# --------------------------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(spacing_m=POSITIVE, fruit_tilt_deg=NON_NEGATIVE, fruit_colour_jitter=NON_NEGATIVE,
           sign_size_m=POSITIVE, sign_height_m=NON_NEGATIVE)
class MangoTreeParams:
    """Ranges of one tree's geometry and colour; each value is drawn uniformly from its range.

    The defaults describe the trees of the Calibration Set's orchard (Orchard 1 of Table 5.1):
    trees whose whole canopy fits an image taken 2 m from the trunk (5.2.2), at a spacing less
    than the canopy diameter so that adjacent canopies intermesh (5.2.3). Lengths in metres.

    Attributes
    ----------
    spacing_m : float
        Distance between trunks along the row.
    canopy_radius_m : (float, float)
        Horizontal semi-axis of the canopy ellipsoid (along and across the row alike).
    canopy_bottom_m, canopy_top_m : (float, float)
        Height of the canopy's lowest and highest leaves.
    trunk_height_m : (float, float)
        Height of the fork where the main branches leave the trunk.
    trunk_radius_m : (float, float)
    main_branches : (int, int)
        Thick branches from the fork (inclusive range).
    secondary_per_main : (int, int)
        Thinner branches on each main branch.
    shoots : (int, int)
        Leafy shoot tips in the canopy's outer shell.
    shell_depth : float
        Shoots lie between ``1 - shell_depth`` and 1 of the canopy ellipsoid's radius.
    twig_fraction : float
        Fraction of shoots joined to the branches by a visible twig.
    leaves_per_shoot : (int, int)
    leaf_length_m : (float, float)
        Mango leaves are 15-35 cm long.
    leaf_width_ratio : (float, float)
        Width / length of a leaf.
    young_leaf_fraction, old_leaf_fraction : float
        Shares of reddish young and purplish old leaves (5.3.3); the rest are green.
    fruit_count : (int, int)
        Fruit on the tree (singles and bunch members together).
    bunch_probability : float
        Chance that a fruiting shoot carries a bunch rather than a single fruit.
    bunch_size : (int, int)
        Fruit in a bunch (2-4).
    fruit_length_m : (float, float)
        Length (stalk to tip) of a fruit; 8-12 cm at stone hardening.
    fruit_width_ratio, fruit_thickness_ratio : (float, float)
        Width / length and thickness / width of a fruit.
    fruit_tilt_deg : float
        Largest tilt of a hanging fruit's axis from the vertical.
    fruit_colour_jitter : float
        Relative per-channel jitter of :data:`FRUIT_RGB` per fruit.
    blush_probability : float
        Chance that a fruit has a red blush.
    blush_extent : (float, float)
        Share of the skin the blush covers.
    stalk_length_m : (float, float)
    sign_size_m : (float, float)
        Width and height of the white tree-number sign.
    sign_height_m : float
        Height of the sign's centre on the trunk.
    """

    spacing_m: float = 1.8
    canopy_radius_m: tuple[float, float] = (0.8, 0.95)
    canopy_bottom_m: tuple[float, float] = (0.5, 0.65)
    canopy_top_m: tuple[float, float] = (2.2, 2.45)
    trunk_height_m: tuple[float, float] = (0.45, 0.65)
    trunk_radius_m: tuple[float, float] = (0.07, 0.10)
    main_branches: tuple[int, int] = (3, 5)
    secondary_per_main: tuple[int, int] = (2, 4)
    shoots: tuple[int, int] = (150, 180)
    shell_depth: float = 0.35
    twig_fraction: float = 0.25
    leaves_per_shoot: tuple[int, int] = (10, 16)
    leaf_length_m: tuple[float, float] = (0.15, 0.26)
    leaf_width_ratio: tuple[float, float] = (0.2, 0.28)
    young_leaf_fraction: float = 0.06
    old_leaf_fraction: float = 0.06
    fruit_count: tuple[int, int] = (30, 55)
    bunch_probability: float = 0.35
    bunch_size: tuple[int, int] = (2, 4)
    fruit_length_m: tuple[float, float] = (0.08, 0.12)
    fruit_width_ratio: tuple[float, float] = (0.68, 0.8)
    fruit_thickness_ratio: tuple[float, float] = (0.85, 0.95)
    fruit_tilt_deg: float = 25.0
    fruit_colour_jitter: float = 0.06
    blush_probability: float = 0.3
    blush_extent: tuple[float, float] = (0.1, 0.3)
    stalk_length_m: tuple[float, float] = (0.04, 0.12)
    sign_size_m: tuple[float, float] = (0.2, 0.14)
    sign_height_m: float = 0.4

    def __post_init__(self) -> None:
        for f in ("main_branches", "secondary_per_main", "shoots", "leaves_per_shoot",
                  "fruit_count", "bunch_size"):
            lo, hi = getattr(self, f)
            if not 0 <= lo <= hi:
                raise SceneError(f"MangoTreeParams.{f}: expected 0 <= low <= high, got "
                                 f"{getattr(self, f)}")
        for f in ("canopy_radius_m", "canopy_bottom_m", "canopy_top_m", "trunk_height_m",
                  "trunk_radius_m", "leaf_length_m", "leaf_width_ratio", "fruit_length_m",
                  "fruit_width_ratio", "fruit_thickness_ratio", "blush_extent",
                  "stalk_length_m"):
            lo, hi = getattr(self, f)
            if not 0 < lo <= hi:
                raise SceneError(f"MangoTreeParams.{f}: expected 0 < low <= high, got "
                                 f"{getattr(self, f)}")
        if self.canopy_bottom_m[1] >= self.canopy_top_m[0]:
            raise SceneError("MangoTreeParams: canopy_bottom_m must lie below canopy_top_m")
        if self.trunk_height_m[1] >= self.canopy_top_m[0]:
            raise SceneError("MangoTreeParams: trunk_height_m must lie below canopy_top_m")
        if self.bunch_size[0] < 2:
            raise SceneError(f"MangoTreeParams.bunch_size: a bunch has >= 2 fruit, got "
                             f"{self.bunch_size}")
        for f in ("shell_depth", "twig_fraction", "young_leaf_fraction", "old_leaf_fraction",
                  "bunch_probability", "blush_probability"):
            if not 0 <= getattr(self, f) <= 1:
                raise SceneError(f"MangoTreeParams.{f}: expected a fraction in [0, 1], got "
                                 f"{getattr(self, f)}")
        if self.young_leaf_fraction + self.old_leaf_fraction > 1:
            raise SceneError("MangoTreeParams: young_leaf_fraction + old_leaf_fraction > 1")
        if self.spacing_m <= 0:
            raise SceneError(f"MangoTreeParams.spacing_m: expected > 0, got {self.spacing_m}")


@dataclass(frozen=True)
class FruitInfo:
    """One fruit of a tree.

    Attributes
    ----------
    geom : str
        Name of its ellipsoid geom.
    ellipsoid : Ellipsoid
        World frame; semi-axes ``(length/2, width/2, thickness/2)``, axis 0 along the fruit.
    bunch : int or None
        Index of its bunch within the tree, None for a single fruit.
    """

    geom: str
    ellipsoid: Ellipsoid
    bunch: int | None


@dataclass(frozen=True)
class TreeBuild:
    """What :func:`add_mango_tree` added.

    Attributes
    ----------
    fruits : tuple of FruitInfo
    geoms : int
        Number of geoms the tree added.
    leaves : int
        Number of leaves in its leaf mesh.
    """

    fruits: tuple[FruitInfo, ...]
    geoms: int
    leaves: int


# --------------------------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------------------------


def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(lo_hi[0], lo_hi[1]))


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / (np.linalg.norm(v) + 1e-12)


def _leaf_quads(rng: np.random.Generator, shoots: NDArray[np.float64],
                outward: NDArray[np.float64], params: MangoTreeParams, kind: NDArray[np.int64]
                ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], int]:
    """Vertices, faces and texture coordinates of all leaves of a tree (one mesh).

    A leaf is a lanceolate hexagon (base, two shoulders each side, tip) folded along its midrib,
    with separate front and back copies (opposite windings, so both sides are lit and drawn).
    Each shoot carries a whorl of leaves radiating from it, facing roughly outwards and drooping.
    """
    n_shoots = len(shoots)
    per = rng.integers(params.leaves_per_shoot[0], params.leaves_per_shoot[1] + 1, n_shoots)
    shoot = np.repeat(np.arange(n_shoots), per)
    n = len(shoot)
    k_in = np.arange(n) - np.repeat(np.cumsum(per) - per, per)
    tangent = np.cross(outward, rng.normal(size=(n_shoots, 3)))
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True) + 1e-12
    bitangent = np.cross(outward, tangent)
    phase = rng.uniform(0, 2 * math.pi, n_shoots)
    az = phase[shoot] + 2 * math.pi * k_in / per[shoot] + rng.normal(0, 0.25, n)
    n_out = outward[shoot]
    radial = np.cos(az)[:, None] * tangent[shoot] + np.sin(az)[:, None] * bitangent[shoot]
    d = radial + rng.uniform(0.1, 0.7, n)[:, None] * n_out
    d[:, 2] -= rng.uniform(0.0, 0.5, n)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    normal = n_out + 0.5 * rng.normal(size=(n, 3))
    side = np.cross(d, normal)
    side /= np.linalg.norm(side, axis=1, keepdims=True) + 1e-12
    normal = np.cross(side, d)
    length = rng.uniform(*params.leaf_length_m, n)
    width = length * rng.uniform(*params.leaf_width_ratio, n)
    fold = rng.uniform(0.05, 0.25, n) * width
    root = shoots[shoot] + 0.02 * d
    # outline in leaf coordinates: (along, across) in units of (length, width)
    outline = np.array([[0.0, 0.0], [0.3, -0.5], [0.65, -0.42], [1.0, 0.0], [0.65, 0.42],
                        [0.3, 0.5]])
    pts = (root[:, None, :]
           + outline[None, :, :1] * (length[:, None, None] * d[:, None, :])
           + outline[None, :, 1:] * (width[:, None, None] * side[:, None, :])
           + (2 * np.abs(outline[None, :, 1:])) * (fold[:, None, None] * normal[:, None, :]))
    u = rng.uniform(size=n)
    p_young, p_old = params.young_leaf_fraction, params.old_leaf_fraction
    leaf_kind = np.where(u < p_young, 1, np.where(u < p_young + p_old, 2, 0))
    cells = np.arange(len(kind))
    cell_of = np.empty(n, np.int64)
    pick = rng.integers(0, 1 << 30, n)
    for kk in range(3):
        pool = cells[kind == kk]
        if not len(pool):
            pool = cells
        sel = leaf_kind == kk
        cell_of[sel] = pool[pick[sel] % len(pool)]
    r0, c0 = np.divmod(cell_of, LEAF_ATLAS_CELLS)
    cell = 1.0 / LEAF_ATLAS_CELLS
    # texture: across the leaf -> atlas columns, along the leaf -> atlas rows
    uv = np.stack([(c0[:, None] + 0.5 + 0.8 * outline[None, :, 1]) * cell,
                   (r0[:, None] + 0.1 + 0.8 * outline[None, :, 0]) * cell], axis=2)
    front = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    back = front[:, ::-1] + 6
    base = 12 * np.arange(n)[:, None, None]
    faces = np.concatenate([front[None] + base, back[None] + base], axis=1).reshape(-1, 3)
    verts = np.concatenate([pts, pts], axis=1).reshape(-1, 3)
    tcs = np.concatenate([uv, uv], axis=1).reshape(-1, 2)
    return verts, faces, tcs, n


def _capsule(b: SceneBuilder, name: str, a: NDArray, c: NDArray, radius: float,
             material: str) -> None:
    b.add_geom(b.world, name=name, label="wood", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
               fromto=[*map(float, a), *map(float, c)], size=[float(radius), 0, 0],
               material=material, contype=0, conaffinity=0)


def _quat_from_matrix(rot: NDArray[np.float64]) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=np.float64).ravel())
    return q.tolist()


def add_mango_tree(b: SceneBuilder, name: str, position: ArrayLike, rng: np.random.Generator,
                   params: MangoTreeParams, *, sign_number: int | None = None,
                   sign_side: float = -1.0) -> TreeBuild:
    """Add one mango tree to a scene.

    Parameters
    ----------
    b : SceneBuilder
        Its labels must include ``fruit``, ``leaf``, ``wood`` and ``sign``.
    name : str
        Prefix of the tree's geom and asset names.
    position : (2,) or (3,) array_like, metres
        Ground point at the trunk's foot (world frame, z up).
    rng : numpy.random.Generator
        Draws everything about the tree; the same generator state gives the same tree whatever
        else the scene holds.
    params : MangoTreeParams
    sign_number : int, optional
        Put a white sign with this number on the trunk.
    sign_side : float
        The sign faces ``-y`` (``-1``, towards a camera on the -y side of the row) or ``+y``.

    Returns
    -------
    TreeBuild
    """
    p0 = np.zeros(3)
    p0[: len(np.asarray(position))] = np.asarray(position, np.float64)
    geoms = 0
    radius = _u(rng, params.canopy_radius_m)
    ry = radius * float(rng.uniform(0.9, 1.05))
    bottom, top = _u(rng, params.canopy_bottom_m), _u(rng, params.canopy_top_m)
    centre = p0 + np.array([float(rng.normal(0, 0.05)), float(rng.normal(0, 0.05)),
                            0.5 * (bottom + top)])
    semi = np.array([radius, ry, 0.5 * (top - bottom)])

    bark = b.add_image_material(f"{name}_bark", bark_texture(rng, WOOD_RGB),
                                repeat=(1.0, 2.0))
    mb = b.spec.material(bark)
    mb.specular, mb.shininess = 0.1, 0.1
    # trunk and main branches
    fork = p0 + np.array([0.0, 0.0, _u(rng, params.trunk_height_m)])
    r_trunk = _u(rng, params.trunk_radius_m)
    _capsule(b, f"{name}_trunk", p0, fork, r_trunk, bark)
    geoms += 1
    wood_points = [fork]
    n_main = int(rng.integers(params.main_branches[0], params.main_branches[1] + 1))
    phase = float(rng.uniform(0, 2 * math.pi))
    for i in range(n_main):
        az = phase + 2 * math.pi * i / n_main + float(rng.normal(0, 0.3))
        elev = math.radians(float(rng.uniform(35, 65)))
        d = np.array([math.cos(elev) * math.cos(az), math.cos(elev) * math.sin(az),
                      math.sin(elev)])
        # reach about 65 % of the way from the fork to the canopy surface along d
        local = (fork - centre) / semi
        dl = d / semi
        qa, qb, qc = dl @ dl, 2 * local @ dl, local @ local - 1
        t_surf = (-qb + math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
        tip = fork + d * t_surf * float(rng.uniform(0.55, 0.75))
        r_main = r_trunk * float(rng.uniform(0.5, 0.7))
        _capsule(b, f"{name}_main{i}", fork, tip, r_main, bark)
        geoms += 1
        wood_points.append(tip)
        n_sec = int(rng.integers(params.secondary_per_main[0],
                                 params.secondary_per_main[1] + 1))
        for j in range(n_sec):
            start = fork + (tip - fork) * float(rng.uniform(0.4, 0.95))
            d2 = _unit(d + 0.9 * _unit(rng.normal(size=3)) + np.array([0, 0, 0.3]))
            local = (start - centre) / semi
            dl = d2 / semi
            qa, qb, qc = dl @ dl, 2 * local @ dl, local @ local - 1
            t2 = (-qb + math.sqrt(max(qb * qb - 4 * qa * qc, 0.0))) / (2 * qa)
            end = start + d2 * t2 * float(rng.uniform(0.6, 0.85))
            _capsule(b, f"{name}_sec{i}_{j}", start, end, r_main * float(rng.uniform(0.35, 0.55)),
                     bark)
            geoms += 1
            wood_points.append(end)
    wood = np.array(wood_points)

    # shoots in the canopy's outer shell, none below the canopy bottom or inside the ground
    n_shoots = int(rng.integers(params.shoots[0], params.shoots[1] + 1))
    dirs = rng.normal(size=(n_shoots, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    depth = 1 - params.shell_depth * rng.uniform(size=n_shoots) ** 1.5
    shoots = centre + dirs * semi * depth[:, None]
    shoots[:, 2] = np.maximum(shoots[:, 2], p0[2] + bottom)
    outward = dirs / semi
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    twig_mat = b.spec.add_material(name=f"{name}_twig", rgba=[*(np.asarray(WOOD_RGB) * 0.55),
                                                              1.0], specular=0.1, shininess=0.1)
    for s in np.nonzero(rng.uniform(size=n_shoots) < params.twig_fraction)[0]:
        near = wood[np.argmin(np.linalg.norm(wood - shoots[s], axis=1))]
        b.add_geom(b.world, name=f"{name}_twig{s}", label="wood",
                   type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                   fromto=[*map(float, near), *map(float, shoots[s])], size=[0.008, 0, 0],
                   material=twig_mat.name, contype=0, conaffinity=0)
        geoms += 1

    # leaves: one mesh per tree
    atlas, kind = leaf_atlas(rng, (LEAF_GREEN_RGB, YOUNG_LEAF_RGB, OLD_LEAF_RGB),
                             params.young_leaf_fraction, params.old_leaf_fraction)
    leaf_mat = b.add_image_material(f"{name}_leafatlas", atlas)
    m = b.spec.material(leaf_mat)
    m.specular, m.shininess = 0.35, 0.6
    verts, faces, tcs, n_leaves = _leaf_quads(rng, shoots, outward, params, kind)
    mesh = b.spec.add_mesh(name=f"{name}_leaves_mesh", uservert=verts.ravel().tolist(),
                           userface=faces.ravel().tolist(), usertexcoord=tcs.ravel().tolist())
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    b.add_geom(b.world, name=f"{name}_leaves", label="leaf", type=mujoco.mjtGeom.mjGEOM_MESH,
               meshname=f"{name}_leaves_mesh", material=leaf_mat, contype=0, conaffinity=0)
    geoms += 1

    # fruit on stalks below shoots, singly and in bunches
    fruits: list[FruitInfo] = []
    target = int(rng.integers(params.fruit_count[0], params.fruit_count[1] + 1))
    lower = np.nonzero(shoots[:, 2] < centre[2] + 0.6 * semi[2])[0]
    order = rng.permutation(lower if len(lower) else np.arange(n_shoots))
    skins = []
    stalk_mat = b.spec.add_material(name=f"{name}_stalk", rgba=[0.30, 0.36, 0.16, 1.0],
                                    specular=0.05, shininess=0.1)
    n_bunch = 0
    for s in order:
        if len(fruits) >= target:
            break
        size = 1
        if rng.uniform() < params.bunch_probability:
            size = int(rng.integers(params.bunch_size[0], params.bunch_size[1] + 1))
        size = min(size, target - len(fruits)) if target - len(fruits) >= 2 else 1
        bunch = n_bunch if size > 1 else None
        n_bunch += size > 1
        knot = shoots[s] - np.array([0.0, 0.0, 0.03])
        az0 = float(rng.uniform(0, 2 * math.pi))
        for f in range(size):
            length = _u(rng, params.fruit_length_m)
            width = length * _u(rng, params.fruit_width_ratio)
            thick = width * _u(rng, params.fruit_thickness_ratio)
            a, bw, ct = 0.5 * length, 0.5 * width, 0.5 * thick
            if size == 1:
                hang = _unit(np.array([*(0.25 * rng.normal(size=2)), -1.0]))
            else:
                az = az0 + 2 * math.pi * f / size + float(rng.normal(0, 0.2))
                spread = math.radians(float(rng.uniform(20, 40)))
                hang = np.array([math.sin(spread) * math.cos(az),
                                 math.sin(spread) * math.sin(az), -math.cos(spread)])
            stalk = _u(rng, params.stalk_length_m)
            stalk_end = knot + hang * stalk
            tilt = math.radians(params.fruit_tilt_deg) * float(rng.uniform())
            axis = _unit(hang + math.sin(tilt) * _unit(rng.normal(size=3)))
            if axis[2] > -0.3:
                axis = _unit(axis + np.array([0, 0, -0.8]))
            centre_f = stalk_end + axis * a * 0.97
            x1 = _unit(np.cross(axis, rng.normal(size=3)))
            x2 = np.cross(axis, x1)
            rot = np.stack([axis, x1, x2], axis=1)   # columns: length, width, thickness
            b.add_geom(b.world, name=f"{name}_stalk{len(fruits)}", label="wood",
                       type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                       fromto=[*map(float, knot), *map(float, stalk_end)], size=[0.003, 0, 0],
                       material=stalk_mat.name, contype=0, conaffinity=0)
            if not skins or rng.uniform() < 0.3:
                blush = (_u(rng, params.blush_extent)
                         if rng.uniform() < params.blush_probability else 0.0)
                colour = np.clip(np.asarray(FRUIT_RGB) * (1 + rng.uniform(
                    -params.fruit_colour_jitter, params.fruit_colour_jitter, 3)), 0, 1)
                mat = b.add_image_material(f"{name}_skin{len(skins)}",
                                           fruit_skin_texture(rng, colour, blush=blush,
                                                              blush_rgb=BLUSH_RGB))
                ms = b.spec.material(mat)
                ms.specular, ms.shininess = 0.2, 0.3
                skins.append(mat)
            mat = skins[int(rng.integers(len(skins)))]
            gname = f"{name}_fruit{len(fruits)}"
            # MuJoCo ellipsoid size is along the geom's local x, y, z: put the length on z
            rot_geom = rot[:, [1, 2, 0]]
            b.add_geom(b.world, name=gname, label="fruit", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                       size=[bw, ct, a], pos=centre_f.tolist(), quat=_quat_from_matrix(rot_geom),
                       material=mat, contype=0, conaffinity=0, group=FRUIT_GROUP)
            geoms += 2
            fruits.append(FruitInfo(gname, Ellipsoid(centre_f, np.array([a, bw, ct]), rot),
                                    bunch))

    if sign_number is not None:
        sw, sh = params.sign_size_m
        side = 1.0 if sign_side > 0 else -1.0
        y = p0[1] + side * (r_trunk + 0.012)
        z = p0[2] + params.sign_height_m
        b.add_geom(b.world, name=f"{name}_sign", label="sign", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[sw / 2, 0.01, sh / 2], pos=[p0[0], y, z], rgba=[0.92, 0.92, 0.9, 1],
                   contype=0, conaffinity=0)
        face_y = y + side * 0.0105
        quad = np.array([[-sw / 2, face_y - p0[1], -sh / 2], [sw / 2, face_y - p0[1], -sh / 2],
                         [sw / 2, face_y - p0[1], sh / 2], [-sw / 2, face_y - p0[1], sh / 2]])
        quad = quad * [side * -1 if side < 0 else 1, 1, 1]  # keep the text readable
        quad_faces = [0, 1, 2, 0, 2, 3] if side < 0 else [0, 2, 1, 0, 3, 2]
        tex = b.add_image_material(f"{name}_signface", sign_texture(sign_number))
        sm = b.spec.add_mesh(name=f"{name}_signface_mesh", uservert=quad.ravel().tolist(),
                             userface=quad_faces,
                             usertexcoord=[1, 1, 0, 1, 0, 0, 1, 0] if side < 0 else
                             [0, 1, 1, 1, 1, 0, 0, 0])
        sm.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        b.add_geom(b.world, name=f"{name}_signface", label="sign",
                   type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_signface_mesh",
                   pos=[p0[0], p0[1], z], material=tex, contype=0, conaffinity=0)
        geoms += 2
    return TreeBuild(tuple(fruits), geoms, n_leaves)
