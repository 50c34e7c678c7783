"""Dense SIFT speed: ``algorithms.segmentation.dsift`` against OpenCV's SIFT on the same grid.

Run: ``python benchmarks/bench_dsift.py [--sizes 640x480,720x480] [--step 1] [--repeats 5]
[--out FILE.json]``.

The frame is a seeded synthetic texture (blurred noise over a smooth pattern) as an RGB uint8
image, which both routes convert to gray themselves. Ours runs with the default parameters
(bin 3 px, ``DenseSiftWindow.FAST``, as chapter 4.2 and VLBlocks) and with
``DenseSiftWindow.GAUSSIAN``. OpenCV's route is ``cv2.SIFT_create().compute`` on one upright
``KeyPoint`` per grid centre, ``size = 2 b / 3`` (bin width ``3 size / 2 = b``); building the
``KeyPoint`` list is not timed. Each timing is the median of ``--repeats`` runs after one warm-up
run. Also reported: the mean cosine between our descriptors and OpenCV's at the same centres.
The issue's bar: ours at most 0.3 s per 720x480 frame at step 1, and at least twice as fast as
OpenCV's dense-grid compute.
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np
from _report import emit, machine  # noqa: E402  (benchmarks/ helper)

from algorithms.segmentation.dsift import DenseSiftParams, DenseSiftWindow, dense_sift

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


def _median_s(fn, repeats: int):
    result = fn()  # warm-up, and the result to compare
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), result


def bench_size(width: int, height: int, step: int, repeats: int) -> dict:
    """Timings and agreement at one frame size."""
    rgb = frame(width, height)
    entry: dict = {}
    ours = {}
    for window in DenseSiftWindow:
        params = DenseSiftParams(step=step, window=window)
        med, best, ds = _median_s(lambda p=params: dense_sift(rgb, p), repeats)
        ours[window] = ds
        entry[f"ours_{window.value}_s"] = {"median": round(med, 4), "min": round(best, 4)}
    # OpenCV rounds keypoints to whole pixels; ours are centred on half pixels
    kp_size = 2.0 * DenseSiftParams().bin_size / 3.0
    kps = [cv2.KeyPoint(float(x) + 0.5, float(y) + 0.5, kp_size, 0.0)
           for x, y in ours[DenseSiftWindow.FAST].centres()]
    sift = cv2.SIFT_create()
    cv_med, best, (kept, desc) = _median_s(lambda: sift.compute(rgb, kps), repeats)
    assert len(kept) == len(kps)
    entry["opencv_compute_s"] = {"median": round(cv_med, 4), "min": round(best, 4)}
    entry["descriptors"] = len(kps)
    desc = desc.astype(np.float32)
    desc /= np.maximum(np.linalg.norm(desc, axis=1, keepdims=True), 1e-12)
    for window, ds in ours.items():
        cos = np.einsum("ij,ij->i", ds.flat(), desc)
        entry[f"cosine_to_opencv_{window.value}"] = round(float(cos.mean()), 4)
    for window in DenseSiftWindow:
        entry[f"speedup_{window.value}_vs_opencv"] = round(
            cv_med / entry[f"ours_{window.value}_s"]["median"], 2)
    fast = entry["ours_fast_s"]["median"]
    entry["meets_bar"] = bool(fast <= MAX_S and cv_med / fast >= MIN_SPEEDUP)
    return entry


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="640x480,720x480", help="comma-separated WxH")
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out")
    args = ap.parse_args()

    res: dict = {"machine": machine(), "opencv": cv2.__version__,
                 "opencv_threads": cv2.getNumThreads(), "numpy": np.__version__,
                 "step": args.step, "repeats": args.repeats,
                 "bar": {"ours_max_s": MAX_S, "min_speedup_vs_opencv": MIN_SPEEDUP},
                 "sizes": {}}
    for size in args.sizes.split(","):
        width, height = (int(v) for v in size.lower().split("x"))
        res["sizes"][f"{width}x{height}"] = bench_size(width, height, args.step, args.repeats)
    emit(res, args.out)


if __name__ == "__main__":
    main()
