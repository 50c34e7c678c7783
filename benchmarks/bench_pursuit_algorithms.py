"""Speed of the pursuit algorithms at 640x480 (issue 4's bars).

Run: ``python benchmarks/bench_pursuit_algorithms.py [--seconds 20] [--repeats 3]
[--out FILE.json]``.

- Tracker: a ``pursuit-leave-fov`` flight is rendered (640x480, 20 fps, the target leaves the
  view every 8 s), then the tracker runs over its frames: one untimed warm-up pass, then
  ``--repeats`` passes; median ms per frame (the tracker's own clock) in the tracking and in the
  redetection phase over all timed passes (goal: <= 2 ms and <= 10 ms; dissertation 16 / 41 ms
  on a 2.26 GHz Core i3). On the same frames, whole passes of our tracker and of OpenCV's
  CamShift tutorial loop (``bench_trackers.TutorialCamshift``; no redetection) are timed with
  ``_report.median_times`` (passes interleaved), with the fraction of target-visible frames
  each tracks at IoU >= 0.5. Real sequences and OpenCV's trackers: ``bench_trackers.py``.
- Joint EKF: one predict (a navdata sample) + one update (a box) through a fresh filter, ``n``
  pairs per pass, one warm-up pass then ``--repeats`` passes (``_report.median_time``):
  the median over the timed passes' calls of each pair's time (the goal's figure: <= 100 us),
  and the median pass time per pair; for this testbed's numpy filter and for the filterpy-based
  update.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _report import (
    add_repeats,
    emit,
    machine,
    machine_info,
    median_time,
    median_times,
    summary_row,
)
from bench_trackers import TutorialCamshift

from algorithms.localization.filterpy_ekf import FilterpyJointEkf
from algorithms.localization.joint_ekf import CameraMount, JointEkf, JointEkfParams
from algorithms.tracking.camshift import CamshiftTracker
from algorithms.types import BoundingBox, NavdataSample
from scenarios.registry import resolve
from scenarios.runner import resolve_config
from scenarios.runners.pursuit import make_pursuer
from sim.flight import fly
from sim.pursuit_world import build_pursuit_world


def _correct(pred: list, truth: list) -> float:
    """Fraction of the frames with a truth box that the prediction overlaps at IoU >= 0.5."""
    pairs = [(p, t) for p, t in zip(pred, truth) if t is not None and t.area > 0]
    return float(np.mean([p is not None and p.iou(t) >= 0.5 for p, t in pairs])) \
        if pairs else float("nan")


def tracker_timing(seconds: float, repeats: int) -> dict:
    config, seed = resolve_config(resolve("pursuit-leave-fov"), [f"flight.duration_s={seconds}"])
    params = config.flight.world
    world_ss, pursuer_ss = np.random.SeedSequence(seed).spawn(2)
    world = build_pursuit_world(params, world_ss)
    frames = []
    fly(world, make_pursuer(config.flight, np.random.default_rng(pursuer_ss)), seconds,
        on_frame=lambda fr: frames.append((fr.rgb, fr.truth.box)))
    world.close()
    images = [rgb for rgb, _ in frames[1:]]
    truth = [box for _, box in frames[1:]]
    tracking, redetect = [], []
    for k in range(1 + repeats):                      # pass 0: warm-up, not recorded
        trk = CamshiftTracker(frames[0][0], frames[0][1])
        for rgb in images:
            r = trk.step(rgb)
            if k > 0:
                (tracking if r.phase.value == "tracking" else redetect).append(r.elapsed_ms)
    t = median_times({"ours": (lambda t: [t.step(rgb).box for rgb in images],
                               lambda: CamshiftTracker(frames[0][0], frames[0][1])),
                      "peer": (lambda t: [t.update(rgb).box for rgb in images],
                               lambda: _tutorial(frames[0][0], frames[0][1]))}, repeats)
    ours, peer = t["ours"], t["peer"]
    n = len(images)
    return {"frames": len(frames), "image": "640x480", "repeats": repeats, "warmup": 1,
            "tracking_ms_median": round(statistics.median(tracking), 3),
            "tracking_frames": len(tracking) // repeats,
            "redetection_ms_median": round(statistics.median(redetect), 3) if redetect else None,
            "redetection_frames": len(redetect) // repeats,
            "ours_pass_ms_per_frame": round(1000 * ours.median_s / n, 3),
            "opencv_camshift_pass_ms_per_frame": round(1000 * peer.median_s / n, 3),
            "ours_correct_fraction": round(_correct(ours.result, truth), 3),
            "opencv_camshift_correct_fraction": round(_correct(peer.result, truth), 3)}


def _tutorial(rgb: np.ndarray, box: BoundingBox) -> TutorialCamshift:
    t = TutorialCamshift()
    t.init(rgb, box)
    return t


def ekf_timing(cls: type, repeats: int, n: int = 2000) -> dict:
    mount = CameraMount.front(550.0, 550.0, 319.5, 239.5)
    inputs = [(k * 0.05, NavdataSample(k * 0.05, 0.01, 0.02, 0.001 * k, 1.3, 1.0, 0.0, 0.0),
               BoundingBox(290 + np.sin(k * 0.05), 120, 60, 240)) for k in range(1, n)]

    def fresh():
        ekf = cls(mount, JointEkfParams())
        ekf.navdata(NavdataSample(0.0, 0, 0, 0, 1.3, 0, 0, 0))
        ekf.box(0.0, BoundingBox(290, 120, 60, 240))
        return ekf

    per_call: list[list[float]] = []           # one list per pass; the first is the warm-up

    def run(ekf) -> None:
        times = []
        per_call.append(times)
        for t, sample, box in inputs:
            t0 = time.perf_counter()
            ekf.navdata(sample)
            ekf.box(t, box)
            times.append(time.perf_counter() - t0)

    t = median_time(run, repeats, setup=fresh)
    calls = [x for times in per_call[1:] for x in times]
    return {"predict_update_us_median": round(1e6 * statistics.median(calls), 2),
            "predict_update_us_mean_pass_median": round(1e6 * t.median_s / len(inputs), 2),
            "pairs_per_pass": len(inputs), "repeats": repeats, "warmup": 1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0)
    add_repeats(ap, 3)
    ap.add_argument("--out")
    args = ap.parse_args()
    res: dict = {"machine": machine(), "machine_info": machine_info(),
                 "tracker": tracker_timing(args.seconds, args.repeats),
                 "joint_ekf_numpy": ekf_timing(JointEkf, args.repeats),
                 "joint_ekf_filterpy_update": ekf_timing(FilterpyJointEkf, args.repeats)}
    tr = res["tracker"]
    res["summary"] = [
        summary_row("CAMSHIFT tracker (rendered flight)", ours="CamshiftTracker",
                    peer="OpenCV CamShift (tutorial loop)",
                    ours_s=tr["ours_pass_ms_per_frame"] / 1000,
                    peer_s=tr["opencv_camshift_pass_ms_per_frame"] / 1000,
                    accuracy=(f"IoU>=0.5 on {tr['ours_correct_fraction']:.2f} vs "
                              f"{tr['opencv_camshift_correct_fraction']:.2f} of visible frames"),
                    input=f"pursuit-leave-fov {args.seconds:g} s, {tr['frames']} frames "
                          "(s per frame)", resolution="640x480",
                    note="ours suspends and redetects; the tutorial loop does not"),
        summary_row("joint EKF predict + update", ours="JointEkf (numpy)",
                    peer="filterpy ExtendedKalmanFilter update",
                    ours_s=res["joint_ekf_numpy"]["predict_update_us_median"] / 1e6,
                    peer_s=res["joint_ekf_filterpy_update"]["predict_update_us_median"] / 1e6,
                    input="synthetic navdata + box stream (s per predict+update)",
                    note="same predict; the peer's update is filterpy's")]
    emit(res, args.out)


if __name__ == "__main__":
    main()
