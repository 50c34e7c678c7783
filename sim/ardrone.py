"""A quadcopter that behaves like a Parrot AR.Drone as its firmware presents it.

The vehicle is a MuJoCo free body of 0.42 kg (indoor hull; inertia from its geometry) actuated by
a wrench at its centre of mass. A Python inner loop, :class:`ArDroneFirmware`, emulates the
firmware: it takes the AR.Drone's four normalised commands and closes attitude, yaw-rate and
vertical-speed loops, so that the closed-loop response matches the published identification of
the AR.Drone (tum_ardrone's model, Engel, Sturm & Cremers 2012): tilt and yaw-rate time
constants about 0.1 s, vertical speed about 0.7 s, horizontal velocity lagging by about 1.7 s and
settling near 17.8 sin(tilt) m/s. The horizontal lag comes from a linear aerodynamic drag
``-m c_drag v`` (switchable, :class:`ArDroneEffects`): with thrust holding altitude the
horizontal force is ``m g tan(tilt)``, so ``v -> g tan(tilt) / c_drag`` with time constant
``1 / c_drag`` (16.9 tan(tilt) m/s, 1.72 s for ``c_drag = 0.58``).

Commands (ardrone_autonomy's ``cmd_vel``): ``(roll, pitch, yaw_rate, vz)`` in [-1, 1] with roll
left +, pitch forward +, yaw rate left +, vertical speed up +; all zeros is the firmware's hover
(velocity hold). Angles follow the right-handed body frame x forward, y left, z up: positive
pitch is nose down (moves forward), positive roll is right side down (moves right), so a "roll
left" command asks for a negative roll angle, and in the dissertation's Eq. 3.5 ``vx = C1 pitch``
while ``vy = -C2 roll`` in this sign convention.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import NON_NEGATIVE, POSITIVE, Interval, validated
from sim.errors import SceneError
from sim.scene import SceneBuilder

__all__ = [
    "ArDroneCommand",
    "ArDroneEffects",
    "ArDroneFirmware",
    "ArDroneParams",
    "FirmwareState",
    "add_ardrone",
]


@dataclass(frozen=True, kw_only=True)
class ArDroneEffects:
    """Switches for each modelled effect (in the manner of gym-pybullet-drones' ``Physics``)."""

    drag: bool = True
    hover_velocity_hold: bool = True


@dataclass(frozen=True, kw_only=True)
@validated(mass_kg=POSITIVE, control_vz_max_mps=POSITIVE, control_yaw_rad_s=POSITIVE,
           tau_tilt_s=POSITIVE, tau_yaw_rate_s=POSITIVE, tau_vz_s=POSITIVE,
           drag_per_s=NON_NEGATIVE, rate_gain_per_s=POSITIVE,
           hover_velocity_gain_rad_per_mps=NON_NEGATIVE,
           max_tilt_rad=Interval(0.0, 1.5, low_open=True), hull_half_size_m=POSITIVE,
           camera_pitch_rad=Interval(-0.5, 1.5))
class ArDroneParams:
    """Vehicle and firmware parameters.

    Attributes
    ----------
    mass_kg : float
        0.42 kg with the indoor hull (pursuit-notes, section 1).
    euler_angle_max_rad : float
        ``control:euler_angle_max``: 12 deg indoor (SDK default), 20 deg outdoor; capped at 30 deg.
    control_vz_max_mps : float
        ``control:control_vz_max``: 0.7 m/s indoor, 1.0 m/s outdoor.
    control_yaw_rad_s : float
        ``control:control_yaw``: 100 deg/s indoor, 200 deg/s outdoor.
    tau_tilt_s, tau_yaw_rate_s, tau_vz_s : float
        Closed-loop time constants (tum_ardrone: c3 = c5 = 10 1/s, c7 = 1.4 1/s).
    drag_per_s : float
        Linear horizontal drag per unit mass, ``c1 = 0.58 1/s`` of tum_ardrone (tau 1.72 s).
    rate_gain_per_s : float
        Gain of the inner body-rate loop of the attitude controller.
    hover_velocity_gain_rad_per_mps : float
        Tilt per m/s of horizontal velocity the hover mode uses to brake.
    max_tilt_rad : float
        Absolute tilt limit of the firmware (30 deg cap of ``euler_angle_max``).
    hull_half_size_m : (float, float, float)
        Half extents of the hull (57 cm across with the indoor hull).
    camera_pos_m : (float, float, float)
        Front camera position in the body frame (tum_simulator: 0.21, 0, 0.01).
    camera_pitch_rad : float
        Front camera tilted down from the body's x axis (0: the AR.Drone's forward camera; a
        gimballed camera looking down at the ground from 10-40 m, as in UAV123, is tilted
        30-60 deg). Not an AR.Drone setting: the aerial scenarios' camera.
    physics_hz : float
        MuJoCo step rate; the control (and navdata) rate divides it.
    control_hz : float
        Firmware loop and navdata rate (200 Hz).
    """

    mass_kg: float = 0.42
    euler_angle_max_rad: float = math.radians(12.0)
    control_vz_max_mps: float = 0.7
    control_yaw_rad_s: float = math.radians(100.0)
    tau_tilt_s: float = 0.1
    tau_yaw_rate_s: float = 0.1
    tau_vz_s: float = 0.7
    drag_per_s: float = 0.58
    rate_gain_per_s: float = 40.0
    hover_velocity_gain_rad_per_mps: float = 0.12
    max_tilt_rad: float = math.radians(30.0)
    hull_half_size_m: tuple[float, float, float] = (0.26, 0.26, 0.05)
    camera_pos_m: tuple[float, float, float] = (0.21, 0.0, 0.01)
    camera_pitch_rad: float = 0.0
    physics_hz: float = 200.0
    control_hz: float = 200.0
    effects: ArDroneEffects = field(default_factory=ArDroneEffects)

    def __post_init__(self) -> None:
        if not 0 < self.euler_angle_max_rad <= math.radians(30.0) + 1e-12:
            raise SceneError("euler_angle_max_rad: expected (0, 30 deg], the firmware's cap, "
                             f"got {math.degrees(self.euler_angle_max_rad):.3g} deg")
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise SceneError(f"control_hz {self.control_hz} must divide physics_hz "
                             f"{self.physics_hz}")

    @classmethod
    def outdoor(cls, **kwargs: object) -> ArDroneParams:
        """The SDK's outdoor defaults: 20 deg, 1.0 m/s, 200 deg/s."""
        base = dict(euler_angle_max_rad=math.radians(20.0), control_vz_max_mps=1.0,
                    control_yaw_rad_s=math.radians(200.0))
        base.update(kwargs)
        return cls(**base)  # type: ignore[arg-type]

    @classmethod
    def presets(cls) -> dict[str, ArDroneParams]:
        """The named limits a configuration may give by name.

        The SDK's ``indoor`` (the defaults) and ``outdoor`` (:meth:`outdoor`) settings.
        """
        return {"indoor": cls(), "outdoor": cls.outdoor()}

    @property
    def steps_per_control(self) -> int:
        """Physics steps per firmware step."""
        return round(self.physics_hz / self.control_hz)


@dataclass(frozen=True, slots=True)
class ArDroneCommand:
    """Normalised AR.Drone command, each in [-1, 1] (see the module docstring)."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw_rate: float = 0.0
    vz: float = 0.0

    @classmethod
    def from_array(cls, a: ArrayLike) -> ArDroneCommand:
        """From ``(roll, pitch, yaw_rate, vz)``; values are clipped to [-1, 1], NaN rejected."""
        v = np.asarray(a, dtype=np.float64).ravel()
        if v.shape != (4,) or not np.all(np.isfinite(v)):
            raise SceneError(f"command: expected 4 finite numbers (roll, pitch, yaw_rate, vz), "
                             f"got {a!r}")
        v = np.clip(v, -1.0, 1.0)
        return cls(float(v[0]), float(v[1]), float(v[2]), float(v[3]))

    def as_array(self) -> NDArray[np.float64]:
        """``(roll, pitch, yaw_rate, vz)``."""
        return np.array([self.roll, self.pitch, self.yaw_rate, self.vz])

    @property
    def is_hover(self) -> bool:
        """All zeros: the firmware's hover mode."""
        return self.roll == 0 and self.pitch == 0 and self.yaw_rate == 0 and self.vz == 0

    def flown(self) -> ArDroneCommand:
        """The same command with the hover switch avoided: all zeros become a 1e-6 climb.

        For controllers that mean "zero tilt, zero rates" and not the firmware's hover mode
        (which brakes with its own velocity hold).
        """
        return ArDroneCommand(0.0, 0.0, 0.0, 1e-6) if self.is_hover else self


def add_ardrone(b: SceneBuilder, params: ArDroneParams, *, name: str = "ardrone",
                pos: ArrayLike = (0.0, 0.0, 1.0), yaw_rad: float = 0.0,
                label: str = "drone") -> None:
    """Add the AR.Drone body, its visual hull, rotors, front camera ``<name>_front`` and actuators.

    The body carries the site ``<name>_com`` (actuation) and ``<name>_imu``. Its mass is spread over
    its geoms so that the inertia follows from the geometry and the total is ``mass_kg``.
    """
    hx, hy, hz = params.hull_half_size_m
    body = b.add_body(b.world, name=name, pos=list(pos),
                      quat=[math.cos(yaw_rad / 2), 0, 0, math.sin(yaw_rad / 2)])
    body.add_freejoint(name=f"{name}_free")
    m = params.mass_kg
    nc = dict(contype=0, conaffinity=0)  # visual geoms; the invisible hull collides
    core_mass, rotor_mass = 0.6 * m - 3e-3, 0.1 * m  # + 3 g of frame and hull
    b.add_geom(body, name=f"{name}_core", label=label, type=mujoco.mjtGeom.mjGEOM_BOX,
               size=[0.09, 0.05, 0.035], mass=core_mass, rgba=[0.95, 0.95, 0.95, 1], **nc)
    b.add_geom(body, name=f"{name}_cross_a", label=label, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
               fromto=[-0.75 * hx, -0.75 * hy, 0, 0.75 * hx, 0.75 * hy, 0], size=[0.008],
               mass=1e-3, rgba=[0.1, 0.1, 0.1, 1], **nc)
    b.add_geom(body, name=f"{name}_cross_b", label=label, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
               fromto=[-0.75 * hx, 0.75 * hy, 0, 0.75 * hx, -0.75 * hy, 0], size=[0.008],
               mass=1e-3, rgba=[0.1, 0.1, 0.1, 1], **nc)
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        colour = [0.9, 0.3, 0.1, 1] if sx > 0 else [0.15, 0.15, 0.15, 1]  # orange at the front
        b.add_geom(body, name=f"{name}_rotor{i}", label=label, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                   pos=[0.75 * sx * hx, 0.75 * sy * hy, 0.01], size=[0.095, 0.006],
                   mass=rotor_mass, rgba=colour, **nc)
    # collision hull: the foam frame, invisible (group 3)
    b.add_geom(body, name=f"{name}_hull", label=label, type=mujoco.mjtGeom.mjGEOM_BOX,
               size=[hx, hy, hz], mass=1e-3, rgba=[1, 1, 1, 0], group=3)
    body.add_site(name=f"{name}_com", pos=[0, 0, 0], size=[0.005])
    body.add_site(name=f"{name}_imu", pos=[0, 0, 0], size=[0.005])
    # MuJoCo cameras look along -z with y up: image x = -body y, image y (up) = body z, the
    # up axis tilted toward body x by the camera's pitch (the view then looks down)
    cx, cy, cz = params.camera_pos_m
    sp, cp = math.sin(params.camera_pitch_rad), math.cos(params.camera_pitch_rad)
    body.add_camera(name=f"{name}_front", pos=[cx, cy, cz], xyaxes=[0, -1, 0, sp, 0, cp],
                    fovy=45.0)
    for i, (gear, lo, hi) in enumerate((
            ([0, 0, 1, 0, 0, 0], 0.0, 2.5 * m * 9.81),
            ([0, 0, 0, 1, 0, 0], -2.0, 2.0),
            ([0, 0, 0, 0, 1, 0], -2.0, 2.0),
            ([0, 0, 0, 0, 0, 1], -2.0, 2.0))):
        b.spec.add_actuator(name=f"{name}_{('thrust', 'mx', 'my', 'mz')[i]}",
                            trntype=mujoco.mjtTrn.mjTRN_SITE, target=f"{name}_com",
                            gear=gear, ctrllimited=True, ctrlrange=[lo, hi])


@dataclass(frozen=True, slots=True)
class FirmwareState:
    """What the firmware knows of the vehicle at one instant (true values)."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    body_rates_rad_s: tuple[float, float, float]
    velocity_world_mps: tuple[float, float, float]


class ArDroneFirmware:
    """The firmware's inner loops, acting on one AR.Drone in a :class:`~sim.scene.Scene`.

    Call :meth:`apply` once per physics step (or per control step) before ``mj_step``; it writes
    the actuator controls and the drag force.
    """

    def __init__(self, scene: object, params: ArDroneParams, name: str = "ardrone") -> None:
        self.scene = scene
        self.params = params
        m = scene.model  # type: ignore[attr-defined]
        self.body_id = scene.body_id(name)  # type: ignore[attr-defined]
        self._mass = float(m.body_subtreemass[self.body_id])
        r_inertia = np.empty(9)
        mujoco.mju_quat2Mat(r_inertia, m.body_iquat[self.body_id])
        r_inertia = r_inertia.reshape(3, 3)
        #: body-frame inertia tensor (MuJoCo stores principal moments and their axes)
        self._inertia = r_inertia @ np.diag(m.body_inertia[self.body_id]) @ r_inertia.T
        self._inertia_list = self._inertia.ravel().tolist()
        act = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{name}_{k}")
               for k in ("thrust", "mx", "my", "mz")]
        if min(act) < 0:
            raise SceneError(f"scene has no actuators for AR.Drone {name!r}")
        self._act = np.array(act)
        jnt = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_free")
        self._qadr = int(m.jnt_qposadr[jnt])
        self._vadr = int(m.jnt_dofadr[jnt])
        self.command = ArDroneCommand()
        #: horizontal wind (world x, y, m/s): the drag acts on the velocity relative to the air
        self.wind_mps: tuple[float, float] = (0.0, 0.0)
        self._gravity = float(-m.opt.gravity[2])

    def set_command(self, command: ArDroneCommand) -> None:
        """Set the command held until the next call."""
        self.command = command

    def state(self) -> FirmwareState:
        """True attitude, body rates and world velocity of the vehicle."""
        d = self.scene.data  # type: ignore[attr-defined]
        r = d.xmat[self.body_id].tolist()  # row-major 3x3
        roll = math.atan2(r[7], r[8])
        pitch = math.asin(max(-1.0, min(1.0, -r[6])))
        yaw = math.atan2(r[3], r[0])
        q = d.qvel[self._vadr: self._vadr + 6].tolist()
        return FirmwareState(roll, pitch, yaw, (q[3], q[4], q[5]), (q[0], q[1], q[2]))

    def references(self, st: FirmwareState) -> tuple[float, float, float, float]:
        """(roll_ref, pitch_ref, yaw_rate_ref, vz_ref) the firmware tracks for the command."""
        p, c = self.params, self.command
        if c.is_hover and p.effects.hover_velocity_hold:
            cy, sy = math.cos(st.yaw_rad), math.sin(st.yaw_rad)
            vx_h = cy * st.velocity_world_mps[0] + sy * st.velocity_world_mps[1]
            vy_h = -sy * st.velocity_world_mps[0] + cy * st.velocity_world_mps[1]
            k = p.hover_velocity_gain_rad_per_mps
            lim = p.euler_angle_max_rad
            pitch_ref = max(-lim, min(lim, -k * vx_h))
            roll_ref = max(-lim, min(lim, k * vy_h))  # moving left: tilt right (roll +)
            return roll_ref, pitch_ref, 0.0, 0.0
        return (-c.roll * p.euler_angle_max_rad, c.pitch * p.euler_angle_max_rad,
                c.yaw_rate * p.control_yaw_rad_s, c.vz * p.control_vz_max_mps)

    def apply(self, state: FirmwareState | None = None) -> None:
        """Write actuator controls (thrust, body moments) and aerodynamic drag for this step.

        ``state`` is the vehicle's state now when the caller has just read it (saves a read).
        """
        p = self.params
        d = self.scene.data  # type: ignore[attr-defined]
        st = state or self.state()
        roll_ref, pitch_ref, yaw_rate_ref, vz_ref = self.references(st)
        lim = p.max_tilt_rad
        roll_ref, pitch_ref = max(-lim, min(lim, roll_ref)), max(-lim, min(lim, pitch_ref))
        wx, wy, wz = st.body_rates_rad_s
        k = p.rate_gain_per_s
        # attitude: body-rate set-points from the angle errors, then a fast rate loop; yaw rate
        # as a first-order loop; gyroscopic terms compensated
        ax = k * ((roll_ref - st.roll_rad) / p.tau_tilt_s - wx)
        ay = k * ((pitch_ref - st.pitch_rad) / p.tau_tilt_s - wy)
        az = (yaw_rate_ref - wz) / p.tau_yaw_rate_s
        i = self._inertia_list  # plain floats: this runs at the physics rate
        iw = (i[0] * wx + i[1] * wy + i[2] * wz, i[3] * wx + i[4] * wy + i[5] * wz,
              i[6] * wx + i[7] * wy + i[8] * wz)
        mx = i[0] * ax + i[1] * ay + i[2] * az + (wy * iw[2] - wz * iw[1])
        my = i[3] * ax + i[4] * ay + i[5] * az + (wz * iw[0] - wx * iw[2])
        mz = i[6] * ax + i[7] * ay + i[8] * az + (wx * iw[1] - wy * iw[0])
        vz = st.velocity_world_mps[2]
        tilt_cos = max(0.3, math.cos(st.roll_rad) * math.cos(st.pitch_rad))
        thrust = self._mass * (self._gravity + (vz_ref - vz) / p.tau_vz_s) / tilt_cos
        d.ctrl[self._act] = [thrust, mx, my, mz]
        if p.effects.drag:
            vx = st.velocity_world_mps[0] - self.wind_mps[0]
            vy = st.velocity_world_mps[1] - self.wind_mps[1]
            d.xfrc_applied[self.body_id, :3] = [-self._mass * p.drag_per_s * vx,
                                                -self._mass * p.drag_per_s * vy, 0.0]
        else:
            d.xfrc_applied[self.body_id, :3] = 0.0

