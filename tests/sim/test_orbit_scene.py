import math

import numpy as np

from sim.orbit_scene import OrbitSceneParams, build_orbit_scene, look_at, orbit_poses


def test_look_at_is_opencv_frame():
    p = look_at([0, -2, 0], [0, 0, 0])
    np.testing.assert_allclose(p.rotation[:, 2], [0, 1, 0], atol=1e-12)  # z forward
    np.testing.assert_allclose(p.rotation[:, 0], [1, 0, 0], atol=1e-12)  # x right
    np.testing.assert_allclose(p.rotation[:, 1], [0, 0, -1], atol=1e-12)  # y down


def test_orbit_poses_look_at_target():
    poses = orbit_poses(8, 1.5, 1.0, [0, 0, 0.2], start_rad=0.3)
    for p in poses:
        to_target = np.array([0, 0, 0.2]) - p.translation
        np.testing.assert_allclose(p.rotation[:, 2], to_target / np.linalg.norm(to_target))
        assert math.hypot(*p.translation[:2]) == np.float64(1.5) or abs(
            math.hypot(*p.translation[:2]) - 1.5) < 1e-12


def test_same_seed_same_scene_different_seed_differs():
    params = OrbitSceneParams(objects=5)
    a = build_orbit_scene(params, np.random.default_rng(4))
    b = build_orbit_scene(params, np.random.default_rng(4))
    c = build_orbit_scene(params, np.random.default_rng(5))
    assert np.array_equal(a.model.geom_pos, b.model.geom_pos)
    assert np.array_equal(a.model.geom_size, b.model.geom_size)
    assert not np.array_equal(a.model.geom_pos, c.model.geom_pos)
    assert a.model.ngeom == 6  # floor + 5 objects (model-count pin)
