"""Rotations and rigid transforms: so(3) and se(3) maps, quaternions, Euler angles."""

import ast
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

import algorithms.geometry as geometry_module
from algorithms.errors import ValidationError
from algorithms.geometry import (
    adjoint_from_transform,
    euler_zyx_from_matrix,
    matrix_from_euler_zyx,
    matrix_from_quaternion_wxyz,
    matrix_from_rotvec,
    matrix_from_rotvec_scalar,
    quaternion_wxyz_from_matrix,
    rotvec_from_matrix,
    skew,
    transform_from_twist,
    twist_from_transform,
)

INV = np.linalg.inv


def test_geometry_imports_no_other_module_of_the_records():
    """algorithms.types imports geometry, so geometry must not import types (no cycle)."""
    tree = ast.parse(Path(geometry_module.__file__).read_text(encoding="utf-8"))
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert "algorithms.types" not in modules


# --------------------------------------------------------------------------------------------
# so(3)
# --------------------------------------------------------------------------------------------


def test_skew_is_the_cross_product():
    rng = np.random.default_rng(5)
    w, x = rng.normal(size=(2, 3))
    np.testing.assert_allclose(skew(w) @ x, np.cross(w, x), atol=1e-15)
    np.testing.assert_array_equal(skew(rng.normal(size=(4, 3))).shape, (4, 3, 3))


def test_rotvec_round_trip_and_batch():
    rng = np.random.default_rng(483)
    w = _twists(rng)[:, :3]
    r = matrix_from_rotvec(w)
    np.testing.assert_allclose(r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape),
                               atol=1e-14)
    np.testing.assert_allclose(rotvec_from_matrix(r), w, atol=1e-9)
    np.testing.assert_array_equal(matrix_from_rotvec(w[450]), r[450])
    np.testing.assert_array_equal(rotvec_from_matrix(r[450]), rotvec_from_matrix(r)[450])


def test_rotvec_matrix_is_the_rotation_block_of_the_twist_exponential_exactly():
    rng = np.random.default_rng(11)
    xi = _twists(rng)
    g = transform_from_twist(xi)
    np.testing.assert_array_equal(matrix_from_rotvec(xi[:, :3]), g[:, :3, :3])
    np.testing.assert_array_equal(rotvec_from_matrix(g[:, :3, :3]), twist_from_transform(g)[:, :3])


def test_scalar_rodrigues_agrees_and_keeps_its_formula():
    rng = np.random.default_rng(12)
    for scale in (1e-9, 1e-6, 1e-4, 1e-2, 1.0, 3.0):
        for w in rng.normal(size=(20, 3)) * scale:
            r = matrix_from_rotvec_scalar(w)
            np.testing.assert_allclose(r, matrix_from_rotvec(w), rtol=0, atol=4e-16)
            np.testing.assert_allclose(r, cv2.Rodrigues(w)[0], rtol=0, atol=1e-12)
            # pinned evaluation: the SIFT-differences fit depends on these bits
            t = float(np.linalg.norm(w))
            k = skew(w)
            expected = (np.eye(3) + k + 0.5 * k @ k if t < 1e-8 else
                        np.eye(3) + (math.sin(t) / t) * k + ((1.0 - math.cos(t)) / t**2) * (k @ k))
            np.testing.assert_array_equal(r, expected)
    np.testing.assert_array_equal(matrix_from_rotvec_scalar(np.zeros(3)), np.eye(3))


def test_so3_input_validation():
    with pytest.raises(ValidationError, match=r"rotvec: expected shape \(3,\) or \(N, 3\)"):
        matrix_from_rotvec(np.zeros(4))
    with pytest.raises(ValidationError, match="NaN"):
        matrix_from_rotvec([0.0, np.nan, 0.0])
    with pytest.raises(ValidationError, match=r"rotvec: expected shape \(3,\)"):
        matrix_from_rotvec_scalar(np.zeros((2, 3)))
    with pytest.raises(ValidationError, match="rotation"):
        rotvec_from_matrix(np.eye(4))


# --------------------------------------------------------------------------------------------
# se(3)
# --------------------------------------------------------------------------------------------


def _twists(rng, n=600):
    xi = rng.normal(size=(n, 6))
    xi[:100, :3] *= 1e-7                                  # tiny rotations (series branch)
    xi[100:200, :3] *= 1e-3
    axes = xi[200:300, :3] / np.linalg.norm(xi[200:300, :3], axis=1, keepdims=True)
    xi[200:300, :3] = axes * (math.pi - rng.uniform(1e-9, 2e-3, (100, 1)))   # near pi
    norms = np.linalg.norm(xi[300:, :3], axis=1, keepdims=True)
    xi[300:, :3] *= np.minimum(1.0, 3.0 / norms)          # keep |omega| < pi
    return xi


def test_exp_log_round_trip():
    rng = np.random.default_rng(483)
    xi = _twists(rng)
    g = transform_from_twist(xi)
    np.testing.assert_allclose(twist_from_transform(g), xi, atol=1e-9)
    np.testing.assert_allclose(transform_from_twist(twist_from_transform(g)), g, atol=1e-12)
    # single-twist call matches the batch
    np.testing.assert_allclose(transform_from_twist(xi[450]), g[450], atol=1e-15)
    np.testing.assert_allclose(twist_from_transform(g[450]), xi[450], atol=1e-12)


def test_exp_is_rodrigues_and_v_matrix():
    rng = np.random.default_rng(1)
    for xi in rng.normal(size=(20, 6)):
        g = transform_from_twist(xi)
        r, _ = cv2.Rodrigues(xi[:3])
        np.testing.assert_allclose(g[:3, :3], r, atol=1e-12)
        theta = np.linalg.norm(xi[:3])
        w = skew(xi[:3])
        v = (np.eye(3) + (1 - math.cos(theta)) / theta**2 * w
             + (theta - math.sin(theta)) / theta**3 * w @ w)
        np.testing.assert_allclose(g[:3, 3], v @ xi[3:], atol=1e-12)
        np.testing.assert_array_equal(g[3], [0, 0, 0, 1])
    np.testing.assert_array_equal(transform_from_twist(np.zeros(6)), np.eye(4))
    np.testing.assert_array_equal(transform_from_twist([0, 0, 0, 1, 2, 3])[:3, 3], [1, 2, 3])


def test_exp_of_a_half_turn_and_its_log():
    g = transform_from_twist([math.pi, 0, 0, 0, 0, 1.0])
    np.testing.assert_allclose(g[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    np.testing.assert_allclose(np.abs(twist_from_transform(g)), [math.pi, 0, 0, 0, 0, 1.0],
                               atol=1e-12)


def test_adjoint_moves_twists_between_frames():
    rng = np.random.default_rng(2)
    g = transform_from_twist(rng.normal(size=6))
    d = 0.3 * rng.normal(size=6)
    np.testing.assert_allclose(g @ transform_from_twist(d) @ INV(g),
                               transform_from_twist(adjoint_from_transform(g) @ d), atol=1e-12)


def test_se3_input_validation():
    with pytest.raises(ValidationError, match="xi"):
        transform_from_twist(np.zeros(5))
    with pytest.raises(ValidationError, match="NaN"):
        transform_from_twist([0, 0, np.nan, 0, 0, 0])
    with pytest.raises(ValidationError, match="g"):
        twist_from_transform(np.eye(3))


# --------------------------------------------------------------------------------------------
# quaternions and Euler angles
# --------------------------------------------------------------------------------------------


def test_quaternion_round_trip_and_sign():
    rng = np.random.default_rng(7)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[0] >= 0 else -q
        np.testing.assert_allclose(quaternion_wxyz_from_matrix(matrix_from_quaternion_wxyz(q)), q,
                                   atol=1e-12)
    # 90 deg about z
    r = matrix_from_quaternion_wxyz([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_quaternion_must_be_unit():
    with pytest.raises(ValidationError, match="unit quaternion"):
        matrix_from_quaternion_wxyz([1, 1, 0, 0])
    with pytest.raises(ValidationError, match=r"q_wxyz: expected shape \(4,\), got \(3,\)"):
        matrix_from_quaternion_wxyz([1, 0, 0])


def test_euler_zyx_round_trip_and_order():
    rng = np.random.default_rng(3)
    for roll, pitch, yaw in rng.uniform(-1.5, 1.5, size=(50, 3)):
        r = matrix_from_euler_zyx(roll, pitch, yaw)
        np.testing.assert_allclose(euler_zyx_from_matrix(r), (roll, pitch, yaw), atol=1e-12)
        np.testing.assert_allclose(r, matrix_from_rotvec([0, 0, yaw]) @ matrix_from_rotvec(
            [0, pitch, 0]) @ matrix_from_rotvec([roll, 0, 0]), atol=1e-14)
