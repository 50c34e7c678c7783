import math

import numpy as np
import pytest

from algorithms.types import BoundingBox
from sim.errors import SceneError
from sim.sensors import (
    ARDRONE2_CAMERA,
    SIM_CAMERA,
    BoxNoiseParams,
    BoxSensor,
    DistortionWarp,
    NavdataNoiseParams,
    NavdataSensor,
    check_rate,
)


def feed(sensor, seconds, v=(1.0, 0.0, 0.0), yaw=0.3, hz=200.0):
    out = []
    for k in range(round(seconds * hz)):
        t = (k + 1) / hz
        s = sensor.observe(t, 0.0, 0.0, yaw, 1.0 + t, np.array(v))
        if s is not None:
            out.append(s)
    return out


def test_navdata_rate_latency_and_frames():
    sensor = NavdataSensor(NavdataNoiseParams(velocity_noise_floor_mps=0.0, attitude_noise_rad=0,
                                              altitude_noise_m=0.0,
                                              velocity_bias_walk_mps_per_sqrt_s=0.0,
                                              yaw_drift_rad_per_sqrt_s=0.0),
                           200.0, np.random.default_rng(0))
    out = feed(sensor, 1.0)
    assert len(out) == 200
    s = out[-1]
    assert s.t_s == pytest.approx(1.0)
    assert s.altitude_m == pytest.approx(1.0 + 1.0 - 0.04)  # 40 ms old
    # world velocity (1, 0) seen in the heading frame of yaw 0.3
    assert s.vx_mps == pytest.approx(math.cos(0.3)) and s.vy_mps == pytest.approx(-math.sin(0.3))


def test_noise_level_scales_with_speed_and_is_seeded():
    def spread(level, seed=1):
        p = NavdataNoiseParams(odometry_noise_level=level, velocity_bias_walk_mps_per_sqrt_s=0.0,
                               velocity_noise_correlation_s=0.0)
        out = feed(NavdataSensor(p, 200.0, np.random.default_rng(seed)), 5.0, v=(2.0, 0, 0),
                   yaw=0.0)
        return np.std([s.vx_mps for s in out]), [s.vx_mps for s in out]

    s0, _ = spread(0.0)
    s5, a = spread(0.5)
    assert s0 < 0.02 and s5 == pytest.approx(0.5 * 2.0 + 0.01, rel=0.1)
    assert spread(0.5)[1] == a and spread(0.5, seed=2)[1] != a


def test_rates_must_divide():
    assert check_rate("camera", 20.0, 200.0) == 10
    assert check_rate("camera", 200 / 11, 200.0) == 11
    with pytest.raises(SceneError, match="must divide the 200 Hz"):
        check_rate("camera", 18.0, 200.0)


def test_distortion_warp_inverts_projection():
    warp = DistortionWarp(ARDRONE2_CAMERA)
    k = ARDRONE2_CAMERA.intrinsics
    f = ARDRONE2_CAMERA.fy
    scx, scy = (warp.source_width - 1) / 2, (warp.source_height - 1) / 2
    for u, v in ((10, 10), (320, 180), (600, 300), (100, 350)):
        x = (warp.map_x[v, u] - scx) / f
        y = (warp.map_y[v, u] - scy) / f
        uv = k.project(np.array([[x, y, 1.0]]))[0]
        assert np.allclose(uv, (u, v), atol=1e-3)
    assert warp.source_width > ARDRONE2_CAMERA.width  # barrel: the render must see wider
    assert DistortionWarp(SIM_CAMERA).identity


def test_box_sensor_noise_and_dropouts():
    s = BoxSensor(BoxNoiseParams(box_noise_lambda=0.1), np.random.default_rng(0))
    truth = BoundingBox(300, 100, 50, 200)
    boxes = [s.measure(truth, 1.0, 640, 480) for _ in range(2000)]
    cu = np.array([b.center[0] for b in boxes])
    assert np.std(cu) == pytest.approx(0.1 * 50, rel=0.1)
    assert s.measure(truth, 0.2, 640, 480) is None  # hidden
    assert s.measure(None, 1.0, 640, 480) is None
    assert s.measure(BoundingBox(700, 100, 10, 10), 1.0, 640, 480) is None


def test_velocity_noise_is_time_correlated():
    p = NavdataNoiseParams(odometry_noise_level=0.5, velocity_bias_walk_mps_per_sqrt_s=0.0,
                           velocity_noise_correlation_s=0.5)
    out = feed(NavdataSensor(p, 200.0, np.random.default_rng(4)), 60.0, v=(2.0, 0, 0), yaw=0.0)
    e = np.array([s.vx_mps for s in out]) - 2.0
    lag = np.corrcoef(e[:-1], e[1:])[0, 1]
    assert lag == pytest.approx(np.exp(-0.005 / 0.5), abs=0.02)
    assert np.std(e) == pytest.approx(1.01, rel=0.25)
