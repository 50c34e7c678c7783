"""Keyframe tracking with and without loop closure on real RGB-D sequences, Open3D beside it.

Run: ``python benchmarks/bench_loop_closure.py [--data DIR] [--sets NAMES] [--frames N]
[--no-open3d] [--out FILE.json]``.

Data (``--data``, default ``../shared/data/rgbd`` beside the repository):

- ``icl_livingroom1`` -- the augmented ICL-NUIM living room, 211 frames at 30 fps (Open3D's
  copy, read by :class:`recordings.redwood.RedwoodSequence`, intrinsics from
  ``camera_primesense.json``). The reference is Open3D's own estimated trajectory
  (``test_scene/trajectory.log``): a *reference, not the truth* (it agrees with the true
  ``RGBD/trajectory.log`` within 2 mm on frames 0-4, the only true poses shared).
- ``tum_fr1_desk_9f`` -- 9 frames of TUM fr1/desk against the mocap ground truth (too short to
  close a loop: a check that loop closure does no harm).

Runs, one after the other on the same decoded frames (``track_sequence``, DVO-SLAM keyframes
and pose graph, DVO's default pyramid 80x60 .. 320x240):

- ``loop_closure`` -- the default tracker (ORB appearance check, RANSAC start, consistency
  check, optimisation on each closure);
- ``window_only`` -- the same with ``loop_closure_candidates = 0`` (edges to the recent window
  only: the tracker before loop closure);
- ``chain`` -- the bare chain of keyframe odometry edges of ``window_only``;
- ``open3d`` -- the same keyframe pipeline on Open3D's tensor hybrid odometry, input 320x240
  (DVO's level 1, as ``bench_odometry.py``'s like-for-like setting), pyramid (20, 10, 5) on
  three levels; with loop closure.

Reported per run: ATE RMSE and max (SE(3)-aligned, as ``evo_ape --align``), end-point drift
(unaligned, all runs start at the reference's first pose), keyframes, edges by kind,
keyframe-store memory, seconds per frame (one pass after a two-frame warm-up; load average
recorded).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

from _report import SHARED_DATA, emit, machine_info, summary_row
from bench_odometry import TUM_FR1, half_frame

from algorithms.reconstruction.odometry import (
    CameraTrackingParams,
    KeyframeParams,
    Open3dMethod,
    Open3dOdometryParams,
    track_sequence,
)
from algorithms.trajectory_metrics import end_drift_m, trajectory_errors
from algorithms.types import RGBDFrame, Trajectory
from recordings.redwood import RedwoodSequence, read_redwood_log
from recordings.tum import TumRgbdSequence

DEFAULT_DATA = SHARED_DATA / "rgbd"
SETS = ("icl_livingroom1", "tum_fr1_desk_9f")


def load(name: str, data: Path, frames: int | None) -> tuple[list[RGBDFrame], Trajectory, str]:
    """Decoded frames, the reference trajectory and what the reference is."""
    if name == "icl_livingroom1":
        base = data / "iclnuim_aug_livingroom1_clean_211f_open3d" / "reconstruction_system" / \
            "livingroom1_clean_micro"
        seq = RedwoodSequence(base)
        n = len(seq) if frames is None else min(frames, len(seq))
        ref = read_redwood_log(base / "test_scene" / "trajectory.log", fps=seq.fps)
        return [seq.frame(i) for i in range(n)], ref, "Open3D's estimated trajectory (reference)"
    seq = TumRgbdSequence(data / name, intrinsics=TUM_FR1, missing="skip")
    out = list(seq)[:frames]
    assert seq.groundtruth is not None
    return out, seq.groundtruth, "mocap ground truth"


def _score(traj: Trajectory, ref: Trajectory) -> dict:
    e = trajectory_errors(traj, ref)
    return {"ate_rmse_mm": round(1000 * e.ate_rmse_m, 3),
            "ate_max_mm": round(1000 * e.ate_max_m, 3),
            "end_drift_mm": round(1000 * end_drift_m(traj, ref), 3)}


def run_set(frames: list[RGBDFrame], ref: Trajectory, with_open3d: bool) -> dict:
    base = CameraTrackingParams()
    window = dataclasses.replace(base, keyframes=KeyframeParams(loop_closure_candidates=0))
    o3d = dataclasses.replace(base, engine="open3d", open3d=Open3dOdometryParams(
        method=Open3dMethod.TENSOR_HYBRID))
    runs = {"loop_closure": (base, frames), "window_only": (window, frames)}
    if with_open3d:
        runs["open3d"] = (o3d, [half_frame(f) for f in frames])
    start = ref.interpolate(frames[0].t_s).matrix
    out: dict = {}
    for name, (params, fr) in runs.items():
        track_sequence(fr[:2], params=params, world_from_camera0=start)   # warm-up, untimed
        t0 = time.perf_counter()
        res = track_sequence(fr, params=params, world_from_camera0=start)
        elapsed = time.perf_counter() - t0
        row = {"s_per_frame": round(elapsed / len(fr), 4), "keyframes": len(res.keyframes),
               "edges": res.edge_counts(),
               "optimisations": res.optimizations, "failures": len(res.failures),
               "keyframe_store_mb": round(res.keyframe_store_bytes / 2 ** 20, 2),
               **_score(res.trajectory, ref)}
        out[name] = row
        if name == "window_only":
            out["chain"] = _score(res.odometry_trajectory, ref)
        print(f"  {name}: {row}", flush=True)
    return out


def run(data: Path, sets: list[str], frames: int | None, with_open3d: bool) -> dict:
    results: dict = {"machine": machine_info(), "load_before": os.getloadavg()[0], "sets": {}}
    rows = []
    for name in sets:
        print(f"{name} ...", flush=True)
        try:
            fr, ref, what = load(name, data, frames)
        except (FileNotFoundError, OSError, ValueError) as exc:
            results["sets"][name] = {"skipped": str(exc)}
            continue
        r = run_set(fr, ref, with_open3d)
        r["frames"], r["reference"] = len(fr), what
        results["sets"][name] = r
        lc, wo = r["loop_closure"], r["window_only"]
        acc = (f"ATE {lc['ate_rmse_mm']} mm with loop closure, {wo['ate_rmse_mm']} mm window "
               f"only, {r['chain']['ate_rmse_mm']} mm chain ({what})")
        if "open3d" in r:
            acc += f"; Open3D tensor-hybrid in the same pipeline {r['open3d']['ate_rmse_mm']} mm"
        rows.append(summary_row(
            "keyframe tracking + loop closure", ours="DVO-SLAM tracker (loop closure)",
            peer="Open3D tensor hybrid, same keyframe pipeline" if "open3d" in r else None,
            ours_s=lc["s_per_frame"], peer_s=r.get("open3d", {}).get("s_per_frame"),
            accuracy=acc, input=f"{name}, {len(fr)} frames (s per frame)",
            resolution="finest 320x240 (both)"))
    results["load_after"] = os.getloadavg()[0]
    results["summary"] = rows
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA,
                    help=f"folder with the shared RGB-D sets (default {DEFAULT_DATA})")
    ap.add_argument("--sets", default=",".join(SETS),
                    help=f"comma-separated, of {', '.join(SETS)} (default all)")
    ap.add_argument("--frames", type=int, default=None, help="first N frames of each set only")
    ap.add_argument("--no-open3d", action="store_true", help="skip the Open3D run")
    ap.add_argument("--out", help="write the results as JSON (atomically) to this file")
    args = ap.parse_args()
    if not args.data.is_dir():
        ap.error(f"--data {args.data}: not a folder")
    sets = [s.strip() for s in args.sets.split(",") if s.strip()]
    for s in sets:
        if s not in SETS:
            ap.error(f"--sets: {s!r} is not one of {', '.join(SETS)}")
    if args.frames is not None and args.frames < 2:
        ap.error("--frames: expected at least 2")
    emit(run(args.data, sets, args.frames, not args.no_open3d), args.out)


if __name__ == "__main__":
    main()
