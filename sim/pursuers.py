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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from algorithms.checks import NON_NEGATIVE, POSITIVE, UNIT, validated
from algorithms.control.pursuit import tilt_for_velocity
from sim.ardrone import ArDroneCommand, ArDroneParams

__all__ = ["FollowerParams", "HoverOnly", "ScriptedFollower"]


@dataclass(frozen=True, kw_only=True)
@validated(distance_m=POSITIVE, altitude_m=POSITIVE, distance_gain_per_s=NON_NEGATIVE,
           min_distance_m=NON_NEGATIVE, yaw_gain_per_s=NON_NEGATIVE,
           velocity_gain_rad_per_mps=NON_NEGATIVE, reaction_delay_s=NON_NEGATIVE,
           sloppiness=UNIT, look_away_every_s=NON_NEGATIVE, look_away_s=NON_NEGATIVE)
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

    def command(self, t_s: float, drone_position: Sequence[float], drone_yaw_rad: float,
                drone_velocity: Sequence[float], target_world: Sequence[float],
                target_velocity: Sequence[float]) -> ArDroneCommand:
        """Always hover."""
        return ArDroneCommand()


class ScriptedFollower:
    """Follows the target from the truth, like a careful (or sloppy) human operator.

    :meth:`command` takes the drone's position, yaw and world velocity and the target's world
    position and velocity (all true, plain sequences: it runs at the 200 Hz firmware rate).
    """

    def __init__(self, params: FollowerParams, drone: ArDroneParams,
                 rng: np.random.Generator, control_hz: float) -> None:
        self.p, self.drone, self.rng = params, drone, rng
        self.dt = 1.0 / control_hz
        self._delay: deque = deque(maxlen=max(1, round(params.reaction_delay_s * control_hz) + 1))
        self._noise = [0.0, 0.0, 0.0, 0.0]
        self._target_heading: float | None = None

    def _look_away(self, t_s: float) -> float:
        p = self.p
        if p.look_away_every_s <= 0 or t_s < p.look_away_every_s:
            return 0.0
        k = int(t_s // p.look_away_every_s)
        if t_s - k * p.look_away_every_s < p.look_away_s:
            return p.look_away_rad if k % 2 else -p.look_away_rad
        return 0.0

    def command(self, t_s: float, drone_position: Sequence[float], drone_yaw_rad: float,
                drone_velocity: Sequence[float], target_world: Sequence[float],
                target_velocity: Sequence[float]) -> ArDroneCommand:
        """The command for this step, from (delayed) truth."""
        self._delay.append((tuple(drone_position), float(drone_yaw_rad), tuple(drone_velocity),
                            tuple(target_world), tuple(target_velocity)))
        pos, yaw, v_d, p_t, v_t = self._delay[0]
        p, dr = self.p, self.drone
        c, s = math.cos(yaw), math.sin(yaw)
        relx, rely = p_t[0] - pos[0], p_t[1] - pos[1]
        rx, ry = c * relx + s * rely, -s * relx + c * rely
        speed_t = math.hypot(v_t[0], v_t[1])
        if speed_t > 0.2:
            self._target_heading = math.atan2(v_t[1], v_t[0])
        elif self._target_heading is None:
            self._target_heading = math.atan2(rely, relx)
        h = self._target_heading
        ch, sh = math.cos(h), math.sin(h)
        stx = p_t[0] - p.distance_m * ch + p.lateral_offset_m * sh
        sty = p_t[1] - p.distance_m * sh - p.lateral_offset_m * ch
        vwx = v_t[0] + p.distance_gain_per_s * (stx - pos[0])
        vwy = v_t[1] + p.distance_gain_per_s * (sty - pos[1])
        dist = math.hypot(relx, rely)
        # the vehicle needs about 1.7 s to change speed: look ahead that far
        ahx, ahy = relx + 1.7 * (v_t[0] - v_d[0]), rely + 1.7 * (v_t[1] - v_d[1])
        if dist > 1e-6 and (dist < p.min_distance_m or math.hypot(ahx, ahy) < p.min_distance_m):
            push = 2.0 * (p.min_distance_m - dist + 0.5) / dist  # back away from the person
            vwx, vwy = v_t[0] - push * relx, v_t[1] - push * rely
        vdx, vdy = c * v_d[0] + s * v_d[1], -s * v_d[0] + c * v_d[1]
        bearing = math.atan2(ry, rx) + self._look_away(t_s)
        yaw_cmd = p.yaw_gain_per_s * bearing / dr.control_yaw_rad_s
        v_des_x, v_des_y = c * vwx + s * vwy, -s * vwx + c * vwy

        def tilt(v_des: float, v: float) -> float:
            return tilt_for_velocity(v_des, v, dr.drag_per_s, p.velocity_gain_rad_per_mps)

        cmd = [tilt(v_des_y, vdy) / dr.euler_angle_max_rad,  # roll: left + moves left
               tilt(v_des_x, vdx) / dr.euler_angle_max_rad,
               yaw_cmd, 1.5 * (p.altitude_m - pos[2]) / dr.control_vz_max_mps]
        if p.sloppiness > 0:
            # Ornstein-Uhlenbeck noise with a 1 s correlation time
            a = math.exp(-self.dt / 1.0)
            z = self.rng.standard_normal(4).tolist()
            b = math.sqrt(1 - a * a)
            self._noise = [a * n + b * zi for n, zi in zip(self._noise, z)]
            cmd = [ci + p.sloppiness * 0.3 * n for ci, n in zip(cmd, self._noise)]
        cmd = [max(-1.0, min(1.0, ci)) for ci in cmd]
        return ArDroneCommand(*cmd).flown()  # exact zeros would switch the firmware to hover
