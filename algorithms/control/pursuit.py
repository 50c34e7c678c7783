"""A visual pursuit controller for the AR.Drone on the joint EKF's target estimate (our addition).

The dissertation's pursuer was flown by hand (3.4: "we did not use an autonomous position
controller"); its future work names an image-based visual-servoing position controller (Pestana
et al., 2014). This module is that controller, written on the estimate of the target in the
robot frame that the joint EKF of 3.2.3 gives (``x`` forward, ``y`` left, ``z`` up), with the
tracker's box as the bearing when the frame has one:

- **yaw to bearing**: yaw rate ``k_yaw * bearing`` (bearing of the box centre, else of the
  estimate);
- **pitch and roll to distance**: a desired velocity in the heading frame, the target's own
  velocity plus ``k_d (d - d*)`` along the line of sight (backing off below
  ``min_distance_m``), flown with the inverse of the vehicle's steady state,
  ``tilt = atan(c_drag v / g)``, plus velocity feedback from navdata (tum_ardrone's model of
  the AR.Drone, Engel, Sturm & Cremers 2012);
- **vertical speed to hold the person's height in the image**: the camera is held
  ``d tan(desired_depression_rad)`` above the person's centre (``target_centre_height_m``
  above the ground), so the person stays at the same image row at any distance ``d``; the
  altitude comes from navdata, the distance from the filter (clipped to
  [``min_distance_m``, 2 ``desired_distance_m``]), within an altitude band. (The filter's own
  height estimate rests on the box's vertical centre and size, which partial and border-cut
  boxes bias by a metre: on rendered flights it drove the drone to the ground.)
- **AR.Drone command limits and rates**: commands are normalised by the SDK's
  ``euler_angle_max``, ``control_vz_max`` and ``control_yaw`` and clipped to [-1, 1], and each may
  change by at most ``command_slew_per_s`` per second;
- **lost target**: without a box for ``hold_after_s`` the drone brakes to a hover and yaws
  toward the last estimate (the filter keeps predicting it, its velocity decaying); after
  ``search_after_s`` it turns on the spot toward the side the target was last seen, at
  ``search_yaw_rate_rad_s``;
- **take-over**: pursuit resumes after ``takeover_frames`` consecutive frames with a box (the
  tracker's redetection must hold before the drone follows it).

Everything is pure (arrays and small records in, a command out): no MuJoCo, so a recorded
flight's estimates drive it the same way as the simulator's.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.checks import (
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    POSITIVE,
    UNIT,
    Interval,
    check_array,
    validated,
)
from algorithms.errors import ValidationError
from algorithms.types import NavdataSample

__all__ = ["CommandLimits", "ControlPhase", "PursuitController", "PursuitControllerParams",
           "TargetEstimate", "tilt_for_velocity"]

GRAVITY_MPS2 = 9.81


def tilt_for_velocity(v_desired: float, v: float, drag_per_s: float, gain_rad_per_mps: float
                      ) -> float:
    """Tilt (rad) that flies the AR.Drone at ``v_desired`` (m/s) along one axis.

    The inverse of the steady state ``v = g tan(tilt) / c_drag`` (the horizontal speed a
    constant tilt settles to against linear drag) plus proportional feedback on the velocity
    error ``v_desired - v``.
    """
    return math.atan(drag_per_s * v_desired / GRAVITY_MPS2) + gain_rad_per_mps * (v_desired - v)


@dataclass(frozen=True, kw_only=True)
@validated(euler_angle_max_rad=POSITIVE, control_vz_max_mps=POSITIVE,
           control_yaw_rad_s=POSITIVE)
class CommandLimits:
    """The AR.Drone SDK's command scaling.

    ``control:euler_angle_max``, ``control:control_vz_max`` and ``control:control_yaw``; the
    defaults are its indoor settings: 12 deg, 0.7 m/s, 100 deg/s.
    """

    euler_angle_max_rad: float = math.radians(12.0)
    control_vz_max_mps: float = 0.7
    control_yaw_rad_s: float = math.radians(100.0)


@dataclass(frozen=True, kw_only=True)
@validated(desired_distance_m=POSITIVE, min_distance_m=NON_NEGATIVE,
           distance_gain_per_s=NON_NEGATIVE, max_speed_mps=POSITIVE,
           velocity_gain_rad_per_mps=NON_NEGATIVE, drag_per_s=NON_NEGATIVE,
           yaw_gain_per_s=NON_NEGATIVE, height_gain_per_s=NON_NEGATIVE,
           target_centre_height_m=NON_NEGATIVE,
           desired_depression_rad=Interval(-1.5, 1.5),
           min_altitude_m=POSITIVE, max_altitude_m=POSITIVE, command_slew_per_s=POSITIVE,
           hold_after_s=NON_NEGATIVE, search_after_s=NON_NEGATIVE,
           search_yaw_rate_rad_s=NON_NEGATIVE, takeover_frames=NON_NEGATIVE_INT,
           lookahead_s=NON_NEGATIVE, lateral_speed_mps=NON_NEGATIVE,
           bearing_rate_feedforward=UNIT)
class PursuitControllerParams:
    """Gains, set-points and behaviours of :class:`PursuitController`.

    The gains are our tuning on the closed-loop training seeds 0-4
    (``benchmarks/tune_controller.py``), not the dissertation's: its pursuer was flown by hand.

    Attributes
    ----------
    desired_distance_m : float
        Horizontal distance kept to the person (the dissertation's flights: 3-5 m).
    min_distance_m : float
        Closer than this (now, or ``lookahead_s`` ahead) the drone backs away.
    distance_gain_per_s : float
        Approach speed per metre of distance error.
    max_speed_mps : float
        Largest horizontal speed asked for.
    velocity_gain_rad_per_mps : float
        Tilt per m/s of velocity error (navdata feedback).
    drag_per_s : float
        The vehicle's drag coefficient for the feed-forward tilt (tum_ardrone: 0.58 1/s).
    yaw_gain_per_s : float
        Yaw rate per radian of bearing.
    desired_depression_rad : float
        The person's centre is held this far below the optical axis (6 deg: a camera 0.42 m
        above the person's centre at 4 m, the start altitude of 1.3 m).
    target_centre_height_m : float
        Height of the person's centre above the ground (``h0 / 2`` of Eq. 3.13's 1.75 m).
    height_gain_per_s : float
        Vertical speed per metre of altitude error.
    min_altitude_m, max_altitude_m : float
        Altitude band (navdata altitude); indoor ceilings are 2.8-3.2 m.
    command_slew_per_s : float
        Largest change of each normalised command per second.
    hold_after_s : float
        Without a box this long the drone brakes and yaws toward the last estimate.
    search_after_s : float
        Without a box this long it turns on the spot to search.
    search_yaw_rate_rad_s : float
    takeover_frames : int
        Consecutive frames with a box before pursuit resumes.
    lookahead_s : float
        The vehicle needs about 1.7 s to change speed: the back-off rule looks that far ahead.
    lateral_speed_mps : float
        Largest speed across the line of sight (the drone turns rather than slides).
    bearing_rate_feedforward : float
        Weight (0..1) of the bearing rate, the relative velocity across the line of sight over
        the distance, added to the yaw rate.
    """

    desired_distance_m: float = 4.0
    min_distance_m: float = 2.2
    distance_gain_per_s: float = 0.6
    max_speed_mps: float = 2.5
    velocity_gain_rad_per_mps: float = 0.1
    drag_per_s: float = 0.58
    yaw_gain_per_s: float = 1.5
    desired_depression_rad: float = math.radians(6.0)
    target_centre_height_m: float = 0.875
    height_gain_per_s: float = 0.8
    min_altitude_m: float = 0.8
    max_altitude_m: float = 2.4
    command_slew_per_s: float = 6.0
    hold_after_s: float = 0.4
    search_after_s: float = 3.0
    search_yaw_rate_rad_s: float = 1.2
    takeover_frames: int = 3
    lookahead_s: float = 1.0
    lateral_speed_mps: float = 0.5
    bearing_rate_feedforward: float = 1.0
    limits: CommandLimits = field(default_factory=CommandLimits)

    def __post_init__(self) -> None:
        if self.min_altitude_m >= self.max_altitude_m:
            raise ValidationError(f"PursuitControllerParams: min_altitude_m "
                                  f"({self.min_altitude_m}) must be below max_altitude_m "
                                  f"({self.max_altitude_m})")
        if self.min_distance_m >= self.desired_distance_m:
            raise ValidationError(f"PursuitControllerParams: min_distance_m "
                                  f"({self.min_distance_m}) must be below desired_distance_m "
                                  f"({self.desired_distance_m})")
        if self.search_after_s < self.hold_after_s:
            raise ValidationError("PursuitControllerParams: search_after_s must be >= "
                                  "hold_after_s")


class ControlPhase(enum.StrEnum):
    """What the controller is doing."""

    WAIT = "wait"          # no estimate yet: hover
    PURSUE = "pursue"
    HOLD = "hold"          # lost briefly: brake, yaw toward the last estimate
    SEARCH = "search"      # lost: turn on the spot
    REACQUIRE = "reacquire"  # boxes again, not yet for takeover_frames: yaw toward them


@dataclass(frozen=True)
class TargetEstimate:
    """The target as the controller sees it at one camera frame.

    Attributes
    ----------
    position_robot_m : (3,) ndarray
        The filter's estimate in the robot frame (x forward, y left, z up).
    velocity_robot_mps : (3,) ndarray
        The target's ground velocity expressed in the robot frame.
    bearing_rad : float or None
        Bearing of this frame's box centre (left +), None without a box.
    """

    position_robot_m: NDArray[np.float64]
    velocity_robot_mps: NDArray[np.float64]
    bearing_rad: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_robot_m",
                           check_array("TargetEstimate.position_robot_m", self.position_robot_m,
                                       (3,)))
        object.__setattr__(self, "velocity_robot_mps",
                           check_array("TargetEstimate.velocity_robot_mps",
                                       self.velocity_robot_mps, (3,)))
        if self.bearing_rad is not None and not math.isfinite(self.bearing_rad):
            raise ValidationError(f"TargetEstimate.bearing_rad: expected a finite angle or None, "
                                  f"got {self.bearing_rad}")

    @classmethod
    def from_arrays(cls, position: ArrayLike, velocity: ArrayLike,
                    bearing_rad: float | None = None) -> TargetEstimate | None:
        """An estimate, or None when the filter has none yet (NaN position)."""
        p = np.asarray(position, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            return None
        v = np.asarray(velocity, dtype=np.float64)
        v = v if v.shape == (3,) and np.all(np.isfinite(v)) else np.zeros(3)
        return cls(p, v, bearing_rad)


@dataclass(frozen=True)
class ControlOutput:
    """One step's command and the phase that produced it.

    ``command`` is ``(roll, pitch, yaw_rate, vz)``, AR.Drone normalised: roll left +, pitch
    forward +, yaw left +, up +.
    """

    command: tuple[float, float, float, float]
    phase: ControlPhase


class PursuitController:
    """Call :meth:`step` once per camera frame; hold its command until the next frame."""

    def __init__(self, params: PursuitControllerParams | None = None) -> None:
        self.p = params or PursuitControllerParams()
        self.phase = ControlPhase.WAIT
        self._last_box_t: float | None = None
        self._streak = 0
        self._cmd = [0.0, 0.0, 0.0, 0.0]
        self._t: float | None = None
        self._search_sign = 1.0
        self._last_bearing = 0.0
        self._altitude_set: float | None = None

    def step(self, t_s: float, estimate: TargetEstimate | None, navdata: NavdataSample | None,
             measured: bool) -> ControlOutput:
        """The command for the frame at ``t_s``.

        Parameters
        ----------
        t_s : float
            Frame time (seconds, increasing).
        estimate : TargetEstimate or None
            The filter's target; None before its first box.
        navdata : NavdataSample or None
            The latest sample (velocity feedback and the altitude band); None: hover.
        measured : bool
            Whether this frame had a box.
        """
        if not math.isfinite(t_s) or (self._t is not None and t_s < self._t):
            raise ValidationError(f"PursuitController.step: t_s must be finite and not go "
                                  f"backwards, got {t_s} after {self._t}")
        dt = 0.0 if self._t is None else t_s - self._t
        self._t = t_s
        if measured:
            self._last_box_t = t_s
            self._streak += 1
        else:
            self._streak = 0
        self.phase = self._next_phase(t_s, estimate)
        p = self.p
        if estimate is not None:
            b = estimate.bearing_rad
            if b is None:
                b = math.atan2(estimate.position_robot_m[1], estimate.position_robot_m[0])
            self._last_bearing = b
            if measured and abs(b) > 0.05:  # search toward where the person was last seen
                self._search_sign = 1.0 if b > 0 else -1.0
        if navdata is None or self.phase is ControlPhase.WAIT:
            target = [0.0, 0.0, 0.0, 0.0]
        elif self.phase is ControlPhase.PURSUE:
            assert estimate is not None
            target = self._pursue(estimate, navdata)
        elif self.phase is ControlPhase.SEARCH:
            target = self._brake(navdata, p.search_yaw_rate_rad_s * self._search_sign)
        else:  # HOLD or REACQUIRE: brake, turn toward the last estimate or the new boxes
            yaw = p.yaw_gain_per_s * self._last_bearing
            target = self._brake(navdata, yaw)
        return ControlOutput(self._slew(target, dt), self.phase)

    # -- internals ------------------------------------------------------------------------------
    def _next_phase(self, t_s: float, estimate: TargetEstimate | None) -> ControlPhase:
        p = self.p
        if estimate is None or self._last_box_t is None:
            return ControlPhase.WAIT
        was_lost = self.phase in (ControlPhase.HOLD, ControlPhase.SEARCH,
                                  ControlPhase.REACQUIRE)
        if self._streak > 0:  # a box this frame
            if was_lost and self._streak < p.takeover_frames:
                return ControlPhase.REACQUIRE
            return ControlPhase.PURSUE
        age = t_s - self._last_box_t
        if age <= p.hold_after_s and self.phase is ControlPhase.PURSUE:
            return ControlPhase.PURSUE  # coast on the filter's prediction
        if age <= p.search_after_s:
            return ControlPhase.HOLD
        return ControlPhase.SEARCH

    def _yaw_command(self, yaw_rate: float) -> float:
        return yaw_rate / self.p.limits.control_yaw_rad_s

    def _tilts(self, v_des_x: float, v_des_y: float, navdata: NavdataSample
               ) -> tuple[float, float]:
        p = self.p
        e = p.limits.euler_angle_max_rad
        roll = tilt_for_velocity(v_des_y, navdata.vy_mps, p.drag_per_s,
                                 p.velocity_gain_rad_per_mps) / e  # roll left + moves left
        pitch = tilt_for_velocity(v_des_x, navdata.vx_mps, p.drag_per_s,
                                  p.velocity_gain_rad_per_mps) / e
        return roll, pitch

    def _brake(self, navdata: NavdataSample, yaw_rate: float) -> list[float]:
        roll, pitch = self._tilts(0.0, 0.0, navdata)
        vz = self._hold_altitude(navdata, None) / self.p.limits.control_vz_max_mps
        return [roll, pitch, self._yaw_command(yaw_rate), vz]

    def _pursue(self, est: TargetEstimate, navdata: NavdataSample) -> list[float]:
        p = self.p
        x, y = float(est.position_robot_m[0]), float(est.position_robot_m[1])
        vtx, vty = float(est.velocity_robot_mps[0]), float(est.velocity_robot_mps[1])
        d = math.hypot(x, y)
        ux, uy = (x / d, y / d) if d > 1e-6 else (1.0, 0.0)
        # relative position a lookahead ahead, with the drone's and the target's velocities
        ax = x + p.lookahead_s * (vtx - navdata.vx_mps)
        ay = y + p.lookahead_s * (vty - navdata.vy_mps)
        if d < p.min_distance_m or math.hypot(ax, ay) < p.min_distance_m:
            speed = -p.distance_gain_per_s * 2.0 * (p.min_distance_m - min(d, math.hypot(ax, ay))
                                                     + 0.5)
        else:
            speed = p.distance_gain_per_s * (d - p.desired_distance_m)
        # along the line of sight: the target's own speed plus the distance loop; across it at
        # most lateral_speed_mps (turning keeps a crossing person in view without flying
        # sideways into what the camera cannot see)
        along = vtx * ux + vty * uy
        across = -vtx * uy + vty * ux
        across = max(-p.lateral_speed_mps, min(p.lateral_speed_mps, across))
        vdx = (along + speed) * ux - across * uy
        vdy = (along + speed) * uy + across * ux
        n = math.hypot(vdx, vdy)
        if n > p.max_speed_mps:
            vdx, vdy = vdx * p.max_speed_mps / n, vdy * p.max_speed_mps / n
        roll, pitch = self._tilts(vdx, vdy, navdata)
        bearing = est.bearing_rad if est.bearing_rad is not None else math.atan2(y, x)
        # the bearing's own rate (relative velocity across the line of sight over the distance)
        # as feed-forward: a person crossing close by sweeps the image faster than the loop
        rel_across = -(vtx - navdata.vx_mps) * uy + (vty - navdata.vy_mps) * ux
        rate = p.bearing_rate_feedforward * rel_across / max(d, p.min_distance_m)
        yaw = self._yaw_command(p.yaw_gain_per_s * bearing + rate)
        vz = self._hold_altitude(navdata, d)
        return [roll, pitch, yaw, vz / p.limits.control_vz_max_mps]

    def _hold_altitude(self, navdata: NavdataSample, distance_m: float | None) -> float:
        """Vertical speed toward the altitude that frames the person (m/s)."""
        p = self.p
        if distance_m is not None:
            d = min(max(distance_m, p.min_distance_m), 2.0 * p.desired_distance_m)
            self._altitude_set = min(max(
                p.target_centre_height_m + d * math.tan(p.desired_depression_rad),
                p.min_altitude_m), p.max_altitude_m)
        target = self._altitude_set if self._altitude_set is not None else navdata.altitude_m
        return p.height_gain_per_s * (target - navdata.altitude_m)

    def _slew(self, target: list[float], dt: float) -> tuple[float, float, float, float]:
        step = self.p.command_slew_per_s * dt if dt > 0 else math.inf
        out = []
        for prev, t in zip(self._cmd, target):
            t = max(-1.0, min(1.0, t))
            out.append(prev + max(-step, min(step, t - prev)))
        self._cmd = out
        return (out[0], out[1], out[2], out[3])
