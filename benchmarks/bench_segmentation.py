"""Dense segmentation speed on 720x480 frames, stage by stage.

Run: ``python benchmarks/bench_segmentation.py [--real] [--train 6] [--test 5] [--repeats 3]
[--out FILE.json]``.

Default: renders mature pineapple rows (``sim.field``, the robot's 720x480 camera), trains the
segmenter (N = 2, CRF) on ``--train`` frames of rows 0 and 1 with quick-shift and with SLIC
superpixels. ``--real``: the shared conveyor pineapples instead
(``../shared/data/fruit/pineapple_conveyor_measure-pineapple/train``, VIA polygons), trained at
720 px on ``--train`` of the images ``i mod 3 != 0`` with the chapter's parameters and with
``real_image_params`` (what ``testbed segment train`` uses), timed on 720x480 centre crops of
``--test`` images ``i mod 3 = 0`` at native scale. Then times each stage of segmenting the
test frames: superpixels, adjacency graph, dense SIFT, word assignment, colour words (where
used), superpixel features, SVM, CRF (each the median of ``--repeats`` runs on the first test
frame after one warm-up run, ``_report.median_time``), and the whole ``predict`` (one untimed
warm-up call, then each test frame once; median and worst over the frames). The quick-shift
stage's peer, scikit-image, is timed in ``bench_quickshift.py``, the dense SIFT stage's in
``bench_dsift.py``. Goals: full segmentation <= 1.0 s per 720x480 frame (issue 6 on rendered
frames, issue 24 on real ones), dense SIFT <= 0.3 s.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import numpy as np
from _report import SHARED_DATA, add_repeats, emit, machine, machine_info, median_time, summary_row

from algorithms.segmentation.dense import (
    DenseSegmenter,
    SegmentationParams,
    crf_labels,
    image_features,
    real_image_params,
    superpixel_features,
)
from algorithms.segmentation.dsift import dense_sift
from algorithms.segmentation.superpixels import SuperpixelParams, superpixel_graph, superpixels

PINEAPPLES = SHARED_DATA / "fruit" / "pineapple_conveyor_measure-pineapple" / "train"
VIA = "via_export_PineTrain112images_200928.json"


def _median_ms(fn, repeats: int) -> float:
    return 1000 * median_time(fn, repeats).median_s


def _stages(seg: DenseSegmenter, p: SegmentationParams, img, repeats: int) -> dict[str, float]:
    """Median milliseconds of each stage on one image."""
    f0 = image_features(img, p)
    hist = superpixel_features(f0, p, seg.centroids, seg.colours)
    prob = seg.svm.probability(hist)
    r = repeats

    def fresh(kind):  # the counts are remembered per image: time them on a new one
        f = image_features(img, p)
        return lambda: (f._counts.clear(), f.word_counts(seg.centroids) if kind == "words"
                        else f.colour_counts(seg.colours))

    out = {
        "superpixels_ms": _median_ms(lambda: superpixels(img, p.superpixels), r),
        "graph_ms": _median_ms(lambda: superpixel_graph(f0.labels, img), r),
        "dense_sift_ms": _median_ms(lambda: dense_sift(img, p.sift), r),
        # dense SIFT included: word_counts recomputes the descriptors
        "sift_and_words_ms": _median_ms(fresh("words"), r),
        "features_ms": _median_ms(lambda: superpixel_features(f0, p, seg.centroids,
                                                              seg.colours), r),
        "svm_ms": _median_ms(lambda: seg.svm.probability(hist), r),
        "crf_ms": _median_ms(lambda: crf_labels(prob, f0.graph, seg.crf_weight), r),
        "superpixel_count": float(f0.graph.n),
    }
    if p.colour_words:
        out["colour_words_ms"] = _median_ms(fresh("colours"), r)
    return out


def _rendered(n_train: int, n_test: int):
    from sim.field import FieldCameraParams, FieldParams, build_field, row_pass

    cam = FieldCameraParams.robot()
    world = build_field(FieldParams(stage="mature", rows=3, plants_per_row=8), 1)
    train = [f for r in (0, 1) for f in row_pass(world, r, cam, n_train // 2, stride=20)]
    test = list(row_pass(world, 2, cam, n_test, stride=20))
    world.close()
    fruit = [(f.labels == 1) | (f.labels == 2) for f in train]
    methods = {m: replace(SegmentationParams(), superpixels=SuperpixelParams(method=m),
                          dictionary_descriptors=200_000) for m in ("quickshift", "slic")}
    return ([f.rgb for f in train], fruit, [f.rgb for f in test], methods,
            f"rendered mature rows, {len(test)} frames (s per frame)")


def _real(n_train: int, n_test: int):
    import cv2

    from recordings.image_masks import read_image_masks

    if not PINEAPPLES.is_dir():
        raise SystemExit(f"--real: {PINEAPPLES} not found")
    data = list(read_image_masks(PINEAPPLES, PINEAPPLES / VIA, colour_images=True))
    train, fruit, test = [], [], []
    for i, d in enumerate(data):
        if i % 3 and len(train) < n_train:
            h, w = d.rgb.shape[:2]
            size = (720, round(h * 720 / w)) if w >= h else (round(w * 720 / h), 720)
            train.append(cv2.resize(d.rgb, size, interpolation=cv2.INTER_AREA))
            fruit.append(cv2.resize(d.mask.astype(np.uint8), size,
                                    interpolation=cv2.INTER_NEAREST) > 0)
        elif i % 3 == 0 and len(test) < n_test:
            h, w = d.rgb.shape[:2]
            y, x = max(0, (h - 480) // 2), max(0, (w - 720) // 2)
            test.append(np.ascontiguousarray(d.rgb[y:y + 480, x:x + 720]))
    methods = {"chapter": SegmentationParams(), "real_image_params": real_image_params()}
    return (train, fruit, test, methods,
            f"shared conveyor pineapples, {len(test)} centre crops (s per frame)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--real", action="store_true", help="the shared conveyor pineapples "
                    "instead of rendered rows")
    ap.add_argument("--train", type=int, default=6)
    ap.add_argument("--test", type=int, default=5)
    add_repeats(ap, 3)
    ap.add_argument("--out")
    args = ap.parse_args()
    train, fruit, test, methods, what = (_real if args.real else _rendered)(args.train,
                                                                           args.test)
    size = f"{test[0].shape[1]}x{test[0].shape[0]}"
    res: dict = {"machine": machine(), "machine_info": machine_info(), "repeats": args.repeats,
                 "size": size, "input": what,
                 "train_frames": len(train), "test_frames": len(test), "methods": {}}
    for method, p in methods.items():
        seg = DenseSegmenter(p).fit(train, fruit, seed=0)
        stages = _stages(seg, p, test[0], args.repeats)
        count = int(stages.pop("superpixel_count"))
        seg.predict(test[0])  # warm-up
        totals = []
        for rgb in test:
            t0 = time.perf_counter()
            seg.predict(rgb)
            totals.append(time.perf_counter() - t0)
        res["methods"][method] = {**{k: round(v, 1) for k, v in stages.items()},
                                  "superpixels": count,
                                  "support_vectors": len(seg.svm.support),
                                  "predict_s_median": round(statistics.median(totals), 3),
                                  "predict_s_max": round(max(totals), 3)}
        res.setdefault("summary", []).append(summary_row(
            f"dense segmentation predict ({method})", ours="DenseSegmenter", peer=None,
            ours_s=statistics.median(totals), peer_s=None, input=what, resolution=size,
            note=f"{count} superpixels, {len(seg.svm.support)} support vectors; stage peers "
                 "in bench_quickshift / bench_dsift"))
        print(f"{method}: predict median {statistics.median(totals):.3f} s per {size} frame; "
              + ", ".join(f"{k} {v:.0f}" for k, v in stages.items()), flush=True)
    emit(res, args.out)


if __name__ == "__main__":
    main()
