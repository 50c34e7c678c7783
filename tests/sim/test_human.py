import numpy as np
import pytest

from sim.errors import SceneError
from sim.human import WalkPath, make_path


def test_walk_path_timing_and_pauses():
    p = WalkPath(np.array([[0, 0], [3, 0], [3, 4]], float), np.array([1.0, 2.0]),
                 np.array([0.0, 1.0, 0.0]))
    assert p.duration_s == pytest.approx(3 + 1 + 2)
    pos, vel = p.state(1.5)
    assert np.allclose(pos, [1.5, 0]) and np.allclose(vel, [1, 0])
    assert np.allclose(p.state(3.5)[1], 0)  # pausing
    pos, vel = p.state(5.0)
    assert np.allclose(pos, [3, 2]) and np.allclose(vel, [0, 2])
    assert np.allclose(p.state(99)[0], [3, 4])
    with pytest.raises(SceneError, match="speeds_mps"):
        WalkPath(np.zeros((2, 2)), np.array([3.0]), np.zeros(2))


@pytest.mark.parametrize("kind", ["straight", "zigzag", "random", "stop_and_go", "loop"])
def test_path_kinds_are_seeded(kind):
    a = make_path(kind, np.random.default_rng(1), length_m=20)
    b = make_path(kind, np.random.default_rng(1), length_m=20)
    assert np.array_equal(a.waypoints_m, b.waypoints_m)
    assert np.all(a.speeds_mps <= 2.0) and a.duration_s > 0
    with pytest.raises(SceneError, match="path kind"):
        make_path("teleport", np.random.default_rng(1))
