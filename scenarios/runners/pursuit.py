"""``pursuit-*`` scenarios: fly the AR.Drone after a walking person and record the flight.

Source: :mod:`sim.pursuit_world` in rendered mode (front camera) or box-sensor mode (the
dissertation's own simulation, 3.3). The run writes the flight as a recording (video, navdata
CSV, MAVLink log, truth CSV), reads it back through :mod:`recordings`, and reports what the
world did: how long the target was in view, hidden, out of view; the follower's distance; the
navdata's errors against truth and the drift of dead reckoning (Eq. 3.4).
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from algorithms.checks import NON_NEGATIVE_INT, validated
from algorithms.control.pursuit import CommandLimits, PursuitControllerParams
from algorithms.tracking.camshift import CamshiftParams
from algorithms.tracking.peers import TrackerName
from algorithms.tracking.staple import StapleParams
from algorithms.types import navdata_array
from recordings.mavlink import DEFAULT_START_UNIX_S, read_mavlink_navdata
from recordings.navdata_csv import read_navdata_csv
from recordings.pursuit_truth import read_pursuit_truth
from recordings.video import VideoReader
from scenarios.config import ConfigError
from scenarios.runner import RunContext, RunOutcome, save_figure
from sim.human import PathKind
from sim.pursuers import FollowerParams, HoverOnly, ScriptedFollower
from sim.pursuit_world import PursuitWorldParams

__all__ = ["FlightConfig", "PursuerKind", "PursuitConfig", "PursuitMode", "dead_reckoning",
           "make_pursuer", "run"]


class PursuitMode(enum.StrEnum):
    """How the target is observed."""

    RENDERED = "rendered"  # rendered front camera, the CAMSHIFT tracker on its frames
    BOX = "box"            # the box sensor without rendering (3.3)


class PursuerKind(enum.StrEnum):
    """Who flies the drone."""

    SCRIPTED = "scripted"  # :class:`sim.pursuers.ScriptedFollower`, a human-like operator
    HOVER = "hover"        # :class:`sim.pursuers.HoverOnly`
    #: :class:`scenarios.evaluation.closed_loop.PerceptionPursuer`: tracker -> joint EKF ->
    #: :class:`algorithms.control.pursuit.PursuitController`, from camera and navdata only
    CLOSED_LOOP = "closed_loop"
    #: :class:`scenarios.evaluation.closed_loop.LearnedPursuer`: the same boxes and navdata
    #: flown by a learned policy (``flight.policy``; the PPO baseline of ``testbed rl train``)
    LEARNED = "learned"


@dataclass(frozen=True, kw_only=True)
class FlightConfig:
    """One simulated pursuit flight: the world, who flies the drone and for how long.

    The simulator's own parameter classes, so every default lives there.

    Attributes
    ----------
    duration_s : float
    world : sim.pursuit_world.PursuitWorldParams
        Scene, the target's path (``world.path``), occluders, bystanders, the drone
        (``world.drone``: a mapping of :class:`sim.ardrone.ArDroneParams`, or the SDK's
        ``indoor`` / ``outdoor`` limits by name), the front camera (``world.camera``: ``sim``,
        the dissertation's 640x480 f 550 20 fps camera, ``ardrone2``, the distorted 640x360
        18.2 fps AR.Drone 2 camera, or a mapping), navdata noise (``world.navdata``) and the
        box sensor (``world.box``, lambda of Eq. 3.20).
    pursuer : PursuerKind
    follower : sim.pursuers.FollowerParams
        The scripted operator (used when ``pursuer`` is ``scripted``).
    controller : algorithms.control.pursuit.PursuitControllerParams
        The closed-loop controller (``pursuer: closed_loop``); its command limits are always
        the drone's (``world.drone``), as the SDK settings of the vehicle it flies.
    latency_s : float
        Closed loop: from a camera frame to its command reaching the firmware (the AR.Drone's
        video and command link; 0.1 s).
    policy : str
        ``pursuer: learned``: the policy file (``testbed rl train``'s ``policy.npz``), or
        ``default``, the PPO policy shipped in ``scenarios/params/pursuit_ppo_box.npz``.
    """

    duration_s: float = 30.0
    world: PursuitWorldParams = field(default_factory=PursuitWorldParams)
    pursuer: PursuerKind = PursuerKind.SCRIPTED
    follower: FollowerParams = field(default_factory=FollowerParams)
    controller: PursuitControllerParams = field(default_factory=PursuitControllerParams)
    latency_s: float = 0.1
    policy: str = "default"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ConfigError(f"duration_s: expected a positive number of seconds, got "
                              f"{self.duration_s}")
        if not (math.isfinite(self.latency_s) and self.latency_s >= 0):
            raise ConfigError(f"latency_s: expected a number of seconds >= 0, got "
                              f"{self.latency_s}")

    def with_odometry_noise(self, level: float) -> FlightConfig:
        """The same flight with ``world.navdata.odometry_noise_level = level``."""
        navdata = replace(self.world.navdata, odometry_noise_level=level)
        return replace(self, world=replace(self.world, navdata=navdata))


@dataclass(frozen=True, kw_only=True)
@validated(sample_frames=NON_NEGATIVE_INT)
class PursuitConfig:
    """Configuration of the ``pursuit`` runner.

    Attributes
    ----------
    mode : PursuitMode
        Rendered front camera, or the box sensor without rendering (3.3).
    flight : FlightConfig
    record : bool
        Write the flight as a recording and read it back.
    sample_frames : int
        Frames drawn with their truth box in ``frames.png``.
    evaluate : bool
        Run the algorithms: the tracker on the rendered frames (initialised from the
        truth box of the first frame where the target is fully visible, as a user would draw
        it), and the joint EKF and both baselines on its boxes (box mode: on the sensor's).
    tracker_name : TrackerName
        The tracker (:mod:`algorithms.tracking.peers`): the chapter's CAMSHIFT tracker by
        default, ``staple`` (ours) or one of OpenCV's.
    tracker : CamshiftParams
        The chapter tracker's parameters (3.2.2).
    staple : StapleParams
        Our correlation-filter tracker's parameters (``tracker_name: staple``).
    ekf_params : str
        Parameter file of the filters; ``default`` is the fitted file shipped in
        ``scenarios/params/joint_ekf.yaml``.
    path_mix : list of PathKind
        When not empty, the seed picks the person's walk: ``path_mix[seed % len(path_mix)]``
        replaces ``flight.world.path.kind`` (the closed-loop scenarios' mixed default).
    reference : bool
        Closed loop: also fly the scripted truth follower in the same world (box mode, no
        rendering) as the upper reference, scored the same way.
    """

    mode: PursuitMode = PursuitMode.RENDERED
    flight: FlightConfig = field(default_factory=FlightConfig)
    record: bool = True
    sample_frames: int = 4
    evaluate: bool = True
    tracker_name: TrackerName = TrackerName.CAMSHIFT
    tracker: CamshiftParams = field(default_factory=CamshiftParams)
    staple: StapleParams = field(default_factory=StapleParams)
    ekf_params: str = "default"
    path_mix: tuple[PathKind, ...] = ()
    reference: bool = False


#: Pursuers flown from the camera (or box sensor) and navdata by the runner itself.
CLOSED_LOOP_KINDS = (PursuerKind.CLOSED_LOOP, PursuerKind.LEARNED)


def make_pursuer(flight: FlightConfig, rng: np.random.Generator) -> ScriptedFollower | HoverOnly:
    """The flight's scripted or hover pursuer (the closed loop is built by :func:`run`)."""
    if flight.pursuer is PursuerKind.HOVER:
        return HoverOnly()
    if flight.pursuer in CLOSED_LOOP_KINDS:
        raise ConfigError(f"pursuer {flight.pursuer}: flown by the pursuit runner (tracker, "
                          "filter and controller or policy), not by make_pursuer")
    drone = flight.world.drone
    return ScriptedFollower(flight.follower, drone, rng, drone.control_hz)


def dead_reckoning(samples: list) -> np.ndarray:
    """Drone positions (x, y) integrated from navdata by Eq. 3.4 (start at the origin)."""
    a = navdata_array(samples)
    t, yaw, vx, vy = a[:, 0], a[:, 3], a[:, 5], a[:, 6]
    dt = np.diff(t, prepend=t[0])
    dx = (vx * np.cos(yaw) - vy * np.sin(yaw)) * dt
    dy = (vx * np.sin(yaw) + vy * np.cos(yaw)) * dt
    return np.stack([np.cumsum(dx), np.cumsum(dy)], axis=1)


def run(config: PursuitConfig, ctx: RunContext) -> RunOutcome:
    """Fly, record, read back and report."""
    from sim.flight import fly
    from sim.flight_recording import FlightRecorder
    from sim.pursuit_world import build_pursuit_world

    flight = _with_path_mix(config, ctx.seed)
    params = flight.world
    world_ss, pursuer_ss = ctx.seeds.spawn(2)
    ref_ss = np.random.SeedSequence(world_ss.entropy, spawn_key=world_ss.spawn_key)
    t0 = time.perf_counter()
    world = build_pursuit_world(params, world_ss, render=config.mode is PursuitMode.RENDERED)
    recorder = FlightRecorder(ctx.out_dir / "recording", params.camera) if config.record \
        else None
    n_frames = round(flight.duration_s * params.camera.fps)
    picks = set(np.linspace(0, n_frames - 1, max(1, config.sample_frames)).astype(int).tolist())
    samples: list = []
    from scenarios.evaluation.pursuit import TrackedFlight

    tracked = TrackedFlight(config.tracker, config.tracker_name, config.staple)
    closed = flight.pursuer in CLOSED_LOOP_KINDS
    rendered = config.mode is PursuitMode.RENDERED
    do_track = (config.evaluate or closed) and rendered
    pursuer = _closed_loop_pursuer(config, flight, tracked if rendered else None) if closed \
        else make_pursuer(flight, np.random.default_rng(pursuer_ss))

    def on_frame(fr: object) -> None:
        if recorder:
            recorder.add_frame(fr)  # type: ignore[arg-type]
        box = None
        t = fr.truth  # type: ignore[attr-defined]
        init = t.box if (t.box is not None and t.visible_fraction >= 0.9) else None
        if closed:
            box = pursuer.on_frame(fr.t_s, fr.rgb, init, fr.sensor_box)  # type: ignore
        elif do_track:
            r = tracked.add(fr.t_s, fr.rgb, init)  # type: ignore[attr-defined]
            box = r.box if r is not None else (init if tracked.tracker is not None else None)
        if fr.index in picks and fr.rgb is not None:  # type: ignore[attr-defined]
            samples.append((fr, box))

    def on_navdata(sample: object) -> None:
        if recorder:
            recorder.add_navdata(sample)  # type: ignore[arg-type]
        if closed:
            pursuer.on_navdata(sample)  # type: ignore[union-attr]

    chase = None
    try:
        log = fly(world, pursuer, flight.duration_s, on_navdata=on_navdata, on_frame=on_frame,
                  progress=ctx.progress)
        ctx.timings["flight_s"] = time.perf_counter() - t0
        if config.mode is PursuitMode.RENDERED:
            chase = world.chase_view()
    finally:
        world.close()
    metrics = _world_metrics(config, params, world, log)
    if closed:
        t3 = time.perf_counter()
        metrics["closed_loop"] = _closed_loop_metrics(config, flight, log, pursuer, tracked,
                                                      ref_ss)
        ctx.timings["closed_loop_s"] = time.perf_counter() - t3
    loc_run = None
    if config.evaluate:
        t2 = time.perf_counter()
        loc_run = _evaluate(config, params, log, tracked if do_track else None, metrics, ctx)
        ctx.timings["evaluation_s"] = time.perf_counter() - t2
    if recorder:
        t1 = time.perf_counter()
        recorder.close()
        metrics["recording"] = _read_back(ctx.out_dir / "recording", log, config)
        ctx.timings["recording_s"] = time.perf_counter() - t1
    plots = [_plot_trajectory(ctx, log, world), _plot_visibility(ctx, log)]
    if loc_run is not None:
        plots.append(_plot_robot_frame(ctx, log, loc_run))
    if closed and log.frames:
        plots.append(_plot_closed_loop(ctx, log, pursuer, flight))
    if samples:
        plots.append(_plot_frames(ctx, samples, chase))
    hidden = metrics["target"]
    report = "\n".join([
        "## Flight", "",
        f"- {params.scene}, path `{params.path.kind}` at {params.path.speed_mps} m/s, "
        f"{flight.duration_s:g} s, {config.mode} mode, camera `{params.camera.name}`, "
        f"pursuer `{flight.pursuer}`.",
        f"- Target in view {100 * hidden['in_view_fraction']:.1f} % of frames, hidden behind "
        f"something {100 * hidden['occluded_fraction']:.1f} %, longest gap without a visible "
        f"target {hidden['longest_gap_s']:.2f} s.",
        f"- Crashed: {log.crashed_at_s is not None}.",
    ])
    if "closed_loop" in metrics:
        report += "\n\n" + _closed_loop_report(metrics["closed_loop"], flight)
    if "skipped" in metrics.get("localization", {}):
        report += f"\n\n## Localization\n\nNot computed: {metrics['localization']['skipped']}."
    elif "localization" in metrics:
        lm = metrics["localization"]["rmse_measured_frames_m"]
        report += "\n\n## Localization (target in the robot frame)\n\n" + "\n".join(
            f"- {m}: RMSE {v:.3f} m" for m, v in lm.items())
    if "tracker" in metrics:
        e = metrics["tracker"]["experiment_iv"]
        report += ("\n\n## Tracker (Experiment IV)\n\n"
                   f"- {100 * e['correct_fraction']:.1f} % of {e['present_frames']} target-present "
                   f"frames tracked correctly (IoU >= 0.5); false boxes on "
                   f"{100 * e['false_box_fraction']:.1f} % of {e['absent_frames']} target-absent "
                   "frames (dissertation: 95.6 % and 4.4 %).\n"
                   f"- {metrics['tracker']['definitions']}.")
    passed = None
    if "recording" in metrics:
        passed = bool(metrics["recording"]["consistent"]) and log.crashed_at_s is None
    return RunOutcome(metrics, report, plots, passed)


def _with_path_mix(config: PursuitConfig, seed: int) -> FlightConfig:
    """The flight with the seed's walk when ``path_mix`` is set."""
    flight = config.flight
    if not config.path_mix:
        return flight
    kind = PathKind(config.path_mix[seed % len(config.path_mix)])
    world = flight.world
    return replace(flight, world=replace(world, path=replace(world.path, kind=kind)))


def _closed_loop_pursuer(config: PursuitConfig, flight: FlightConfig,
                         tracked: object) -> object:
    from scenarios.evaluation.closed_loop import (
        LearnedPursuer,
        PerceptionPursuer,
        resolve_policy,
    )
    from scenarios.evaluation.pursuit import load_ekf_params

    if flight.pursuer is PursuerKind.LEARNED:
        cam = flight.world.camera
        return LearnedPursuer(resolve_policy(flight.policy), cam.width, cam.height,
                              tracked, flight.latency_s,  # type: ignore[arg-type]
                              flight.controller.hold_after_s)
    drone = flight.world.drone
    limits = CommandLimits(euler_angle_max_rad=drone.euler_angle_max_rad,
                           control_vz_max_mps=drone.control_vz_max_mps,
                           control_yaw_rad_s=drone.control_yaw_rad_s)
    boxes = "tracker" if config.mode is PursuitMode.RENDERED else "sensor"
    joint, _ = load_ekf_params(config.ekf_params, boxes)
    return PerceptionPursuer(replace(flight.controller, limits=limits),
                             flight.world.camera.intrinsics, joint,
                             tracked,  # type: ignore[arg-type]
                             flight.latency_s, drone)


def _closed_loop_metrics(config: PursuitConfig, flight: FlightConfig, log: object,
                         pursuer: object, tracked: object,
                         ref_ss: np.random.SeedSequence) -> dict:
    """The closed-loop scores, and the scripted truth follower's in the same world."""
    from scenarios.evaluation.closed_loop import closed_loop_metrics
    from sim.flight import fly
    from sim.pursuit_world import build_pursuit_world

    fps = flight.world.camera.fps
    desired = flight.controller.desired_distance_m
    frames = log.frames  # type: ignore[attr-defined]
    boxes = (tracked.boxes if config.mode is PursuitMode.RENDERED  # type: ignore[attr-defined]
             else [f.sensor_box for f in frames])
    out = closed_loop_metrics(frames, desired, fps, log.crashed_at_s is not None,  # type: ignore
                              pursuer.frames, boxes)  # type: ignore[attr-defined]
    if flight.pursuer is PursuerKind.LEARNED:
        meta = pursuer.policy.metadata  # type: ignore[attr-defined]
        out["policy"] = {"file": flight.policy, "algorithm": meta.get("algorithm"),
                         "timesteps": meta.get("timesteps"),
                         "train_wall_s": meta.get("train_wall_s"),
                         "machine": meta.get("machine"),
                         "hyperparameters": meta.get("hyperparameters")}
    if config.reference:
        world = build_pursuit_world(flight.world, ref_ss, render=False)
        try:
            follower = replace(flight.follower, distance_m=desired)
            ref = fly(world, ScriptedFollower(follower, flight.world.drone,
                                              np.random.default_rng(0),
                                              flight.world.drone.control_hz), flight.duration_s)
        finally:
            world.close()
        out["reference_scripted"] = closed_loop_metrics(ref.frames, desired, fps,
                                                        ref.crashed_at_s is not None)
    return out


def _plot_closed_loop(ctx: RunContext, log: object, pursuer: object, flight: FlightConfig
                      ) -> str:
    """Distance to the person, the controller's phase and its commands over the flight."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from algorithms.control.pursuit import ControlPhase

    frames = log.frames  # type: ignore[attr-defined]
    controls = pursuer.frames[:len(frames)]  # type: ignore[attr-defined]
    t = np.array([f.t_s for f in frames])
    rel = np.array([f.truth.target_drone_m for f in frames])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    a1.plot(t, np.linalg.norm(rel[:, :2], axis=1), color="C2", label="distance (truth)")
    est = np.array([c.estimate_robot_m if c.estimate_robot_m else (np.nan,) * 3
                    for c in controls])
    a1.plot(t[:len(est)], np.linalg.norm(est[:, :2], axis=1), color="C3", lw=1,
            label="distance (joint EKF)")
    a1.axhline(flight.controller.desired_distance_m, color="k", ls=":", label="desired")
    colours = {ControlPhase.HOLD: "C1", ControlPhase.SEARCH: "C3", ControlPhase.REACQUIRE: "C0"}
    for c0, c1 in zip(controls, controls[1:]):
        if c0.phase in colours:
            a1.axvspan(c0.t_s, c1.t_s, color=colours[c0.phase], alpha=0.15, lw=0)
    a1.set_ylabel("m")
    a1.legend(fontsize=8)
    a1.set_title("closed loop: shaded hold (orange), search (red), reacquire (blue)",
                 fontsize=9)
    cmd = np.array([c.command for c in controls]).reshape(-1, 4)
    for k, name in enumerate(("roll", "pitch", "yaw rate", "vz")):
        a2.plot(t[:len(cmd)], cmd[:, k], lw=1, label=name)
    a2.set_ylabel("command (normalised)")
    a2.set_xlabel("t [s]")
    a2.legend(fontsize=8, ncol=4)
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "closed_loop.png")


def _closed_loop_report(m: dict, flight: FlightConfig) -> str:
    pol = m.get("policy")
    who = [] if pol is None else [
        f"- Flown by the learned policy `{pol['file']}`: {pol['algorithm']}, "
        f"{pol['timesteps']} training steps in {pol['train_wall_s']} s on {pol['machine']}; "
        f"hyperparameters {pol['hyperparameters']}. Lost and recovery below count frames "
        "without a box for longer than the controller's hold_after_s."]
    lines = ["## Closed loop (camera and navdata only)", "", *who,
             f"- Person in view {100 * m['in_view_fraction']:.1f} % of {m['frames']} frames, "
             f"tracked (IoU >= 0.5) {100 * m.get('tracked_fraction', float('nan')):.1f} % of "
             f"the frames where it is present; crashed: {m['crashed']}.",
             f"- Distance {m['distance_mean_m']:.2f} m on average (desired "
             f"{flight.controller.desired_distance_m:g} m), error RMS "
             f"{m['distance_error_rms_m']:.2f} m; lost {m['lost_events']} times, recovered "
             f"{m['recovered_events']}" + (f" after {m['recovery_time_mean_s']:.2f} s on average"
                                           if m["recovery_time_mean_s"] is not None else "")
             + ".",
             f"- {m['definitions']}."]
    ref = m.get("reference_scripted")
    if ref:
        lines.append(f"- Scripted truth follower in the same world (upper reference): in view "
                     f"{100 * ref['in_view_fraction']:.1f} %, distance error RMS "
                     f"{ref['distance_error_rms_m']:.2f} m, crashed: {ref['crashed']}.")
    return "\n".join(lines)


def _evaluate(config: PursuitConfig, params: PursuitWorldParams, log: object, tracked: object,
              metrics: dict, ctx: RunContext) -> object:
    """Tracker scores (rendered mode) and localization RMSE; writes ``track.csv``."""
    from scenarios.evaluation.pursuit import (
        load_ekf_params,
        localization,
        localization_metrics,
        tracker_metrics,
    )

    frames = log.frames  # type: ignore[attr-defined]
    truth_boxes = [f.truth.box for f in frames]
    vis = [f.truth.visible_fraction for f in frames]
    if tracked is not None:
        boxes = tracked.boxes  # type: ignore[attr-defined]
        metrics["tracker"] = tracker_metrics(tracked, truth_boxes, vis)  # type: ignore[arg-type]
        # wall times stay out of metrics.json (it must be identical for equal seeds)
        for key in ("tracking_ms_median", "redetection_ms_median"):
            value = metrics["tracker"].pop(key)
            if value is not None:
                ctx.timings[f"tracker_{key}"] = value
        _write_track_csv(ctx.out_dir / "track.csv", frames, tracked)
    else:
        boxes = [f.sensor_box for f in frames]
    if params.camera_gimbal:
        metrics["localization"] = {"skipped": "the camera is gimballed (world.camera_gimbal); "
                                   "chapter 3's filters model a camera fixed to the body"}
        return None
    joint, sensor = load_ekf_params(config.ekf_params, "tracker" if tracked is not None
                                    else "sensor")
    run = localization(log.navdata, [f.t_s for f in frames], boxes,  # type: ignore[attr-defined]
                       params.camera.intrinsics, joint, sensor,
                       params.drone)
    truth = np.array([f.truth.target_drone_m for f in frames]) if frames else np.zeros((0, 3))
    metrics["localization"] = localization_metrics(run, truth)
    return run


def _write_track_csv(path: object, frames: list, tracked: object) -> None:
    import csv

    from recordings.atomic import atomic_path

    with atomic_path(path) as tmp:  # type: ignore[arg-type]
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["frame", "t_s", "phase", "x", "y", "w", "h", "distance", "threshold",
                        "truth_x", "truth_y", "truth_w", "truth_h", "visible_fraction"])
            for fr, box, r in zip(frames, tracked.boxes, tracked.results):  # type: ignore
                b = ["", "", "", ""] if box is None else [f"{v:.1f}" for v in
                                                          (box.x, box.y, box.w, box.h)]
                tb = fr.truth.box
                t = ["", "", "", ""] if tb is None else [f"{v:.1f}" for v in
                                                         (tb.x, tb.y, tb.w, tb.h)]
                w.writerow([fr.index, f"{fr.t_s:.4f}", r.phase.value if r else "init", *b,
                            "" if r is None or r.distance is None else f"{r.distance:.4f}",
                            "" if r is None else f"{r.threshold:.4f}", *t,
                            f"{fr.truth.visible_fraction:.3f}"])


def _plot_robot_frame(ctx: RunContext, log: object, run: object) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = log.frames  # type: ignore[attr-defined]
    truth = np.array([f.truth.target_drone_m for f in frames]).reshape(-1, 3)
    t = run.t_s  # type: ignore[attr-defined]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    styles = {"joint": ("C3", "-", "joint EKF"), "sensor_correction": ("C0", "--",
                                                                      "sensor correction"),
              "no_filter": ("k", ":", "no filter")}
    for k, (ax, name) in enumerate(zip(axes, ("x forward", "y left", "z up"))):
        ax.plot(t, truth[:, k], color="C2", lw=2, label="truth")
        for m, (c, ls, lab) in styles.items():
            ax.plot(t, run.estimates[m][:, k], color=c, ls=ls, lw=1, label=lab)  # type: ignore
        ax.set_ylabel(f"{name} [m]")
    axes[0].legend(fontsize=8, ncol=4)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Target in the robot frame (as Fig. 3.9)")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "robot_frame.png")


def _world_metrics(config: PursuitConfig, params: PursuitWorldParams, world: object,
                   log: object) -> dict:
    frames = log.frames  # type: ignore[attr-defined]
    tr = [f.truth for f in frames]
    n = len(tr)
    in_view = np.array([t.in_view for t in tr])
    vis = np.array([t.visible_fraction for t in tr])
    seen = vis >= 0.5
    gap, longest = 0, 0
    for s in seen:
        gap = 0 if s else gap + 1
        longest = max(longest, gap)
    dt = 1.0 / params.camera.fps
    rel = np.array([t.target_drone_m for t in tr]) if n else np.zeros((0, 3))
    dist = np.linalg.norm(rel[:, :2], axis=1) if n else np.zeros(0)
    bearing = np.degrees(np.arctan2(rel[:, 1], rel[:, 0])) if n else np.zeros(0)
    nav = log.navdata  # type: ignore[attr-defined]
    out = {
        "frames": n, "duration_s": n * dt,
        "crashed": log.crashed_at_s is not None,  # type: ignore[attr-defined]
        "target": {
            "in_view_fraction": float(in_view.mean()) if n else 0.0,
            "visible_fraction_mean": float(vis.mean()) if n else 0.0,
            "occluded_fraction": float(np.mean(in_view & (vis < 0.5))) if n else 0.0,
            "out_of_view_fraction": float(np.mean(~in_view)) if n else 0.0,
            "longest_gap_s": longest * dt,
            "present_frames": int(np.sum(seen)), "absent_frames": int(np.sum(~seen)),
        },
        "follower": {
            "distance_mean_m": float(dist.mean()) if n else None,
            "distance_min_m": float(dist.min()) if n else None,
            "bearing_rms_deg": float(np.sqrt(np.mean(bearing ** 2))) if n else None,
        },
        "navdata": {"samples": len(nav)},
    }
    if len(nav) > 1:
        t_nav = np.array([s.t_s for s in nav])
        out["navdata"]["rate_hz"] = float((len(nav) - 1) / (t_nav[-1] - t_nav[0]))
        if n:
            # dead-reckoned displacement from navdata vs the true displacement over the flight
            p = dead_reckoning(nav)
            true_start = tr[0].world_from_drone.translation[:2]
            true_end = tr[-1].world_from_drone.translation[:2]
            k0 = int(np.searchsorted(t_nav, tr[0].t_s))
            k1 = int(np.searchsorted(t_nav, tr[-1].t_s)) - 1
            est = p[k1] - p[k0]  # navdata yaw is the world yaw (plus its drift)
            true = true_end - true_start
            out["navdata"]["dead_reckoning_error_m"] = float(np.linalg.norm(est - true))
            out["navdata"]["path_length_m"] = float(np.sum(np.linalg.norm(
                np.diff(np.array([t.world_from_drone.translation[:2] for t in tr]), axis=0),
                axis=1)))
    if config.mode is PursuitMode.BOX:
        boxes = [f.sensor_box for f in frames]
        out["box_sensor"] = {"detections": int(sum(b is not None for b in boxes)),
                             "detection_fraction": float(np.mean([b is not None for b in boxes]))
                             if n else 0.0}
    return out


def _read_back(folder: object, log: object, config: PursuitConfig) -> dict:
    nav = log.navdata  # type: ignore[attr-defined]
    out: dict = {}
    a = navdata_array(nav)
    csv_back = navdata_array(read_navdata_csv(folder / "navdata.csv").samples)  # type: ignore
    out["navdata_csv_max_error"] = float(np.max(np.abs(csv_back - a))) if a.size else 0.0
    mav = read_mavlink_navdata(folder / "flight.tlog",  # type: ignore[operator]
                               t0_unix_s=DEFAULT_START_UNIX_S)
    m = navdata_array(mav.samples)
    d = np.abs(m - a)
    d[:, 3] = np.abs((m[:, 3] - a[:, 3] + np.pi) % (2 * np.pi) - np.pi)
    out["mavlink_samples"] = len(mav.samples)
    out["mavlink_max_error"] = float(np.max(d)) if d.size else 0.0
    truth = read_pursuit_truth(folder / "truth.csv")  # type: ignore[operator]
    frames = log.frames  # type: ignore[attr-defined]
    out["truth_rows"] = len(truth)
    out["truth_max_position_error_m"] = float(max(
        (np.max(np.abs(r.target_drone_m - f.truth.target_drone_m)) for r, f in
         zip(truth, frames)), default=0.0))
    if config.mode is PursuitMode.RENDERED:
        video = VideoReader(folder / "video.mp4")  # type: ignore[operator]
        stamps = [f.t_s for f in video]
        out["video_frames"] = len(stamps)
        out["video_timestamp_max_error_s"] = float(max(
            (abs(s - f.t_s) for s, f in zip(stamps, frames)), default=0.0))
    out["consistent"] = bool(
        out["navdata_csv_max_error"] < 1e-5 and out["mavlink_max_error"] < 1e-4
        and len(mav.samples) == len(nav) and len(truth) == len(frames)
        and out["truth_max_position_error_m"] < 1e-5
        and (config.mode is not PursuitMode.RENDERED or (out["video_frames"] == len(frames)
                                           and out["video_timestamp_max_error_s"] < 1e-5)))
    return out


def _plot_trajectory(ctx: RunContext, log: object, world: object) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = [f.truth for f in log.frames]  # type: ignore[attr-defined]
    fig, ax = plt.subplots(figsize=(7, 5))
    if tr:
        d = np.array([t.world_from_drone.translation for t in tr])
        g = np.array([t.target_world_m for t in tr])
        ax.plot(g[:, 0], g[:, 1], "-", color="C3", label="target (truth)")
        ax.plot(d[:, 0], d[:, 1], "-", color="C0", label="drone (truth)")
        ax.plot(d[0, 0], d[0, 1], "o", color="C0")
        ax.plot(g[0, 0], g[0, 1], "o", color="C3")
    m = world.scene.model  # type: ignore[attr-defined]
    occ = world.scene.geom_ids_with_label(["occluder"])  # type: ignore[attr-defined]
    if len(occ):
        ax.plot(m.geom_pos[occ, 0], m.geom_pos[occ, 1], "s", color="C2", label="occluders")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    ax.set_title("Top view (world frame)")
    return save_figure(fig, ctx.out_dir / "trajectory.png")


def _plot_visibility(ctx: RunContext, log: object) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = [f.truth for f in log.frames]  # type: ignore[attr-defined]
    t = np.array([x.t_s for x in tr])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True)
    a1.plot(t, [x.visible_fraction for x in tr], label="visible fraction")
    a1.plot(t, [float(x.in_view) for x in tr], "--", label="centre in view")
    a1.set_ylim(-0.05, 1.05)
    a1.legend(fontsize=8)
    rel = np.array([x.target_drone_m for x in tr]) if tr else np.zeros((0, 3))
    if len(rel):
        a2.plot(t, rel[:, 0], label="x forward")
        a2.plot(t, rel[:, 1], label="y left")
        a2.plot(t, rel[:, 2], label="z up")
    a2.set_ylabel("target in robot frame [m]")
    a2.set_xlabel("t [s]")
    a2.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "visibility.png")


def _plot_frames(ctx: RunContext, samples: list, chase: object) -> str:
    import cv2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(samples) + (chase is not None)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False)
    for ax, (fr, tracked_box) in zip(axes.ravel(), samples):
        img = fr.rgb.copy()
        for b, colour in ((fr.truth.box, (255, 255, 0)), (tracked_box, (255, 0, 255))):
            if b is not None:
                x0, y0, x1, y1 = (int(round(v)) for v in b.xyxy)
                cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), colour, 2)
        ax.imshow(img)
        ax.set_title(f"t = {fr.t_s:.2f} s, visible {fr.truth.visible_fraction:.2f} "
                     "(yellow truth, magenta tracker)", fontsize=8)
    if chase is not None:
        axes.ravel()[len(samples)].imshow(chase)
        axes.ravel()[len(samples)].set_title("chase view (end of flight)", fontsize=8)
    for ax in axes.ravel():
        ax.axis("off")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "frames.png")

