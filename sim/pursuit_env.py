"""``testbed/Pursuit-v0``: a Gymnasium environment for pursuit controllers.

A thin adapter over :class:`sim.pursuit_world.PursuitWorld`: one environment step is one camera
frame (the firmware runs at 200 Hz in between, holding the action). Observation: the front
camera image (``observation="image"``) or the box sensor's detection (``observation="box"``:
no rendering at all, the dissertation's own simulation, 3.3) and the latest navdata sample;
action: the AR.Drone's four normalised commands (roll left +, pitch forward +, yaw rate left +,
vertical speed up +). The reward keeps the target centred in the image at a chosen distance and
charges control effort and crashes; each term is in ``info`` (``reward_centering +
reward_distance + reward_control + reward_crash == reward``), beside the ground truth.

Speed: only what the observation and the reward need is rendered. With image observations the
truth box comes from geometry (the projected bounding cylinder and ray-cast occlusion) unless
``truth="labels"`` asks for the exact second render pass; the box mode renders nothing.
:class:`Randomization` draws lighting, exposure, clothing, wind and navdata noise at each reset.
For learning: ``path_kind`` may list several walks (one drawn per episode), ``world`` gives the
base world (a closed-loop scenario's, say), ``command_latency_s`` delays each action as the
AR.Drone's video and command link do, ``crash_penalty`` charges a crash, and
:class:`PolicyObservation` flattens the box-mode observation into the vector of
:mod:`algorithms.control.learned`. The environment is spawn-safe, so
``gymnasium.make_vec("testbed/Pursuit-v0", n,
vectorization_mode="async", vector_kwargs={"context": "spawn"})`` runs it in worker processes;
``python benchmarks/bench_env.py`` measures each mode.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from algorithms.checks import IMAGE_SIDE, NON_NEGATIVE, POSITIVE, Interval, check_number
from algorithms.control.learned import POLICY_INPUT_SIZE, policy_input
from algorithms.errors import TestbedError, ValidationError
from algorithms.types import NavdataSample
from sim.ardrone import ArDroneCommand, ArDroneParams
from sim.human import PathKind
from sim.pursuit_world import (
    PursuitWorld,
    PursuitWorldParams,
    TruthSource,
    WindParams,
    build_pursuit_world,
)
from sim.sensors import SIM_CAMERA

__all__ = ["NAVDATA_HIGH", "NAVDATA_LOW", "ObservationMode", "PolicyObservation", "PursuitEnv",
           "Randomization", "ResetNeeded", "UnsupportedRenderMode", "box_observation",
           "navdata_observation"]

#: Bounds of the navdata observation: roll, pitch, yaw [rad]; altitude [m]; vx, vy, vz [m/s].
NAVDATA_LOW = np.array([-math.pi] * 3 + [0.0] + [-20.0] * 3, np.float32)
NAVDATA_HIGH = np.array([math.pi] * 3 + [100.0] + [20.0] * 3, np.float32)


class ObservationMode(enum.StrEnum):
    """What the agent observes besides navdata."""

    IMAGE = "image"  # the rendered front camera
    BOX = "box"      # the box sensor's detection (3.3), no rendering


Range = tuple[float, float] | None


@dataclass(frozen=True, kw_only=True)
class Randomization:
    """Domain randomisation, drawn from the environment's generator at each reset.

    Each range is ``(low, high)`` of a uniform draw, or None to keep the world's value.

    Attributes
    ----------
    light_scale : (float, float) or None
        Multiplies every light and the headlight.
    camera_gain : (float, float) or None
        Exposure gain of the rendered image.
    clothing : bool
        Random shirt and trousers colours for the target (grey, dark and bright alike).
    navdata_noise_level : (float, float) or None
        ``odometry_noise_level`` of the navdata (Experiment I's sigma per |v|).
    wind_mean_mps : (float, float) or None
        Magnitude of a steady wind from a random direction.
    wind_gust_sigma_mps : (float, float) or None
        Gust strength (Gauss-Markov, :class:`sim.pursuit_world.WindParams`).
    target_speed_mps : (float, float) or None
        The person's walking speed.

    The scene's textures (grass, planks, tiles, furniture colours) are drawn from the scene
    seed at every reset already.
    """

    light_scale: Range = (0.6, 1.4)
    camera_gain: Range = (0.7, 1.3)
    clothing: bool = True
    navdata_noise_level: Range = (0.0, 0.2)
    wind_mean_mps: Range = (0.0, 1.0)
    wind_gust_sigma_mps: Range = (0.0, 0.6)
    target_speed_mps: Range = (0.8, 1.6)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "clothing":
                if not isinstance(v, bool):
                    raise ValidationError(f"Randomization.clothing: expected true or false, "
                                          f"got {v!r}")
                continue
            if v is None:
                continue
            if isinstance(v, str) or not isinstance(v, Sequence) or len(v) != 2 or not all(
                    isinstance(x, (int, float)) and math.isfinite(x) and x >= 0 for x in v) \
                    or v[0] > v[1]:
                raise ValidationError(f"Randomization.{f.name}: expected (low, high) with "
                                      f"0 <= low <= high, or null; got {v!r}")
            object.__setattr__(self, f.name, (float(v[0]), float(v[1])))

    @classmethod
    def coerce(cls, value: object) -> Randomization | None:
        """None/False (off), True (the defaults), a mapping of fields, or an instance."""
        if value is None or value is False:
            return None
        if value is True:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            known = {f.name for f in fields(cls)}
            bad = sorted(set(value) - known)
            if bad:
                raise ValidationError(f"randomize: unknown field(s) {bad}; expected some of "
                                      f"{sorted(known)}")
            return cls(**value)  # type: ignore[arg-type]
        raise ValidationError(f"randomize: expected None, a bool, a mapping or a Randomization, "
                              f"got {value!r}")

    def apply(self, params: PursuitWorldParams, rng: np.random.Generator) -> PursuitWorldParams:
        """``params`` with this episode's draws."""
        def draw(r: Range, keep: float) -> float:
            return keep if r is None else float(rng.uniform(r[0], r[1]))

        out = replace(params, light_scale=draw(self.light_scale, params.light_scale),
                      camera_gain=max(1e-3, draw(self.camera_gain, params.camera_gain)))
        if self.clothing:
            grey = float(rng.uniform(0.1, 0.8))
            shirt = tuple(float(c) for c in (rng.uniform(0.05, 0.95, 3) if rng.uniform() < 0.6
                                             else np.full(3, grey) + rng.uniform(-0.04, 0.04, 3)))
            trousers = tuple(float(c) for c in rng.uniform(0.05, 0.6, 3))
            out = replace(out, person=replace(out.person, clothing=replace(
                out.person.clothing, shirt=shirt, trousers=trousers)))
        nav = replace(out.navdata, odometry_noise_level=draw(self.navdata_noise_level,
                                                             out.navdata.odometry_noise_level))
        mean = draw(self.wind_mean_mps, math.hypot(*out.wind.mean_mps))
        direction = float(rng.uniform(-math.pi, math.pi))
        wind = WindParams(mean_mps=(mean * math.cos(direction), mean * math.sin(direction)),
                          gust_sigma_mps=draw(self.wind_gust_sigma_mps, out.wind.gust_sigma_mps),
                          gust_tau_s=out.wind.gust_tau_s)
        path = replace(out.path, speed_mps=max(0.1, draw(self.target_speed_mps,
                                                         out.path.speed_mps)))
        return replace(out, navdata=nav, wind=wind, path=path)


def box_observation(box: Any, width: int, height: int) -> np.ndarray:
    """The box-mode observation ``(detected, u, v, w, h)``.

    Centre relative to the image centre, and size, each divided by the image side; zeros when
    nothing is detected.
    """
    if box is None:
        return np.zeros(5, np.float32)
    cu, cv = box.center
    return np.array([1.0, cu / width - 0.5, cv / height - 0.5, box.w / width, box.h / height],
                    np.float32)


def navdata_observation(sample: NavdataSample) -> np.ndarray:
    """The navdata observation ``(roll, pitch, yaw, altitude, vx, vy, vz)``, clipped.

    The bounds are :data:`NAVDATA_LOW` and :data:`NAVDATA_HIGH`.
    """
    nav = np.array([sample.roll_rad, sample.pitch_rad, sample.yaw_rad, sample.altitude_m,
                    sample.vx_mps, sample.vy_mps, sample.vz_mps])
    return np.clip(nav, NAVDATA_LOW, NAVDATA_HIGH).astype(np.float32)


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
    scene : {"park", "room", "corridor"} or None
        None: the scene of ``world``.
    path_kind : str or sequence of str
        The person's walk (see :func:`sim.human.make_path`); several: one is drawn from the
        environment's generator at each reset.
    image_size : (int, int)
        Observation image ``(width, height)``; the optics are the dissertation's simulation
        camera (f = 550 px at 640x480) scaled to it.
    observation : {"image", "box"}
        The rendered camera, or the box sensor's detection without rendering.
    truth : {"geometry", "labels"}
        How the reward's truth box is found in image mode: geometry (one render pass) or the
        exact label pass (two). The box mode always uses geometry.
    randomize : Randomization, mapping, bool or None
        Domain randomisation drawn at each reset (True: the defaults of
        :class:`Randomization`).
    drone : {"indoor", "outdoor"} or None
        The SDK's command limits; None: the drone of ``world``.
    world : sim.pursuit_world.PursuitWorldParams or None
        The base world (path length and speed, bystanders, occluders, noise, ...; the
        defaults when None); ``scene``, ``path_kind``, ``image_size``, ``truth`` and ``drone``
        are applied on top of it.
    desired_distance_m : float
        Distance the reward asks for.
    max_duration_s : float
        Episode time limit (truncation).
    centering_weight, distance_weight, control_weight : float
        Reward weights.
    desired_depression_rad : float
        Where the centring term wants the person: this angle below the optical axis (0: the
        image centre). The closed-loop controller frames the person 6 degrees low
        (:class:`algorithms.control.pursuit.PursuitControllerParams`), which keeps the drone
        above the person's centre, clear of benches and furniture.
    lost_penalty : float
        Reward of a frame without the person visible (negated).
    crash_penalty : float
        Charged once, at the step that crashes (0: the crash only ends the episode; a
        learner losing ``lost_penalty`` per frame may then prefer crashing to searching).
    command_latency_s : float
        Each action reaches the firmware this long after the frame it answers, rounded to
        whole frames (0: at once; the closed-loop scenarios fly with 0.1 s, the AR.Drone's
        video and command link). The held commands start as hover.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": SIM_CAMERA.fps}

    def __init__(self, render_mode: str | None = None, *, scene: str | None = "park",
                 path_kind: str | Sequence[str] = "straight",
                 image_size: tuple[int, int] = (320, 240),
                 observation: str = "image", truth: str = "geometry",
                 randomize: object = None, drone: str | None = "indoor",
                 world: PursuitWorldParams | None = None,
                 desired_distance_m: float = 4.0, max_duration_s: float = 30.0,
                 centering_weight: float = 1.0, distance_weight: float = 0.5,
                 control_weight: float = 0.05, lost_penalty: float = 1.0,
                 crash_penalty: float = 0.0, command_latency_s: float = 0.0,
                 desired_depression_rad: float = 0.0) -> None:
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
                ("lost_penalty", lost_penalty, NON_NEGATIVE),
                ("crash_penalty", crash_penalty, NON_NEGATIVE),
                ("command_latency_s", command_latency_s, NON_NEGATIVE),
                ("desired_depression_rad", desired_depression_rad, Interval(-1.0, 1.0))):
            check_number(name, value, interval)
        try:
            self.observation_mode = ObservationMode(observation)
            truth_source = TruthSource(truth)
        except ValueError:
            raise ValidationError(
                f"observation: expected one of {[m.value for m in ObservationMode]}; truth: one "
                f"of {[m.value for m in TruthSource]}; got {observation!r}, {truth!r}") from None
        presets = ArDroneParams.presets()
        if drone is not None and drone not in presets:
            raise ValidationError(f"drone: expected one of {sorted(presets)} or None, got "
                                  f"{drone!r}")
        if world is not None and not isinstance(world, PursuitWorldParams):
            raise ValidationError(f"world: expected a sim.pursuit_world.PursuitWorldParams or "
                                  f"None, got {type(world).__name__}")
        kinds = [path_kind] if isinstance(path_kind, str) else list(path_kind)
        try:
            self.path_kinds = tuple(PathKind(k) for k in kinds)
        except ValueError:
            self.path_kinds = ()
        if not self.path_kinds:
            raise ValidationError(f"path_kind: expected one or more of "
                                  f"{[k.value for k in PathKind]}, got {path_kind!r}")
        self.randomization = Randomization.coerce(randomize)
        w, h = int(image_size[0]), int(image_size[1])
        self.camera = SIM_CAMERA.scaled(w, h)
        base = PursuitWorldParams() if world is None else world
        try:
            self.world_params = replace(
                base, scene=base.scene if scene is None else scene,  # type: ignore[arg-type]
                path=replace(base.path, kind=self.path_kinds[0]), camera=self.camera,
                truth_source=truth_source, drone=base.drone if drone is None else presets[drone])
        except ValueError as exc:
            raise ValidationError(f"scene: {exc}") from None
        self.episode_params = self.world_params
        self.desired_distance_m = float(desired_distance_m)
        self.max_duration_s = float(max_duration_s)
        self.weights = (float(centering_weight), float(distance_weight), float(control_weight))
        self.lost_penalty = float(lost_penalty)
        self.crash_penalty = float(crash_penalty)
        self.desired_depression_rad = float(desired_depression_rad)
        self._target_row = self.camera.cy + self.camera.fy * math.tan(self.desired_depression_rad)
        self.command_latency_s = float(command_latency_s)
        self._latency_frames = round(self.command_latency_s * self.camera.fps)
        self._pending: deque[ArDroneCommand] = deque()
        self.metadata = {**self.metadata, "render_fps": self.camera.fps}
        if self.observation_mode is ObservationMode.IMAGE:
            first: dict[str, spaces.Space] = {"image": spaces.Box(0, 255, (h, w, 3),
                                                                  dtype=np.uint8)}
        else:  # detected flag, centre offset and size as fractions of the image side
            first = {"box": spaces.Box(np.array([0, -1, -1, 0, 0], np.float32),
                                       np.array([1, 1, 1, 2, 2], np.float32), dtype=np.float32)}
        self.observation_space = spaces.Dict({
            **first,
            # roll, pitch, yaw [rad]; altitude [m]; vx, vy, vz [m/s] (heading frame)
            "navdata": spaces.Box(NAVDATA_LOW, NAVDATA_HIGH, dtype=np.float32),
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
        params = self.world_params
        if len(self.path_kinds) > 1:
            kind = self.path_kinds[int(self.np_random.integers(len(self.path_kinds)))]
            params = replace(params, path=replace(params.path, kind=kind))
        if self.randomization is not None:
            params = self.randomization.apply(params, self.np_random)
        self.episode_params = params
        self._world = build_pursuit_world(params, np.random.SeedSequence(world_seed),
                                          render=self.observation_mode is ObservationMode.IMAGE)
        self._nav = np.zeros(7, np.float32)
        self._pending = deque([ArDroneCommand()] * self._latency_frames)
        obs, info = self._advance(ArDroneCommand())
        return obs, info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        """Hold ``action`` for one camera frame."""
        if self._world is None:
            raise ResetNeeded("PursuitEnv.step: call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        cmd = ArDroneCommand.from_array(a)
        if self._latency_frames:
            self._pending.append(cmd)
            cmd = self._pending.popleft()
        obs, info = self._advance(cmd)
        info["reward_control"] = -self.weights[2] * float(np.sum(np.clip(a, -1, 1) ** 2))
        terminated = bool(info["crashed"])
        info["reward_crash"] = -self.crash_penalty if terminated else 0.0
        reward = (info["reward_centering"] + info["reward_distance"] + info["reward_control"]
                  + info["reward_crash"])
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
        latest = None
        while True:
            sample, due = w.step(cmd)
            if sample is not None:
                latest = sample
            if due or w.crashed:
                break
        if latest is not None:  # the observation holds the frame's latest sample only
            self._nav = navdata_observation(latest)
        fr = w.frame()
        self._last_frame = fr
        t = fr.truth
        wc, wd, _ = self.weights
        if t.box is not None and t.visible_fraction > 0.3:
            cu, cv = t.box.center
            k = self.camera
            e = ((cu - k.cx) / (k.width / 2)) ** 2 + ((cv - self._target_row) / (k.height / 2)) ** 2
            centering = wc * (1.0 - min(1.0, e))
            dist = float(np.linalg.norm(t.target_drone_m[:2]))
            distance = -wd * min(1.0, ((dist - self.desired_distance_m)
                                       / self.desired_distance_m) ** 2)
        else:
            centering, distance = -self.lost_penalty, 0.0
        info = {
            "reward_centering": float(centering), "reward_distance": float(distance),
            "reward_control": 0.0, "reward_crash": 0.0, "t_s": fr.t_s, "crashed": bool(t.crashed),
            "target_world_m": t.target_world_m.copy(),
            "target_velocity_world_mps": t.target_velocity_world_mps.copy(),
            "target_drone_m": t.target_drone_m.copy(),
            "drone_position_m": t.world_from_drone.translation.copy(),
            "drone_yaw_rad": math.atan2(t.world_from_drone.rotation[1, 0],
                                        t.world_from_drone.rotation[0, 0]),
            "box": None if t.box is None else np.array(t.box.xyxy),
            "visible_fraction": t.visible_fraction, "in_view": t.in_view,
        }
        if self.observation_mode is ObservationMode.BOX:
            info["sensor_box"] = None if fr.sensor_box is None else np.array(fr.sensor_box.xyxy)
            k = self.camera
            return {"box": box_observation(fr.sensor_box, k.width, k.height),
                    "navdata": self._nav.copy()}, info
        assert fr.rgb is not None
        return {"image": fr.rgb, "navdata": self._nav.copy()}, info


class PolicyObservation(gym.Wrapper):
    """A box-mode :class:`PursuitEnv` seen as :func:`algorithms.control.learned.policy_input`.

    The observation becomes one float vector of
    :data:`algorithms.control.learned.POLICY_INPUT_SIZE` values (the box, navdata without the
    yaw, the previous action), what a learning library's plain multilayer-perceptron policy
    takes and what :class:`algorithms.control.learned.MlpPolicy` flies in the closed loop.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        inner = env.unwrapped
        if not isinstance(inner, PursuitEnv) or \
                inner.observation_mode is not ObservationMode.BOX:
            raise ValidationError("PolicyObservation: expected a PursuitEnv with "
                                  "observation='box'")
        self.observation_space = spaces.Box(-np.inf, np.inf, (POLICY_INPUT_SIZE,), np.float32)
        self._last = np.zeros(4, np.float32)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict]:
        """Reset the environment; the previous action starts at zero."""
        obs, info = self.env.reset(**kwargs)
        self._last = np.zeros(4, np.float32)
        return policy_input(obs["box"], obs["navdata"], self._last), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Step the environment; the action becomes part of the next observation."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._last = np.asarray(action, np.float32).ravel()  # policy_input clips it
        return (policy_input(obs["box"], obs["navdata"], self._last), float(reward), terminated,
                truncated, info)
