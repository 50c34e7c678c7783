"""CAMSHIFT tracker (``algorithms.tracking.camshift``) against OpenCV's trackers, real sequences.

Run: ``python benchmarks/bench_tracker.py [--data DIR] [--repeats 3] [--frames N]
[--out FILE.json] [--sequences otb_Crossing,otb_Subway_first150]``.

Input: OTB-style person sequences of ``../shared/data/tracking`` (``img/`` frames,
``groundtruth_rect.txt`` ``x,y,w,h``, 1-based: 1 is subtracted), all frames decoded before any
clock starts (``--frames``: only the first N); a sequence whose folder is absent is skipped with
a message. Every tracker starts
from the true box of frame 1 and runs over the remaining frames at their native size:

- ours: :class:`~algorithms.tracking.camshift.CamshiftTracker` with default parameters (hue and
  saturation model, background weighting, adaptive suspension and redetection);
- ``opencv-camshift``: OpenCV's CamShift as its tutorial writes it (hue histogram of the first
  box with the tutorial's saturation/value mask ``(0, 60, 32)``, ``calcBackProject`` and
  ``cv2.CamShift`` with 10 iterations / eps 1 on every full frame; its window is the box);
- ``opencv-mil``: ``cv2.TrackerMIL`` (the OpenCV 5 tracker that needs no downloaded network).

Speed: seconds per frame, median of ``--repeats`` passes over the sequence after one warm-up
pass, the three trackers' passes interleaved (``_report.median_times``); constructing and
initialising a tracker on frame 1 is not timed.
Accuracy: OTB success AUC and precision at 20 px (:func:`algorithms.tracking.evaluation.
otb_scores`; a frame without a box counts as IoU 0).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from _report import (
    SHARED_DATA,
    add_repeats,
    emit,
    machine,
    machine_info,
    median_times,
    skipped_row,
    summary_row,
)

from algorithms.tracking.camshift import CamshiftTracker
from algorithms.tracking.evaluation import otb_scores
from algorithms.types import BoundingBox

DATA = SHARED_DATA / "tracking"
SEQUENCES = ("otb_Crossing", "otb_Subway_first150")


def load(folder: Path) -> tuple[list[np.ndarray], list[BoundingBox]]:
    """RGB frames and 0-based truth boxes of one OTB-style sequence."""
    rows = [r for r in (folder / "groundtruth_rect.txt").read_text().splitlines() if r.strip()]
    truth = []
    for r in rows:
        x, y, w, h = (float(v) for v in r.replace("\t", ",").split(","))
        truth.append(BoundingBox(x - 1, y - 1, w, h))
    frames = []
    for p in sorted((folder / "img").iterdir())[:len(truth)]:
        bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if bgr is None:
            raise SystemExit(f"{p}: not an image OpenCV can read")
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return frames, truth[:len(frames)]


class OpenCvCamshift:
    """OpenCV's CamShift tutorial tracker (hue histogram, back-projection, ``cv2.CamShift``)."""

    def __init__(self, rgb: np.ndarray, box: BoundingBox) -> None:
        x, y, w, h = (int(round(v)) for v in (box.x, box.y, box.w, box.h))
        self.window = (x, y, w, h)
        hsv = cv2.cvtColor(rgb[y:y + h, x:x + w], cv2.COLOR_RGB2HSV)
        mask = cv2.inRange(hsv, (0, 60, 32), (180, 255, 255))
        self.hist = cv2.calcHist([hsv], [0], mask, [180], [0, 180])
        cv2.normalize(self.hist, self.hist, 0, 255, cv2.NORM_MINMAX)
        self.crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 1)

    def step(self, rgb: np.ndarray) -> BoundingBox | None:
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        bp = cv2.calcBackProject([hsv], [0], self.hist, [0, 180], 1)
        _, win = cv2.CamShift(bp, self.window, self.crit)
        x, y, w, h = (int(v) for v in win)
        if w < 1 or h < 1:
            return None                    # collapsed: keep the last window, report no box
        self.window = (x, y, w, h)
        return BoundingBox(x, y, w, h)


class OpenCvMil:
    """``cv2.TrackerMIL`` with its default parameters."""

    def __init__(self, rgb: np.ndarray, box: BoundingBox) -> None:
        self.t = cv2.TrackerMIL_create()
        self.t.init(rgb, tuple(int(round(v)) for v in (box.x, box.y, box.w, box.h)))

    def step(self, rgb: np.ndarray) -> BoundingBox | None:
        ok, (x, y, w, h) = self.t.update(rgb)
        return BoundingBox(x, y, w, h) if ok and w > 0 and h > 0 else None


class Ours:
    """:class:`CamshiftTracker` behind the same two calls."""

    def __init__(self, rgb: np.ndarray, box: BoundingBox) -> None:
        self.t = CamshiftTracker(rgb, box)

    def step(self, rgb: np.ndarray) -> BoundingBox | None:
        return self.t.step(rgb).box


TRACKERS = {"ours-camshift": Ours, "opencv-camshift": OpenCvCamshift, "opencv-mil": OpenCvMil}


def bench_sequence(frames: list[np.ndarray], truth: list[BoundingBox], repeats: int) -> dict:
    out: dict = {"frames": len(frames), "size": f"{frames[0].shape[1]}x{frames[0].shape[0]}"}
    timings = median_times({name: (lambda tr: [tr.step(f) for f in frames[1:]],
                                   lambda c=cls: c(frames[0], truth[0]))
                            for name, cls in TRACKERS.items()}, repeats)
    for name, t in timings.items():
        pred = [truth[0]] + t.result
        scores = otb_scores(pred[1:], truth[1:])
        out[name] = {"s_per_frame": round(t.median_s / (len(frames) - 1), 6),
                     "ms_per_frame": round(1000 * t.median_s / (len(frames) - 1), 3),
                     "pass_s": t.as_dict(),
                     "success_auc": round(scores["success_auc"], 4),
                     "precision_20px": round(scores["precision_20px"], 4),
                     "frames_with_box": int(sum(p is not None for p in pred[1:]))}
        print(f"  {name}: {out[name]['ms_per_frame']:.2f} ms/frame, AUC "
              f"{out[name]['success_auc']:.3f}", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA, help=f"sequences folder (default {DATA})")
    ap.add_argument("--sequences", default=",".join(SEQUENCES),
                    help="comma-separated sequence folders")
    ap.add_argument("--frames", type=int, help="use the first N frames of each sequence")
    add_repeats(ap, 3)
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args()
    res: dict = {"machine": machine(), "machine_info": machine_info(),
                 "opencv": cv2.__version__, "repeats": args.repeats, "warmup": 1,
                 "sequences": {}, "summary": []}
    for name in (s.strip() for s in args.sequences.split(",") if s.strip()):
        folder = args.data / name
        if not (folder / "groundtruth_rect.txt").is_file():
            print(f"{name}: skipped, {folder} not found", flush=True)
            res["sequences"][name] = {"skipped": f"{folder} not found"}
            res["summary"].append(skipped_row(f"person tracking ({name})",
                                              f"{folder} not found"))
            continue
        print(name, flush=True)
        frames, truth = load(folder)
        if args.frames is not None:
            frames, truth = frames[:args.frames], truth[:args.frames]
        e = res["sequences"][name] = bench_sequence(frames, truth, args.repeats)
        ours = e["ours-camshift"]
        for peer, label in (("opencv-camshift", "OpenCV CamShift (tutorial loop)"),
                            ("opencv-mil", "OpenCV TrackerMIL")):
            res["summary"].append(summary_row(
                "CAMSHIFT tracker", ours="CamshiftTracker", peer=label,
                ours_s=ours["s_per_frame"], peer_s=e[peer]["s_per_frame"],
                accuracy=(f"OTB AUC {ours['success_auc']:.3f} vs {e[peer]['success_auc']:.3f}; "
                          f"prec@20 {ours['precision_20px']:.2f} vs "
                          f"{e[peer]['precision_20px']:.2f}"),
                input=f"{name}, {e['frames']} frames (s per frame)", resolution=e["size"],
                note="init on the true first box, not timed"))
    emit(res, args.out)


if __name__ == "__main__":
    main()
