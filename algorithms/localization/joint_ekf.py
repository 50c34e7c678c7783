"""Joint extended Kalman filter of the AR.Drone and its target, and the two baselines (3.2.3).

State (Eq. 3.1), world frame = the robot's heading frame at the first measurement (x forward,
y left, z up)::

    x = [x, y, z, vx, vy, vz,  x_r, y_r, z_r,  roll_r, pitch_r, yaw_r]
         target position/velocity  robot position  robot orientation

Transition (Eqs. 3.4 and 3.8): the robot moves with the heading-frame velocity its navdata
reports, rotated by its yaw; altitude and angles change by the odometry increments
``u = (d_roll, d_pitch, d_yaw, d_altitude)`` of Eq. 3.3; the target keeps its velocity.
Measurement (Eqs. 3.13-3.16): the target's centre in the camera, through the fixed
robot-to-camera transform, gives the box ``(u, v, w, h) = (fx X/Z + cx, fy Y/Z + cy,
fx w0/Z, fy h0/Z)``. Noise: ``S`` of Eq. 3.20 (``lambda = 0.1``), ``P0`` of Eq. 3.21, ``Q`` of
Eq. 3.22 with ``eta`` and ``rho1..rho8``. Initialisation by Eqs. 3.18-3.19 (depth from the box
height); predict-only steps without a box; the reset rule of step (f).

Sign convention: angles are right-handed about the body axes x forward, y left, z up (roll
positive right side down, pitch positive nose down), as :class:`algorithms.types.NavdataSample`.

The math is in module-level pure functions (``transition``, ``transition_jacobian``,
``measure``, ``measurement_jacobian``, ``inverse_measurement``, ``process_noise``,
``measurement_noise``); :class:`JointEkf`, :class:`TargetEkf` (baseline 2, "sensor
correction") and :func:`no_filter_estimate` (baseline 1) use them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from algorithms.checks import NON_NEGATIVE, NON_NEGATIVE_INT, POSITIVE, UNIT, Interval, validated
from algorithms.errors import ValidationError
from algorithms.geometry import matrix_from_euler_zyx
from algorithms.types import BoundingBox, CameraIntrinsics, NavdataSample, Pose

__all__ = [
    "CameraMount",
    "JointEkf",
    "JointEkfParams",
    "TargetEkf",
    "inverse_measurement",
    "measure",
    "measurement_jacobian",
    "measurement_noise",
    "no_filter_estimate",
    "process_noise",
    "transition",
    "transition_jacobian",
    "undistort_box",
]

N_STATE = 12
_EYE = np.eye(N_STATE)


@dataclass(frozen=True, kw_only=True)
@validated(box_noise_lambda=NON_NEGATIVE, reset_sigma=POSITIVE, target_height_m=POSITIVE,
           target_width_m=POSITIVE, gate_probability=Interval(0.0, 1.0, high_open=True),
           gate_max_rejections=NON_NEGATIVE_INT,
           partial_height_ratio=UNIT, partial_aspect_ratio=NON_NEGATIVE,
           border_margin_px=NON_NEGATIVE, velocity_decay_s=NON_NEGATIVE,
           velocity_decay_after_s=NON_NEGATIVE, imm_switch_per_s=POSITIVE,
           imm_stop_noise_scale=NON_NEGATIVE)
class JointEkfParams:
    """Free parameters and constants of the filters.

    Attributes
    ----------
    box_noise_lambda : float
        The lambda of Eq. 3.20 (0.1 in the dissertation's simulation).
    eta : float
        Initial target-velocity variance of Eq. 3.21, (m/s)^2.
    rho : tuple of 8 floats
        ``rho1..rho8`` of Eq. 3.22: target position (rho1 v^2 + rho2), target velocity
        (rho3 v^2 + rho4), robot position (rho5 s^2 + rho6), robot orientation
        (rho7 s^2 + rho8), each times ``dt^2``.
    reset_sigma : float
        Step (f): a correction ``|x - x^-|`` larger than this resets the target.
    target_height_m, target_width_m : float
        ``h0`` and ``w0`` of Eq. 3.13.
    gate_probability : float
        Our addition (0: off, the chapter's filter). A box whose innovation's squared
        Mahalanobis distance exceeds this quantile of the chi-square distribution (one degree
        of freedom per measured row; 0.999: 18.5 for four) is not used; after
        ``gate_max_rejections`` consecutive rejected boxes the target is re-placed from the box
        (step (f)'s reset).
    gate_max_rejections : int
    box_sanity : bool
        Our addition (False: off). A box touching the image border (within
        ``border_margin_px``; needs the mount's image size) gives no size on that axis: only
        ``u``/``v`` of the other axis and the size of the untouched axis are used. A box whose
        height falls below ``partial_height_ratio`` of the predicted one while its aspect
        ``w/h`` grows by more than ``partial_aspect_ratio`` (relative) is a partial view (an
        occluder hides the legs, not a distance change): only its horizontal centre (the
        bearing) is used.
    partial_height_ratio, partial_aspect_ratio, border_margin_px : float
    velocity_decay_s : float
        Our addition (0: off). While no box has come for ``velocity_decay_after_s``, the
        target's velocity decays with this time constant (people stop and turn; the
        constant-velocity model would carry a hidden person away at full speed).
    velocity_decay_after_s : float
    stationary_target : bool
        The target stands still (velocity held at zero; its position still wanders with the
        rho1, rho2 noise): the stop model of :class:`algorithms.localization.imm.ImmJointEkf`.
    imm : bool
        Our addition (False: off). Run the joint filter as an interacting multiple model of
        this constant-velocity filter and a stop model (:mod:`algorithms.localization.imm`),
        for stop-and-go and looping people.
    imm_switch_per_s : float
        Rate of switching between walking and standing (Markov chain of the IMM).
    imm_stop_noise_scale : float
        The stop model's target position noise is ``imm_stop_noise_scale * rho2`` (its rho1 is
        0: it has no velocity); 1 keeps the walking model's, so that the two models differ in
        their motion alone.

    The defaults are placeholders of the right order; the evaluation loads values fitted on
    training simulations (``scenarios/params/joint_ekf.yaml``), as the dissertation fitted
    its nine free parameters by gradient descent: one set for the box sensor of 3.3 (white
    box noise, Experiment I) and one for boxes from a visual tracker (biased, correlated
    errors: more target process noise, with the additions on).
    """

    box_noise_lambda: float = 0.1
    eta: float = 1.0
    rho: tuple[float, float, float, float, float, float, float, float] = (
        1.0, 4.0, 1.0, 20.0, 0.5, 0.5, 0.1, 0.05)
    reset_sigma: float = 1.5
    target_height_m: float = 1.75
    target_width_m: float = 0.5
    gate_probability: float = 0.0
    gate_max_rejections: int = 10
    box_sanity: bool = False
    partial_height_ratio: float = 0.75
    partial_aspect_ratio: float = 0.35
    border_margin_px: float = 2.0
    velocity_decay_s: float = 0.0
    velocity_decay_after_s: float = 0.25
    stationary_target: bool = False
    imm: bool = False
    imm_switch_per_s: float = 0.5
    imm_stop_noise_scale: float = 1.0

    def __post_init__(self) -> None:
        if len(self.rho) != 8 or any(not (r >= 0 and math.isfinite(r)) for r in self.rho):
            raise ValidationError(f"JointEkfParams.rho: expected 8 finite values >= 0, got "
                                  f"{self.rho}")
        if not self.eta >= 0:
            raise ValidationError(f"JointEkfParams.eta: expected >= 0, got {self.eta}")


@dataclass(frozen=True)
class CameraMount:
    """The camera on the robot.

    ``robot_from_camera`` (OpenCV camera frame) and the pinhole focal lengths and principal
    point of the (undistorted) image; ``width`` and ``height`` of the image (0: unknown), which
    the box-sanity check needs to tell a box cut by the image border.
    """

    robot_from_camera: Pose
    fx: float
    fy: float
    cx: float
    cy: float
    width: int = 0
    height: int = 0

    def __post_init__(self) -> None:
        inv = self.robot_from_camera.inverse()
        object.__setattr__(self, "cam_R", inv.rotation)
        object.__setattr__(self, "cam_t", inv.translation)
        object.__setattr__(self, "cam_Rl", inv.rotation.tolist())
        object.__setattr__(self, "cam_tl", tuple(inv.translation.tolist()))

    @classmethod
    def front(cls, fx: float, fy: float, cx: float, cy: float,
              position_m: tuple[float, float, float] = (0.21, 0.0, 0.01), width: int = 0,
              height: int = 0, pitch_rad: float = 0.0) -> CameraMount:
        """A forward-looking camera: optical axis along robot x, image x along robot -y.

        ``pitch_rad`` tilts the optical axis down from robot x (image x stays along -y).
        """
        sp, cp = np.sin(pitch_rad), np.cos(pitch_rad)
        r = np.array([[0.0, -sp, cp], [-1.0, 0.0, 0.0], [0.0, -cp, -sp]])
        return cls(Pose(r, np.asarray(position_m, dtype=np.float64)), fx, fy, cx, cy, width,
                   height)


# --------------------------------------------------------------------------------------------
# pure functions
# --------------------------------------------------------------------------------------------


def transition(x: NDArray[np.float64], v_robot: tuple[float, float],
               u: tuple[float, float, float, float], dt: float) -> NDArray[np.float64]:
    """Eqs. 3.4 and 3.8.

    Parameters
    ----------
    x : (12,) state
    v_robot : (vx, vy)
        Robot velocity in its heading frame (navdata), m/s.
    u : (d_roll, d_pitch, d_yaw, d_altitude)
        Odometry increments of Eq. 3.3.
    dt : float
        Seconds.
    """
    out = x.copy()
    out[0:3] += dt * x[3:6]
    a = x[11]
    ca, sa = math.cos(a), math.sin(a)
    out[6] += (v_robot[0] * ca - v_robot[1] * sa) * dt
    out[7] += (v_robot[0] * sa + v_robot[1] * ca) * dt
    out[8] += u[3]
    out[9] += u[0]
    out[10] += u[1]
    out[11] += u[2]
    return out


def transition_jacobian(x: NDArray[np.float64], v_robot: tuple[float, float],
                        dt: float) -> NDArray[np.float64]:
    """Jacobian of :func:`transition` with respect to the state (Eq. 3.10)."""
    f = _EYE.copy()
    f[0, 3] = f[1, 4] = f[2, 5] = dt
    a = x[11]
    ca, sa = math.cos(a), math.sin(a)
    f[6, 11] = (-v_robot[0] * sa - v_robot[1] * ca) * dt
    f[7, 11] = (v_robot[0] * ca - v_robot[1] * sa) * dt
    return f


_DIAG = np.diag_indices(N_STATE)


def _process_noise_diag(x: NDArray[np.float64], roll: float, pitch: float, d_yaw: float,
                        dt: float, params: JointEkfParams) -> list[float]:
    r1, r2, r3, r4, r5, r6, r7, r8 = params.rho
    v2 = float(x[3] * x[3] + x[4] * x[4] + x[5] * x[5])
    s2 = roll * roll + pitch * pitch + d_yaw * d_yaw
    d2 = dt * dt
    a, b, c, e = d2 * (r1 * v2 + r2), d2 * (r3 * v2 + r4), d2 * (r5 * s2 + r6), d2 * (r7 * s2 + r8)
    return [a, a, a, b, b, b, c, c, c, e, e, e]


def process_noise(x: NDArray[np.float64], roll: float, pitch: float, d_yaw: float, dt: float,
                  params: JointEkfParams) -> NDArray[np.float64]:
    """Diagonal Q of Eq. 3.22 (``v`` from the state's target velocity; ``s`` from odometry)."""
    return np.diag(_process_noise_diag(x, roll, pitch, d_yaw, dt, params))


def _rotations(roll: float, pitch: float, yaw: float) -> list[list[list[float]]]:
    """``R`` and its partial derivatives by roll, pitch and yaw, as nested lists (4, 3, 3)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return [
        [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
         [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
         [-sp, cp * sr, cp * cr]],
        # d/d roll
        [[0.0, cy * sp * cr + sy * sr, -cy * sp * sr + sy * cr],
         [0.0, sy * sp * cr - cy * sr, -sy * sp * sr - cy * cr],
         [0.0, cp * cr, -cp * sr]],
        # d/d pitch
        [[-cy * sp, cy * cp * sr, cy * cp * cr],
         [-sy * sp, sy * cp * sr, sy * cp * cr],
         [-cp, -sp * sr, -sp * cr]],
        # d/d yaw
        [[-sy * cp, -sy * sp * sr - cy * cr, -sy * sp * cr + cy * sr],
         [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
         [0.0, 0.0, 0.0]]]


def measure_with_jacobian(x: NDArray[np.float64], mount: CameraMount, params: JointEkfParams
                          ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The predicted box ``(u, v, w, h)`` of Eq. 3.13 and its analytic Jacobian (4, 12).

    With ``d = p_target - p_robot``, ``q = R^T d`` (robot frame) and ``c = C q + t`` (camera
    frame, ``C, t`` the fixed cam_from_robot transform): ``dc/dp_target = C R^T``,
    ``dc/dp_robot = -C R^T`` and ``dc/dangle_k = C (dR/dangle_k)^T d``, chained with the
    derivative of the pinhole box. Written with plain floats: it runs at the camera rate.
    """
    xs = x.tolist()
    rot = _rotations(xs[9], xs[10], xs[11])  # R, dR/droll, dR/dpitch, dR/dyaw
    d0, d1, d2 = xs[0] - xs[6], xs[1] - xs[7], xs[2] - xs[8]
    # cam_Rl and cam_tl are derived in CameraMount.__post_init__, kept out of its fields
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = mount.cam_Rl  # type: ignore[attr-defined]
    t0, t1, t2 = mount.cam_tl  # type: ignore[attr-defined]
    cams = []
    for m in rot:  # C (m^T d): m^T d has components m[0][i] d0 + m[1][i] d1 + m[2][i] d2
        (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = m
        q0 = a00 * d0 + a10 * d1 + a20 * d2
        q1 = a01 * d0 + a11 * d1 + a21 * d2
        q2 = a02 * d0 + a12 * d1 + a22 * d2
        cams.append((c00 * q0 + c01 * q1 + c02 * q2, c10 * q0 + c11 * q1 + c12 * q2,
                     c20 * q0 + c21 * q1 + c22 * q2))
    X, Y, Z = cams[0][0] + t0, cams[0][1] + t1, cams[0][2] + t2
    fx, fy = mount.fx, mount.fy
    w0, h0 = params.target_width_m, params.target_height_m
    iz = 1.0 / Z
    iz2 = iz * iz
    # columns j of C R^T: C times row j of R
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rot[0]
    k0 = (c00 * r00 + c01 * r01 + c02 * r02, c10 * r00 + c11 * r01 + c12 * r02,
          c20 * r00 + c21 * r01 + c22 * r02)
    k1 = (c00 * r10 + c01 * r11 + c02 * r12, c10 * r10 + c11 * r11 + c12 * r12,
          c20 * r10 + c21 * r11 + c22 * r12)
    k2 = (c00 * r20 + c01 * r21 + c02 * r22, c10 * r20 + c11 * r21 + c12 * r22,
          c20 * r20 + c21 * r21 + c22 * r22)
    g1, g2, g3 = cams[1], cams[2], cams[3]
    ax, az = fx * iz, -fx * X * iz2  # row u: d/dc = (ax, 0, az)
    by, bz = fy * iz, -fy * Y * iz2  # row v: (0, by, bz)
    wz, hz = -fx * w0 * iz2, -fy * h0 * iz2  # rows w, h: (0, 0, wz), (0, 0, hz)
    u = (ax * k0[0] + az * k0[2], ax * k1[0] + az * k1[2], ax * k2[0] + az * k2[2])
    v = (by * k0[1] + bz * k0[2], by * k1[1] + bz * k1[2], by * k2[1] + bz * k2[2])
    w = (wz * k0[2], wz * k1[2], wz * k2[2])
    h = (hz * k0[2], hz * k1[2], hz * k2[2])
    jac = np.array([
        [*u, 0.0, 0.0, 0.0, -u[0], -u[1], -u[2],
         ax * g1[0] + az * g1[2], ax * g2[0] + az * g2[2], ax * g3[0] + az * g3[2]],
        [*v, 0.0, 0.0, 0.0, -v[0], -v[1], -v[2],
         by * g1[1] + bz * g1[2], by * g2[1] + bz * g2[2], by * g3[1] + bz * g3[2]],
        [*w, 0.0, 0.0, 0.0, -w[0], -w[1], -w[2], wz * g1[2], wz * g2[2], wz * g3[2]],
        [*h, 0.0, 0.0, 0.0, -h[0], -h[1], -h[2], hz * g1[2], hz * g2[2], hz * g3[2]]])
    z = np.array([fx * X * iz + mount.cx, fy * Y * iz + mount.cy, fx * w0 * iz, fy * h0 * iz])
    return z, jac


def measure(x: NDArray[np.float64], mount: CameraMount, params: JointEkfParams
            ) -> NDArray[np.float64]:
    """Predicted box ``(u, v, w, h)`` (centre and size, pixels) of Eq. 3.13."""
    return measure_with_jacobian(x, mount, params)[0]


def measurement_jacobian(x: NDArray[np.float64], mount: CameraMount, params: JointEkfParams
                         ) -> NDArray[np.float64]:
    """Analytic Jacobian (4, 12) of :func:`measure` (Eq. 3.17)."""
    return measure_with_jacobian(x, mount, params)[1]


def measurement_noise(box_wh: tuple[float, float], params: JointEkfParams) -> NDArray[np.float64]:
    """S of Eq. 3.20: ``lambda^2 diag(w^2, h^2, w^2, h^2)`` of the measured box."""
    w, h = box_wh
    lam2 = params.box_noise_lambda ** 2
    return np.diag([lam2 * w * w, lam2 * h * h, lam2 * w * w, lam2 * h * h])


def box_measurement(box: BoundingBox) -> NDArray[np.float64]:
    """``(u, v, w, h)`` of Eq. 3.11 from a box (centre and size)."""
    u, v = box.center
    return np.array([u, v, box.w, box.h])


def inverse_measurement(z: NDArray[np.float64], robot: NDArray[np.float64],
                        mount: CameraMount, params: JointEkfParams
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``h_inv`` of Eqs. 3.18-3.19.

    The target's world position from a box and the robot state, and its Jacobian (3, 4) with
    respect to the box. Depth from the box height: ``Z = fy h0 / h``.
    """
    u, v, _, h = z
    zc = mount.fy * params.target_height_m / h
    xc = (u - mount.cx) * zc / mount.fx
    yc = (v - mount.cy) * zc / mount.fy
    r = matrix_from_euler_zyx(robot[3], robot[4], robot[5])
    rc = mount.robot_from_camera
    p = r @ (rc.rotation @ np.array([xc, yc, zc]) + rc.translation) + robot[0:3]
    dzc_dh = -mount.fy * params.target_height_m / (h * h)
    dc_dz = np.array([[zc / mount.fx, 0.0, 0.0, (u - mount.cx) * dzc_dh / mount.fx],
                      [0.0, zc / mount.fy, 0.0, (v - mount.cy) * dzc_dh / mount.fy],
                      [0.0, 0.0, 0.0, dzc_dh]])
    return p, r @ rc.rotation @ dc_dz


def undistort_box(box: BoundingBox, intrinsics: CameraIntrinsics) -> BoundingBox:
    """The box in the ideal pinhole image of a distorted camera (edge midpoints undistorted).

    ``intrinsics`` is a :class:`algorithms.types.CameraIntrinsics`; without distortion the box
    is returned unchanged.
    """
    if not getattr(intrinsics, "distortion", ()):
        return box
    k = intrinsics
    x0, y0, x1, y1 = box.xyxy
    cu, cv = box.center
    pts = np.array([[x0, cv], [x1, cv], [cu, y0], [cu, y1]], dtype=np.float64)
    rays = k.backproject(pts, np.ones(4))
    u = k.fx * rays[:, 0] + k.cx
    v = k.fy * rays[:, 1] + k.cy
    return BoundingBox.from_xyxy(min(u[0], u[1]), min(v[2], v[3]), max(u[0], u[1]),
                                 max(v[2], v[3]))


def no_filter_estimate(box: BoundingBox, mount: CameraMount, params: JointEkfParams
                       ) -> NDArray[np.float64]:
    """Baseline 1 ("no filter"): the target in the robot frame from one box alone."""
    p, _ = inverse_measurement(box_measurement(box), np.zeros(6), mount, params)
    return p


# --------------------------------------------------------------------------------------------
# filters
# --------------------------------------------------------------------------------------------


def _initial_target_covariance(box: BoundingBox, j: NDArray[np.float64],
                               params: JointEkfParams) -> NDArray[np.float64]:
    """The target block of P0 (Eq. 3.21): ``J S0 J^T`` for position, ``eta`` for velocity."""
    out = np.zeros((6, 6))
    out[0:3, 0:3] = j @ measurement_noise((box.w, box.h), params) @ j.T
    out[3:6, 3:6] = np.eye(3) * params.eta
    return out


@dataclass
class EkfOutput:
    """The estimate after an event."""

    t_s: float
    target_robot_m: NDArray[np.float64]
    updated: bool
    reset: bool = False


@dataclass
class _Odometry:
    t_s: float
    roll: float
    pitch: float
    yaw: float
    altitude: float
    vx: float
    vy: float


def _gate_thresholds(probability: float) -> tuple[float, ...]:
    """Chi-square quantiles for 1..4 degrees of freedom (empty when gating is off)."""
    if probability <= 0:
        return ()
    from scipy.stats import chi2

    return tuple(float(chi2.ppf(probability, k)) for k in (1, 2, 3, 4))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass
class JointEkf:
    """The joint filter.

    Feed navdata with :meth:`navdata` and boxes with :meth:`box`, in time order; read
    :meth:`target_in_robot`.

    The first box initialises the filter (Eqs. 3.18, 3.21); navdata before it only sets the
    odometry reference.
    """

    mount: CameraMount
    params: JointEkfParams = field(default_factory=JointEkfParams)

    def __post_init__(self) -> None:
        self.x: NDArray[np.float64] | None = None
        self.P: NDArray[np.float64] | None = None
        self.t_s: float | None = None
        self._odo: _Odometry | None = None
        self.resets = 0
        self.rejected = 0        # boxes refused by the gate (our addition)
        self.partial = 0         # boxes used for their bearing only (our addition)
        self._rejections = 0     # consecutive
        self._last_box_t: float | None = None
        self._gates = _gate_thresholds(self.params.gate_probability)
        #: set by :class:`algorithms.localization.imm.ImmJointEkf`: keep each box's likelihood
        self.keep_likelihood = False
        self.last_log_likelihood: float | None = None

    @property
    def initialized(self) -> bool:
        """Whether a first box has been seen."""
        return self.x is not None

    def navdata(self, s: NavdataSample) -> None:
        """Predict with one odometry sample (Eqs. 3.3, 3.4).

        :class:`NavdataSample` rejects NaN and infinite values on construction, so every sample
        that reaches here is finite.
        """
        o = _Odometry(s.t_s, s.roll_rad, s.pitch_rad, s.yaw_rad, s.altitude_m, s.vx_mps,
                      s.vy_mps)
        prev = self._odo
        if prev is not None and o.t_s <= prev.t_s:
            raise ValidationError(f"navdata time goes backwards or repeats: {o.t_s} after "
                                  f"{prev.t_s}")
        self._odo = o
        if self.x is None or prev is None:
            return
        self._predict(o.t_s, (prev.vx, prev.vy),
                      (o.roll - prev.roll, o.pitch - prev.pitch, _wrap(o.yaw - prev.yaw),
                       o.altitude - prev.altitude), o.roll, o.pitch)

    def _predict(self, t_s: float, v: tuple[float, float], u: tuple[float, float, float, float],
                 roll: float, pitch: float) -> None:
        assert self.x is not None and self.P is not None and self.t_s is not None
        dt = t_s - self.t_s
        if dt < 0:
            raise ValidationError(f"event at {t_s} is older than the filter time {self.t_s}")
        if dt == 0 and not any(u):
            return
        f = transition_jacobian(self.x, v, dt)
        self.x = transition(self.x, v, u, dt)
        p = self.params
        if p.stationary_target:  # the IMM's stop model: the person stands still
            self.x[0:3] -= dt * self.x[3:6]
            self.x[3:6] = 0.0
            f[0, 3] = f[1, 4] = f[2, 5] = 0.0
            f[3, 3] = f[4, 4] = f[5, 5] = 0.0
        elif p.velocity_decay_s > 0 and self._last_box_t is not None and \
                t_s - self._last_box_t > p.velocity_decay_after_s:
            a = math.exp(-dt / p.velocity_decay_s)  # unmeasured: the target slows down
            self.x[3:6] *= a
            f[3, 3] = f[4, 4] = f[5, 5] = a
        self.P = f @ self.P @ f.T
        self.P[_DIAG] += _process_noise_diag(self.x, roll, pitch, u[2], dt, self.params)
        self.t_s = t_s

    def _robot_now(self) -> NDArray[np.float64]:
        o = self._odo
        if o is None:
            return np.zeros(6)
        return np.array([0.0, 0.0, 0.0, o.roll, o.pitch, 0.0])

    def box(self, t_s: float, box: BoundingBox | None) -> EkfOutput:
        """A camera frame at ``t_s`` with the tracker's box (``None``: predict only)."""
        if self.x is None:
            if box is None:
                return EkfOutput(t_s, np.full(3, np.nan), False)
            self._initialize(t_s, box)
            self._last_box_t = t_s
            return EkfOutput(t_s, self.target_in_robot(), True, False)
        assert self.t_s is not None  # set with the state
        if t_s > self.t_s:
            o = self._odo
            v = (o.vx, o.vy) if o else (0.0, 0.0)
            self._predict(t_s, v, (0.0, 0.0, 0.0, 0.0), o.roll if o else 0.0,
                          o.pitch if o else 0.0)
        if box is None:
            return EkfOutput(t_s, self.target_in_robot(), False)
        reset, used = self._update(box)
        if used:
            self._last_box_t = t_s
        return EkfOutput(t_s, self.target_in_robot(), used, reset)

    def _initialize(self, t_s: float, box: BoundingBox) -> None:
        p = self.params
        z = box_measurement(box)
        robot = self._robot_now()
        pt, j = inverse_measurement(z, robot, self.mount, p)
        self.x = np.zeros(N_STATE)
        self.x[0:3] = pt
        self.x[9:11] = robot[3:5]
        self.P = np.zeros((N_STATE, N_STATE))
        self.P[0:6, 0:6] = _initial_target_covariance(box, j, p)
        self.t_s = t_s

    def _rows(self, box: BoundingBox, z_pred: NDArray[np.float64]) -> list[int]:
        """Which of ``(u, v, w, h)`` this box measures (box sanity; all four when off)."""
        p, m = self.params, self.mount
        if not p.box_sanity:
            return [0, 1, 2, 3]
        x0, y0, x1, y1 = box.xyxy
        e = p.border_margin_px
        cut_x = m.width > 0 and (x0 <= e or x1 >= m.width - e)
        cut_y = m.height > 0 and (y0 <= e or y1 >= m.height - e)
        if not cut_y and z_pred[3] > 0 and box.h > 0:
            aspect = (box.w / box.h) / (z_pred[2] / z_pred[3])
            if box.h < p.partial_height_ratio * z_pred[3] and aspect > 1 + p.partial_aspect_ratio:
                self.partial += 1
                return [] if cut_x else [0]  # a partial view: the bearing only
        rows = ([] if cut_x else [0, 2]) + ([] if cut_y else [1, 3])  # (u, w), (v, h)
        if len(rows) < 4:
            self.partial += 1
        return sorted(rows)

    def _update(self, box: BoundingBox) -> tuple[bool, bool]:
        """Correct with a box; returns (reset, used)."""
        assert self.x is not None and self.P is not None
        p = self.params
        x_prior = self.x
        z_pred, h = measure_with_jacobian(x_prior, self.mount, p)
        rows = self._rows(box, z_pred)
        self.last_log_likelihood = None
        if not rows:
            return False, False
        lam2 = p.box_noise_lambda ** 2
        noise = np.array([lam2 * box.w * box.w, lam2 * box.h * box.h, lam2 * box.w * box.w,
                          lam2 * box.h * box.h])  # S of Eq. 3.20
        z = box_measurement(box)
        if len(rows) < 4:
            z, z_pred, h, noise = z[rows], z_pred[rows], h[rows], noise[rows]
        pht = self.P @ h.T
        s = h @ pht
        s[np.diag_indices(len(rows))] += noise
        s_inv = np.linalg.inv(s)
        innovation = z - z_pred
        d2 = float(innovation @ s_inv @ innovation)
        if self.keep_likelihood:  # log N(innovation; 0, S): the IMM's model likelihood
            logdet = float(np.linalg.slogdet(s)[1])
            self.last_log_likelihood = -0.5 * (d2 + logdet + len(rows) * math.log(2 * math.pi))
        if self._gates:
            if d2 > self._gates[len(rows) - 1]:
                self.rejected += 1
                self._rejections += 1
                if self._rejections > p.gate_max_rejections:
                    self._rejections = 0
                    return self._reset_from(box, x_prior), True
                return False, False
            self._rejections = 0
        k = pht @ s_inv
        x_post = x_prior + k @ innovation
        self.P -= k @ pht.T
        self.P += self.P.T
        self.P *= 0.5
        self.x = x_post
        dx = x_post - x_prior
        if math.sqrt(float(dx @ dx)) > p.reset_sigma:
            return self._reset_from(box, x_prior), True
        return False, True

    def _reset_from(self, box: BoundingBox, x_prior: NDArray[np.float64]) -> bool:
        """Step (f): keep the robot, re-place the target from this box (Eqs. 3.19, 3.21)."""
        assert self.P is not None
        p = self.params
        pt, j = inverse_measurement(box_measurement(box), x_prior[6:12], self.mount, p)
        self.x = x_prior.copy()
        self.x[0:3] = pt
        self.x[3:6] = 0.0
        self.P[0:6, :] = 0.0
        self.P[:, 0:6] = 0.0
        self.P[0:6, 0:6] = _initial_target_covariance(box, j, p)
        self.resets += 1
        return True

    def target_in_robot(self) -> NDArray[np.float64]:
        """The target's position in the robot's body frame (x forward, y left, z up)."""
        if self.x is None:
            return np.full(3, np.nan)
        r = matrix_from_euler_zyx(self.x[9], self.x[10], self.x[11])
        return r.T @ (self.x[0:3] - self.x[6:9])

    def target_velocity_in_robot(self) -> NDArray[np.float64]:
        """The target's ground velocity expressed in the robot's body axes.

        NaN before the first box.
        """
        if self.x is None:
            return np.full(3, np.nan)
        r = matrix_from_euler_zyx(self.x[9], self.x[10], self.x[11])
        return r.T @ self.x[3:6]


@dataclass
class TargetEkf:
    """Baseline 2, "sensor correction".

    An EKF of the target alone in the robot frame, constant velocity, no odometry (the robot is
    taken as still). Same S, P0 and target Q as the joint filter.
    """

    mount: CameraMount
    params: JointEkfParams = field(default_factory=JointEkfParams)

    def __post_init__(self) -> None:
        self.x: NDArray[np.float64] | None = None
        self.P: NDArray[np.float64] | None = None
        self.t_s: float | None = None
        self.resets = 0

    def _place(self, box: BoundingBox) -> NDArray:
        """State and covariance from one box (Eqs. 3.18, 3.21), robot taken at the origin.

        Returns the new state.
        """
        pt, j = inverse_measurement(box_measurement(box), np.zeros(6), self.mount, self.params)
        x = self.x = np.r_[pt, 0.0, 0.0, 0.0]
        self.P = np.zeros((6, 6))
        self.P[0:6, 0:6] = _initial_target_covariance(box, j, self.params)
        return x

    def _as_joint(self, x6: NDArray) -> NDArray:
        x = np.zeros(N_STATE)
        x[0:6] = x6
        return x

    def box(self, t_s: float, box: BoundingBox | None) -> EkfOutput:
        """A camera frame with the tracker's box (``None``: predict only)."""
        p = self.params
        if self.x is None:
            if box is None:
                return EkfOutput(t_s, np.full(3, np.nan), False)
            x = self._place(box)
            self.t_s = t_s
            return EkfOutput(t_s, x[0:3].copy(), True)
        assert self.P is not None and self.t_s is not None
        dt = t_s - self.t_s
        if dt < 0:
            raise ValidationError(f"frame at {t_s} is older than the filter time {self.t_s}")
        f = np.eye(6)
        f[0, 3] = f[1, 4] = f[2, 5] = dt
        self.x = f @ self.x
        r1, r2, r3, r4 = p.rho[:4]
        v2 = float(self.x[3:6] @ self.x[3:6])
        q = np.diag([dt * dt * (r1 * v2 + r2)] * 3 + [dt * dt * (r3 * v2 + r4)] * 3)
        self.P = f @ self.P @ f.T + q
        self.t_s = t_s
        if box is None:
            return EkfOutput(t_s, self.x[0:3].copy(), False)
        z = box_measurement(box)
        xj = self._as_joint(self.x)
        z_pred, hj = measure_with_jacobian(xj, self.mount, p)
        h = hj[:, 0:6]
        s = h @ self.P @ h.T + measurement_noise((box.w, box.h), p)
        k = np.linalg.solve(s.T, (self.P @ h.T).T).T
        prior = self.x
        self.x = prior + k @ (z - z_pred)
        self.P = (np.eye(6) - k @ h) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        reset = False
        if float(np.linalg.norm(self.x - prior)) > p.reset_sigma:
            self._place(box)
            self.resets += 1
            reset = True
        return EkfOutput(t_s, self.x[0:3].copy(), True, reset)
