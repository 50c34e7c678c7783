"""QuickBlaze throughput at 320x240, decoding excluded, single process.

Run: ``python benchmarks/bench_fire.py [--clips DIR] [--out FILE.json]``.

Frames of each clip are decoded first (to memory), then the detector's ``step`` is timed.
Clips: every video in ``--clips`` (default ``../shared/data/fire`` when present). Reports frames
per second per clip, their median and the worst. (Issue 5's goal: >= 400 fps on the benchmark
videos; the synthetic benchmark set is not built yet, so the real clips stand in.)
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from _report import emit, machine  # noqa: E402  (benchmarks/ helper)

from algorithms.fire.quickblaze import QuickBlaze
from recordings.video import VideoReader


def clip_fps(path: Path, detector: str = "quickblaze", max_frames: int = 600) -> float:
    frames = []
    for fr in VideoReader(path):
        frames.append(fr.rgb)
        if len(frames) >= max_frames:
            break
    streams = {"quickblaze": ("flame", "smoke"), "flame": ("flame",), "smoke": ("smoke",)}
    det = QuickBlaze(streams=streams[detector])
    t0 = time.perf_counter()
    for f in frames:
        det.step(f)
    return len(frames) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    default = Path(__file__).resolve().parents[2] / "shared" / "data" / "fire"
    ap.add_argument("--clips", default=str(default))
    ap.add_argument("--out")
    args = ap.parse_args()
    clips = sorted(p for p in Path(args.clips).iterdir() if p.suffix in (".mp4", ".avi"))
    res = {"machine": machine(), "analysis_size": "320x240",
           "fps": {p.name: round(clip_fps(p), 1) for p in clips}}
    v = list(res["fps"].values())
    res["median_fps"] = statistics.median(v) if v else None
    res["worst_fps"] = min(v) if v else None
    emit(res, args.out)


if __name__ == "__main__":
    main()
