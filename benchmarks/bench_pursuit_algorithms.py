"""Speed of the pursuit algorithms at 640x480 (issue 4's bars).

Run: ``python benchmarks/bench_pursuit_algorithms.py [--seconds 20] [--out FILE.json]``.

- Tracker: a ``pursuit-leave-fov`` flight is rendered (640x480, 20 fps, the target leaves the
  view every 8 s), then the tracker runs over its frames; median ms per frame in the tracking
  and in the redetection phase (goal: <= 2 ms and <= 10 ms; dissertation 16 / 41 ms on a
  2.26 GHz Core i3).
- Joint EKF: one predict (a navdata sample) + one update (a box), median microseconds, for this
  testbed's numpy filter and for the filterpy-based update (goal: <= 100 us).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from _report import emit, machine  # noqa: E402  (benchmarks/ helper)

from algorithms.localization.filterpy_ekf import FilterpyJointEkf
from algorithms.localization.joint_ekf import CameraMount, JointEkf, JointEkfParams
from algorithms.tracking.camshift import CamshiftTracker
from algorithms.types import BoundingBox, NavdataSample
from scenarios.pursuit import make_pursuer, world_params
from scenarios.registry import resolve
from scenarios.runner import resolve_config
from sim.flight import fly
from sim.pursuit_world import build_pursuit_world


def tracker_timing(seconds: float) -> dict:
    config, seed = resolve_config(resolve("pursuit-leave-fov"), [f"duration_s={seconds}"])
    params = world_params(config)
    world_ss, pursuer_ss = np.random.SeedSequence(seed).spawn(2)
    world = build_pursuit_world(params, world_ss)
    frames = []
    fly(world, make_pursuer(config, params, np.random.default_rng(pursuer_ss)), seconds,
        on_frame=lambda fr: frames.append((fr.rgb, fr.truth.box)))
    world.close()
    trk = CamshiftTracker(frames[0][0], frames[0][1])
    tracking, redetect = [], []
    for rgb, _ in frames[1:]:
        r = trk.step(rgb)
        (tracking if r.phase.value == "tracking" else redetect).append(r.elapsed_ms)
    return {"frames": len(frames), "image": "640x480",
            "tracking_ms_median": round(statistics.median(tracking), 3),
            "tracking_frames": len(tracking),
            "redetection_ms_median": round(statistics.median(redetect), 3) if redetect else None,
            "redetection_frames": len(redetect)}


def ekf_timing(cls: type, n: int = 2000) -> dict:
    mount = CameraMount.front(550.0, 550.0, 319.5, 239.5)
    ekf = cls(mount, JointEkfParams())
    ekf.navdata(NavdataSample(0.0, 0, 0, 0, 1.3, 0, 0, 0))
    ekf.box(0.0, BoundingBox(290, 120, 60, 240))
    times = []
    inputs = [(k * 0.05, NavdataSample(k * 0.05, 0.01, 0.02, 0.001 * k, 1.3, 1.0, 0.0, 0.0),
               BoundingBox(290 + np.sin(k * 0.05), 120, 60, 240)) for k in range(1, n)]
    for t, sample, box in inputs:
        t0 = time.perf_counter()
        ekf.navdata(sample)
        ekf.box(t, box)
        times.append(time.perf_counter() - t0)
    return {"predict_update_us_median": round(1e6 * statistics.median(times), 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--out")
    args = ap.parse_args()
    res = {"machine": machine(),
           "tracker": tracker_timing(args.seconds),
           "joint_ekf_numpy": ekf_timing(JointEkf),
           "joint_ekf_filterpy_update": ekf_timing(FilterpyJointEkf)}
    emit(res, args.out)


if __name__ == "__main__":
    main()
