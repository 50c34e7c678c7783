import math

import cv2
import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.geometry import matrix_from_quaternion_wxyz
from algorithms.types import (
    BoundingBox,
    CameraIntrinsics,
    Ellipsoid,
    ImageFrame,
    NavdataSample,
    Pose,
    RGBDFrame,
    Trajectory,
    navdata_array,
)


def random_pose(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return Pose.from_quaternion_wxyz(q, rng.normal(size=3))


# ----------------------------------------------------------------------------- poses
def test_pose_compose_inverse_properties():
    rng = np.random.default_rng(483)
    for _ in range(50):
        a, b, c = random_pose(rng), random_pose(rng), random_pose(rng)
        np.testing.assert_allclose((a @ a.inverse()).matrix, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(((a @ b) @ c).matrix, (a @ (b @ c)).matrix, atol=1e-12)
        np.testing.assert_allclose((a @ b).matrix, a.matrix @ b.matrix, atol=1e-12)
        p = rng.normal(size=(7, 3))
        np.testing.assert_allclose((a @ b).apply(p), a.apply(b.apply(p)), atol=1e-12)
        np.testing.assert_allclose(Pose.from_matrix(a.matrix).matrix, a.matrix)


@pytest.mark.parametrize("rotation, translation, match", [
    (np.eye(3), [0, np.nan, 0], "Pose.translation: contains NaN"),
    (np.eye(3), [0, 0], r"Pose.translation: expected shape \(3,\), got \(2,\)"),
    (np.diag([1, 1, 2.0]), [0, 0, 0], "Pose.rotation: expected an orthonormal"),
    (np.diag([1, 1, -1.0]), [0, 0, 0], "proper rotation"),
    ("abc", [0, 0, 0], "Pose.rotation"),
])
def test_pose_rejects_bad_input(rotation, translation, match):
    with pytest.raises(ValidationError, match=match):
        Pose(rotation, translation)


def test_pose_is_immutable_and_copies_input():
    r = np.eye(3)
    p = Pose(r, np.zeros(3))
    r[0, 0] = 5
    assert p.rotation[0, 0] == 1
    with pytest.raises(ValueError):
        p.rotation[0, 0] = 2


# ----------------------------------------------------------------------------- intrinsics
def test_intrinsics_k_project_backproject_round_trip():
    k = CameraIntrinsics(640, 480, 550.0, 551.0, 319.5, 239.5)
    np.testing.assert_array_equal(k.K, [[550, 0, 319.5], [0, 551, 239.5], [0, 0, 1]])
    rng = np.random.default_rng(1)
    pts = np.c_[rng.uniform(-1, 1, (100, 2)), rng.uniform(0.5, 5, 100)]
    uv = k.project(pts)
    np.testing.assert_allclose(k.backproject(uv, pts[:, 2]), pts, atol=1e-12)
    np.testing.assert_allclose(k.project([[0, 0, 2.0]]), [[319.5, 239.5]])


def test_intrinsics_distortion_matches_opencv():
    d = (-0.527, 0.274, 0.0211, -0.0064)  # AR.Drone 2 front camera (issue 3)
    k = CameraIntrinsics(640, 360, 570.0, 570.0, 320.0, 180.0, d)
    rng = np.random.default_rng(2)
    pts = np.c_[rng.uniform(-0.4, 0.4, (50, 2)), rng.uniform(1, 3, 50)]
    ours = k.project(pts)
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k.K, np.array(d))
    np.testing.assert_allclose(ours, ref[:, 0, :], atol=1e-9)
    np.testing.assert_allclose(k.backproject(ours, pts[:, 2]), pts, atol=1e-6)


def test_intrinsics_from_fovy_and_scaling():
    k = CameraIntrinsics.from_fovy(640, 480, math.radians(47.149))
    assert k.fy == pytest.approx(550.0, rel=1e-4) and k.cx == 319.5 and k.cy == 239.5
    assert k.fovy_rad == pytest.approx(math.radians(47.149))
    half = k.scaled(0.5)
    assert (half.width, half.height) == (320, 240)
    assert half.cx == pytest.approx(159.5) and half.fx == pytest.approx(k.fx / 2)


@pytest.mark.parametrize("kwargs, match", [
    (dict(width=0), "CameraIntrinsics.width"),
    (dict(fx=-1.0), "CameraIntrinsics.fx"),
    (dict(cy=float("nan")), "CameraIntrinsics.cy"),
    (dict(distortion=(0.1, 0.2)), "CameraIntrinsics.distortion"),
])
def test_intrinsics_reject_bad_fields(kwargs, match):
    base = dict(width=640, height=480, fx=500.0, fy=500.0, cx=320.0, cy=240.0)
    with pytest.raises(ValidationError, match=match):
        CameraIntrinsics(**{**base, **kwargs})


def test_project_rejects_points_behind_camera():
    k = CameraIntrinsics(64, 48, 50.0, 50.0, 31.5, 23.5)
    with pytest.raises(ValidationError, match="behind the camera"):
        k.project([[0, 0, -1.0]])


def test_backproject_depth_marks_missing():
    k = CameraIntrinsics(4, 3, 2.0, 2.0, 1.5, 1.0)
    d = np.full((3, 4), 2.0, np.float32)
    d[0, 0] = 0
    pts, valid = k.backproject_depth(d)
    assert not valid[0, 0] and valid.sum() == 11
    np.testing.assert_allclose(pts[1, 3], [(3 - 1.5) / 2 * 2, 0, 2])
    with pytest.raises(ValidationError, match="match the intrinsics"):
        k.backproject_depth(np.ones((2, 2), np.float32))


# ----------------------------------------------------------------------------- navdata
def test_navdata_sample_validation_and_array():
    s = NavdataSample(0.1, 0.01, -0.02, 1.0, 1.2, 0.5, -0.1, 0.0)
    np.testing.assert_array_equal(NavdataSample.from_array(s.as_array()).as_array(), s.as_array())
    assert navdata_array([s, s]).shape == (2, 8)
    with pytest.raises(ValidationError, match="NavdataSample.vx_mps"):
        NavdataSample(0.1, 0, 0, 0, 1, float("nan"), 0, 0)


# ----------------------------------------------------------------------------- boxes
def test_bounding_box_iou_and_clip():
    a = BoundingBox(0, 0, 10, 10)
    assert a.iou(a) == 1.0
    assert a.iou(BoundingBox(5, 0, 10, 10)) == pytest.approx(50 / 150)
    assert a.iou(BoundingBox(20, 20, 5, 5)) == 0.0
    assert BoundingBox(-5, -5, 10, 10).clip(8, 8).xyxy == (0, 0, 5, 5)
    assert BoundingBox.from_xyxy(1, 2, 4, 6) == BoundingBox(1, 2, 3, 4)
    assert a.center == (5.0, 5.0)
    with pytest.raises(ValidationError, match="BoundingBox.w"):
        BoundingBox(0, 0, -1, 3)
    with pytest.raises(ValidationError, match="BoundingBox.x"):
        BoundingBox(float("nan"), 0, 1, 3)


# ----------------------------------------------------------------------------- ellipsoids
def test_ellipsoid_volume_quadric_round_trip():
    rng = np.random.default_rng(3)
    rot = random_pose(rng).rotation
    e = Ellipsoid([0.1, -0.2, 0.5], [0.10, 0.08, 0.05], rot)
    assert e.volume_m3 == pytest.approx(4 / 3 * math.pi * 0.1 * 0.08 * 0.05)
    pts = e.surface_points()
    h = np.c_[pts, np.ones(len(pts))]
    np.testing.assert_allclose(np.einsum("ni,ij,nj->n", h, e.quadric, h), 0, atol=1e-9)
    assert np.r_[e.center, 1] @ e.quadric @ np.r_[e.center, 1] < 0
    back = Ellipsoid.from_quadric(-3.0 * e.quadric)
    np.testing.assert_allclose(back.semi_axes, e.semi_axes, atol=1e-12)
    np.testing.assert_allclose(back.center, e.center, atol=1e-12)
    np.testing.assert_allclose(np.abs(back.rotation.T @ e.rotation), np.eye(3), atol=1e-9)


def test_ellipsoid_rejects_bad_input():
    with pytest.raises(ValidationError, match="Ellipsoid.semi_axes"):
        Ellipsoid([0, 0, 0], [1, 0, 1])
    with pytest.raises(ValidationError, match="not a real ellipsoid"):
        Ellipsoid.from_quadric(np.diag([1.0, 1.0, -1.0, -1.0]))


# ----------------------------------------------------------------------------- frames
def test_frames_validate_shapes_and_dtypes():
    k = CameraIntrinsics(4, 3, 2.0, 2.0, 1.5, 1.0)
    rgb = np.zeros((3, 4, 3), np.uint8)
    RGBDFrame(0.0, rgb, np.zeros((3, 4), np.float32), k)
    with pytest.raises(ValidationError, match="RGBDFrame.depth_m: expected dtype float32"):
        RGBDFrame(0.0, rgb, np.zeros((3, 4)), k)
    with pytest.raises(ValidationError, match="differ in size"):
        RGBDFrame(0.0, rgb, np.zeros((3, 5), np.float32), k)
    with pytest.raises(ValidationError, match="RGBDFrame.depth_m: expected finite"):
        RGBDFrame(0.0, rgb, np.full((3, 4), np.nan, np.float32), k)
    with pytest.raises(ValidationError, match="ImageFrame.rgb: image is empty"):
        ImageFrame(0.0, np.zeros((0, 4, 3), np.uint8))
    with pytest.raises(ValidationError, match=r"ImageFrame.rgb: expected shape \(H, W, 3\)"):
        ImageFrame(0.0, np.zeros((3, 4), np.uint8))


# ----------------------------------------------------------------------------- trajectories
def test_trajectory_interpolation():
    a = Pose.identity()
    b = Pose(matrix_from_quaternion_wxyz([math.cos(0.5), 0, 0, math.sin(0.5)]), [2, 0, 0])
    tr = Trajectory.from_poses([0.0, 1.0], [a, b])
    mid = tr.interpolate(0.5)
    np.testing.assert_allclose(mid.translation, [1, 0, 0])
    angle = math.atan2(mid.rotation[1, 0], mid.rotation[0, 0])
    assert angle == pytest.approx(0.5)
    with pytest.raises(ValidationError, match="outside the trajectory"):
        tr.interpolate(1.5)
    with pytest.raises(ValidationError, match="strictly increasing"):
        Trajectory([0.0, 0.0], np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)))
