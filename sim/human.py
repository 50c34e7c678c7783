"""A walking person: articulated body, clothing colours, gait, and the paths it walks.

The person is kinematic: a mocap root (feet on the ground, facing +x of its own frame) carries a
pelvis, torso, head, arms and legs with hinge joints at shoulders, elbows, hips and knees. At each
control step :class:`Walker` moves the root along a :class:`WalkPath` and sets the joint angles
from a gait phase that advances with walking speed. Limb bodies have gravity compensation and
no contacts, so between steps they stay where they were put.

The target's reference point (the "centre of the target" of the dissertation's Eq. 3.14) is the
centre of its bounding cylinder: ``feet + (0, 0, height / 2)``; ``height_m`` and ``width_m`` are
the ``h0`` and ``w0`` of Eq. 3.13.
"""

from __future__ import annotations

import bisect
import enum
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import POSITIVE, Interval, validated
from sim.errors import SceneError
from sim.scene import SceneBuilder

__all__ = ["PERSON_JOINTS", "Clothing", "PathKind", "PersonParams", "WalkPath", "Walker",
           "add_person", "make_path"]

PERSON_JOINTS = ("hip_l", "hip_r", "knee_l", "knee_r", "shoulder_l", "shoulder_r", "elbow_l",
                 "elbow_r")


@dataclass(frozen=True, kw_only=True)
class Clothing:
    """Colours (RGB in [0, 1]) of a person's clothing and skin."""

    shirt: tuple[float, float, float] = (0.85, 0.12, 0.10)
    trousers: tuple[float, float, float] = (0.10, 0.18, 0.45)
    skin: tuple[float, float, float] = (0.85, 0.65, 0.52)
    hair: tuple[float, float, float] = (0.15, 0.10, 0.06)
    shoes: tuple[float, float, float] = (0.08, 0.08, 0.08)


@dataclass(frozen=True, kw_only=True)
@validated(height_m=Interval(0.3, 2.5), width_m=POSITIVE, stride_m=POSITIVE,
           hip_amplitude_rad=Interval(0.0, 1.5), knee_amplitude_rad=Interval(0.0, 2.5),
           shoulder_amplitude_rad=Interval(0.0, 3.0))
class PersonParams:
    """Body dimensions and gait.

    Attributes
    ----------
    height_m : float
        Standing height, the ``h0`` of Eq. 3.13.
    width_m : float
        Shoulder width including the arms, the ``w0`` of Eq. 3.13.
    stride_m : float
        Distance covered in one gait cycle (two steps) at normal speed.
    hip_amplitude_rad, knee_amplitude_rad, shoulder_amplitude_rad : float
        Swing amplitudes at 1.4 m/s, scaled with speed.
    clothing : Clothing
    """

    height_m: float = 1.75
    width_m: float = 0.50
    stride_m: float = 1.4
    hip_amplitude_rad: float = 0.42
    knee_amplitude_rad: float = 0.9
    shoulder_amplitude_rad: float = 0.45
    clothing: Clothing = field(default_factory=Clothing)


def add_person(b: SceneBuilder, params: PersonParams, *, name: str, label: str,
               pos: ArrayLike = (0.0, 0.0, 0.0), group: int = 0) -> None:
    """Add a person named ``name`` (mocap root ``name``) whose geoms carry ``label``.

    ``group`` is the geom group of all its geoms (the pursuit world puts the target alone in
    group 2, so it can be rendered without occluders).
    """
    s = params.height_m / 1.75  # proportions of a 1.75 m adult
    c = params.clothing
    nc = dict(contype=0, conaffinity=0, group=group)

    def rgba(rgb: tuple[float, float, float]) -> list[float]:
        return [*rgb, 1.0]

    root = b.add_body(b.world, name=name, mocap=True, pos=list(pos))
    hip_h = 0.92 * s
    pelvis = b.add_body(root, name=f"{name}_pelvis", pos=[0, 0, hip_h], gravcomp=1.0)
    b.add_geom(pelvis, name=f"{name}_pelvis_g", label=label, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
               size=[0.11 * s, 0.17 * s, 0.09 * s], rgba=rgba(c.trousers), **nc)
    b.add_geom(pelvis, name=f"{name}_torso_g", label=label, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
               pos=[0, 0, 0.30 * s], size=[0.12 * s, 0.19 * s, 0.27 * s], rgba=rgba(c.shirt),
               **nc)
    b.add_geom(pelvis, name=f"{name}_neck_g", label=label, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
               pos=[0, 0, 0.60 * s], size=[0.045 * s, 0.04 * s], rgba=rgba(c.skin), **nc)
    b.add_geom(pelvis, name=f"{name}_head_g", label=label, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
               pos=[0.01 * s, 0, 0.73 * s], size=[0.095 * s, 0.08 * s, 0.11 * s],
               rgba=rgba(c.skin), **nc)
    b.add_geom(pelvis, name=f"{name}_hair_g", label=label, type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
               pos=[-0.015 * s, 0, 0.78 * s], size=[0.09 * s, 0.083 * s, 0.07 * s],
               rgba=rgba(c.hair), **nc)
    half_w = 0.5 * params.width_m
    for side, sy in (("l", 1.0), ("r", -1.0)):
        # arms: shoulder at the torso's top corner, hanging down
        upper = b.add_body(pelvis, name=f"{name}_uarm_{side}",
                           pos=[0, sy * (half_w - 0.045 * s), 0.50 * s], gravcomp=1.0)
        upper.add_joint(name=f"{name}_shoulder_{side}", type=mujoco.mjtJoint.mjJNT_HINGE,
                        axis=[0, 1, 0], damping=0.0)
        b.add_geom(upper, name=f"{name}_uarm_{side}_g", label=label,
                   type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -0.28 * s],
                   size=[0.045 * s], rgba=rgba(c.shirt), **nc)
        lower = b.add_body(upper, name=f"{name}_larm_{side}", pos=[0, 0, -0.29 * s],
                           gravcomp=1.0)
        lower.add_joint(name=f"{name}_elbow_{side}", type=mujoco.mjtJoint.mjJNT_HINGE,
                        axis=[0, 1, 0])
        b.add_geom(lower, name=f"{name}_larm_{side}_g", label=label,
                   type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -0.25 * s],
                   size=[0.037 * s], rgba=rgba(c.skin), **nc)
        # legs
        thigh = b.add_body(pelvis, name=f"{name}_thigh_{side}", pos=[0, sy * 0.09 * s, 0],
                           gravcomp=1.0)
        thigh.add_joint(name=f"{name}_hip_{side}", type=mujoco.mjtJoint.mjJNT_HINGE,
                        axis=[0, 1, 0])
        b.add_geom(thigh, name=f"{name}_thigh_{side}_g", label=label,
                   type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -0.42 * s],
                   size=[0.07 * s], rgba=rgba(c.trousers), **nc)
        shin = b.add_body(thigh, name=f"{name}_shin_{side}", pos=[0, 0, -0.44 * s],
                          gravcomp=1.0)
        shin.add_joint(name=f"{name}_knee_{side}", type=mujoco.mjtJoint.mjJNT_HINGE,
                       axis=[0, 1, 0])
        b.add_geom(shin, name=f"{name}_shin_{side}_g", label=label,
                   type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -0.40 * s],
                   size=[0.055 * s], rgba=rgba(c.trousers), **nc)
        b.add_geom(shin, name=f"{name}_foot_{side}_g", label=label,
                   type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0.05 * s, 0, -0.45 * s],
                   size=[0.12 * s, 0.05 * s, 0.035 * s], rgba=rgba(c.shoes), **nc)


# --------------------------------------------------------------------------------------------
# paths
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class WalkPath:
    """A piecewise-linear walk through waypoints with a speed per leg and pauses.

    Attributes
    ----------
    waypoints_m : (N, 2) float ndarray
        Ground positions (world x, y).
    speeds_mps : (N - 1,) float ndarray
        Walking speed on each leg (0 .. 2 m/s).
    pauses_s : (N,) float ndarray
        Time standing still at each waypoint before leaving it.
    """

    waypoints_m: NDArray[np.float64]
    speeds_mps: NDArray[np.float64]
    pauses_s: NDArray[np.float64]

    def __post_init__(self) -> None:
        w = np.asarray(self.waypoints_m, dtype=np.float64)
        n = w.shape[0]
        if w.ndim != 2 or w.shape[1] != 2 or n < 2:
            raise SceneError(f"waypoints_m: expected (N >= 2, 2), got {w.shape}")
        sp = np.asarray(self.speeds_mps, dtype=np.float64)
        if sp.shape != (n - 1,) or np.any(sp <= 0) or np.any(sp > 2.5):
            raise SceneError(f"speeds_mps: expected {n - 1} speeds in (0, 2.5] m/s, got {sp}")
        pa = np.asarray(self.pauses_s, dtype=np.float64)
        if pa.shape != (n,) or np.any(pa < 0):
            raise SceneError(f"pauses_s: expected {n} non-negative pauses, got {pa}")
        seg = np.linalg.norm(np.diff(w, axis=0), axis=1)
        # event times: arrive[i] at waypoint i, leave[i] = arrive[i] + pause[i]
        arrive = np.zeros(n)
        leave = np.zeros(n)
        leave[0] = pa[0]
        for i in range(1, n):
            arrive[i] = leave[i - 1] + seg[i - 1] / sp[i - 1]
            leave[i] = arrive[i] + pa[i]
        object.__setattr__(self, "waypoints_m", w)
        object.__setattr__(self, "speeds_mps", sp)
        object.__setattr__(self, "pauses_s", pa)
        object.__setattr__(self, "_arrive", arrive)
        object.__setattr__(self, "_leave", leave)
        # plain-float copies for the 200 Hz queries
        unit = np.diff(w, axis=0) / np.maximum(seg, 1e-12)[:, None]
        object.__setattr__(self, "_fast", (w.tolist(), arrive.tolist(), leave.tolist(),
                                           (unit * sp[:, None]).tolist()))

    @property
    def duration_s(self) -> float:
        """Time at which the last waypoint is reached (the walker stands there afterwards)."""
        return float(self._arrive[-1])  # type: ignore[attr-defined]

    def state(self, t_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Ground position and velocity (world x, y) at time ``t_s``."""
        (x, y), (vx, vy) = self.state_fast(t_s)
        return np.array([x, y]), np.array([vx, vy])

    def state_fast(self, t_s: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """:meth:`state` as plain floats."""
        w, arrive, leave, vel = self._fast  # type: ignore[attr-defined]
        i = bisect.bisect_right(leave, t_s) - 1
        if i < 0:
            return (w[0][0], w[0][1]), (0.0, 0.0)
        if i >= len(w) - 1:
            return (w[-1][0], w[-1][1]), (0.0, 0.0)
        if t_s >= arrive[i + 1]:  # pausing at waypoint i + 1
            return (w[i + 1][0], w[i + 1][1]), (0.0, 0.0)
        vx, vy = vel[i]
        dt = t_s - leave[i]
        return (w[i][0] + vx * dt, w[i][1] + vy * dt), (vx, vy)


class PathKind(enum.StrEnum):
    """How the target walks (:func:`make_path`)."""

    STRAIGHT = "straight"
    ZIGZAG = "zigzag"
    RANDOM = "random"
    STOP_AND_GO = "stop_and_go"
    LOOP = "loop"


def make_path(kind: PathKind, rng: np.random.Generator, *, start_m: ArrayLike = (0.0, 0.0),
              heading_rad: float = 0.0, length_m: float = 40.0, speed_mps: float = 1.2,
              speed_jitter: float = 0.15, zigzag_amplitude_m: float = 2.0,
              zigzag_period_m: float = 8.0, area_half_size_m: float = 8.0,
              stop_every_m: float = 6.0, stop_s: float = 2.0) -> WalkPath:
    """Build a path of a named kind; random choices (jitter, waypoints) come from ``rng``."""
    start = np.asarray(start_m, dtype=np.float64)
    fwd = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    left = np.array([-fwd[1], fwd[0]])

    def speeds(n: int) -> NDArray[np.float64]:
        return np.clip(speed_mps * (1 + speed_jitter * rng.uniform(-1, 1, n)), 0.05, 2.0)

    if kind == "straight":
        pts = np.stack([start, start + fwd * length_m])
        return WalkPath(pts, speeds(1), np.zeros(2))
    if kind == "zigzag":
        n = max(2, int(length_m / (zigzag_period_m / 2)))
        pts = [start + fwd * (i * zigzag_period_m / 2) + left * (zigzag_amplitude_m if i % 2
                                                                  else 0.0) for i in range(n + 1)]
        return WalkPath(np.stack(pts), speeds(n), np.zeros(n + 1))
    if kind == "stop_and_go":
        n = max(2, int(length_m / stop_every_m))
        pts = np.stack([start + fwd * (i * stop_every_m) for i in range(n + 1)])
        pauses = np.where(np.arange(n + 1) % 2 == 1, stop_s, 0.0)
        return WalkPath(pts, speeds(n), pauses)
    if kind == "random":
        pts = [start]
        total = 0.0
        while total < length_m:
            nxt = start + rng.uniform(-area_half_size_m, area_half_size_m, 2)
            if np.linalg.norm(nxt - pts[-1]) < 1.5:
                continue
            total += float(np.linalg.norm(nxt - pts[-1]))
            pts.append(nxt)
        n = len(pts) - 1
        return WalkPath(np.stack(pts), speeds(n), np.zeros(n + 1))
    if kind == "loop":
        r = area_half_size_m / 2
        k = 12
        ang = heading_rad - math.pi / 2 + np.linspace(0, 2 * math.pi, k + 1)
        centre = start + left * r
        pts = np.stack([centre + r * np.array([math.cos(a), math.sin(a)]) for a in ang])
        return WalkPath(pts, speeds(k), np.zeros(k + 1))
    raise SceneError(f"path kind: expected one of straight, zigzag, random, stop_and_go, loop; "
                     f"got {kind!r}")


class Walker:
    """Moves a person along a path and animates the gait.

    Parameters
    ----------
    scene : Scene
    name : str
        The person's root body.
    path : WalkPath
    params : PersonParams
    """

    def __init__(self, scene: object, name: str, path: WalkPath, params: PersonParams,
                 turn_rate_rad_s: float = 4.0) -> None:
        self.scene, self.name, self.path, self.params = scene, name, path, params
        m = scene.model  # type: ignore[attr-defined]
        self._root = scene.body_id(name)  # type: ignore[attr-defined]
        self._mocap = int(m.body_mocapid[self._root])
        self._qadr, self._vadr = {}, {}
        for j in PERSON_JOINTS:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_{j}")
            if jid < 0:
                raise SceneError(f"person {name!r} has no joint {j}")
            self._qadr[j] = int(m.jnt_qposadr[jid])
            self._vadr[j] = int(m.jnt_dofadr[jid])
        self.phase = 0.0
        d = path.waypoints_m[1] - path.waypoints_m[0]
        self.heading = math.atan2(d[1], d[0])
        self.turn_rate = turn_rate_rad_s
        self._last_t: float | None = None

    def update(self, t_s: float) -> None:
        """Place the person for time ``t_s`` (call before stepping or rendering)."""
        dt = 0.0 if self._last_t is None else max(0.0, t_s - self._last_t)
        self._last_t = t_s
        pos, vel = self.path.state(t_s)
        speed = float(np.linalg.norm(vel))
        if speed > 1e-6:
            want = math.atan2(vel[1], vel[0])
            err = (want - self.heading + math.pi) % (2 * math.pi) - math.pi
            step = self.turn_rate * dt
            self.heading += max(-step, min(step, err)) if dt > 0 else err
        self.phase = (self.phase + 2 * math.pi * speed / self.params.stride_m * dt) % (2 * math.pi)
        d = self.scene.data  # type: ignore[attr-defined]
        d.mocap_pos[self._mocap] = [pos[0], pos[1], 0.0]
        d.mocap_quat[self._mocap] = [math.cos(self.heading / 2), 0, 0, math.sin(self.heading / 2)]
        a = min(1.0, speed / 1.4)
        p = self.params
        s = math.sin(self.phase)
        hip = p.hip_amplitude_rad * a * s
        # knee flexes during each leg's swing (positive hinge about +y bends the shin back)
        knee_l = p.knee_amplitude_rad * a * max(0.0, math.sin(self.phase + 0.6)) ** 2
        knee_r = p.knee_amplitude_rad * a * max(0.0, math.sin(self.phase + 0.6 + math.pi)) ** 2
        sh = p.shoulder_amplitude_rad * a * s
        # hinge about +y: positive swings the limb backwards (foot moves -x)
        angles = {"hip_l": -hip, "hip_r": hip, "knee_l": knee_l, "knee_r": knee_r,
                  "shoulder_l": sh, "shoulder_r": -sh, "elbow_l": -0.25 - 0.2 * a,
                  "elbow_r": -0.25 - 0.2 * a}
        for j, q in angles.items():
            d.qpos[self._qadr[j]] = q
            d.qvel[self._vadr[j]] = 0.0

