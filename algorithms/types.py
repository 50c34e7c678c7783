"""Small typed records shared by simulated and recorded data.

Conventions (``ARCHITECTURE.md``): metres, seconds and radians; camera frames follow OpenCV
(x right, y down, z forward); the AR.Drone body frame follows the dissertation (x forward, y left,
z up); transforms are named ``a_from_b`` and compose right to left; quaternions are stored
scalar-first (``w, x, y, z``). Every record validates itself on construction and names the field
that is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import check_array
from algorithms.errors import ValidationError
from algorithms.geometry import (
    QUATERNION_NORM_TOL,
    matrix_from_quaternion_wxyz,
    quaternion_wxyz_from_matrix,
)

__all__ = [
    "BoundingBox",
    "CameraIntrinsics",
    "Ellipsoid",
    "ImageFrame",
    "NavdataSample",
    "Pose",
    "RGBDFrame",
    "Trajectory",
    "navdata_array",
]

_ROTATION_TOL = 1e-6


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------


def _finite(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"{name}: expected a real number, got {value!r}") from None
    if not math.isfinite(f):
        raise ValidationError(f"{name}: expected a finite number, got {f}")
    if positive and f <= 0:
        raise ValidationError(f"{name}: expected a positive number, got {f}")
    if nonnegative and f < 0:
        raise ValidationError(f"{name}: expected a non-negative number, got {f}")
    return f


def _image(name: str, value: Any, *, channels: int | None, dtype: Any) -> NDArray:
    if not isinstance(value, np.ndarray):
        raise ValidationError(f"{name}: expected a numpy array, got {type(value).__name__}")
    if channels is None:
        ok = value.ndim == 2
        expected = "(H, W)"
    else:
        ok = value.ndim == 3 and value.shape[2] == channels
        expected = f"(H, W, {channels})"
    if not ok:
        raise ValidationError(f"{name}: expected shape {expected}, got {value.shape}")
    if value.dtype != np.dtype(dtype):
        raise ValidationError(f"{name}: expected dtype {np.dtype(dtype)}, got {value.dtype}")
    if value.shape[0] == 0 or value.shape[1] == 0:
        raise ValidationError(f"{name}: image is empty, shape {value.shape}")
    return value


def _check_rotation(name: str, r: NDArray) -> None:
    err = float(np.max(np.abs(r @ r.T - np.eye(3))))
    if err > _ROTATION_TOL:
        raise ValidationError(f"{name}: expected an orthonormal matrix, |R R^T - I| = {err:.3g}")
    det = float(np.linalg.det(r))
    if det < 0:
        raise ValidationError(f"{name}: expected a proper rotation (det +1), got det {det:.6g}")


# --------------------------------------------------------------------------------------------
# records
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Pose:
    """A rigid transform in SE(3), ``b_from_a``: maps points of frame a into frame b.

    Parameters
    ----------
    rotation : (3, 3) float ndarray
        Proper orthonormal rotation matrix.
    translation : (3,) float ndarray
        Translation in metres (the origin of a expressed in b).

    Examples
    --------
    >>> world_from_camera = Pose.from_quaternion_wxyz([1, 0, 0, 0], [0, 0, 1])
    >>> (world_from_camera @ world_from_camera.inverse()).matrix.round(12).tolist()[0]
    [1.0, 0.0, 0.0, 0.0]
    """

    rotation: NDArray[np.float64]
    translation: NDArray[np.float64]

    def __post_init__(self) -> None:
        r = check_array("Pose.rotation", self.rotation, (3, 3))
        _check_rotation("Pose.rotation", r)
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "translation",
                           check_array("Pose.translation", self.translation, (3,)))

    @classmethod
    def identity(cls) -> Pose:
        """The identity transform."""
        return cls(np.eye(3), np.zeros(3))

    @classmethod
    def trusted(cls, rotation: NDArray[np.float64], translation: NDArray[np.float64]) -> Pose:
        """A pose from arrays already known to be valid, without the checks.

        For producers that guarantee a proper orthonormal (3, 3) float64 rotation and a finite
        (3,) translation by construction (a physics engine's body frames, the inverse or product
        of valid poses); the arrays are made read-only, not copied.
        """
        obj = object.__new__(cls)
        rotation.flags.writeable = False
        translation.flags.writeable = False
        object.__setattr__(obj, "rotation", rotation)
        object.__setattr__(obj, "translation", translation)
        return obj

    @classmethod
    def from_matrix(cls, matrix: ArrayLike) -> Pose:
        """Build from a (4, 4) homogeneous matrix whose last row is ``0 0 0 1``."""
        m = check_array("Pose matrix", matrix, (4, 4))
        if not np.allclose(m[3], [0, 0, 0, 1], atol=1e-9):
            raise ValidationError(f"Pose matrix: last row must be [0, 0, 0, 1], got {m[3]}")
        return cls(m[:3, :3], m[:3, 3])

    @classmethod
    def from_quaternion_wxyz(cls, q_wxyz: ArrayLike, translation: ArrayLike) -> Pose:
        """Build from a scalar-first unit quaternion and a translation in metres."""
        # __post_init__ turns any (3,) array_like into the float64 field (or raises naming it)
        return cls(matrix_from_quaternion_wxyz(q_wxyz), cast("NDArray[np.float64]", translation))

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The (4, 4) homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.translation
        return m

    @property
    def quaternion_wxyz(self) -> NDArray[np.float64]:
        """Rotation as a scalar-first unit quaternion with ``w >= 0``."""
        return quaternion_wxyz_from_matrix(self.rotation)

    def inverse(self) -> Pose:
        """``a_from_b`` for this ``b_from_a``."""
        rt = self.rotation.T.copy()
        return Pose.trusted(rt, -rt @ self.translation)

    def compose(self, other: Pose) -> Pose:
        """``c_from_a = self (c_from_b) ∘ other (b_from_a)``."""
        if not isinstance(other, Pose):
            raise ValidationError(f"Pose.compose: expected a Pose, got {type(other).__name__}")
        return Pose(self.rotation @ other.rotation,
                    self.rotation @ other.translation + self.translation)

    def __matmul__(self, other: Pose) -> Pose:
        return self.compose(other)

    def apply(self, points: ArrayLike) -> NDArray[np.float64]:
        """Transform points of frame a into frame b.

        Parameters
        ----------
        points : (N, 3) or (3,) array_like, metres
        """
        p = np.asarray(points, dtype=np.float64)
        if p.shape == (3,):
            return self.rotation @ p + self.translation
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValidationError(f"points: expected shape (N, 3) or (3,), got {p.shape}")
        return p @ self.rotation.T + self.translation


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Pinhole camera intrinsics in OpenCV's convention.

    Pixel ``(u, v)`` has its centre at integer coordinates, u to the right, v down; the camera
    frame is x right, y down, z forward (optical axis).

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels.
    distortion : tuple of float
        OpenCV distortion coefficients ``(k1, k2, p1, p2[, k3])``; empty for an ideal pinhole.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise ValidationError(f"CameraIntrinsics.{name}: expected a positive integer, "
                                      f"got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("fx", "fy"):
            object.__setattr__(self, name, _finite(f"CameraIntrinsics.{name}", getattr(self, name),
                                                   positive=True))
        for name in ("cx", "cy"):
            object.__setattr__(self, name, _finite(f"CameraIntrinsics.{name}", getattr(self, name)))
        dist = tuple(_finite(f"CameraIntrinsics.distortion[{i}]", d)
                     for i, d in enumerate(self.distortion))
        if len(dist) not in (0, 4, 5):
            raise ValidationError("CameraIntrinsics.distortion: expected 0, 4 or 5 coefficients "
                                  f"(k1, k2, p1, p2[, k3]), got {len(dist)}")
        object.__setattr__(self, "distortion", dist)

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_rad: float) -> CameraIntrinsics:
        """Square-pixel camera with the principal point at the image centre.

        This is the model of a MuJoCo camera given by ``fovy``: ``fy = (H/2) / tan(fovy/2)``.
        """
        fovy = _finite("fovy_rad", fovy_rad, positive=True)
        if fovy >= math.pi:
            raise ValidationError(f"fovy_rad: expected a value in (0, pi), got {fovy}")
        f = 0.5 * height / math.tan(0.5 * fovy)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def K(self) -> NDArray[np.float64]:  # noqa: N802 - the field's name for it
        """The (3, 3) camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fovy_rad(self) -> float:
        """Vertical field of view in radians."""
        return 2.0 * math.atan(0.5 * self.height / self.fy)

    def scaled(self, factor: float) -> CameraIntrinsics:
        """Intrinsics of the image resized by ``factor`` (pixel-centre convention kept)."""
        s = _finite("factor", factor, positive=True)
        return CameraIntrinsics(
            max(1, round(self.width * s)), max(1, round(self.height * s)),
            self.fx * s, self.fy * s, (self.cx + 0.5) * s - 0.5, (self.cy + 0.5) * s - 0.5,
            self.distortion)

    def project(self, points_camera: ArrayLike) -> NDArray[np.float64]:
        """Pixel coordinates of 3-D points given in the camera frame.

        Parameters
        ----------
        points_camera : (N, 3) array_like, metres
            Points in the OpenCV camera frame; every ``z`` must be positive.

        Returns
        -------
        (N, 2) float64 ndarray
            ``(u, v)`` per point, distortion applied when the intrinsics have it.
        """
        p = np.asarray(points_camera, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValidationError(f"points_camera: expected shape (N, 3), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValidationError("points_camera: contains NaN or infinite values")
        if np.any(p[:, 2] <= 0):
            n = int(np.sum(p[:, 2] <= 0))
            raise ValidationError(f"points_camera: {n} point(s) with z <= 0 are behind the camera "
                                  "and have no projection; filter them first")
        x = p[:, 0] / p[:, 2]
        y = p[:, 1] / p[:, 2]
        if self.distortion:
            x, y = _distort(x, y, self.distortion)
        return np.stack([self.fx * x + self.cx, self.fy * y + self.cy], axis=1)

    def backproject(self, uv: ArrayLike, depth_m: ArrayLike) -> NDArray[np.float64]:
        """3-D camera-frame points of pixels at given z-depths.

        Parameters
        ----------
        uv : (N, 2) array_like
            Pixel coordinates.
        depth_m : (N,) array_like
            Depth along the optical axis (z), metres.

        Returns
        -------
        (N, 3) float64 ndarray
        """
        uv = np.asarray(uv, dtype=np.float64)
        z = np.asarray(depth_m, dtype=np.float64)
        if uv.ndim != 2 or uv.shape[1] != 2:
            raise ValidationError(f"uv: expected shape (N, 2), got {uv.shape}")
        if z.shape != (uv.shape[0],):
            raise ValidationError(f"depth_m: expected shape ({uv.shape[0]},), got {z.shape}")
        x = (uv[:, 0] - self.cx) / self.fx
        y = (uv[:, 1] - self.cy) / self.fy
        if self.distortion:
            x, y = _undistort(x, y, self.distortion)
        return np.stack([x * z, y * z, z], axis=1)

    def backproject_depth(self, depth_m: NDArray[np.float32]) -> tuple[NDArray, NDArray[np.bool_]]:
        """Point image of a depth map.

        Parameters
        ----------
        depth_m : (H, W) float ndarray, metres, 0 = missing

        Returns
        -------
        points : (H, W, 3) float64 ndarray
            Camera-frame points (zeros where depth is missing).
        valid : (H, W) bool ndarray
        """
        d = np.asarray(depth_m)
        if d.shape != (self.height, self.width):
            raise ValidationError(f"depth_m: expected shape ({self.height}, {self.width}) to match "
                                  f"the intrinsics, got {d.shape}")
        v, u = np.mgrid[0:self.height, 0:self.width]
        pts = self.backproject(np.stack([u.ravel(), v.ravel()], 1), d.ravel().astype(np.float64))
        valid = np.isfinite(d) & (d > 0)
        pts = pts.reshape(self.height, self.width, 3)
        pts[~valid] = 0.0
        return pts, valid


def _distort(x: NDArray, y: NDArray, d: tuple[float, ...]) -> tuple[NDArray, NDArray]:
    k1, k2, p1, p2 = d[:4]
    k3 = d[4] if len(d) > 4 else 0.0
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return xd, yd


def _undistort(xd: NDArray, yd: NDArray, d: tuple[float, ...],
               iterations: int = 20) -> tuple[NDArray, NDArray]:
    """Invert :func:`_distort` by fixed-point iteration (as OpenCV's ``undistortPoints``)."""
    k1, k2, p1, p2 = d[:4]
    k3 = d[4] if len(d) > 4 else 0.0
    x, y = xd.copy(), yd.copy()
    for _ in range(iterations):
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        x = (xd - dx) / radial
        y = (yd - dy) / radial
    return x, y


@dataclass(frozen=True, slots=True)
class NavdataSample:
    """One AR.Drone navdata sample in SI units.

    Frames: the body frame is x forward, y left, z up (dissertation 3.2.1). Angles are the ZYX
    Euler angles of world_from_body in that convention: yaw about z (positive turning left),
    pitch about y (positive nose down, i.e. tilting forward), roll about x (positive right side
    down). Velocities are in the heading frame (the body frame rotated by yaw only), as the drone
    reports them.

    Parameters
    ----------
    t_s : float
        Time stamp, seconds on the recording's clock.
    roll_rad, pitch_rad, yaw_rad : float
    altitude_m : float
        Height above ground.
    vx_mps, vy_mps, vz_mps : float
        Heading-frame velocity, metres per second.
    """

    t_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    altitude_m: float
    vx_mps: float
    vy_mps: float
    vz_mps: float

    FIELDS = ("t_s", "roll_rad", "pitch_rad", "yaw_rad", "altitude_m", "vx_mps", "vy_mps",
              "vz_mps")

    def __post_init__(self) -> None:
        v = (self.t_s, self.roll_rad, self.pitch_rad, self.yaw_rad, self.altitude_m, self.vx_mps,
             self.vy_mps, self.vz_mps)
        if all(type(x) is float for x in v) and math.isfinite(sum(v)):
            return  # the common case, checked at once (simulators emit 200 samples a second)
        for name in NavdataSample.FIELDS:
            object.__setattr__(self, name, _finite(f"NavdataSample.{name}", getattr(self, name)))

    def as_array(self) -> NDArray[np.float64]:
        """The eight fields, in :attr:`FIELDS` order, as a (8,) array."""
        return np.array([getattr(self, n) for n in NavdataSample.FIELDS])

    @classmethod
    def from_array(cls, values: ArrayLike) -> NavdataSample:
        """Inverse of :meth:`as_array`."""
        v = check_array("NavdataSample values", values, (8,))
        return cls(*map(float, v))


def navdata_array(samples: Sequence[NavdataSample]) -> NDArray[np.float64]:
    """Stack samples into an (N, 8) array in :attr:`NavdataSample.FIELDS` order."""
    if len(samples) == 0:
        return np.zeros((0, 8))
    return np.stack([s.as_array() for s in samples])


@dataclass(frozen=True, slots=True)
class BoundingBox:
    """Axis-aligned image box, top-left corner and size, pixels (OTB's ``x, y, w, h``).

    Coordinates are continuous: the box covers ``[x, x + w) x [y, y + h)``.
    """

    x: float
    y: float
    w: float
    h: float

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            object.__setattr__(self, name, _finite(f"BoundingBox.{name}", getattr(self, name)))
        for name in ("w", "h"):
            object.__setattr__(self, name, _finite(f"BoundingBox.{name}", getattr(self, name),
                                                   nonnegative=True))

    @classmethod
    def from_xyxy(cls, x0: float, y0: float, x1: float, y1: float) -> BoundingBox:
        """Build from two corners; ``x1 >= x0`` and ``y1 >= y0``."""
        if x1 < x0 or y1 < y0:
            raise ValidationError(f"BoundingBox.from_xyxy: corners out of order "
                                  f"({x0}, {y0}) - ({x1}, {y1})")
        return cls(x0, y0, x1 - x0, y1 - y0)

    @property
    def xyxy(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)``."""
        return (self.x, self.y, self.x + self.w, self.y + self.h)

    @property
    def center(self) -> tuple[float, float]:
        """Centre ``(u, v)`` in pixels."""
        return (self.x + 0.5 * self.w, self.y + 0.5 * self.h)

    @property
    def area(self) -> float:
        """Area in square pixels."""
        return self.w * self.h

    def iou(self, other: BoundingBox) -> float:
        """Intersection over union; 0 when both boxes are empty."""
        ax0, ay0, ax1, ay1 = self.xyxy
        bx0, by0, bx1, by1 = other.xyxy
        iw = max(0.0, min(ax1, bx1) - max(ax0, bx0))
        ih = max(0.0, min(ay1, by1) - max(ay0, by0))
        inter = iw * ih
        union = self.area + other.area - inter
        return inter / union if union > 0 else 0.0

    def clip(self, width: int, height: int) -> BoundingBox:
        """The part of the box inside a ``width x height`` image (possibly empty)."""
        x0, y0, x1, y1 = self.xyxy
        x0, x1 = min(max(x0, 0.0), width), min(max(x1, 0.0), width)
        y0, y1 = min(max(y0, 0.0), height), min(max(y1, 0.0), height)
        return BoundingBox(x0, y0, x1 - x0, y1 - y0)


@dataclass(frozen=True, slots=True)
class Ellipsoid:
    """A solid ellipsoid: ``{x : |diag(1/a) R^T (x - c)| <= 1}``.

    Parameters
    ----------
    center : (3,) float ndarray, metres
    semi_axes : (3,) float ndarray, metres, all positive
        Semi-axis lengths ``(a, b, c)`` along the columns of ``rotation``.
    rotation : (3, 3) float ndarray
        ``world_from_ellipsoid`` rotation; column i is the direction of semi-axis i.
    """

    center: NDArray[np.float64]
    semi_axes: NDArray[np.float64]
    rotation: NDArray[np.float64] = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", check_array("Ellipsoid.center", self.center, (3,)))
        axes = check_array("Ellipsoid.semi_axes", self.semi_axes, (3,))
        if np.any(axes <= 0):
            raise ValidationError(f"Ellipsoid.semi_axes: expected three positive lengths, "
                                  f"got {axes.tolist()}")
        object.__setattr__(self, "semi_axes", axes)
        r = check_array("Ellipsoid.rotation", self.rotation, (3, 3))
        _check_rotation("Ellipsoid.rotation", r)
        object.__setattr__(self, "rotation", r)

    @property
    def volume_m3(self) -> float:
        """Volume ``4/3 pi a b c`` in cubic metres."""
        return 4.0 / 3.0 * math.pi * float(np.prod(self.semi_axes))

    @property
    def quadric(self) -> NDArray[np.float64]:
        """(4, 4) symmetric Q with ``[x, 1] Q [x, 1]^T`` = 0 on the surface, < 0 inside."""
        t = np.eye(4)
        t[:3, :3] = self.rotation
        t[:3, 3] = self.center
        t_inv = np.linalg.inv(t)
        d = np.diag(np.r_[1.0 / self.semi_axes**2, -1.0])
        q = t_inv.T @ d @ t_inv
        return 0.5 * (q + q.T)

    @classmethod
    def from_quadric(cls, quadric: ArrayLike) -> Ellipsoid:
        """Recover centre, axes and rotation from a quadric matrix (any non-zero scale).

        Raises
        ------
        ValidationError
            If the quadric is not a real ellipsoid.
        """
        q = check_array("quadric", quadric, (4, 4))
        q = 0.5 * (q + q.T)
        a, b = q[:3, :3], q[:3, 3]
        try:
            center = -np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            raise ValidationError("quadric: the quadratic block is singular; not an "
                                  "ellipsoid") from None
        k = float(center @ a @ center + 2 * b @ center + q[3, 3])
        evals, evecs = np.linalg.eigh(a)
        if k == 0 or not (np.all(evals > 0) and k < 0 or np.all(evals < 0) and k > 0):
            raise ValidationError(f"quadric: not a real ellipsoid (eigenvalues {evals.tolist()}, "
                                  f"constant {k:.3g})")
        axes = np.sqrt(-k / evals)
        order = np.argsort(axes)[::-1]
        axes, evecs = axes[order], evecs[:, order]
        if np.linalg.det(evecs) < 0:
            evecs[:, 2] *= -1
        return cls(center, axes, evecs)

    def surface_points(self, n_theta: int = 16, n_phi: int = 32) -> NDArray[np.float64]:
        """Points on the surface on a latitude-longitude grid, (n_theta * n_phi, 3), metres."""
        theta, phi = np.meshgrid(np.linspace(0, np.pi, n_theta), np.linspace(0, 2 * np.pi, n_phi,
                                                                             endpoint=False))
        unit = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)],
                        -1).reshape(-1, 3)
        return (unit * self.semi_axes) @ self.rotation.T + self.center


@dataclass(frozen=True, slots=True, eq=False)
class ImageFrame:
    """One video frame.

    Parameters
    ----------
    t_s : float
        Time stamp, seconds.
    rgb : (H, W, 3) uint8 ndarray
    index : int
        0-based frame index in its source.
    """

    t_s: float
    rgb: NDArray[np.uint8]
    index: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _finite("ImageFrame.t_s", self.t_s))
        _image("ImageFrame.rgb", self.rgb, channels=3, dtype=np.uint8)


@dataclass(frozen=True, slots=True, eq=False)
class RGBDFrame:
    """A registered colour + depth pair.

    Parameters
    ----------
    t_s : float
        Time stamp of the colour image, seconds.
    rgb : (H, W, 3) uint8 ndarray
    depth_m : (H, W) float32 ndarray
        Depth along the optical axis in metres, 0 where there is no measurement.
    intrinsics : CameraIntrinsics
        Of both images (depth registered to colour).
    """

    t_s: float
    rgb: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    intrinsics: CameraIntrinsics

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _finite("RGBDFrame.t_s", self.t_s))
        _image("RGBDFrame.rgb", self.rgb, channels=3, dtype=np.uint8)
        _image("RGBDFrame.depth_m", self.depth_m, channels=None, dtype=np.float32)
        if self.rgb.shape[:2] != self.depth_m.shape:
            raise ValidationError(f"RGBDFrame: rgb {self.rgb.shape[:2]} and depth_m "
                                  f"{self.depth_m.shape} differ in size")
        if not isinstance(self.intrinsics, CameraIntrinsics):
            raise ValidationError("RGBDFrame.intrinsics: expected CameraIntrinsics, got "
                                  f"{type(self.intrinsics).__name__}")
        if (self.intrinsics.height, self.intrinsics.width) != self.depth_m.shape:
            raise ValidationError(f"RGBDFrame.intrinsics: size {self.intrinsics.width}x"
                                  f"{self.intrinsics.height} does not match the images "
                                  f"{self.depth_m.shape[1]}x{self.depth_m.shape[0]}")
        if not np.all(np.isfinite(self.depth_m)) or np.any(self.depth_m < 0):
            raise ValidationError("RGBDFrame.depth_m: expected finite, non-negative metres "
                                  "(0 = missing)")


@dataclass(frozen=True, slots=True, eq=False)
class Trajectory:
    """Time-stamped poses ``world_from_body`` (for example a camera's true trajectory).

    Parameters
    ----------
    t_s : (N,) float ndarray
        Strictly increasing time stamps, seconds.
    positions_m : (N, 3) float ndarray
    orientations_wxyz : (N, 4) float ndarray
        Unit quaternions, scalar first.
    """

    t_s: NDArray[np.float64]
    positions_m: NDArray[np.float64]
    orientations_wxyz: NDArray[np.float64]

    def __post_init__(self) -> None:
        t = check_array("Trajectory.t_s", self.t_s, (None,))
        n = t.shape[0]
        p = check_array("Trajectory.positions_m", self.positions_m, (n, 3))
        q = check_array("Trajectory.orientations_wxyz", self.orientations_wxyz, (n, 4))
        if n > 1 and np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0))
            raise ValidationError(f"Trajectory.t_s: expected strictly increasing time stamps, "
                                  f"got {t[i]!r} then {t[i + 1]!r} at index {i + 1}")
        norms = np.linalg.norm(q, axis=1)
        if n and np.max(np.abs(norms - 1)) > QUATERNION_NORM_TOL:
            i = int(np.argmax(np.abs(norms - 1)))
            raise ValidationError(f"Trajectory.orientations_wxyz: row {i} is not a unit "
                                  f"quaternion (norm {norms[i]:.6g})")
        qn = q / norms[:, None] if n else q
        qn.flags.writeable = False
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "positions_m", p)
        object.__setattr__(self, "orientations_wxyz", qn)

    @classmethod
    def from_poses(cls, t_s: ArrayLike, poses: Sequence[Pose]) -> Trajectory:
        """Build from time stamps and :class:`Pose` records."""
        poses = list(poses)
        if len(poses) == 0:
            return cls(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4)))
        return cls(np.asarray(t_s, dtype=np.float64), np.stack([p.translation for p in poses]),
                   np.stack([p.quaternion_wxyz for p in poses]))

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def pose(self, i: int) -> Pose:
        """The i-th pose."""
        return Pose.from_quaternion_wxyz(self.orientations_wxyz[i], self.positions_m[i])

    def poses(self) -> list[Pose]:
        """All poses in order."""
        return [self.pose(i) for i in range(len(self))]

    def interpolate(self, t_s: float) -> Pose:
        """Pose at time ``t_s``: linear in position, spherical-linear in rotation.

        Raises
        ------
        ValidationError
            If ``t_s`` lies outside the trajectory's time span.
        """
        t = _finite("t_s", t_s)
        if len(self) == 0 or t < self.t_s[0] or t > self.t_s[-1]:
            span = f"[{self.t_s[0]:.6f}, {self.t_s[-1]:.6f}]" if len(self) else "(empty)"
            raise ValidationError(f"t_s {t:.6f} is outside the trajectory's span {span}")
        i = int(np.searchsorted(self.t_s, t, side="right")) - 1
        if i >= len(self) - 1:
            return self.pose(len(self) - 1)
        a = (t - self.t_s[i]) / (self.t_s[i + 1] - self.t_s[i])
        p = (1 - a) * self.positions_m[i] + a * self.positions_m[i + 1]
        return Pose.from_quaternion_wxyz(_slerp(self.orientations_wxyz[i],
                                                self.orientations_wxyz[i + 1], a), p)


def _slerp(q0: NDArray, q1: NDArray, a: float) -> NDArray:
    d = float(q0 @ q1)
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + a * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(min(1.0, d))
    s = math.sin(theta)
    return (math.sin((1 - a) * theta) * q0 + math.sin(a * theta) * q1) / s
