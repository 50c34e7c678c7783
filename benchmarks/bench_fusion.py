"""TSDF fusion: ours (both weighting rules) against Open3D's own ``VoxelBlockGrid.integrate``, on
ICL-NUIM and the mock field, same frames, same poses.

Run: ``python benchmarks/bench_fusion.py [--icl DIR] [--icl-frames N] [--no-icl-dvo]
[--recording DIR] [--mock-frames N] [--no-mock] [--voxel M] [--repeats 3] [--out FILE]``.

Three integrators on the same frames and poses, each timed as whole passes over the sequence
(a fresh volume per pass; median of ``--repeats`` passes after one warm-up pass, the passes of
the three interleaved, ``_report.median_times``):

- ours, ``weighting="dissertation"`` (:class:`algorithms.reconstruction.fusion.TsdfVolume`:
  Eqs. 6.10-6.16 in numpy on the grid's arrays);
- ours, ``weighting="constant"`` (the default: our checks and depth-range handling around
  Open3D's C++ integration);
- the peer, Open3D's ``t.geometry.VoxelBlockGrid`` used as Open3D's own examples use it
  (``compute_unique_block_coordinates`` then ``integrate`` per frame), with the same voxel size,
  8^3 blocks, truncation (``trunc_voxel_multiplier`` = our ``trunc_multiplier``),
  ``depth_max``, initial block count, float32 depth in metres (``depth_scale`` 1) and float32
  colour in [0, 1] (Open3D takes float depth only with float colour). Open3D has no minimum
  depth, so the frames are given to all three with depths outside ``[depth_min_m,
  depth_max_m]`` already zeroed (done once, untimed).

Accuracy: the distance from each of our meshes' vertices to Open3D's mesh (median and 90th
percentile, Open3D ``RaycastingScene.compute_distance``; meshes by marching cubes at weight
threshold 1 for all three), and mesh sizes. Parts:

- ``icl``: the first ``--icl-frames`` (default all 211) frames of the augmented ICL-NUIM living
  room in ``../shared/data/rgbd`` (noise-free synthetic, depth in mm) at Open3D's estimated
  trajectory (which agrees with its ``trajectory.log`` within 2 mm), 1 cm voxels, 0.1-4 m;
  then (unless ``--no-icl-dvo``) our DVO tracking of those frames (ATE/RPE against Open3D's
  trajectory) and the room fused at DVO's poses, with the distance of that mesh to the one fused
  at Open3D's poses (``--icl-mesh`` writes it). Skipped with a message when the data is absent.
- ``mock``: the ``field-mock-rgbd`` recording (rendered with its default seed, ``--mock-frames``
  frames, into a temporary folder unless ``--recording`` names one), ground-truth poses, 5 mm
  voxels (FastFusion's default), 0.35-1.4 m; also mesh extraction and ray-cast render times and
  the fraction of the fruit pixels of three frames that each mesh, ray cast at the true pose,
  covers.

The issue's bar: fusion at >= 10 frames per second at 5 mm voxels.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
from _report import (
    SHARED_DATA,
    add_repeats,
    emit,
    machine,
    machine_info,
    median_times,
    skipped_row,
    summary_row,
)

from algorithms.reconstruction.fusion import FusionParams, Mesh, MeshRenderer, TsdfVolume
from algorithms.types import CameraIntrinsics
from recordings.tum import TumRgbdSequence

ICL = SHARED_DATA / "rgbd" / "iclnuim_aug_livingroom1_clean_211f_open3d"
PEER = "Open3D VoxelBlockGrid.integrate"
RULES = ("dissertation", "constant")


def _in_range(frames: list, params: FusionParams) -> list:
    """The frames with depths outside ``[depth_min_m, depth_max_m]`` set to 0 (Open3D has no
    minimum depth; all three integrators get these frames)."""
    out = []
    for rgb, depth, k in frames:
        d = np.where((depth >= params.depth_min_m) & (depth <= params.depth_max_m), depth, 0)
        out.append((rgb, d.astype(np.float32), k))
    return out


def _ours(frames: list, poses: list, params: FusionParams) -> TsdfVolume:
    vol = TsdfVolume(params)
    for f, pose in zip(frames, poses):
        vol.integrate(f[1], f[0], f[2], pose)
    return vol


def _open3d(frames: list, poses: list, params: FusionParams):
    """Open3D's own integration loop (its examples' ``integrate.py``), same settings."""
    import open3d as o3d

    f32 = o3d.core.float32
    cpu = o3d.core.Device("CPU:0")
    vbg = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"), attr_dtypes=(f32, f32, f32),
        attr_channels=((1), (1), (3)), voxel_size=params.voxel_size_m,
        block_resolution=params.block_resolution, block_count=params.initial_blocks,
        device=cpu)
    for (rgb, depth, k), pose in zip(frames, poses):
        intrinsic = o3d.core.Tensor(k.K, o3d.core.float64)
        extrinsic = o3d.core.Tensor(np.linalg.inv(pose), o3d.core.float64)
        depth_img = o3d.t.geometry.Image(o3d.core.Tensor(depth))
        coords = vbg.compute_unique_block_coordinates(
            depth_img, intrinsic, extrinsic, 1.0, params.depth_max_m, params.trunc_multiplier)
        # Open3D takes (float32 depth, float32 colour) or (uint16, uint8); depth is metres here
        colour = o3d.t.geometry.Image(o3d.core.Tensor(rgb.astype(np.float32) / 255.0))
        vbg.integrate(coords, depth_img, colour, intrinsic, intrinsic, extrinsic, 1.0,
                      params.depth_max_m, params.trunc_multiplier)
    return vbg


def _open3d_mesh(vbg, weight_threshold: float) -> Mesh:
    m = vbg.extract_triangle_mesh(weight_threshold=weight_threshold)
    verts = m.vertex.positions.numpy().astype(np.float64)
    return Mesh(verts, m.triangle.indices.numpy().astype(np.int32),
                np.full(verts.shape, 0.5, np.float32))


def _mesh_distance(a: Mesh, b: Mesh) -> dict:
    import open3d as o3d

    if len(a.vertices) == 0 or len(b.triangles) == 0:
        return {"median_mm": None, "p90_mm": None}
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(b.to_open3d())
    d = scene.compute_distance(o3d.core.Tensor(a.vertices.astype(np.float32))).numpy()
    return {"median_mm": round(1000 * float(np.median(d)), 3),
            "p90_mm": round(1000 * float(np.percentile(d, 90)), 3)}


def compare(frames: list, poses: list, params: FusionParams, repeats: int) -> tuple[dict, dict]:
    """Our two rules and Open3D's loop on the same frames and poses: timings, meshes, distances.

    Returns the JSON-able results and the meshes by name.
    """
    frames = _in_range(frames, params)
    n = len(frames)
    out: dict = {"frames": n, "voxel_size_m": params.voxel_size_m,
                 "trunc_multiplier": params.trunc_multiplier,
                 "block_resolution": params.block_resolution,
                 "depth_range_m": [params.depth_min_m, params.depth_max_m]}
    meshes: dict[str, Mesh] = {}
    runs = {f"ours_{rule}": (lambda r=rule: _ours(frames, poses, replace(params, weighting=r)))
            for rule in RULES}
    runs["open3d"] = lambda: _open3d(frames, poses, params)
    for name, t in median_times(runs, repeats).items():
        t0 = time.perf_counter()
        if name == "open3d":
            mesh = _open3d_mesh(t.result, params.mesh_weight_threshold)
            blocks = int(t.result.hashmap().size())
        else:
            mesh = t.result.mesh()
            blocks = t.result.blocks
        mesh_s = time.perf_counter() - t0
        meshes[name] = mesh
        out[name] = {"ms_per_frame": round(1000 * t.median_s / n, 2),
                     "frames_per_s": round(n / t.median_s, 1),
                     "pass_s": t.as_dict(), "blocks": blocks,
                     "mesh_s_single_run": round(mesh_s, 2), "vertices": len(mesh.vertices),
                     "triangles": len(mesh.triangles)}
    for rule in RULES:
        out[f"ours_{rule}"]["to_open3d_mesh"] = _mesh_distance(meshes[f"ours_{rule}"],
                                                               meshes["open3d"])
    out["open3d"]["to_ours_constant_mesh"] = _mesh_distance(meshes["open3d"],
                                                            meshes["ours_constant"])
    return out, meshes


def _rows(part: str, res: dict, resolution: str) -> list[dict]:
    rows = []
    for rule in RULES:
        ours = res[f"ours_{rule}"]
        d = ours["to_open3d_mesh"]
        rows.append(summary_row(
            f"TSDF fusion, {rule} weights", ours=f"TsdfVolume ({rule})", peer=PEER,
            ours_s=ours["ms_per_frame"] / 1000, peer_s=res["open3d"]["ms_per_frame"] / 1000,
            accuracy=(f"mesh to Open3D's: median {d['median_mm']} mm, p90 {d['p90_mm']} mm; "
                      f"{ours['vertices']} vs {res['open3d']['vertices']} vertices"),
            input=f"{part}, {res['frames']} frames (s per frame)", resolution=resolution,
            note=f"voxel {1000 * res['voxel_size_m']:g} mm, trunc "
                 f"{res['trunc_multiplier']:g} voxels, same poses"))
    return rows


def mock(recording: Path | None, voxel: float, repeats: int, frames_n: int | None) -> dict:
    tmp = None
    if recording is None:
        from scenarios.registry import resolve
        from scenarios.runner import run_scenario

        tmp = tempfile.TemporaryDirectory()
        overrides = ["reconstruction.enabled=false"]
        if frames_n is not None:
            overrides.append(f"frames={frames_n}")
        run_dir, _ = run_scenario(resolve("field-mock-rgbd"), out_dir=Path(tmp.name) / "run",
                                  overrides=overrides)
        recording = run_dir / "recording"
    seq = TumRgbdSequence(recording)
    gt = seq.groundtruth
    frames = [(f.rgb, f.depth_m, f.intrinsics) for f in seq]
    poses = [gt.interpolate(p.t_rgb).matrix for p in seq.pairs]
    labels_dir = recording.parent / "labels"
    out, meshes = compare(frames, poses, FusionParams(voxel_size_m=voxel), repeats)
    for name, mesh in meshes.items():
        if len(mesh.triangles) == 0:
            continue
        renderer = MeshRenderer(mesh)
        cover = []
        t_render = []
        for i in (len(frames) // 10, len(frames) // 2, len(frames) - len(frames) // 10):
            t0 = time.perf_counter()
            _, depth = renderer.render(frames[i][2], poses[i])
            t_render.append(time.perf_counter() - t0)
            lab_path = labels_dir / f"{i:05d}.png"
            if lab_path.exists():
                fruit = cv2.imread(str(lab_path), cv2.IMREAD_UNCHANGED) == 1
                if fruit.any():
                    cover.append(float((depth[fruit] > 0).mean()))
        out[name].update({"render_ms_640x480": round(1000 * float(np.median(t_render)), 1),
                          "fruit_pixels_covered": [round(c, 3) for c in cover]})
    out["dissertation_to_constant"] = _mesh_distance(meshes["ours_dissertation"],
                                                     meshes["ours_constant"])
    out["constant_to_dissertation"] = _mesh_distance(meshes["ours_constant"],
                                                     meshes["ours_dissertation"])
    if tmp is not None:
        tmp.cleanup()
    return out


def _read_log(path: Path) -> list[np.ndarray]:
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    return [np.array(rows[i + 1:i + 5], float) for i in range(0, len(rows), 5)]


def icl(folder: Path, voxel: float, repeats: int, frames_n: int | None = None,
        dvo: bool = True, mesh_out: Path | None = None) -> dict:
    base = folder / "reconstruction_system" / "livingroom1_clean_micro"
    log = base / "test_scene" / "trajectory.log"
    if not log.exists():
        return {"skipped": f"{log} not found"}
    poses = _read_log(log)
    k = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
    images = sorted((base / "image").iterdir())
    depths = sorted((base / "depth").iterdir())
    n = min(len(images), len(depths), len(poses))
    if frames_n is not None:
        n = min(n, frames_n)
    frames = []
    for ip, dp in zip(images[:n], depths[:n]):
        rgb = cv2.cvtColor(cv2.imread(str(ip)), cv2.COLOR_BGR2RGB)
        depth = cv2.imread(str(dp), cv2.IMREAD_UNCHANGED).astype(np.float32) / 1000.0
        frames.append((rgb, depth, k))
    poses = poses[:n]
    params = FusionParams(voxel_size_m=voxel, depth_min_m=0.1, depth_max_m=4.0)
    out, meshes = compare(frames, poses, params, repeats)
    if not dvo:
        return out
    # our own odometry over the sequence, against Open3D's trajectory (a reference, not
    # ground truth: it agrees with the 5 true poses of RGBD/trajectory.log within 2 mm)
    from algorithms.reconstruction.odometry import track_sequence
    from algorithms.types import Pose, RGBDFrame, Trajectory
    from scenarios.evaluation.trajectory import trajectory_errors

    stamps = [i / 30.0 for i in range(n)]
    t0 = time.perf_counter()
    tracked = track_sequence((RGBDFrame(stamps[i], f[0], f[1], k) for i, f in
                              enumerate(frames)), world_from_camera0=poses[0])
    odo_s = time.perf_counter() - t0
    ref = Trajectory.from_poses(stamps, [Pose.from_matrix(p) for p in poses])
    out["dvo_against_open3d_trajectory"] = {
        "pairs_per_s_single_run": round((n - 1) / odo_s, 1),
        "keyframes": len(tracked.keyframes),
        **{k: round(v, 5) if isinstance(v, float) else v
           for k, v in trajectory_errors(tracked.trajectory, ref).items()}}
    dvo_poses = [tracked.trajectory.pose(i).matrix for i in range(n)]
    dvo_mesh = _ours(_in_range(frames, params), dvo_poses, params).mesh()
    out["constant_dvo_poses"] = {
        "vertices": len(dvo_mesh.vertices),
        "to_mesh_at_open3d_poses": _mesh_distance(dvo_mesh, meshes["ours_constant"])}
    if mesh_out is not None:
        dvo_mesh.write_ply(mesh_out)
        out["constant_dvo_poses"]["mesh"] = str(mesh_out)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--icl", type=Path, default=ICL, help="ICL-NUIM living-room folder")
    ap.add_argument("--icl-frames", type=int, help="use the first N ICL frames (default all)")
    ap.add_argument("--no-icl-dvo", action="store_true",
                    help="skip DVO tracking of the ICL frames and fusion at its poses")
    ap.add_argument("--icl-mesh", type=Path, help="write the living room fused at DVO's poses "
                    "here (PLY)")
    ap.add_argument("--recording", type=Path, help="a field-mock-rgbd recording/ folder")
    ap.add_argument("--mock-frames", type=int,
                    help="frames to render for the mock field (default: the scenario's)")
    ap.add_argument("--no-mock", action="store_true", help="skip the mock field")
    ap.add_argument("--voxel", type=float, default=0.005, help="voxel size for the mock field")
    add_repeats(ap, 3)
    ap.add_argument("--out", help="write the results as JSON here")
    args = ap.parse_args()
    results: dict = {"machine": machine(), "machine_info": machine_info(), "peer": PEER,
                     "repeats": args.repeats, "warmup": 1, "summary": []}
    if args.icl.exists():
        results["icl"] = icl(args.icl, 0.01, args.repeats, args.icl_frames,
                             not args.no_icl_dvo, args.icl_mesh)
    else:
        results["icl"] = {"skipped": f"{args.icl} not found"}
    if "skipped" in results["icl"]:
        print(f"icl: skipped, {results['icl']['skipped']}", flush=True)
        results["summary"].append(skipped_row("TSDF fusion (ICL-NUIM)",
                                              results["icl"]["skipped"]))
    else:
        results["summary"] += _rows("ICL-NUIM livingroom1 (Open3D trajectory)", results["icl"],
                                    "640x480 input")
    if args.no_mock:
        results["mock"] = {"skipped": "--no-mock"}
    else:
        results["mock"] = mock(args.recording, args.voxel, args.repeats, args.mock_frames)
        results["summary"] += _rows("field-mock-rgbd (true poses)", results["mock"],
                                    "640x480 input")
    emit(results, args.out)


if __name__ == "__main__":
    main()
