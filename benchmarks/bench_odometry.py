"""Dense RGB-D odometry: DVO (``algorithms.reconstruction.odometry``) against Open3D, real frames,
at the same resolution and pyramid.

Run: ``python benchmarks/bench_odometry.py [--data DIR] [--repeats 5] [--settings 320x240,640x480]
[--sets NAMES] [--no-open3d] [--no-tracking] [--no-threads] [--out FILE.json]``.

Data (``--data``, default ``../shared/data/rgbd`` beside the repository): the 9 consecutive TUM
fr1/desk frames (``tum_fr1_desk_9f``, depth / 5000, fr1 intrinsics 517.3 / 516.5 / 318.6 / 255.3,
mocap ``groundtruth.txt``) and ICL-NUIM living room frames 0-4 (Open3D's augmented copy, depth /
1000, 525 / 525 / 319.5 / 239.5, ``RGBD/trajectory.log`` camera-to-world). A set whose folder is
absent is skipped with a message. All images are decoded before any clock starts.

Like for like. Both engines run a 3-level pyramid whose finest level is the *setting*:

- ``320x240`` (DVO's default, ``DvoParams()``: levels 3..1 of the 640x480 input, 80x60, 160x120,
  320x240; full resolution never touched). Open3D gets the same 320x240 level as its input:
  colour by ``cv2.pyrDown``, depth by taking every second pixel (DVO's own level-1 images),
  intrinsics ``f / 2, c / 2`` (DVO's level convention), and builds its own 3 levels (80x60 ..
  320x240) with ``iteration_number_per_pyramid_level`` (20, 10, 5). The down-sampling is inside
  Open3D's timed chain, as DVO's pyramid is inside DVO's.
- ``640x480``: DVO with ``first_level=2, last_level=0`` (160x120, 320x240, 640x480) against
  Open3D on the 640x480 input with (20, 10, 5) iterations (its default, the same 3 levels).

The iteration budgets are each engine's own: Open3D's legacy odometry runs the fixed (20, 10, 5);
DVO runs up to 100 per level and stops on its precision test (the mean count is reported). The
tensor ``rgbd_odometry_multi_scale`` gets one convergence criterion per level, (20, 10, 5).

Speed: seconds per frame pair (and pairs per second) for the full pipeline of a chain of
consecutive pairs: intensity conversion, pyramid, gradients and point clouds of each new frame
(each frame is prepared once, as target of one pair and source of the next) and the
odometry itself, initialised at identity. Median (and best) of ``--repeats`` passes over the
sequence after one warm-up pass, every method alike, the passes of a setting's methods
interleaved (``_report.median_times``) so that load from other processes falls on all alike.
Open3D: the legacy ``compute_rgbd_odometry`` (hybrid term) and the tensor
``rgbd_odometry_multi_scale`` (hybrid), RGBD image creation included. Unless ``--no-threads``,
the DVO chain is also timed with OpenBLAS and OpenCV held to one thread, to check that threading
does not hurt on a 2-core machine.

Accuracy: per pair, ``|log(T_true^-1 T_est)|`` split into translation (mm) and rotation (deg),
against TUM mocap interpolated at the colour time stamps, or ICL's trajectory; ATE (RMSE after
SE(3) Umeyama alignment as ``evo_ape --align`` computes it, here by
:mod:`algorithms.trajectory_metrics`) of the chained pair odometry
(frame-to-frame) and of ``track_sequence`` (keyframes + pose graph, default parameters but the
setting's pyramid; Open3D's tracker runs on the setting's input size).

The issue's bar: DVO at least 10 frame pairs per second at 640x480 input (the 320x240 setting,
DVO's default) on this 2-core machine. Load from other processes on the machine inflates every
timing; the 1-minute load average before and after is recorded.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import threadpoolctl
from _report import (
    SHARED_DATA,
    add_repeats,
    machine,
    machine_info,
    median_time,
    median_times,
    skipped_row,
    summary_row,
)

from algorithms.errors import EstimationFailure
from algorithms.geometry import twist_from_transform
from algorithms.reconstruction.odometry import (
    CameraTrackingParams,
    DvoParams,
    OdometryResult,
    Open3dMethod,
    Open3dOdometryParams,
    dvo_odometry,
    open3d_odometry,
    prepare_frame,
    track_sequence,
)
from algorithms.results import FitFailure
from algorithms.types import CameraIntrinsics, Pose, RGBDFrame, Trajectory
from recordings.atomic import write_text_atomic
from recordings.tum import TumRgbdSequence
from scenarios.evaluation.trajectory import trajectory_errors

DEFAULT_DATA = SHARED_DATA / "rgbd"
MIN_PAIRS_PER_S = 10.0
TUM_FR1 = CameraIntrinsics(640, 480, 517.3, 516.5, 318.6, 255.3)
ICL = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
ICL_FPS = 30.0
#: The documented speed option: DVO's gradient-threshold pixel selection.
FAST_DVO = DvoParams(intensity_gradient_threshold=0.005, depth_gradient_threshold=0.01)


# --------------------------------------------------------------------------------------------
# data
# --------------------------------------------------------------------------------------------


def load_tum(folder: Path) -> tuple[list[RGBDFrame], list[np.ndarray], Trajectory]:
    """Frames, per-frame true ``world_from_camera`` (interpolated) and the mocap trajectory."""
    seq = TumRgbdSequence(folder, intrinsics=TUM_FR1, missing="skip")
    frames = list(seq)
    truth = [seq.groundtruth.interpolate(f.t_s).matrix for f in frames]
    return frames, truth, seq.groundtruth


def load_icl(folder: Path, n: int = 5) -> tuple[list[RGBDFrame], list[np.ndarray], Trajectory]:
    """ICL-NUIM frames 0..n-1 and their camera-to-world poses (Redwood ``.log`` blocks)."""
    lines = [ln for ln in (folder / "RGBD" / "trajectory.log").read_text().splitlines()
             if ln.strip()]
    poses = [np.array([[float(x) for x in lines[5 * i + j].split()] for j in range(1, 5)])
             for i in range(n)]
    images = folder / "reconstruction_system" / "livingroom1_clean_micro"
    frames = []
    for i in range(n):
        bgr = cv2.imread(str(images / "image" / f"{i:05d}.jpg"), cv2.IMREAD_COLOR)
        depth = cv2.imread(str(images / "depth" / f"{i:05d}.png"), cv2.IMREAD_UNCHANGED)
        if bgr is None or depth is None:
            raise FileNotFoundError(f"{images}: frame {i:05d} missing")
        frames.append(RGBDFrame(i / ICL_FPS, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB),
                                (depth / 1000.0).astype(np.float32), ICL))
    stamps = [f.t_s for f in frames]
    return frames, poses, Trajectory.from_poses(stamps, [Pose.from_matrix(p) for p in poses])


# --------------------------------------------------------------------------------------------
# measurements
# --------------------------------------------------------------------------------------------


def _errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    e = twist_from_transform(np.linalg.inv(truth) @ estimate)
    return float(np.linalg.norm(e[3:]) * 1000), float(np.degrees(np.linalg.norm(e[:3])))


def _estimate(result: OdometryResult | FitFailure) -> OdometryResult:
    """The estimate of one pair; the benchmark's chains need every pair."""
    if not result:
        raise EstimationFailure(f"{result.method}: {result.reason}")
    return result


@dataclass(frozen=True)
class Setting:
    """One like-for-like configuration: both engines end on the same finest level."""

    name: str
    pyramid: str
    dvo: DvoParams
    open3d_half_input: bool      # Open3D runs on DVO's 320x240 level-1 images


ITERATIONS = (20, 10, 5)
SETTINGS = {
    "320x240": Setting("320x240", "80x60, 160x120, 320x240", DvoParams(), True),
    "640x480": Setting("640x480", "160x120, 320x240, 640x480",
                       DvoParams(first_level=2, last_level=0), False),
}
LEGACY = Open3dOdometryParams(method=Open3dMethod.HYBRID, iterations_per_level=ITERATIONS)
TENSOR = Open3dOdometryParams(method=Open3dMethod.TENSOR_HYBRID,
                              iterations_per_level=ITERATIONS)


def half_frame(frame: RGBDFrame) -> RGBDFrame:
    """DVO's pyramid level 1 of ``frame`` as a frame of half the size.

    Colour by ``cv2.pyrDown`` (DVO pyrDowns the intensity; the gray conversion is linear), depth
    by every second pixel (DVO's ``pyrDownSubsample``), intrinsics ``f / 2, c / 2`` (samples on
    the even pixels of level 0, :mod:`algorithms.reconstruction.odometry.frames`).
    """
    k = frame.intrinsics
    rgb = np.ascontiguousarray(cv2.pyrDown(frame.rgb))
    depth = np.ascontiguousarray(frame.depth_m[::2, ::2])
    h, w = depth.shape
    return RGBDFrame(frame.t_s, rgb, depth, CameraIntrinsics(w, h, k.fx / 2, k.fy / 2,
                                                             k.cx / 2, k.cy / 2))


def _dvo_chain(frames: list[RGBDFrame], params: DvoParams) -> list:
    prev = prepare_frame(frames[0], params=params)
    out = []
    for frame in frames[1:]:
        cur = prepare_frame(frame, params=params)
        out.append(_estimate(dvo_odometry(prev, cur, params=params)))
        prev = cur
    return out


def _open3d_chain(frames: list[RGBDFrame], params: Open3dOdometryParams,
                  half: bool = False) -> list:
    if half:
        frames = [half_frame(f) for f in frames]
    return [_estimate(open3d_odometry(a, b, params=params))
            for a, b in zip(frames[:-1], frames[1:])]


def _accuracy(results: list, frames: list[RGBDFrame], truth: list[np.ndarray],
              truth_traj: Trajectory) -> dict:
    errs = np.array([_errors(r.target_from_source, np.linalg.inv(truth[i + 1]) @ truth[i])
                     for i, r in enumerate(results)])
    poses = [truth[0]]
    for r in results:
        poses.append(poses[-1] @ np.linalg.inv(r.target_from_source))
    chained = Trajectory.from_poses([f.t_s for f in frames],
                                    [Pose.from_matrix(p) for p in poses])
    ate = trajectory_errors(chained, truth_traj)
    return {
        "pair_trans_err_mm": [round(v, 3) for v in errs[:, 0]],
        "pair_rot_err_deg": [round(v, 4) for v in errs[:, 1]],
        "trans_err_mean_mm": round(float(errs[:, 0].mean()), 3),
        "trans_err_max_mm": round(float(errs[:, 0].max()), 3),
        "rot_err_mean_deg": round(float(errs[:, 1].mean()), 4),
        "chain_ate_rmse_mm": round(ate["ate_rmse_m"] * 1000, 3),
        "chain_rpe_rmse_mm": round(ate["rpe_trans_rmse_m"] * 1000, 3),
        "iterations_mean": round(float(np.mean([r.iterations for r in results])), 1),
        "converged": int(sum(r.converged for r in results)),
    }


def _tracked_ate(frames: list[RGBDFrame], truth: list[np.ndarray], truth_traj: Trajectory,
                 params: CameraTrackingParams) -> dict:
    t0 = time.perf_counter()
    res = track_sequence(frames, params=params, world_from_camera0=truth[0])
    elapsed = time.perf_counter() - t0
    ate = trajectory_errors(res.trajectory, truth_traj)
    return {"tracked_ate_rmse_mm": round(ate["ate_rmse_m"] * 1000, 3),
            "tracked_keyframes": list(res.keyframes), "tracked_edges": len(res.edges),
            "tracked_s_per_frame_single_run": round(elapsed / len(frames), 4)}


def bench_setting(frames: list[RGBDFrame], truth: list[np.ndarray], truth_traj: Trajectory,
                  setting: Setting, repeats: int, with_open3d: bool, tracking: bool) -> dict:
    """Every method of one setting on one data set, each timed the same way."""
    pairs = len(frames) - 1
    half = setting.open3d_half_input
    o3d_frames = [half_frame(f) for f in frames] if half else frames
    runs = [("dvo", lambda: _dvo_chain(frames, setting.dvo),
             (frames, CameraTrackingParams(dvo=setting.dvo)))]
    if setting.name == "320x240":
        fast = FAST_DVO
        runs.append(("dvo-gradient-selection", lambda: _dvo_chain(frames, fast),
                     (frames, CameraTrackingParams(dvo=fast))))
    if with_open3d:
        runs += [("open3d-legacy-hybrid", lambda: _open3d_chain(frames, LEGACY, half),
                  (o3d_frames, CameraTrackingParams(engine="open3d", open3d=LEGACY))),
                 ("open3d-tensor-hybrid", lambda: _open3d_chain(frames, TENSOR, half),
                  (o3d_frames, CameraTrackingParams(engine="open3d", open3d=TENSOR)))]
    timings = median_times({name: chain for name, chain, _ in runs}, repeats)
    methods: dict = {}
    for name, _, (track_frames, tracker) in runs:
        t = timings[name]
        entry = {"s_per_pair": round(t.median_s / pairs, 5),
                 "pairs_per_s": round(pairs / t.median_s, 2),
                 "pairs_per_s_best": round(pairs / t.min_s, 2),
                 "ms_per_pair": round(1000 * t.median_s / pairs, 1),
                 "repeats": t.repeats, "warmup": t.warmup}
        entry.update(_accuracy(t.result, frames, truth, truth_traj))
        if tracking:
            entry.update(_tracked_ate(track_frames, truth, truth_traj, tracker))
        methods[name] = entry
    return {"finest_level": setting.name, "pyramid": setting.pyramid,
            "dvo_levels": [setting.dvo.first_level, setting.dvo.last_level],
            "open3d_input": "320x240 (DVO's level 1)" if half else "640x480",
            "open3d_iterations_per_level": list(ITERATIONS), "methods": methods}


def bench_threads(frames: list[RGBDFrame], repeats: int) -> dict:
    """DVO chain speed with the default thread pools and with one thread each."""
    pairs = len(frames) - 1
    out = {}
    cv_threads = cv2.getNumThreads()
    for label, blas, ocv in (("default", None, cv_threads), ("blas_1", 1, cv_threads),
                             ("blas_1_opencv_1", 1, 1)):
        cv2.setNumThreads(ocv)
        try:
            with threadpoolctl.threadpool_limits(blas):
                t = median_time(lambda: _dvo_chain(frames, DvoParams()), repeats)
        finally:
            cv2.setNumThreads(cv_threads)
        out[label] = {"pairs_per_s": round(pairs / t.median_s, 2),
                      "blas_threads": blas or "default", "opencv_threads": ocv}
    return out


def load_xyz_pairs(folder: Path) -> dict[str, tuple[list[RGBDFrame], list[np.ndarray]]]:
    """TUM fr1/xyz frames #1 -> #3 (case_1) and #0 -> #3 (case_2) with their mocap poses."""
    out = {}
    for case in ("case_1", "case_2"):
        d = folder / "examples" / case
        frames, poses = [], []
        for k, which in enumerate(("prev", "curr")):
            rgb = cv2.cvtColor(cv2.imread(str(d / f"img_{which}.png")), cv2.COLOR_BGR2RGB)
            depth = cv2.imread(str(d / f"dep_{which}.png"), cv2.IMREAD_UNCHANGED)
            frames.append(RGBDFrame(float(k), rgb, depth.astype(np.float32) / 5000.0, TUM_FR1))
            v = [float(x) for x in (d / f"pose_{which}.txt").read_text().split()]
            poses.append(Pose.from_quaternion_wxyz([v[6], v[3], v[4], v[5]], v[:3]).matrix)
        out[case] = (frames, poses)
    return out


def bench_pairs(folder: Path, settings: list[Setting], with_open3d: bool) -> dict:
    """Per-pair error of DVO (and Open3D) on the two fr1/xyz pairs (2 and 3 frames apart)."""
    if not folder.is_dir():
        return {"skipped": f"{folder} not found"}
    out = {}
    for case, (frames, poses) in load_xyz_pairs(folder).items():
        truth = np.linalg.inv(poses[1]) @ poses[0]          # target (curr) from source (prev)
        row: dict = {"motion_mm": round(float(np.linalg.norm(truth[:3, 3])) * 1000, 1)}
        for s in settings:
            results = {"dvo": dvo_odometry(frames[0], frames[1], params=s.dvo)}
            if with_open3d:
                a, b = ((half_frame(frames[0]), half_frame(frames[1]))
                        if s.open3d_half_input else frames)
                results["open3d-legacy-hybrid"] = open3d_odometry(a, b, params=LEGACY)
            for name, res in results.items():
                t_mm, r_deg = _errors(_estimate(res).target_from_source, truth)
                row[f"{s.name}/{name}"] = {"err_mm": round(t_mm, 2), "err_deg": round(r_deg, 3)}
        out[case] = row
    return out


def _summary(res: dict) -> list[dict]:
    rows = []
    for dname, d in res["datasets"].items():
        if "skipped" in d:
            rows.append(skipped_row(f"RGB-D odometry ({dname})", d["skipped"]))
            continue
        for sname, s in d["settings"].items():
            m = s["methods"]
            ours = m["dvo"]
            for peer_name in ("open3d-legacy-hybrid", "open3d-tensor-hybrid"):
                if peer_name not in m:
                    continue
                peer = m[peer_name]
                acc = (f"chain ATE {ours['chain_ate_rmse_mm']:.2f} vs "
                       f"{peer['chain_ate_rmse_mm']:.2f} mm; pair err "
                       f"{ours['trans_err_mean_mm']:.2f} vs {peer['trans_err_mean_mm']:.2f} mm")
                rows.append(summary_row(
                    f"RGB-D odometry, finest {sname}", ours="DVO",
                    peer=f"Open3D {peer_name.removeprefix('open3d-')}",
                    ours_s=ours["s_per_pair"], peer_s=peer["s_per_pair"], accuracy=acc,
                    input=f"{dname}, {d['frames']} frames (s per pair)",
                    resolution=f"{sname} finest; pyramid {s['pyramid']}",
                    note=f"Open3D input {s['open3d_input']}, iterations "
                         f"{tuple(s['open3d_iterations_per_level'])}; DVO its/pair "
                         f"{ours['iterations_mean']}"))
    return rows


DATASETS = ("tum_fr1_desk_9f", "icl_livingroom1_0-4")


def run(data: Path, *, repeats: int = 5, with_open3d: bool = True, tracking: bool = True,
        threads: bool = True, settings: list[str] | None = None,
        datasets: list[str] | None = None) -> dict:
    """Run the benchmark; returns the JSON-able results."""
    chosen = [SETTINGS[s] for s in (settings or list(SETTINGS))]
    res: dict = {"machine": machine(), "machine_info": machine_info(), "cpus": os.cpu_count(),
                 "load_avg_1min_before": round(os.getloadavg()[0], 2),
                 "numpy": np.__version__, "opencv": cv2.__version__,
                 "blas": [{k: i[k] for k in ("internal_api", "num_threads", "version")}
                          for i in threadpoolctl.threadpool_info()],
                 "repeats": repeats, "warmup": 1,
                 "dvo_params": asdict(DvoParams()),
                 "bar": {"dvo_min_pairs_per_s": MIN_PAIRS_PER_S}, "datasets": {}}
    sets = {"tum_fr1_desk_9f": (data / "tum_fr1_desk_9f",
                                lambda: load_tum(data / "tum_fr1_desk_9f")),
            "icl_livingroom1_0-4": (data / "iclnuim_aug_livingroom1_clean_211f_open3d",
                                    lambda: load_icl(
                                        data / "iclnuim_aug_livingroom1_clean_211f_open3d"))}
    tum_frames = None
    for name, (folder, load) in sets.items():
        if datasets is not None and name not in datasets:
            continue
        if not folder.is_dir():
            print(f"{name}: skipped, {folder} not found", flush=True)
            res["datasets"][name] = {"skipped": f"{folder} not found"}
            continue
        frames, truth, truth_traj = load()
        if name.startswith("tum"):
            tum_frames = frames
        res["datasets"][name] = {"frames": len(frames), "settings": {
            s.name: bench_setting(frames, truth, truth_traj, s, repeats, with_open3d, tracking)
            for s in chosen}}
        print(f"{name}: done", flush=True)
    if datasets is None or "tum_fr1_xyz_pairs" in datasets:
        res["tum_fr1_xyz_pairs"] = bench_pairs(data / "tum_fr1_pairs_lucassheng", chosen,
                                               with_open3d)
    if threads and tum_frames is not None:
        res["threads_tum"] = bench_threads(tum_frames, repeats)
    dvo_speeds = [d["settings"]["320x240"]["methods"]["dvo"]["pairs_per_s"]
                  for d in res["datasets"].values()
                  if "settings" in d and "320x240" in d["settings"]]
    res["dvo_pairs_per_s_min"] = min(dvo_speeds) if dvo_speeds else None
    res["meets_bar"] = bool(dvo_speeds) and bool(min(dvo_speeds) >= MIN_PAIRS_PER_S)
    res["load_avg_1min_after"] = round(os.getloadavg()[0], 2)
    res["summary"] = _summary(res)
    return res


def table(res: dict) -> str:
    """A plain-text summary table of :func:`run`'s results."""
    head = (f"{'data':22s} {'finest':8s} {'method':24s} {'pairs/s':>8s} {'ms/pair':>8s} "
            f"{'err mm':>7s} {'max mm':>7s} {'err deg':>8s} {'chainATE':>9s} {'trackATE':>9s} "
            f"{'its':>5s}")
    lines = [head, "-" * len(head)]
    for dname, d in res["datasets"].items():
        if "skipped" in d:
            lines.append(f"{dname:22s} skipped: {d['skipped']}")
            continue
        for sname, s in d["settings"].items():
            for mname, m in s["methods"].items():
                track = m.get("tracked_ate_rmse_mm")
                lines.append(
                    f"{dname:22s} {sname:8s} {mname:24s} {m['pairs_per_s']:8.2f} "
                    f"{m['ms_per_pair']:8.1f} {m['trans_err_mean_mm']:7.2f} "
                    f"{m['trans_err_max_mm']:7.2f} {m['rot_err_mean_deg']:8.3f} "
                    f"{m['chain_ate_rmse_mm']:9.2f} "
                    f"{'-' if track is None else f'{track:.2f}':>9s} {m['iterations_mean']:5.1f}")
    lines.append("")
    lines.append("Pyramids: " + "; ".join(f"{k}: {s.pyramid} (Open3D input "
                                          f"{'320x240' if s.open3d_half_input else '640x480'})"
                                          for k, s in SETTINGS.items()))
    if "threads_tum" in res:
        lines.append("DVO on TUM, threads: " + ", ".join(
            f"{k} {v['pairs_per_s']:.2f} pairs/s" for k, v in res["threads_tum"].items()))
    slowest = res["dvo_pairs_per_s_min"]
    lines.append(f"bar: DVO (320x240 finest) >= {MIN_PAIRS_PER_S:g} pairs/s -> "
                 f"{'met' if res['meets_bar'] else 'NOT met'} (slowest data set "
                 f"{'-' if slowest is None else f'{slowest:.2f}'}); load average "
                 f"{res['load_avg_1min_before']} -> {res['load_avg_1min_after']} on "
                 f"{res['cpus']} CPUs")
    pairs = res.get("tum_fr1_xyz_pairs", {})
    if "skipped" in pairs:
        lines.append(f"fr1/xyz pairs skipped: {pairs['skipped']}")
    else:
        for case, row in pairs.items():
            lines.append(f"fr1/xyz {case} (motion {row['motion_mm']} mm): " + ", ".join(
                f"{k} {v['err_mm']} mm / {v['err_deg']} deg" for k, v in row.items()
                if isinstance(v, dict)))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA,
                    help=f"folder with the shared RGB-D sets (default {DEFAULT_DATA})")
    add_repeats(ap, 5)
    ap.add_argument("--settings", default=",".join(SETTINGS),
                    help="finest levels to compare, comma-separated (default "
                         f"{','.join(SETTINGS)})")
    ap.add_argument("--sets", default=",".join(DATASETS + ("tum_fr1_xyz_pairs",)),
                    help="data sets, comma-separated (default all: "
                         f"{','.join(DATASETS + ('tum_fr1_xyz_pairs',))})")
    ap.add_argument("--no-open3d", action="store_true", help="skip the Open3D baselines")
    ap.add_argument("--no-tracking", action="store_true",
                    help="skip the track_sequence (keyframes + pose graph) ATE")
    ap.add_argument("--no-threads", action="store_true",
                    help="skip the DVO thread-pool comparison")
    ap.add_argument("--out", help="write the results as JSON (atomically) to this file")
    args = ap.parse_args()
    if not args.data.is_dir():
        ap.error(f"--data {args.data}: not a folder")
    settings = [s.strip() for s in args.settings.split(",") if s.strip()]
    for s in settings:
        if s not in SETTINGS:
            ap.error(f"--settings: {s!r} is not one of {', '.join(SETTINGS)}")
    sets = [s.strip() for s in args.sets.split(",") if s.strip()]
    for s in sets:
        if s not in DATASETS + ("tum_fr1_xyz_pairs",):
            ap.error(f"--sets: {s!r} is not one of {', '.join(DATASETS)}, tum_fr1_xyz_pairs")
    import json

    res = run(args.data, repeats=args.repeats, with_open3d=not args.no_open3d,
              tracking=not args.no_tracking, threads=not args.no_threads, settings=settings,
              datasets=sets)
    print(table(res))
    if args.out:
        write_text_atomic(args.out, json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
