"""``rgbd-loop``: a long simulated RGB-D loop, tracked with and without loop closure.

Source (``world``): :mod:`sim.orbit_scene` (the ``rgbd-orbit`` table-top), the camera flown
around it for ``path.laps`` laps in ``path.duration_s`` with its radius and height varying
(:func:`loop_poses`), colour rendered, depth through the structured-light noise model of
:mod:`sim.depth_noise` (Carmine 1.09 noise, Kinect v1 range to ``noise.max_range_m``); or the
mock pineapple field of :mod:`sim.field` walked round its bed (:func:`field_loop_poses`) with
the Carmine 1.09 of 6.3.1. The
frames are written as a TUM RGB-D folder while they are rendered, and every tracking run
streams them back from it: no run holds the sequence in memory.

Tracking (:func:`algorithms.reconstruction.odometry.track_sequence`, DVO-SLAM): the configured
tracker with loop closure (default), the same with ``loop_closure_candidates = 0`` (edges to
the recent window only, the tracker before loop closure) and the bare chain of keyframe
odometry edges. Metrics: ATE RMSE (SE(3)-aligned, as ``evo_ape --align``) and the end-point
drift (unaligned, all runs start at the true first pose) of each; keyframes, edges by kind,
graph optimisations, bytes the keyframe store holds; timings.

Sensor realism (:class:`LoopRealismConfig`): the tracker's intrinsics, the depth scale, the
exposure and the colour noise are as off as a real sensor's, so that the simulated drift has
the causes a real one has; ``realism`` all 0 is the ideal sensor.

The issue's goal: ATE <= 5 mm on a 60 s simulated loop with loop closure, and the drift
without it shown beside.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from algorithms.checks import NON_NEGATIVE, POSITIVE, Interval, coerce_enum, validated
from algorithms.errors import ValidationError
from algorithms.reconstruction.odometry import CameraTrackingParams, track_sequence
from algorithms.trajectory_metrics import end_drift_m, trajectory_errors
from algorithms.types import CameraIntrinsics, Pose, RGBDFrame, Trajectory
from recordings.tum import DEFAULT_DEPTH_SCALE, TumRgbdSequence, write_tum_rgbd
from scenarios.config import ConfigError
from scenarios.runner import RunContext, RunOutcome, save_figure
from scenarios.runners.rgbd_orbit import CameraConfig, SceneConfig

__all__ = ["FieldLoopConfig", "LoopPathConfig", "LoopWorld", "RgbdLoopConfig",
           "field_loop_poses", "loop_poses", "run"]


@dataclass(frozen=True, kw_only=True)
@validated(duration_s=POSITIVE, fps=POSITIVE, laps=POSITIVE, radius_m=POSITIVE,
           radius_wobble_m=NON_NEGATIVE, height_wobble_m=NON_NEGATIVE,
           wobble_cycles=NON_NEGATIVE)
class LoopPathConfig:
    """The camera path: ``laps`` laps around the scene in ``duration_s`` at ``fps``.

    The radius and height vary by ``radius_wobble_m`` and ``height_wobble_m`` over
    ``wobble_cycles`` periods per lap, so that the path is not a flat circle and the laps do
    not retrace each other exactly; the camera always looks at the scene centre. 10 fps (every
    third frame of a 30 fps sensor) keeps a 60 s loop at 600 frames.
    """

    duration_s: float = 60.0
    fps: float = 10.0
    laps: float = 1.15
    radius_m: float = 1.2
    height_m: float = 0.8
    target_height_m: float = 0.1
    radius_wobble_m: float = 0.15
    height_wobble_m: float = 0.15
    wobble_cycles: float = 3.0
    start_deg: float = 20.0


class LoopWorld(enum.StrEnum):
    """Which world the loop is flown in."""

    #: the ``rgbd-orbit`` table-top (objects on a checkered floor), the camera at room scale
    TABLE_TOP = "table-top"
    #: the mock pineapple field of 6.3.1, walked around with the Carmine (0.35-1.4 m)
    MOCK_FIELD = "mock-field"


@dataclass(frozen=True, kw_only=True)
@validated(camera_semi_axes_m=POSITIVE, target_semi_axes_m=NON_NEGATIVE,
           camera_height_m=POSITIVE)
class FieldLoopConfig:
    """The walk around the mock field's bed (``world: mock-field``).

    The camera moves on an ellipse round the bed centre (semi-axes ``camera_semi_axes_m``,
    height ``camera_height_m``) and looks at the point of an inner ellipse over the plants
    (``target_semi_axes_m``, height ``target_height_m``) at the same angle: about 1 m from the
    plants, inside the Carmine's 1.4 m. ``path.laps`` (2: walked twice around),
    ``path.duration_s``, ``path.fps`` and ``path.start_deg`` apply; the other path settings are
    the table-top's.
    """

    camera_semi_axes_m: tuple[float, float] = (2.2, 1.15)
    target_semi_axes_m: tuple[float, float] = (1.4, 0.35)
    camera_height_m: float = 0.9
    target_height_m: float = 0.3


@dataclass(frozen=True, kw_only=True)
@validated(max_range_m=POSITIVE)
class LoopNoiseConfig:
    """Depth noise: the Carmine model of :mod:`sim.depth_noise`, range up to ``max_range_m``.

    4 m: a Kinect v1 / Carmine used at room scale (the mock field's 1.4 m is the Carmine 1.09
    near mode of 6.3.1). ``enabled: false`` keeps the exact rendered depth.
    """

    enabled: bool = True
    max_range_m: float = 4.0


@dataclass(frozen=True, kw_only=True)
@validated(focal_error=Interval(-0.2, 0.2), depth_scale_error=Interval(-0.2, 0.2),
           exposure_jitter=Interval(0.0, 0.5), image_noise=Interval(0.0, 50.0))
class LoopRealismConfig:
    """What real RGB-D recordings add to rendered frames, beyond depth noise.

    The rendered truth is exact; a real sequence is not, and its drift comes from these as much
    as from noise. Defaults are modest real values; all 0 gives the ideal sensor.

    Attributes
    ----------
    focal_error : float
        The tracker's focal lengths are off by this fraction (uncalibrated intrinsics: TUM fr1's
        factory 525 px against the calibrated 517.3 is 1.5 %; 0.5 % after a quick calibration).
    depth_scale_error : float
        Measured depth is the true one times ``1 + e`` (Kinect v1 depth is off by up to about
        1 % of the range before calibration, Khoshelham and Elberink, Sensors 2012).
    exposure_jitter : float
        Per-frame colour gain drawn from ``N(1, sigma)`` (auto exposure and white balance).
    image_noise : float
        Standard deviation of additive colour noise, 8-bit levels (a Kinect v1 colour image
        shows about 2).
    """

    focal_error: float = 0.005
    depth_scale_error: float = 0.005
    exposure_jitter: float = 0.03
    image_noise: float = 2.0


@dataclass(frozen=True, kw_only=True)
@validated(depth_scale=POSITIVE, max_frames=NON_NEGATIVE)
class RealSequenceConfig:
    """A real RGB-D sequence tracked beside the simulated loop, the same two ways.

    Attributes
    ----------
    name : str
    folder : str
        TUM RGB-D or Redwood / Open3D folder (relative to the working directory).
    reference : str or None
        Redwood folders: the ``.log`` trajectory to score against (TUM: ``groundtruth.txt``).
    intrinsics : list of float or None
        ``[fx, fy, cx, cy]``; None reads the folder's own (``intrinsics.txt`` / ``camera*.json``).
    depth_scale : float or None
        Depth PNG units per metre; None: the reader's (TUM 5000, Redwood 1000).
    max_frames : int
        First frames only (0: all).
    """

    name: str
    folder: str
    reference: str | None = None
    intrinsics: list[float] | None = None
    depth_scale: float | None = None
    max_frames: int = 0


def _shared_sequences() -> list[RealSequenceConfig]:
    root = "../shared/data/rgbd"
    icl = f"{root}/iclnuim_aug_livingroom1_clean_211f_open3d/reconstruction_system/" \
          "livingroom1_clean_micro"
    return [RealSequenceConfig(name="icl_livingroom1", folder=icl,
                               reference=f"{icl}/test_scene/trajectory.log"),
            RealSequenceConfig(name="tum_fr1_desk_9f", folder=f"{root}/tum_fr1_desk_9f",
                               intrinsics=[517.3, 516.5, 318.6, 255.3])]


@dataclass(frozen=True, kw_only=True)
@validated(ate_max_m=POSITIVE)
class LoopGoalsConfig:
    """The issue's bar: ATE with loop closure at most ``ate_max_m`` (5 mm)."""

    ate_max_m: float = 0.005


@dataclass(frozen=True, kw_only=True)
@validated(depth_scale=POSITIVE)
class RgbdLoopConfig:
    """Configuration of the ``rgbd_loop`` runner."""

    world: LoopWorld = LoopWorld.TABLE_TOP
    camera: CameraConfig = field(default_factory=CameraConfig)
    path: LoopPathConfig = field(default_factory=LoopPathConfig)
    field_loop: FieldLoopConfig = field(default_factory=FieldLoopConfig)
    scene: SceneConfig = field(default_factory=lambda: SceneConfig(objects=8))
    noise: LoopNoiseConfig = field(default_factory=LoopNoiseConfig)
    realism: LoopRealismConfig = field(default_factory=LoopRealismConfig)
    tracking: CameraTrackingParams = field(default_factory=CameraTrackingParams)
    goals: LoopGoalsConfig = field(default_factory=LoopGoalsConfig)
    real: list[RealSequenceConfig] = field(default_factory=_shared_sequences)
    depth_scale: float = DEFAULT_DEPTH_SCALE

    def __post_init__(self) -> None:
        object.__setattr__(self, "world", coerce_enum("world", self.world, LoopWorld))
        if self.path.radius_wobble_m >= self.path.radius_m:
            raise ConfigError(f"path.radius_wobble_m ({self.path.radius_wobble_m}) must be below "
                              f"path.radius_m ({self.path.radius_m})")
        if self.frames < 2:
            raise ConfigError(f"path: {self.frames} frames (duration_s x fps); expected at "
                              "least 2")

    @property
    def frames(self) -> int:
        """Frames of the sequence, ``round(duration_s * fps)``."""
        return int(round(self.path.duration_s * self.path.fps))


def loop_poses(path: LoopPathConfig, frames: int) -> list[Pose]:
    """Camera poses of :class:`LoopPathConfig`: around the centre, looking at it."""
    from sim.orbit_scene import look_at

    target = np.array([0.0, 0.0, path.target_height_m])
    s = np.arange(frames) / frames                       # 0 .. 1 over the sequence
    angle = math.radians(path.start_deg) + 2 * math.pi * path.laps * s
    phase = 2 * math.pi * path.wobble_cycles * path.laps * s
    radius = path.radius_m + path.radius_wobble_m * np.sin(phase)
    height = path.height_m + path.height_wobble_m * np.sin(1.5 * phase + 0.7)
    return [look_at([r * math.cos(a), r * math.sin(a), h], target)
            for a, r, h in zip(angle, radius, height)]


def field_loop_poses(path: LoopPathConfig, walk: FieldLoopConfig, frames: int) -> list[Pose]:
    """Camera poses of the walk round the mock field's bed (:class:`FieldLoopConfig`)."""
    from sim.orbit_scene import look_at

    s = np.arange(frames) / frames
    angle = math.radians(path.start_deg) + 2 * math.pi * path.laps * s
    (ax, ay), (tx, ty) = walk.camera_semi_axes_m, walk.target_semi_axes_m
    return [look_at([ax * math.cos(a), ay * math.sin(a), walk.camera_height_m],
                    [tx * math.cos(a), ty * math.sin(a), walk.target_height_m]) for a in angle]


def _field_frames(config: RgbdLoopConfig, ctx: RunContext, poses: list[Pose]):
    """Rendered frames of the mock field (its Carmine depth noise): (rgb, depth, intrinsics)."""
    from sim.field import FieldCameraParams, FieldParams, build_field

    world = build_field(FieldParams.mock(), ctx.seeds.spawn(1)[0])
    cam = FieldCameraParams.carmine(width=config.camera.width, height=config.camera.height)
    rng = ctx.rng(1)
    for k, pose in enumerate(poses):
        f = world.render(pose, cam, index=k, rng=rng)
        assert f.depth_m is not None          # the Carmine has a depth sensor
        yield f.rgb, f.depth_m, f.intrinsics


def _table_top_frames(config: RgbdLoopConfig, ctx: RunContext, poses: list[Pose]):
    """Rendered frames of the table-top, depth through the configured noise."""
    from sim.depth_noise import DepthNoiseParams, carmine_depth_noise
    from sim.orbit_scene import OrbitSceneParams, build_orbit_scene
    from sim.render import Renderer

    cam = config.camera
    params = OrbitSceneParams(objects=config.scene.objects, spread_m=config.scene.spread_m,
                              camera_fovy_deg=cam.fovy_deg, offscreen_size=(cam.width, cam.height))
    scene = build_orbit_scene(params, ctx.rng(0))
    noise_rng = ctx.rng(1)
    noise = DepthNoiseParams(max_range_m=config.noise.max_range_m)
    with Renderer(scene, cam.width, cam.height) as renderer:
        for pose in poses:
            scene.place_camera_rig("rig", "rgbd", pose)
            f = renderer.render("rgbd")
            depth = f.depth_m
            if config.noise.enabled:
                # the orbit scene has no thin parts: no label drops out as thin
                depth = carmine_depth_noise(depth, np.zeros_like(f.labels), noise_rng, noise)
            yield f.rgb, depth, f.intrinsics


def _render(config: RgbdLoopConfig, ctx: RunContext, folder) -> tuple[Trajectory, int]:
    """Render the loop into a TUM folder, frame by frame; the true trajectory."""
    n = config.frames
    poses = (field_loop_poses(config.path, config.field_loop, n)
             if config.world is LoopWorld.MOCK_FIELD else loop_poses(config.path, n))
    stamps = np.arange(n) / config.path.fps
    truth = Trajectory.from_poses(stamps, poses)
    sensor_rng = ctx.rng(2)
    real = config.realism
    source = (_field_frames if config.world is LoopWorld.MOCK_FIELD else _table_top_frames)

    def frames():
        for i, (t, (rgb, depth, k)) in enumerate(zip(stamps, source(config, ctx, poses))):
            depth = (depth * np.float32(1 + real.depth_scale_error)).astype(np.float32)
            gain = 1.0 + real.exposure_jitter * sensor_rng.standard_normal()
            col = rgb.astype(np.float32) * np.float32(gain)
            if real.image_noise > 0:
                col += sensor_rng.normal(0.0, real.image_noise, col.shape).astype(np.float32)
            col = np.clip(np.rint(col), 0, 255).astype(np.uint8)
            ctx.progress(i + 1, n, "rendering")
            yield RGBDFrame(float(t), col, depth, k)

    written = write_tum_rgbd(folder, frames(), groundtruth=truth, depth_scale=config.depth_scale)
    return truth, written


def _track(seq, k: CameraIntrinsics, params: CameraTrackingParams, truth: Trajectory,
           ctx: RunContext, label: str, frames: int | None = None) -> dict:
    """Stream a sequence through the tracker; errors of the graph and the chain."""
    n = len(seq) if frames is None else min(frames, len(seq))

    def stream():
        for i in range(n):
            ctx.progress(i + 1, n, f"tracking ({label})")
            yield seq.frame(i)

    key = label.replace(" ", "_")
    t0 = time.perf_counter()
    res = track_sequence(stream(), k, params=params,
                         world_from_camera0=truth.interpolate(seq.pairs[0].t_rgb).matrix)
    elapsed = time.perf_counter() - t0
    ctx.timings[f"tracking_{key}_s"] = elapsed
    ctx.timings[f"tracking_{key}_s_per_frame"] = elapsed / max(n, 1)
    out = {"keyframes": len(res.keyframes), "edges": res.edge_counts(),
           "failures": len(res.failures), "graph_optimisations": res.optimizations,
           "keyframe_store_mb": res.keyframe_store_bytes / 2 ** 20}
    for name, traj in (("graph", res.trajectory), ("chain", res.odometry_trajectory)):
        e = trajectory_errors(traj, truth)
        out[name] = {"ate_rmse_m": e.ate_rmse_m, "ate_max_m": e.ate_max_m,
                     "end_drift_m": end_drift_m(traj, truth),
                     "rpe_trans_rmse_m": e.rpe_trans_rmse_m}
    out["_trajectories"] = (res.trajectory, res.odometry_trajectory)
    return out


def _path_length_m(traj: Trajectory, t_start: float, t_end: float) -> float:
    """Length of the path between two times (the reference's samples between them)."""
    keep = (traj.t_s >= t_start - 1e-9) & (traj.t_s <= t_end + 1e-9)
    p = np.vstack([traj.interpolate(t_start).translation, traj.positions_m[keep],
                   traj.interpolate(t_end).translation])
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def _real(config: RgbdLoopConfig, ctx: RunContext, params: dict[str, CameraTrackingParams]
          ) -> dict:
    """Each real sequence tracked with and without loop closure (skipped when absent)."""
    from recordings.redwood import open_rgbd_folder

    out: dict = {}
    for r in config.real:
        folder = Path(r.folder)
        if not folder.is_dir():
            out[r.name] = {"skipped": f"{folder} not found"}
            continue
        try:
            seq = open_rgbd_folder(folder, pinhole=r.intrinsics, depth_scale=r.depth_scale,
                                   groundtruth=r.reference, missing="skip")
        except ValidationError as exc:
            raise ConfigError(f"real.{r.name}.{exc}") from None
        k0 = seq.intrinsics
        if k0 is None:
            raise ConfigError(f"real.{r.name}.intrinsics: {folder} holds none; give "
                              "[fx, fy, cx, cy]")
        if seq.groundtruth is None:
            out[r.name] = {"skipped": "no reference trajectory"}
            continue
        n = len(seq) if r.max_frames == 0 else min(r.max_frames, len(seq))
        truth = seq.groundtruth
        runs = {name: _track(seq, k0, p, truth, ctx, f"{r.name} {name}", n)
                for name, p in params.items()}
        for v in runs.values():
            v.pop("_trajectories")
        length = _path_length_m(truth, seq.pairs[0].t_rgb, seq.pairs[n - 1].t_rgb)
        out[r.name] = {"frames": n, "path_length_m": length,
                       "reference": "groundtruth.txt" if isinstance(seq, TumRgbdSequence)
                       else Path(str(r.reference)).name, **runs}
    return out


def run(config: RgbdLoopConfig, ctx: RunContext) -> RunOutcome:
    """Render the loop, track it three ways, score (see the module docstring)."""
    t0 = time.perf_counter()
    folder = ctx.out_dir / "recording"
    t = time.perf_counter()
    truth, written = _render(config, ctx, folder)
    ctx.timings["render_s"] = time.perf_counter() - t
    kp = config.tracking.keyframes
    if kp.loop_closure_candidates == 0:
        raise ConfigError("tracking.keyframes.loop_closure_candidates: 0 switches loop closure "
                          "off; the scenario compares with and without, give at least 1")
    window = dataclasses.replace(config.tracking,
                                 keyframes=dataclasses.replace(kp, loop_closure_candidates=0))
    seq = TumRgbdSequence(folder, depth_scale=config.depth_scale)
    k = seq.intrinsics
    assert k is not None        # written with the recording
    e = config.realism.focal_error
    tracker_k = dataclasses.replace(k, fx=k.fx * (1 + e), fy=k.fy * (1 + e))
    runs = {"loop_closure": _track(seq, tracker_k, config.tracking, truth, ctx, "loop closure"),
            "window_only": _track(seq, tracker_k, window, truth, ctx, "window only")}
    real = _real(config, ctx, {"loop_closure": config.tracking, "window_only": window})
    trajs = {name: r.pop("_trajectories") for name, r in runs.items()}
    lc, wo = runs["loop_closure"], runs["window_only"]
    length = _path_length_m(truth, float(truth.t_s[0]), float(truth.t_s[-1]))
    metrics = {
        "frames": {"rendered": config.frames, "written": written},
        "path": {"length_m": length, "duration_s": config.path.duration_s,
                 "laps": config.path.laps},
        "with_loop_closure": lc,
        "window_only": wo,
        "chain": wo["chain"],
        "real": real,
        "goals": {"ate_max_m": config.goals.ate_max_m,
                  "met": bool(lc["graph"]["ate_rmse_m"] <= config.goals.ate_max_m)},
    }
    passed = bool(written == config.frames and lc["failures"] == 0
                  and lc["graph"]["ate_rmse_m"] <= wo["graph"]["ate_rmse_m"] * 1.05)
    metrics["passed"] = passed
    plots = [_plot(ctx, truth, {"loop closure": trajs["loop_closure"][0],
                                "window only": trajs["window_only"][0],
                                "odometry chain": trajs["window_only"][1]})]
    ctx.timings["scenario_s"] = time.perf_counter() - t0

    def row(name: str, r: dict) -> str:
        return (f"| {name} | {1000 * r['ate_rmse_m']:.2f} | {1000 * r['ate_max_m']:.2f} | "
                f"{1000 * r['end_drift_m']:.2f} | {1000 * r['rpe_trans_rmse_m']:.3f} |")

    field_world = config.world is LoopWorld.MOCK_FIELD
    noise = ("the Carmine 1.09's, 0.35-1.4 m" if field_world else
             f"Carmine model, range to {config.noise.max_range_m:g} m" if config.noise.enabled
             else "none")
    where = ("around the mock pineapple field's bed (6.3.1)" if field_world
             else "around the table-top of `rgbd-orbit`")
    report = "\n".join([
        "## What was run", "",
        f"- {config.frames} frames ({config.path.duration_s:g} s at {config.path.fps:g} fps) "
        f"of {config.camera.width}x{config.camera.height} RGB-D, {config.path.laps:g} laps "
        f"({length:.1f} m) {where}; depth noise: {noise}. Sensor realism: intrinsics off "
        f"by {100 * config.realism.focal_error:g} %, "
        f"depth scale by {100 * config.realism.depth_scale_error:g} %, exposure jitter "
        f"{100 * config.realism.exposure_jitter:g} %, colour noise "
        f"{config.realism.image_noise:g} levels. Recording in `recording/` (TUM RGB-D), "
        "streamed back for every run.",
        f"- Tracker: DVO-SLAM keyframes and pose graph; loop closure tries "
        f"{kp.loop_closure_candidates} older keyframes per new one within "
        f"{kp.loop_search_radius_m:g} m and {kp.loop_max_angle_deg:g} deg, appearance check "
        f"{'ORB + RANSAC' if kp.appearance is not None else 'off'}.",
        "", "## Trajectory errors (against the rendered truth)", "",
        "| run | ATE RMSE [mm] | ATE max [mm] | end drift [mm] | RPE [mm/frame] |",
        "|---|---|---|---|---|",
        row("loop closure", lc["graph"]), row("window only (no loop closure)", wo["graph"]),
        row("odometry chain", wo["chain"]), "",
        f"Goal: ATE <= {1000 * config.goals.ate_max_m:g} mm with loop closure: "
        f"**{'met' if metrics['goals']['met'] else 'not met'}**.", "",
        *_real_section(lc, wo, length, real),
        f"Keyframes {lc['keyframes']}; edges {lc['edges']}; keyframe store "
        f"{lc['keyframe_store_mb']:.1f} MB; tracking "
        f"{ctx.timings['tracking_loop_closure_s_per_frame']:.3f} s/frame with loop closure, "
        f"{ctx.timings['tracking_window_only_s_per_frame']:.3f} s/frame without (`timing.json`).",
    ])
    return RunOutcome(metrics, report, plots, passed)


def _real_section(lc: dict, wo: dict, length_m: float, real: dict) -> list[str]:
    """The simulated loop beside the real sequences, the same measures (markdown lines)."""
    def cells(name: str, frames: str, length: float, a: dict, b: dict, ref: str) -> str:
        chain = b["chain"]["ate_rmse_m"]
        return (f"| {name} | {frames} | {length:.2f} | {1000 * a['graph']['ate_rmse_m']:.2f} | "
                f"{1000 * b['graph']['ate_rmse_m']:.2f} | {1000 * chain:.2f} | "
                f"{1000 * chain / max(length, 1e-9):.2f} | {ref} |")

    lines = ["", "## Simulated beside real", "",
             "The same tracker, the same two ways, on the shared real sequences (none of them "
             "revisits a place, so loop closure has little to close there). Chain ATE per metre "
             "of path is the drift measure the simulated and real figures share.", "",
             "| sequence | frames | path [m] | ATE loop closure [mm] | ATE window only [mm] | "
             "chain ATE [mm] | chain ATE per m [mm/m] | against |",
             "|---|---|---|---|---|---|---|---|",
             cells("simulated loop (this run)", "-", length_m, lc, wo, "rendered truth")]
    for name, r in real.items():
        if "skipped" in r:
            lines.append(f"| {name} | skipped: {r['skipped']} | | | | | | |")
            continue
        lines.append(cells(name, str(r["frames"]), r["path_length_m"], r["loop_closure"],
                           r["window_only"], r["reference"]))
    return lines + [""]


def _plot(ctx: RunContext, truth: Trajectory, estimates: dict[str, Trajectory]) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, err) = plt.subplots(1, 2, figsize=(11, 4.6))
    p = truth.positions_m
    top.plot(p[:, 0], p[:, 1], "k-", lw=2.5, alpha=0.3, label="truth")
    for k, (name, traj) in enumerate(estimates.items()):
        q = traj.positions_m
        top.plot(q[:, 0], q[:, 1], "-", lw=1, color=f"C{k}", label=name)
        err.plot(truth.t_s, 1000 * np.linalg.norm(q - p, axis=1), color=f"C{k}", label=name)
    top.set_aspect("equal")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.set_title("Camera path, top view")
    top.legend(fontsize=8)
    err.set_xlabel("time [s]")
    err.set_ylabel("position error [mm] (unaligned)")
    err.set_title("Drift from the true start pose")
    err.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "loop.png")

