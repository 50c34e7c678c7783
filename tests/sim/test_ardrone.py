"""The AR.Drone's closed-loop response against the published identification (tum_ardrone)."""

import math

import mujoco
import numpy as np
import pytest

from algorithms.geometry import euler_zyx_from_matrix, matrix_from_euler_zyx
from sim.ardrone import ArDroneCommand, ArDroneFirmware, ArDroneParams, add_ardrone
from sim.errors import SceneError
from sim.scene import SceneBuilder


def make(params=None):
    params = params or ArDroneParams()
    b = SceneBuilder("drone_test", labels=["floor", "drone"])
    b.add_geom(b.world, name="floor", label="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
               size=[100, 100, 0.1])
    add_ardrone(b, params, pos=[0, 0, 2.0])
    b.spec.option.timestep = 1 / params.physics_hz
    s = b.compile()
    return s, ArDroneFirmware(s, params)


def run(s, fw, cmd, seconds):
    fw.set_command(cmd)
    out = []
    for _ in range(round(seconds * fw.params.physics_hz)):
        fw.apply()
        s.step()
        st = fw.state()
        c, sn = math.cos(st.yaw_rad), math.sin(st.yaw_rad)
        v = st.velocity_world_mps
        out.append((s.time_s, st.roll_rad, st.pitch_rad, st.body_rates_rad_s[2],
                    c * v[0] + sn * v[1], -sn * v[0] + c * v[1], v[2], s.data.qpos[2]))
    a = np.array(out)
    a[:, 0] -= a[0, 0] - 1 / fw.params.physics_hz
    return a


def time_constant(t, y):
    final = y[-1]
    return t[np.argmax(y >= 0.632 * final)]


def test_mass_and_hover():
    s, fw = make()
    assert s.model.body_subtreemass[fw.body_id] == pytest.approx(0.42, abs=1e-9)
    a = run(s, fw, ArDroneCommand(), 2.0)
    assert abs(a[-1, 7] - 2.0) < 1e-3 and np.max(np.abs(a[:, 4:7])) < 1e-3
    assert s.warnings() == {}


def test_tilt_and_velocity_response():
    s, fw = make()
    a = run(s, fw, ArDroneCommand(pitch=0.5), 14.0)
    tilt = math.radians(6.0)
    assert a[-1, 2] == pytest.approx(tilt, rel=1e-3)  # 0.5 x euler_angle_max (12 deg)
    assert time_constant(a[:, 0], a[:, 2]) == pytest.approx(0.1, abs=0.02)
    v_ss = 17.8 * math.sin(tilt)  # tum_ardrone: v -> c2 sin(tilt), c2 = 17.8 m/s
    assert a[-1, 4] == pytest.approx(v_ss, rel=0.1)
    assert time_constant(a[:, 0], a[:, 4]) == pytest.approx(1.7, rel=0.1)
    assert abs(a[-1, 7] - 2.0) < 0.01  # altitude held while tilted


def test_roll_left_moves_left_and_yaw_and_vz():
    s, fw = make()
    a = run(s, fw, ArDroneCommand(roll=0.5), 6.0)
    assert a[-1, 1] == pytest.approx(-math.radians(6.0), rel=1e-3)  # left: right side up
    assert a[-1, 5] > 0.8  # heading-frame y (left) velocity
    s, fw = make()
    a = run(s, fw, ArDroneCommand(yaw_rate=0.5), 2.0)
    assert a[-1, 3] == pytest.approx(math.radians(50.0), rel=1e-3)
    assert time_constant(a[:, 0], a[:, 3]) == pytest.approx(0.1, abs=0.02)
    s, fw = make()
    a = run(s, fw, ArDroneCommand(vz=1.0), 5.0)
    assert a[-1, 6] == pytest.approx(0.7, rel=0.02)
    assert time_constant(a[:, 0], a[:, 6]) == pytest.approx(0.7, rel=0.1)


def test_hover_brakes_to_zero_velocity():
    s, fw = make()
    run(s, fw, ArDroneCommand(pitch=1.0), 4.0)
    a = run(s, fw, ArDroneCommand(), 8.0)
    assert abs(a[-1, 4]) < 0.05 and abs(a[-1, 5]) < 0.05


def test_outdoor_preset_and_validation():
    p = ArDroneParams.outdoor()
    assert math.degrees(p.euler_angle_max_rad) == pytest.approx(20)
    assert p.control_vz_max_mps == 1.0 and math.degrees(p.control_yaw_rad_s) == pytest.approx(200)
    with pytest.raises(SceneError, match="30 deg"):
        ArDroneParams(euler_angle_max_rad=math.radians(35))
    with pytest.raises(SceneError, match="must divide"):
        ArDroneParams(physics_hz=300.0, control_hz=200.0)
    with pytest.raises(SceneError, match="4 finite numbers"):
        ArDroneCommand.from_array([0, np.nan, 0, 0])
    assert ArDroneCommand.from_array([2, -3, 0, 0]).as_array().tolist() == [1, -1, 0, 0]


def test_euler_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(50):
        r, p, y = rng.uniform(-1.2, 1.2, 3)
        assert np.allclose(euler_zyx_from_matrix(matrix_from_euler_zyx(r, p, y)), (r, p, y))
