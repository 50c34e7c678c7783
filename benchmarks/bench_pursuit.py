"""Pursuit world speed: a 60 s ``pursuit-outdoor-park`` flight, rendered and physics-only.

Run: ``python benchmarks/bench_pursuit.py [--duration 60] [--repeats 1] [--out FILE.json]``.

Each figure is the median of ``--repeats`` flights (default 1: a flight is long) after one
untimed warm-up flight of 1 s of the same kind (imports, GL context, MuJoCo compilation).

- rendered: 640x480 front camera at 20 fps (colour + scene depth + target-alone pass), the
  scripted follower, navdata; no recording written (encoding excluded);
- box sensor: the same flight in box-sensor mode (no rendering): physics, firmware, navdata, and
  at 20 fps the truth, ray-cast visibility and the noisy box;
- physics only: MuJoCo steps + the firmware loop + navdata + the follower, no camera frames.
Goal (issue 3): rendered <= 60 s wall time for the 60 s flight; physics >= 50x real time.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _report import add_repeats, emit, machine, machine_info, summary_row

from scenarios.registry import resolve
from scenarios.runner import resolve_config
from scenarios.runners.pursuit import make_pursuer
from sim.flight import fly
from sim.pursuit_world import build_pursuit_world


def flight(duration: float, render: bool) -> dict:
    config, seed = resolve_config(resolve("pursuit-outdoor-park"),
                                  [f"flight.duration_s={duration}", "mode=" + ("rendered" if render
                                                                        else "box")])
    params = config.flight.world
    world_ss, pursuer_ss = np.random.SeedSequence(seed).spawn(2)
    t0 = time.perf_counter()
    world = build_pursuit_world(params, world_ss, render=render)
    build = time.perf_counter() - t0
    pursuer = make_pursuer(config.flight, np.random.default_rng(pursuer_ss))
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
    params = config.flight.world
    world_ss, pursuer_ss = np.random.SeedSequence(seed).spawn(2)
    world = build_pursuit_world(params, world_ss, render=False)
    pursuer = make_pursuer(config.flight, np.random.default_rng(pursuer_ss))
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


def _median_run(fn, duration: float, repeats: int) -> dict:
    """``fn(1 s)`` untimed, then the run of ``repeats`` runs of ``fn(duration)`` with the median
    wall time (all walls listed)."""
    fn(min(1.0, duration))
    runs = sorted((fn(duration) for _ in range(repeats)), key=lambda r: r["wall_s"])
    best = runs[(len(runs) - 1) // 2]
    return {**best, "wall_s_median": round(statistics.median(r["wall_s"] for r in runs), 3),
            "wall_s_all": [r["wall_s"] for r in runs], "repeats": repeats, "warmup": 1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=60.0)
    add_repeats(ap, 1)
    ap.add_argument("--out")
    args = ap.parse_args()
    d, n = args.duration, args.repeats
    res = {"machine": machine(), "machine_info": machine_info(),
           "rendered_640x480_20fps": _median_run(lambda s: flight(s, True), d, n),
           "box_sensor_flight": _median_run(lambda s: flight(s, False), d, n),
           "physics_only": _median_run(physics_only, d, n)}
    res["summary"] = [
        summary_row(f"pursuit flight, {key}", ours="sim.flight", peer=None,
                    ours_s=res[key]["wall_s_median"], peer_s=None,
                    input=f"pursuit-outdoor-park {d:g} s simulated (s per flight)",
                    resolution="640x480" if key.startswith("rendered") else "",
                    note=f"real-time factor {res[key]['real_time_factor']}; no peer")
        for key in ("rendered_640x480_20fps", "box_sensor_flight", "physics_only")]
    emit(res, args.out)


if __name__ == "__main__":
    main()
