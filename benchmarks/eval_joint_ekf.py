"""The joint EKF's additions on every rendered pursuit scenario and on Experiment I.

Run: ``python benchmarks/eval_joint_ekf.py [--scenarios a,b] [--seeds 200,201]
[--exp1-seeds 5] [--workers 2] [--cache DIR] [--out FILE.json]``.

1. **Rendered flights**: each rendered ``pursuit-*`` scenario of the library is flown (scripted
   follower, 640x480 front camera) on each of ``--seeds`` (evaluation seeds: never used to fit
   or tune anything; the fit used 1001-1004, the tracker 1 and 3), the chapter's tracker runs
   on the frames, and the tracker's boxes, navdata and truth are kept (``--cache``: flights
   are read back from it instead of flown again).
2. **Experiment I**: box-sensor flights (``pursuit-experiment-1``'s flight) at odometry noise
   0, 15, 30, 60 and 100 % on ``--exp1-seeds`` seeds (1, 2, ...: that scenario's own seeds).
3. Every flight is replayed with the three estimators of 3.2.3 and with the joint filter's
   variants: ``chapter`` (the box-sensor fit, additions off), ``+gate`` (Mahalanobis gating),
   ``+sanity`` (border-cut and partial-view boxes), ``+decay`` (velocity decay while
   unmeasured), ``+imm`` (walking/standing IMM), ``all`` (gate, sanity, decay), and on the
   rendered flights the shipped tracker-box filter (``joint_tracker``) beside sensor
   correction with its own tracker-box fit. RMSE of the target in the robot frame on the
   frames with a box, and (rendered) on all frames after the first box.
"""

from __future__ import annotations

import argparse
import pickle
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
from _report import emit, machine, machine_info

from algorithms.localization.joint_ekf import JointEkfParams
from algorithms.localization.replay import replay, rmse
from scenarios.evaluation.pursuit import load_ekf_params, mount_for

RENDERED = ("pursuit-demo", "pursuit-indoor-room", "pursuit-indoor-corridor",
            "pursuit-outdoor-park", "pursuit-occlusion", "pursuit-straight", "pursuit-zigzag",
            "pursuit-leave-fov")
EXP1_LEVELS = (0.0, 0.15, 0.3, 0.6, 1.0)


def variants(joint: JointEkfParams) -> dict[str, JointEkfParams]:
    """The joint filter's variants: the box-sensor fit with each addition as shipped for tracker
    boxes (``scenarios/params/joint_ekf.yaml``, ``joint_tracker``), alone and together."""
    tracker, _ = load_ekf_params("default", "tracker")
    gate = dict(gate_probability=tracker.gate_probability,
                gate_max_rejections=tracker.gate_max_rejections)
    sanity = dict(box_sanity=True)
    decay = dict(velocity_decay_s=tracker.velocity_decay_s)
    return {"chapter": joint, "+gate": replace(joint, **gate),
            "+sanity": replace(joint, **sanity), "+decay": replace(joint, **decay),
            "+imm": replace(joint, imm=True, imm_switch_per_s=0.2),
            "all": replace(joint, **gate, **sanity, **decay)}


def fly_rendered(name: str, seed: int) -> dict:
    """One rendered flight of a library scenario with the chapter's tracker on its frames."""
    from scenarios.evaluation.pursuit import TrackedFlight
    from scenarios.registry import resolve
    from scenarios.runner import resolve_config
    from scenarios.runners.pursuit import make_pursuer
    from sim.flight import fly
    from sim.pursuit_world import build_pursuit_world

    config, _ = resolve_config(resolve(name), [])
    params = config.flight.world
    world_ss, pursuer_ss = np.random.SeedSequence(seed).spawn(2)
    world = build_pursuit_world(params, world_ss, render=True)
    tracked = TrackedFlight(config.tracker, config.tracker_name, config.staple)

    def on_frame(fr: object) -> None:
        t = fr.truth  # type: ignore[attr-defined]
        init = t.box if (t.box is not None and t.visible_fraction >= 0.9) else None
        tracked.add(fr.t_s, fr.rgb, init)  # type: ignore[attr-defined]

    try:
        log = fly(world, make_pursuer(config.flight, np.random.default_rng(pursuer_ss)),
                  config.flight.duration_s, on_frame=on_frame)
    finally:
        world.close()
    return {"navdata": log.navdata, "frames": list(zip([f.t_s for f in log.frames],
                                                       tracked.boxes)),
            "truth": np.array([f.truth.target_drone_m for f in log.frames]).reshape(-1, 3),
            "intrinsics": params.camera.intrinsics, "drone": params.drone}


def fly_exp1(level: float, seed: int) -> dict:
    from scenarios.registry import resolve
    from scenarios.runner import resolve_config
    from scenarios.runners.pursuit_experiments import simulate_box_flight

    config, _ = resolve_config(resolve("pursuit-experiment-1"), [])
    return simulate_box_flight(config.flight.with_odometry_noise(level), seed)


def _cached(cache: Path | None, key: str, fn: object, *args: object) -> dict:
    if cache is not None:
        path = cache / f"{key}.pkl"
        if path.is_file():
            with path.open("rb") as fh:
                return pickle.load(fh)
    out = fn(*args)  # type: ignore[operator]
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        with tmp.open("wb") as fh:
            pickle.dump(out, fh)
        tmp.replace(path)
    return out


def _job(args: tuple) -> tuple[str, dict]:
    kind, key, cache, a, b = args
    fn = fly_rendered if kind == "rendered" else fly_exp1
    return key, _cached(cache, key, fn, a, b)


def score(flight: dict, joints: dict[str, JointEkfParams], sensor: JointEkfParams,
          sensor_tracker: JointEkfParams | None = None) -> dict:
    """RMSE of each joint variant, and (with the ``chapter`` variant) of both baselines;
    ``sensor_tracker`` adds sensor correction with its tracker-box parameters."""
    mount = mount_for(flight["intrinsics"], flight.get("drone"))  # (older caches: none)
    truth = flight["truth"]
    out: dict = {}
    if sensor_tracker is not None:
        run = replay(flight["navdata"], flight["frames"], mount, sensor_tracker, sensor_tracker,
                     ("sensor_correction",))
        out["sensor_correction_tracker"] = {
            "measured": rmse(run.estimates["sensor_correction"], truth, run.measured)}
    for name, joint in joints.items():
        methods = ("joint", "sensor_correction", "no_filter") if name == "chapter" \
            else ("joint",)
        run = replay(flight["navdata"], flight["frames"], mount, joint, sensor, methods)
        started = np.zeros(len(run.t_s), dtype=bool)
        if run.measured.any():
            started[int(np.argmax(run.measured)):] = True
        for m in methods:
            label = name if m == "joint" else m
            out[label] = {"measured": rmse(run.estimates[m], truth, run.measured),
                          "all": rmse(run.estimates[m], truth, started)
                          if m != "no_filter" else None}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenarios", default=",".join(RENDERED))
    ap.add_argument("--seeds", default="200,201")
    ap.add_argument("--exp1-seeds", type=int, default=5)
    ap.add_argument("--exp1-start", type=int, default=1, help="first Experiment I seed")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", default=None, help="folder for flown flights (reused)")
    ap.add_argument("--out")
    args = ap.parse_args()
    names = [n for n in args.scenarios.split(",") if n]
    bad = sorted(set(names) - set(RENDERED))
    if bad:
        ap.error(f"--scenarios: unknown {bad}; expected some of {list(RENDERED)}")
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        ap.error(f"--seeds: expected integers separated by commas, got {args.seeds!r}")
    cache = Path(args.cache) if args.cache else None
    jobs = [("rendered", f"{n}-seed{s}", cache, n, s) for n in names for s in seeds]
    exp1_seeds = list(range(args.exp1_start, args.exp1_start + args.exp1_seeds))
    jobs += [("exp1", f"exp1-{lv:.2f}-seed{s}", cache, lv, s) for lv in EXP1_LEVELS
             for s in exp1_seeds]
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        flights = dict(pool.map(_job, jobs))
    joint, sensor = load_ekf_params("default")
    tracker_joint, tracker_sensor = load_ekf_params("default", "tracker")
    joints = variants(joint)
    rendered_joints = {**joints, "shipped (joint_tracker)": tracker_joint}
    rows = {key: (score(f, rendered_joints, sensor, tracker_sensor) if not key.startswith("exp1")
                  else score(f, joints, sensor)) for key, f in flights.items()}
    table: dict = {}
    for n in names:
        table[n] = {}
        for label in [*rendered_joints, "sensor_correction", "sensor_correction_tracker",
                      "no_filter"]:
            vals = [rows[f"{n}-seed{s}"][label]["measured"] for s in seeds]
            table[n][label] = float(np.nanmean(vals))
    exp1: dict = {}
    for lv in EXP1_LEVELS:
        exp1[f"{lv:.2f}"] = {}
        for label in [*joints, "sensor_correction", "no_filter"]:
            vals = [rows[f"exp1-{lv:.2f}-seed{s}"][label]["measured"] for s in exp1_seeds]
            exp1[f"{lv:.2f}"][label] = float(np.mean(vals))
    res = {"machine": machine(), "machine_info": machine_info(), "seeds": seeds,
           "exp1_seeds": exp1_seeds,
           "definitions": "RMSE [m] of the target in the robot frame over the frames with a box, "
                          "mean over seeds; chapter = the box-sensor fit without additions; "
                          "shipped = joint_tracker of scenarios/params/joint_ekf.yaml (tracker "
                          "boxes); sensor_correction_tracker = the baseline's tracker-box fit",
           "rendered_rmse_m": table, "experiment1_rmse_m": exp1, "per_flight": rows}
    emit(res, args.out)


if __name__ == "__main__":
    main()
