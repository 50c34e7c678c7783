"""``testbed pursue``: the tracker (and the filters, given odometry) on any recording.

Sources: a video file (OpenCV), an OTB-style sequence folder (``img/`` + optional
``groundtruth_rect.txt``), or a plain folder of images. With ground truth the run is scored
with the OTB measures, side by side with the OpenCV trackers the installed OpenCV offers.
With navdata (CSV) or a MAVLink log, and intrinsics, the joint EKF and both baselines run on
the tracker's boxes.

Decided behaviour: a box outside the image or smaller than 4x4 px, NaN or backwards navdata,
an unreadable source: a clear error (exit code 2). A video shorter than the navdata: the
filters run over the video's frames; navdata after the last frame is ignored (and counted in
``metrics.json``). Navdata and frames are associated by time stamp on one clock
(``--navdata-offset`` shifts the navdata).
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from algorithms.errors import ValidationError
from algorithms.tracking.camshift import CamshiftParams
from algorithms.tracking.evaluation import otb_scores
from algorithms.tracking.peers import (
    TRACKER_LABELS,
    TrackerName,
    available_trackers,
    make_tracker,
)
from algorithms.tracking.staple import StapleParams
from algorithms.types import BoundingBox, CameraIntrinsics, ImageFrame
from recordings.atomic import write_text_atomic
from recordings.errors import RecordingFormatError
from recordings.text import read_text_file
from scenarios.config import ConfigError
from scenarios.outputs import output_folder

__all__ = ["PursueConfig", "PursueResult", "parse_box", "pursue",
           "read_sequence"]

_IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")


def parse_box(text: str) -> BoundingBox:
    """``x,y,w,h`` (commas, tabs or spaces) into a box."""
    parts = text.replace("\t", ",").replace(" ", ",").split(",")
    parts = [p for p in parts if p]
    if len(parts) != 4:
        raise ValidationError(f"box {text!r}: expected x,y,w,h")
    try:
        return BoundingBox(*(float(p) for p in parts))
    except ValueError:
        raise ValidationError(f"box {text!r}: expected four numbers x,y,w,h") from None


def read_sequence(source: str | Path, fps: float
                  ) -> tuple[Iterator[ImageFrame], list[BoundingBox | None] | None, str]:
    """Frames of a video or image folder, the OTB ground truth if any, and a kind label.

    ``fps`` times the frames of an image folder (a video has its own time stamps).
    """
    src = Path(source)
    if src.is_dir():
        img_dir = src / "img" if (src / "img").is_dir() else src
        files = sorted(p for p in img_dir.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES)
        if not files:
            raise RecordingFormatError(f"{img_dir}: no images ({', '.join(_IMAGE_SUFFIXES)})")
        gt = None
        gt_path = src / "groundtruth_rect.txt"
        if gt_path.exists():
            gt = []
            text = read_text_file(gt_path, "OTB ground truth (one x,y,w,h line per image)")
            for lineno, line in enumerate(text.splitlines(), start=1):
                if not line.strip():
                    continue
                try:
                    b = parse_box(line)
                except ValidationError as exc:
                    raise RecordingFormatError(f"{gt_path}:{lineno}: {exc}") from None
                gt.append(b if b.area > 0 else None)
            if not gt:
                raise RecordingFormatError(f"{gt_path}: holds no box (expected one x,y,w,h "
                                           "line per frame)")
            if len(gt) != len(files):
                raise RecordingFormatError(
                    f"{gt_path}: {len(gt)} boxes for the {len(files)} images of {img_dir}; "
                    "expected one x,y,w,h line per image (0,0,0,0 where the target is absent)")

        def frames() -> Iterator[ImageFrame]:
            for i, f in enumerate(files):
                bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if bgr is None:
                    raise RecordingFormatError(f"{f}: not a readable image")
                yield ImageFrame(i / fps, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), i)

        return frames(), gt, "otb" if gt is not None else "images"
    from recordings.video import VideoReader

    reader = VideoReader(src)
    return iter(reader), None, "video"


def _camera_txt(source: Path) -> CameraIntrinsics | None:
    path = (source.parent if source.is_file() else source) / "camera.txt"
    if not path.exists():
        return None
    text = read_text_file(path, "camera.txt ('fx fy cx cy width height [k1 k2 p1 p2]')")
    rows = [ln.split() for ln in text.splitlines() if ln.strip() and
            not ln.startswith("#")]
    try:
        v = rows[0]
        return CameraIntrinsics(int(v[4]), int(v[5]), float(v[0]), float(v[1]), float(v[2]),
                                float(v[3]), tuple(float(x) for x in v[6:]))
    except (IndexError, ValueError, ValidationError) as exc:
        raise RecordingFormatError(f"{path}: expected 'fx fy cx cy width height "
                                   f"[k1 k2 p1 p2]' ({exc})") from None


@dataclass(frozen=True, kw_only=True)
class PursueConfig:
    """Configuration of ``testbed pursue``.

    Attributes
    ----------
    tracker_name : TrackerName
        The tracker whose boxes ``track.csv``, the OTB scores and the filters use: ``camshift``
        (the chapter's, 3.2.2) or one of OpenCV's (:mod:`algorithms.tracking.peers`).
    tracker : CamshiftParams
        The chapter's tracker (3.2.2) with its defaults.
    staple : StapleParams
        Our correlation-filter tracker (``--tracker staple``) with its defaults.
    ekf_params : str
        Parameter file of the joint EKF and the sensor-correction baseline; ``default`` is the
        fitted ``scenarios/params/joint_ekf.yaml``.
    compare_opencv : bool
        Also run every other tracker the installed OpenCV offers (and the chapter's, when
        another is the tracker), on sequences with ground truth: ``peers`` in the metrics.
    peers : list of str or None
        With ``compare_opencv``, only these trackers (None: every one available; CSRT and TLD
        take 30-70 ms a frame).
    folder_fps : float
        Frame rate given to image folders (they carry no time stamps; OTB's sequences are
        mostly 30 fps). Videos use their own time stamps.
    navdata_offset_s : float
        Seconds added to the navdata's time stamps, to put them on the video's clock.
    """

    tracker_name: TrackerName = TrackerName.CAMSHIFT
    tracker: CamshiftParams = field(default_factory=CamshiftParams)
    staple: StapleParams = field(default_factory=StapleParams)
    ekf_params: str = "default"
    compare_opencv: bool = True
    peers: list[str] | None = None
    folder_fps: float = 30.0
    navdata_offset_s: float = 0.0

    def __post_init__(self) -> None:
        bad = [n for n in self.peers or [] if n not in {t.value for t in TrackerName}]
        if bad:
            raise ConfigError(f"peers: unknown tracker(s) {bad}; expected some of "
                              f"{[t.value for t in TrackerName]}")
        if not (math.isfinite(self.folder_fps) and self.folder_fps > 0):
            raise ConfigError(f"folder_fps: expected a positive frame rate, got "
                              f"{self.folder_fps}")
        if not math.isfinite(self.navdata_offset_s):
            raise ConfigError(f"navdata_offset_s: expected a finite number of seconds, got "
                              f"{self.navdata_offset_s}")


@dataclass(frozen=True)
class PursueResult:
    """What ``testbed pursue`` measured (``metrics.json`` holds :attr:`metrics`).

    Attributes
    ----------
    metrics : dict
        ``source`` (path, kind, frames), ``tracker`` (name, tracked fraction), ``timing``,
        ``otb`` and ``peers`` (with ground truth), ``localization`` (with odometry).
    out_dir : Path
    """

    metrics: dict[str, Any]
    out_dir: Path

    @property
    def frames(self) -> int:
        """Frames read."""
        return int(self.metrics["source"]["frames"])

    @property
    def tracked_fraction(self) -> float:
        """Frames with a tracker box."""
        return float(self.metrics["tracker"]["tracked_fraction"])

    @property
    def otb(self) -> dict[str, float] | None:
        """Success AUC and precision at 20 px of the tracker, with ground truth."""
        return self.metrics.get("otb")


def pursue(source: str | Path, config: PursueConfig | None = None, *,
           init: BoundingBox | None = None, navdata: str | None = None,
           mavlink: str | None = None, intrinsics: CameraIntrinsics | None = None,
           out_dir: str | Path = "runs/pursue",
           progress: Callable[[int, int, str], None] | None = None) -> PursueResult:
    """Run the tracker (and filters) on a recording; write and return its metrics."""
    config = config or PursueConfig()
    src = Path(source)
    if not src.exists() and "://" not in str(source):
        raise RecordingFormatError(f"{source}: no such video file or image folder")
    frames, gt, kind = read_sequence(src, config.folder_fps)
    if init is None:
        if gt is None:
            raise ValidationError("no initial box: pass --init x,y,w,h (the sequence has no "
                                  "groundtruth_rect.txt)")
        if gt[0] is None:
            raise ValidationError("no initial box: the first box of groundtruth_rect.txt is "
                                  "empty (the target is absent); pass --init x,y,w,h")
        init = gt[0]
    samples = None
    if navdata or mavlink:
        from recordings.mavlink import DEFAULT_START_UNIX_S, read_mavlink_navdata
        from recordings.navdata_csv import read_navdata_csv

        samples = (read_navdata_csv(navdata).samples if navdata else
                   read_mavlink_navdata(mavlink, t0_unix_s=DEFAULT_START_UNIX_S).samples)
        if config.navdata_offset_s:
            from algorithms.types import NavdataSample

            samples = [NavdataSample(s.t_s + config.navdata_offset_s, *s.as_array()[1:])
                       for s in samples]
        intrinsics = intrinsics or _camera_txt(src)
        if intrinsics is None:
            raise ValidationError("odometry given but no camera intrinsics: pass --intrinsics "
                                  "fx,fy,cx,cy (or put camera.txt beside the video)")
    primary = make_tracker(config.tracker_name, config.tracker, config.staple)
    names = [n for n in available_trackers() if n != primary.name
             and (config.peers is None or n in config.peers)] \
        if config.compare_opencv and gt else []
    others = {n: make_tracker(n, config.tracker, config.staple) for n in names}
    rows, boxes, stamps, phases, times = [], [], [], [], []
    other_boxes: dict[str, list] = {n: [] for n in others}
    other_ms: dict[str, list] = {n: [] for n in others}
    sample_imgs = []
    started = False
    with output_folder(out_dir, "pursue", inputs=[source, navdata, mavlink]) as tmp:
        for fr in frames:
            if not started:
                primary.init(fr.rgb, init)
                started = True
                box, phase, dist, thr, ms = init, "init", None, None, None
            else:
                t0 = time.perf_counter()
                u = primary.update(fr.rgb)
                ms = 1000 * (time.perf_counter() - t0)
                box, dist, thr = u.box, None, None
                phase = "tracking" if u.box is not None else "lost"
                last = getattr(primary, "last", None)
                if last is not None:  # the chapter's tracker says more: phase and distance
                    phase, dist, thr, ms = (last.phase.value, last.distance, last.threshold,
                                            last.elapsed_ms)
            for name, other in others.items():
                t0 = time.perf_counter()
                if not other_boxes[name]:
                    other.init(fr.rgb, init)
                    other_boxes[name].append(init)
                else:
                    other_boxes[name].append(other.update(fr.rgb).box)
                other_ms[name].append(1000 * (time.perf_counter() - t0))
            boxes.append(box)
            stamps.append(fr.t_s)
            phases.append(phase)
            times.append(ms)
            rows.append([fr.index, f"{fr.t_s:.6f}", phase,
                         *(["", "", "", ""] if box is None else
                           [f"{v:.2f}" for v in (box.x, box.y, box.w, box.h)]),
                         "" if dist is None else f"{dist:.4f}", "" if thr is None else
                         f"{thr:.4f}"])
            if fr.index % 50 == 0 and len(sample_imgs) < 6:
                sample_imgs.append((fr.rgb.copy(), box, None if gt is None or fr.index >= len(gt)
                                    else gt[fr.index], fr.index))
            if progress:
                progress(fr.index + 1, 0, "tracking")
        if not started:
            raise RecordingFormatError(f"{source}: contains no frames")
        with (tmp / "track.csv").open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["frame", "t_s", "phase", "x", "y", "w", "h", "distance", "threshold"])
            w.writerows(rows)
        tr_ms = [t for t, p in zip(times, phases) if t is not None and p == "tracking"]
        rd_ms = [t for t, p in zip(times, phases) if t is not None and p not in ("tracking",
                                                                                 "init")]
        metrics: dict = {
            "source": {"path": str(source), "kind": kind, "frames": len(boxes)},
            "tracker": {"name": primary.name,
                        "tracked_fraction": float(np.mean([b is not None for b in boxes]))},
            "timing": {"tracking_ms_median": float(np.median(tr_ms)) if tr_ms else None,
                       "redetection_ms_median": float(np.median(rd_ms)) if rd_ms else None},
        }
        if gt is not None:
            n = min(len(gt), len(boxes))
            metrics["otb"] = otb_scores(boxes[:n], gt[:n])
            metrics["peers"] = {name: {**otb_scores(other_boxes[name][:n], gt[:n]),
                                       "ms_median": float(np.median(other_ms[name][1:]
                                                                    or other_ms[name]))}
                                for name in others}
        if samples is not None:
            from scenarios.evaluation.pursuit import load_ekf_params, localization

            if not samples:
                raise RecordingFormatError(f"{navdata or mavlink}: holds no navdata sample")
            if samples[0].t_s > stamps[-1] or samples[-1].t_s < stamps[0]:
                raise ValidationError(
                    f"the navdata ({samples[0].t_s:.3f}-{samples[-1].t_s:.3f} s) does not "
                    f"overlap the frames ({stamps[0]:.3f}-{stamps[-1]:.3f} s); put them on one "
                    "clock with --navdata-offset SECONDS")
            joint, sensor = load_ekf_params(config.ekf_params, "tracker")
            run = localization(samples, stamps, boxes, intrinsics, joint, sensor)
            used = sum(1 for s in samples if s.t_s <= stamps[-1] + 1e-9)
            metrics["localization"] = {"navdata_samples": len(samples),
                                       "navdata_after_last_frame": len(samples) - used,
                                       "frames_with_box": int(run.measured.sum())}
            with (tmp / "estimates.csv").open("w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(["t_s"] + [f"{m}_{a}_m" for m in run.estimates for a in "xyz"])
                for i, t in enumerate(run.t_s):
                    w.writerow([f"{t:.6f}"] + [f"{v:.4f}" for m in run.estimates
                                               for v in run.estimates[m][i]])
        write_text_atomic(tmp / "metrics.json", json.dumps(metrics, indent=2) + "\n")
        _draw_samples(tmp / "frames.png", sample_imgs)
        lines = [f"# testbed pursue: {source}", "", f"{len(boxes)} frames ({kind}).", ""]
        if "otb" in metrics:
            lines += ["| tracker | success AUC | precision @ 20 px | ms/frame |",
                      "|---|---|---|---|",
                      f"| {TRACKER_LABELS.get(primary.name, primary.name)} | "
                      f"{metrics['otb']['success_auc']:.3f} | "
                      f"{metrics['otb']['precision_20px']:.3f} | "
                      f"{metrics['timing']['tracking_ms_median'] or 0:.2f} |"]
            for name, v in metrics.get("peers", {}).items():
                lines.append(f"| {TRACKER_LABELS.get(name, name)} | "
                             f"{v['success_auc']:.3f} | "
                             f"{v['precision_20px']:.3f} | {v['ms_median']:.2f} |")
        lines += ["", "Per-frame boxes and phases: `track.csv`. ![frames](frames.png)", ""]
        write_text_atomic(tmp / "report.md", "\n".join(lines))
    return PursueResult(metrics, Path(out_dir))


def _draw_samples(path: Path, samples: list) -> None:
    if not samples:
        return
    tiles = []
    for rgb, box, truth, idx in samples:
        img = rgb.copy()
        for b, c in ((truth, (255, 255, 0)), (box, (255, 0, 255))):
            if b is not None:
                x0, y0, x1, y1 = (int(round(v)) for v in b.xyxy)
                cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), c, 2)
        cv2.putText(img, f"#{idx}", (5, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2)
        h = 240
        tiles.append(cv2.resize(img, (int(img.shape[1] * h / img.shape[0]), h)))
    strip = np.concatenate(tiles, axis=1)
    cv2.imwrite(str(path), cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))

