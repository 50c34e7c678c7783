"""Chapter 3's localization experiments in the box-sensor mode of the pursuit world.

- ``pursuit_fit``: fit the nine free parameters (eta, rho1..rho8) of the joint filter, and the
  five of the sensor-correction baseline (eta, rho1..rho4), by gradient-based optimisation
  (L-BFGS-B on log-parameters, finite-difference gradients) of the mean RMSE over training
  flights whose seeds are disjoint from the evaluation seeds; writes ``joint_ekf.yaml``.
- ``pursuit_localization``: one box-sensor flight at one odometry noise level and the three
  methods' RMSE; the unit of ``testbed sweep`` studies
  (``scenarios/library/sweeps/experiment-1.yaml``
  is Experiment I as a sweep over noise levels x seeds).
- ``pursuit_experiment1``: Experiment I (Fig. 3.7): odometry noise 0-110 % at fixed box noise,
  several seeds per level; RMSE of the target position in the robot frame for the three
  methods with 95 % confidence intervals; at 15 % a paired t-test and the joint filter's
  improvement over each baseline, beside the dissertation's 65 % and 25 %.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from algorithms.checks import NON_NEGATIVE, NON_NEGATIVE_INT, POSITIVE_INT, validated
from algorithms.localization.joint_ekf import JointEkfParams
from algorithms.localization.replay import METHODS, replay, rmse
from scenarios.runner import RunContext, RunOutcome, save_figure
from scenarios.runners.pursuit import FlightConfig, make_pursuer
from sim.human import PathKind
from sim.pursuers import FollowerParams
from sim.pursuit_world import PathParams, PursuitWorldParams

__all__ = ["Experiment1Config", "FitConfig", "LocalizationConfig", "box_flight",
           "simulate_box_flight"]


def box_flight(**kwargs: object) -> FlightConfig:
    """The experiments' flight: a random walk followed by a slightly sloppy operator.

    Chapter 3's localization flights (3.3); ``kwargs`` replace :class:`FlightConfig` fields.
    """
    base = FlightConfig(world=PursuitWorldParams(path=PathParams(kind=PathKind.RANDOM)),
                        follower=FollowerParams(sloppiness=0.3))
    return replace(base, **kwargs)  # type: ignore[arg-type]


def simulate_box_flight(flight: FlightConfig, seed: int) -> dict:
    """Fly once in box-sensor mode; navdata, boxes, truth and the camera of the flight."""
    from sim.flight import fly
    from sim.pursuit_world import build_pursuit_world

    params = flight.world
    world_ss, pursuer_ss = np.random.SeedSequence(seed).spawn(2)
    world = build_pursuit_world(params, world_ss, render=False)
    log = fly(world, make_pursuer(flight, np.random.default_rng(pursuer_ss)), flight.duration_s)
    world.close()
    return {"navdata": log.navdata,
            "frames": [(f.t_s, f.sensor_box) for f in log.frames],
            "truth": np.array([f.truth.target_drone_m for f in log.frames]),
            "intrinsics": params.camera.intrinsics,
            "drone": params.drone}


def _score(flight: dict, joint: JointEkfParams, sensor: JointEkfParams,
           methods: tuple[str, ...] = METHODS) -> dict[str, float]:
    from scenarios.evaluation.pursuit import mount_for

    run = replay(flight["navdata"], flight["frames"],
                 mount_for(flight["intrinsics"], flight["drone"]),
                 joint, sensor, methods)
    return {m: rmse(run.estimates[m], flight["truth"], run.measured) for m in methods}


# --------------------------------------------------------------------------------------------
# fitting
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(training_seeds=NON_NEGATIVE_INT, noise_levels=NON_NEGATIVE,
           max_iterations=POSITIVE_INT)
class FitConfig:
    """Configuration of the ``pursuit_fit`` runner.

    Attributes
    ----------
    training_seeds : list of int
        World seeds of the training flights, offset by the run's seed (keep them disjoint
        from evaluation seeds, which are below 1000 in the shipped scenarios).
    noise_levels : list of float
        Odometry noise levels of the training flights (cycled over the seeds).
    flight : FlightConfig
        The training flights (:func:`box_flight`, 20 s); each flight's
        ``world.navdata.odometry_noise_level`` is replaced by its noise level.
    max_iterations : int
        L-BFGS-B iterations per filter.
    """

    training_seeds: list[int] = field(default_factory=lambda: [1001, 1002, 1003, 1004])
    noise_levels: list[float] = field(default_factory=lambda: [0.1, 0.2])
    flight: FlightConfig = field(default_factory=lambda: box_flight(duration_s=20.0))
    max_iterations: int = 15


def _unpack(theta: np.ndarray, base: JointEkfParams, joint: bool) -> JointEkfParams:
    v = np.exp(theta)
    if joint:
        return replace(base, eta=float(v[0]), rho=tuple(float(x) for x in v[1:9]))  # type: ignore
    return replace(base, eta=float(v[0]), rho=(*(float(x) for x in v[1:5]), *base.rho[4:]))


def fit_run(config: FitConfig, ctx: RunContext) -> RunOutcome:
    """Simulate the training flights, fit both filters, write ``joint_ekf.yaml``."""
    from scipy.optimize import minimize

    from scenarios.evaluation.pursuit import save_ekf_params

    t0 = time.perf_counter()
    flights = []
    for i, seed in enumerate(config.training_seeds):
        level = config.noise_levels[i % len(config.noise_levels)]
        flights.append(simulate_box_flight(config.flight.with_odometry_noise(level),
                                           seed + ctx.seed))
        ctx.progress(i + 1, len(config.training_seeds), "training flights")
    ctx.timings["simulate_s"] = time.perf_counter() - t0
    base = JointEkfParams()
    results = {}
    history: dict[str, list[float]] = {}
    for name, joint in (("joint", True), ("sensor_correction", False)):
        method = "joint" if joint else "sensor_correction"
        theta0 = np.log(np.r_[base.eta, base.rho[:8] if joint else base.rho[:4]])
        hist: list[float] = []

        def objective(theta: np.ndarray, joint: bool = joint, method: str = method,
                      hist: list[float] = hist) -> float:
            p = _unpack(theta, base, joint)
            vals = [_score(f, p, p, (method,))[method] for f in flights]
            v = float(np.mean([x if math.isfinite(x) else 10.0 for x in vals]))
            hist.append(v)
            return v

        start = objective(theta0)
        t1 = time.perf_counter()
        res = minimize(objective, theta0, method="L-BFGS-B",
                       bounds=[(-9.0, 6.0)] * len(theta0),
                       options={"maxiter": config.max_iterations, "eps": 0.05})
        ctx.timings[f"fit_{name}_s"] = time.perf_counter() - t1
        results[name] = _unpack(res.x, base, joint)
        history[name] = hist
        ctx.progress(1, 1, f"fitted {name}")
        results[name + "_scores"] = {"rmse_before_m": start, "rmse_after_m": float(res.fun),
                                     "evaluations": int(res.nfev), "converged": bool(res.success)}
    path = save_ekf_params(ctx.out_dir / "joint_ekf.yaml", results["joint"],
                           results["sensor_correction"],
                           comment=f"fitted by pursuit-ekf-fit on seeds {config.training_seeds}, "
                                   f"noise levels {config.noise_levels}")
    metrics = {"joint": results["joint_scores"],
               "sensor_correction": results["sensor_correction_scores"],
               "training_flights": len(flights),
               "params": {"joint": {"eta": results["joint"].eta,
                                    "rho": list(results["joint"].rho)},
                          "sensor_correction": {"eta": results["sensor_correction"].eta,
                                                "rho": list(results["sensor_correction"].rho)}}}
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for name, hist in history.items():
        ax.plot(np.minimum.accumulate(hist), label=name)
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel("best mean RMSE [m]")
    ax.legend()
    fig.tight_layout()
    plot = save_figure(fig, ctx.out_dir / "fit.png")
    report = (f"Fitted parameters written to `{path.name}`; copy it to "
              "`scenarios/params/joint_ekf.yaml` to make it the default.")
    return RunOutcome(metrics, report, [plot])


# --------------------------------------------------------------------------------------------
# one flight
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class LocalizationConfig:
    """Configuration of the ``pursuit_localization`` runner (one flight of Experiment I).

    Attributes
    ----------
    flight : FlightConfig
        :func:`box_flight` at 15 % odometry noise; ``world.navdata.odometry_noise_level`` (a
        fraction of the true speed) is Experiment I's x axis, 0-1.1. The run's seed is the
        world seed, so seed ``s`` is the flight ``pursuit-experiment-1`` flies as its
        ``(s - seed)``-th flight per level.
    ekf_params : str
        Parameter file (``default``: the fitted one shipped with the testbed).
    plot : bool
        Draw the per-frame error of each method (off in large sweeps to save time).
    """

    flight: FlightConfig = field(default_factory=lambda: box_flight().with_odometry_noise(0.15))
    ekf_params: str = "default"
    plot: bool = True


def localization_run(config: LocalizationConfig, ctx: RunContext) -> RunOutcome:
    """Fly once, replay the three methods, report their RMSE (robot frame)."""
    from scenarios.evaluation.pursuit import load_ekf_params, mount_for

    joint, sensor = load_ekf_params(config.ekf_params)
    t0 = time.perf_counter()
    level = config.flight.world.navdata.odometry_noise_level
    flight = simulate_box_flight(config.flight, ctx.seed)
    ctx.timings["simulate_s"] = time.perf_counter() - t0
    ctx.progress(1, 2, "flight")
    run = replay(flight["navdata"], flight["frames"],
                 mount_for(flight["intrinsics"], flight["drone"]),
                 joint, sensor)
    ctx.progress(2, 2, "flight")
    truth = flight["truth"]
    scores = {m: rmse(run.estimates[m], truth, run.measured) for m in METHODS}
    improvement = {b: float(100 * (1 - scores["joint"] / scores[b]))
                   for b in ("no_filter", "sensor_correction")}
    metrics = {"rmse_m": scores, "joint_improvement_percent": improvement,
               "frames": int(len(flight["frames"])), "frames_with_box": int(run.measured.sum()),
               "resets": dict(run.resets), "odometry_noise_level": level}
    plots = []
    if config.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 3.5))
        for m, c in (("joint", "C3"), ("sensor_correction", "C0"), ("no_filter", "k")):
            err = np.linalg.norm(run.estimates[m] - truth, axis=1)
            ax.plot(run.t_s, err, color=c, lw=0.8, label=f"{m} (RMSE {scores[m]:.3f} m)")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("target position error [m]")
        ax.set_title(f"odometry noise {100 * level:.0f} %")
        ax.legend(fontsize=8)
        fig.tight_layout()
        plots.append(save_figure(fig, ctx.out_dir / "error.png"))
    lines = ["| method | RMSE [m] |", "|---|---|"]
    lines += [f"| {m} | {scores[m]:.3f} |" for m in METHODS]
    report = (f"## One flight at {100 * level:.0f} % odometry noise\n\n"
              + "\n".join(lines) + "\n\nRMSE over frames with a box, target in the robot frame.")
    return RunOutcome(metrics, report, plots)


# --------------------------------------------------------------------------------------------
# Experiment I
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
@validated(noise_levels=NON_NEGATIVE, seeds=POSITIVE_INT)
class Experiment1Config:
    """Configuration of the ``pursuit_experiment1`` runner (Fig. 3.7).

    Attributes
    ----------
    noise_levels : list of float
        Odometry noise levels (fractions of the true speed); 0.15 is added for the paired test.
    seeds : int
        Flights per level; world seeds ``seed, seed + 1, ...`` from the run's seed.
    flight : FlightConfig
        :func:`box_flight`; ``world.navdata.odometry_noise_level`` is replaced by each level.
    ekf_params : str
        Parameter file (``default``: the fitted one shipped with the testbed).
    """

    noise_levels: list[float] = field(default_factory=lambda: [
        round(0.1 * k, 2) for k in range(12)])
    seeds: int = 10
    flight: FlightConfig = field(default_factory=box_flight)
    ekf_params: str = "default"


def experiment1_run(config: Experiment1Config, ctx: RunContext) -> RunOutcome:
    """Simulate, filter and summarise Experiment I."""
    from scipy import stats

    from scenarios.evaluation.pursuit import load_ekf_params

    joint, sensor = load_ekf_params(config.ekf_params)
    levels = sorted(set(config.noise_levels) | {0.15})
    table: dict[float, dict[str, list[float]]] = {lv: {m: [] for m in METHODS} for lv in levels}
    total = len(levels) * config.seeds
    done = 0
    for lv in levels:
        for k in range(config.seeds):
            flight = simulate_box_flight(config.flight.with_odometry_noise(lv), ctx.seed + k)
            for m, v in _score(flight, joint, sensor).items():
                table[lv][m].append(v)
            done += 1
            ctx.progress(done, total, "flights")
    summary = {}
    for lv in levels:
        row = {}
        for m in METHODS:
            a = np.array(table[lv][m])
            half = (stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a))
                    if len(a) > 1 else float("nan"))
            row[m] = {"mean_m": float(a.mean()), "ci95_half_width_m": float(half)}
        summary[f"{lv:.2f}"] = row
    at15 = table[0.15]
    test = {}
    for base in ("no_filter", "sensor_correction"):
        j, b = np.array(at15["joint"]), np.array(at15[base])
        t = stats.ttest_rel(j, b) if len(j) > 1 else None
        test[base] = {"improvement_percent": float(100 * (1 - j.mean() / b.mean())),
                      "paired_t": float(t.statistic) if t else None,
                      "p_value": float(t.pvalue) if t else None}
    better = {f"{lv:.2f}": bool(summary[f"{lv:.2f}"]["joint"]["mean_m"]
                                < min(summary[f"{lv:.2f}"]["no_filter"]["mean_m"],
                                      summary[f"{lv:.2f}"]["sensor_correction"]["mean_m"]))
              for lv in levels}
    upto30 = all(v for k, v in better.items() if float(k) <= 0.30 + 1e-9)
    metrics = {"rmse_by_noise": summary, "paired_test_at_15_percent": test,
               "joint_best_by_noise": better, "joint_best_up_to_30_percent": upto30,
               "seeds_per_level": config.seeds,
               "dissertation_improvement_percent": {"no_filter": 65.0, "sensor_correction": 25.0}}
    plot = _plot_experiment1(ctx, levels, summary)
    lines = ["| odometry noise | joint EKF [m] | sensor correction [m] | no filter [m] |",
             "|---|---|---|---|"]
    for lv in levels:
        r = summary[f"{lv:.2f}"]
        lines.append(f"| {100 * lv:.0f} % | " + " | ".join(
            f"{r[m]['mean_m']:.3f} ± {r[m]['ci95_half_width_m']:.3f}" for m in METHODS) + " |")
    t = test
    lines += ["", f"At 15 % noise the joint filter improves on no filter by "
              f"{t['no_filter']['improvement_percent']:.1f} % (p = {t['no_filter']['p_value']:.2g})"
              f" and on sensor correction by {t['sensor_correction']['improvement_percent']:.1f} %"
              f" (p = {t['sensor_correction']['p_value']:.2g}); the dissertation reports 65 % "
              "and 25 %.", "", "RMSE over frames with a box, robot frame, mean ± 95 % CI over "
              "seeds (t distribution); paired t-test over the same flights."]
    return RunOutcome(metrics, "## Experiment I (Fig. 3.7)\n\n" + "\n".join(lines), [plot],
                      passed=upto30)


def _plot_experiment1(ctx: RunContext, levels: list[float], summary: dict) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    x = 100 * np.array(levels)
    for m, c, lab in (("joint", "C3", "joint EKF"), ("sensor_correction", "C0",
                                                      "sensor correction"),
                      ("no_filter", "k", "no filter")):
        mean = np.array([summary[f"{lv:.2f}"][m]["mean_m"] for lv in levels])
        half = np.array([summary[f"{lv:.2f}"][m]["ci95_half_width_m"] for lv in levels])
        ax.errorbar(x, mean, yerr=half, color=c, marker="o", ms=3, capsize=3, label=lab)
    ax.set_xlabel("odometry noise [% of speed]")
    ax.set_ylabel("RMSE of target position, robot frame [m]")
    ax.set_title("Experiment I (as Fig. 3.7), 95 % confidence intervals")
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "experiment1.png")

