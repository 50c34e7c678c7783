import math

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.geometry import matrix_from_euler_zyx
from algorithms.localization.filterpy_ekf import FilterpyJointEkf
from algorithms.localization.joint_ekf import (
    CameraMount,
    JointEkf,
    JointEkfParams,
    inverse_measurement,
    measure,
    measurement_jacobian,
    transition,
    transition_jacobian,
    undistort_box,
)
from algorithms.localization.replay import replay, rmse
from algorithms.types import BoundingBox, CameraIntrinsics, NavdataSample

MOUNT = CameraMount.front(550.0, 550.0, 319.5, 239.5)
P = JointEkfParams()


def random_state(rng):
    x = np.zeros(12)
    x[6:9] = rng.normal(0, 1, 3)
    x[9:12] = [rng.normal(0, 0.1), rng.normal(0, 0.1), rng.uniform(-3, 3)]
    r = matrix_from_euler_zyx(*x[9:12])
    x[0:3] = x[6:9] + r @ np.array([rng.uniform(3, 8), rng.uniform(-1, 1), rng.uniform(-1, 0.5)])
    x[3:6] = rng.normal(0, 1, 3)
    return x


def numeric_jacobian(fn, x, eps=1e-6):
    f0 = fn(x)
    j = np.zeros((f0.size, x.size))
    for i in range(x.size):
        d = np.zeros_like(x)
        d[i] = eps
        j[:, i] = (fn(x + d) - fn(x - d)) / (2 * eps)
    return j


def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(483)
    for _ in range(20):
        x = random_state(rng)
        v, dt = (rng.normal(), rng.normal()), 0.05
        u = tuple(rng.normal(0, 0.01, 4))
        def step(s, v=v, u=u, dt=dt):
            return transition(s, v, u, dt)

        np.testing.assert_allclose(transition_jacobian(x, v, dt), numeric_jacobian(step, x),
                                   atol=1e-7)
        np.testing.assert_allclose(measurement_jacobian(x, MOUNT, P),
                                   numeric_jacobian(lambda s: measure(s, MOUNT, P), x),
                                   rtol=1e-5, atol=1e-5)


def test_inverse_measurement_round_trip():
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = random_state(rng)
        z = measure(x, MOUNT, P)
        p, j = inverse_measurement(z, x[6:12], MOUNT, P)
        np.testing.assert_allclose(p, x[0:3], atol=1e-9)
        jn = numeric_jacobian(lambda zz, x=x: inverse_measurement(zz, x[6:12], MOUNT, P)[0],
                              z, 1e-5)
        np.testing.assert_allclose(j, jn, rtol=1e-5, atol=1e-7)


def synthetic_flight(seconds=10.0, noise=0.0, seed=0):
    """Robot flies forward at 1 m/s while turning slowly; the target walks ahead of it."""
    rng = np.random.default_rng(seed)
    nav, frames, truth = [], [], []
    yaw, pos = 0.0, np.zeros(3)
    target = np.array([5.0, 0.5, 0.0])
    vt = np.array([1.0, 0.2, 0.0])
    for k in range(int(seconds * 200) + 1):
        t = k / 200
        yaw_rate = 0.1
        if k:
            pos = pos + 0.005 * np.array([math.cos(yaw), math.sin(yaw), 0.0])
            yaw += yaw_rate * 0.005
            target = target + 0.005 * vt
        v = 1.0 * (1 + noise * rng.normal())
        nav.append(NavdataSample(t, 0.0, 0.0, yaw, 1.0, v, 0.0, 0.0))
        if k % 10 == 0:
            r = matrix_from_euler_zyx(0, 0, yaw)
            rel = r.T @ (target - pos)
            x = np.zeros(12)
            x[0:3] = target
            x[6:9] = pos
            x[11] = yaw
            u, vv, w, h = measure(x, MOUNT, P)
            frames.append((t, BoundingBox(u - w / 2, vv - h / 2, w, h)))
            truth.append(rel)
    return nav, frames, np.array(truth)


def test_filters_on_exact_data():
    nav, frames, truth = synthetic_flight()
    run = replay(nav, frames, MOUNT, P)
    assert rmse(run.estimates["no_filter"], truth) < 1e-6  # exact boxes invert exactly
    assert rmse(run.estimates["joint"], truth) < 0.05
    assert run.resets["joint"] == 0


def test_predict_only_without_boxes_moves_the_estimate():
    nav, frames, truth = synthetic_flight(4.0)
    gaps = [(t, b if i < 20 else None) for i, (t, b) in enumerate(frames)]
    run = replay(nav, gaps, MOUNT, P)
    est = run.estimates["joint"]
    assert np.all(np.isfinite(est[20:]))
    assert rmse(est[20:], truth[20:]) < 0.3  # odometry and target velocity carry it
    assert np.all(np.isnan(run.estimates["no_filter"][20:]))


def test_reset_rule_on_a_jump():
    nav, frames, _ = synthetic_flight(3.0)
    t, b = frames[30]
    frames[30] = (t, BoundingBox(b.x + 200, b.y, b.w / 2, b.h / 2))  # a different object
    run = replay(nav, frames, MOUNT, JointEkfParams(reset_sigma=1.0))
    assert run.resets["joint"] >= 1


def test_filterpy_update_agrees():
    nav, frames, _ = synthetic_flight(3.0)
    a, b = JointEkf(MOUNT, P), FilterpyJointEkf(MOUNT, P)
    k = 0
    for t, box in frames:
        while k < len(nav) and nav[k].t_s <= t:
            a.navdata(nav[k])
            b.navdata(nav[k])
            k += 1
        ea, eb = a.box(t, box), b.box(t, box)
        np.testing.assert_allclose(ea.target_robot_m, eb.target_robot_m, atol=1e-9)
    np.testing.assert_allclose(a.P, b.P, atol=1e-9)


def test_bad_navdata():
    ekf = JointEkf(MOUNT, P)
    ekf.navdata(NavdataSample(1.0, 0, 0, 0, 1, 0, 0, 0))
    with pytest.raises(ValidationError, match="backwards"):
        ekf.navdata(NavdataSample(0.5, 0, 0, 0, 1, 0, 0, 0))
    with pytest.raises(ValidationError, match="NavdataSample.vx_mps"):
        NavdataSample(2.0, 0, 0, 0, 1, float("nan"), 0, 0)


def test_undistort_box():
    k = CameraIntrinsics(640, 360, 569.9, 568.0, 331.4, 135.9, (-0.527, 0.274, 0.0211, -0.0064))
    box = BoundingBox(500, 200, 40, 100)
    pin = undistort_box(box, k)
    assert pin.w > box.w and pin.h > box.h  # barrel distortion shrank it near the border
    same = undistort_box(box, CameraIntrinsics(640, 360, 500, 500, 320, 180))
    assert same == box
