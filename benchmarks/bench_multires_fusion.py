"""Multi-resolution TSDF fusion against one voxel size: mesh to the true surface, memory, speed.

Run: ``python benchmarks/bench_multires_fusion.py [--frames 60] [--seed 1] [--icl-frames 30]
[--data DIR] [--out FILE.json]``.

Simulated (exact truth): the ``rgbd-loop`` scene (table-top objects on a checkered floor,
:mod:`sim.orbit_scene`) seen from ``--frames`` poses of its loop path at 640x480, depth through
the Carmine noise model (range to 4 m), fused at the *true* poses, so only fusion is measured.
The true surface is the noise-free rendered depth of the same frames back-projected at the
true poses (every second pixel). Per setting:

- ``accuracy``: distance of each mesh vertex to the nearest true surface point (median, 90th
  percentile), on the objects (labels other than the floor) and everywhere;
- ``completeness``: share of true surface points within 10 mm of a mesh vertex;
- allocated blocks, voxel memory (20 bytes a voxel), fusion milliseconds per frame (median of
  the frames after the first; the mesh extraction timed apart).

Settings: one voxel size (5, 10, 20 mm: Open3D's ``VoxelBlockGrid.integrate``, which
:class:`TsdfVolume` runs by default), and :class:`MultiResolutionTsdf` (5/10/20 mm, bands from
1 m) with and without the objects' pixels forced to the finest level (FastFusion's finer voxels
on the fruit).

Real: fusion throughput on the shared ICL-NUIM frames (640x480, Open3D's trajectory as poses)
at 5 mm, one voxel size against multi-resolution: the issue's bar is 30 frames/s at 5 mm.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from _report import SHARED_DATA, emit, machine_info, summary_row
from scipy.spatial import cKDTree

from algorithms.reconstruction.fusion import (
    FusionParams,
    MultiResolutionParams,
    MultiResolutionTsdf,
    TsdfVolume,
)
from recordings.redwood import RedwoodSequence, read_redwood_log

FLOOR_LABEL = 1          # sim.orbit_scene: label 0 is nothing, 1 the floor, then the objects
COMPLETE_M = 0.01


def render(frames: int, seed: int) -> list[dict]:
    """Noisy depth, exact depth, colour, labels and true pose of ``frames`` loop poses."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from scenarios.runners.rgbd_loop import LoopPathConfig, loop_poses
    from sim.depth_noise import DepthNoiseParams, carmine_depth_noise
    from sim.orbit_scene import OrbitSceneParams, build_orbit_scene
    from sim.render import Renderer

    rng = np.random.default_rng(seed)
    scene = build_orbit_scene(OrbitSceneParams(objects=8, offscreen_size=(640, 480)), rng)
    poses = loop_poses(LoopPathConfig(laps=1.0), frames)
    noise = DepthNoiseParams(max_range_m=4.0)
    out = []
    with Renderer(scene, 640, 480) as r:
        for pose in poses:
            scene.place_camera_rig("rig", "rgbd", pose)
            f = r.render("rgbd")
            noisy = carmine_depth_noise(f.depth_m, np.zeros_like(f.labels), rng, noise)
            out.append({"rgb": f.rgb, "depth": noisy, "exact": f.depth_m, "labels": f.labels,
                        "k": f.intrinsics, "pose": pose.matrix})
    return out


def truth_points(frames: list[dict], stride: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """True surface points (world) and whether each is on an object."""
    pts, obj = [], []
    for f in frames:
        k = f["k"]
        v, u = np.mgrid[0:k.height:stride, 0:k.width:stride]
        z = f["exact"][::stride, ::stride]
        ok = (z > 0) & (z <= 4.0)
        p = np.stack([(u[ok] - k.cx) * z[ok] / k.fx, (v[ok] - k.cy) * z[ok] / k.fy, z[ok]], 1)
        g = f["pose"]
        pts.append(p @ g[:3, :3].T + g[:3, 3])
        obj.append(f["labels"][::stride, ::stride][ok] > FLOOR_LABEL)
    return np.concatenate(pts), np.concatenate(obj)


def score(mesh, tree: cKDTree, truth: np.ndarray, on_object: np.ndarray) -> dict:
    if len(mesh.vertices) == 0:
        return {"vertices": 0}
    d, idx = tree.query(mesh.vertices)
    obj = on_object[idx]
    back, _ = cKDTree(mesh.vertices).query(truth, distance_upper_bound=COMPLETE_M)
    mm = 1000.0
    return {"vertices": int(len(mesh.vertices)), "triangles": int(len(mesh.triangles)),
            "accuracy_median_mm": round(mm * float(np.median(d)), 3),
            "accuracy_p90_mm": round(mm * float(np.percentile(d, 90)), 3),
            "objects_accuracy_median_mm": round(mm * float(np.median(d[obj])), 3)
            if obj.any() else None,
            "objects_accuracy_p90_mm": round(mm * float(np.percentile(d[obj], 90)), 3)
            if obj.any() else None,
            "completeness": round(float(np.mean(np.isfinite(back))), 4),
            "objects_completeness": round(float(np.mean(np.isfinite(back[on_object]))), 4)}


def settings() -> dict:
    far = FusionParams(depth_max_m=4.0, depth_min_m=0.3)
    return {
        "single 5 mm": lambda: TsdfVolume(far),
        "single 10 mm": lambda: TsdfVolume(FusionParams(voxel_size_m=0.01, depth_max_m=4.0,
                                                        depth_min_m=0.3)),
        "single 20 mm": lambda: TsdfVolume(FusionParams(voxel_size_m=0.02, depth_max_m=4.0,
                                                        depth_min_m=0.3)),
        "multi 5/10/20 mm": lambda: MultiResolutionTsdf(far, MultiResolutionParams()),
        "multi 5/10/20 mm, objects fine": lambda: MultiResolutionTsdf(far,
                                                                      MultiResolutionParams()),
    }


def fuse(make, frames: list[dict], fine_objects: bool) -> tuple[object, list[float]]:
    vol = make()
    times = []
    for f in frames:
        t0 = time.perf_counter()
        if isinstance(vol, MultiResolutionTsdf):
            vol.integrate(f["depth"], f["rgb"], f["k"], f["pose"],
                          fine_mask=(f["labels"] > FLOOR_LABEL) if fine_objects else None)
        else:
            vol.integrate(f["depth"], f["rgb"], f["k"], f["pose"])
        times.append(time.perf_counter() - t0)
    return vol, times


def run_sim(frames: int, seed: int) -> tuple[dict, list[dict]]:
    data = render(frames, seed)
    truth, on_object = truth_points(data)
    tree = cKDTree(truth)
    out: dict = {"frames": frames, "truth_points": int(len(truth))}
    for name, make in settings().items():
        vol, times = fuse(make, data, "objects fine" in name)
        t0 = time.perf_counter()
        mesh = vol.mesh()
        mesh_s = time.perf_counter() - t0
        blocks = vol.blocks
        row = {"fusion_ms_per_frame": round(1000 * float(np.median(times[1:])), 2),
               "mesh_s": round(mesh_s, 3), "blocks": blocks,
               "voxel_mb": round(vol.voxel_bytes / 2 ** 20, 1),
               **score(mesh, tree, truth, on_object)}
        out[name] = row
        print(f"sim {name}: {row}", flush=True)
    rows = []
    base, multi = out["single 5 mm"], out["multi 5/10/20 mm, objects fine"]
    rows.append(summary_row(
        "TSDF fusion, multi-resolution", ours="MultiResolutionTsdf 5/10/20 mm, objects fine",
        peer="Open3D VoxelBlockGrid.integrate, 5 mm", ours_s=multi["fusion_ms_per_frame"] / 1000,
        peer_s=base["fusion_ms_per_frame"] / 1000,
        accuracy=(f"objects: median {multi['objects_accuracy_median_mm']} vs "
                  f"{base['objects_accuracy_median_mm']} mm to the true surface; memory "
                  f"{multi['voxel_mb']} vs {base['voxel_mb']} MB; completeness "
                  f"{multi['completeness']} vs {base['completeness']}"),
        input=f"rgbd-loop scene, {frames} frames, true poses (s per frame)",
        resolution="640x480"))
    return out, rows


def run_icl(data: Path, frames: int) -> tuple[dict, list[dict]]:
    base = data / "iclnuim_aug_livingroom1_clean_211f_open3d" / "reconstruction_system" / \
        "livingroom1_clean_micro"
    if not base.is_dir():
        return {"skipped": f"{base} not found"}, []
    seq = RedwoodSequence(base)
    ref = read_redwood_log(base / "test_scene" / "trajectory.log")
    fr = [{"rgb": f.rgb, "depth": f.depth_m, "k": f.intrinsics, "pose": ref.pose(i).matrix,
           "labels": None} for i, f in enumerate(seq.frame(i) for i in range(frames))]
    out: dict = {"frames": frames}
    params = FusionParams(depth_max_m=4.0, depth_min_m=0.3)
    for name, make in (("single 5 mm", lambda: TsdfVolume(params)),
                       ("multi 5/10/20 mm", lambda: MultiResolutionTsdf(params))):
        _, times = fuse(make, fr, False)
        ms = 1000 * float(np.median(times[1:]))
        out[name] = {"fusion_ms_per_frame": round(ms, 2), "frames_per_s": round(1000 / ms, 1)}
        print(f"icl {name}: {out[name]}", flush=True)
    row = summary_row("TSDF fusion 5 mm, real frames", ours="MultiResolutionTsdf 5/10/20 mm",
                      peer="Open3D VoxelBlockGrid.integrate, 5 mm",
                      ours_s=out["multi 5/10/20 mm"]["fusion_ms_per_frame"] / 1000,
                      peer_s=out["single 5 mm"]["fusion_ms_per_frame"] / 1000,
                      accuracy="(speed only; goal 30 frames/s at 5 mm)",
                      input=f"ICL-NUIM livingroom1, {frames} frames (s per frame)",
                      resolution="640x480")
    return out, [row]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=60, help="simulated frames (default 60)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--icl-frames", type=int, default=30, help="ICL-NUIM frames (0: skip)")
    ap.add_argument("--data", type=Path, default=SHARED_DATA / "rgbd")
    ap.add_argument("--out", help="write the results as JSON (atomically) to this file")
    args = ap.parse_args()
    if args.frames < 2 or args.icl_frames < 0 or (0 < args.icl_frames < 2):
        ap.error("--frames and --icl-frames: at least 2 (or --icl-frames 0)")
    res: dict = {"machine": machine_info(), "load_before": os.getloadavg()[0]}
    res["sim"], rows = run_sim(args.frames, args.seed)
    if args.icl_frames:
        res["icl"], more = run_icl(args.data, args.icl_frames)
        rows += more
    res["load_after"] = os.getloadavg()[0]
    res["summary"] = rows
    emit(res, args.out)


if __name__ == "__main__":
    main()
