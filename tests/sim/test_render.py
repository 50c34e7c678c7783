"""Renderer truth: intrinsics.project() lands where the renderer draws; depth to 1 mm; labels."""

import math

import mujoco
import numpy as np
import pytest
from scipy.ndimage import binary_erosion

from algorithms.types import Pose
from sim.errors import SceneError
from sim.orbit_scene import look_at
from sim.render import Renderer
from sim.scene import SceneBuilder

W, H = 320, 240


def plate_scene(center, half=0.05, tilt_deg=0.0):
    """A floor-like wall at z = 0, a small square plate facing the camera, a camera rig."""
    b = SceneBuilder("test_plate", labels=["wall", "plate", "tilted"], offscreen_size=(W, H))
    b.spec.visual.map.znear = 0.01
    b.add_geom(b.world, name="wall", label="wall", type=mujoco.mjtGeom.mjGEOM_BOX,
               size=[3, 3, 0.01], pos=[0, 0, -0.01], rgba=[0.5, 0.5, 0.5, 1])
    b.add_geom(b.world, name="plate", label="plate", type=mujoco.mjtGeom.mjGEOM_BOX,
               size=[half, half, 0.001], pos=list(center), rgba=[1, 0, 0, 1])
    b.add_geom(b.world, name="tilted", label="tilted", type=mujoco.mjtGeom.mjGEOM_BOX,
               size=[0.2, 0.2, 0.001], pos=[-0.5, -0.4, 0.2],
               euler=[math.radians(tilt_deg), 0, 0], rgba=[0, 1, 0, 1])
    rig = b.add_body(b.world, name="rig", mocap=True)
    rig.add_camera(name="cam", fovy=60)
    b.world.add_camera(name="pinhole", pos=[0, 0, 2], sensor_size=[0.0064, 0.0048],
                       focal_pixel=[300, 310], principal_pixel=[12, -7], resolution=[W, H])
    b.world.add_light(name="light", pos=[0, 0, 3], dir=[0, 0, -1])
    return b.compile()


DOWN = Pose(np.diag([1.0, -1.0, -1.0]), [0, 0, 2.0])  # camera 2 m above z = 0, looking down


@pytest.fixture(scope="module")
def scene():
    s = plate_scene([0.35, 0.22, 0.5], tilt_deg=30.0)
    s.place_camera_rig("rig", "cam", DOWN)
    return s


@pytest.fixture(scope="module")
def renderer(scene):
    with Renderer(scene, W, H) as r:
        yield r


@pytest.mark.parametrize("camera", ["cam", "pinhole"])
def test_projection_lands_on_rendered_pixel(scene, renderer, camera):
    f = renderer.render(camera)
    k = f.intrinsics
    plate = f.labels == scene.label_id("plate")
    v, u = np.nonzero(plate)
    # the plate is parallel to the image plane: its image is a square whose centroid is the
    # projection of its centre; also check its four corners against the mask's extent
    world_from_cam = scene.camera_pose(camera)
    c = world_from_cam.inverse().apply(np.array([[0.35, 0.22, 0.501]]))
    uv = k.project(c)[0]
    assert abs(u.mean() - uv[0]) < 0.1 and abs(v.mean() - uv[1]) < 0.1
    corners = k.project(world_from_cam.inverse().apply(
        np.array([[0.30, 0.17, 0.501], [0.40, 0.27, 0.501]])))
    lo, hi = corners.min(0), corners.max(0)
    # pixels whose centre lies inside the projected square are plate pixels
    assert u.min() == math.ceil(lo[0]) and u.max() == math.floor(hi[0])
    assert v.min() == math.ceil(lo[1]) and v.max() == math.floor(hi[1])


@pytest.mark.parametrize("camera", ["cam", "pinhole"])
def test_depth_in_metres_to_1mm(scene, renderer, camera):
    f = renderer.render(camera)
    wall = f.labels == scene.label_id("wall")
    np.testing.assert_allclose(f.depth_m[wall], 2.0, atol=1e-3)
    plate = f.labels == scene.label_id("plate")
    np.testing.assert_allclose(f.depth_m[plate], 2.0 - 0.501, atol=1e-3)
    # tilted plate: back-projected points lie on its plane
    tilted = binary_erosion(f.labels == scene.label_id("tilted"))  # edge pixels see its sides
    v, u = np.nonzero(tilted)
    pts_cam = f.intrinsics.backproject(np.c_[u, v], f.depth_m[v, u])
    pts = scene.camera_pose(camera).apply(pts_cam)
    normal = np.array([0, -math.sin(math.radians(30)), math.cos(math.radians(30))])
    dist = (pts - [-0.5, -0.4, 0.2]) @ normal
    assert np.max(np.abs(dist - 0.001)) < 1e-4


def test_pinhole_camera_intrinsics(scene):
    k = scene.camera_intrinsics("pinhole", W, H)
    assert k.fx == pytest.approx(300 * W / W, rel=1e-6) and k.fy == pytest.approx(310)
    assert k.cx == pytest.approx((W - 1) / 2 - 12) and k.cy == pytest.approx((H - 1) / 2 + 7)


def test_nothing_hit_has_zero_depth_and_label_zero():
    s = plate_scene([0.0, 0.0, 0.5])
    s.place_camera_rig("rig", "cam", look_at([0, -3, 0.5], [0, -6, 3.0]))  # look at the sky
    with Renderer(s, W, H) as r:
        f = r.render("cam")
    sky = f.labels == 0
    assert sky.mean() > 0.5
    assert np.all(f.depth_m[sky] == 0) and np.all(f.geom_ids[sky] == -1)
    assert f.rgb.dtype == np.uint8 and f.depth_m.dtype == np.float32 and f.labels.dtype == np.int32


def test_frames_are_deterministic_and_do_not_share_memory(scene, renderer):
    a, b = renderer.render("cam"), renderer.render("cam")
    for x, y in ((a.rgb, b.rgb), (a.depth_m, b.depth_m), (a.labels, b.labels)):
        assert np.array_equal(x, y)
        assert not np.shares_memory(x, y)


def test_scene_steps_without_warnings(scene):
    scene.step(200)
    assert scene.warnings() == {}


def test_errors_name_what_is_wrong(scene):
    with pytest.raises(SceneError, match="no camera named 'nope'; available"):
        scene.camera_pose("nope")
    with pytest.raises(SceneError, match="exceeds the scene's offscreen buffer"):
        Renderer(scene, 2 * W, H)
    b = SceneBuilder("bad", labels=["a"])
    with pytest.raises(SceneError, match="unknown label 'b'"):
        b.add_geom(b.world, name="g", label="b", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1])
    with pytest.raises(SceneError, match="not a mocap body"):
        scene.set_mocap_pose("world", Pose.identity())


def test_every_element_is_named(scene):
    m = scene.model
    for kind, n in ((mujoco.mjtObj.mjOBJ_GEOM, m.ngeom), (mujoco.mjtObj.mjOBJ_BODY, m.nbody),
                    (mujoco.mjtObj.mjOBJ_CAMERA, m.ncam), (mujoco.mjtObj.mjOBJ_LIGHT, m.nlight)):
        for i in range(n):
            assert mujoco.mj_id2name(m, kind, i), f"unnamed {kind} {i}"


def test_unusable_gl_backend_is_a_clear_error(scene, monkeypatch):
    from sim.errors import RenderBackendError

    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(RenderBackendError, match="MUJOCO_GL='vulkan' is not a backend"):
        Renderer(scene, W, H)
