"""DVO's residual terms on colour that is shifted against depth: photometric, depth, point-to-plane.

Run: ``python benchmarks/bench_misregistered.py [--data DIR] [--shifts 0,4,8] [--frames N]
[--modes ...] [--out FILE.json]``.

Colour and depth cameras that are not registered to each other (a Kinect used without its
registration, 7-Scenes) put every colour pixel a few pixels away from its depth, more on near
surfaces. This benchmark misregisters each frame (``--kind parallax``, default: the colour as a
camera ``b`` cm beside the depth camera sees it, ``f b / Z`` pixels of parallax; ``--kind
shift``: every colour pixel moved by ``(s, s / 2)`` pixels), then tracks the sequence
(``track_sequence``, DVO-SLAM keyframes and graph, DVO's default pyramid) once per residual
choice of :class:`DvoResiduals`:

- ``intensity_depth`` -- the chapter's and DVO-SLAM's pair (the default);
- ``intensity_depth_plane`` -- with the point-to-plane term beside both;
- ``intensity_plane`` -- photometric and point-to-plane (ElasticFusion's pair);
- ``depth_plane`` -- geometric terms only, no colour;
- ``open3d_point_to_plane`` -- Open3D's tensor point-to-plane odometry in the same pipeline
  (input 320x240, DVO's finest level), the field's usual geometric tracker.

Data: TUM fr1/desk (9 frames, mocap ground truth) and the augmented ICL-NUIM living room
(first ``--frames`` frames, against Open3D's estimated trajectory: a reference, not the truth).
Reported: ATE RMSE (SE(3)-aligned) and seconds per frame (one pass after a two-frame warm-up),
per set, shift and mode.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import cv2
import numpy as np
from _report import emit, machine_info, summary_row
from bench_loop_closure import DEFAULT_DATA, SETS, load
from bench_odometry import half_frame

from algorithms.reconstruction.odometry import (
    CameraTrackingParams,
    DvoParams,
    DvoResiduals,
    Open3dMethod,
    Open3dOdometryParams,
    track_sequence,
)
from algorithms.trajectory_metrics import trajectory_errors
from algorithms.types import RGBDFrame

MODES = tuple(m.value for m in DvoResiduals if m is not DvoResiduals.INTENSITY) + \
    ("open3d_point_to_plane",)


def shifted(frame: RGBDFrame, shift: float, kind: str = "shift") -> RGBDFrame:
    """The frame with its colour misregistered against its depth.

    ``kind = "shift"``: every colour pixel moved by ``(shift, shift / 2)`` pixels. ``kind =
    "parallax"``: the colour seen from a camera ``shift`` centimetres to the side of the depth
    camera, as unregistered Kinect images are: each depth pixel takes the colour ``f b / Z``
    pixels away (about 6 px at 2 m for the Kinect's 2.5 cm; the median depth where none).
    """
    if shift == 0:
        return frame
    h, w = frame.depth_m.shape
    if kind == "shift":
        m = np.float32([[1, 0, shift], [0, 1, shift / 2]])
        rgb = cv2.warpAffine(frame.rgb, m, (w, h), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
    else:
        z = frame.depth_m.astype(np.float32)
        ok = z > 0
        z = np.where(ok, z, np.float32(np.median(z[ok]) if ok.any() else 1.0))
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        du = np.float32(frame.intrinsics.fx * shift / 100.0) / z
        rgb = cv2.remap(frame.rgb, u + du, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return RGBDFrame(frame.t_s, rgb, frame.depth_m, frame.intrinsics)


def _params(mode: str) -> tuple[CameraTrackingParams, bool]:
    base = CameraTrackingParams()
    if mode == "open3d_point_to_plane":
        return dataclasses.replace(base, engine="open3d", open3d=Open3dOdometryParams(
            method=Open3dMethod.TENSOR_POINT_TO_PLANE)), True
    return dataclasses.replace(base, dvo=DvoParams(residuals=mode)), False


def run(data: Path, sets: list[str], shifts: list[float], modes: list[str],
        frames: int | None, kind: str = "shift") -> dict:
    unit = "px" if kind == "shift" else "cm"
    out: dict = {"machine": machine_info(), "load_before": os.getloadavg()[0], "sets": {},
                 "misregistration": kind}
    rows = []
    for name in sets:
        fr, ref, what = load(name, data, frames)
        start = ref.interpolate(fr[0].t_s).matrix
        res_set: dict = {"frames": len(fr), "reference": what}
        for s in shifts:
            moved = [shifted(f, s, kind) for f in fr]
            per: dict = {}
            for mode in modes:
                params, half = _params(mode)
                inp = [half_frame(f) for f in moved] if half else moved
                track_sequence(inp[:2], params=params, world_from_camera0=start)  # warm-up
                t0 = time.perf_counter()
                res = track_sequence(inp, params=params, world_from_camera0=start)
                elapsed = time.perf_counter() - t0
                e = trajectory_errors(res.trajectory, ref)
                per[mode] = {"ate_rmse_mm": round(1000 * e.ate_rmse_m, 3),
                             "s_per_frame": round(elapsed / len(inp), 4),
                             "failures": len(res.failures)}
                print(f"{name} {kind} {s:g} {unit} {mode}: {per[mode]}", flush=True)
            res_set[f"{kind}_{s:g}{unit}"] = per
            if "intensity_depth" in per and "intensity_depth_plane" in per:
                a, b = per["intensity_depth"], per["intensity_depth_plane"]
                peer = per.get("open3d_point_to_plane")
                rows.append(summary_row(
                    f"DVO point-to-plane term, colour {kind} {s:g} {unit}",
                    ours="DVO intensity+depth+plane",
                    peer="Open3D tensor point-to-plane" if peer else None,
                    ours_s=b["s_per_frame"], peer_s=peer["s_per_frame"] if peer else None,
                    accuracy=(f"ATE {b['ate_rmse_mm']} mm with the plane term, "
                              f"{a['ate_rmse_mm']} mm without"
                              + (f", Open3D {peer['ate_rmse_mm']} mm" if peer else "")
                              + f" ({what})"),
                    input=f"{name}, {len(fr)} frames (s per frame)",
                    resolution="finest 320x240 (both)"))
        out["sets"][name] = res_set
    out["load_after"] = os.getloadavg()[0]
    out["summary"] = rows
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--sets", default="tum_fr1_desk_9f,icl_livingroom1",
                    help=f"comma-separated, of {', '.join(SETS)}")
    ap.add_argument("--kind", choices=("shift", "parallax"), default="parallax",
                    help="misregistration: a uniform shift in pixels, or the parallax of a "
                         "colour camera beside the depth camera, baseline in cm (default)")
    ap.add_argument("--shifts", default="0,2.5,5",
                    help="shifts (px) or baselines (cm), comma-separated (default 0,2.5,5)")
    ap.add_argument("--modes", default=",".join(MODES), help=f"of {', '.join(MODES)}")
    ap.add_argument("--frames", type=int, default=60, help="first N frames of each set")
    ap.add_argument("--out", help="write the results as JSON (atomically) to this file")
    args = ap.parse_args()
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    for m in modes:
        if m not in MODES:
            ap.error(f"--modes: {m!r} is not one of {', '.join(MODES)}")
    try:
        shifts = [float(x) for x in args.shifts.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--shifts: expected comma-separated numbers, got {args.shifts!r}")
    sets = [s.strip() for s in args.sets.split(",") if s.strip()]
    for name in sets:
        if name not in SETS:
            ap.error(f"--sets: {name!r} is not one of {', '.join(SETS)}")
    if args.frames < 2:
        ap.error("--frames: expected at least 2")
    emit(run(args.data, sets, shifts, modes, args.frames, args.kind), args.out)


if __name__ == "__main__":
    main()
