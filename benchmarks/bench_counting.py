"""Counting methods A-D: seconds per image at the rendered 1188 x 792 (chapter 5, issue goals).

Run ``python benchmarks/bench_counting.py [--images 4] [--repeats 3] [--out FILE.json]``.

Uses the default models of ``testbed count`` (trained and calibrated on the synthetic
calibration set, built on first use and cached, see :mod:`scenarios.commands.count`), renders
``--images`` images of validation set 1 and times each method on each image (median of
``--repeats`` runs, ``_report.median_time``, after one untimed warm-up run of the method on the
first image); C's and D's figures include the down-sampling to 720 x 480 and the dense
segmentation there. Goals: A and B under 5 s, C under 2 s.
"""

from __future__ import annotations

import argparse
import statistics

from _report import add_repeats, emit, machine, machine_info, median_time, summary_row

from scenarios.commands.count import _default_models, models_config
from scenarios.runners.mango_counting import METHODS, count_image
from sim.mango import image_set


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=4)
    add_repeats(ap, 3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out")
    a = ap.parse_args()
    models = _default_models(None)
    config = models_config(models)
    images = image_set("1", a.seed, a.images)
    out: dict = {"machine": machine(), "machine_info": machine_info(),
                 "repeats": a.repeats, "size": f"{images[0].rgb.shape[1]}x"
                 f"{images[0].rgb.shape[0]}", "images": len(images), "methods": {}}
    for m in METHODS:
        per_image = []
        for k, im in enumerate(images):
            t = median_time(lambda im=im, m=m: count_image(m, im.rgb, im.scale, models, config),
                            a.repeats, warmup=1 if k == 0 else 0)
            per_image.append(t.median_s)
        out["methods"][m] = {"median_s": round(statistics.median(per_image), 3),
                             "max_s": round(max(per_image), 3)}
    out["summary"] = [summary_row(f"mango counting, method {m}", ours=f"method {m}", peer=None,
                                  ours_s=v["median_s"], peer_s=None,
                                  input=f"validation set 1, {len(images)} images (s per image)",
                                  resolution=out["size"], note="no peer")
                      for m, v in out["methods"].items()]
    emit(out, a.out)


if __name__ == "__main__":
    main()
