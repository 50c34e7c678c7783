"""Dense SIFT speed: ``algorithms.segmentation.dsift`` against OpenCV SIFT descriptors on a
dense keypoint grid.

Run: ``python benchmarks/bench_dsift.py [--sizes 640x480,720x480] [--step 1] [--repeats 5]
[--out FILE.json]``.

The frame is a seeded synthetic texture (blurred noise over a smooth pattern) as an RGB uint8
image, which both routes convert to gray themselves. Ours runs with the default parameters
(bin 3 px, ``DenseSiftWindow.FAST``, as chapter 4.2 and VLBlocks) and with
``DenseSiftWindow.GAUSSIAN``.

The peer is *OpenCV SIFT descriptors on a dense keypoint grid*: ``cv2.SIFT_create().compute``
on one upright ``KeyPoint`` per grid centre, ``size = 2 b / 3`` (bin width ``3 size / 2 = b``).
OpenCV has no dense-SIFT implementation; this is its keypoint descriptor evaluated once per
pixel, each descriptor on its own (no sharing of the pooled gradient planes), which is why a
whole-image dense implementation is expected to be well ahead of it. Building the ``KeyPoint``
list is not timed. Each timing is the median of ``--repeats`` runs after one warm-up run, the
runs of the three interleaved (``_report.median_times``). Also reported: the mean cosine
between our descriptors and OpenCV's at the same centres. The issue's bar: ours at most 0.3 s
per 720x480 frame at step 1, and at least twice as fast as the OpenCV grid route.
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np
from _report import add_repeats, emit, machine, machine_info, median_times, summary_row

from algorithms.segmentation.dsift import (
    DenseSiftParams,
    DenseSiftWindow,
    dense_sift,
    grid_centres,
)

MAX_S = 0.3
MIN_SPEEDUP = 2.0


def frame(width: int, height: int, seed: int = 0) -> np.ndarray:
    """A textured RGB test frame, (height, width, 3) uint8."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width]
    smooth = 128 + 60 * np.sin(x / 9.0) * np.cos(y / 13.0)
    out = np.empty((height, width, 3), np.uint8)
    for c in range(3):
        texture = cv2.GaussianBlur(rng.normal(0, 40, (height, width)), (0, 0), 1.5)
        out[..., c] = np.clip(smooth + texture, 0, 255)
    return out


#: the peer's name in keys and text: not a dense-SIFT implementation
PEER = "OpenCV SIFT descriptors on a dense keypoint grid"
PEER_KEY = "opencv_sift_on_dense_grid"


def bench_size(width: int, height: int, step: int, repeats: int) -> dict:
    """Timings and agreement at one frame size."""
    rgb = frame(width, height)
    entry: dict = {}
    # OpenCV rounds keypoints to whole pixels; ours are centred on half pixels
    kp_size = 2.0 * DenseSiftParams().bin_size / 3.0
    kps = [cv2.KeyPoint(float(x) + 0.5, float(y) + 0.5, kp_size, 0.0)
           for x, y in grid_centres(height, width, DenseSiftParams(step=step))]
    sift = cv2.SIFT_create()
    params = {w: DenseSiftParams(step=step, window=w) for w in DenseSiftWindow}
    fns = {w: (lambda p=p: dense_sift(rgb, p)) for w, p in params.items()}
    timings = median_times({**fns, PEER_KEY: lambda: sift.compute(rgb, kps)}, repeats)
    ours = {}
    for window in DenseSiftWindow:
        t = timings[window]
        ours[window] = t.result
        entry[f"ours_{window.value}_s"] = {"median": round(t.median_s, 4),
                                           "min": round(t.min_s, 4)}
    t = timings[PEER_KEY]
    kept, desc = t.result
    cv_med = t.median_s
    assert len(kept) == len(kps)
    entry[f"{PEER_KEY}_s"] = {"median": round(cv_med, 4), "min": round(t.min_s, 4)}
    entry["descriptors"] = len(kps)
    desc = desc.astype(np.float32)
    desc /= np.maximum(np.linalg.norm(desc, axis=1, keepdims=True), 1e-12)
    for window, ds in ours.items():
        cos = np.einsum("ij,ij->i", ds.flat(), desc)
        entry[f"cosine_to_{PEER_KEY}_{window.value}"] = round(float(cos.mean()), 4)
    for window in DenseSiftWindow:
        entry[f"speedup_{window.value}_vs_{PEER_KEY}"] = round(
            cv_med / entry[f"ours_{window.value}_s"]["median"], 2)
    fast = entry["ours_fast_s"]["median"]
    entry["meets_bar"] = bool(fast <= MAX_S and cv_med / fast >= MIN_SPEEDUP)
    return entry


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="640x480,720x480", help="comma-separated WxH")
    ap.add_argument("--step", type=int, default=1)
    add_repeats(ap, 5)
    ap.add_argument("--out")
    args = ap.parse_args()

    res: dict = {"machine": machine(), "machine_info": machine_info(),
                 "opencv": cv2.__version__,
                 "opencv_threads": cv2.getNumThreads(), "numpy": np.__version__,
                 "step": args.step, "repeats": args.repeats, "warmup": 1, "peer": PEER,
                 "bar": {"ours_max_s": MAX_S, f"min_speedup_vs_{PEER_KEY}": MIN_SPEEDUP},
                 "sizes": {}, "summary": []}
    for size in args.sizes.split(","):
        width, height = (int(v) for v in size.lower().split("x"))
        e = res["sizes"][f"{width}x{height}"] = bench_size(width, height, args.step,
                                                           args.repeats)
        res["summary"].append(summary_row(
            "dense SIFT", ours="dsift (fast window)", peer=PEER,
            ours_s=e["ours_fast_s"]["median"], peer_s=e[f"{PEER_KEY}_s"]["median"],
            accuracy=f"mean cosine to peer {e[f'cosine_to_{PEER_KEY}_fast']}",
            input="seeded synthetic texture, RGB", resolution=f"{width}x{height}",
            note=f"step {args.step}, {e['descriptors']} descriptors, bin 3 px"))
    emit(res, args.out)


if __name__ == "__main__":
    main()
