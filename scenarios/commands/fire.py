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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2

from algorithms.fire.quickblaze import FireDetector, QuickBlaze, QuickBlazeParams
from algorithms.types import ImageFrame
from recordings.errors import RecordingFormatError
from recordings.video import VideoReader, VideoWriter
from scenarios.outputs import output_folder

__all__ = ["FireCommandConfig", "FireDetector", "FireResult", "run_fire"]

_COLOURS = {"flame": (255, 0, 0), "smoke": (0, 0, 255)}


def _calibrated() -> QuickBlazeParams:
    from scenarios.runners.fire_benchmark import load_quickblaze_params

    return load_quickblaze_params()


@dataclass(frozen=True, kw_only=True)
class FireCommandConfig:
    """Configuration of ``testbed fire``.

    Attributes
    ----------
    detector : FireDetector
    params : QuickBlazeParams
        Default: the frozen parameters ``testbed run fire-calibrate-real`` chose on the shared
        real clips and the synthetic calibration sets (``scenarios/params/quickblaze.yaml``);
        ``--params FILE`` replaces them, ``--set params.KEY=VALUE`` changes one.
    write_video : bool
        Write ``annotated.mp4`` (red boxes flame, blue boxes smoke).
    """

    detector: FireDetector = FireDetector.QUICKBLAZE
    params: QuickBlazeParams = field(default_factory=_calibrated)
    write_video: bool = True


@dataclass(frozen=True)
class FireResult:
    """What ``testbed fire`` found (the content of ``events.json``).

    Attributes
    ----------
    source : str
    detector : FireDetector
    frames : int
        Frames read.
    truncated : bool
        The video ended before the frame count its container declares.
    first_alarm_frame : int or None
        0-based index of the first alarm frame.
    first_alarm_time_s : float or None
    alarm_frames : int
    fps : float or None
        Processing rate, decoding and writing excluded.
    flags : tuple of int
        Per-frame alarm, 0/1.
    regions : dict
        Per alarm frame (index as text): the regions' ``kind`` and ``box`` (x0, y0, x1, y1).
    out_dir : Path
    """

    source: str
    detector: FireDetector
    frames: int
    truncated: bool
    first_alarm_frame: int | None
    first_alarm_time_s: float | None
    alarm_frames: int
    fps: float | None
    flags: tuple[int, ...]
    regions: dict[str, list[dict[str, Any]]]
    out_dir: Path

    def events(self) -> dict[str, Any]:
        """The ``events.json`` mapping."""
        return {"source": self.source, "detector": self.detector.value, "frames": self.frames,
                "truncated": self.truncated, "first_alarm_frame": self.first_alarm_frame,
                "first_alarm_time_s": self.first_alarm_time_s,
                "alarm_frames": self.alarm_frames, "fps": self.fps, "flags": list(self.flags),
                "regions": self.regions}


def run_fire(source: str | Path, config: FireCommandConfig | None = None, *,
             out_dir: str | Path = "runs/fire",
             progress: Callable[[int, int, str], None] | None = None) -> FireResult:
    """Run a detector over a video; write ``events.json`` (and the annotated video).

    ``out_dir`` follows the output rule of :mod:`scenarios.outputs` (absent, empty or an earlier
    ``fire`` output, never a folder holding the video).
    """
    config = config or FireCommandConfig()
    det = QuickBlaze(config.params, config.detector.streams)
    reader = VideoReader(source)
    flags: list[int] = []
    regions: dict[str, list[dict[str, Any]]] = {}
    first: int | None = None
    first_t: float | None = None
    busy = 0.0
    with output_folder(out_dir, "fire", inputs=[source]) as tmp:
        writer = (VideoWriter(tmp / "annotated.mp4", reader.fps or 25.0) if config.write_video
                  else None)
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
                    progress(fr.index + 1, reader.declared_frames or 0, "frames")
        finally:
            reader.close()
        if writer is not None:
            writer.close()
        n = len(flags)
        if n < 2:  # an image file opens as a one-frame video: nothing could ever alarm
            raise RecordingFormatError(f"{source}: {n} frame(s) read; fire detection needs a "
                                       "video (at least 2 frames: both streams work on motion)")
        result = FireResult(str(source), config.detector, n, reader.truncated, first, first_t,
                            int(sum(flags)), n / busy if busy > 0 else None, tuple(flags),
                            regions, Path(out_dir))
        (tmp / "events.json").write_text(json.dumps(result.events()) + "\n", encoding="utf-8")
    return result
