"""Dense segmentation speed on 720x480 field frames, stage by stage.

Run: ``python benchmarks/bench_segmentation.py [--train 6] [--test 5] [--repeats 3]
[--out FILE.json]``.

Renders mature pineapple rows (``sim.field``, the robot's 720x480 camera), trains the segmenter
(N = 2, CRF) on ``--train`` frames of rows 0 and 1 with quick-shift and with SLIC superpixels,
then times each stage of segmenting ``--test`` frames of row 2: superpixels, adjacency graph,
dense SIFT, word assignment, neighbour histograms, SVM, CRF (each the median of ``--repeats``
runs on the first test frame after one warm-up run, ``_report.median_time``), and the whole
``predict`` (one untimed warm-up call, then each test frame once; median and worst over the
frames). The quick-shift stage's peer, scikit-image, is timed in ``bench_quickshift.py``, the
dense SIFT stage's in ``bench_dsift.py``. Issue 6's goals: full segmentation <= 1.0 s, dense
SIFT <= 0.3 s.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

from _report import add_repeats, emit, machine, machine_info, median_time, summary_row

from algorithms.segmentation.dense import (
    DenseSegmenter,
    SegmentationParams,
    crf_labels,
    image_features,
    neighbour_histograms,
)
from algorithms.segmentation.dsift import dense_sift
from algorithms.segmentation.superpixels import SuperpixelParams, superpixel_graph, superpixels


def _median_ms(fn, repeats: int) -> float:
    return 1000 * median_time(fn, repeats).median_s


def _stages(seg: DenseSegmenter, p: SegmentationParams, img, repeats: int) -> dict[str, float]:
    """Median milliseconds of each stage on one image."""
    f0 = image_features(img, p)
    counts = f0.word_counts(seg.centroids)
    hist = neighbour_histograms(counts, f0.graph, p.neighbours)
    prob = seg.svm.probability(hist)
    r = repeats
    return {
        "superpixels_ms": _median_ms(lambda: superpixels(img, p.superpixels), r),
        "graph_ms": _median_ms(lambda: superpixel_graph(f0.labels, img), r),
        "dense_sift_ms": _median_ms(lambda: dense_sift(img, p.sift), r),
        "words_ms": _median_ms(lambda: f0.word_counts(seg.centroids), r),
        "histograms_ms": _median_ms(lambda: neighbour_histograms(counts, f0.graph,
                                                                 p.neighbours), r),
        "svm_ms": _median_ms(lambda: seg.svm.probability(hist), r),
        "crf_ms": _median_ms(lambda: crf_labels(prob, f0.graph, seg.crf_weight), r),
        "superpixel_count": float(f0.graph.n),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--train", type=int, default=6)
    ap.add_argument("--test", type=int, default=5)
    add_repeats(ap, 3)
    ap.add_argument("--out")
    args = ap.parse_args()
    from sim.field import FieldCameraParams, FieldParams, build_field, row_pass

    cam = FieldCameraParams.robot()
    world = build_field(FieldParams(stage="mature", rows=3, plants_per_row=8), 1)
    train = [f for r in (0, 1) for f in row_pass(world, r, cam, args.train // 2, stride=20)]
    test = list(row_pass(world, 2, cam, args.test, stride=20))
    world.close()
    fruit = [(f.labels == 1) | (f.labels == 2) for f in train]
    res: dict = {"machine": machine(), "machine_info": machine_info(), "repeats": args.repeats,
                 "size": f"{cam.width}x{cam.height}",
                 "train_frames": len(train), "test_frames": len(test), "methods": {}}
    for method in ("quickshift", "slic"):
        p = replace(SegmentationParams(), superpixels=SuperpixelParams(method=method),
                    dictionary_descriptors=200_000)
        seg = DenseSegmenter(p).fit([f.rgb for f in train], fruit, seed=0)
        stages = _stages(seg, p, test[0].rgb, args.repeats)
        count = int(stages.pop("superpixel_count"))
        seg.predict(test[0].rgb)  # warm-up
        totals = []
        for f in test:
            t0 = time.perf_counter()
            seg.predict(f.rgb)
            totals.append(time.perf_counter() - t0)
        res["methods"][method] = {**{k: round(v, 1) for k, v in stages.items()},
                                  "superpixels": count,
                                  "predict_s_median": round(statistics.median(totals), 3),
                                  "predict_s_max": round(max(totals), 3)}
        res.setdefault("summary", []).append(summary_row(
            f"dense segmentation predict ({method})", ours="DenseSegmenter", peer=None,
            ours_s=statistics.median(totals), peer_s=None,
            input=f"rendered mature rows, {len(test)} frames (s per frame)",
            resolution=f"{cam.width}x{cam.height}",
            note=f"{count} superpixels; stage peers in bench_quickshift / bench_dsift"))
        print(f"{method}: predict median {statistics.median(totals):.3f} s per 720x480 frame; "
              + ", ".join(f"{k} {v:.0f}" for k, v in stages.items()), flush=True)
    emit(res, args.out)


if __name__ == "__main__":
    main()
