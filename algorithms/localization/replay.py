"""Run the joint filter and both baselines over a recorded or simulated flight, in time order."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from algorithms.localization.imm import make_joint_filter
from algorithms.localization.joint_ekf import (
    CameraMount,
    JointEkfParams,
    TargetEkf,
    no_filter_estimate,
)
from algorithms.types import BoundingBox, NavdataSample

__all__ = ["METHODS", "LocalizationRun", "replay", "rmse"]

#: The three methods of the chapter's comparison.
METHODS = ("joint", "sensor_correction", "no_filter")


@dataclass(frozen=True)
class LocalizationRun:
    """Per-frame estimates of the target in the robot frame, NaN where a method has none.

    Attributes
    ----------
    t_s : (N,) frame times
    estimates : dict of method -> (N, 3) ndarray
    measured : (N,) bool
        Whether the frame had a box.
    resets : dict of method -> int
    """

    t_s: NDArray[np.float64]
    estimates: dict[str, NDArray[np.float64]]
    measured: NDArray[np.bool_]
    resets: dict[str, int]


def replay(navdata: Sequence[NavdataSample], frames: Sequence[tuple[float, BoundingBox | None]],
           mount: CameraMount, params: JointEkfParams | None = None,
           sensor_params: JointEkfParams | None = None,
           methods: Sequence[str] = METHODS) -> LocalizationRun:
    """Fuse navdata (any rate) and per-frame boxes in time order with the three methods.

    Navdata stamped at or before a frame is applied before that frame's box. ``sensor_params``
    (default: ``params``) are the baseline-2 filter's own fitted values; ``methods`` selects
    which methods run (the others stay NaN).
    """
    params = params or JointEkfParams()
    sensor_params = sensor_params or params
    joint, target = make_joint_filter(mount, params), TargetEkf(mount, sensor_params)
    use = set(methods)
    n = len(frames)
    est = {m: np.full((n, 3), np.nan) for m in METHODS}
    measured = np.zeros(n, dtype=bool)
    k = 0
    for i, (t, box) in enumerate(frames):
        while k < len(navdata) and navdata[k].t_s <= t + 1e-9:
            if "joint" in use:
                joint.navdata(navdata[k])
            k += 1
        if "joint" in use:
            est["joint"][i] = joint.box(t, box).target_robot_m
        if "sensor_correction" in use:
            est["sensor_correction"][i] = target.box(t, box).target_robot_m
        if box is not None:
            measured[i] = True
            if "no_filter" in use:
                est["no_filter"][i] = no_filter_estimate(box, mount, params)
    times = np.array([t for t, _ in frames], dtype=np.float64)
    return LocalizationRun(times, est, measured, {"joint": joint.resets,
                                                  "sensor_correction": target.resets,
                                                  "no_filter": 0})


def rmse(estimate: NDArray[np.float64], truth: NDArray[np.float64],
         mask: NDArray[np.bool_] | None = None) -> float:
    """Root mean square Euclidean error over rows where ``mask`` holds and both are finite."""
    ok = np.all(np.isfinite(estimate), axis=1) & np.all(np.isfinite(truth), axis=1)
    if mask is not None:
        ok &= mask
    if not ok.any():
        return float("nan")
    d = estimate[ok] - truth[ok]
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))
