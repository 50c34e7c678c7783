"""``testbed/Pursuit-v0``: a Gymnasium environment for pursuit controllers.

A thin adapter over :class:`sim.pursuit_world.PursuitWorld`: one environment step is one camera
frame (the firmware runs at 200 Hz in between, holding the action). Observation: the front
camera image and the latest navdata sample; action: the AR.Drone's four normalised commands
(roll left +, pitch forward +, yaw rate left +, vertical speed up +). The reward keeps the target
centred in the image at a chosen distance and charges control effort; each term is in ``info``
(``reward_centering + reward_distance + reward_control == reward``), beside the ground truth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from algorithms.checks import IMAGE_SIDE, NON_NEGATIVE, POSITIVE, check_number
from algorithms.errors import TestbedError, ValidationError
from sim.ardrone import ArDroneCommand
from sim.pursuit_world import PathParams, PursuitWorld, PursuitWorldParams, build_pursuit_world
from sim.sensors import SIM_CAMERA

__all__ = ["PursuitEnv", "ResetNeeded", "UnsupportedRenderMode"]


class UnsupportedRenderMode(gym.error.UnsupportedMode, ValidationError):
    """``render_mode`` is not one of ``PursuitEnv.metadata["render_modes"]`` (or None).

    Gymnasium's :class:`gymnasium.error.UnsupportedMode`, and a :class:`ValidationError` (so a
    ``ValueError``) of the testbed's tree.
    """


class ResetNeeded(gym.error.ResetNeeded, TestbedError, RuntimeError):
    """``step()`` was called before ``reset()``.

    Gymnasium's :class:`gymnasium.error.ResetNeeded` (what its ``OrderEnforcing`` wrapper raises
    in front of ``gymnasium.make``'s environments), a :class:`TestbedError`, and still the
    ``RuntimeError`` this method raised before.
    """


class PursuitEnv(gym.Env):
    """Pursue a walking person with the AR.Drone's front camera.

    Parameters
    ----------
    render_mode : {None, "rgb_array"}
        ``"rgb_array"`` renders a chase view from behind the drone.
    scene : {"park", "room", "corridor"}
    path_kind : str
        The person's walk (see :func:`sim.human.make_path`).
    image_size : (int, int)
        Observation image ``(width, height)``; the optics are the dissertation's simulation
        camera (f = 550 px at 640x480) scaled to it.
    desired_distance_m : float
        Distance the reward asks for.
    max_duration_s : float
        Episode time limit (truncation).
    centering_weight, distance_weight, control_weight : float
        Reward weights.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": SIM_CAMERA.fps}

    def __init__(self, render_mode: str | None = None, *, scene: str = "park",
                 path_kind: str = "straight", image_size: tuple[int, int] = (320, 240),
                 desired_distance_m: float = 4.0, max_duration_s: float = 30.0,
                 centering_weight: float = 1.0, distance_weight: float = 0.5,
                 control_weight: float = 0.05, lost_penalty: float = 1.0) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UnsupportedRenderMode(f"render_mode: expected None or one of "
                                        f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        if isinstance(image_size, str) or not isinstance(image_size, Sequence) or \
                len(image_size) != 2:
            raise ValidationError(f"image_size: expected (width, height), two integers, got "
                                  f"{image_size!r}")
        check_number("image_size", list(image_size), IMAGE_SIDE)
        for name, value, interval in (
                ("desired_distance_m", desired_distance_m, POSITIVE),
                ("max_duration_s", max_duration_s, POSITIVE),
                ("centering_weight", centering_weight, NON_NEGATIVE),
                ("distance_weight", distance_weight, NON_NEGATIVE),
                ("control_weight", control_weight, NON_NEGATIVE),
                ("lost_penalty", lost_penalty, NON_NEGATIVE)):
            check_number(name, value, interval)
        w, h = int(image_size[0]), int(image_size[1])
        self.camera = SIM_CAMERA.scaled(w, h)
        self.world_params = PursuitWorldParams(scene=scene,  # type: ignore[arg-type]
                                               path=PathParams(kind=path_kind),  # type: ignore
                                               camera=self.camera)
        self.desired_distance_m = float(desired_distance_m)
        self.max_duration_s = float(max_duration_s)
        self.weights = (float(centering_weight), float(distance_weight), float(control_weight))
        self.lost_penalty = float(lost_penalty)
        self.metadata = {**self.metadata, "render_fps": self.camera.fps}
        self.observation_space = spaces.Dict({
            "image": spaces.Box(0, 255, (h, w, 3), dtype=np.uint8),
            # roll, pitch, yaw [rad]; altitude [m]; vx, vy, vz [m/s] (heading frame)
            "navdata": spaces.Box(np.array([-math.pi] * 3 + [0.0] + [-20.0] * 3, np.float32),
                                  np.array([math.pi] * 3 + [100.0] + [20.0] * 3, np.float32),
                                  dtype=np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        self._world: PursuitWorld | None = None
        self._nav = np.zeros(7, np.float32)
        self._last_frame: Any = None

    # -- gymnasium API --------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict]:
        """Build a fresh world from the seed; the drone hovers behind the person."""
        super().reset(seed=seed)
        if self._world is not None:
            self._world.close()
        world_seed = int(self.np_random.integers(2**63 - 1))
        self._world = build_pursuit_world(self.world_params, np.random.SeedSequence(world_seed),
                                          render=True)
        self._nav = np.zeros(7, np.float32)
        obs, info = self._advance(ArDroneCommand())
        return obs, info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        """Hold ``action`` for one camera frame."""
        if self._world is None:
            raise ResetNeeded("PursuitEnv.step: call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        cmd = ArDroneCommand.from_array(a)
        obs, info = self._advance(cmd)
        info["reward_control"] = -self.weights[2] * float(np.sum(np.clip(a, -1, 1) ** 2))
        reward = info["reward_centering"] + info["reward_distance"] + info["reward_control"]
        terminated = bool(info["crashed"])
        truncated = self._world.time_s >= self.max_duration_s - 1e-9
        return obs, float(reward), terminated, bool(truncated), info

    def render(self) -> np.ndarray | None:
        """The chase view (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array" or self._world is None:
            return None
        return self._world.chase_view(320, 240)

    def close(self) -> None:
        """Free the world's renderers."""
        if self._world is not None:
            self._world.close()
            self._world = None

    # -- internals ------------------------------------------------------------------------------
    def _advance(self, cmd: ArDroneCommand) -> tuple[dict[str, np.ndarray], dict]:
        w = self._world
        assert w is not None
        while True:
            sample, due = w.step(cmd)
            if sample is not None:
                nav = np.array([sample.roll_rad, sample.pitch_rad, sample.yaw_rad,
                                sample.altitude_m, sample.vx_mps, sample.vy_mps, sample.vz_mps])
                box = self.observation_space["navdata"]
                self._nav = np.clip(nav, box.low, box.high).astype(np.float32)
            if due or w.crashed:
                break
        fr = w.frame()
        self._last_frame = fr
        t = fr.truth
        wc, wd, _ = self.weights
        if t.box is not None and t.visible_fraction > 0.3:
            cu, cv = t.box.center
            k = self.camera
            e = ((cu - k.cx) / (k.width / 2)) ** 2 + ((cv - k.cy) / (k.height / 2)) ** 2
            centering = wc * (1.0 - min(1.0, e))
            dist = float(np.linalg.norm(t.target_drone_m[:2]))
            distance = -wd * min(1.0, ((dist - self.desired_distance_m)
                                       / self.desired_distance_m) ** 2)
        else:
            centering, distance = -self.lost_penalty, 0.0
        info = {
            "reward_centering": float(centering), "reward_distance": float(distance),
            "reward_control": 0.0, "t_s": fr.t_s, "crashed": bool(t.crashed),
            "target_world_m": t.target_world_m.copy(),
            "target_velocity_world_mps": t.target_velocity_world_mps.copy(),
            "target_drone_m": t.target_drone_m.copy(),
            "drone_position_m": t.world_from_drone.translation.copy(),
            "drone_yaw_rad": math.atan2(t.world_from_drone.rotation[1, 0],
                                        t.world_from_drone.rotation[0, 0]),
            "box": None if t.box is None else np.array(t.box.xyxy),
            "visible_fraction": t.visible_fraction, "in_view": t.in_view,
        }
        assert fr.rgb is not None
        return {"image": fr.rgb, "navdata": self._nav.copy()}, info
