"""Pineapple field render speed: each layout, one 720x480 RGB frame and one 640x480 RGB-D frame.

Run: ``python benchmarks/bench_field.py [--repeats N] [--seed S] [--out FILE.json]``.

Each timing is the median of ``repeats`` calls of :meth:`sim.field.FieldWorld.render` at one pose
(after a warm-up call that creates the GL context):

- ``rgb_720x480``: the ground robot's camera (:meth:`FieldCameraParams.robot`): colour pass plus
  the label/depth pass that gives the ground truth;
- ``rgbd_640x480``: the Carmine 1.09 (:meth:`FieldCameraParams.carmine`): the same two passes
  plus :func:`sim.depth_noise.carmine_depth_noise` (timed alone as ``depth_noise_640x480``).

The rows field is the default 4 rows x 8 mature plants; the mock field is 6.3.1's bed. Build
times (procedural meshes and textures, MjSpec compile) are reported once. Goal (issue): a 720x480
row frame well under 0.5 s on the CPU renderer.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _report import add_repeats, emit, machine, machine_info, median_time, summary_row

from sim.depth_noise import carmine_depth_noise
from sim.field import (
    FieldCameraParams,
    FieldParams,
    build_field,
    handheld_poses,
    row_poses,
)


def _median_ms(fn, repeats: int) -> dict:
    # the warm-up call creates the GL context and uploads the textures
    return median_time(fn, repeats).as_dict("ms", 2)


def layout(name: str, seed: int, repeats: int) -> dict:
    params = FieldParams() if name == "rows" else FieldParams.mock()
    t0 = time.perf_counter()
    world = build_field(params, seed)
    build_s = time.perf_counter() - t0
    robot, carmine = FieldCameraParams.robot(), FieldCameraParams.carmine()
    if name == "rows":
        pose_rgb = row_poses(world, 1, robot, 51)[50]
        pose_rgbd = row_poses(world, 1, carmine, 51, exclusive=False)[50]
    else:
        poses = handheld_poses(world, carmine, 100, np.random.default_rng(seed))
        pose_rgb = pose_rgbd = poses[10]
    rng = np.random.default_rng(0)
    try:
        rgb = _median_ms(lambda: world.render(pose_rgb, robot), repeats)
        rgbd = _median_ms(lambda: world.render(pose_rgbd, carmine, rng=rng), repeats)
        frame = world.render(pose_rgbd, carmine, rng=rng)
        noise = _median_ms(lambda: carmine_depth_noise(frame.depth_true_m, frame.labels, rng,
                                                       carmine.depth_noise), repeats)
    finally:
        world.close()
    return {"plants": len(world.plants), "fruits": len(world.fruits),
            "geoms": int(world.scene.model.ngeom), "light": world.light.kind,
            "build_s": round(build_s, 3), "rgb_720x480": rgb, "rgbd_640x480": rgbd,
            "depth_noise_640x480": noise}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    add_repeats(ap, 15)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out")
    args = ap.parse_args()
    res: dict = {"machine": machine(), "machine_info": machine_info(),
                 "rows": layout("rows", args.seed, args.repeats),
                 "mock": layout("mock", args.seed, args.repeats)}
    res["summary"] = [
        summary_row(f"field render, {name} layout, {key.split('_')[0]}", ours="sim.field",
                    peer=None, ours_s=res[name][key]["median_ms"] / 1000, peer_s=None,
                    input="one pose (s per frame)", resolution=key.split("_")[1],
                    note="no peer: MuJoCo is the renderer")
        for name in ("rows", "mock") for key in ("rgb_720x480", "rgbd_640x480")]
    emit(res, args.out)


if __name__ == "__main__":
    main()
