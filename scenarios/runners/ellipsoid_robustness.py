"""Robustness of the ellipsoid fits of 6.2.4: fitted-volume error against outliers and visibility.

Run as the scenario ``testbed run ellipsoid-robustness`` (runner ``ellipsoid_robustness``: metrics,
plot and report), or ``python benchmarks/bench_ellipsoid_robustness.py [--seeds 5] [--out DIR]
[--points 2000]`` (every scalar field of :class:`RobustnessParams` is an option).

Two curves on synthetic point sets shaped like fruit A of Table 6.1 (semi-axes 8.9 x 5.1 x
5.1 cm, randomly oriented, 1 m from the camera), with 2 mm Gaussian depth noise along the line of
sight (a PrimeSense Carmine at about 1 m, 6.3.1):

(a) ``outliers``: the whole surface, plus a growing fraction (0, 10, ..., 50 % of all points) of
    false points: by default half uniform in the fruit's bounding box grown by 5 cm, half on a
    false "leaf" strip (12 x 3 cm, 2 mm noise) standing 1 cm beside the fruit's silhouette, facing
    the camera -- the false-positive segments of Fig. 6.3;
(b) ``visibility``: no outliers; only a cap of the surface seen from one side, the fraction
    1.0, 0.9, ..., 0.2 of the surface area nearest to the camera.

Each level is run for ``--seeds`` seeds (a new fruit pose, view, noise and outliers per seed; the
same cloud for every method), and every method reports ``100 (V_fit / V_true - 1)``. The table
gives, per level and method, the median and interquartile range of that error over the seeds
that did not fail, and the number of failures. Writes ``rows.csv`` (one row per fit),
``summary.csv`` and ``robustness.png`` to ``--out`` (default
``benchmarks/out/ellipsoid_robustness``), each atomically.

Methods are callables ``(points (N, 3), rng) -> EllipsoidFit | FitFailure``; pass a dict of them to
:func:`robustness_curves` (or :func:`write_curves`) to add one. The SIFT-differences fit is not
on these curves: it needs two images of a textured fruit, not a point set; the
``field-mock-rgbd`` scenario compares it with the other two on rendered frames.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from algorithms.checks import NON_NEGATIVE, POSITIVE, POSITIVE_INT, UNIT, Interval, validated
from algorithms.reconstruction.ellipsoid import EllipsoidFit, fit_direct, fit_msac
from algorithms.results import FitFailure
from algorithms.types import Ellipsoid

Method = Callable[[NDArray[np.float64], np.random.Generator], "EllipsoidFit | FitFailure"]

DEFAULT_OUT = os.path.join("benchmarks", "out", "ellipsoid_robustness")
CURVES = ("outliers", "visibility")


def _direct(points: NDArray[np.float64], rng: np.random.Generator) -> EllipsoidFit | FitFailure:
    return fit_direct(points)


def _msac(points: NDArray[np.float64], rng: np.random.Generator) -> EllipsoidFit | FitFailure:
    return fit_msac(points, rng=rng)


#: the two estimators of 6.2.4 with their default parameters
DEFAULT_METHODS: dict[str, Method] = {"direct": _direct, "msac": _msac}


@dataclass(frozen=True, kw_only=True)
@validated(semi_axes_m=POSITIVE, distance_m=POSITIVE, points=Interval(10, integer=True),
           noise_m=NON_NEGATIVE, outlier_fractions=Interval(0.0, 1.0, high_open=True),
           visible_fractions=Interval(0.0, 1.0, low_open=True), leaf_share=UNIT,
           box_margin_m=NON_NEGATIVE, leaf_size_m=POSITIVE, leaf_gap_m=NON_NEGATIVE)
class RobustnessParams:
    """The synthetic fruit clouds of the benchmark.

    Attributes
    ----------
    semi_axes_m : tuple of float
        Fruit A of Table 6.1 (8.9, 5.1, 5.1 cm).
    distance_m : float
        Camera to fruit centre (within the Carmine's 0.35-1.4 m, 6.3.1).
    points : int
        Points per cloud, outliers included.
    noise_m : float
        Standard deviation of the Gaussian depth noise along the line of sight.
    outlier_fractions : tuple of float
        Levels of curve (a), fractions of all points.
    visible_fractions : tuple of float
        Levels of curve (b), fractions of the surface area.
    leaf_share : float
        Share of the outliers on the false leaf strip; the rest are uniform in the box.
    box_margin_m : float
        The uniform outliers fill the fruit's bounding box grown by this much.
    leaf_size_m : tuple of float
        Length and width of the leaf strip.
    leaf_gap_m : float
        Gap between the fruit's silhouette and the leaf strip.
    """

    semi_axes_m: tuple[float, float, float] = (0.089, 0.051, 0.051)
    distance_m: float = 1.0
    points: int = 2000
    noise_m: float = 0.002
    outlier_fractions: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
    visible_fractions: tuple[float, ...] = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2)
    leaf_share: float = 0.5
    box_margin_m: float = 0.05
    leaf_size_m: tuple[float, float] = (0.12, 0.03)
    leaf_gap_m: float = 0.01


# ------------------------------------------------------------------------------ point clouds


def _area_uniform_directions(ell: Ellipsoid, n: int, rng: np.random.Generator) -> NDArray:
    """``n`` unit-sphere directions whose images on ``ell`` are uniform in surface area."""
    e = ell.semi_axes
    out: list[NDArray] = []
    got = 0
    while got < n:
        u = rng.normal(size=(2 * n, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        # area element of u -> e * u relative to its maximum: |u / e| e_min
        accept = rng.uniform(size=len(u)) < np.linalg.norm(u / e, axis=1) * e.min()
        out.append(u[accept])
        got += int(accept.sum())
    return np.concatenate(out)[:n]


def fruit_cloud(
    params: RobustnessParams, rng: np.random.Generator, *, outlier_fraction: float = 0.0,
    visible_fraction: float = 1.0,
) -> tuple[NDArray[np.float64], Ellipsoid, NDArray[np.bool_]]:
    """One synthetic fruit cloud.

    Returns
    -------
    points : (N, 3) float ndarray
        Camera frame, metres (camera at the origin, fruit centre at ``distance_m`` along +z).
    truth : Ellipsoid
    is_fruit : (N,) bool ndarray
        Which points are on the fruit.
    """
    axes = np.asarray(params.semi_axes_m, dtype=np.float64)
    rot = Rotation.random(random_state=int(rng.integers(2**31 - 1))).as_matrix()
    truth = Ellipsoid(np.array([0.0, 0.0, params.distance_m]), axes, rot)
    n_out = int(round(outlier_fraction * params.points))
    n_fruit = params.points - n_out
    # the surface: area-uniform, then the visible_fraction of it nearest the camera
    m = int(math.ceil(n_fruit / visible_fraction))
    local = _area_uniform_directions(truth, m, rng) * axes
    world = local @ rot.T + truth.center
    to_camera = -truth.center / np.linalg.norm(truth.center)
    order = np.argsort(-(world - truth.center) @ to_camera, kind="stable")
    fruit = world[order[:n_fruit]]
    ray = fruit / np.linalg.norm(fruit, axis=1)[:, None]
    fruit = fruit + ray * rng.normal(0.0, params.noise_m, (n_fruit, 1))
    # outliers: uniform in the grown bounding box, and a leaf strip beside the silhouette
    n_leaf = int(round(params.leaf_share * n_out))
    half = np.sqrt(np.sum((rot * axes) ** 2, axis=1)) + params.box_margin_m
    box = rng.uniform(truth.center - half, truth.center + half, (n_out - n_leaf, 3))
    side = np.cross(to_camera, rng.normal(size=3))
    side /= np.linalg.norm(side)
    along = np.cross(to_camera, side)
    support = float(np.sqrt(side @ rot @ np.diag(axes**2) @ rot.T @ side))
    length, width = params.leaf_size_m
    leaf_center = truth.center + (support + params.leaf_gap_m + width / 2) * side
    s = rng.uniform(-0.5, 0.5, (n_leaf, 2)) * [length, width]
    leaf = (leaf_center + s[:, :1] * along + s[:, 1:] * side
            + rng.normal(0.0, params.noise_m, (n_leaf, 1)) * to_camera)
    points = np.vstack([fruit, box, leaf])
    is_fruit = np.r_[np.ones(n_fruit, bool), np.zeros(n_out, bool)]
    return points, truth, is_fruit


# ---------------------------------------------------------------------------------- curves


def robustness_curves(
    methods: Mapping[str, Method] | None = None,
    seeds: Sequence[int] | int = 5,
    params: RobustnessParams = RobustnessParams(),
    progress: Callable[[int, int, str], None] | None = None,
) -> list[dict]:
    """Fit every method to every cloud of both curves.

    Parameters
    ----------
    methods : mapping of name to callable, optional
        ``(points, rng) -> EllipsoidFit | FitFailure``; :data:`DEFAULT_METHODS` when omitted.
    seeds : sequence of int or int
        Seeds, or their number (``range(seeds)``).
    params : RobustnessParams
    progress : callable, optional
        Called as ``progress(done, total, label)`` after each cloud.

    Returns
    -------
    list of dict
        One row per fit: ``curve, level, seed, method, ok, volume_error_pct, major_error_pct,
        minor_error_pct, axis_ratio, time_s, reason``.
    """
    methods = dict(DEFAULT_METHODS if methods is None else methods)
    seed_list = list(range(seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    jobs = [(0, i, lv, {"outlier_fraction": lv}) for i, lv in enumerate(params.outlier_fractions)]
    jobs += [(1, i, lv, {"visible_fraction": lv}) for i, lv in enumerate(params.visible_fractions)]
    rows: list[dict] = []
    total, done = len(jobs) * len(seed_list), 0
    for curve_no, level_no, level, kwargs in jobs:
        curve = CURVES[curve_no]
        for seed in seed_list:
            # the same fruit pose and view at every level of a curve (drawn first from the
            # same stream), so that a curve shows the effect of its level; fresh method streams
            cloud_rng = np.random.default_rng(np.random.SeedSequence([seed, curve_no]))
            method_seqs = np.random.SeedSequence([seed, curve_no, level_no]).spawn(len(methods))
            points, truth, _ = fruit_cloud(params, cloud_rng, **kwargs)
            true_axes = truth.semi_axes
            for (name, method), seq in zip(methods.items(), method_seqs):
                t0 = time.perf_counter()
                fit = method(points, np.random.default_rng(seq))
                dt = time.perf_counter() - t0
                row = {"curve": curve, "level": level, "seed": seed, "method": name,
                       "ok": bool(fit), "time_s": dt, "volume_error_pct": math.nan,
                       "major_error_pct": math.nan, "minor_error_pct": math.nan,
                       "axis_ratio": math.nan, "reason": ""}
                if fit:
                    a = fit.axes_m
                    row.update(
                        volume_error_pct=100.0 * (fit.volume_m3 / truth.volume_m3 - 1.0),
                        major_error_pct=100.0 * (a[0] / true_axes[0] - 1.0),
                        minor_error_pct=100.0 * (0.5 * (a[1] + a[2]) / true_axes[1] - 1.0),
                        axis_ratio=fit.axis_ratio)
                else:
                    row["reason"] = fit.reason
                rows.append(row)
            done += 1
            if progress is not None:
                progress(done, total, f"{curve} {level:g} seed {seed}")
    return rows


def summarise(rows: Sequence[dict]) -> list[dict]:
    """Median and interquartile range of the volume error per curve, level and method."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["curve"], r["level"], r["method"]), []).append(r)
    out = []
    for (curve, level, method), rs in groups.items():
        err = np.array([r["volume_error_pct"] for r in rs if r["ok"]], dtype=np.float64)
        q25, med, q75 = (np.percentile(err, [25, 50, 75]) if err.size else (math.nan,) * 3)
        out.append({"curve": curve, "level": level, "method": method, "runs": len(rs),
                    "failures": sum(not r["ok"] for r in rs), "median_pct": float(med),
                    "q25_pct": float(q25), "q75_pct": float(q75),
                    "median_abs_pct": float(np.median(np.abs(err))) if err.size else math.nan,
                    "median_time_s": float(np.median([r["time_s"] for r in rs]))})
    return out


def format_table(summary: Sequence[dict]) -> str:
    """The summary as a fixed-width text table."""
    lines = [f"{'curve':<11}{'level':>6}  {'method':<12}{'median %':>10}{'IQR %':>21}"
             f"{'|err| %':>9}{'fail':>6}{'time s':>8}"]
    for s in summary:
        iqr = f"[{s['q25_pct']:8.1f}, {s['q75_pct']:8.1f}]"
        lines.append(f"{s['curve']:<11}{s['level']:>6.2f}  {s['method']:<12}"
                     f"{s['median_pct']:>10.1f}{iqr:>21}{s['median_abs_pct']:>9.1f}"
                     f"{s['failures']:>3}/{s['runs']:<2}{s['median_time_s']:>8.3f}")
    return "\n".join(lines)


def plot(summary: Sequence[dict], path: str | os.PathLike[str]) -> None:
    """Both curves, median with the interquartile band per method, as a PNG written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from recordings.atomic import atomic_path

    fig, panels = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    titles = {"outliers": ("(a) outliers, whole surface visible", "outlier fraction (%)"),
              "visibility": ("(b) visible cap, no outliers", "visible surface fraction (%)")}
    for ax, curve in zip(panels, CURVES):
        for method in dict.fromkeys(s["method"] for s in summary):
            ss = sorted((s for s in summary if s["curve"] == curve and s["method"] == method),
                        key=lambda s: s["level"])
            x = [100 * s["level"] for s in ss]
            ax.plot(x, [s["median_pct"] for s in ss], marker="o", label=method)
            ax.fill_between(x, [s["q25_pct"] for s in ss], [s["q75_pct"] for s in ss],
                            alpha=0.25)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_yscale("symlog", linthresh=10.0)
        ax.set_title(titles[curve][0])
        ax.set_xlabel(titles[curve][1])
        ax.set_ylabel("volume error (%), median and IQR")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    panels[1].invert_xaxis()  # less and less of the fruit seen, left to right
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def write_csv(rows: Sequence[dict], path: str | os.PathLike[str]) -> None:
    """``rows`` as CSV, written atomically."""
    from recordings.atomic import write_text_atomic

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buf.getvalue())


def write_curves(params: RobustnessParams = RobustnessParams(), *, seeds: int = 5,
        out_dir: str | os.PathLike[str] = DEFAULT_OUT,
        methods: Mapping[str, Method] | None = None,
        progress: Callable[[int, int, str], None] | None = None) -> list[dict]:
    """Both curves, their CSVs and plot in ``out_dir``; returns the summary."""
    rows = robustness_curves(methods, seeds, params, progress)
    summary = summarise(rows)
    os.makedirs(out_dir, exist_ok=True)
    write_csv(rows, os.path.join(out_dir, "rows.csv"))
    write_csv(summary, os.path.join(out_dir, "summary.csv"))
    plot(summary, os.path.join(out_dir, "robustness.png"))
    return summary


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--seeds", type=int, default=5, help="seeds per level")
    ap.add_argument("--out", default=DEFAULT_OUT, help="output folder")
    for f in dataclasses.fields(RobustnessParams):  # scalar fields become options
        if f.type in ("int", "float"):
            ap.add_argument(f"--{f.name.replace('_', '-')}", type=int if f.type == "int" else
                            float, default=f.default, help=f"RobustnessParams.{f.name}")
    return ap


def main(argv: Sequence[str] | None = None) -> None:
    """Command line of ``benchmarks/bench_ellipsoid_robustness.py``."""
    args = _parser().parse_args(argv)
    overrides = {f.name: getattr(args, f.name) for f in dataclasses.fields(RobustnessParams)
                 if hasattr(args, f.name)}
    params = RobustnessParams(**overrides)
    t0 = time.perf_counter()

    def progress(done: int, total: int, label: str) -> None:
        print(f"\r{done}/{total} {label:<28}", end="", file=sys.stderr, flush=True)

    tty = sys.stderr.isatty()
    summary = write_curves(params, seeds=args.seeds, out_dir=args.out,
                           progress=progress if tty else None)
    if tty:
        print(file=sys.stderr)
    print(format_table(summary))
    print(f"\n{args.seeds} seeds, {params.points} points per cloud, "
          f"{time.perf_counter() - t0:.1f} s; wrote {args.out}/rows.csv, summary.csv, "
          f"robustness.png")


# ------------------------------------------------------------------------------ the runner


@dataclass(frozen=True, kw_only=True)
@validated(seeds=POSITIVE_INT, outlier_bar_fraction=UNIT)
class EllipsoidRobustnessConfig:
    """Configuration of the ``ellipsoid_robustness`` runner.

    Attributes
    ----------
    clouds : RobustnessParams
    seeds : int
        Clouds per level; seed ``s`` of the run uses cloud seeds ``s * 1000 + 0 .. seeds - 1``.
    outlier_bar_fraction : float
        The issue's claim checked by the run: at this outlier fraction and above (but below the
        breakdown at 50 %) the direct fit's median volume error exceeds MSAC's.
    """

    clouds: RobustnessParams = dataclasses.field(default_factory=RobustnessParams)
    seeds: int = 5
    outlier_bar_fraction: float = 0.1




def run(config: EllipsoidRobustnessConfig, ctx):  # noqa: ANN001, ANN201 - runner signature
    """Both curves, ``summary.csv``, ``rows.csv``, ``robustness.png`` and the report."""
    from scenarios.runner import RunOutcome

    seeds = [ctx.seed * 1000 + k for k in range(config.seeds)]
    rows = robustness_curves(None, seeds, config.clouds, ctx.progress)
    summary = summarise(rows)
    write_csv(rows, os.path.join(ctx.out_dir, "rows.csv"))
    write_csv(summary, os.path.join(ctx.out_dir, "summary.csv"))
    plot(summary, os.path.join(ctx.out_dir, "robustness.png"))
    by = {(s["curve"], s["level"], s["method"]): s for s in summary}
    metrics: dict = {"seeds": seeds, "curves": {}}
    for s in summary:
        metrics["curves"].setdefault(s["curve"], {}).setdefault(f"{s['level']:g}", {})[
            s["method"]] = {k: v for k, v in s.items()  # wall time is not a metric
                            if k not in ("curve", "level", "method", "median_time_s")}
    worse = [abs(by[("outliers", lv, "direct")]["median_pct"])
             > abs(by[("outliers", lv, "msac")]["median_pct"])
             for lv in config.clouds.outlier_fractions
             if config.outlier_bar_fraction <= lv < 0.5 and ("outliers", lv, "direct") in by]
    metrics["direct_worse_than_msac_with_outliers"] = bool(worse) and all(worse)
    report = ("Fitted-volume error (%) of the direct least-squares fit and MSAC on synthetic "
              "fruit clouds (Table 6.1's fruit A, 2 mm noise): (a) outliers, (b) visible part "
              "of the surface. Median [IQR] over the seeds.\n\n```\n" + format_table(summary)
              + "\n```")
    return RunOutcome(metrics, report, ["robustness.png"],
                      passed=metrics["direct_worse_than_msac_with_outliers"])


if __name__ == "__main__":
    main()
