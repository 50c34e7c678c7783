"""``fire-composite-real``: synthetic fire over real footage, with exact truth.

Every labelled real distractor clip (default: the shared ones) becomes a fire video: the
generator's flame and/or smoke (:mod:`sim.fire_effects`) is composited over its frames
(:func:`sim.fire_video.composite_over`) from an onset frame drawn with the run's seed, at a
place, size and growth drawn likewise. The background, its traffic, lights and camera are real;
the truth (first fire frame, per-frame masks) is exact. Reported per clip: the false frames
before the onset (the clip's own frame error rate), whether the fire was found after it and the
delay, for the frozen parameters (or ``params``) with the suppression as configured in them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from algorithms.checks import POSITIVE, POSITIVE_INT, UNIT, validated
from algorithms.fire.quickblaze import FireDetector
from recordings.fire_labels import ClipClass
from scenarios.evaluation.fire import (
    LoadedClip,
    load_clip,
    read_labelled_clips,
    run_detector,
    summarise,
)
from scenarios.runner import RunContext, RunOutcome
from scenarios.runners.fire_benchmark import load_quickblaze_params

__all__ = ["FireCompositeConfig", "composite_clip", "run"]


@dataclass(frozen=True, kw_only=True)
@validated(max_frames=POSITIVE_INT, fps=POSITIVE, onset_fraction=UNIT)
class FireCompositeConfig:
    """Configuration of ``fire-composite-real``.

    Attributes
    ----------
    labels, clips : str
        Label CSV and clip folder (relative to the repository root unless absolute); only the
        distractor clips are used.
    max_frames : int
        Usable frames kept per clip.
    fps : float
        Time base of the composited effects (frame ``k`` is at ``k / fps``).
    onset_fraction : float
        The onset is drawn uniformly in the first ``onset_fraction`` of each clip's frames
        (after a first quarter of it, so that there are frames to be false on).
    params : str
        QuickBlaze parameter file (``default``: ``scenarios/params/quickblaze.yaml``).
    """

    labels: str = "scenarios/labels/fire_shared.csv"
    clips: str = "../shared/data/fire"
    max_frames: int = 300
    fps: float = 15.0
    onset_fraction: float = 0.6
    params: str = "default"


def composite_clip(clip: LoadedClip, kind: str, rng: np.random.Generator, fps: float,
                   onset_fraction: float, seed: int) -> LoadedClip:
    """``clip`` with a flame (``kind`` ``flame``), smoke (``smoke``) or both over it."""
    from sim.fire_effects import FlameParams, SmokeParams
    from sim.fire_video import composite_over

    h, w = clip.frames[0].shape[:2]
    n = len(clip.frames)
    onset = int(rng.integers(n // 4, max(n // 4 + 1, int(onset_fraction * n))))
    base = (float(rng.uniform(0.15, 0.85) * w), float(rng.uniform(0.55, 0.9) * h))
    height = float(rng.uniform(0.08, 0.3) * h)
    flames = (FlameParams(base_uv=base, full_height_px=height,
                          full_width_px=height * float(rng.uniform(0.3, 0.5)),
                          ignition_s=onset / fps, growth_s=float(rng.uniform(2.0, 6.0)),
                          opacity=float(rng.uniform(0.8, 1.0)),
                          glow=float(rng.uniform(0.0, 0.6))),) if kind != "smoke" else ()
    grey = float(rng.uniform(150, 225))
    smokes = (SmokeParams(source_uv=(base[0], base[1] - (0.6 * height if flames else 0.0)),
                          start_s=onset / fps, rise_px_s=float(rng.uniform(8, 25)),
                          drift_px_s=float(rng.uniform(-6, 6)),
                          spread_px_s=float(rng.uniform(3, 8)),
                          max_opacity=float(rng.uniform(0.25, 0.45)),
                          color=(int(grey), int(grey + 2), int(min(255, grey + 10)))),
              ) if kind != "flame" else ()
    frames, truth = composite_over(clip.frames, fps, flames, smokes, seed)
    cls = {"flame": ClipClass.FIRE, "smoke": ClipClass.SMOKE}.get(kind, ClipClass.FIRE_SMOKE)
    return LoadedClip(f"{clip.name}+{kind}", cls, [f.rgb for f in frames],
                      truth.first_fire_frame, source="composite")


def run(config: FireCompositeConfig, ctx: RunContext) -> RunOutcome:
    """Composite, detect, tabulate."""
    params = load_quickblaze_params(config.params)
    labels = [lab for lab in read_labelled_clips(config.labels, config.clips)
              if not lab.kind.has_fire]
    rng = ctx.rng(0)
    kinds = ("both", "flame", "smoke")
    scores, onsets, busy, frames = [], [], 0.0, 0
    for i, lab in enumerate(labels):
        clip = composite_clip(load_clip(lab, params.analysis_size, config.max_frames),
                              kinds[i % 3], rng, config.fps, config.onset_fraction,
                              ctx.seed * 1000 + i)
        sc, t = run_detector(params, FireDetector.QUICKBLAZE.streams, clip)
        scores.append(sc)
        onsets.append(clip.first_fire)
        busy += t
        frames += len(clip.frames)
        ctx.progress(i + 1, len(labels), "clips")
    ctx.timings["quickblaze_fps"] = frames / busy if busy > 0 else float("nan")
    summary = summarise(scores)
    metrics = {"params": config.params, "summary": summary,
               "clips": [{**s.as_dict(), "onset_frame": o} for s, o in zip(scores, onsets)]}
    lines = ["## Synthetic fire over real distractor clips (exact truth)", "",
             f"QuickBlaze with `{config.params}` parameters; onsets, places and sizes drawn "
             f"with seed {ctx.seed}. Found {summary['fire_clips_detected']}/"
             f"{summary['fire_clips']}, median delay {summary['median_delay_frames']} frames, "
             f"{summary['pre_fire_false_frames']} false frames before the onsets.", "",
             "| clip + effect | onset frame | first alarm | delay | false frames before onset "
             "| FER before onset [%] |", "|---|---|---|---|---|---|"]
    for s, onset in zip(scores, onsets):
        fer = "-" if s.frame_error_rate is None else f"{100 * s.frame_error_rate:.1f}"
        lines.append(f"| {s.clip} | {onset} | {s.first_alarm} | {s.delay_frames} | "
                     f"{s.false_frames} | {fer} |")
    return RunOutcome(metrics, "\n".join(lines), [])
