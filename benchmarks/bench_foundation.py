"""Foundation timings: one 640x480 RGB + depth + label frame, and one physics step.

Run: ``python benchmarks/bench_foundation.py [--repeats N] [--out FILE.json]``.

Rendering uses the ``rgbd-orbit`` table-top scene (no shadows, as the scenarios render) and, for
comparison, the same frame with shadows on. Physics: the same scene (static geometry, a mocap
rig) and a scene of 12 free boxes resting in contact on a floor, at the default 5 ms step.
"""

from __future__ import annotations

import argparse
import platform

import mujoco
import numpy as np
from _report import add_repeats, emit, machine_info, median_time, summary_row

from sim.orbit_scene import OrbitSceneParams, build_orbit_scene, look_at
from sim.render import Renderer, RenderOptions
from sim.scene import SceneBuilder


def _timeit(fn, repeats):
    return median_time(fn, repeats).as_dict("ms", 4)


def contact_scene():
    b = SceneBuilder("boxes", labels=["floor", "box"])
    b.add_geom(b.world, name="floor", label="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
               size=[2, 2, 0.1])
    for i in range(12):
        body = b.add_body(b.world, name=f"box{i}", pos=[0.25 * (i % 4), 0.25 * (i // 4), 0.05])
        body.add_freejoint(name=f"box{i}_free")
        b.add_geom(body, name=f"box{i}_geom", label="box", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[0.05, 0.05, 0.05], mass=0.2)
    s = b.compile()
    s.step(200)  # settle into resting contact
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    add_repeats(ap, 30)
    ap.add_argument("--out")
    args = ap.parse_args()

    scene = build_orbit_scene(OrbitSceneParams(), np.random.default_rng(1))
    scene.place_camera_rig("rig", "rgbd", look_at([1.6, 0.0, 0.9], [0, 0, 0.1]))
    res = {"machine": f"{platform.node()} {platform.processor() or platform.machine()}, "
                      f"MuJoCo {mujoco.__version__}, MUJOCO_GL=egl (Mesa)",
           "machine_info": machine_info()}
    with Renderer(scene, 640, 480) as r:
        res["render_640x480_rgb_depth_labels"] = _timeit(lambda: r.render("rgbd"), args.repeats)
        res["render_640x480_rgb_only"] = _timeit(lambda: r.render_rgb("rgbd"), args.repeats)
        res["render_640x480_depth_labels_only"] = _timeit(
            lambda: r.render_depth_labels("rgbd"), args.repeats)
    scene.model.light_castshadow[:] = 1  # the scenario's light casts none; measure the cost
    with Renderer(scene, 640, 480, RenderOptions(shadows=True)) as r:
        res["render_640x480_rgb_depth_labels_shadows"] = _timeit(lambda: r.render("rgbd"),
                                                                 args.repeats)
    n = 2000

    def per_step_us(s):
        t = _timeit(lambda: s.step(n), max(3, args.repeats // 10))
        return {"median_us": 1000 * t["median_ms"] / n, "min_us": 1000 * t["min_ms"] / n,
                "steps_per_call": n, "repeats": t["repeats"]}

    res["physics_step_orbit_scene"] = per_step_us(scene)
    boxes = contact_scene()
    res["physics_step_12_boxes_in_contact"] = per_step_us(boxes)
    res["physics_step_12_boxes_in_contact"]["ncon"] = int(boxes.data.ncon)
    res["summary"] = [
        summary_row("render RGB + depth + labels (MuJoCo, EGL)", ours="sim.render", peer=None,
                    ours_s=res["render_640x480_rgb_depth_labels"]["median_ms"] / 1000,
                    peer_s=None, input="rgbd-orbit table-top scene (s per frame)",
                    resolution="640x480", note="no peer: MuJoCo is the renderer"),
        summary_row("physics step (MuJoCo)", ours="12 boxes in contact", peer=None,
                    ours_s=res["physics_step_12_boxes_in_contact"]["median_us"] / 1e6,
                    peer_s=None, input="5 ms step (s per step)", resolution="",
                    note="no peer")]
    emit(res, args.out)


if __name__ == "__main__":
    main()
