"""Mango canopy world (sim.mango): build and render time per image, at 1188 x 792 and 720 x 480.

Run ``python benchmarks/bench_mango.py [--repeats N] [--out FILE]``; prints JSON.

Each repeat builds and renders a different tree image (image ``k`` of the set), so the figures
are medians over ``--repeats`` images (``_report.Timing.of``), after one untimed warm-up image
(imports, MuJoCo compilation, GL context); the render of each scene is timed after one untimed
render of it.
"""

from __future__ import annotations

import argparse
import time

from _report import Timing, add_repeats, emit, machine, machine_info, summary_row

from sim.mango import MANGO_SETS, MangoImagingParams, _build, _night, render_tree_image
from sim.render import Renderer, RenderOptions


def _ms(times: list[float]) -> dict:
    return Timing.of(times, warmup=1).as_dict("ms", 1)


def resolution(imaging: MangoImagingParams, set_name: str, seed: int, repeats: int) -> dict:
    spec = MANGO_SETS[set_name]
    build, render, total = [], [], []
    for k in [0, *range(repeats)]:           # the first image 0 is the warm-up, dropped below
        t0 = time.perf_counter()
        scene, _ = _build(seed, spec, k, imaging, _night(seed, spec.orchard, spec.night, imaging),
                          spec.exposure_stops)
        build.append(time.perf_counter() - t0)
        with Renderer(scene, imaging.width, imaging.height, RenderOptions(skybox=False)) as r:
            r.render_rgb("cam")
            t0 = time.perf_counter()
            r.render_rgb("cam")
            r.render_depth_labels("cam")
            render.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        render_tree_image(seed, spec, k, imaging)
        total.append(time.perf_counter() - t0)
    return {"size": f"{imaging.width}x{imaging.height}", "scale": round(imaging.scale, 4),
            "geoms": int(scene.model.ngeom), "build_scene": _ms(build[1:]),
            "render_rgb_and_labels": _ms(render[1:]), "image_with_truth": _ms(total[1:])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    add_repeats(ap, 3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out")
    args = ap.parse_args()
    out: dict = {"machine": machine(), "machine_info": machine_info()}
    for set_name in ("calibration", "3A"):
        out[set_name] = [resolution(MangoImagingParams(), set_name, args.seed, args.repeats),
                         resolution(MangoImagingParams.method_c(), set_name, args.seed,
                                    args.repeats)]
    out["summary"] = [
        summary_row(f"mango image with truth, set {name}", ours="sim.mango", peer=None,
                    ours_s=r["image_with_truth"]["median_ms"] / 1000, peer_s=None,
                    input=f"{args.repeats} tree images (s per image)", resolution=r["size"],
                    note="build + render + labels; no peer")
        for name in ("calibration", "3A") for r in out[name]]
    emit(out, args.out)


if __name__ == "__main__":
    main()
