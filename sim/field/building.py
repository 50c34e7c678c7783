"""Building a pineapple field (:mod:`sim.field`): layout, light, ground, plants and clutter."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from algorithms.types import Ellipsoid
from sim.field.params import FieldLayout, FieldLight, FieldParams
from sim.field.records import FIELD_LABELS, LightInfo, PlantInfo
from sim.field.world import _CAMERA, _RIG, FieldWorld
from sim.pineapple import PlantStage, add_leaf_geom, add_pineapple, leaf_mesh
from sim.scene import SceneBuilder
from sim.textures import LEAF_TEXTURE_MEAN, leaf_texture, mulch_texture, soil_texture

__all__ = ["build_field"]

#: Albedo of the weeds (a brighter, yellower green than the pineapple leaves).
WEED_RGB = (0.36, 0.55, 0.20)


def _fresh(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    """A SeedSequence that spawns the same children however often the caller reused ``seed``."""
    if isinstance(seed, np.random.SeedSequence):
        return np.random.SeedSequence(seed.entropy, spawn_key=seed.spawn_key,
                                      pool_size=seed.pool_size)
    return np.random.SeedSequence(int(seed))


def _light(b: SceneBuilder, params: FieldParams, rng: np.random.Generator) -> LightInfo:
    kind = params.light
    if kind is FieldLight.AUTO:
        if params.layout is FieldLayout.MOCK:
            kind = FieldLight.EVENING
        else:
            kind = (FieldLight.SUN if rng.uniform() < params.sun_probability
                    else FieldLight.OVERCAST)
    az = float(rng.uniform(0, 2 * math.pi))
    if kind is FieldLight.SUN:
        elev = math.radians(float(rng.uniform(*params.sun_elevation_deg)))
        diffuse = float(rng.uniform(0.7, 0.9)) * np.array([1.0, 0.97, 0.9])
        ambient = float(rng.uniform(0.32, 0.4)) * np.array([0.95, 0.97, 1.0])
        sky = ([0.55, 0.7, 0.92], [0.2, 0.35, 0.6])
    elif kind is FieldLight.OVERCAST:
        elev = math.radians(float(rng.uniform(60, 89)))
        diffuse = float(rng.uniform(0.25, 0.35)) * np.array([0.97, 0.98, 1.0])
        ambient = float(rng.uniform(0.6, 0.7)) * np.array([0.95, 0.97, 1.0])
        sky = ([0.75, 0.77, 0.8], [0.55, 0.57, 0.6])
    else:
        elev = math.radians(float(rng.uniform(*params.evening_elevation_deg)))
        diffuse = float(rng.uniform(0.45, 0.6)) * np.array([1.0, 0.88, 0.74])
        ambient = float(rng.uniform(0.55, 0.62)) * np.array([0.95, 0.95, 1.0])
        sky = ([0.85, 0.65, 0.45], [0.3, 0.3, 0.45])
    direction = -np.array([math.cos(elev) * math.cos(az), math.cos(elev) * math.sin(az),
                           math.sin(elev)])
    b.world.add_light(name="sun", pos=(-5 * direction).tolist(), dir=direction.tolist(),
                      type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=diffuse.tolist(),
                      specular=[0.15, 0.15, 0.15], castshadow=params.shadows)
    b.spec.visual.headlight.ambient = ambient.tolist()
    b.spec.visual.headlight.diffuse = [0.08, 0.08, 0.08]
    b.spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    b.spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                       builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=sky[0], rgb2=sky[1],
                       width=64, height=64)
    return LightInfo(kind, direction, diffuse, ambient)


def _layout(params: FieldParams, rng: np.random.Generator
            ) -> tuple[list[tuple[int, int, NDArray]], list[tuple[float, float, float]],
                       list[int], tuple[float, float, float, float]]:
    """Plant places, row centre lines, fruit A and B plants (mock) and the ground rectangle.

    The rectangle is ``(x0, x1, y0, y1)``.
    """
    places: list[tuple[int, int, NDArray]] = []
    lines = []
    fruit_plants: list[int] = []
    jit = params.position_jitter_m
    if params.layout is FieldLayout.ROWS:
        for r in range(params.rows):
            spacing = float(rng.uniform(*params.plant_spacing_m))
            y = r * params.row_spacing_m + float(rng.normal(0, 0.02))
            xs = []
            for p in range(params.plants_per_row):
                x = p * spacing + float(np.clip(rng.normal(0, jit), -2 * jit, 2 * jit))
                dy = float(np.clip(rng.normal(0, jit), -2 * jit, 2 * jit))
                places.append((r, p, np.array([x, y + dy, 0.0])))
                xs.append(x)
            lines.append((min(xs), max(xs), y))
        x1 = max(line[1] for line in lines)
        y1 = (params.rows - 1) * params.row_spacing_m
        rect = (-2.0, x1 + 2.0, -2.5, y1 + 2.5)
    else:
        length, width = params.bed_size_m
        n, m = params.plants_per_row, params.rows
        for r in range(m):
            y = -width / 2 + (r + 0.5) * width / m
            xs = []
            for p in range(n):
                x = -length / 2 + (p + 0.5) * length / n
                x += float(np.clip(rng.normal(0, jit), -2 * jit, 2 * jit))
                dy = float(np.clip(rng.normal(0, jit), -2 * jit, 2 * jit))
                places.append((r, p, np.array([x, y + dy, 0.0])))
                xs.append(x)
            lines.append((min(xs), max(xs), y))
        # fruits A and B on the front row (row 0, nearest the camera's side), fruit_separation
        # apart: move the two plants nearest -sep/2 and +sep/2 there
        front = [i for i, (r, _, _) in enumerate(places) if r == 0]
        for x_goal in (-params.fruit_separation_m / 2, params.fruit_separation_m / 2):
            i = min((k for k in front if k not in fruit_plants),
                    key=lambda k: abs(places[k][2][0] - x_goal))
            places[i][2][0] = x_goal
            fruit_plants.append(i)
        rect = (-length / 2 - 1.5, length / 2 + 1.5, -width / 2 - 2.0, width / 2 + 1.5)
    return places, lines, fruit_plants, rect


def _add_clutter(b: SceneBuilder, params: FieldParams, rng: np.random.Generator,
                 rect: tuple[float, float, float, float], plant_xy: NDArray) -> None:
    x0, x1, y0, y1 = rect
    area = (x1 - x0) * (y1 - y0)

    def spot() -> NDArray:
        for _ in range(50):
            xy = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if len(plant_xy) == 0 or np.min(np.linalg.norm(plant_xy - xy, axis=1)) > 0.2:
                return xy
        return xy

    for k in range(int(rng.poisson(params.weeds_per_m2 * area))):
        xy = spot()
        tint = np.clip(np.array(WEED_RGB) * (1 + rng.uniform(-0.12, 0.12, 3)), 0, 1)
        for j in range(int(rng.integers(3, 8))):
            az = float(rng.uniform(0, 2 * math.pi))
            mesh = leaf_mesh([0.0, 0.0, 0.005], az, math.radians(float(rng.uniform(20, 70))),
                             float(rng.uniform(3, 8)), float(rng.uniform(0.04, 0.14)),
                             float(rng.uniform(0.008, 0.02)), segments=4,
                             trough=0.1, thickness_m=0.0015)
            lowest = float(mesh.centreline[:, 2].min())
            pos = [float(xy[0]), float(xy[1]), max(0.0, 0.004 - lowest)]
            colour = np.clip(tint * (1 + rng.uniform(-0.05, 0.05, 3))
                             / LEAF_TEXTURE_MEAN, 0, 1)
            add_leaf_geom(b, f"weed{k}_leaf{j}", "other", mesh, pos, colour, "leaf")
    for k in range(int(rng.poisson(params.stones_per_m2 * area))):
        xy = spot()
        s = float(rng.uniform(0.012, 0.04))
        grey = float(rng.uniform(0.35, 0.6))
        b.add_geom(b.world, name=f"stone{k}", label="other",
                   type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                   size=[s, s * float(rng.uniform(0.6, 1.0)), s * float(rng.uniform(0.35, 0.6))],
                   pos=[float(xy[0]), float(xy[1]), 0.0],
                   euler=[0.0, 0.0, float(rng.uniform(0, math.pi))],
                   rgba=[grey * 1.05, grey, grey * 0.92, 1.0], contype=0, conaffinity=0)


#: Tessellation MuJoCo draws the fruit ellipsoids with (``visual.quality``; defaults 28 x 16).
FRUIT_SLICES, FRUIT_STACKS = 96, 64


def build_field(params: FieldParams, seed: int | np.random.SeedSequence) -> FieldWorld:
    """Build a pineapple field.

    Parameters
    ----------
    params : FieldParams
    seed : int or numpy.random.SeedSequence
        Spawned into independent streams for the layout, the plants (one per plant), the
        light, the ground and its clutter, and the robot's motion. The same seed gives the same
        field, whatever was spawned from a passed SeedSequence before.

    Returns
    -------
    FieldWorld

    References
    ----------
    Dissertation 4.3 (rows of young and mature plants filmed from a ground robot) and 6.3.1
    (the mock field, two fruits about 2 m apart in 4 m x 2 m x 0.5 m).
    """
    ss = _fresh(seed)
    layout_ss, plants_ss, light_ss, ground_ss, motion_ss = ss.spawn(5)
    layout_rng = np.random.default_rng(layout_ss)
    ground_rng = np.random.default_rng(ground_ss)
    places, lines, fruit_plants, rect = _layout(params, layout_rng)
    x0, x1, y0, y1 = rect

    b = SceneBuilder(f"pineapple_field_{params.layout}", labels=list(FIELD_LABELS[1:]),
                     offscreen_size=params.offscreen_size)
    extent = 0.5 * math.hypot(x1 - x0, y1 - y0)
    b.spec.stat.extent = extent
    b.spec.stat.center = [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.3]
    b.spec.visual.map.znear = 0.01 / extent       # 1 cm
    b.spec.visual.map.zfar = 60.0 / extent        # 60 m
    q = b.spec.visual.quality
    q.shadowsize = 4096
    # MuJoCo draws ellipsoids as polyhedra inscribed in them: at the default 28 slices the
    # drawn fruit lies 0.36 mm (median) inside its true ellipsoid, and a perfect fit to rendered
    # depth comes out 1.8 % small in volume (measured); at 96 x 64 the gap is ~0.03 mm
    q.numslices, q.numstacks = FRUIT_SLICES, FRUIT_STACKS
    light = _light(b, params, np.random.default_rng(light_ss))

    leaf_tex = leaf_texture(ground_rng)
    b.add_image_material("leaf", leaf_tex)
    m = b.spec.material("leaf")
    m.specular, m.shininess = 0.25, 0.35
    b.add_image_material("soil", soil_texture(ground_rng))
    m = b.spec.material("soil")
    m.texuniform, m.texrepeat, m.specular, m.shininess = True, [1.0, 1.0], 0.05, 0.1
    b.add_geom(b.world, name="ground", label="soil", type=mujoco.mjtGeom.mjGEOM_PLANE,
               size=[0.5 * (x1 - x0), 0.5 * (y1 - y0), 0.1],
               pos=[0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0], material="soil")
    if params.mulch:
        b.add_image_material("mulch", mulch_texture(ground_rng))
        m = b.spec.material("mulch")
        m.texuniform, m.texrepeat, m.specular, m.shininess = True, [1.0, 1.0], 0.3, 0.4
        for r, (xa, xb, y) in enumerate(lines):
            half_w = 0.5 * float(ground_rng.uniform(*params.mulch_width_m))
            if params.layout is FieldLayout.MOCK:
                half_w = min(half_w, 0.5 * params.bed_size_m[1] / params.rows)
            b.add_geom(b.world, name=f"mulch{r}", label="soil", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[0.5 * (xb - xa) + 0.5, half_w, 0.002],
                       pos=[0.5 * (xa + xb), y, 0.002], material="mulch", contype=0,
                       conaffinity=0)

    plant_rngs = [np.random.default_rng(s) for s in plants_ss.spawn(len(places))]
    plants: list[PlantInfo] = []
    fruits: list[tuple[int, int, Ellipsoid]] = []
    fruit_geom_names: list[str] = []
    plant_of_geom: dict[str, int] = {}
    mature = params.stage is PlantStage.MATURE
    for i, (r, p, pos) in enumerate(places):
        rng = plant_rngs[i]
        axes = bottom = None
        if params.layout is FieldLayout.ROWS:
            stage = params.stage
            has_fruit = mature and bool(rng.uniform() < params.fruit_probability)
        else:
            has_fruit = mature and i in fruit_plants
            if has_fruit:
                axes = params.mock_fruit_semi_axes_m[fruit_plants.index(i)]
                bottom = float(rng.uniform(*params.mock_fruit_bottom_height_m))
                stage = PlantStage.MATURE
            else:
                stage = (PlantStage.YOUNG if rng.uniform() < params.mock_young_fraction
                         else PlantStage.MATURE)
        build = add_pineapple(b, f"r{r}p{p}", pos, rng, params.plant, stage=stage,
                              fruit=has_fruit, fruit_semi_axes_m=axes, fruit_bottom_m=bottom)
        fruit_index = None
        if build.fruit is not None:
            fruit_index = len(fruits)
            fruits.append((r, p, build.fruit))
            fruit_geom_names.append(build.fruit_geom)  # type: ignore[arg-type]
        plants.append(PlantInfo(i, r, p, pos.copy(), stage, fruit_index, build.bounds_m))
        for g in build.geoms:
            plant_of_geom[g] = i
    plant_xy = np.array([pl.position_m[:2] for pl in plants])
    _add_clutter(b, params, ground_rng, rect, plant_xy)

    rig = b.add_body(b.world, name=_RIG, mocap=True, pos=[0.0, -1.0, 1.0])
    rig.add_camera(name=_CAMERA, fovy=45.0)
    scene = b.compile()

    geom_plant = np.full(scene.model.ngeom, -1, np.int32)
    for name, i in plant_of_geom.items():
        geom_plant[scene.model.geom(name).id] = i
    fruit_geoms = [scene.model.geom(n).id for n in fruit_geom_names]
    if params.layout is FieldLayout.MOCK:
        targets = np.array([places[i][2] + [0.0, 0.0, 0.35] for i in fruit_plants])
        for k, i in enumerate(fruit_plants):
            if plants[i].fruit is not None:
                targets[k] = fruits[plants[i].fruit][2].center
    else:
        targets = np.zeros((0, 3))
    return FieldWorld(scene, params, plants, fruits, fruit_geoms, geom_plant, light, lines,
                      targets, motion_ss)
