"""``rgbd-orbit``: render an orbiting RGB-D camera, write a TUM recording, read it back, check.

Source: :mod:`sim.orbit_scene` (textured table-top, camera on a circle looking at the centre).
Recording: a TUM RGB-D folder with the true trajectory as ``groundtruth.txt``. Metrics: what the
recording gives back against what was rendered (poses, depth, colour), and the geometric
consistency of the truth itself: each frame's depth, back-projected with the intrinsics and
moved by the true poses, must land on the next frame's depth.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from algorithms.checks import (
    IMAGE_SIDE,
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    Interval,
    validated,
)
from algorithms.types import Pose, RGBDFrame, Trajectory
from recordings.tum import DEFAULT_DEPTH_SCALE, TumRgbdSequence, write_tum_rgbd
from scenarios.config import ConfigError
from scenarios.runner import RunContext, RunOutcome, save_figure

__all__ = ["CameraConfig", "OrbitConfig", "RgbdOrbitConfig", "run"]


@dataclass(frozen=True, kw_only=True)
@validated(width=IMAGE_SIDE, height=IMAGE_SIDE, fovy_deg=Interval(0.0, 180.0,
           low_open=True, high_open=True))
class CameraConfig:
    """The RGB-D camera. Defaults: 640x480 at 30 fps like the PrimeSense Carmine (6.3.1)."""

    width: int = 640
    height: int = 480
    fovy_deg: float = 45.0


@dataclass(frozen=True, kw_only=True)
@validated(frames=POSITIVE_INT, fps=POSITIVE, radius_m=POSITIVE)
class OrbitConfig:
    """The circle the camera flies: ``frames`` poses over ``sweep_deg`` at ``fps``."""

    frames: int = 48
    fps: float = 30.0
    radius_m: float = 1.6
    height_m: float = 0.9
    sweep_deg: float = 360.0
    target_height_m: float = 0.1


@dataclass(frozen=True, kw_only=True)
@validated(objects=NON_NEGATIVE_INT, spread_m=POSITIVE)
class SceneConfig:
    """The table-top scene (see :class:`sim.orbit_scene.OrbitSceneParams`)."""

    objects: int = 6
    spread_m: float = 0.6


@dataclass(frozen=True, kw_only=True)
@validated(pose_translation_tol_m=POSITIVE, pose_rotation_tol_deg=POSITIVE,
           reprojection_median_tol_m=POSITIVE)
class ChecksConfig:
    """Tolerances of the scenario's pass/fail checks."""

    pose_translation_tol_m: float = 1e-6
    pose_rotation_tol_deg: float = 1e-4
    reprojection_median_tol_m: float = 0.0005


@dataclass(frozen=True, kw_only=True)
@validated(depth_scale=POSITIVE)
class RgbdOrbitConfig:
    """Configuration of the ``rgbd_orbit`` runner."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    orbit: OrbitConfig = field(default_factory=OrbitConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    checks: ChecksConfig = field(default_factory=ChecksConfig)
    depth_scale: float = DEFAULT_DEPTH_SCALE

    def __post_init__(self) -> None:
        if self.orbit.frames < 2:
            raise ConfigError("orbit.frames: expected at least 2")
        if self.orbit.fps <= 0:
            raise ConfigError("orbit.fps: expected a positive rate")




def _rotation_angle_deg(a: Pose, b: Pose) -> float:
    r = a.rotation.T @ b.rotation
    c = (np.trace(r) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def _reprojection_errors(src: RGBDFrame, dst: RGBDFrame, world_from_src: Pose,
                         world_from_dst: Pose, stride: int = 4,
                         max_spread_m: float = 0.02) -> NDArray[np.float64]:
    """|z of src points moved into dst - dst depth there| (inverse depth sampled bilinearly).

    Pixels whose four neighbours disagree by more than ``max_spread_m`` (depth edges) or lack
    depth are skipped.
    """
    k = src.intrinsics
    pts, valid = k.backproject_depth(src.depth_m)
    pts = pts[::stride, ::stride][valid[::stride, ::stride]]
    moved = (world_from_dst.inverse() @ world_from_src).apply(pts)
    moved = moved[moved[:, 2] > 0.05]
    uv = k.project(moved)
    u0, v0 = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    inside = (u0 >= 0) & (u0 + 1 < k.width) & (v0 >= 0) & (v0 + 1 < k.height)
    u0, v0, uv, z = u0[inside], v0[inside], uv[inside], moved[inside, 2]
    d = dst.depth_m.astype(np.float64)
    nb = np.stack([d[v0, u0], d[v0, u0 + 1], d[v0 + 1, u0], d[v0 + 1, u0 + 1]], axis=1)
    ok = np.all(nb > 0, axis=1) & (np.ptp(nb, axis=1) <= max_spread_m)
    nb, uv, u0, v0, z = nb[ok], uv[ok], u0[ok], v0[ok], z[ok]
    a, b = uv[:, 0] - u0, uv[:, 1] - v0
    inv = ((1 - a) * (1 - b) / nb[:, 0] + a * (1 - b) / nb[:, 1] + (1 - a) * b / nb[:, 2]
           + a * b / nb[:, 3])
    return np.abs(1.0 / inv - z)


def run(config: RgbdOrbitConfig, ctx: RunContext) -> RunOutcome:
    """Render, record, read back and score (see the module docstring)."""
    from sim.orbit_scene import OrbitSceneParams, build_orbit_scene, orbit_poses
    from sim.render import Renderer

    cam, orbit = config.camera, config.orbit
    scene_rng, orbit_rng = ctx.rng(0), ctx.rng(1)
    params = OrbitSceneParams(objects=config.scene.objects, spread_m=config.scene.spread_m,
                              camera_fovy_deg=cam.fovy_deg,
                              offscreen_size=(cam.width, cam.height))
    t0 = time.perf_counter()
    scene = build_orbit_scene(params, scene_rng)
    start = float(orbit_rng.uniform(0, 2 * math.pi))
    poses = orbit_poses(orbit.frames, orbit.radius_m, orbit.height_m,
                        [0.0, 0.0, orbit.target_height_m], start, math.radians(orbit.sweep_deg))
    stamps = np.arange(orbit.frames) / orbit.fps
    frames: list[RGBDFrame] = []
    label_counts = np.zeros(len(scene.labels), dtype=np.int64)
    truth_rgb, truth_depth, label_images = [], [], []
    t_render = time.perf_counter()
    with Renderer(scene, cam.width, cam.height) as renderer:
        for i, (t, pose) in enumerate(zip(stamps, poses)):
            scene.place_camera_rig("rig", "rgbd", pose)
            f = renderer.render("rgbd")
            frames.append(RGBDFrame(float(t), f.rgb, f.depth_m, f.intrinsics))
            label_counts += np.bincount(f.labels.ravel(), minlength=len(scene.labels))
            truth_rgb.append(f.rgb)
            truth_depth.append(f.depth_m)
            label_images.append(f.labels)
            ctx.progress(i + 1, orbit.frames, "rendering")
    ctx.timings["render_s"] = time.perf_counter() - t_render
    ctx.timings["render_ms_per_frame"] = 1000 * ctx.timings["render_s"] / orbit.frames
    truth = Trajectory.from_poses(stamps, poses)

    t_io = time.perf_counter()
    folder = ctx.out_dir / "recording"
    written = write_tum_rgbd(folder, frames, groundtruth=truth, depth_scale=config.depth_scale)
    seq = TumRgbdSequence(folder, depth_scale=config.depth_scale)
    back = list(seq)
    ctx.timings["write_read_s"] = time.perf_counter() - t_io

    gt = seq.groundtruth
    assert gt is not None  # written above
    trans_err = max(float(np.linalg.norm(gt.pose(i).translation - p.translation))
                    for i, p in enumerate(poses))
    rot_err = max(_rotation_angle_deg(gt.pose(i), p) for i, p in enumerate(poses))
    stamp_err = float(np.max(np.abs(np.array([f.t_s for f in back]) - stamps)))
    depth_err, mismatch, rgb_diff, valid_px = 0.0, 0, 0, 0
    for f, d, c in zip(back, truth_depth, truth_rgb):
        both = (f.depth_m > 0) & (d > 0)
        if both.any():
            depth_err = max(depth_err, float(np.max(np.abs(f.depth_m[both] - d[both]))))
        representable = (d > 0) & (d * config.depth_scale <= 65535)
        mismatch += int(np.sum((f.depth_m > 0) != representable))
        valid_px += int(np.sum(d > 0))
        rgb_diff = max(rgb_diff, int(np.max(np.abs(f.rgb.astype(int) - c.astype(int)))))

    reproj = np.concatenate([_reprojection_errors(back[i], back[i + 1], gt.pose(i),
                                                  gt.pose(i + 1)) for i in range(len(back) - 1)])
    n_px = orbit.frames * cam.width * cam.height
    metrics = {
        "frames": {"rendered": orbit.frames, "written": written, "read": len(back),
                   "associated": len(seq)},
        "poses": {"translation_error_max_m": trans_err, "rotation_error_max_deg": rot_err,
                  "timestamp_error_max_s": stamp_err},
        "depth": {"abs_error_max_m": depth_err, "quantisation_step_m": 1 / config.depth_scale,
                  "validity_mismatch_pixels": mismatch, "valid_fraction": valid_px / n_px},
        "rgb": {"max_abs_difference": rgb_diff},
        "consistency": {
            "reprojection_points": int(reproj.size),
            "reprojection_error_median_m": float(np.median(reproj)) if reproj.size else None,
            "reprojection_error_p90_m": float(np.percentile(reproj, 90)) if reproj.size
            else None},
        "labels": {"pixel_fraction": {name: float(c / n_px) for name, c in
                                      zip(scene.labels, label_counts)}},
        "scene": {"warnings": scene.warnings()},
    }
    chk = config.checks
    passed = (written == len(back) == orbit.frames and trans_err <= chk.pose_translation_tol_m
              and rot_err <= chk.pose_rotation_tol_deg
              and depth_err <= 0.5 / config.depth_scale + 1e-6 and mismatch == 0
              and rgb_diff == 0 and reproj.size > 0
              and float(np.median(reproj)) <= chk.reprojection_median_tol_m)
    metrics["passed"] = bool(passed)
    plots = [_plot_trajectory(ctx, truth),
             _plot_frames(ctx, frames, label_images, scene.labels)]
    ctx.timings["scenario_s"] = time.perf_counter() - t0
    report = "\n".join([
        "## What was checked", "",
        f"- {orbit.frames} frames of {cam.width}x{cam.height} RGB + depth + labels rendered "
        f"on a {orbit.radius_m} m orbit and written as a TUM RGB-D folder (`recording/`).",
        f"- Ground truth read back: max translation error {trans_err:.3g} m, rotation "
        f"{rot_err:.3g} deg (text precision of `groundtruth.txt`).",
        f"- Depth read back: max error {depth_err * 1000:.4f} mm (PNG step "
        f"{1000 / config.depth_scale:.2f} mm); colour identical: {rgb_diff == 0}.",
        f"- Truth consistency: depth of frame k moved by the true poses onto frame k+1: median "
        f"|dz| {1000 * float(np.median(reproj)):.3f} mm over {reproj.size} points.",
    ])
    return RunOutcome(metrics, report, plots, passed)


def _plot_trajectory(ctx: RunContext, truth: Trajectory) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 5))
    p = truth.positions_m
    ax.plot(p[:, 0], p[:, 1], ".-", label="camera (truth)")
    for i in range(0, len(truth), max(1, len(truth) // 12)):
        z = truth.pose(i).rotation[:, 2]
        ax.arrow(p[i, 0], p[i, 1], 0.25 * z[0], 0.25 * z[1], head_width=0.04, color="C1")
    ax.plot([0], [0], "k+", ms=12, label="orbit centre")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Camera trajectory, top view (arrows: optical axis)")
    ax.legend(loc="upper right", fontsize=8)
    return save_figure(fig, ctx.out_dir / "trajectory.png")


def _plot_frames(ctx: RunContext, frames: list[RGBDFrame], labels: list[NDArray[np.int32]],
                 label_names: tuple[str, ...]) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    picks = [0, len(frames) // 2]
    fig, axes = plt.subplots(len(picks), 3, figsize=(12, 3.2 * len(picks)))
    for row, i in zip(axes, picks):
        f = frames[i]
        row[0].imshow(f.rgb)
        row[0].set_title(f"frame {i}: RGB (t = {f.t_s:.3f} s)", fontsize=9)
        d = np.where(f.depth_m > 0, f.depth_m, np.nan)
        im = row[1].imshow(d, cmap="viridis")
        row[1].set_title("depth [m] (white: none)", fontsize=9)
        fig.colorbar(im, ax=row[1], fraction=0.035)
        im = row[2].imshow(labels[i], cmap="tab10", vmin=0, vmax=9, interpolation="nearest")
        row[2].set_title("labels: " + ", ".join(f"{k}={n}" for k, n in enumerate(label_names)),
                         fontsize=7)
        for a in row:
            a.axis("off")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "frames.png")
