"""Runner ``field_mock``: the hand-held RGB-D sequence of the mock field and its reconstruction.

Renders :func:`sim.field.handheld_pass` with the PrimeSense Carmine 1.09 model (640 x 480,
30 fps, 0.35-1.4 m, seeded depth noise) and writes it as a TUM RGB-D recording with
``groundtruth.txt`` (the recording chapter 6's reconstruction reads), plus the truth a
reconstruction is judged against: ``fruits.json`` (each fruit's ellipsoid in the world frame:
centre, semi-axes, rotation, volume) and per-frame label images (``labels/<index>.png``, ids of
:data:`sim.field.FIELD_LABELS`). Metrics describe the sensor model as simulated: missing depth
(out of range, edges, leaves), the error of the valid depth against the exact depth by depth
band, and how many frames see each fruit.

With ``reconstruction.enabled`` (the default) the recording then goes through chapter 6's
pipeline exactly as ``testbed reconstruct`` runs it
(:func:`scenarios.commands.reconstruct.reconstruct`):
odometry, fusion, model-based frames, fruit masks, the three ellipsoid fits on raw and model-based
clouds. The fruit masks come from chapter 4's dense segmentation (``masks: segmentation``),
trained on frames of a separate rows field (:class:`MockReconstruction`), as 6.2.3 reuses
Qureshi et al.'s model; ``masks: truth`` uses the rendered labels instead, isolating the fits from
segmentation errors. The report gives the trajectory's ATE and RPE against the truth (as evo
computes them) and Table 6.1 for fruits A and B: truth against direct, MSAC and SIFT differences
on model-based and raw clouds (semi-axes, volume, axis ratio and their errors).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from algorithms.checks import NON_NEGATIVE, POSITIVE_INT, validated
from algorithms.segmentation.dense import SegmentationParams
from algorithms.types import Trajectory
from recordings.atomic import write_text_atomic
from recordings.tum import DEFAULT_DEPTH_SCALE, TumRgbdSequence, write_tum_rgbd
from scenarios.commands.reconstruct import ReconstructConfig
from scenarios.config import ConfigError
from scenarios.runner import RunContext, RunOutcome, save_figure
from sim.field import FIELD_LABELS, FieldCameraParams, FieldParams

__all__ = ["FieldMockConfig", "MockReconstruction", "run"]

#: Table 6.1 truth (semi-axes in cm: major, minor 1, minor 2) of the chapter's fruits A and B.
TABLE_6_1_TRUTH_CM = {"A": (8.9, 5.1, 5.1), "B": (7.8, 5.2, 5.2)}


def _training_world() -> FieldParams:
    return FieldParams(stage="mature", rows=2, plants_per_row=6)


@dataclass(frozen=True, kw_only=True)
class MockReconstruction:
    """The reconstruction evaluated on the mock recording.

    Attributes
    ----------
    enabled : bool
    masks : {"segmentation", "truth"}
        Fruit masks from the dense segmentation (6.2.3) or from the rendered labels.
    training_world : FieldParams
        Rows field whose frames train the segmenter (a different world from the mock field, so
        no plant is in both).
    training_rows : list of int
    training_frames_per_row, training_stride : int
        Frames taken from each training row's pass, ``stride`` video frames apart.
    segmentation : SegmentationParams
        Chapter 4's method (defaults of 4.2.3, with a 200k-descriptor dictionary sample).
    pipeline : ReconstructConfig
        ``fruits`` is 2 here: 6.2.4 sets k by hand from the known fruit count.
    ate_bar_m, volume_error_bar : float
        The issue's bars: ATE RMSE <= 1 cm; MSAC volume error <= 5 % on each fruit
        (model-based clouds).
    """

    enabled: bool = True
    masks: str = "segmentation"
    training_world: FieldParams = field(default_factory=_training_world)
    training_rows: list[int] = field(default_factory=lambda: [0, 1])
    training_frames_per_row: int = 4
    training_stride: int = 20
    segmentation: SegmentationParams = field(
        default_factory=lambda: SegmentationParams(dictionary_descriptors=200_000))
    pipeline: ReconstructConfig = field(default_factory=lambda: ReconstructConfig(fruits=2))
    ate_bar_m: float = 0.01
    volume_error_bar: float = 0.05

    def __post_init__(self) -> None:
        if self.masks not in ("segmentation", "truth"):
            raise ConfigError(f"reconstruction.masks: expected 'segmentation' or 'truth', got "
                              f"{self.masks!r}")


@dataclass(frozen=True, kw_only=True)
@validated(frames=POSITIVE_INT, depth_bands_m=NON_NEGATIVE)
class FieldMockConfig:
    """Configuration of the ``field_mock`` runner.

    Attributes
    ----------
    world : FieldParams
        The mock field (``layout: mock``; :meth:`FieldParams.mock`). A YAML ``world`` mapping
        changes only the keys it names.
    camera : FieldCameraParams
        The Carmine (:meth:`FieldCameraParams.carmine`); a YAML ``camera`` mapping changes only
        the keys it names.
    frames : int
        Frames of the pass (the dissertation's sequence has 400).
    depth_bands_m : list of float
        Edges of the depth bands of the error statistics.
    reconstruction : MockReconstruction
        Chapter 6's pipeline on the recording and its evaluation.
    """

    world: FieldParams = field(default_factory=FieldParams.mock)
    camera: FieldCameraParams = field(default_factory=FieldCameraParams.carmine)
    frames: int = 400
    depth_bands_m: list[float] = field(default_factory=lambda: [0.35, 0.6, 0.8, 1.0, 1.2,
                                                                1.4])
    reconstruction: MockReconstruction = field(default_factory=MockReconstruction)

    def __post_init__(self) -> None:
        if self.world.layout != "mock":
            raise ConfigError("world.layout: expected 'mock' (the hand-held pass films the mock "
                              "field)")
        if self.camera.depth_noise is None:
            raise ConfigError("camera.depth_noise: the mock sequence needs an RGB-D camera")
        if self.frames < 2:
            raise ConfigError(f"frames: expected >= 2, got {self.frames}")




def run(config: FieldMockConfig, ctx: RunContext) -> RunOutcome:
    """Render the pass, write the recording and truth, describe the depth."""
    from sim.field import build_field, handheld_pass

    world_ss, pass_ss = ctx.seeds.spawn(2)
    t0 = time.perf_counter()
    world = build_field(config.world, world_ss)
    frames = []
    try:
        for f in handheld_pass(world, config.camera, config.frames, pass_ss):
            frames.append(f)
            ctx.progress(len(frames), config.frames, "rendering")
        fruits = list(world.fruits)
    finally:
        world.close()
    ctx.timings["render_s"] = time.perf_counter() - t0
    ctx.timings["render_ms_per_frame"] = 1000 * ctx.timings["render_s"] / len(frames)
    stamps = np.array([f.t_s for f in frames])
    truth = Trajectory.from_poses(stamps, [f.world_from_camera for f in frames])
    folder = ctx.out_dir / "recording"
    write_tum_rgbd(folder, [f.as_rgbd() for f in frames], groundtruth=truth)
    labels_dir = folder.parent / "labels"
    labels_dir.mkdir(exist_ok=True)
    for f in frames:
        cv2.imwrite(str(labels_dir / f"{f.index:05d}.png"), f.labels.astype(np.uint8))
    fruit_rows = [{"row": r, "plant": p, "centre_m": e.center.tolist(),
                   "semi_axes_m": e.semi_axes.tolist(), "rotation": e.rotation.tolist(),
                   "volume_m3": e.volume_m3} for r, p, e in fruits]
    write_text_atomic(ctx.out_dir / "fruits.json",
                      json.dumps({"labels": list(FIELD_LABELS), "fruits": fruit_rows},
                                 indent=2) + "\n")
    back = TumRgbdSequence(folder, depth_scale=DEFAULT_DEPTH_SCALE)
    n_back = sum(1 for _ in back)
    # depth statistics of the simulated sensor
    bands = np.array(config.depth_bands_m)
    err = [[] for _ in range(len(bands) - 1)]
    seen_total = missing = out_range = leaf_px = leaf_missing = 0
    plant = FIELD_LABELS.index("plant")
    for f in frames:
        true, meas = f.depth_true_m, f.depth_m
        hit = true > 0
        seen_total += int(hit.sum())
        missing += int((hit & (meas == 0)).sum())
        out_range += int((hit & ((true < bands[0]) | (true > bands[-1]))).sum())
        leaves = f.labels == plant
        leaf_px += int(leaves.sum())
        leaf_missing += int((leaves & (meas == 0) & hit).sum())
        ok = hit & (meas > 0)
        band = np.digitize(true[ok], bands) - 1
        d = (meas[ok] - true[ok]).astype(np.float64)
        for k in range(len(bands) - 1):
            err[k].append(d[band == k])
    by_band = {}
    for k in range(len(bands) - 1):
        e = np.concatenate(err[k]) if err[k] else np.zeros(0)
        by_band[f"{bands[k]:.2f}-{bands[k + 1]:.2f}"] = {
            "pixels": int(e.size), "rms_error_m": float(np.sqrt(np.mean(e ** 2))) if e.size
            else None, "mean_error_m": float(e.mean()) if e.size else None}
    visible = {str(i): sum(i in f.visible_fruits for f in frames) for i in range(len(fruits))}
    rms = [v["rms_error_m"] for v in by_band.values() if v["rms_error_m"] is not None]
    metrics = {"frames": len(frames), "frames_read_back": n_back, "fruits": len(fruits),
               "frames_seeing_fruit": visible,
               "depth": {"missing_fraction": missing / max(seen_total, 1),
                         "out_of_range_fraction": out_range / max(seen_total, 1),
                         "leaf_missing_fraction": leaf_missing / max(leaf_px, 1),
                         "error_by_true_depth": by_band,
                         "rms_grows_with_depth": bool(all(a <= b for a, b in
                                                          zip(rms, rms[1:])))},
               "fruit_volumes_m3": [r["volume_m3"] for r in fruit_rows]}
    plot = _plot(ctx, frames)
    report = ("Recording in `recording/` (TUM RGB-D, depth PNG at 5000 units per metre, "
              "`groundtruth.txt`), fruit ellipsoids in `fruits.json`, labels in `labels/`.\n\n"
              "| depth band [m] | valid pixels | RMS error [mm] |\n|---|---|---|\n" +
              "\n".join(f"| {k} | {v['pixels']} | {_mm(v['rms_error_m'])} |"
                        for k, v in by_band.items()))
    passed = n_back == len(frames) and all(v > 0 for v in visible.values())
    plots = [plot]
    if config.reconstruction.enabled:
        from scenarios.runners.field_mock_eval import evaluate_reconstruction

        rec_metrics, rec_report, rec_plots, rec_passed = evaluate_reconstruction(
            config.reconstruction, ctx, folder, frames, fruit_rows)
        metrics["reconstruction"] = rec_metrics
        report += "\n\n" + rec_report
        plots += rec_plots
        passed = passed and rec_passed
    return RunOutcome(metrics, report, plots, passed=passed)


def _mm(v: float | None) -> str:
    return "n/a" if v is None else f"{1000 * v:.1f}"


def _plot(ctx: RunContext, frames: list) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = [0, len(frames) // 2, len(frames) - 1]
    fig, axes = plt.subplots(3, 3, figsize=(10, 7))
    for r, i in enumerate(idx):
        f = frames[i]
        axes[r][0].imshow(f.rgb)
        axes[r][1].imshow(f.depth_m, cmap="viridis", vmin=0, vmax=1.5)
        axes[r][2].imshow(f.labels, cmap="tab10", vmin=0, vmax=9)
        for c, t in enumerate(("rgb", "sensor depth (0 = missing)", "labels")):
            axes[r][c].set_title(f"frame {f.index}: {t}", fontsize=8)
            axes[r][c].axis("off")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "frames.png")
