"""``testbed fire``: QuickBlaze on any video file or camera URL OpenCV opens.

Writes an annotated video (red boxes flame, blue boxes smoke), ``events.json`` and a summary
line. ``events.json`` holds ``frames`` (frames read), ``first_alarm_frame`` (0-based, or null),
``first_alarm_time_s``, ``alarm_frames`` (how many frames raised the alarm), ``fps`` (processing
rate, decoding and writing excluded), ``flags`` (per-frame alarm, 0/1) and ``regions`` (per
alarm frame: boxes and kinds).

Decided behaviour: an unreadable path or a file that is not a video, and a video with no
decodable frame: a clear error (exit code 2). Grayscale video: decoded to three equal channels
(no flame colour can then pass, by design of the colour model). Frames that change size: an
error naming the frame. An all-black video: processed, no alarm (colour balance leaves it
untouched).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Literal

import cv2

from algorithms.fire.quickblaze import QuickBlaze, QuickBlazeParams
from algorithms.types import ImageFrame
from recordings.atomic import atomic_dir
from recordings.video import VideoReader, VideoWriter

__all__ = ["run_fire"]

_COLOURS = {"flame": (255, 0, 0), "smoke": (0, 0, 255)}


def run_fire(source: str | Path, *, out_dir: str | Path = "runs/fire",
             detector: Literal["quickblaze", "flame", "smoke"] = "quickblaze",
             params: QuickBlazeParams | None = None, write_video: bool = True,
             progress: object = None) -> dict:
    """Run a detector over a video; returns the ``events.json`` content.

    ``params`` defaults to the calibrated file ``scenarios/params/quickblaze.yaml``.
    """
    streams = {"quickblaze": ("flame", "smoke"), "flame": ("flame",),
               "smoke": ("smoke",)}[detector]
    if params is None:  # the frozen, calibrated parameters (scenarios/params/quickblaze.yaml)
        from scenarios.fire_benchmark import load_quickblaze_params

        params = load_quickblaze_params()
    det = QuickBlaze(params, streams)
    reader = VideoReader(source)
    flags: list[int] = []
    regions: dict[str, list] = {}
    first: int | None = None
    first_t: float | None = None
    busy = 0.0
    with atomic_dir(out_dir) as tmp:
        writer = VideoWriter(tmp / "annotated.mp4", reader.fps or 25.0) if write_video else None
        try:
            for fr in reader:
                t0 = time.perf_counter()
                r = det.step(fr.rgb)
                busy += time.perf_counter() - t0
                flags.append(int(r.alarm))
                if r.alarm:
                    regions[str(fr.index)] = [
                        {"kind": g.kind, "box": [round(v, 1) for v in g.box.xyxy]}
                        for g in r.regions]
                    if first is None:
                        first, first_t = fr.index, fr.t_s
                if writer is not None:
                    img = fr.rgb.copy()
                    for g in r.regions:
                        x0, y0, x1, y1 = (int(round(v)) for v in g.box.xyxy)
                        cv2.rectangle(img, (x0, y0), (x1, y1), _COLOURS[g.kind], 2)
                    writer.write(ImageFrame(fr.t_s, img, fr.index))
                if progress:
                    progress(fr.index + 1, reader.declared_frames or 0, "frames")  # type: ignore
        finally:
            reader.close()
        if writer is not None:
            writer.close()
        n = len(flags)
        events = {"source": str(source), "detector": detector, "frames": n,
                  "truncated": reader.truncated, "first_alarm_frame": first,
                  "first_alarm_time_s": first_t, "alarm_frames": int(sum(flags)),
                  "fps": n / busy if busy > 0 else None, "flags": flags, "regions": regions}
        (tmp / "events.json").write_text(json.dumps(events) + "\n", encoding="utf-8")
    return events
