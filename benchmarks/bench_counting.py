"""Counting methods A-D: seconds per image at the rendered 1188 x 792 (chapter 5, issue goals).

Run ``python benchmarks/bench_counting.py [--images 4] [--repeats 3] [--out FILE.json]``.

Uses the default models of ``testbed count`` (trained and calibrated on the synthetic
calibration set, built on first use and cached, see :mod:`scenarios.count`), renders
``--images`` images of validation set 1 and times each method on each image (median of
``--repeats`` runs); C's and D's figures include the down-sampling to 720 x 480 and the dense
segmentation there. Goals: A and B under 5 s, C under 2 s.
"""

from __future__ import annotations

import argparse
import statistics
import time

from _report import emit, machine  # noqa: E402  (benchmarks/ helper)

from scenarios.count import _default_models, models_config
from scenarios.mango_counting import METHODS, count_image
from sim.mango import image_set


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out")
    a = ap.parse_args()
    models = _default_models(None)
    config = models_config(models)
    images = image_set("1", a.seed, a.images)
    out: dict = {"machine": machine(), "size": f"{images[0].rgb.shape[1]}x"
                 f"{images[0].rgb.shape[0]}", "images": len(images), "methods": {}}
    for m in METHODS:
        per_image = []
        for im in images:
            t = []
            for _ in range(a.repeats):
                t0 = time.perf_counter()
                count_image(m, im.rgb, im.scale, models, config)
                t.append(time.perf_counter() - t0)
            per_image.append(statistics.median(t))
        out["methods"][m] = {"median_s": round(statistics.median(per_image), 3),
                             "max_s": round(max(per_image), 3)}
    emit(out, a.out)


if __name__ == "__main__":
    main()
