"""``fire-calibration`` and ``fire-benchmark``: the chapter's evaluation on synthetic videos.

The benchmark set mirrors Table 2.2: 20 videos with flame and/or smoke (flame-only, smoke-only,
both; day and night; indoor and outdoor; fires 1-20 m away) and 10 distractor videos (orange
balloon, red jacket, white shirt, headlights at night, neon sign, dust). The calibration set
mirrors T-1..T-3: two fire-and-smoke videos and an orange-balloon distractor. Every video's
properties are drawn from the ranges below with the run's seed.

Reported as Tables 2.3-2.5 for the three detectors: the truth first-fire frame and each
detector's first detection, the frame error rate (% of frames flagged) on each distractor, and
frames per second (decoding excluded); plus a plot of detection delay per video.

Beside them, the same parameters on the labelled real clips (``real_labels``, default the shared
clips of ``../shared/data/fire``): fire clips found, median delay, the frame error rate of every
real distractor and fps, so the sim-to-real gap is a number in every run. Without the clips
(``real: auto`` and the folder absent) the report says so and the run goes on.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from algorithms.checks import POSITIVE, POSITIVE_INT, validated
from algorithms.fire.quickblaze import FireDetector, QuickBlaze, QuickBlazeParams
from scenarios import PARAMS_DIR, repo_path
from scenarios.config import ConfigError, build, read_yaml_mapping
from scenarios.runner import RunContext, RunOutcome, save_figure

__all__ = ["FireBenchmarkConfig", "load_quickblaze_params", "run", "video_specs"]

DEFAULT_PARAMS = PARAMS_DIR / "quickblaze.yaml"
#: focal length of the 320x240 analysis image for a 60 deg horizontal field of view
FOCAL_PX = 277.0


class FireSet(enum.StrEnum):
    """The synthetic video sets (see the module docstring)."""

    CALIBRATION = "calibration"  # T-1..T-3: 2 fire videos and 1 distractor, for calibration
    BENCHMARK = "benchmark"      # Table 2.2: 20 fire and 10 distractor videos
    HARD = "hard"                # 6 fire and 12 distractor videos with real CCTV's conditions


class RealClips(enum.StrEnum):
    """Whether a fire run scores the labelled real clips too."""

    AUTO = "auto"        # when the clip folder exists
    REQUIRE = "require"  # the folder must exist
    SKIP = "skip"        # (not "on"/"off": YAML reads those as booleans)


@dataclass(frozen=True, kw_only=True)
@validated(duration_s=POSITIVE, fps=POSITIVE, real_max_frames=POSITIVE_INT)
class FireBenchmarkConfig:
    """Configuration of the ``fire_benchmark`` runner.

    Attributes
    ----------
    set : FireSet
    duration_s, fps : float
        Length and rate of each video.
    params : str
        QuickBlaze parameter file (``default``: ``scenarios/params/quickblaze.yaml``).
    detectors : list of FireDetector
    real : RealClips
        ``auto``: score the real clips when their folder exists; ``require``: they must;
        ``skip``.
    real_labels, real_clips : str
        Label CSV and clip folder (:func:`recordings.fire_labels.read_fire_labels`; relative to
        the repository root unless absolute).
    real_max_frames : int
        Usable frames kept per real clip.
    """

    set: FireSet = FireSet.BENCHMARK
    duration_s: float = 10.0
    fps: float = 15.0
    params: str = "default"
    detectors: list[FireDetector] = field(default_factory=lambda: list(FireDetector))
    real: RealClips = RealClips.AUTO
    real_labels: str = "scenarios/labels/fire_shared.csv"
    real_clips: str = "../shared/data/fire"
    real_max_frames: int = 300




def load_quickblaze_params(path: str | Path = "default") -> QuickBlazeParams:
    """QuickBlaze parameters from YAML (keys of :class:`QuickBlazeParams`, nested)."""
    p = DEFAULT_PARAMS if str(path) == "default" else Path(path)
    data = read_yaml_mapping(p, "QuickBlaze parameter", empty_ok=True)
    try:
        return build(QuickBlazeParams, data, "quickblaze")
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


#: the hard set's videos: (kind, background, distractor or None, camera effects)
HARD_VIDEOS: tuple[tuple[str, str, str | None, dict], ...] = (
    ("both", "yard", "traffic", {"exposure_swing": 0.1, "jpeg_quality": 35, "shake_px": 0.5}),
    ("flame", "night", "headlight_glare", {"jpeg_quality": 30}),
    ("smoke", "warehouse", "grey_person", {"jpeg_quality": 35, "exposure_swing": 0.1}),
    ("both", "room", "orange_vest", {"shake_px": 1.0}),
    ("smoke", "yard", "fog", {"jpeg_quality": 40}),
    ("flame", "yard", "traffic", {"white_balance_swing": 0.08}),
    ("distractor", "yard", "traffic", {"jpeg_quality": 30, "exposure_swing": 0.1}),
    ("distractor", "yard", "traffic", {"shake_px": 0.7, "jpeg_quality": 35}),
    ("distractor", "warehouse", "traffic", {"white_balance_swing": 0.1}),
    ("distractor", "room", "grey_person", {"jpeg_quality": 35}),
    ("distractor", "warehouse", "orange_vest", {"exposure_swing": 0.1}),
    ("distractor", "night", "headlight_glare", {"shake_px": 1.0, "jpeg_quality": 30}),
    ("distractor", "room", "steam", {}),
    ("distractor", "yard", "fog", {"jpeg_quality": 40}),
    ("distractor", "yard", "rain", {"jpeg_quality": 35}),
    ("distractor", "room", None, {"light_switch_s": 5.0}),
    ("distractor", "yard", None, {"pan_px_s": 15.0, "jpeg_quality": 40}),
    ("distractor", "warehouse", "orange_vest", {"exposure_swing": 0.2,
                                                "white_balance_swing": 0.1}),
)


def video_specs(which: str, rng: np.random.Generator, duration_s: float, fps: float) -> list:
    """The set's video specifications (see the module docstring for what is drawn)."""
    from sim.fire_effects import FlameParams, SmokeParams
    from sim.fire_video import CameraEffects, DistractorSpec, FireVideoSpec

    def flame(bg_floor: float) -> FlameParams:
        dist = float(rng.uniform(1.0, 20.0))
        height_m = float(rng.uniform(0.4, 1.2))
        h = FOCAL_PX * height_m / dist * 2.0  # a grown flame is about twice its fuel's size
        return FlameParams(base_uv=(float(rng.uniform(60, 260)), bg_floor + float(
            rng.uniform(-10, 10))), full_height_px=max(8.0, h),
            full_width_px=max(4.0, h * float(rng.uniform(0.3, 0.5))),
            ignition_s=float(rng.uniform(0.5, 0.3 * duration_s)),
            growth_s=float(rng.uniform(2.0, 6.0)), opacity=float(rng.uniform(0.8, 1.0)),
            glow=float(rng.uniform(0.0, 0.8)))

    def smoke(base: tuple[float, float], start: float) -> SmokeParams:
        grey = float(rng.uniform(190, 235))
        return SmokeParams(source_uv=base, start_s=start, rise_px_s=float(rng.uniform(8, 25)),
                           drift_px_s=float(rng.uniform(-6, 6)),
                           spread_px_s=float(rng.uniform(3, 8)),
                           max_opacity=float(rng.uniform(0.25, 0.45)),
                           color=(int(grey), int(grey + 2), int(min(255, grey + 12))))

    backgrounds = ["room", "warehouse", "yard", "night"]
    specs: list = []
    if which == "hard":
        for k, (kind, bg, dk, cam) in enumerate(HARD_VIDEOS):
            floor = float(rng.uniform(170, 215))
            f = flame(floor)
            flames = (f,) if kind in ("both", "flame") else ()
            smokes = ()
            if kind in ("both", "smoke"):
                base = (f.base_uv[0], f.base_uv[1] - 0.6 * f.full_height_px) if flames else (
                    float(rng.uniform(60, 260)), floor)
                smokes = (smoke(base, f.ignition_s + 1.0 if flames else float(
                    rng.uniform(0.5, 0.3 * duration_s))),)
            y = float(rng.uniform(90, 190))
            dis = () if dk is None else (DistractorSpec(  # type: ignore[arg-type]
                kind=dk, start_uv=(float(rng.uniform(20, 80)), y),
                end_uv=(float(rng.uniform(220, 300)), y + float(rng.uniform(-10, 10))),
                size_px=float(rng.uniform(30, 70))),)
            tag = "D" if kind == "distractor" else ""
            specs.append((FireVideoSpec(
                name=f"H{tag}{k + 1:02d}_{kind if not tag else dk or next(iter(cam))}_{bg}",
                background=bg, duration_s=duration_s, fps=fps,  # type: ignore[arg-type]
                flames=flames, smokes=smokes, distractors=dis, camera=CameraEffects(**cam),
                noise_sigma=3.0), kind))
        return specs
    fire_kinds = (["both", "both"] if which == "calibration" else
                  ["both"] * 7 + ["flame"] * 7 + ["smoke"] * 6)
    for k, kind in enumerate(fire_kinds):
        bg = backgrounds[k % 4]
        floor = float(rng.uniform(170, 215))
        f = flame(floor)
        flames = (f,) if kind in ("both", "flame") else ()
        smokes = ()
        if kind in ("both", "smoke"):
            base = (f.base_uv[0], f.base_uv[1] - 0.6 * f.full_height_px) if flames else (
                float(rng.uniform(60, 260)), floor)
            start = f.ignition_s + float(rng.uniform(0.5, 2.0)) if flames else float(
                rng.uniform(0.5, 0.3 * duration_s))
            smokes = (smoke(base, start),)
        specs.append((FireVideoSpec(name=f"{which[0].upper()}{k + 1:02d}_{kind}_{bg}",
                                    background=bg, duration_s=duration_s, fps=fps,  # type: ignore
                                    flames=flames, smokes=smokes), kind))
    distractors = (["balloon"] if which == "calibration" else
                   ["balloon", "balloon", "red_jacket", "white_shirt", "headlights",
                    "neon_sign", "dust", "dust", "red_jacket", "white_shirt"])
    for k, kind in enumerate(distractors):
        bg = "night" if kind in ("headlights", "neon_sign") else backgrounds[k % 3]
        y = float(rng.uniform(80, 200))
        d = DistractorSpec(kind=kind, start_uv=(float(rng.uniform(20, 80)), y),  # type: ignore
                           end_uv=(float(rng.uniform(220, 300)), y + float(rng.uniform(-20, 20))),
                           size_px=float(rng.uniform(25, 90)))
        specs.append((FireVideoSpec(name=f"{which[0].upper()}D{k + 1:02d}_{kind}_{bg}",
                                    background=bg, duration_s=duration_s, fps=fps,  # type: ignore
                                    distractors=(d,)), "distractor"))
    return specs


def generate_set(which: str, ctx: RunContext, duration_s: float, fps: float) -> Iterator[tuple]:
    """``(spec, kind, frames, truth)`` of each video of a set, one at a time.

    The specs come from ``ctx.rng(0)``, video ``i`` is generated with seed ``seed * 1000 + i``,
    and each background kind is rendered once, when first needed.
    """
    from sim.fire_video import generate, render_background

    backgrounds: dict[str, np.ndarray] = {}
    for i, (spec, kind) in enumerate(video_specs(which, ctx.rng(0), duration_s, fps)):
        if spec.background not in backgrounds:
            backgrounds[spec.background] = render_background(spec.background, (320, 240),
                                                             ctx.seed)
        frames, truth = generate(spec, ctx.seed * 1000 + i,
                                 background=backgrounds[spec.background])
        yield spec, kind, frames, truth


def truth_summary(spec: object, truth: object) -> dict:
    """What the truth of one video is, for metrics.json."""
    return {"video": spec.name, "truth_first_frame": truth.first_fire_frame,  # type: ignore
            "truth_flame_pixels": int(truth.flame_masks.sum()),  # type: ignore[attr-defined]
            "truth_smoke_pixels": int(truth.smoke_masks.sum())}  # type: ignore[attr-defined]


def run(config: FireBenchmarkConfig, ctx: RunContext) -> RunOutcome:
    """Generate the set, run the detectors, tabulate."""
    params = load_quickblaze_params(config.params)
    n_videos = len(video_specs(config.set, ctx.rng(0), config.duration_s, config.fps))
    rows = []
    busy = {d: 0.0 for d in config.detectors}
    frames_done = 0
    examples = []
    sets = generate_set(config.set, ctx, config.duration_s, config.fps)
    for i, (spec, kind, frames, truth) in enumerate(sets):
        row: dict = {**truth_summary(spec, truth), "kind": kind, "frames": len(frames)}
        for d in config.detectors:
            det = QuickBlaze(params, d.streams)
            first, flagged, shown = None, 0, None
            t0 = time.perf_counter()
            for fr in frames:
                r = det.step(fr.rgb)
                if r.alarm:
                    flagged += 1
                    if first is None:
                        first, shown = fr.index, (fr.rgb, r.regions)
            busy[d] += time.perf_counter() - t0
            row[d] = {"first_detection_frame": first, "frame_error_rate": flagged / len(frames),
                      "flagged_frames": flagged}
            if d == "quickblaze" and shown is not None and len(examples) < 6:
                examples.append((spec.name, *shown))
        frames_done += len(frames)
        rows.append(row)
        ctx.progress(i + 1, n_videos, "videos")
    for d in config.detectors:
        ctx.timings[f"{d}_fps"] = frames_done / busy[d] if busy[d] > 0 else math.nan
    fire = [r for r in rows if r["kind"] != "distractor"]
    dis = [r for r in rows if r["kind"] == "distractor"]
    summary: dict = {}
    for d in config.detectors:
        detected = [r for r in fire if r[d]["first_detection_frame"] is not None]
        delays = [r[d]["first_detection_frame"] - r["truth_first_frame"] for r in detected]
        summary[d] = {"fire_videos_detected": len(detected), "fire_videos": len(fire),
                      "median_delay_frames": float(np.median(delays)) if delays else None,
                      "mean_distractor_frame_error_rate":
                          float(np.mean([r[d]["frame_error_rate"] for r in dis])) if dis
                          else None}
    qb_never_later = None
    if {"quickblaze", "flame", "smoke"} <= set(config.detectors):
        qb_never_later = all(
            r["quickblaze"]["first_detection_frame"] is not None and all(
                r[s]["first_detection_frame"] is None or r["quickblaze"]["first_detection_frame"]
                <= r[s]["first_detection_frame"] for s in ("flame", "smoke"))
            for r in fire if any(r[s]["first_detection_frame"] is not None
                                 for s in ("flame", "smoke")))
    real = _score_real(config, params, ctx)
    metrics = {"videos": rows, "summary": summary,
               "quickblaze_never_later_than_single_streams": qb_never_later,
               "real": real}
    plots = [_plot_delays(ctx, fire, config.detectors)]
    if examples:
        plots.append(_plot_examples(ctx, examples))
    report = _tables(rows, config.detectors, ctx.timings) + "\n\n" + _real_tables(
        summary.get("quickblaze"), real, config, ctx.timings)
    qb = summary.get("quickblaze")
    passed = None
    if qb and config.set == "benchmark":
        passed = bool(qb["fire_videos_detected"] == qb["fire_videos"] and qb_never_later and
                      (qb["mean_distractor_frame_error_rate"] or 0) <= 0.01)
    return RunOutcome(metrics, report, plots, passed)


def _score_real(config: FireBenchmarkConfig, params: QuickBlazeParams, ctx: RunContext
                ) -> dict | None:
    """QuickBlaze on the labelled real clips (None when they are off or absent)."""
    from scenarios.evaluation.fire import (
        load_clip,
        read_labelled_clips,
        run_detector,
        summarise,
    )

    if config.real == RealClips.SKIP:
        return None
    folder = repo_path(config.real_clips)
    if not folder.is_dir():
        if config.real == RealClips.REQUIRE:
            raise ConfigError(f"real_clips: folder {folder} not found (real: require)")
        return {"absent": str(folder)}
    labels = read_labelled_clips(config.real_labels, config.real_clips, "real_clips")
    scores, busy, frames = [], 0.0, 0
    for i, lab in enumerate(labels):
        clip = load_clip(lab, params.analysis_size, config.real_max_frames)
        sc, t = run_detector(params, FireDetector.QUICKBLAZE.streams, clip)
        scores.append(sc)
        busy += t
        frames += len(clip.frames)
        ctx.progress(i + 1, len(labels), "real clips")
    ctx.timings["real_quickblaze_fps"] = frames / busy if busy > 0 else math.nan
    return {"labels": config.real_labels, "max_frames": config.real_max_frames,
            "summary": summarise(scores), "clips": [s.as_dict() for s in scores]}


def _real_tables(sim: dict | None, real: dict | None, config: FireBenchmarkConfig,
                 timings: dict) -> str:
    out = ["## Sim and real side by side (QuickBlaze, the same parameters)", ""]
    if real is None:
        return "\n".join(out + ["Real clips: skipped (`real: skip`)."])
    if "absent" in real:
        return "\n".join(out + [f"Real clips not found at `{real['absent']}`: no real figure "
                                "in this run."])
    r = real["summary"]

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.1f}"

    out += ["| figure | synthetic (this set) | real clips |", "|---|---|---|"]
    if sim is not None:
        out += [f"| fire videos found | {sim['fire_videos_detected']}/{sim['fire_videos']} | "
                f"{r['fire_clips_detected']}/{r['fire_clips']} |",
                f"| median delay [frames] | {sim['median_delay_frames']} | "
                f"{r['median_delay_frames']} |",
                f"| mean distractor FER [%] | {pct(sim['mean_distractor_frame_error_rate'])} | "
                f"{pct(r['mean_distractor_frame_error_rate'])} |"]
    out += [f"| worst distractor FER [%] | - | {pct(r['max_distractor_frame_error_rate'])} "
            f"({r['worst_distractor']}) |",
            f"| fps (320x240, decoding excluded) | {timings.get('quickblaze_fps', math.nan):.0f} "
            f"| {timings.get('real_quickblaze_fps', math.nan):.0f} |", "",
            f"Real clips: labels `{real['labels']}`, at most {real['max_frames']} usable frames "
            f"each; missed: {', '.join(r['missed']) or 'none'}.", "",
            "| real clip | kind | first alarm | delay | false frames | FER [%] | frame recall "
            "[%] |", "|---|---|---|---|---|---|---|"]
    for c in real["clips"]:
        out.append(f"| {c['clip']} | {c['kind']} | {c['first_alarm']} | {c['delay_frames']} | "
                   f"{c['false_frames']} | {pct(c['frame_error_rate'])} | "
                   f"{pct(c['frame_recall'])} |")
    return "\n".join(out)


def _tables(rows: list, detectors: list[str], timings: dict) -> str:
    def cell(v: object) -> str:
        return "not detected" if v is None else str(v)

    fire = [r for r in rows if r["kind"] != "distractor"]
    dis = [r for r in rows if r["kind"] == "distractor"]
    out = ["## Table 2.3: first fire frame (truth) and first detection", "",
           "| video | kind | truth | " + " | ".join(detectors) + " |",
           "|---|---|---|" + "---|" * len(detectors)]
    for r in fire:
        out.append(f"| {r['video']} | {r['kind']} | {r['truth_first_frame']} | " + " | ".join(
            cell(r[d]["first_detection_frame"]) for d in detectors) + " |")
    out += ["", "## Table 2.4: frame error rate on the distractors (% of frames flagged)", "",
            "| video | " + " | ".join(detectors) + " |", "|---|" + "---|" * len(detectors)]
    for r in dis:
        out.append(f"| {r['video']} | " + " | ".join(
            f"{100 * r[d]['frame_error_rate']:.1f}" for d in detectors) + " |")
    out += ["", "## Table 2.5: frames per second (320x240, decoding excluded, this machine)", "",
            "| detector | fps |", "|---|---|"]
    out += [f"| {d} | {timings.get(f'{d}_fps', float('nan')):.0f} |" for d in detectors]
    out += ["", "First detection: the first frame whose alarm is raised (0-based); delay = first "
            "detection - truth first frame; frame error rate = flagged frames / frames of a "
            "distractor video."]
    return "\n".join(out)


def _plot_delays(ctx: RunContext, fire: list, detectors: list[str]) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 3.5))
    x = np.arange(len(fire))
    width = 0.8 / max(1, len(detectors))
    for k, d in enumerate(detectors):
        delays = [np.nan if r[d]["first_detection_frame"] is None else
                  r[d]["first_detection_frame"] - r["truth_first_frame"] for r in fire]
        ax.bar(x + k * width, delays, width, label=d)
    ax.set_xticks(x + 0.4 - width / 2, [r["video"][:3] for r in fire], fontsize=7)
    ax.set_ylabel("detection delay [frames]")
    ax.set_title("Detection delay per fire video (missing bar: not detected)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "delays.png")


def _plot_examples(ctx: RunContext, examples: list) -> str:
    import cv2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(examples), figsize=(3.2 * len(examples), 2.8), squeeze=False)
    for ax, (name, rgb, regions) in zip(axes[0], examples):
        img = rgb.copy()
        for g in regions:
            x0, y0, x1, y1 = (int(round(v)) for v in g.box.xyxy)
            cv2.rectangle(img, (x0, y0), (x1, y1), (255, 0, 0) if g.kind == "flame"
                          else (0, 0, 255), 2)
        ax.imshow(img)
        ax.set_title(name, fontsize=7)
        ax.axis("off")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "detections.png")
