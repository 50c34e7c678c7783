import math
from dataclasses import replace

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


# -- our additions: gating, box sanity, velocity decay ---------------------------------------

SIZED = CameraMount.front(550.0, 550.0, 319.5, 239.5, width=640, height=480)


def _walk(params, boxes, mount=SIZED, dt=0.05):
    """A still robot; navdata at each frame time, then the frame's box."""
    f = JointEkf(mount, params)
    out = []
    for i, b in enumerate(boxes):
        t = i * dt
        f.navdata(NavdataSample(t, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
        out.append(f.box(t, b).target_robot_m)
    return f, np.array(out)


def _box_at(distance, lateral=0.0, params=P):
    """The box of a target ``distance`` ahead (centre height = camera height)."""
    h = 550.0 * params.target_height_m / distance
    w = 550.0 * params.target_width_m / distance
    u = 319.5 - 550.0 * lateral / distance
    return BoundingBox(u - w / 2, 239.5 - h / 2, w, h)


def test_additions_off_by_default_keep_the_chapter_filter():
    boxes = [_box_at(4.0 + 0.02 * i) for i in range(20)]
    _, a = _walk(P, boxes)
    _, b = _walk(JointEkfParams(gate_probability=0.0, box_sanity=False, velocity_decay_s=0.0),
                 boxes)
    np.testing.assert_array_equal(a, b)


def test_gate_refuses_an_outlier_box_and_resets_after_persistent_ones():
    params = JointEkfParams(gate_probability=0.999, gate_max_rejections=3, reset_sigma=100.0)
    good = [_box_at(4.0)] * 15
    f, est = _walk(params, [*good, _box_at(4.0, lateral=2.5), *good])
    assert f.rejected == 1 and f.resets == 0
    assert abs(est[15, 1]) < 0.05  # the outlier did not pull the estimate sideways
    f, est = _walk(params, [*good, *[_box_at(4.0, lateral=2.5)] * 6])
    assert f.resets == 1 and est[-1, 1] == pytest.approx(2.5, abs=0.2)
    with pytest.raises(ValidationError, match="gate_probability"):
        JointEkfParams(gate_probability=1.0)


def test_box_sanity_ignores_the_size_of_cut_and_partial_boxes():
    good = [_box_at(4.0)] * 15
    full = _box_at(4.0)
    legs_hidden = BoundingBox(full.x, full.y, full.w, full.h * 0.5)  # shrinks, aspect grows
    chapter, _ = _walk(P, good)
    for params, expect_far in ((P, True), (JointEkfParams(box_sanity=True), False)):
        f, est = _walk(params, [*good, *[legs_hidden] * 5])
        assert bool(est[-1, 0] > 5.0) is expect_far, est[-1]
    f, _ = _walk(JointEkfParams(box_sanity=True), [*good, legs_hidden])
    assert f.partial == 1
    # a box cut by the bottom edge: height unreliable, the distance holds
    cut = BoundingBox(full.x, 300.0, full.w, 180.0)
    _, est = _walk(JointEkfParams(box_sanity=True), [*good, *[cut] * 5])
    assert est[-1, 0] == pytest.approx(4.0, abs=0.3)
    # without an image size the border is unknown: the sizes are used
    _, est = _walk(JointEkfParams(box_sanity=True), [*good, *[cut] * 5], mount=MOUNT)
    assert est[-1, 0] > 4.8


def test_velocity_decays_while_unmeasured():
    moving = [_box_at(4.0 + 0.06 * i) for i in range(40)]  # 1.2 m/s away
    params = JointEkfParams(velocity_decay_s=0.5, velocity_decay_after_s=0.2)
    for p, slows in ((P, False), (params, True)):
        f, est = _walk(p, [*moving, *[None] * 40])
        v = f.target_velocity_in_robot()
        assert bool(abs(v[0]) < 0.1) is slows, v
    assert np.all(np.isnan(JointEkf(SIZED, P).target_velocity_in_robot()))


def test_imm_follows_a_person_who_stops():
    from algorithms.localization.imm import ImmJointEkf, make_joint_filter

    fitted = JointEkfParams()  # a constant-velocity model that learns the walk
    walk = [_box_at(4.0 + 0.06 * i) for i in range(40)]  # 1.2 m/s away for 2 s
    stand = [_box_at(4.0 + 0.06 * 39)] * 60               # then 3 s still
    truth_end = 4.0 + 0.06 * 39
    cv, est_cv = _walk(fitted, [*walk, *stand])
    imm_params = replace(fitted, imm=True, imm_switch_per_s=0.5)
    f = make_joint_filter(SIZED, imm_params)
    assert isinstance(f, ImmJointEkf)
    est, walking = [], []
    for i, b in enumerate([*walk, *stand]):
        f.navdata(NavdataSample(i * 0.05, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
        est.append(f.box(i * 0.05, b).target_robot_m)
        walking.append(f.walking_probability)
    est_imm = np.array(est)
    assert walking[-1] < walking[39] - 0.1  # the stop model takes over when the person stops
    err = lambda e: np.abs(e[45:60, 0] - truth_end).mean()  # noqa: E731 - the first second still
    assert err(est_imm) < err(est_cv)
    assert abs(f.target_velocity_in_robot()[0]) < abs(cv.target_velocity_in_robot()[0]) + 1e-9
