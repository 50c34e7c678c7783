"""Every tracker on the same frames: the chapter's CAMSHIFT tracker against the field's usual ones.

Run: ``python benchmarks/bench_trackers.py [--data DIR] [--sequences a,b] [--frames N]
[--rendered SCENARIO:SEED,...] [--trackers camshift,csrt,...] [--starts 0,0.33,0.66]
[--out FILE.json] [--table FILE.md]``.

Trackers (:mod:`algorithms.tracking.peers`, the interface ``testbed pursue --tracker`` uses):
the chapter's tracker (3.2.2: hue-saturation model, background weighting, adaptive suspension
and redetection) and every OpenCV tracker the installed OpenCV offers (MIL always; CSRT, KCF,
MedianFlow, MOSSE, TLD and Boosting with OpenCV's contrib modules, the ``trackers`` extra), plus
OpenCV's CamShift as its tutorial writes it (``camshift-tutorial``: hue histogram with the
tutorial's mask ``(0, 60, 32)``, ``calcBackProject``, ``cv2.CamShift`` on every full frame).

Input: the OTB-style sequences of ``../shared/data/tracking`` (every folder holding
``groundtruth_rect.txt``, read by :func:`scenarios.commands.pursue.read_sequence`, so the boxes
are those ``testbed pursue`` scores), and rendered flights (``--rendered``: a registered pursuit
scenario run at the seed with its recording written, then read back from ``video.mp4`` and
``truth.csv`` through :mod:`recordings`, as a user's recording would be; by default three
flights of ``pursuit-aerial``, the scene made as hard as the real sequences, and six of the
ground-level scenes). Frames are decoded before any clock starts; every tracker starts from the
true box of the first frame. For each rendered scenario the table ends with Spearman's rank
correlation between the trackers' mean AUC there and on the real sequences: does the
simulation rank the trackers as real footage does?

Speed: per frame, the trackers are updated one after the other (interleaved, so that load from
other processes falls on all alike); ms/frame is the median update time over the frames after
the first five (warm). Accuracy: OTB success AUC and precision at 20 px
(:func:`algorithms.tracking.evaluation.otb_scores`; a frame without a box counts as IoU 0;
frames whose truth box is empty are left out).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from _report import SHARED_DATA, emit, machine, machine_info, skipped_row, summary_row

from algorithms.tracking.evaluation import otb_scores
from algorithms.tracking.peers import (
    TRACKER_LABELS,
    TrackerUpdate,
    available_trackers,
    make_tracker,
)
from algorithms.types import BoundingBox

DATA = SHARED_DATA / "tracking"
#: frames not timed at the start of each sequence (allocation, caches)
WARM_FRAMES = 5
#: the inputs our own tracker's free parameters were chosen on (``algorithms.tracking.staple``);
#: the table marks them and gives the mean over the others (held out) apart
#: (since 2026-12-24 every shared sequence: ``motion_rate`` and ``psr_train`` were chosen on all
#: six, from three start frames each, ``--starts 0,0.33,0.66``)
CALIBRATION = ("otb_Crossing", "uav123_person11", "dtb70_Surfing06", "otb_Subway_first150",
               "uav123_group1_1_first150", "uav123_wakeboard3_first150",
               "rendered pursuit-straight seed 901", "rendered pursuit-straight seed 905",
               "rendered pursuit-occlusion seed 902", "rendered pursuit-outdoor-park seed 903")
#: report labels
LABELS = {**TRACKER_LABELS, "camshift": "CAMSHIFT + redetection (ours, 3.2.2)",
          "camshift-tutorial": "OpenCV CamShift (tutorial loop)"}


class TutorialCamshift:
    """OpenCV's CamShift tutorial tracker behind the common interface."""

    name = "camshift-tutorial"

    def init(self, rgb: np.ndarray, box: BoundingBox) -> None:
        """Hue histogram of the first box (the tutorial's saturation/value mask)."""
        x, y, w, h = (int(round(v)) for v in (box.x, box.y, box.w, box.h))
        x, y = max(0, x), max(0, y)
        self.window = (x, y, max(1, w), max(1, h))
        hsv = cv2.cvtColor(rgb[y:y + h, x:x + w], cv2.COLOR_RGB2HSV)
        mask = cv2.inRange(hsv, (0, 60, 32), (180, 255, 255))
        self.hist = cv2.calcHist([hsv], [0], mask, [180], [0, 180])
        cv2.normalize(self.hist, self.hist, 0, 255, cv2.NORM_MINMAX)
        self.crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 1)

    def update(self, rgb: np.ndarray) -> TrackerUpdate:
        """Back-projection of the whole frame and ``cv2.CamShift`` from the last window."""
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        bp = cv2.calcBackProject([hsv], [0], self.hist, [0, 180], 1)
        _, win = cv2.CamShift(bp, self.window, self.crit)
        x, y, w, h = (int(v) for v in win)
        if w < 1 or h < 1:
            return TrackerUpdate(None)      # collapsed: keep the last window, report no box
        self.window = (x, y, w, h)
        return TrackerUpdate(BoundingBox(x, y, w, h))


def otb_sequence(folder: Path, frames: int | None) -> tuple[list[np.ndarray],
                                                             list[BoundingBox | None]]:
    """Frames and truth boxes of an OTB folder, as ``testbed pursue`` reads them."""
    from scenarios.commands.pursue import read_sequence

    it, gt, _ = read_sequence(folder, 30.0)
    rgbs = [f.rgb for f, _ in zip(it, range(frames or 10**9))]
    assert gt is not None
    return rgbs, list(gt[:len(rgbs)])


def rendered_flight(scenario: str, seed: int, frames: int | None
                    ) -> tuple[list[np.ndarray], list[BoundingBox | None]]:
    """A registered pursuit scenario's recording, read back as a user's recording would be."""
    from recordings.pursuit_truth import read_pursuit_truth
    from recordings.video import VideoReader
    from scenarios.registry import resolve
    from scenarios.runner import run_scenario

    with tempfile.TemporaryDirectory() as d:
        run_dir, _ = run_scenario(resolve(scenario), seed=seed, out_dir=Path(d) / "run",
                                  overrides=["evaluate=false"])
        rec = run_dir / "recording"
        truth = read_pursuit_truth(rec / "truth.csv")
        with VideoReader(rec / "video.mp4") as video:
            rgbs = [f.rgb for f, _ in zip(video, range(frames or 10**9))]
    boxes = [r.box if r.in_view else None for r in truth[:len(rgbs)]]
    first = next((i for i, b in enumerate(boxes) if b is not None and b.area > 0), None)
    if first is None:
        raise SystemExit(f"{scenario} seed {seed}: the target is never in view")
    return rgbs[first:], boxes[first:]


def make(name: str):
    return TutorialCamshift() if name == "camshift-tutorial" else make_tracker(name)


def bench_sequence(frames: list[np.ndarray], truth: list[BoundingBox | None],
                   names: list[str], starts: tuple[float, ...] = (0.0,)) -> dict:
    """Every tracker over the frames from each start (a fraction of the length), averaged.

    One start at 0 is OTB's one-pass evaluation; several are its temporal robustness
    evaluation (TRE): the trackers start again from the true box at each start frame (the next
    frame with a truth box) and the scores and times are averaged over the starts.
    """
    runs = []
    for f in starts:
        i = int(f * len(frames))
        while i < len(frames) - 1 and (truth[i] is None or truth[i].area <= 0):
            i += 1
        runs.append(_bench_run(frames[i:], truth[i:], names))
    if len(runs) == 1:
        return runs[0]
    out = {**runs[0], "frames": len(frames), "starts": list(starts)}
    for n in names:
        out[n] = {k: round(float(np.mean([r[n][k] for r in runs])), 4) for k in runs[0][n]}
    return out


def _bench_run(frames: list[np.ndarray], truth: list[BoundingBox | None],
               names: list[str]) -> dict:
    """Every tracker over the frames, updated in turn per frame."""
    start = truth[0]
    assert start is not None
    trackers = {n: make(n) for n in names}
    for t in trackers.values():
        t.init(frames[0], start)
    boxes: dict[str, list] = {n: [start] for n in names}
    ms: dict[str, list[float]] = {n: [] for n in names}
    for rgb in frames[1:]:
        for n, t in trackers.items():
            t0 = time.perf_counter()
            u = t.update(rgb)
            ms[n].append(1000 * (time.perf_counter() - t0))
            boxes[n].append(u.box)
    out: dict = {"frames": len(frames), "size": f"{frames[0].shape[1]}x{frames[0].shape[0]}",
                 "truth_boxes": int(sum(b is not None for b in truth))}
    for n in names:
        s = otb_scores(boxes[n][1:], truth[1:])
        warm = ms[n][WARM_FRAMES:] or ms[n]
        out[n] = {"success_auc": round(s["success_auc"], 4),
                  "precision_20px": round(s["precision_20px"], 4),
                  "ms_per_frame": round(statistics.median(warm), 3),
                  "frames_with_box": int(sum(b is not None for b in boxes[n][1:]))}
        print(f"  {n}: AUC {out[n]['success_auc']:.3f}, prec@20 "
              f"{out[n]['precision_20px']:.3f}, {out[n]['ms_per_frame']:.2f} ms/frame",
              flush=True)
    return out


def rankings(res: dict, names: list[str]) -> dict:
    """Does a simulated set rank the trackers as the real sequences do?

    For each rendered scenario (its flights pooled) and for the real sequences, the trackers'
    mean success AUC; Spearman's rank correlation between each scenario's means and the real
    ones (1: the same order; issue 23 asks the hard scenarios to reproduce the real ranking).
    """
    from scipy.stats import spearmanr

    groups: dict[str, list[dict]] = {}
    for k, v in res["sequences"].items():
        if "skipped" in v:
            continue
        key = k.split(" seed ")[0].removeprefix("rendered ") if k.startswith("rendered ") \
            else "real"
        groups.setdefault(key, []).append(v)
    if "real" not in groups or len(names) < 3:
        return {}
    means = {g: [float(np.mean([v[n]["success_auc"] for v in rows])) for n in names]
             for g, rows in groups.items()}
    out = {}
    for g, m in means.items():
        if g == "real":
            continue
        rho = float(spearmanr(m, means["real"]).statistic)
        out[g] = {"spearman_rho": round(rho, 3), "flights": len(groups[g]),
                  "mean_auc": dict(zip(names, (round(x, 4) for x in m))),
                  "real_mean_auc": dict(zip(names, (round(x, 4) for x in means["real"])))}
    return out


def table(res: dict, names: list[str]) -> str:
    """The markdown table: AUC / precision@20 / ms per frame, a row per sequence, the means."""
    seqs = {k: v for k, v in res["sequences"].items() if "skipped" not in v}
    head = "| sequence | " + " | ".join(LABELS.get(n, n) for n in names) + " |"
    lines = [f"Trackers on the same frames ({res['machine']}, OpenCV {res['opencv']}); each cell "
             "success AUC / precision @ 20 px / ms per frame (median, warm)"
             + (f", averaged over starts at {', '.join(map(str, res['starts']))} of each "
                "sequence (TRE)" if len(res.get("starts", [0])) > 1 else "") + ".", "", head,
             "|---|" + "---|" * len(names)]
    for k, v in seqs.items():
        cells = [f"{v[n]['success_auc']:.3f} / {v[n]['precision_20px']:.3f} / "
                 f"{v[n]['ms_per_frame']:.1f}" for n in names]
        tag = ", calibration" if k in CALIBRATION else ""
        lines.append(f"| {k} ({v['size']}, {v['frames']} frames{tag}) | " + " | ".join(cells)
                     + " |")
    for key, label in (("mean_held_out", "mean, held out"), ("mean", "mean, all")):
        m = res.get(key)
        if m:
            lines.append(f"| **{label}** | " + " | ".join(
                f"**{m[n]['success_auc']:.3f}** / {m[n]['precision_20px']:.3f} / "
                f"{m[n]['ms_per_frame']:.1f}" for n in names) + " |")
    for g, r in res.get("ranking", {}).items():
        order = sorted(r["mean_auc"], key=lambda n: -r["mean_auc"][n])
        real = sorted(r["real_mean_auc"], key=lambda n: -r["real_mean_auc"][n])
        lines += ["", f"Ranking on rendered {g} ({r['flights']} flights) against the real "
                  f"sequences: Spearman rho {r['spearman_rho']:.2f} (simulated "
                  f"{' > '.join(order)}; real {' > '.join(real)})."]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DATA, help=f"sequences folder (default {DATA})")
    ap.add_argument("--sequences", help="comma-separated sequence folders (default: every "
                    "folder of --data holding groundtruth_rect.txt)")
    ap.add_argument("--frames", type=int, help="use the first N frames of each sequence")
    ap.add_argument("--rendered", default="pursuit-aerial:2001,pursuit-aerial:2002,"
                    "pursuit-aerial:2003,pursuit-straight:901,pursuit-occlusion:902,"
                    "pursuit-outdoor-park:903,pursuit-occlusion:906,pursuit-outdoor-park:907,"
                    "pursuit-indoor-room:908",
                    help="rendered flights SCENARIO:SEED,... ('' for none)")
    ap.add_argument("--starts", default="0", help="comma-separated start points as fractions "
                    "of each sequence (default 0: OTB's one pass; 0,0.33,0.66: temporal "
                    "robustness, scores averaged over the starts)")
    ap.add_argument("--trackers", help="comma-separated tracker names (default: every one "
                    "the installed OpenCV offers, and camshift-tutorial)")
    ap.add_argument("--out", help="write the results as JSON here")
    ap.add_argument("--table", help="write the markdown table here")
    args = ap.parse_args()
    starts = tuple(float(s) for s in args.starts.split(",") if s.strip())
    if not starts or any(not 0.0 <= s < 1.0 for s in starts):
        raise SystemExit(f"--starts {args.starts!r}: expected fractions in [0, 1), e.g. 0,0.33")
    names = ([s.strip() for s in args.trackers.split(",") if s.strip()] if args.trackers
             else [*available_trackers(), "camshift-tutorial"])
    res: dict = {"machine": machine(), "machine_info": machine_info(),
                 "opencv": cv2.__version__, "trackers": names, "warm_frames": WARM_FRAMES,
                 "starts": list(starts),
                 "sequences": {}, "summary": []}
    if args.sequences:
        folders = [args.data / s.strip() for s in args.sequences.split(",") if s.strip()]
    else:
        folders = sorted(p for p in args.data.glob("*") if (p / "groundtruth_rect.txt").is_file())
    inputs = [(f.name, lambda f=f: otb_sequence(f, args.frames)) for f in folders]
    for item in (s.strip() for s in args.rendered.split(",") if s.strip()):
        scenario, _, seed = item.partition(":")
        inputs.append((f"rendered {scenario} seed {seed}",
                       lambda s=scenario, k=int(seed or 1): rendered_flight(s, k, args.frames)))
    for name, load in inputs:
        if not name.startswith("rendered") and not (args.data / name).is_dir():
            print(f"{name}: skipped, not found", flush=True)
            res["sequences"][name] = {"skipped": "not found"}
            res["summary"].append(skipped_row(f"person tracking ({name})", "not found"))
            continue
        print(name, flush=True)
        frames, truth = load()
        res["sequences"][name] = bench_sequence(frames, truth, names, starts)
    done = [v for v in res["sequences"].values() if "skipped" not in v]
    held = [v for k, v in res["sequences"].items() if "skipped" not in v
            and k not in CALIBRATION]

    def mean(rows: list[dict]) -> dict:
        return {n: {k: round(float(np.mean([v[n][k] for v in rows])), 4)
                    for k in ("success_auc", "precision_20px", "ms_per_frame")} for n in names}
    if held:
        res["mean_held_out"] = mean(held)
    if done:
        res["mean"] = mean(done)
        ours = res["mean"].get("camshift")
        for n in names:
            if n == "camshift" or ours is None:
                continue
            peer = res["mean"][n]
            res["summary"].append(summary_row(
                "person tracker", ours="CAMSHIFT + redetection", peer=LABELS.get(n, n),
                ours_s=ours["ms_per_frame"] / 1000, peer_s=peer["ms_per_frame"] / 1000,
                accuracy=(f"mean OTB AUC {ours['success_auc']:.3f} vs "
                          f"{peer['success_auc']:.3f}"),
                input=f"{len(done)} sequences (s per frame, median warm)",
                resolution="native", note="init on the true first box"))
    res["ranking"] = rankings(res, names)
    text = table(res, names)
    print(text)
    if args.table:
        from recordings.atomic import write_text_atomic

        write_text_atomic(args.table, text)
    emit(res, args.out)


if __name__ == "__main__":
    main()
