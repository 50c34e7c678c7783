"""Rotations and rigid transforms: SO(3), SE(3), quaternions and Euler angles in one module.

One place for the conversions between representations, in the spirit of pytransform3d's
``rotations`` / ``transformations`` split by representation and evo's single ``lie_algebra.py``.
Names are ``<to>_from_<from>``; every function takes and returns plain float64 arrays, so that
:mod:`algorithms.types` (which imports from here, never the other way round) and the estimators
share one implementation.

Conventions (``ARCHITECTURE.md``): radians and metres; rotation matrices act on column vectors
(``x_b = R x_a`` for ``R = b_from_a``); quaternions are Hamilton, scalar first (``w, x, y, z``);
Euler angles are ZYX, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

Lie groups. A rotation vector ``w`` (axis times angle, rad) maps to ``R = exp(w^)`` by Rodrigues'
formula, ``w^`` the skew matrix of :func:`skew`. A twist is ``xi = [omega, v]`` (rotation first,
as the dissertation writes it below Eq. 6.1); ``G(xi) = exp([[omega^, v], [0, 0]])`` (Eq. 6.2)
is computed in closed form with Rodrigues' formula for the rotation and the ``V`` matrix for the
translation, ``t = V v``. Perturbations and covariances are on the **left**: a pose ``b_from_a``
near ``G`` is ``exp(eps) G``, so ``eps`` is expressed in frame ``b``; :func:`adjoint_from_transform`
moves a twist between the two sides. Open3D's odometry information matrices use the same order
and side (rotation first, points in the target frame).

Two Rodrigues evaluations are kept on purpose, because results downstream depend on their last
bits: :func:`matrix_from_rotvec` (vectorised, Taylor series below ``1e-3`` rad, the rotation
block of :func:`transform_from_twist`; use it in new code) and :func:`matrix_from_rotvec_scalar`
(one vector in scalar arithmetic, closed form down to ``1e-8`` rad; the parametrisation of the
SIFT-differences fit). They agree to a few units in the last place.

References
----------
Dissertation 6.2.1 (Eqs. 6.1, 6.2). T. Barfoot, *State Estimation for Robotics*, 2017, ch. 7
(SE(3) exponential, logarithm and adjoint). S. W. Shepperd, "Quaternion from rotation matrix",
J. Guidance and Control 1, 1978. A. Fabisch, "pytransform3d: 3D transformations for Python",
JOSS 2019. M. Grupp, evo (``evo/core/lie_algebra.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import check_array
from algorithms.errors import ValidationError

__all__ = [
    "QUATERNION_NORM_TOL",
    "adjoint_from_transform",
    "euler_zyx_from_matrix",
    "matrix_from_euler_zyx",
    "matrix_from_quaternion_wxyz",
    "matrix_from_rotvec",
    "matrix_from_rotvec_scalar",
    "quaternion_wxyz_from_matrix",
    "rotvec_from_matrix",
    "skew",
    "transform_from_twist",
    "twist_from_transform",
]

#: Largest deviation of a quaternion's norm from one that is accepted (and normalised away).
QUATERNION_NORM_TOL = 1e-3
#: Below this rotation angle (rad) the coefficients of exp/log use their Taylor series: the
#: closed forms lose digits to cancellation there (at 1e-3 the series error is ~1e-18).
_SMALL_ANGLE_RAD = 1e-3
#: Above ``pi`` minus this (rad) the rotation axis is read from the symmetric part of R, because
#: ``R - R^T`` vanishes at pi.
_NEAR_PI_RAD = 1e-3
#: Below this angle (rad) :func:`matrix_from_rotvec_scalar` uses ``I + w^ + w^2 / 2``.
_SCALAR_SERIES_RAD = 1e-8


# --------------------------------------------------------------------------------------------
# so(3): rotation vectors
# --------------------------------------------------------------------------------------------


def skew(w: ArrayLike) -> NDArray[np.float64]:
    """Skew-symmetric matrix ``w^`` with ``w^ x = w x x`` (cross product).

    Parameters
    ----------
    w : (3,) or (N, 3) array_like

    Returns
    -------
    (3, 3) or (N, 3, 3) float64 ndarray

    Examples
    --------
    >>> skew([1.0, 2.0, 3.0]) @ [0.0, 0.0, 1.0]
    array([ 2., -1.,  0.])
    """
    w = np.asarray(w, dtype=np.float64)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def _vectors(name: str, value: ArrayLike, size: int) -> NDArray[np.float64]:
    """``value`` as a finite (size,) or (N, size) float64 array, or raise naming it."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape[-1:] != (size,) or arr.ndim > 2:
        raise ValidationError(f"{name}: expected shape ({size},) or (N, {size}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: contains NaN or infinite values")
    return arr


def _matrices(name: str, value: ArrayLike, size: int) -> NDArray[np.float64]:
    """``value`` as a finite (size, size) or (N, size, size) float64 array, or raise."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape[-2:] != (size, size) or arr.ndim > 3:
        raise ValidationError(f"{name}: expected shape ({size}, {size}) or (N, {size}, {size}), "
                              f"got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: contains NaN or infinite values")
    return arr


def _exp_coefficients(theta: NDArray[np.float64]
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``A = sin t / t``, ``B = (1 - cos t) / t^2``, ``C = (t - sin t) / t^3`` (safe near 0)."""
    small = theta < _SMALL_ANGLE_RAD
    t = np.where(small, 1.0, theta)
    t2 = theta * theta
    a = np.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, np.sin(t) / t)
    b = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - np.cos(t)) / (t * t))
    c = np.where(small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0, (t - np.sin(t)) / (t * t * t))
    return a, b, c


def _rotation(a: NDArray[np.float64], b: NDArray[np.float64], wx: NDArray[np.float64],
              wx2: NDArray[np.float64]) -> NDArray[np.float64]:
    """``I + A w^ + B w^2`` (Rodrigues) for coefficient arrays of shape (...)."""
    return np.eye(3) + a[..., None, None] * wx + b[..., None, None] * wx2


def matrix_from_rotvec(rotvec: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix ``exp(w^)`` of rotation vectors (Rodrigues' formula), the so(3) exponential.

    Parameters
    ----------
    rotvec : (3,) or (N, 3) array_like
        Axis times angle, radians.

    Returns
    -------
    (3, 3) or (N, 3, 3) float64 ndarray
        ``R = I + A w^ + B w^2`` with ``A = sin t / t`` and ``B = (1 - cos t) / t^2``, each
        replaced by its Taylor series below 1e-3 rad; bit-identical to the rotation block of
        :func:`transform_from_twist`.

    See Also
    --------
    rotvec_from_matrix : the inverse.
    matrix_from_rotvec_scalar : the SIFT-differences fit's evaluation of the same formula.

    Examples
    --------
    >>> matrix_from_rotvec([0.0, 0.0, np.pi / 2]).round(12)[0].tolist()
    [0.0, -1.0, 0.0]
    """
    w = _vectors("rotvec", rotvec, 3)
    theta = np.linalg.norm(w, axis=-1)
    a, b, _ = _exp_coefficients(theta)
    wx = skew(w)
    return _rotation(a, b, wx, wx @ wx)


def matrix_from_rotvec_scalar(rotvec: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix ``exp(w^)`` of one rotation vector, Rodrigues' formula in scalar arithmetic.

    The same formula as :func:`matrix_from_rotvec`, ``R = I + (sin t / t) w^ + ((1 - cos t) /
    t^2) w^2``, evaluated with :mod:`math` on the angle ``t = |w|`` in closed form down to 1e-8
    rad and as ``I + w^ + w^2 / 2`` below. It differs from :func:`matrix_from_rotvec` by a few
    units in the last place (between 1e-8 and 1e-3 rad, where the closed form loses up to
    eight digits of ``B`` to cancellation, by up to about 1e-16 absolute); it is kept because the
    SIFT-differences fit (:mod:`algorithms.reconstruction.sift_fit`) is parametrised by it and
    its iterates depend on those bits. Prefer :func:`matrix_from_rotvec` in new code.

    Parameters
    ----------
    rotvec : (3,) array_like
        Axis times angle, radians.

    Returns
    -------
    (3, 3) float64 ndarray
    """
    w = np.asarray(rotvec, dtype=np.float64)
    if w.shape != (3,):
        raise ValidationError(f"rotvec: expected shape (3,), got {w.shape}")
    angle = float(np.linalg.norm(w))
    k = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if angle < _SCALAR_SERIES_RAD:
        return np.eye(3) + k + 0.5 * k @ k
    return (np.eye(3) + (math.sin(angle) / angle) * k
            + ((1.0 - math.cos(angle)) / angle**2) * (k @ k))


def _rotvec(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation vectors of rotation matrices (..., 3, 3), angles in [0, pi] (no checks)."""
    vee = np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0],
                    r[..., 1, 0] - r[..., 0, 1]], axis=-1)
    cos = (np.trace(r, axis1=-2, axis2=-1) - 1.0) * 0.5
    # atan2 keeps the angle accurate near 0 and near pi, where arccos loses digits
    theta = np.arctan2(0.5 * np.linalg.norm(vee, axis=-1), cos)
    small = theta < _SMALL_ANGLE_RAD
    t = np.where(small, 1.0, theta)
    # theta / (2 sin theta), with its series 1/2 + theta^2/12 near 0
    factor = np.where(small, 0.5 + theta * theta / 12.0, t / (2.0 * np.sin(t)))
    w = factor[..., None] * vee
    near_pi = theta > math.pi - _NEAR_PI_RAD
    if np.any(near_pi):
        # R = cos I + sin a^ + (1 - cos) a a^T: the symmetric part gives a a^T exactly
        rp, cp = r[near_pi], cos[near_pi]
        sym = 0.5 * (rp + np.swapaxes(rp, -1, -2)) - cp[:, None, None] * np.eye(3)
        aat = sym / (1.0 - cp)[:, None, None]
        k = np.argmax(np.diagonal(aat, axis1=-2, axis2=-1), axis=-1)
        col = aat[np.arange(len(k)), :, k]
        axis = col / np.linalg.norm(col, axis=-1, keepdims=True)
        # the sign of the axis from the (small) antisymmetric part, when there is one
        sign = np.sign(np.einsum("ij,ij->i", axis, vee[near_pi]))
        sign = np.where(sign == 0, 1.0, sign)
        w[near_pi] = axis * (sign * theta[near_pi])[:, None]
    return w


def rotvec_from_matrix(rotation: ArrayLike) -> NDArray[np.float64]:
    """Rotation vectors of rotation matrices, the so(3) logarithm.

    Parameters
    ----------
    rotation : (3, 3) or (N, 3, 3) array_like
        Proper rotation matrices (not checked for orthonormality).

    Returns
    -------
    (3,) or (N, 3) float64 ndarray
        Axis times angle with the angle in ``[0, pi]``; near ``pi`` the axis is read from the
        symmetric part of ``R``.

    See Also
    --------
    matrix_from_rotvec : the inverse.
    """
    return _rotvec(_matrices("rotation", rotation, 3))


# --------------------------------------------------------------------------------------------
# se(3): twists
# --------------------------------------------------------------------------------------------


def transform_from_twist(xi: ArrayLike) -> NDArray[np.float64]:
    """Exponential map se(3) -> SE(3), ``G(xi)`` of Eq. 6.2.

    Parameters
    ----------
    xi : (6,) or (N, 6) array_like
        Twists ``[omega (rad), v (m)]``, rotation first.

    Returns
    -------
    (4, 4) or (N, 4, 4) float64 ndarray
        ``[[R, V v], [0, 1]]`` with ``R = I + A w^ + B w^2`` (Rodrigues, as
        :func:`matrix_from_rotvec`) and ``V = I + B w^ + C w^2``.

    Examples
    --------
    >>> transform_from_twist([0, 0, 0, 1.0, 2.0, 3.0])[:3, 3].tolist()
    [1.0, 2.0, 3.0]
    """
    xi = _vectors("xi", xi, 6)
    w, v = xi[..., :3], xi[..., 3:]
    theta = np.linalg.norm(w, axis=-1)
    a, b, c = _exp_coefficients(theta)
    wx = skew(w)
    wx2 = wx @ wx
    eye = np.eye(3)
    r = _rotation(a, b, wx, wx2)
    vm = eye + b[..., None, None] * wx + c[..., None, None] * wx2
    out = np.zeros(xi.shape[:-1] + (4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = np.einsum("...ij,...j->...i", vm, v)
    out[..., 3, 3] = 1.0
    return out


def twist_from_transform(g: ArrayLike) -> NDArray[np.float64]:
    """Logarithm SE(3) -> se(3), the inverse of :func:`transform_from_twist`.

    Parameters
    ----------
    g : (4, 4) or (N, 4, 4) array_like
        Rigid transforms (proper rotation block, last row ``0 0 0 1``).

    Returns
    -------
    (6,) or (N, 6) float64 ndarray
        ``[omega, v]`` with ``|omega| <= pi`` and ``v = V^-1 t``.
    """
    g = _matrices("g", g, 4)
    r, t = g[..., :3, :3], g[..., :3, 3]
    w = _rotvec(r)
    theta = np.linalg.norm(w, axis=-1)
    small = theta < _SMALL_ANGLE_RAD
    tt = np.where(small, 1.0, theta)
    # V^-1 = I - w^/2 + D w^2, D = (1 - theta sin theta / (2 (1 - cos theta))) / theta^2
    d_closed = (1.0 - tt * np.sin(tt) / (2.0 * (1.0 - np.cos(tt)))) / (tt * tt)
    d = np.where(small, 1.0 / 12.0 + theta * theta / 720.0, d_closed)
    wx = skew(w)
    vinv = np.eye(3) - 0.5 * wx + d[..., None, None] * (wx @ wx)
    v = np.einsum("...ij,...j->...i", vinv, t)
    return np.concatenate([w, v], axis=-1)


def adjoint_from_transform(g: ArrayLike) -> NDArray[np.float64]:
    """Adjoint of SE(3) for ``[omega, v]`` twists: ``exp(Ad(G) xi) = G exp(xi) G^-1``.

    Parameters
    ----------
    g : (4, 4) or (N, 4, 4) array_like
        Rigid transforms.

    Returns
    -------
    (6, 6) or (N, 6, 6) float64 ndarray
        ``[[R, 0], [t^ R, R]]``.
    """
    g = np.asarray(g, dtype=np.float64)
    r, t = g[..., :3, :3], g[..., :3, 3]
    out = np.zeros(g.shape[:-2] + (6, 6))
    out[..., :3, :3] = r
    out[..., 3:, 3:] = r
    out[..., 3:, :3] = skew(t) @ r
    return out


# --------------------------------------------------------------------------------------------
# quaternions and Euler angles
# --------------------------------------------------------------------------------------------


def matrix_from_quaternion_wxyz(q_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a unit quaternion.

    Parameters
    ----------
    q_wxyz : (4,) array_like
        Hamilton quaternion, scalar first. Its norm must be within 1e-3 of one
        (:data:`QUATERNION_NORM_TOL`); it is normalised.

    Returns
    -------
    (3, 3) float64 ndarray

    Raises
    ------
    ValidationError
        Wrong shape, non-finite values, or a norm too far from one.
    """
    q = check_array("q_wxyz", q_wxyz, (4,))
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > QUATERNION_NORM_TOL:
        raise ValidationError(f"q_wxyz: expected a unit quaternion, got norm {n:.6g}")
    w, x, y, z = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_wxyz_from_matrix(rotation: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion of a rotation matrix (Shepperd's method).

    Parameters
    ----------
    rotation : (3, 3) array_like
        Rotation matrix (not checked for orthonormality).

    Returns
    -------
    (4,) float64 ndarray
        Scalar first, normalised, with ``w >= 0``.
    """
    r = check_array("rotation", rotation, (3, 3))
    trace = np.trace(r)
    candidates = np.array([trace, r[0, 0], r[1, 1], r[2, 2]])
    k = int(np.argmax(candidates))
    if k == 0:
        s = math.sqrt(1.0 + trace) * 2
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                      (r[1, 0] - r[0, 1]) / s])
    elif k == 1:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = np.array([(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s,
                      (r[0, 2] + r[2, 0]) / s])
    elif k == 2:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = np.array([(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s,
                      (r[1, 2] + r[2, 1]) / s])
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = np.array([(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s,
                      (r[1, 2] + r[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def matrix_from_euler_zyx(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """``Rz(yaw) Ry(pitch) Rx(roll)``: world_from_body for ZYX Euler angles.

    Parameters
    ----------
    roll, pitch, yaw : float
        Radians, about x, y and z.

    Returns
    -------
    (3, 3) float64 ndarray
    """
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr]])


def euler_zyx_from_matrix(r: NDArray[np.float64]) -> tuple[float, float, float]:
    """ZYX Euler angles of ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Parameters
    ----------
    r : (3, 3) float ndarray
        Rotation matrix.

    Returns
    -------
    (roll, pitch, yaw) : tuple of float
        Radians; pitch in ``[-pi/2, pi/2]``.
    """
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    return float(math.atan2(r[2, 1], r[2, 2])), pitch, float(math.atan2(r[1, 0], r[0, 0]))
