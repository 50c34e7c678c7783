"""Choose the joint EKF's additions on training flights (the tuning behind joint_ekf.yaml).

Run: ``python benchmarks/tune_joint_ekf.py --cache DIR [--seeds 300,301] [--exp1-start 1001]
[--exp1-seeds 4] [--out FILE.json]``.

Flies (or reads from ``--cache``, as ``eval_joint_ekf.py`` writes it) the training flights:
every rendered ``pursuit-*`` scenario on ``--seeds`` and Experiment I's flight on the joint EKF
fit's own seeds 1001-1004, and scores candidate settings of the additions one at a time and in
combination. The score of a setting is the mean over the rendered scenarios of its RMSE
divided by the better baseline's (sensor correction or no filter: below 1 is best of three),
with Experiment I's mean RMSE at each noise level beside it (it must not grow). The
evaluation seeds (200-202 of ``eval_joint_ekf.py``) are never read here.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from _report import emit, machine, machine_info
from eval_joint_ekf import EXP1_LEVELS, RENDERED, _job, score

from scenarios.evaluation.pursuit import load_ekf_params


def candidates(joint: object) -> dict:
    """Settings tried: each addition alone at a few values, then combinations."""
    c: dict = {"chapter": joint}
    for p in (0.999, 0.9999, 0.99999):
        for n in (3, 10):
            c[f"gate{p}/{n}"] = replace(joint, gate_probability=p, gate_max_rejections=n)
    c["sanity"] = replace(joint, box_sanity=True)
    for tau in (0.5, 1.0, 2.0):
        c[f"decay{tau}"] = replace(joint, velocity_decay_s=tau)
    for rate in (0.2, 1.0):
        for scale in (0.3, 1.0):
            c[f"imm{rate}/{scale}"] = replace(joint, imm=True, imm_switch_per_s=rate,
                                              imm_stop_noise_scale=scale)
    for lam in (0.15, 0.2):
        c[f"lambda{lam}"] = replace(joint, box_noise_lambda=lam)
    base = replace(joint, box_sanity=True, velocity_decay_s=1.0)
    c["sanity+decay1"] = base
    c["sanity+decay1+gate0.9999/3"] = replace(base, gate_probability=0.9999,
                                              gate_max_rejections=3)
    c["sanity+decay1+imm0.2/1.0"] = replace(base, imm=True, imm_switch_per_s=0.2,
                                            imm_stop_noise_scale=1.0)
    c["sanity+decay1+gate0.9999/3+imm0.2/1.0"] = replace(
        base, gate_probability=0.9999, gate_max_rejections=3, imm=True, imm_switch_per_s=0.2,
        imm_stop_noise_scale=1.0)
    c["sanity+decay1+lambda0.15"] = replace(base, box_noise_lambda=0.15)
    c["sanity+decay1+gate0.9999/3+lambda0.15"] = replace(
        base, gate_probability=0.9999, gate_max_rejections=3, box_noise_lambda=0.15)
    return c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cache", required=True)
    ap.add_argument("--seeds", default="300,301")
    ap.add_argument("--exp1-start", type=int, default=1001)
    ap.add_argument("--exp1-seeds", type=int, default=4)
    ap.add_argument("--out")
    args = ap.parse_args()
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        ap.error(f"--seeds: expected integers separated by commas, got {args.seeds!r}")
    if set(seeds) & {200, 201, 202}:
        ap.error("--seeds: 200-202 are the evaluation seeds; tune on others")
    cache = Path(args.cache)
    exp1_seeds = list(range(args.exp1_start, args.exp1_start + args.exp1_seeds))
    jobs = [("rendered", f"{n}-seed{s}", cache, n, s) for n in RENDERED for s in seeds]
    jobs += [("exp1", f"exp1-{lv:.2f}-seed{s}", cache, lv, s) for lv in EXP1_LEVELS
             for s in exp1_seeds]
    flights = dict(_job(j) for j in jobs)
    joint, sensor = load_ekf_params("default")
    cands = candidates(joint)
    base = {k: score(f, {"chapter": joint}, sensor) for k, f in flights.items()}
    table = {}
    for name, params in cands.items():
        ratios, per = [], {}
        for n in RENDERED:
            ours = np.mean([score(flights[f"{n}-seed{s}"], {"x": params}, sensor)["x"]
                            ["measured"] for s in seeds])
            best_base = min(np.mean([base[f"{n}-seed{s}"][b]["measured"] for s in seeds])
                            for b in ("sensor_correction", "no_filter"))
            per[n] = round(float(ours), 4)
            ratios.append(ours / best_base)
        exp1 = {f"{lv:.2f}": round(float(np.mean([
            score(flights[f"exp1-{lv:.2f}-seed{s}"], {"x": params}, sensor)["x"]["measured"]
            for s in exp1_seeds])), 4) for lv in EXP1_LEVELS}
        table[name] = {"score": round(float(np.mean(ratios)), 4),
                       "worst_ratio": round(float(np.max(ratios)), 4),
                       "rendered_rmse_m": per, "experiment1_rmse_m": exp1}
    ranked = sorted(table, key=lambda k: table[k]["score"])
    baselines = {n: {b: round(float(np.mean([base[f"{n}-seed{s}"][b]["measured"]
                                             for s in seeds])), 4)
                     for b in ("sensor_correction", "no_filter")} for n in RENDERED}
    emit({"machine": machine(), "machine_info": machine_info(), "training_seeds": seeds,
          "exp1_training_seeds": exp1_seeds, "ranking": ranked, "candidates": table,
          "baselines_rmse_m": baselines}, args.out)


if __name__ == "__main__":
    main()
