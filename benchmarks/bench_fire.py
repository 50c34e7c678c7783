"""QuickBlaze throughput at 320x240, decoding excluded, single process.

Run: ``python benchmarks/bench_fire.py [--set benchmark] [--seed 2] [--clips DIR]
[--repeats 3] [--out FILE.json]``.

The videos are the ``fire-benchmark`` set (the scenario's seed and size: 30 videos of 10 s at
15 fps, 320x240, generated in memory first), plus, with ``--clips``, every video in that folder
(decoded to memory and resized to 320x240 first). Each video is run through a fresh detector with
the calibrated parameters once untimed (warm-up) and then ``--repeats`` times; the median time is
kept (``_report.median_time``; building the detector is not timed). Reported per set and
detector: frames per second per video, their median and the worst video.
``quickblaze-2threads`` runs the flame and smoke streams of each frame on two threads (the
parallel streams of Figure 2.1), to measure whether that pays here. Goals: >= 400 fps for
QuickBlaze, single process (issue 5); >= 800 fps median (the fire-on-real-video issue).
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
from _report import emit, machine, machine_info, median_time, summary_row

from algorithms.fire.quickblaze import FlameStream, FrameFeatures, QuickBlaze, SmokeStream
from scenarios.runner import RunContext
from scenarios.runners.fire_benchmark import generate_set, load_quickblaze_params

STREAMS = {"quickblaze": ("flame", "smoke"), "flame": ("flame",), "smoke": ("smoke",)}


def _fps_single(frames: list[np.ndarray], detector: str, params, repeats: int) -> float:
    def run(det: QuickBlaze) -> None:
        for f in frames:
            det.step(f)

    t = median_time(run, repeats, setup=lambda: QuickBlaze(params, STREAMS[detector]))
    return len(frames) / t.median_s


def _fps_threads(frames: list[np.ndarray], params, pool: ThreadPoolExecutor,
                 repeats: int) -> float:
    def run(streams: tuple[FlameStream, SmokeStream]) -> None:
        flame, smoke = streams
        last: list[np.ndarray] = []  # the last two intensity frames, as QuickBlaze keeps them
        for k, f in enumerate(frames):
            feats = FrameFeatures.of(f, last)
            last = [*last, feats.intensity][-2:]
            a = pool.submit(flame.step, f, k, feats)
            smoke.step(f, k, feats)
            a.result()

    t = median_time(run, repeats, setup=lambda: (FlameStream(params), SmokeStream(params)))
    return len(frames) / t.median_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--set", default="benchmark", choices=["benchmark", "calibration"])
    ap.add_argument("--seed", type=int, default=2, help="fire-benchmark's seed")
    ap.add_argument("--clips", help="also time every video in this folder")
    ap.add_argument("--repeats", "--repeat", dest="repeats", type=int, default=3,
                    help="timed runs per video after one warm-up run; the median is reported")
    ap.add_argument("--out")
    args = ap.parse_args()
    params = load_quickblaze_params("default")
    benchmark: dict[str, list[np.ndarray]] = {}
    clips: dict[str, list[np.ndarray]] = {}
    ctx = RunContext(Path("."), args.seed, np.random.SeedSequence(args.seed),
                     lambda *a: None)
    for spec, _, frames, _ in generate_set(args.set, ctx, 10.0, 15.0):
        benchmark[spec.name] = [f.rgb for f in frames]
    if args.clips:
        from recordings.video import VideoReader

        for p in sorted(Path(args.clips).iterdir()):
            if p.suffix.lower() in (".mp4", ".avi"):
                clips[p.name] = [cv2.resize(fr.rgb, (320, 240), interpolation=cv2.INTER_AREA)
                                 for _, fr in zip(range(600), VideoReader(p))]
    res: dict = {"machine": machine(), "machine_info": machine_info(),
                 "analysis_size": "320x240", "repeats": args.repeats, "warmup": 1,
                 "sets": {}}
    groups = {f"fire-{args.set} (seed {args.seed})": benchmark, "clips": clips}
    with ThreadPoolExecutor(1) as pool:
        for group, vids in groups.items():
            if not vids:
                continue
            out = res["sets"][group] = {"videos": len(vids)}
            for det in ("quickblaze", "flame", "smoke", "quickblaze-2threads"):
                fps = {}
                for name, frames in vids.items():
                    if det == "quickblaze-2threads":
                        fps[name] = _fps_threads(frames, params, pool, args.repeats)
                    else:
                        fps[name] = _fps_single(frames, det, params, args.repeats)
                worst = min(fps, key=fps.get)
                med = statistics.median(fps.values())
                out[det] = {"median_fps": round(med, 1), "worst_fps": round(fps[worst], 1),
                            "worst_video": worst, "fps": {k: round(v, 1) for k, v in fps.items()}}
                print(f"{group}, {det}: median {med:.0f} fps, worst {fps[worst]:.0f} fps "
                      f"({worst})", flush=True)
    res["summary"] = [
        summary_row(f"fire detection, {det}", ours="QuickBlaze", peer=None,
                    ours_s=1 / v["median_fps"], peer_s=None,
                    input=f"{group}, {res['sets'][group]['videos']} videos "
                    "(s per frame, median over videos)", resolution="320x240",
                    note=f"worst video {v['worst_fps']:.0f} fps; no peer")
        for group, g in res["sets"].items() for det, v in g.items()
        if det in ("quickblaze", "quickblaze-2threads")]
    emit(res, args.out)


if __name__ == "__main__":
    main()
