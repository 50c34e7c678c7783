"""Quick-shift superpixels: our Numba port against scikit-image's, same image, same parameters.

Run: ``python benchmarks/bench_quickshift.py [--sizes 720x480] [--image FILE] [--repeats 3]
[--out FILE.json]``.

Input: the centre crop (resized when the photo is smaller) of a real photo, by default the
first pineapple image of ``../shared/data/fruit/pineapple_conveyor_measure-pineapple/train``
(textured fruit on a conveyor); a seeded synthetic texture when that folder is absent (said in
the output). Parameters: the chapter's (``SuperpixelParams``: ratio 0.5, kernel size 2, max
distance 6), seed 0; scikit-image is called as ``quickshift(rgb, ratio=0.5, kernel_size=2,
max_dist=6, sigma=0, convert2lab=True, rng=0)``, which our port reproduces label for label (the
labels are compared and the number of differing pixels reported).

Timings are medians of ``--repeats`` runs after one warm-up run, the runs of the three
interleaved (``_report.median_times``); the warm-up compiles Numba's kernels (that first call
is reported alone, ``first_call_s``). Ours is timed with Numba's default threads (all cores)
and with one thread, since scikit-image's Cython runs on one core: the one-thread figure is the
per-core comparison.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
from _report import SHARED_DATA, add_repeats, emit, machine, machine_info, median_times, summary_row

from algorithms.segmentation.quickshift import quickshift
from algorithms.segmentation.superpixels import SuperpixelParams

PHOTOS = (SHARED_DATA / "fruit" / "pineapple_conveyor_measure-pineapple"
          / "train")
PEER = "skimage.segmentation.quickshift"


def _photo(path: Path | None) -> tuple[np.ndarray | None, str]:
    if path is None and PHOTOS.is_dir():
        photos = sorted(p for p in PHOTOS.iterdir() if p.suffix.lower() in (".jpg", ".png"))
        path = photos[0] if photos else None
    if path is None:
        return None, f"synthetic texture ({PHOTOS} not found)"
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SystemExit(f"{path}: not an image OpenCV can read")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), "/".join(path.parts[-3:])


def _texture(width: int, height: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    noise = rng.integers(0, 256, (height // 8 + 1, width // 8 + 1, 3)).astype(np.uint8)
    return cv2.resize(noise, (width, height), interpolation=cv2.INTER_CUBIC)


def image(photo: np.ndarray | None, width: int, height: int) -> np.ndarray:
    """The photo's centre ``width x height`` crop (the photo resized first if smaller)."""
    if photo is None:
        return _texture(width, height)
    h, w = photo.shape[:2]
    s = max(width / w, height / h)
    if s > 1:
        photo = cv2.resize(photo, (round(w * s + 0.5), round(h * s + 0.5)),
                           interpolation=cv2.INTER_CUBIC)
        h, w = photo.shape[:2]
    y0, x0 = (h - height) // 2, (w - width) // 2
    return np.ascontiguousarray(photo[y0:y0 + height, x0:x0 + width])


def bench_size(rgb: np.ndarray, repeats: int) -> dict:
    """Both implementations on one image."""
    import numba
    from skimage.segmentation import quickshift as sk_quickshift

    p = SuperpixelParams()
    kw = {"ratio": p.ratio, "kernel_size": p.kernel_size, "max_dist": p.max_dist}
    t0 = time.perf_counter()
    quickshift(rgb, **kw, seed=0)
    first = time.perf_counter() - t0
    threads = numba.get_num_threads()

    def ours_1_thread():
        numba.set_num_threads(1)
        try:
            return quickshift(rgb, **kw, seed=0)
        finally:
            numba.set_num_threads(threads)

    t = median_times({"ours": lambda: quickshift(rgb, **kw, seed=0), "ours_1": ours_1_thread,
                      "skimage": lambda: sk_quickshift(rgb, **kw, sigma=0, convert2lab=True,
                                                       rng=0)}, repeats)
    ours, ours_1, peer = t["ours"], t["ours_1"], t["skimage"]
    mine, theirs = ours.result, peer.result
    same_shape = mine.shape == theirs.shape
    differ = int(np.count_nonzero(mine != theirs)) if same_shape else -1
    return {"superpixels": int(mine.max()) + 1, "first_call_s": round(first, 3),
            "ours_s": ours.as_dict(), "ours_numba_threads": threads,
            "ours_1_thread_s": ours_1.as_dict(), "skimage_s": peer.as_dict(),
            "labels_identical": bool(same_shape and differ == 0), "pixels_differing": differ,
            "labels_identical_1_thread": bool(np.array_equal(ours_1.result, theirs)),
            "speedup_vs_skimage": round(peer.median_s / ours.median_s, 2),
            "speedup_1_thread_vs_skimage": round(peer.median_s / ours_1.median_s, 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="720x480", help="comma-separated WxH (default 720x480)")
    ap.add_argument("--image", type=Path, help="photo to crop (default: a pineapple photo)")
    add_repeats(ap, 3)
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args()
    import skimage

    photo, source = _photo(args.image)
    p = SuperpixelParams()
    res: dict = {"machine": machine(), "machine_info": machine_info(),
                 "skimage": skimage.__version__, "input": source, "repeats": args.repeats,
                 "warmup": 1, "params": {"ratio": p.ratio, "kernel_size": p.kernel_size,
                                         "max_dist": p.max_dist, "seed": 0},
                 "sizes": {}, "summary": []}
    for size in args.sizes.split(","):
        width, height = (int(v) for v in size.lower().split("x"))
        e = res["sizes"][f"{width}x{height}"] = bench_size(image(photo, width, height),
                                                           args.repeats)
        print(f"{width}x{height}: ours {e['ours_s']['median_s']:.3f} s "
              f"({e['ours_numba_threads']} threads), {e['ours_1_thread_s']['median_s']:.3f} s "
              f"(1 thread), scikit-image {e['skimage_s']['median_s']:.3f} s; labels identical: "
              f"{e['labels_identical']}", flush=True)
        acc = ("labels identical" if e["labels_identical"]
               else f"labels differ at {e['pixels_differing']} px")
        for label, key in ((f"{e['ours_numba_threads']} threads", "ours_s"),
                           ("1 thread", "ours_1_thread_s")):
            res["summary"].append(summary_row(
                f"quick-shift ({label})", ours="quickshift (Numba)", peer=PEER,
                ours_s=e[key]["median_s"], peer_s=e["skimage_s"]["median_s"],
                accuracy=f"{acc}; {e['superpixels']} superpixels", input=source,
                resolution=f"{width}x{height}",
                note="ratio 0.5, kernel 2, max_dist 6, seed 0; scikit-image is single-threaded"))
    emit(res, args.out)


if __name__ == "__main__":
    main()
