"""How much of method C's counting error is its segmenter's: C's filters and blob step fed
three fruit masks.

Run ``python benchmarks/eval_counting_c_ceiling.py [--sets calibration 1] [--seed 1]
[--out FILE.json]`` (about 3 min here).

Trains and calibrates method C as ``testbed run mango-counting`` does (calibration set only),
then counts the images of ``--sets`` with C's colour filters, range filter and blob step on
(a) the segmenter's mask (method C itself), (b) the true fruit mask at 720 x 480, (c) the
quick-shift superpixels labelled by the majority of their true pixels (the best any
superpixel classifier could do), each with the calibrated Cb threshold and with the Cb filter
off. Prints count F1 and % fruit predicted per set and source, and (``pixels``) the fruit-pixel
precision and recall at 720 x 480 of the segmenter's stages: the SVM alone, with the CRF, and
after C's colour filters, and the share of true fruit pixels the colour filters keep.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import cv2
import numpy as np
from _report import emit, machine  # noqa: E402  (benchmarks/ helper)

from algorithms.counting.evaluation import set_statistics
from algorithms.counting.method_c import colour_filter, count_method_c
from algorithms.segmentation.dense import majority_labels
from scenarios.runners.mango_counting import MangoCountingConfig, _evaluate, calibrate, train_models
from sim.mango import MANGO_CLASSES, image_set


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", nargs="+", default=["calibration", "1"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out")
    a = ap.parse_args()
    config = MangoCountingConfig()
    calibration = image_set("calibration", a.seed)
    models = train_models(calibration, config, a.seed)
    config = calibrate("C", calibration, models, config)
    pc = models["method_c_params"]
    size = (pc.width, pc.height)
    fruit = MANGO_CLASSES.index("fruit")
    out: dict = {"machine": machine(), "seed": a.seed, "cb_max": pc.cb_max,
                 "min_blob_px": pc.min_blob_px, "sets": {}}
    for name in a.sets:
        images = calibration if name == "calibration" else image_set(name, a.seed)
        masks: dict[str, list] = {"segmenter": [], "truth": [], "superpixel_oracle": []}
        px = np.zeros((4, 3))  # per stage: true positives, predicted, truth pixels
        for im in images:
            small = cv2.resize(im.rgb, size, interpolation=cv2.INTER_AREA)
            truth = cv2.resize((im.classes == fruit).astype(np.uint8), size,
                               interpolation=cv2.INTER_NEAREST).astype(bool)
            seg = models["C"].predict(small)
            labels = seg.superpixels  # the segmenter's own
            masks["segmenter"].append(seg.mask)
            masks["truth"].append(truth)
            masks["superpixel_oracle"].append(
                majority_labels(labels, truth, int(labels.max()) + 1)[labels])
            colour = colour_filter(small, pc)
            for k, pred in enumerate((seg.svm_mask, seg.mask, seg.mask & colour, colour)):
                px[k] += ((pred & truth).sum(), pred.sum(), truth.sum())
        res: dict = {}
        for source, ms in masks.items():
            for label, params in (("calibrated", pc), ("no_cb_filter", replace(pc, cb_max=255.0))):
                rows = [_evaluate(im, count_method_c(im.rgb, None, params, segmentation=m),
                                  config)[0] for im, m in zip(images, ms)]
                st = set_statistics(rows)
                res[f"{source}.{label}"] = {"f1": round(st["f1"], 3),
                                            "fruit_predicted": round(st["fruit_predicted"], 3)}
        res["pixels"] = {stage: {"precision": round(float(tp / max(n, 1)), 3),
                                 "recall": round(float(tp / max(t, 1)), 3)}
                         for stage, (tp, n, t) in zip(("svm", "svm_crf", "svm_crf_colour",
                                                       "colour_filter_alone"), px)}
        out["sets"][name] = res
    emit(out, a.out)


if __name__ == "__main__":
    main()
