"""Fire detection scored the same way on labelled real clips and on synthetic videos.

A clip's score (:class:`ClipScore`): on a fire clip, whether an alarm came at or after its first
fire frame and how many frames later (the delay); on every clip, the false frames (alarms on a
distractor, or before the first fire frame) and the frame error rate (false frames / frames that
could only be false).

For a calibration, each stream is run once per parameter setting and its confirmed regions are
kept as grid-cell marks (:func:`stream_marks`); the alarm of any combination of a flame setting,
a smoke setting, the global-change guard and alarm persistence is then replayed from the marks
(:func:`replay_alarms`) exactly as :class:`~algorithms.fire.quickblaze.QuickBlaze` would raise
it, without running the streams again (``tests/scenarios/test_fire_real.py`` checks the two
agree frame for frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.fire.blocks import gray_world
from algorithms.fire.quickblaze import FireKind, QuickBlaze, QuickBlazeParams, _intensity
from algorithms.fire.suppression import (
    GlobalChangeGuard,
    GlobalChangeParams,
    PersistenceParams,
    box_cells,
    cell_grid,
)
from algorithms.types import BoundingBox
from recordings.errors import RecordingFormatError
from recordings.fire_annotations import read_fire_annotations
from recordings.fire_labels import ClipClass, FireClipLabel, read_fire_labels
from recordings.video import VideoReader

__all__ = ["ClipScore", "LoadedClip", "guard_flags", "load_clip", "read_labelled_clips",
           "replay_alarm_cells", "replay_alarms", "run_detector", "score_flags", "stream_marks",
           "summarise"]


@dataclass(frozen=True, eq=False)
class LoadedClip:
    """A clip's usable frames at the analysis size, with what it is.

    Attributes
    ----------
    name : str
    kind : ClipClass
    frames : list of (H, W, 3) uint8 ndarray
    first_fire : int or None
        Index into ``frames`` of the first fire frame (None: a distractor).
    source : str
        ``"real"``, ``"synthetic"`` or ``"composite"``.
    truth : dict of int to (H, W) bool ndarray, or None
        Per-frame truth regions (index into ``frames``) where the clip is annotated.
    """

    name: str
    kind: ClipClass
    frames: list[NDArray[np.uint8]]
    first_fire: int | None
    source: str = "real"
    truth: dict[int, NDArray[np.bool_]] | None = None
    _cells: dict = field(default_factory=dict, repr=False)  # truth on the grid, per grid


def load_clip(label: FireClipLabel, size: tuple[int, int] = (320, 240),
              max_frames: int | None = None) -> LoadedClip:
    """Decode a labelled clip's usable frames (at most ``max_frames``), resized to ``size``.

    The resize is OpenCV's area filter, as QuickBlaze's own.

    Raises
    ------
    RecordingFormatError
        If the file is missing or not a video, or it has fewer frames than its label's range
        starts at.
    """
    frames: list[NDArray[np.uint8]] = []
    reader = VideoReader(label.path)
    native = (reader.width, reader.height)
    try:
        for fr in reader:
            if fr.index < label.first_frame:
                continue
            if label.last_frame is not None and fr.index > label.last_frame:
                break
            if max_frames is not None and len(frames) >= max_frames:
                break
            rgb = fr.rgb
            if rgb.shape[1::-1] != size:
                rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
            frames.append(np.ascontiguousarray(rgb))
    finally:
        reader.close()
    if len(frames) < 2:
        raise RecordingFormatError(f"{label.path}: {len(frames)} usable frame(s) from frame "
                                   f"{label.first_frame}; a labelled clip needs at least 2")
    first = None if label.first_fire_frame is None else label.first_fire_frame - label.first_frame
    if first is not None and first >= len(frames):
        raise RecordingFormatError(f"{label.path}: first_fire_frame {label.first_fire_frame} "
                                   f"is past the {len(frames)} frames read")
    truth = None
    if label.annotations is not None:
        masks = read_fire_annotations(label.annotations, native, size)
        truth = {k - label.first_frame: m for k, m in masks.items()
                 if 0 <= k - label.first_frame < len(frames)}
    return LoadedClip(label.name, label.kind, frames, first, truth=truth)


@dataclass(frozen=True)
class ClipScore:
    """One clip's result (see the module docstring).

    Attributes
    ----------
    clip : str
    kind : ClipClass
    source : str
    frames : int
    first_alarm : int or None
        Index of the first alarm at or after the first fire frame (fire clips), or of the
        first alarm (distractors).
    delay_frames : int or None
        ``first_alarm - first_fire`` (fire clips that were detected).
    false_frames : int
    frame_error_rate : float or None
        ``false_frames`` over the frames that could only be false (a distractor's frames, a fire
        clip's frames before its first fire frame; None when there are none).
    frame_recall : float or None
        Where the clip is annotated: of the frames whose truth shows fire, the fraction whose
        alarm lies on it (an alarm cell of the persistence grid holding a truth pixel).
    annotated_frames : int
        Frames whose truth shows fire.
    """

    clip: str
    kind: ClipClass
    source: str
    frames: int
    first_alarm: int | None
    delay_frames: int | None
    false_frames: int
    frame_error_rate: float | None
    frame_recall: float | None = None
    annotated_frames: int = 0

    @property
    def detected(self) -> bool:
        """A fire clip raised the alarm at or after its first fire frame."""
        return self.kind.has_fire and self.delay_frames is not None

    def as_dict(self) -> dict:
        """For ``metrics.json``."""
        return {"clip": self.clip, "kind": self.kind.value, "source": self.source,
                "frames": self.frames, "first_alarm": self.first_alarm,
                "delay_frames": self.delay_frames, "false_frames": self.false_frames,
                "frame_error_rate": self.frame_error_rate, "frame_recall": self.frame_recall,
                "annotated_frames": self.annotated_frames}


def _recall(clip: LoadedClip, cells: NDArray[np.bool_] | None, cell_px: int
            ) -> tuple[float | None, int]:
    """Fraction of truth-positive frames whose alarm cells hold a truth pixel."""
    if clip.truth is None or cells is None:
        return None, 0
    gh, gw = cells.shape[1:]
    key = (cell_px, gh, gw)
    cached = clip._cells.get(key)
    if cached is None:
        index = np.array([k for k, m in clip.truth.items() if m.any()], int)
        grid = np.zeros((index.size, gh, gw), bool)
        for i, k in enumerate(index):
            m = clip.truth[int(k)]
            pad = np.zeros((gh * cell_px, gw * cell_px), bool)
            pad[:m.shape[0], :m.shape[1]] = m[:gh * cell_px, :gw * cell_px]
            grid[i] = pad.reshape(gh, cell_px, gw, cell_px).any(axis=(1, 3))
        cached = clip._cells[key] = (index, grid)
    index, grid = cached
    if not index.size:
        return None, 0
    return float((grid & cells[index]).any(axis=(1, 2)).mean()), int(index.size)


def read_labelled_clips(labels: str, clips: str, setting: str = "clips"
                        ) -> list[FireClipLabel]:
    """The labels of a scenario's ``labels`` CSV, clips resolved in its ``clips`` folder.

    Both settings are relative to the repository root unless absolute; a missing folder is a
    :class:`ConfigError` naming ``setting``.
    """
    from scenarios import repo_path
    from scenarios.config import ConfigError

    folder = repo_path(clips)
    if not folder.is_dir():
        raise ConfigError(f"{setting}: folder {folder} not found (the real clips the labels "
                          "name; the shared ones live in ../shared/data/fire beside the "
                          "repository)")
    return read_fire_labels(repo_path(labels), folder)


def score_flags(clip: LoadedClip, flags: Sequence[bool] | NDArray[np.bool_],
                cells: NDArray[np.bool_] | None = None, cell_px: int = 16) -> ClipScore:
    """Score per-frame alarms of one clip.

    ``cells``: the alarm's grid cells per frame (``(frames, rows, cols)``, as
    :func:`replay_alarms` gives them), for the frame recall of an annotated clip.
    """
    f = np.asarray(flags, bool)
    if f.size != len(clip.frames):
        raise ValueError(f"{clip.name}: {f.size} flags for {len(clip.frames)} frames")
    recall, annotated = _recall(clip, cells, cell_px)
    if clip.first_fire is None:
        hits = np.flatnonzero(f)
        n_false = int(f.sum())
        return ClipScore(clip.name, clip.kind, clip.source, f.size,
                         int(hits[0]) if hits.size else None, None, n_false, n_false / f.size,
                         recall, annotated)
    pre = f[:clip.first_fire]
    hits = np.flatnonzero(f[clip.first_fire:])
    first = int(hits[0]) + clip.first_fire if hits.size else None
    return ClipScore(clip.name, clip.kind, clip.source, f.size, first,
                     None if first is None else first - clip.first_fire, int(pre.sum()),
                     float(pre.mean()) if pre.size else None, recall, annotated)


def run_detector(params: QuickBlazeParams, streams: Sequence[FireKind | str],
                 clip: LoadedClip) -> tuple[ClipScore, float]:
    """Run a fresh detector over a clip; its score and the processing time in seconds."""
    import time

    det = QuickBlaze(params, streams)
    flags = np.zeros(len(clip.frames), bool)
    results = []
    t0 = time.perf_counter()
    for k, f in enumerate(clip.frames):
        r = det.step(f)
        flags[k] = r.alarm
        results.append(r.regions)
    busy = time.perf_counter() - t0
    cells = None
    if clip.truth is not None:
        cell = params.suppression.persistence.cell_px
        h, w = clip.frames[0].shape[:2]
        sx, sy = params.analysis_size[0] / w, params.analysis_size[1] / h
        shape = cell_grid(params.analysis_size, cell)
        cells = np.zeros((len(clip.frames), *shape), bool)
        for k, regions in enumerate(results):
            for g in regions:
                b = g.box
                ys, xs = box_cells(BoundingBox(b.x * sx, b.y * sy, b.w * sx, b.h * sy), cell,
                                   shape)
                cells[k, ys, xs] = True
    return score_flags(clip, flags, cells, params.suppression.persistence.cell_px), busy


def _bare(params: QuickBlazeParams) -> QuickBlazeParams:
    """``params`` with the guard and persistence off (the streams' own confirmations)."""
    s = params.suppression
    return replace(params, suppression=replace(
        s, persistence=PersistenceParams(), global_change=GlobalChangeParams()))


def stream_marks(params: QuickBlazeParams, stream: FireKind | str, clip: LoadedClip,
                 cell_px: int) -> NDArray[np.bool_]:
    """``(frames, rows, cols)``: grid cells marked by the regions one stream confirmed.

    The marks are those of :class:`~algorithms.fire.suppression.PersistenceFilter` (each box's
    cells and their neighbours). Frames must be at ``params.analysis_size``.
    """
    det = QuickBlaze(_bare(params), (stream,))
    size = params.analysis_size
    shape = cell_grid(size, cell_px)
    out = np.zeros((len(clip.frames), *shape), bool)
    for k, f in enumerate(clip.frames):
        if f.shape[1::-1] != size:
            raise ValueError(f"{clip.name}: frames are {f.shape[1]}x{f.shape[0]}, the analysis "
                             f"size is {size[0]}x{size[1]}")
        for g in det.step(f).confirmed:
            ys, xs = box_cells(g.box, cell_px, shape)
            out[k, ys, xs] = True
    return out


def guard_flags(params: QuickBlazeParams, clip: LoadedClip,
                guard: GlobalChangeParams) -> NDArray[np.bool_]:
    """Frames the global-change guard holds back (on the balanced intensity, as QuickBlaze)."""
    g = GlobalChangeGuard(guard)
    out = np.zeros(len(clip.frames), bool)
    for k, f in enumerate(clip.frames):
        small = gray_world(f) if params.color_balance else f
        out[k] = g.update(_intensity(small))
    return out


def replay_alarms(marks: Sequence[NDArray[np.bool_]], held: NDArray[np.bool_] | None,
                  persistence: PersistenceParams) -> NDArray[np.bool_]:
    """Per-frame alarms of the streams' marks combined, as :meth:`QuickBlaze.step` raises them.

    ``held``: frames the global-change guard holds back (None: guard off).
    """
    return replay_alarm_cells(marks, held, persistence).any(axis=(1, 2))


def replay_alarm_cells(marks: Sequence[NDArray[np.bool_]], held: NDArray[np.bool_] | None,
                       persistence: PersistenceParams) -> NDArray[np.bool_]:
    """The grid cells of :func:`replay_alarms`'s alarms, ``(frames, rows, cols)``.

    The cells of the kept regions (with their neighbours); a frame alarms when it has one.
    """
    d = marks[0].copy()
    for m in marks[1:]:
        d |= m
    if held is not None:
        d[held] = False
    if not persistence.enabled:
        return d
    c = np.cumsum(d, axis=0, dtype=np.int32)
    n = persistence.window
    counts = c.copy()
    counts[n:] -= c[:-n]
    return (counts >= persistence.frames) & d


def summarise(scores: Sequence[ClipScore]) -> dict:
    """Fire clips detected, median delay, mean and worst frame error rate over distractors."""
    fire = [s for s in scores if s.kind.has_fire]
    dis = [s for s in scores if not s.kind.has_fire]
    delays = [s.delay_frames for s in fire if s.delay_frames is not None]
    fer = [s.frame_error_rate for s in dis if s.frame_error_rate is not None]
    recall = [s.frame_recall for s in fire if s.frame_recall is not None]
    worst = max(dis, key=lambda s: s.frame_error_rate or 0.0) if dis else None
    return {"fire_clips": len(fire), "fire_clips_detected": sum(s.detected for s in fire),
            "missed": [s.clip for s in fire if not s.detected],
            "median_delay_frames": float(np.median(delays)) if delays else None,
            "distractors": len(dis),
            "mean_distractor_frame_error_rate": float(np.mean(fer)) if fer else None,
            "max_distractor_frame_error_rate": max(fer) if fer else None,
            "worst_distractor": worst.clip if worst is not None else None,
            "pre_fire_false_frames": sum(s.false_frames for s in fire),
            "mean_frame_recall": float(np.mean(recall)) if recall else None,
            "annotated_clips": len(recall)}
