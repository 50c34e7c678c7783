"""Pursuers that fly the drone: a scripted follower and hover-only.

The scripted follower flies like a careful operator (from truth, with configurable sloppiness).

The follower keeps station at a point behind the target (``distance_m`` back along the target's
direction of travel, ``lateral_offset_m`` to its right), turns to keep the target centred (yaw
rate), reaches the station through velocity set-points flown with the inverse of the vehicle's
steady state (``tilt = atan(c_drag v / g)``, plus velocity feedback), and holds an altitude; it
backs away when the target comes closer than ``min_distance_m``. Sloppiness adds a reaction
delay and slowly varying command noise; "look-away" events
turn the camera away from the target for a while, as a distracted operator would, so that the
target leaves the field of view and comes back.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from sim.ardrone import ArDroneCommand, ArDroneParams

__all__ = ["FollowerParams", "HoverOnly", "ScriptedFollower"]


@dataclass(frozen=True, kw_only=True)
class FollowerParams:
    """The scripted follower.

    Attributes
    ----------
    distance_m : float
        Distance kept behind the target (horizontal).
    lateral_offset_m : float
        The drone flies this far to the right of the target's direction of travel.
    altitude_m : float
        Altitude held.
    distance_gain_per_s : float
        Desired approach speed per metre of station error.
    min_distance_m : float
        Closer than this the follower backs away.
    yaw_gain_per_s : float
        Yaw rate per radian of bearing error.
    velocity_gain_rad_per_mps : float
        Extra tilt per m/s of velocity error.
    reaction_delay_s : float
        The operator sees the truth this late.
    sloppiness : float
        0 (perfect) .. 1: amplitude of slowly varying command noise (fraction of full command).
    look_away_every_s, look_away_s, look_away_rad : float
        Every ``look_away_every_s`` (0 = never) the operator turns ``look_away_rad`` away from
        the target for ``look_away_s``.
    """

    distance_m: float = 4.0
    lateral_offset_m: float = 0.0
    altitude_m: float = 1.3
    distance_gain_per_s: float = 0.6
    min_distance_m: float = 2.5
    yaw_gain_per_s: float = 2.0
    velocity_gain_rad_per_mps: float = 0.1
    reaction_delay_s: float = 0.2
    sloppiness: float = 0.0
    look_away_every_s: float = 0.0
    look_away_s: float = 2.5
    look_away_rad: float = 1.0


class HoverOnly:
    """Sends the hover command (all zeros) at every step."""

    def command(self, t_s: float, world_from_drone: object, drone_velocity: object,
                target_world: object, target_velocity: object) -> ArDroneCommand:
        """Always hover."""
        return ArDroneCommand()


class ScriptedFollower:
    """Follows the target from the truth, like a careful (or sloppy) human operator."""

    def __init__(self, params: FollowerParams, drone: ArDroneParams,
                 rng: np.random.Generator, control_hz: float) -> None:
        self.p, self.drone, self.rng = params, drone, rng
        self.dt = 1.0 / control_hz
        self._delay = deque(maxlen=max(1, round(params.reaction_delay_s * control_hz) + 1))
        self._noise = np.zeros(4)
        self._target_heading: float | None = None

    def _look_away(self, t_s: float) -> float:
        p = self.p
        if p.look_away_every_s <= 0 or t_s < p.look_away_every_s:
            return 0.0
        k = int(t_s // p.look_away_every_s)
        if t_s - k * p.look_away_every_s < p.look_away_s:
            return p.look_away_rad if k % 2 else -p.look_away_rad
        return 0.0

    def command(self, t_s: float, world_from_drone: object, drone_velocity: np.ndarray,
                target_world: np.ndarray, target_velocity: np.ndarray) -> ArDroneCommand:
        """The command for this step, from (delayed) truth."""
        self._delay.append((world_from_drone, np.array(drone_velocity), np.array(target_world),
                            np.array(target_velocity)))
        pose, v_d, p_t, v_t = self._delay[0]
        p, dr = self.p, self.drone
        r = pose.rotation  # type: ignore[attr-defined]
        yaw = math.atan2(r[1, 0], r[0, 0])
        c, s = math.cos(yaw), math.sin(yaw)
        rel = p_t[:2] - pose.translation[:2]  # type: ignore[attr-defined]
        rx, ry = c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]
        if np.hypot(v_t[0], v_t[1]) > 0.2 or self._target_heading is None:
            self._target_heading = (math.atan2(v_t[1], v_t[0]) if np.hypot(v_t[0], v_t[1]) > 0.2
                                    else math.atan2(rel[1], rel[0]))
        h = self._target_heading
        station = (p_t[:2] - p.distance_m * np.array([math.cos(h), math.sin(h)])
                   + p.lateral_offset_m * np.array([math.sin(h), -math.cos(h)]))
        err = station - pose.translation[:2]  # type: ignore[attr-defined]
        v_des_w = v_t[:2] + p.distance_gain_per_s * err
        dist = float(np.hypot(rel[0], rel[1]))
        # the vehicle needs about 1.7 s to change speed: look ahead that far
        ahead = rel + 1.7 * (v_t[:2] - np.asarray(v_d[:2]))
        if 1e-6 < dist and (dist < p.min_distance_m
                            or float(np.hypot(*ahead)) < p.min_distance_m):  # back away
            v_des_w = v_t[:2] - 2.0 * (p.min_distance_m - dist + 0.5) * rel / dist
        vdx, vdy = c * v_d[0] + s * v_d[1], -s * v_d[0] + c * v_d[1]
        bearing = math.atan2(ry, rx) + self._look_away(t_s)
        yaw_cmd = p.yaw_gain_per_s * bearing / dr.control_yaw_rad_s
        v_des_x = c * v_des_w[0] + s * v_des_w[1]
        v_des_y = -s * v_des_w[0] + c * v_des_w[1]
        g = 9.81

        def tilt(v_des: float, v: float) -> float:
            return math.atan(dr.drag_per_s * v_des / g) + p.velocity_gain_rad_per_mps * (v_des - v)

        pitch_cmd = tilt(v_des_x, vdx) / dr.euler_angle_max_rad
        roll_cmd = tilt(v_des_y, vdy) / dr.euler_angle_max_rad  # left + moves left
        alt = float(pose.translation[2])  # type: ignore[attr-defined]
        vz_cmd = 1.5 * (p.altitude_m - alt) / dr.control_vz_max_mps
        cmd = np.array([roll_cmd, pitch_cmd, yaw_cmd, vz_cmd])
        if p.sloppiness > 0:
            # Ornstein-Uhlenbeck noise with a 1 s correlation time
            a = math.exp(-self.dt / 1.0)
            self._noise = a * self._noise + math.sqrt(1 - a * a) * self.rng.normal(0, 1, 4)
            cmd = cmd + p.sloppiness * 0.3 * self._noise
        cmd = np.clip(cmd, -1, 1)
        if np.all(cmd == 0):
            cmd[3] = 1e-6  # an exact zero command would switch the firmware to hover
        return ArDroneCommand.from_array(cmd)
