"""Closed-loop pursuit: the drone flown through the testbed's own perception, and its scores.

:class:`PerceptionPursuer` flies from what a real AR.Drone would have: the rendered front camera
(the tracker's box; in box mode the box sensor's) and navdata. Per camera frame it runs the
tracker, feeds the box to the joint EKF of 3.2.3 (navdata predicts it at 200 Hz in between),
and asks :class:`algorithms.control.pursuit.PursuitController` for a command, which reaches the
firmware after ``latency_s`` (video and command link). It ignores the truth :func:`sim.flight.fly`
hands every pursuer; only the tracker's initial box comes from the truth, as a user draws it.
:class:`LearnedPursuer` flies the same boxes and navdata with a learned policy instead
(:class:`algorithms.control.learned.MlpPolicy`, the PPO baseline of ``testbed rl train``).

:func:`closed_loop_metrics` scores a flight: ``in_view_fraction`` (the person's centre in the
image), ``tracked_fraction`` (tracker box IoU >= 0.5 on frames where the person is present),
distance error to the desired distance, lost events and recovery times, ``crashed``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from algorithms.control.learned import MlpPolicy, policy_input
from algorithms.control.pursuit import (
    ControlPhase,
    PursuitController,
    PursuitControllerParams,
    TargetEstimate,
)
from algorithms.localization.imm import make_joint_filter
from algorithms.localization.joint_ekf import JointEkfParams, undistort_box
from algorithms.types import BoundingBox, CameraIntrinsics, NavdataSample
from scenarios import PARAMS_DIR
from scenarios.evaluation.pursuit import PRESENT_VISIBLE_FRACTION, TrackedFlight, mount_for
from sim.ardrone import ArDroneCommand, ArDroneParams
from sim.pursuit_env import box_observation, navdata_observation

__all__ = ["DEFAULT_POLICY", "FrameControl", "LearnedPursuer", "PerceptionPursuer",
           "closed_loop_metrics", "resolve_policy"]

#: The PPO policy shipped with the testbed (``testbed rl train``; its training in the file).
DEFAULT_POLICY = PARAMS_DIR / "pursuit_ppo_box.npz"

#: Lost phases of the controller (an event starts when one is entered from pursuit).
LOST_PHASES = (ControlPhase.HOLD, ControlPhase.SEARCH)


@dataclass(frozen=True)
class FrameControl:
    """What the pursuer did at one camera frame."""

    t_s: float
    phase: ControlPhase
    measured: bool
    command: tuple[float, float, float, float]
    estimate_robot_m: tuple[float, float, float] | None


def resolve_policy(name: str) -> MlpPolicy:
    """``default`` (:data:`DEFAULT_POLICY`) or a policy file's path, loaded."""
    return MlpPolicy.load(DEFAULT_POLICY if name == "default" else name)


class _FramePursuer:
    """What both closed-loop pursuers share: the box of a frame and the delayed command."""

    tracked: TrackedFlight | None
    latency_s: float

    def _init_queue(self) -> None:
        self._queue: deque[tuple[float, ArDroneCommand]] = deque()
        self._current = ArDroneCommand()
        self._nav: NavdataSample | None = None

    def command(self, t_s: float, *_truth: object) -> ArDroneCommand:
        """The command reaching the firmware at ``t_s`` (the truth arguments are ignored)."""
        while self._queue and self._queue[0][0] <= t_s + 1e-9:
            self._current = self._queue.popleft()[1]
        return self._current

    def _frame_box(self, t_s: float, rgb: np.ndarray | None, init_box: BoundingBox | None,
                   sensor_box: BoundingBox | None) -> BoundingBox | None:
        if self.tracked is None:
            return sensor_box
        if rgb is None:
            raise ValueError(f"{type(self).__name__}: rendered mode needs the frame's image")
        self.tracked.add(t_s, rgb, init_box)
        return self.tracked.boxes[-1]

    def _send(self, t_s: float, cmd: ArDroneCommand) -> None:
        self._queue.append((t_s + self.latency_s, cmd))


@dataclass
class PerceptionPursuer(_FramePursuer):
    """Tracker -> joint EKF -> controller; a pursuer for :func:`sim.flight.fly`.

    Attributes
    ----------
    controller : PursuitControllerParams
    intrinsics : CameraIntrinsics
        Of the delivered image (distorted boxes are undistorted before the filter).
    ekf : JointEkfParams
    tracked : TrackedFlight or None
        The tracker over the rendered frames; None in box mode (the sensor's box is used).
    latency_s : float
        From a frame to its command reaching the firmware.
    drone : ArDroneParams
        The vehicle, for its camera's mount.
    """

    controller: PursuitControllerParams
    intrinsics: CameraIntrinsics
    ekf: JointEkfParams
    tracked: TrackedFlight | None = None
    latency_s: float = 0.1
    drone: ArDroneParams = field(default_factory=ArDroneParams)
    frames: list[FrameControl] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.filter = make_joint_filter(mount_for(self.intrinsics, self.drone),
                                        self.ekf)
        self.control = PursuitController(self.controller)
        self._init_queue()

    # -- the pursuer protocol of sim.flight.fly ------------------------------------------------
    def on_navdata(self, sample: NavdataSample) -> None:
        """A navdata sample: predicts the filter."""
        self.filter.navdata(sample)
        self._nav = sample

    def on_frame(self, t_s: float, rgb: np.ndarray | None, init_box: BoundingBox | None,
                 sensor_box: BoundingBox | None = None) -> BoundingBox | None:
        """A camera frame; returns the box the pursuer used (None: none)."""
        box = self._frame_box(t_s, rgb, init_box, sensor_box)
        pin = None if box is None else undistort_box(box, self.intrinsics)
        self.filter.box(t_s, pin)
        bearing = None
        if pin is not None:
            k = self.intrinsics
            bearing = -math.atan2(pin.center[0] - k.cx, k.fx)  # image x right = robot y right
        est = TargetEstimate.from_arrays(self.filter.target_in_robot(),
                                         self.filter.target_velocity_in_robot(), bearing)
        out = self.control.step(t_s, est, self._nav, measured=pin is not None)
        cmd = ArDroneCommand(*out.command)
        if out.phase is not ControlPhase.WAIT:  # waiting hovers; otherwise no hover switch
            cmd = cmd.flown()
        self._send(t_s, cmd)
        e = None if est is None else tuple(float(v) for v in est.position_robot_m)
        self.frames.append(FrameControl(t_s, out.phase, pin is not None, out.command,
                                        e))  # type: ignore[arg-type]
        return box


@dataclass
class LearnedPursuer(_FramePursuer):
    """Box and navdata -> a learned policy; a pursuer for :func:`sim.flight.fly`.

    The policy sees what :class:`sim.pursuit_env.PolicyObservation` gave it in training (the
    box as a fraction of the image, navdata, its previous command); its command reaches the
    firmware after ``latency_s``, as the perception pursuer's. For the closed-loop metrics a
    frame's phase is ``wait`` before the first box, ``search`` once the box has been missing for
    ``lost_after_s`` (the controller's ``hold_after_s``), else ``pursue``: the policy has no
    phases of its own.

    Attributes
    ----------
    policy : MlpPolicy
    width, height : int
        Of the delivered image.
    tracked : TrackedFlight or None
        The tracker over the rendered frames; None in box mode (the sensor's box is used).
    latency_s : float
    lost_after_s : float
    """

    policy: MlpPolicy
    width: int
    height: int
    tracked: TrackedFlight | None = None
    latency_s: float = 0.1
    lost_after_s: float = 0.5
    frames: list[FrameControl] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._init_queue()
        self._last = np.zeros(4)
        self._last_box_t: float | None = None

    def on_navdata(self, sample: NavdataSample) -> None:
        """A navdata sample (the latest one is the policy's)."""
        self._nav = sample

    def on_frame(self, t_s: float, rgb: np.ndarray | None, init_box: BoundingBox | None,
                 sensor_box: BoundingBox | None = None) -> BoundingBox | None:
        """A camera frame; returns the box the policy saw (None: none)."""
        box = self._frame_box(t_s, rgb, init_box, sensor_box)
        nav = np.zeros(7, np.float32) if self._nav is None else navdata_observation(self._nav)
        obs = policy_input(box_observation(box, self.width, self.height), nav, self._last)
        action = self.policy(obs)
        self._last = action
        self._send(t_s, ArDroneCommand.from_array(action))  # as the environment does
        if box is not None:
            self._last_box_t = t_s
        if self._last_box_t is None:
            phase = ControlPhase.WAIT
        elif box is None and t_s - self._last_box_t >= self.lost_after_s - 1e-9:
            phase = ControlPhase.SEARCH
        else:
            phase = ControlPhase.PURSUE
        self.frames.append(FrameControl(t_s, phase, box is not None,
                                        tuple(float(v) for v in action),  # type: ignore
                                        None))
        return box


def _episodes(flags: Sequence[bool]) -> list[tuple[int, int | None]]:
    """``(start, end)`` index ranges where ``flags`` holds (end None: still at the last)."""
    out: list[tuple[int, int | None]] = []
    start = None
    for i, f in enumerate(flags):
        if f and start is None:
            start = i
        elif not f and start is not None:
            out.append((start, i))
            start = None
    if start is not None:
        out.append((start, None))
    return out


def closed_loop_metrics(frames: Sequence[object], desired_distance_m: float, fps: float,
                        crashed: bool, controls: Sequence[FrameControl] | None = None,
                        tracker_boxes: Sequence[BoundingBox | None] | None = None) -> dict:
    """Scores of one flight (``frames``: :class:`sim.pursuit_world.PursuitFrame` with truth).

    ``controls`` and ``tracker_boxes`` are the perception pursuer's; without them (the scripted
    truth follower) only the truth-based figures are given.
    """
    tr = [f.truth for f in frames]  # type: ignore[attr-defined]
    n = len(tr)
    out: dict = {"frames": n, "crashed": bool(crashed)}
    if n == 0:
        return out
    in_view = np.array([t.in_view for t in tr])
    vis = np.array([t.visible_fraction for t in tr])
    rel = np.array([t.target_drone_m for t in tr])
    dist = np.linalg.norm(rel[:, :2], axis=1)
    err = dist - desired_distance_m
    out.update({
        "in_view_fraction": float(in_view.mean()),
        "visible_fraction_mean": float(vis.mean()),
        "distance_mean_m": float(dist.mean()), "distance_min_m": float(dist.min()),
        "distance_error_mean_abs_m": float(np.mean(np.abs(err))),
        "distance_error_rms_m": float(np.sqrt(np.mean(err ** 2))),
        "bearing_rms_deg": float(np.degrees(np.sqrt(np.mean(np.arctan2(rel[:, 1],
                                                                          rel[:, 0]) ** 2)))),
        "out_of_view_events": len([e for e in _episodes(~in_view) if e[0] > 0]),
    })
    if tracker_boxes is not None:
        start = next((i for i, b in enumerate(tracker_boxes) if b is not None), n)
        present = (vis >= PRESENT_VISIBLE_FRACTION)
        present[:start + 1] = False
        hits = [present[i] and tracker_boxes[i] is not None and tr[i].box is not None
                and tracker_boxes[i].iou(tr[i].box) >= 0.5 for i in range(n)]
        out["tracked_fraction"] = float(np.sum(hits) / max(1, int(present.sum())))
        out["present_frames"] = int(present.sum())
    if controls is not None:
        phases = [c.phase for c in controls]
        lost = [p in LOST_PHASES for p in phases]
        events = _episodes(lost)
        recovered = [(e - s) / fps for s, e in events if e is not None]
        out["lost_events"] = len(events)
        out["recovered_events"] = len(recovered)
        out["recovery_time_mean_s"] = float(np.mean(recovered)) if recovered else None
        out["recovery_time_max_s"] = float(np.max(recovered)) if recovered else None
        out["lost_at_end"] = bool(events and events[-1][1] is None)
        out["phase_fractions"] = {p.value: float(np.mean([q is p for q in phases]))
                                  for p in ControlPhase}
        out["definitions"] = (
            "in view: the person's centre projects into the image, in front of the camera; "
            f"tracked: tracker box IoU >= 0.5 on frames with visible fraction >= "
            f"{PRESENT_VISIBLE_FRACTION} after the initial box; lost event: the controller "
            "enters hold or search (no box for longer than hold_after_s); recovery: back to "
            "pursuit")
    if not math.isfinite(out["distance_error_rms_m"]):
        out["distance_error_rms_m"] = None
    return out
