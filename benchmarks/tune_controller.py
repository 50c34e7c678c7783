"""Tune the pursuit controller's gains on the closed-loop training seeds.

Run: ``python benchmarks/tune_controller.py [--seeds 0,1,2,3,4] [--workers 2]
[--candidates NAME,...] [--out FILE.json]``.

Each candidate (a set of ``flight.controller.*`` overrides) flies the three closed-loop
scenarios (``pursuit-closed-loop-park``, ``-room``, ``-corridor``) on each training seed; with
the scenarios' ``path_mix`` seeds 0-4 fly the five path kinds once per scene (straight,
zigzag, random, stop_and_go, loop). Flights are not recorded and have no reference flight.
Score: crashes first (fewer is better), then the mean fraction of frames with the person in
view, then the RMS distance error. The shipped defaults of
:class:`algorithms.control.pursuit.PursuitControllerParams` are this script's winner; the
evaluation seeds (100-109, the sweep ``pursuit-closed-loop``) are never flown here.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from _report import emit, machine, machine_info

SCENES = ("park", "room", "corridor")

#: name -> overrides of flight.controller
CANDIDATES: dict[str, dict[str, float]] = {
    "defaults": {},
    "yaw1.0": {"yaw_gain_per_s": 1.0},
    "yaw2.5": {"yaw_gain_per_s": 2.5},
    "dist0.4": {"distance_gain_per_s": 0.4},
    "dist0.9": {"distance_gain_per_s": 0.9},
    "height0.4": {"height_gain_per_s": 0.4},
    "lookahead1.7": {"lookahead_s": 1.7},
    "min_dist2.8": {"min_distance_m": 2.8},
}


def fly(args: tuple[str, int, tuple[tuple[str, float], ...]]) -> dict:
    from scenarios.registry import resolve
    from scenarios.runner import run_scenario

    scene, seed, overrides = args
    sets = ["record=false", "reference=false", "sample_frames=0", "evaluate=false",
            *(f"flight.controller.{k}={v}" for k, v in overrides)]
    with tempfile.TemporaryDirectory() as tmp:
        folder, _ = run_scenario(resolve(f"pursuit-closed-loop-{scene}"), seed=seed,
                                 overrides=sets, out_dir=Path(tmp) / "run")
        m = json.loads((folder / "metrics.json").read_text())["closed_loop"]
    return {"scene": scene, "seed": seed, "in_view": m["in_view_fraction"],
            "crashed": m["crashed"], "distance_error_rms_m": m["distance_error_rms_m"],
            "lost_events": m["lost_events"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--candidates", default=",".join(CANDIDATES))
    ap.add_argument("--out")
    args = ap.parse_args()
    names = [c for c in args.candidates.split(",") if c]
    bad = sorted(set(names) - set(CANDIDATES))
    if bad:
        ap.error(f"--candidates: unknown {bad}; expected some of {list(CANDIDATES)}")
    seeds = [int(s) for s in args.seeds.split(",") if s]
    if set(seeds) & set(range(100, 110)):
        ap.error("--seeds: 100-109 are the evaluation seeds; tune on others")
    jobs = [(n, (sc, s, tuple(CANDIDATES[n].items()))) for n in names for sc in SCENES
            for s in seeds]
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        runs = list(pool.map(fly, [j for _, j in jobs]))
    table = {}
    for n in names:
        rs = [r for (name, _), r in zip(jobs, runs) if name == n]
        errs = [r["distance_error_rms_m"] for r in rs if r["distance_error_rms_m"] is not None]
        table[n] = {"overrides": CANDIDATES[n], "crashes": sum(r["crashed"] for r in rs),
                    "in_view_mean": float(np.mean([r["in_view"] for r in rs])),
                    "in_view_min": float(np.min([r["in_view"] for r in rs])),
                    "flights_below_95": sum(r["in_view"] < 0.95 for r in rs),
                    "distance_error_rms_mean_m": float(np.mean(errs)) if errs else None,
                    "runs": rs}
    ranked = sorted(table, key=lambda n: (table[n]["crashes"], -table[n]["in_view_mean"],
                                          table[n]["distance_error_rms_mean_m"] or 0.0))
    emit({"machine": machine(), "machine_info": machine_info(), "training_seeds": seeds,
          "ranking": ranked, "candidates": table}, args.out)


if __name__ == "__main__":
    main()
