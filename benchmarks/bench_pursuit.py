"""Pursuit world speed: a 60 s ``pursuit-outdoor-park`` flight, rendered and physics-only.

Run: ``python benchmarks/bench_pursuit.py [--duration 60] [--out FILE.json]``.

- rendered: 640x480 front camera at 20 fps (colour + scene depth + target-alone pass), the
  scripted follower, navdata; no recording written (encoding excluded);
- box sensor: the same flight in box-sensor mode (no rendering): physics, firmware, navdata, and
  at 20 fps the truth, ray-cast visibility and the noisy box;
- physics only: MuJoCo steps + the firmware loop + navdata + the follower, no camera frames.
Goal (issue 3): rendered <= 60 s wall time for the 60 s flight; physics >= 50x real time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _report import emit, machine  # noqa: E402  (benchmarks/ helper)

from scenarios.pursuit import make_pursuer, world_params
from scenarios.registry import resolve
from scenarios.runner import resolve_config
from sim.flight import fly
from sim.pursuit_world import build_pursuit_world


def flight(duration: float, render: bool) -> dict:
    config, seed = resolve_config(resolve("pursuit-outdoor-park"),
                                  [f"duration_s={duration}", "mode=" + ("rendered" if render
                                                                        else "box")])
    params = world_params(config)
    world_ss, pursuer_ss = np.random.SeedSequence(seed).spawn(2)
    t0 = time.perf_counter()
    world = build_pursuit_world(params, world_ss, render=render)
    build = time.perf_counter() - t0
    pursuer = make_pursuer(config, params, np.random.default_rng(pursuer_ss))
    t1 = time.perf_counter()
    log = fly(world, pursuer, duration)
    wall = time.perf_counter() - t1
    world.close()
    return {"sim_s": duration, "wall_s": round(wall, 3), "build_s": round(build, 3),
            "real_time_factor": round(duration / wall, 2), "frames": len(log.frames),
            "navdata": len(log.navdata), "crashed": log.crashed_at_s is not None,
            "ms_per_frame": round(1000 * wall / max(1, len(log.frames)), 2)}


def physics_only(duration: float) -> dict:
    config, seed = resolve_config(resolve("pursuit-outdoor-park"), ["mode=box"])
    params = world_params(config)
    world_ss, pursuer_ss = np.random.SeedSequence(seed).spawn(2)
    world = build_pursuit_world(params, world_ss, render=False)
    pursuer = make_pursuer(config, params, np.random.default_rng(pursuer_ss))
    steps = round(duration * params.drone.control_hz)
    t1 = time.perf_counter()
    for _ in range(steps):
        st = world.last_state
        p_t, v_t = world.target_state_fast()
        cmd = pursuer.command(world.time_s, world.drone_position(), st.yaw_rad,
                              st.velocity_world_mps, p_t, v_t)
        world.step(cmd)
    wall = time.perf_counter() - t1
    return {"sim_s": duration, "wall_s": round(wall, 3),
            "real_time_factor": round(duration / wall, 2),
            "us_per_control_step": round(1e6 * wall / steps, 2), "crashed": world.crashed}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--out")
    args = ap.parse_args()
    res = {"machine": machine(),
           "rendered_640x480_20fps": flight(args.duration, True),
           "box_sensor_flight": flight(args.duration, False),
           "physics_only": physics_only(args.duration)}
    emit(res, args.out)


if __name__ == "__main__":
    main()
