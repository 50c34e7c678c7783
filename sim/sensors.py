"""Sensor models of the pursuit world: navdata, the front camera, and the box sensor.

Each sensor has its own rate, latency and noise model and draws its randomness from its own
generator (one child of the scenario's ``SeedSequence`` each).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import IMAGE_SIDE, NON_NEGATIVE, POSITIVE, UNIT, validated
from algorithms.types import BoundingBox, CameraIntrinsics, NavdataSample
from sim.errors import SceneError

__all__ = [
    "ARDRONE2_CAMERA",
    "SIM_CAMERA",
    "BoxNoiseParams",
    "BoxSensor",
    "CameraPreset",
    "DistortionWarp",
    "NavdataNoiseParams",
    "NavdataSensor",
    "check_rate",
]


def check_rate(name: str, rate_hz: float, base_hz: float) -> int:
    """Steps of ``base_hz`` per sample of ``rate_hz``; raises unless it divides exactly."""
    ratio = base_hz / rate_hz
    n = round(ratio)
    if rate_hz <= 0 or n < 1 or abs(ratio - n) > 1e-6:
        raise SceneError(f"{name}: rate {rate_hz:g} Hz must divide the {base_hz:g} Hz control "
                         f"rate (got a ratio of {ratio:.6g}); use {base_hz:g}/k Hz")
    return n


# --------------------------------------------------------------------------------------------
# navdata
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(velocity_noise_floor_mps=NON_NEGATIVE, velocity_noise_correlation_s=NON_NEGATIVE,
           velocity_bias_walk_mps_per_sqrt_s=NON_NEGATIVE, yaw_drift_rad_per_sqrt_s=NON_NEGATIVE,
           attitude_noise_rad=NON_NEGATIVE, altitude_noise_m=NON_NEGATIVE, rate_hz=POSITIVE)
class NavdataNoiseParams:
    """Noise of the AR.Drone's navdata (Parrot documents none; these are a model).

    Attributes
    ----------
    odometry_noise_level : float
        Velocity noise as a fraction of the true speed: the 0-110 % axis of the chapter's
        Experiment I (Fig. 3.7). Per axis, sigma = level * |v| + ``velocity_noise_floor_mps``.
    velocity_noise_floor_mps : float
        Noise at standstill (optical flow jitter).
    velocity_noise_correlation_s : float
        Correlation time of the velocity noise (a first-order Gauss-Markov process per axis;
        0 = white). Optical-flow velocity errors persist over many 5 ms samples, so they do not
        average out between camera frames and dead reckoning drifts.
    velocity_bias_walk_mps_per_sqrt_s : float
        Random-walk intensity of a slowly varying velocity bias.
    yaw_drift_rad_per_sqrt_s : float
        Random-walk intensity of the heading drift (magnetometer/gyro fusion).
    attitude_noise_rad : float
        White noise on roll, pitch and yaw.
    altitude_noise_m : float
        White noise on the ultrasound altitude.
    latency_s : float
        Age of the data when it arrives (tum_ardrone: 40 ms for velocity).
    rate_hz : float
        200 Hz with ``navdata_demo = 0``.
    """

    odometry_noise_level: float = 0.0
    velocity_noise_floor_mps: float = 0.01
    velocity_noise_correlation_s: float = 0.5
    velocity_bias_walk_mps_per_sqrt_s: float = 0.005
    yaw_drift_rad_per_sqrt_s: float = 0.002
    attitude_noise_rad: float = math.radians(0.1)
    altitude_noise_m: float = 0.005
    latency_s: float = 0.04
    rate_hz: float = 200.0

    def __post_init__(self) -> None:
        if self.odometry_noise_level < 0 or self.latency_s < 0:
            raise SceneError("odometry_noise_level and latency_s must be >= 0")


@dataclass(frozen=True, slots=True)
class _TruthState:
    t_s: float
    roll: float
    pitch: float
    yaw: float
    altitude: float
    v_world: tuple[float, float, float]


class NavdataSensor:
    """200 Hz navdata from the true state: latency, noise, bias and heading drift.

    Call :meth:`observe` at every control step with the true state; it returns a
    :class:`NavdataSample` when one is due (stamped with its arrival time, holding the state of
    ``latency_s`` earlier), else ``None``.
    """

    def __init__(self, params: NavdataNoiseParams, control_hz: float,
                 rng: np.random.Generator) -> None:
        self.params = params
        self.every = check_rate("navdata", params.rate_hz, control_hz)
        self.control_dt = 1.0 / control_hz
        self.rng = rng
        self._k = 0
        self._buf: deque[_TruthState] = deque()
        self._bias = [0.0, 0.0]
        self._yaw_drift = 0.0
        self._last_t: float | None = None
        self._normals: list[float] = []
        self._ni = 0
        self._vel_noise = [0.0, 0.0, 0.0]

    def _draw(self, n: int) -> list[float]:
        """N standard normals, drawn from the generator in blocks (same stream, fewer calls)."""
        if self._ni + n > len(self._normals):
            self._normals = self._normals[self._ni:] + self.rng.standard_normal(4096).tolist()
            self._ni = 0
        out = self._normals[self._ni:self._ni + n]
        self._ni += n
        return out

    def observe(self, t_s: float, roll: float, pitch: float, yaw: float, altitude_m: float,
                v_world: tuple[float, float, float] | NDArray[np.float64]
                ) -> NavdataSample | None:
        """Feed the true state at ``t_s``; returns the sample arriving now, if any."""
        p = self.params
        self._buf.append(_TruthState(t_s, roll, pitch, yaw, altitude_m,
                                     (float(v_world[0]), float(v_world[1]), float(v_world[2]))))
        dt = 0.0 if self._last_t is None else t_s - self._last_t
        self._last_t = t_s
        if dt > 0:
            sq = math.sqrt(dt)
            z = self._draw(3)
            self._bias[0] += p.velocity_bias_walk_mps_per_sqrt_s * sq * z[0]
            self._bias[1] += p.velocity_bias_walk_mps_per_sqrt_s * sq * z[1]
            self._yaw_drift += p.yaw_drift_rad_per_sqrt_s * sq * z[2]
        while len(self._buf) > 1 and self._buf[1].t_s <= t_s - p.latency_s + 1e-9:
            self._buf.popleft()
        self._k += 1
        if (self._k - 1) % self.every:
            return None
        s = self._buf[0]
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        vx = c * s.v_world[0] + sn * s.v_world[1]
        vy = -sn * s.v_world[0] + c * s.v_world[1]
        vz = s.v_world[2]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        sigma = p.odometry_noise_level * speed + p.velocity_noise_floor_mps
        n = self._draw(7)
        tau = p.velocity_noise_correlation_s
        if tau > 0:  # unit-variance Gauss-Markov noise sampled at the navdata rate
            a = math.exp(-self.every * self.control_dt / tau)
            b = math.sqrt(1.0 - a * a)
            self._vel_noise = [a * e + b * z for e, z in zip(self._vel_noise, n[4:7])]
            n = n[:4] + self._vel_noise
        yaw_m = s.yaw + self._yaw_drift + p.attitude_noise_rad * n[2]
        yaw_m = (yaw_m + math.pi) % (2 * math.pi) - math.pi
        return NavdataSample(
            t_s, s.roll + p.attitude_noise_rad * n[0], s.pitch + p.attitude_noise_rad * n[1],
            yaw_m, max(0.0, s.altitude + p.altitude_noise_m * n[3]),
            vx + self._bias[0] + sigma * n[4], vy + self._bias[1] + sigma * n[5],
            vz + sigma * n[6])


# --------------------------------------------------------------------------------------------
# camera
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(width=IMAGE_SIDE, height=IMAGE_SIDE, fx=POSITIVE, fy=POSITIVE, fps=POSITIVE)
class CameraPreset:
    """A front camera: image size, intrinsics, distortion and frame rate."""

    name: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    fps: float
    distortion: tuple[float, ...] = ()

    @classmethod
    def presets(cls) -> dict[str, CameraPreset]:
        """The named cameras a configuration may give by name.

        ``sim`` (:data:`SIM_CAMERA`) and ``ardrone2`` (:data:`ARDRONE2_CAMERA`).
        """
        return {"sim": SIM_CAMERA, "ardrone2": ARDRONE2_CAMERA}

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """Intrinsics of the delivered image (with distortion)."""
        return CameraIntrinsics(self.width, self.height, self.fx, self.fy, self.cx, self.cy,
                                self.distortion)

    def scaled(self, width: int, height: int) -> CameraPreset:
        """The same optics at another image size (e.g. a small observation)."""
        sx, sy = width / self.width, height / self.height
        return CameraPreset(name=f"{self.name}@{width}x{height}", width=width, height=height,
                            fx=self.fx * sx, fy=self.fy * sy, cx=(self.cx + 0.5) * sx - 0.5,
                            cy=(self.cy + 0.5) * sy - 0.5, fps=self.fps,
                            distortion=self.distortion)


#: The dissertation's simulation camera (3.3): 640x480, f = 550 px (HFOV 60 deg), 20 fps.
SIM_CAMERA = CameraPreset(name="dissertation-sim", width=640, height=480, fx=550.0, fy=550.0,
                          cx=319.5, cy=239.5, fps=20.0)

#: AR.Drone 2 front camera as the driver streams it: 640x360, ardrone_autonomy's calibration
#: (fx 569.9, fy 568.0, cx 331.4, cy 135.9, plumb-bob k1 -0.527, k2 0.274, p1 0.0211,
#: p2 -0.0064). The thesis measured about 18 fps; 200/11 = 18.18 fps divides the 200 Hz loop.
ARDRONE2_CAMERA = CameraPreset(name="ardrone2-front", width=640, height=360, fx=569.9, fy=568.0,
                               cx=331.4, cy=135.9, fps=200.0 / 11.0,
                               distortion=(-0.527, 0.274, 0.0211, -0.0064))


class DistortionWarp:
    """Maps a centred square-pixel pinhole render onto a camera preset (intrinsics, distortion).

    For each output pixel the undistorted ray is found (OpenCV's iterative undistortion) and
    sampled from a pinhole render of focal ``fy`` whose size covers every such ray.
    """

    def __init__(self, preset: CameraPreset, max_source_scale: float = 2.0) -> None:
        self.preset = preset
        u, v = np.meshgrid(np.arange(preset.width, dtype=np.float64),
                           np.arange(preset.height, dtype=np.float64))
        pts = np.stack([u.ravel(), v.ravel()], 1)[:, None, :]
        k = preset.intrinsics.K
        d = np.array(preset.distortion) if preset.distortion else None
        norm = cv2.undistortPoints(pts, k, d, R=np.eye(3), P=np.eye(3), criteria=(
            cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)
        ).reshape(preset.height, preset.width, 2)
        f = preset.fy
        half_w = float(np.max(np.abs(norm[..., 0]))) * f + 1.0
        half_h = float(np.max(np.abs(norm[..., 1]))) * f + 1.0
        half_w = min(half_w, max_source_scale * preset.width / 2)
        half_h = min(half_h, max_source_scale * preset.height / 2)
        self.source_width = int(math.ceil(2 * half_w))
        self.source_height = int(math.ceil(2 * half_h))
        self.source_fovy_deg = math.degrees(2 * math.atan(0.5 * self.source_height / f))
        scx, scy = (self.source_width - 1) / 2, (self.source_height - 1) / 2
        self.map_x = (norm[..., 0] * f + scx).astype(np.float32)
        self.map_y = (norm[..., 1] * f + scy).astype(np.float32)
        self.identity = (not preset.distortion and abs(preset.fx - preset.fy) < 1e-9
                         and abs(preset.cx - (preset.width - 1) / 2) < 1e-9
                         and abs(preset.cy - (preset.height - 1) / 2) < 1e-9)
        if self.identity:
            self.source_width, self.source_height = preset.width, preset.height

    def rgb(self, src: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """Warp a colour render (bilinear)."""
        if self.identity:
            return src
        return cv2.remap(src, self.map_x, self.map_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT)

    def nearest(self, src: NDArray) -> NDArray:
        """Warp a label or depth image (nearest neighbour)."""
        if self.identity:
            return src
        out = cv2.remap(src.astype(np.float32) if src.dtype == np.int32 else src, self.map_x,
                        self.map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
        return out.astype(src.dtype)


# --------------------------------------------------------------------------------------------
# box sensor
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(box_noise_lambda=NON_NEGATIVE, min_visible_fraction=UNIT,
           min_box_px=NON_NEGATIVE)
class BoxNoiseParams:
    """The box sensor of the dissertation's simulation (3.3).

    Attributes
    ----------
    box_noise_lambda : float
        Noise of box centre and size as a fraction of the box size: the lambda of Eq. 3.20
        (0.1 in the dissertation's simulation).
    min_visible_fraction : float
        Below this visible fraction the sensor reports no box (occlusion dropout).
    min_box_px : float
        Boxes smaller than this (height) are not detected.
    """

    box_noise_lambda: float = 0.1
    min_visible_fraction: float = 0.4
    min_box_px: float = 6.0


class BoxSensor:
    """The truth box plus noise proportional to its size, with dropouts (no rendering)."""

    def __init__(self, params: BoxNoiseParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng

    def measure(self, truth_box: BoundingBox | None, visible_fraction: float,
                width: int, height: int) -> BoundingBox | None:
        """A noisy box, or ``None`` when the target is hidden, too small or out of view."""
        p = self.params
        if truth_box is None or visible_fraction < p.min_visible_fraction or \
                truth_box.h < p.min_box_px:
            return None
        cu, cv = truth_box.center
        if not (0 <= cu < width and 0 <= cv < height):
            return None
        n = self.rng.normal(0, p.box_noise_lambda, 4)
        w = max(1.0, truth_box.w * (1 + n[2]))
        h = max(1.0, truth_box.h * (1 + n[3]))
        cu += n[0] * truth_box.w
        cv += n[1] * truth_box.h
        return BoundingBox(cu - w / 2, cv - h / 2, w, h)
