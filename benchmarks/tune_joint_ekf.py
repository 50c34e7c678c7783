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

``--refit NAME`` then refits the chapter's nine free parameters (eta, rho1..rho8; the
dissertation fitted them by gradient descent) with candidate NAME's additions on, by L-BFGS-B
on log-parameters with finite-difference gradients, on the same training flights: objective
the mean rendered ratio (as the score) plus the mean Experiment I ratio to the chapter filter.
``--write FILE`` saves the result in the format of ``scenarios/params/joint_ekf.yaml``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from _report import emit, machine, machine_info
from eval_joint_ekf import EXP1_LEVELS, RENDERED, _job, score

from algorithms.localization.replay import replay, rmse
from scenarios.evaluation.pursuit import load_ekf_params, mount_for, save_ekf_params

_FLIGHTS: dict = {}


def _init_worker(flights: dict) -> None:
    _FLIGHTS.update(flights)


def _joint_rmse(args: tuple) -> float:
    key, params = args
    f = _FLIGHTS[key]
    run = replay(f["navdata"], f["frames"], mount_for(f["intrinsics"], f["camera_pos_m"]),
                 params, params, ("joint",))
    return rmse(run.estimates["joint"], f["truth"], run.measured)


def refit(flights: dict, start: object, base: dict, seeds: list[int], exp1_seeds: list[int],
          workers: int, iterations: int) -> tuple[object, list[float]]:
    """L-BFGS-B on log(eta, rho1..rho8) from ``start``; returns the fit and the objective trace."""
    from concurrent.futures import ProcessPoolExecutor

    from scipy.optimize import minimize

    rendered = [f"{n}-seed{s}" for n in RENDERED for s in seeds]
    exp1 = [f"exp1-{lv:.2f}-seed{s}" for lv in EXP1_LEVELS for s in exp1_seeds]
    best_base = {k: min(base[k]["sensor_correction"]["measured"], base[k]["no_filter"]
                        ["measured"]) for k in rendered}
    chapter = {k: base[k]["chapter"]["measured"] for k in exp1}
    trace: list[float] = []
    with ProcessPoolExecutor(max(1, workers), initializer=_init_worker,
                             initargs=(flights,)) as pool:
        def objective(theta: np.ndarray) -> float:
            v = np.exp(theta)
            p = replace(start, eta=float(v[0]), rho=tuple(float(x) for x in v[1:9]))
            keys = rendered + exp1
            vals = dict(zip(keys, pool.map(_joint_rmse, [(k, p) for k in keys])))
            r = np.mean([vals[k] / best_base[k] for k in rendered])
            e = np.mean([vals[k] / chapter[k] for k in exp1])
            out = float(r + e) if np.isfinite(r + e) else 1e6
            trace.append(out)
            return out

        theta0 = np.log(np.maximum([start.eta, *start.rho], 1e-8))  # type: ignore[attr-defined]
        res = minimize(objective, theta0, method="L-BFGS-B",
                       bounds=[(t - 4.0, t + 4.0) for t in theta0],
                       options={"maxiter": iterations, "eps": 0.05})
    v = np.exp(res.x)
    return replace(start, eta=float(v[0]), rho=tuple(float(x) for x in v[1:9])), trace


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
    ap.add_argument("--refit", help="candidate whose additions the refit keeps")
    ap.add_argument("--iterations", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--write", help="parameter file to write the refit to")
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
    res = {"machine": machine(), "machine_info": machine_info(), "training_seeds": seeds,
           "exp1_training_seeds": exp1_seeds, "ranking": ranked, "candidates": table,
           "baselines_rmse_m": baselines}
    if args.refit:
        if args.refit not in cands:
            ap.error(f"--refit: unknown candidate {args.refit!r}; expected one of {list(cands)}")
        fitted, trace = refit(flights, cands[args.refit], base, seeds, exp1_seeds,
                              args.workers, args.iterations)
        per = {n: round(float(np.mean([score(flights[f"{n}-seed{s}"], {"x": fitted}, sensor)
                                       ["x"]["measured"] for s in seeds])), 4)
               for n in RENDERED}
        res["refit"] = {"from": args.refit, "eta": fitted.eta, "rho": list(fitted.rho),
                        "objective_start": trace[0], "objective_end": min(trace),
                        "evaluations": len(trace), "rendered_rmse_m": per}
        if args.write:
            save_ekf_params(args.write, fitted, sensor, comment=(
                f"benchmarks/tune_joint_ekf.py --refit {args.refit}: additions chosen and the "
                f"nine free parameters refitted on the training flights (rendered seeds "
                f"{seeds}, Experiment I seeds {exp1_seeds}); sensor_correction unchanged"))
    emit(res, args.out)


if __name__ == "__main__":
    main()
