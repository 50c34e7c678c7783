"""``testbed/Pursuit-v0`` throughput: steps/s and x real time per observation mode and vector size.

Run: ``python benchmarks/bench_env.py [--steps 600] [--scenes park,corridor]
[--sizes 1,2] [--out FILE.json]``.

One environment step is one camera frame (20 fps, so 20 steps/s is real time). Each case builds
the environment (``gymnasium.make`` for one, ``gymnasium.make_vec(..., vectorization_mode="async",
vector_kwargs={"context": "spawn"})`` for more), resets it once untimed (process start, GL
contexts, MuJoCo compilation), then times ``--steps`` steps of every sub-environment under
random actions, episode resets included (the world is rebuilt at each reset). Modes, same run:

- ``image-labels``: 64x48 image observation with the exact label pass for the reward's truth
  (what the environment did before: two render passes per step);
- ``image``: 64x48 image observation, truth from geometry (one render pass);
- ``image-fine-ground``: the same with the ground drawn on the 0.1 m render grid of full-size
  cameras instead of the small-camera level of detail (``PursuitWorldParams.ground_grid_m``;
  what the image mode rendered before that level of detail);
- ``image-randomized``: the same with :class:`sim.pursuit_env.Randomization` defaults;
- ``box``: box-sensor observation, no rendering.

Goals (the autonomous-pursuit issue): >= 10x real time with 64x48 image observations over a
2-process vector env, >= 50x with box-sensor observations. gym-pybullet-drones reports 10.8x
for one drone with a 64x48 camera and 15.5x without (its README).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from _report import emit, machine, machine_info, summary_row

import sim  # noqa: F401  (registers testbed/Pursuit-v0)
from sim.pursuit_world import GROUND_GRID_M, PursuitWorldParams

MODES = {
    "image-labels": dict(observation="image", truth="labels"),
    "image": dict(observation="image"),
    "image-fine-ground": dict(observation="image",
                              world=PursuitWorldParams(ground_grid_m=GROUND_GRID_M)),
    "image-randomized": dict(observation="image", randomize=True),
    "box": dict(observation="box"),
}
FPS = 20.0


def run_case(mode: str, scene: str, n_envs: int, steps: int, seed: int) -> dict:
    kw = dict(MODES[mode], scene=scene, image_size=(64, 48), path_kind="random")
    t0 = time.perf_counter()
    if n_envs == 1:
        env = gym.make("testbed/Pursuit-v0", **kw)
        space = env.action_space
    else:
        env = gym.make_vec("testbed/Pursuit-v0", num_envs=n_envs, vectorization_mode="async",
                           vector_kwargs={"context": "spawn"}, **kw)
        space = env.action_space
    env.reset(seed=seed)
    start_s = time.perf_counter() - t0
    space.seed(seed)
    episodes = 0
    t1 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(space.sample())
        if n_envs == 1:
            if term or trunc:
                episodes += 1
                env.reset()
        else:
            episodes += int(np.sum(np.logical_or(term, trunc)))  # autoreset in the workers
    wall = time.perf_counter() - t1
    env.close()
    rate = steps * n_envs / wall
    return {"mode": mode, "scene": scene, "envs": n_envs, "steps_per_env": steps,
            "wall_s": round(wall, 3), "start_s": round(start_s, 3), "episodes_ended": episodes,
            "steps_per_s": round(rate, 1), "x_real_time": round(rate / FPS, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=600, help="steps per sub-environment")
    ap.add_argument("--scenes", default="park,room,corridor")
    ap.add_argument("--sizes", default="1,2", help="vector sizes (1 = a plain env)")
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out")
    args = ap.parse_args()
    modes = [m for m in args.modes.split(",") if m]
    bad = sorted(set(modes) - set(MODES))
    if bad:
        ap.error(f"--modes: unknown {bad}; expected some of {sorted(MODES)}")
    scenes = [s for s in args.scenes.split(",") if s]
    bad = sorted(set(scenes) - {"park", "room", "corridor"})
    if bad:
        ap.error(f"--scenes: unknown {bad}; expected some of park, room, corridor")
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s]
    except ValueError:
        ap.error(f"--sizes: expected integers separated by commas, got {args.sizes!r}")
    if not sizes or min(sizes) < 1 or args.steps < 1:
        ap.error("--sizes and --steps must be positive")
    cases = [run_case(m, s, n, args.steps, args.seed) for s in scenes for m in modes
             for n in sizes]
    res = {"machine": machine(), "machine_info": machine_info(), "image_size": [64, 48],
           "fps": FPS, "cases": cases}
    res["summary"] = [
        summary_row(f"Pursuit-v0 {c['mode']}, {c['scene']}, {c['envs']} env(s)",
                    ours="sim.pursuit_env", peer=None,
                    ours_s=round(1.0 / c["steps_per_s"], 5), peer_s=None,
                    input=f"{c['steps_per_env']} steps per env, random actions (s per step)",
                    resolution="64x48" if c["mode"] != "box" else "",
                    note=f"{c['x_real_time']}x real time; gym-pybullet-drones 10.8x (64x48 "
                         "camera) / 15.5x (none), from its README")
        for c in cases]
    emit(res, args.out)


if __name__ == "__main__":
    main()
