"""``testbed rl train``: the learning baseline of the pursuit family (issue 25, item 5).

Trains stable-baselines3's PPO (Schulman et al., 2017) on ``testbed/Pursuit-v0`` with the box
sensor's observation (3.3: no rendering, so it trains in minutes on two cores), flattened by
:class:`sim.pursuit_env.PolicyObservation`, and writes a model folder:

- ``policy.npz``: the deterministic actor and its observation normalisation, for
  :class:`algorithms.control.learned.MlpPolicy` (NumPy only: flying it needs no PyTorch);
- ``ppo_model.zip`` and ``vec_normalize.pkl``: stable-baselines3's own files, to go on training;
- ``training.json``: hyperparameters, steps, seeds, scenes, wall time, machine and library
  versions, and the learning curve (also ``learning_curve.png``).

The training worlds are the closed-loop scenarios' (``pursuit-closed-loop-park``, ``-room``,
``-corridor``: the same path lengths and speeds, bystanders, drone limits, camera and
frame-to-command latency; the reward asks for the controller's desired distance and its
framing of the person, 6 degrees below the optical axis), every walk kind drawn at random per
episode, with the environment's
domain randomisation (light, clothing, wind and gusts, navdata noise, walking speed). The
worlds come from the training environments' own generators, seeded by ``--seed``: never the
scenarios' seeds, so the closed-loop evaluation (``testbed run pursuit-closed-loop-* --set
flight.pursuer=learned``, the sweep ``pursuit-closed-loop-learned``) flies worlds the policy has
not seen.

Requires the ``rl`` extra (``pip install -e ".[rl]"``: stable-baselines3 and PyTorch).
"""

from __future__ import annotations

import functools
import json
import platform
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from algorithms.checks import (
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    Interval,
    validated,
)
from algorithms.control.learned import POLICY_INPUT_NAMES, MlpPolicy
from algorithms.errors import TestbedError
from scenarios.config import ConfigError
from scenarios.outputs import output_folder
from scenarios.runner import Progress, cpu_model

__all__ = ["RL_INSTALL", "PpoConfig", "RlUnavailable", "TrainResult", "train_ppo",
           "training_env_specs"]

#: How to install what training needs.
RL_INSTALL = ('pip install -e ".[rl]" (stable-baselines3 and PyTorch; on a machine without a '
              'GPU, install the CPU build of torch first: pip install torch --index-url '
              'https://download.pytorch.org/whl/cpu)')

#: The closed-loop scenarios whose worlds the policy trains in.
CLOSED_LOOP_SCENARIOS = ("pursuit-closed-loop-park", "pursuit-closed-loop-room",
                         "pursuit-closed-loop-corridor")


class RlUnavailable(TestbedError, ImportError):
    """stable-baselines3 or PyTorch is not installed."""


@dataclass(frozen=True, kw_only=True)
@validated(timesteps=POSITIVE_INT, n_envs=POSITIVE_INT, n_steps=Interval(2, integer=True),
           batch_size=Interval(2, integer=True), n_epochs=POSITIVE_INT,
           learning_rate=POSITIVE, gamma=Interval(0.0, 1.0, low_open=True),
           gae_lambda=Interval(0.0, 1.0, low_open=True), clip_range=POSITIVE,
           ent_coef=NON_NEGATIVE, vf_coef=POSITIVE, max_grad_norm=POSITIVE,
           net_arch=POSITIVE_INT, log_std_init=Interval(-5.0, 2.0),
           centering_weight=NON_NEGATIVE, distance_weight=NON_NEGATIVE,
           control_weight=NON_NEGATIVE, lost_penalty=NON_NEGATIVE, crash_penalty=NON_NEGATIVE,
           seed=NON_NEGATIVE_INT, torch_threads=POSITIVE_INT)
class PpoConfig:
    """PPO's settings for ``testbed rl train`` (stable-baselines3's names and meanings).

    The defaults are stable-baselines3's PPO defaults (themselves those of Schulman et al.'s
    continuous-control runs) except where the attribute says; the reward's terms were chosen
    on the closed-loop scenarios' development seeds 0-4 (the controller's tuning seeds), never
    on the evaluation seeds 100-109. With these defaults ``testbed rl train`` reproduces the
    shipped policy, ``scenarios/params/pursuit_ppo_box.npz``.

    Attributes
    ----------
    timesteps : int
        Environment steps (camera frames, 20 per simulated second) in all.
    n_envs : int
        Environments stepped together (two per scene by default).
    subprocess : bool
        Step each environment in a process of its own (stable-baselines3's ``SubprocVecEnv``,
        spawned) instead of all in this one (``DummyVecEnv``).
    n_steps : int
        Steps per environment per rollout (SB3: 2048; here 512 x 6 environments).
    batch_size, n_epochs, learning_rate, gamma, gae_lambda, clip_range, ent_coef, vf_coef,
    max_grad_norm : float or int
        PPO's (SB3's defaults; ``batch_size`` 256 instead of 64 for the larger rollout).
    net_arch : tuple of int
        Hidden layers of the actor and of the critic (SB3: 64, 64).
    activation : {"tanh", "relu"}
        Of the hidden layers (SB3: tanh).
    log_std_init : float
        Initial log standard deviation of the Gaussian policy (SB3: 0; -0.5 here: a command
        noise of 0.6 instead of 1, most of the command range already).
    centering_weight, distance_weight, control_weight, lost_penalty : float
        The reward's terms (:class:`sim.pursuit_env.PursuitEnv`: centring of the person in the
        image, squared distance error to the scenario's desired distance, squared commands, a
        frame without the person); the environment's defaults but ``distance_weight`` (2
        instead of 0.5: at 0.5 the policy kept the person in view from 6-9 m).
    crash_penalty : float
        Reward charged at a crash (:class:`sim.pursuit_env.PursuitEnv`; 0 would let a policy
        that loses the person end the episode instead of searching). 600, the lost penalty of
        30 s: of 200 and 600, the one with fewer crashes on the development seeds (the choice
        of the reward terms is recorded in ``docs/results/pursuit-learning.md``).
    randomize : bool
        The environment's domain randomisation (:class:`sim.pursuit_env.Randomization`).
    scenarios : tuple of str
        The closed-loop scenarios whose worlds are trained in.
    seed : int
        PPO's and the training environments' seed.
    torch_threads : int
        PyTorch's threads (1: the environments keep the other core).
    """

    timesteps: int = 300_000
    n_envs: int = 6
    subprocess: bool = False
    n_steps: int = 512
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (64, 64)
    activation: str = "tanh"
    log_std_init: float = -0.5
    centering_weight: float = 1.0
    distance_weight: float = 2.0
    control_weight: float = 0.05
    lost_penalty: float = 1.0
    crash_penalty: float = 600.0
    randomize: bool = True
    scenarios: tuple[str, ...] = CLOSED_LOOP_SCENARIOS
    seed: int = 0
    torch_threads: int = 1

    def __post_init__(self) -> None:
        if not self.net_arch:
            raise ConfigError("net_arch: expected one or more layer widths >= 1")
        if self.activation not in ("tanh", "relu"):
            raise ConfigError(f"activation: expected 'tanh' or 'relu', got "
                              f"{self.activation!r}")
        if not self.scenarios:
            raise ConfigError("scenarios: expected one or more closed-loop scenarios")


@dataclass(frozen=True)
class EnvSpec:
    """One training environment: a closed-loop scenario's world and timing."""

    scenario: str
    world: Any            # sim.pursuit_world.PursuitWorldParams
    path_kinds: tuple[str, ...]
    desired_distance_m: float
    desired_depression_rad: float
    latency_s: float
    duration_s: float


def training_env_specs(scenarios: Sequence[str]) -> list[EnvSpec]:
    """The training worlds of the closed-loop scenarios (their resolved configurations)."""
    from scenarios.registry import resolve
    from scenarios.runner import resolve_config
    from scenarios.runners.pursuit import PursuerKind, PursuitConfig

    out = []
    for name in scenarios:
        cfg, _ = resolve_config(resolve(name))
        if not isinstance(cfg, PursuitConfig) or cfg.flight.pursuer is not PursuerKind.CLOSED_LOOP:
            raise ConfigError(f"scenarios: {name} is not a closed-loop pursuit scenario")
        world = cfg.flight.world
        kinds = tuple(str(k) for k in cfg.path_mix) or (str(world.path.kind),)
        ctl = cfg.flight.controller
        out.append(EnvSpec(name, world, kinds, ctl.desired_distance_m, ctl.desired_depression_rad,
                           cfg.flight.latency_s, cfg.flight.duration_s))
    return out


def _make_env(spec: EnvSpec, config: PpoConfig) -> Any:
    """A flattened box-mode environment in ``spec``'s world (module level: spawn-safe)."""
    from sim.pursuit_env import PolicyObservation, PursuitEnv

    cam = spec.world.camera
    env = PursuitEnv(scene=None, path_kind=spec.path_kinds, observation="box", drone=None,
                     world=spec.world, image_size=(cam.width, cam.height),
                     randomize=config.randomize, desired_distance_m=spec.desired_distance_m,
                     max_duration_s=spec.duration_s, centering_weight=config.centering_weight,
                     distance_weight=config.distance_weight,
                     control_weight=config.control_weight, lost_penalty=config.lost_penalty,
                     crash_penalty=config.crash_penalty, command_latency_s=spec.latency_s,
                     desired_depression_rad=spec.desired_depression_rad)
    return PolicyObservation(env)


def _import_sb3() -> tuple[Any, Any]:
    try:
        import stable_baselines3
        import torch
    except ImportError as exc:
        raise RlUnavailable(f"testbed rl needs stable-baselines3 and PyTorch ({exc.name} is "
                            f"missing): {RL_INSTALL}") from None
    return stable_baselines3, torch


def export_policy(model: Any, venv: Any, metadata: dict) -> MlpPolicy:
    """The deterministic actor of an SB3 PPO ``MlpPolicy`` and ``venv``'s normalisation."""
    import torch

    pol = model.policy
    linears = [m for m in pol.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    linears.append(pol.action_net)
    act = "tanh" if any(isinstance(m, torch.nn.Tanh) for m in pol.mlp_extractor.policy_net) \
        else "relu"
    space = model.action_space
    return MlpPolicy(weights=tuple(m.weight.detach().cpu().double().numpy() for m in linears),
                     biases=tuple(m.bias.detach().cpu().double().numpy() for m in linears),
                     activation=act, obs_mean=venv.obs_rms.mean, obs_var=venv.obs_rms.var,
                     obs_clip=float(venv.clip_obs), obs_eps=float(venv.epsilon),
                     action_low=space.low, action_high=space.high, metadata=metadata)


@dataclass(frozen=True)
class TrainResult:
    """What ``rl train`` wrote."""

    out_dir: Path
    meta: dict = field(default_factory=dict)


def _machine() -> str:
    """The machine the training ran on: architecture, CPU model, cores, Python."""
    import os

    return f"{platform.machine()}, {cpu_model()}, {os.cpu_count()} cores, " \
           f"Python {platform.python_version()}"


def train_ppo(config: PpoConfig, out: str | Path, *, force: bool = False,
              progress: Progress | None = None) -> TrainResult:
    """``testbed rl train``: train PPO and write the model folder (module docstring).

    The folder is written atomically; ``out`` may be absent, empty, or an earlier ``rl train``
    folder (of another configuration: replaced only with ``force``), never another folder.
    """
    sb3, torch = _import_sb3()
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import (
        DummyVecEnv,
        SubprocVecEnv,
        VecMonitor,
        VecNormalize,
    )

    specs = training_env_specs(config.scenarios)
    with output_folder(out, "rl-train", force=force, identity=asdict(config)) as tmp:
        torch.set_num_threads(config.torch_threads)
        fns = [functools.partial(_make_env, specs[i % len(specs)], config)
               for i in range(config.n_envs)]
        venv_raw: Any = SubprocVecEnv(fns, start_method="spawn") if config.subprocess \
            else DummyVecEnv(fns)
        venv = VecNormalize(VecMonitor(venv_raw), norm_obs=True, norm_reward=True,
                            clip_obs=10.0, gamma=config.gamma)
        activation = torch.nn.Tanh if config.activation == "tanh" else torch.nn.ReLU
        hyper = {k: v for k, v in asdict(config).items()
                 if k not in ("scenarios", "torch_threads", "subprocess")}
        model = PPO("MlpPolicy", venv, n_steps=config.n_steps, batch_size=config.batch_size,
                    n_epochs=config.n_epochs, learning_rate=config.learning_rate,
                    gamma=config.gamma, gae_lambda=config.gae_lambda,
                    clip_range=config.clip_range, ent_coef=config.ent_coef,
                    vf_coef=config.vf_coef, max_grad_norm=config.max_grad_norm,
                    policy_kwargs={"net_arch": {"pi": list(config.net_arch),
                                                "vf": list(config.net_arch)},
                                   "activation_fn": activation,
                                   "log_std_init": config.log_std_init},
                    seed=config.seed, device="cpu", verbose=0)
        curve: list[dict] = []
        t0 = time.perf_counter()

        class _Curve(BaseCallback):  # type: ignore[misc]
            def _on_step(self) -> bool:
                return True

            def _on_rollout_end(self) -> None:
                eps = list(self.model.ep_info_buffer)
                row = {"timesteps": int(self.num_timesteps),
                       "wall_s": round(time.perf_counter() - t0, 1),
                       "episodes": len(eps),
                       "episode_reward_mean": float(np.mean([e["r"] for e in eps]))
                       if eps else None,
                       "episode_length_mean": float(np.mean([e["l"] for e in eps]))
                       if eps else None}
                curve.append(row)
                if progress is not None:  # the curve is in training.json
                    progress(min(self.num_timesteps, config.timesteps), config.timesteps,
                             "training PPO")

        try:
            model.learn(total_timesteps=config.timesteps, callback=_Curve())
        finally:
            venv.close()
        wall = time.perf_counter() - t0
        meta = {
            "algorithm": "PPO (stable-baselines3 MlpPolicy, VecNormalize of observations and "
                         "rewards)",
            "input": list(POLICY_INPUT_NAMES),
            "observation": "box sensor (3.3) + navdata without yaw + previous action "
                           "(algorithms.control.learned.policy_input)",
            "hyperparameters": hyper,
            "timesteps": int(model.num_timesteps),
            "train_wall_s": round(wall, 1),
            "scenes": [{"scenario": s.scenario, "scene": str(s.world.scene),
                        "path_kinds": list(s.path_kinds), "latency_s": s.latency_s,
                        "desired_distance_m": s.desired_distance_m} for s in specs],
            "seeds": (f"PPO seed {config.seed}; training worlds from the environments' "
                      f"generators seeded {config.seed}..{config.seed + config.n_envs - 1} "
                      "(never the closed-loop scenarios' seeds)"),
            "machine": _machine(),
            "subprocess": config.subprocess, "torch_threads": config.torch_threads,
            "versions": {"stable_baselines3": sb3.__version__, "torch": torch.__version__,
                         "numpy": np.__version__},
            "learning_curve": curve,
        }
        policy = export_policy(model, venv, meta)
        policy.save(tmp / "policy.npz")
        model.save(tmp / "ppo_model.zip")
        venv.save(str(tmp / "vec_normalize.pkl"))
        (tmp / "training.json").write_text(json.dumps(meta, indent=1) + "\n")
        _plot_curve(curve, tmp / "learning_curve.png")
    return TrainResult(Path(out), meta)


def _plot_curve(curve: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from scenarios.runner import save_figure

    pts = [(c["timesteps"], c["episode_reward_mean"]) for c in curve
           if c["episode_reward_mean"] is not None]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if pts:
        x, y = zip(*pts)
        ax.plot(x, y, color="C0")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode reward (mean of the last 100)")
    ax.set_title("PPO on testbed/Pursuit-v0, box observation", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
