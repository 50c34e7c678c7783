import cv2
import numpy as np
import pytest

from sim.ardrone import ArDroneCommand
from sim.flight import fly
from sim.pursuers import FollowerParams, ScriptedFollower
from sim.pursuit_world import (
    GROUND_GRID_M,
    GROUND_GRID_SMALL_M,
    PathParams,
    PursuitWorldParams,
    build_pursuit_world,
)
from sim.sensors import ARDRONE2_CAMERA, SIM_CAMERA


@pytest.mark.parametrize("scene", ["park", "room", "corridor"])
def test_scene_compiles_steps_without_warnings_and_is_named(scene):
    w = build_pursuit_world(PursuitWorldParams(scene=scene, bystanders=1, occluders=2),
                            np.random.SeedSequence(1), render=False)
    for _ in range(400):
        w.step(ArDroneCommand())
    assert w.scene.warnings() == {} and not w.crashed
    m = w.scene.model
    import mujoco

    for i in range(m.ngeom):
        assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i)


def test_rendered_truth_box_matches_projection_and_is_deterministic():
    def one(seed):
        w = build_pursuit_world(PursuitWorldParams(scene="park"), np.random.SeedSequence(seed))
        try:
            while not w.step(ArDroneCommand())[1]:
                pass
            return w.frame(with_labels=True), w.projected_box()[0]
        finally:
            w.close()

    fr, proj = one(2)
    again, _ = one(2)
    assert np.array_equal(fr.rgb, again.rgb) and fr.truth.box == again.truth.box
    assert fr.rgb.shape == (480, 640, 3) and fr.labels.shape == (480, 640)
    box = fr.truth.box
    # the rendered person (1.75 m tall, 0.5 m wide) fills the Eq. 3.13 cylinder box
    assert abs(box.h - proj.h) / proj.h < 0.06 and abs(box.center[0] - proj.center[0]) < 4
    assert fr.truth.visible_fraction > 0.99 and fr.truth.in_view
    assert fr.truth.target_drone_m[0] == pytest.approx(4.0, abs=0.1)


def test_occluder_hides_target():
    params = PursuitWorldParams(scene="room", path=PathParams(kind="straight", length_m=20),
                                occluders=3, occluder_offset_m=1.5, occluder_spacing_m=5.0)
    w = build_pursuit_world(params, np.random.SeedSequence(3), render=True)
    f = ScriptedFollower(FollowerParams(lateral_offset_m=3.0, distance_m=3.5), params.drone,
                         np.random.default_rng(0), params.drone.control_hz)
    log = fly(w, f, 12.0)
    w.close()
    vis = np.array([fr.truth.visible_fraction for fr in log.frames])
    assert log.crashed_at_s is None
    assert vis.min() < 0.3 and vis.max() > 0.95  # hidden at times, fully seen at others


def test_ardrone2_camera_frames():
    w = build_pursuit_world(PursuitWorldParams(camera=ARDRONE2_CAMERA), np.random.SeedSequence(1))
    try:
        while not w.step(ArDroneCommand())[1]:
            pass
        fr = w.frame()
    finally:
        w.close()
    assert fr.rgb.shape == (360, 640, 3) and fr.truth.box is not None
    assert w.frame_every == 11 and SIM_CAMERA.fps == 20


def test_box_mode_is_fast_path_and_seeded():
    def run(seed):
        p = PursuitWorldParams()
        w = build_pursuit_world(p, np.random.SeedSequence(seed), render=False)
        f = ScriptedFollower(FollowerParams(), p.drone, np.random.default_rng(seed), 200.0)
        log = fly(w, f, 3.0)
        return [fr.sensor_box for fr in log.frames], log.navdata

    a, na = run(5)
    b, nb = run(5)
    c, _ = run(6)
    assert a == b and [s.as_array().tolist() for s in na] == [s.as_array().tolist() for s in nb]
    assert a != c and len(a) == 60 and len(na) == 600


@pytest.mark.parametrize("scene", ["park", "room", "corridor"])
@pytest.mark.parametrize("kind", ["straight", "zigzag", "random", "stop_and_go", "loop"])
def test_the_drone_starts_clear_of_furniture_and_walls(scene, kind):
    # regression: a pillar was placed on the start of a zigzag walk in the room, and the
    # corridor's walls did not enclose a start behind a diagonal first leg
    for seed in (1, 4):
        w = build_pursuit_world(PursuitWorldParams(scene=scene, path=PathParams(kind=kind)),
                                np.random.SeedSequence(seed), render=False)
        for _ in range(40):
            w.step(ArDroneCommand())
        assert not w.crashed, (scene, kind, seed)


def test_wind_pushes_a_hovering_drone_downwind():
    from sim.pursuit_world import WindParams

    def drift(wind):
        w = build_pursuit_world(PursuitWorldParams(wind=wind), np.random.SeedSequence(2),
                                render=False)
        x0 = np.array(w.drone_position())
        for _ in range(600):  # 3 s of the firmware's hover (velocity hold)
            w.step(ArDroneCommand(0.0, 0.0, 0.0, 1e-6))  # no hold: the drag alone acts
        return np.array(w.drone_position()) - x0

    calm, windy = drift(WindParams()), drift(WindParams(mean_mps=(0.0, 2.0)))
    assert abs(calm[1]) < 0.05 and windy[1] > 0.5
    gusty = build_pursuit_world(PursuitWorldParams(wind=WindParams(gust_sigma_mps=1.0)),
                                np.random.SeedSequence(2), render=False)
    gusts = []
    for _ in range(200):
        gusty.step(ArDroneCommand())
        gusts.append(gusty.wind_mps)
    assert np.std(np.array(gusts), axis=0).min() > 0.05


def test_light_scale_and_camera_gain_change_the_image():
    small = SIM_CAMERA.scaled(64, 48)

    def mean_level(**kw):
        w = build_pursuit_world(PursuitWorldParams(camera=small, camera_noise_sigma=0.0, **kw),
                                np.random.SeedSequence(3))
        try:
            while not w.step(ArDroneCommand())[1]:
                pass
            return float(w.frame().rgb.mean())
        finally:
            w.close()

    base = mean_level()
    assert mean_level(light_scale=0.4) < base - 10
    assert mean_level(camera_gain=1.4) > base + 10


@pytest.mark.parametrize("scene", ["park", "room"])
def test_ground_render_grid_level_of_detail(scene):
    """Small cameras draw the ground on a coarse grid: the same park, a coarser indoor floor."""
    small = SIM_CAMERA.scaled(64, 48)

    def first(**kw):
        params = PursuitWorldParams(scene=scene, camera_noise_sigma=0.0, **kw)
        w = build_pursuit_world(params, np.random.SeedSequence(3))
        try:
            while not w.step(ArDroneCommand())[1]:
                pass
            return float(w.scene.model.geom("ground").size[2]), w.frame(with_labels=True)
        finally:
            w.close()

    grid_full, _ = first()
    assert grid_full == GROUND_GRID_M
    grid_lod, lod = first(camera=small)
    assert grid_lod == GROUND_GRID_SMALL_M[scene]
    grid_fine, fine = first(camera=small, ground_grid_m=GROUND_GRID_M)
    assert grid_fine == GROUND_GRID_M
    diff = np.abs(lod.rgb.astype(float) - fine.rgb.astype(float))
    if scene == "park":  # a directional sun lights a plane evenly: the grid does not show
        assert diff.mean() < 0.05
    else:  # the pools of lamp light on the floor are drawn coarser, nothing else moves
        assert 0 < diff.mean() < 3
    assert lod.truth.box == fine.truth.box  # the label pass is unchanged


def _first_frame(params, seed=4, with_labels=True):
    w = build_pursuit_world(params, np.random.SeedSequence(seed))
    try:
        while not w.step(ArDroneCommand())[1]:
            pass
        return w, w.frame(with_labels=with_labels)
    finally:
        w.close()


def test_aerial_camera_looks_down_at_its_pitch_and_the_mount_agrees():
    """``camera_pitch_rad`` tilts the simulated camera; the filters' mount (``mount_for``) is
    the same rotation, and the person seen from 15 m is small and fills its cylinder box."""
    import math

    from scenarios.evaluation.pursuit import mount_for
    from sim.ardrone import ArDroneParams

    pitch = 0.61
    params = PursuitWorldParams(scene="park", ground="paving",
                                drone=ArDroneParams(camera_pitch_rad=pitch),
                                start_distance_m=20.0, start_altitude_m=15.0)
    w, fr = _first_frame(params)
    cam = w.drone_pose().inverse().compose(fr.truth.world_from_camera)
    mount = mount_for(params.camera.intrinsics, params.drone)
    assert np.allclose(cam.rotation, mount.robot_from_camera.rotation, atol=1e-6)
    optical_axis_world = fr.truth.world_from_camera.rotation[:, 2]
    assert math.asin(-optical_axis_world[2]) == pytest.approx(pitch, abs=0.02)
    box, proj = fr.truth.box, w.projected_box()[0]
    assert 8 <= box.w <= 20 and 25 <= box.h <= 50
    assert abs(box.h - proj.h) / proj.h < 0.15 and abs(box.center[0] - proj.center[0]) < 3
    # grey paving: the ground around the person has almost no saturation
    hsv = cv2.cvtColor(fr.rgb, cv2.COLOR_RGB2HSV)
    assert np.median(hsv[400:, :, 1]) < 40  # (the grass park's: about 170)


def test_companions_walk_beside_the_target_in_look_alike_clothes():
    params = PursuitWorldParams(scene="park", companions=2, companion_offset_m=1.1,
                                path=PathParams(kind="straight", length_m=20))
    w = build_pursuit_world(params, np.random.SeedSequence(5), render=False)
    names = [b.name for b in w.bystanders]
    assert names == ["companion0", "companion1"]
    for t in (0.0, 3.0, 6.0):
        target, _ = w.path.state_fast(t)
        gaps = [np.hypot(*np.subtract(b.path.state_fast(t)[0], target)) for b in w.bystanders]
        assert all(0.9 < g < 2.5 for g in gaps)  # beside it, drifting a little
    w.close()


def test_shake_blur_and_compression_change_the_image_and_the_truth_follows_the_view():
    """Gimbal shake turns the camera itself: the label box stays on the rendered person (it
    matches the projection through the shaken camera); blur and JPEG change the pixels only;
    the same seed gives the same frame."""
    base = PursuitWorldParams(scene="park", camera_noise_sigma=0.0)
    _, plain = _first_frame(base)
    shaken = PursuitWorldParams(scene="park", camera_noise_sigma=0.0, camera_shake_rad=0.02,
                                camera_shake_tau_s=0.05)
    w, fr = _first_frame(shaken)
    _, again = _first_frame(shaken)
    assert np.array_equal(fr.rgb, again.rgb) and fr.truth.box == again.truth.box
    assert fr.truth.box != plain.truth.box
    assert not np.allclose(fr.truth.world_from_camera.rotation,
                           plain.truth.world_from_camera.rotation, atol=1e-4)
    proj = w.projected_box(fr.truth.world_from_camera)[0]
    assert abs(fr.truth.box.center[0] - proj.center[0]) < 4
    _, degraded = _first_frame(PursuitWorldParams(scene="park", camera_noise_sigma=0.0,
                                                  motion_blur_px=4.0, jpeg_quality=30))
    assert degraded.truth.box == plain.truth.box
    diff = np.abs(degraded.rgb.astype(int) - plain.rgb.astype(int))
    assert diff.mean() > 1.0
    # blurred: fewer fine edges
    assert cv2.Laplacian(degraded.rgb, 3).var() < cv2.Laplacian(plain.rgb, 3).var()


def test_gimbal_keeps_the_camera_level_while_the_drone_tilts():
    """``camera_gimbal``: flying forward pitches the body, not the camera; the optical axis
    stays at the mount's pitch below the horizon and the image's x axis stays horizontal."""
    import math

    from sim.ardrone import ArDroneParams

    def tilted_frame(gimbal):
        params = PursuitWorldParams(scene="park", camera_gimbal=gimbal, camera_noise_sigma=0.0,
                                    drone=ArDroneParams(camera_pitch_rad=0.3))
        w = build_pursuit_world(params, np.random.SeedSequence(8))
        try:
            fr = None
            for _ in range(60):  # 0.3 s of full forward pitch and some roll
                if w.step(ArDroneCommand(roll=0.5, pitch=1.0))[1]:
                    fr = w.frame()
            return w.drone_pose(), fr.truth.world_from_camera
        finally:
            w.close()

    body, cam = tilted_frame(True)
    assert abs(body.rotation[2, 0]) > 0.1  # the body is pitched
    axis, right = cam.rotation[:, 2], cam.rotation[:, 0]
    assert math.asin(-axis[2]) == pytest.approx(0.3, abs=1e-3)
    assert abs(right[2]) < 1e-3
    _, fixed = tilted_frame(False)
    assert abs(math.asin(-fixed.rotation[2, 2]) - 0.3) > 0.05
