"""Evaluation of the pursuit algorithms on a flight: tracker scores and localization RMSE.

Shared by the pursuit scenarios, Experiment I, the parameter fit and ``testbed pursue``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import yaml

from algorithms.localization.joint_ekf import CameraMount, JointEkfParams, undistort_box
from algorithms.localization.replay import METHODS, LocalizationRun, replay, rmse
from algorithms.tracking.camshift import CamshiftParams, Phase, TrackResult
from algorithms.tracking.evaluation import experiment_iv_rates, otb_scores
from algorithms.tracking.peers import Tracker, TrackerName, make_tracker
from algorithms.tracking.staple import StapleParams
from algorithms.types import BoundingBox, CameraIntrinsics, NavdataSample
from scenarios import PARAMS_DIR
from scenarios.config import ConfigError, build, read_yaml_mapping
from sim.ardrone import ArDroneParams

__all__ = ["DEFAULT_EKF_PARAMS", "TrackedFlight", "load_ekf_params", "localization_metrics",
           "mount_for", "save_ekf_params", "tracker_metrics"]

#: The fitted parameters shipped with the testbed (``testbed run pursuit-ekf-fit`` makes them).
DEFAULT_EKF_PARAMS = PARAMS_DIR / "joint_ekf.yaml"

#: A target is "present" when at least this fraction of it is visible, "absent" below the other.
PRESENT_VISIBLE_FRACTION = 0.5
ABSENT_VISIBLE_FRACTION = 0.05


#: The two kinds of boxes the filters are fitted for.
BOX_SOURCES = ("sensor", "tracker")


def load_ekf_params(path: str | Path = "default", boxes: str = "sensor"
                    ) -> tuple[JointEkfParams, JointEkfParams]:
    """The joint filter's and the sensor-correction baseline's parameters from a YAML file.

    ``boxes`` says where the boxes come from: ``sensor`` (the box sensor of 3.3, white noise of
    Eq. 3.20: the keys ``joint`` and ``sensor_correction``, fitted as the dissertation did) or
    ``tracker`` (a visual tracker on rendered or real video: the keys ``joint_tracker`` and
    ``sensor_correction_tracker`` when the file has them, else the sensor's).
    """
    if boxes not in BOX_SOURCES:
        raise ConfigError(f"boxes: expected one of {BOX_SOURCES}, got {boxes!r}")
    p = DEFAULT_EKF_PARAMS if str(path) == "default" else Path(path)
    data = read_yaml_mapping(p, "EKF parameter")
    keys = {"joint", "sensor_correction"}
    optional = {"joint_tracker", "sensor_correction_tracker"}
    if not keys <= set(data) or not set(data) <= keys | optional:
        raise ConfigError(f"{p}: expected the keys 'joint' and 'sensor_correction' (and "
                          f"optionally 'joint_tracker', 'sensor_correction_tracker'), got "
                          f"{sorted(data)}")
    suffix = "_tracker" if boxes == "tracker" else ""
    jk = f"joint{suffix}" if f"joint{suffix}" in data else "joint"
    sk = f"sensor_correction{suffix}" if f"sensor_correction{suffix}" in data else \
        "sensor_correction"
    try:
        return build(JointEkfParams, data[jk], jk), build(JointEkfParams, data[sk], sk)
    except (ConfigError, ValueError) as exc:
        raise ConfigError(f"{p}: {exc}") from None


def save_ekf_params(path: str | Path, joint: JointEkfParams, sensor: JointEkfParams,
                    comment: str = "", tracker: tuple[JointEkfParams, JointEkfParams] | None = None
                    ) -> Path:
    """Write a parameter file that :func:`load_ekf_params` reads.

    ``tracker``: the pair for tracker boxes, written as ``joint_tracker`` and
    ``sensor_correction_tracker``.
    """
    from recordings.atomic import write_text_atomic

    def d(p: JointEkfParams) -> dict:
        out = {"box_noise_lambda": p.box_noise_lambda, "eta": float(p.eta),
               "rho": [float(r) for r in p.rho], "reset_sigma": float(p.reset_sigma)}
        default = JointEkfParams()
        for f in fields(JointEkfParams):  # our additions, where they are switched on
            if f.name not in out and getattr(p, f.name) != getattr(default, f.name):
                out[f.name] = getattr(p, f.name)
        return out

    head = "".join(f"# {line}\n" for line in comment.splitlines())
    data = {"joint": d(joint), "sensor_correction": d(sensor)}
    if tracker is not None:
        data.update(joint_tracker=d(tracker[0]), sensor_correction_tracker=d(tracker[1]))
    return write_text_atomic(path, head + yaml.safe_dump(data, sort_keys=False))


def mount_for(intrinsics: CameraIntrinsics,
              drone: ArDroneParams | None = None) -> CameraMount:
    """The front-camera mount of the AR.Drone for given intrinsics (pinhole part).

    ``drone``: the vehicle whose camera it is (its ``camera_pos_m`` and ``camera_pitch_rad``;
    None: the AR.Drone's defaults).
    """
    d = drone or ArDroneParams()
    return CameraMount.front(intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy,
                             d.camera_pos_m, intrinsics.width, intrinsics.height,
                             d.camera_pitch_rad)


@dataclass
class TrackedFlight:
    """Runs the tracker over frames as they come and keeps what the evaluation needs.

    ``name`` picks the tracker (:mod:`algorithms.tracking.peers`; the chapter's by default).
    Each frame's :class:`TrackResult` is the chapter tracker's own; another tracker's is built
    from its answer: phase ``tracking`` with a box, ``redetecting`` without, no distance and a
    NaN threshold.
    """

    params: CamshiftParams = field(default_factory=CamshiftParams)
    name: TrackerName = TrackerName.CAMSHIFT
    staple: StapleParams = field(default_factory=StapleParams)
    tracker: Tracker | None = None
    t_s: list[float] = field(default_factory=list)
    boxes: list[BoundingBox | None] = field(default_factory=list)
    results: list[TrackResult | None] = field(default_factory=list)

    def add(self, t_s: float, rgb: np.ndarray, init_box: BoundingBox | None) -> TrackResult | None:
        """Feed one frame; the first frame with an ``init_box`` initialises the tracker."""
        self.t_s.append(t_s)
        if self.tracker is None:
            if init_box is None:
                self.boxes.append(None)
                self.results.append(None)
                return None
            self.tracker = make_tracker(self.name, self.params, self.staple)
            self.tracker.init(rgb, init_box)
            self.boxes.append(init_box)
            self.results.append(None)
            return None
        t0 = time.perf_counter()
        u = self.tracker.update(rgb)
        ms = 1000 * (time.perf_counter() - t0)
        r = getattr(self.tracker, "last", None) or TrackResult(
            Phase.TRACKING if u.box is not None else Phase.REDETECTING, u.box, None,
            float("nan"), ms)
        self.boxes.append(r.box)
        self.results.append(r)
        return r

    def timing(self) -> dict[str, float | None]:
        """Median milliseconds per frame in tracking and in redetection."""
        tr = [r.elapsed_ms for r in self.results if r is not None and r.phase.value == "tracking"]
        rd = [r.elapsed_ms for r in self.results if r is not None and r.phase.value != "tracking"]
        return {"tracking_ms_median": float(np.median(tr)) if tr else None,
                "redetection_ms_median": float(np.median(rd)) if rd else None}


def tracker_metrics(flight: TrackedFlight, truth_boxes: Sequence[BoundingBox | None],
                    visible: Sequence[float]) -> dict:
    """Experiment IV rates, OTB scores and timing (the initial frame is excluded)."""
    start = next((i for i, r in enumerate(flight.boxes) if r is not None), 0) + 1
    pred = flight.boxes[start:]
    truth = list(truth_boxes)[start:]
    vis = np.asarray(visible, dtype=np.float64)[start:]
    present = vis >= PRESENT_VISIBLE_FRACTION
    absent = (vis < ABSENT_VISIBLE_FRACTION) | np.array([t is None for t in truth], dtype=bool)
    out: dict = {"experiment_iv": experiment_iv_rates(pred, truth, present, absent),
                 "otb": otb_scores(pred, truth), **flight.timing()}
    out["definitions"] = (f"present: visible fraction >= {PRESENT_VISIBLE_FRACTION}; absent: "
                          f"< {ABSENT_VISIBLE_FRACTION} or out of view; correct: IoU >= 0.5")
    return out


def localization(navdata: Sequence[NavdataSample], t_s: Sequence[float],
                 boxes: Sequence[BoundingBox | None], intrinsics: CameraIntrinsics,
                 joint: JointEkfParams, sensor: JointEkfParams,
                 drone: ArDroneParams | None = None) -> LocalizationRun:
    """Replay the three methods; boxes of a distorted camera are undistorted first."""
    pin = [None if b is None else undistort_box(b, intrinsics) for b in boxes]
    return replay(navdata, list(zip(t_s, pin)),
                  mount_for(intrinsics, drone), joint, sensor)


def localization_metrics(run: LocalizationRun, truth_robot: np.ndarray) -> dict:
    """RMSE of the target in the robot frame per method, and the joint filter's improvement."""
    started = np.zeros(len(run.t_s), dtype=bool)
    first = np.argmax(run.measured) if run.measured.any() else len(run.t_s)
    started[first:] = True
    out: dict = {"rmse_measured_frames_m": {}, "rmse_all_frames_m": {}, "resets": run.resets,
                 "measured_frames": int(run.measured.sum()), "frames": int(started.sum())}
    for m in METHODS:
        out["rmse_measured_frames_m"][m] = rmse(run.estimates[m], truth_robot, run.measured)
        if m != "no_filter":
            out["rmse_all_frames_m"][m] = rmse(run.estimates[m], truth_robot, started)
    r = out["rmse_measured_frames_m"]
    for base in ("sensor_correction", "no_filter"):
        if r[base] and math.isfinite(r[base]) and math.isfinite(r["joint"]):
            out[f"improvement_over_{base}_percent"] = 100.0 * (1 - r["joint"] / r[base])
    return out
