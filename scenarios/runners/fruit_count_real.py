"""``fruit-count-real``: chapter 5's counting methods on real labelled images, k-fold.

Each labelled real set (default: the shared ACFR apples, ACFR mangoes and the MangoYOLO night
tile of ``../shared/data/fruit``, MANIFEST.md) is split into ``folds`` interleaved folds by file
name (image ``i`` of the sorted list is in fold ``i mod k``; fixed, so that every run and every
regime scores the same images). For each fold, models are made three ways and score the fold's
images, which none of them saw:

``sim``
    the testbed's default models: trained and calibrated on the synthetic calibration canopies
    only (:func:`scenarios.commands.count._default_models`);
``sim-dr``
    trained and tuned on the synthetic calibration canopies randomised over the statistics of
    the other folds' real images (:mod:`sim.fruit_domain`: exposure, lamp and fruit chroma,
    sharpness, noise, JPEG quality, each over the 5th-95th percentiles measured by
    :func:`algorithms.image_stats.image_statistics`; the fruit chroma reads the labels): domain
    randomisation with measured ranges, no real pixel trained on;
``real``
    trained and tuned on the other folds' labelled images (:func:`scenarios.commands.count_train
    .train_labelled`, as ``testbed count train`` does);
``both``
    trained and tuned on the synthetic calibration canopies and the other folds together.

The regimes side by side are the sim-to-real gap of chapter 5's methods. Every regime
sizes a real image with the scale rule of the training folds' labels (their median fruit length
against :data:`algorithms.counting.NATIVE_FRUIT_PX`); a set with ``folds: 0`` is scored by the
``sim`` regime only, sized by its own labels (the fruit lengths, nothing else). Detections are
matched to the labelled fruit one to one (:func:`algorithms.counting.evaluation.match_detections`:
centre on the fruit's drawn pixels or within the match radius); the figures are Table 5.4's
(sensitivity, FER, F1, R^2, % fruit predicted) and the mean absolute count error per image
(|machine - manual| / manual over the images with fruit). The simulated figure beside them is
the same statistics of the ``sim`` models on a simulated validation set.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from algorithms.checks import NON_NEGATIVE, NON_NEGATIVE_INT, POSITIVE_INT, validated
from scenarios.config import ConfigError
from scenarios.runner import RunContext, RunOutcome, save_figure

__all__ = ["FruitCountRealConfig", "RealCountSet", "count_error", "run"]

REGIMES = ("sim", "sim-dr", "real", "both")


@dataclass(frozen=True, kw_only=True)
@validated(folds=NON_NEGATIVE_INT)
class RealCountSet:
    """One labelled real image set.

    Attributes
    ----------
    name : str
    images, labels : str
        Image folder and label file or folder (:mod:`recordings.fruit_labels`), relative to the
        repository root unless absolute.
    label_format : str
        ``auto`` or a format of :data:`recordings.fruit_labels.FORMATS`.
    folds : int
        k of the k-fold split (>= 2), or 0: scored by the ``sim`` regime only.
    fruit : str
        What the fruit is (reported).
    """

    name: str
    images: str
    labels: str
    label_format: str = "auto"
    folds: int = 2
    fruit: str = "mango"

    def __post_init__(self) -> None:
        if self.folds == 1:
            raise ConfigError(f"sets.{self.name}.folds: expected 0 (score only) or >= 2, got 1")


def _shared_sets() -> list[RealCountSet]:
    root = "../shared/data/fruit"
    return [RealCountSet(name="acfr_apples", images=f"{root}/apple_acfr_seg/images",
                         labels=f"{root}/apple_acfr_seg/annotations", folds=2, fruit="apple"),
            RealCountSet(name="acfr_mangoes", images=f"{root}/mango_acfr_kipronokoech/images",
                         labels=f"{root}/mango_acfr_kipronokoech/annotations", folds=3),
            RealCountSet(name="mangoyolo_night", images=f"{root}/mango_night_mangoyolo/images",
                         labels=f"{root}/mango_night_mangoyolo/labels_yolo", folds=0)]


@dataclass(frozen=True, kw_only=True)
@validated(workers=POSITIVE_INT, sim_validation_images=NON_NEGATIVE_INT,
           calibration_passes=POSITIVE_INT, goal_sim_error=NON_NEGATIVE,
           goal_both_error=NON_NEGATIVE, goal_apple_error=NON_NEGATIVE)
class FruitCountRealConfig:
    """Configuration of ``fruit-count-real``.

    Attributes
    ----------
    sets : list of RealCountSet
    regimes : list of {"sim", "sim-dr", "real", "both"}
    methods : list of {"A", "B", "C", "D"}
    neighbour_candidates : list of int
        Method C's N for the ``real`` and ``both`` models (5.2.4: 1).
    calibrate : bool
        Tune the thresholds of the trained regimes on their training images (5.2.3); off keeps
        the chapter's values (small test runs).
    calibration_passes : int
        Passes of the threshold tuning (:func:`scenarios.runners.mango_counting.calibrate`).
    sim_calibration_images : int or None
        Synthetic calibration canopies of ``sim-dr`` and ``both`` (None: the set's default,
        20; rendered at seed 1 as the default models' set).
    sim_validation_set : str
        Simulated set (Table 5.1's names) scored by the ``sim`` models beside the real figures.
    sim_validation_images : int
        Its images (0: none).
    workers : int
        Folds trained in parallel (forked processes).
    goal_sim_error, goal_both_error, goal_apple_error : float
        The issue's goals on the mean absolute count error per image: real mangoes with
        simulation-only training, with the real labels added, ACFR apples trained on half.
    """

    sets: list[RealCountSet] = field(default_factory=_shared_sets)
    regimes: list[str] = field(default_factory=lambda: list(REGIMES))
    methods: list[str] = field(default_factory=lambda: ["A", "B", "C", "D"])
    neighbour_candidates: list[int] = field(default_factory=lambda: [1])
    calibrate: bool = True
    calibration_passes: int = 3
    sim_calibration_images: int | None = None
    sim_validation_set: str = "1"
    sim_validation_images: int = 6
    workers: int = 2
    goal_sim_error: float = 0.35
    goal_both_error: float = 0.20
    goal_apple_error: float = 0.15

    def __post_init__(self) -> None:
        bad = [r for r in self.regimes if r not in REGIMES]
        if bad or not self.regimes:
            raise ConfigError(f"regimes: expected some of {list(REGIMES)}, got {self.regimes}")
        bad = [m for m in self.methods if m not in ("A", "B", "C", "D")]
        if bad or not self.methods:
            raise ConfigError(f"methods: expected some of A, B, C, D, got {self.methods}")
        names = [s.name for s in self.sets]
        if len(set(names)) != len(names) or not names:
            raise ConfigError(f"sets: expected distinct names, got {names}")


def count_error(rows: list[dict]) -> float:
    """Mean over the images with fruit of |machine - manual| / manual (NaN when none has)."""
    e = [abs(r["machine"] - r["manual"]) / r["manual"] for r in rows if r["manual"] > 0]
    return float(np.mean(e)) if e else float("nan")


def _fold_of(n: int, folds: int) -> list[int]:
    return [i % folds for i in range(n)] if folds else [0] * n


def _with_scale(images: list, k: float) -> list:
    from dataclasses import replace

    from algorithms.counting import NATIVE_WIDTH_PX

    return [replace(im, scale=float(k * im.rgb.shape[1] / NATIVE_WIDTH_PX)) for im in images]


def _scale_rule(images: list, labels: list) -> float:
    from scenarios.commands.count_train import scale_per_width

    return scale_per_width([im.rgb.shape[1] for im in images], labels)


def _train_job(job: tuple[str, int, str]) -> dict:
    """Train one regime on the other folds of one set; score the fold."""
    from scenarios.commands.count_train import train_labelled
    from scenarios.parallel import shared

    data = shared()

    name, fold, regime = job
    d = data["sets"][name]
    config: FruitCountRealConfig = data["config"]
    train = [im for im, f in zip(d["images"], d["fold"]) if f != fold]
    labs = [lab for lab, f in zip(d["labels"], d["fold"]) if f != fold]
    k = _scale_rule(train, labs)
    train = _with_scale(train, k)
    ranges = None
    if regime == "both":
        train = list(data["sim_calibration"]) + train
    elif regime == "sim-dr":
        from algorithms.image_stats import image_statistics, summarise_statistics
        from sim.fruit_domain import ImageDomainRanges, randomise_images

        stats = summarise_statistics(
            image_statistics(im.rgb, im.fruit_ids > 0, lab.median_size_px(), q)
            for im, lab, q in zip(train, labs, [d["jpeg"][i] for i, f in enumerate(d["fold"])
                                                if f != fold]))
        ranges = ImageDomainRanges.from_statistics(stats)
        train = randomise_images(list(data["sim_calibration"]), ranges,
                                 data["seed"] * 1000 + fold)
    t0 = time.perf_counter()
    models, counting = train_labelled(
        train, config.methods, seed=data["seed"] + fold, calibrate=config.calibrate,
        counting={"neighbour_candidates": config.neighbour_candidates,
                  "calibration_passes": config.calibration_passes})
    train_s = time.perf_counter() - t0
    test = _with_scale([im for im, f in zip(d["images"], d["fold"]) if f == fold], k)
    return {"job": job, "train_s": train_s,
            "ranges": None if ranges is None else asdict(ranges),
            "rows": _score(test, models, counting, config.methods),
            "thresholds": {"A": asdict(counting.method_a), "B": asdict(counting.method_b),
                           "C": asdict(models["method_c_params"]) if "method_c_params" in models
                           else None}}


def _score(images: list, models: dict, counting: Any, methods: list[str]) -> dict[str, list]:
    from scenarios.runners.mango_counting import _evaluate, count_image

    out: dict[str, list] = {}
    for m in methods:
        rows = []
        for im in images:
            res = count_image(m, im.rgb, im.scale, models, counting)
            rows.append(_evaluate(im, res, counting)[0])
        out[m] = rows
    return out


def _stats(rows: list[dict]) -> dict[str, Any]:
    from algorithms.counting.evaluation import set_statistics

    return {**set_statistics(rows), "count_error": count_error(rows), "per_image": rows}


def run(config: FruitCountRealConfig, ctx: RunContext) -> RunOutcome:
    """Read the sets, train every regime on every fold, score, tabulate."""
    from recordings.fruit_labels import FruitLabelSource
    from recordings.image_masks import jpeg_quality, list_images
    from scenarios import repo_path
    from scenarios.commands.count import _default_models, models_config
    from scenarios.commands.count_train import labelled_images
    from scenarios.parallel import spawn_imap
    from sim.mango import image_set

    t0 = time.perf_counter()
    sets: dict[str, dict] = {}
    for s in config.sets:
        src = FruitLabelSource(repo_path(s.labels), s.label_format)
        files = list_images(repo_path(s.images))
        data = labelled_images(files, src, scale=1.0)  # sizes come per fold (_scale_rule)
        sets[s.name] = {"images": data.images, "labels": data.labels,
                        "jpeg": [jpeg_quality(f) for f in files],
                        "fold": _fold_of(len(files), s.folds), "spec": s,
                        "format": src.format, "weak": data.weak}
    ctx.timings["read_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim_models = _default_models(ctx.progress) if "sim" in config.regimes else None
    ctx.timings["default_models_s"] = time.perf_counter() - t0
    sim_counting = models_config(sim_models) if sim_models else None
    sim_cal = image_set("calibration", 1, config.sim_calibration_images) \
        if {"both", "sim-dr"} & set(config.regimes) else []

    results: dict[tuple[str, str], dict[str, list]] = {}
    folds_info: dict[str, list[dict]] = {}
    for name, d in sets.items():
        spec: RealCountSet = d["spec"]
        folds_info[name] = []
        for fold in range(max(spec.folds, 1)):
            test_idx = [i for i, f in enumerate(d["fold"]) if f == fold]
            train_idx = [i for i, f in enumerate(d["fold"]) if f != fold] if spec.folds else \
                list(range(len(d["images"])))
            k = _scale_rule([d["images"][i] for i in train_idx],
                            [d["labels"][i] for i in train_idx])
            folds_info[name].append({
                "fold": fold, "scale_per_width": k,
                "trained_on": [d["images"][i].name for i in train_idx] if spec.folds else [],
                "sized_by": "other folds' labels" if spec.folds else "its own labels (sizes)",
                "scored": [d["images"][i].name for i in test_idx]})
            if sim_models is not None:
                test = _with_scale([d["images"][i] for i in test_idx], k)
                rows = _score(test, sim_models, sim_counting, config.methods)
                for m, r in rows.items():
                    results.setdefault((name, "sim"), {}).setdefault(m, []).extend(r)

    data = {"sets": sets, "config": config, "sim_calibration": sim_cal, "seed": ctx.seed}
    jobs = [(name, fold, regime) for name, d in sets.items() for fold in range(d["spec"].folds)
            for regime in config.regimes if regime != "sim"]
    t0 = time.perf_counter()
    for i, r in enumerate(spawn_imap(_train_job, jobs, config.workers, shared=data)):
        name, fold, regime = r["job"]
        for m, rows in r["rows"].items():
            results.setdefault((name, regime), {}).setdefault(m, []).extend(rows)
        ctx.timings[f"train_{name}_fold{fold}_{regime}_s"] = r["train_s"]
        folds_info[name][fold].setdefault("thresholds", {})[regime] = r["thresholds"]
        if r["ranges"] is not None:
            folds_info[name][fold]["randomisation_ranges"] = r["ranges"]
        ctx.progress(i + 1, len(jobs), "training folds")
    ctx.timings["train_and_score_s"] = time.perf_counter() - t0

    metrics: dict[str, Any] = {"sets": {}, "folds": folds_info}
    for name, d in sets.items():
        spec = d["spec"]
        metrics["sets"][name] = {
            "fruit": spec.fruit, "images": len(d["images"]), "folds": spec.folds,
            "labelled_fruit": int(sum(im.true_count for im in d["images"])),
            "label_format": d["format"], "weak_pixel_labels": d["weak"],
            "regimes": {regime: {m: _stats(rows) for m, rows in by_m.items()}
                        for (n, regime), by_m in results.items() if n == name}}
    if sim_models is not None and config.sim_validation_images:
        val = image_set(config.sim_validation_set, 1, config.sim_validation_images)
        rows = _score(val, sim_models, sim_counting, config.methods)
        metrics["simulated"] = {"set": config.sim_validation_set, "images": len(val),
                                "methods": {m: _stats(r) for m, r in rows.items()}}
    metrics["goals"] = _goals(metrics, config)
    plots = [_plot(ctx, metrics, config)]
    goals = metrics["goals"]
    return RunOutcome(metrics, _report(metrics, config), plots,
                      passed=all(g["ok"] for g in goals.values()) if goals else None)


def _pooled_best(metrics: dict, fruit: str, regimes: tuple[str, ...]
                 ) -> tuple[float, str] | None:
    """The best (regime, method) by the count error over every image of that fruit's sets.

    Images are pooled over the sets that have the regime (a goal holds over the user's real
    images, not on the easiest set; a set scored by ``sim`` only is not in ``both``'s pool).
    """
    best = None
    for regime in regimes:
        sets = [s for s in metrics["sets"].values() if s["fruit"] == fruit
                and regime in s["regimes"]]
        methods = set.intersection(*[set(s["regimes"][regime]) for s in sets]) \
            if sets else set()
        for m in sorted(methods):
            rows = [r for s in sets for r in s["regimes"][regime][m]["per_image"]]
            e = count_error(rows)
            if e == e and (best is None or e < best[0]):
                best = (e, f"{regime}.{m} ({len(rows)} images)")
    return best


def _goals(metrics: dict, config: FruitCountRealConfig) -> dict[str, dict]:
    """Each goal with the best method's figure over every scored image of that fruit."""
    out = {}
    for key, fruit, regimes, bar in (
            ("mango_sim_only", "mango", ("sim", "sim-dr"), config.goal_sim_error),
            ("mango_with_real", "mango", ("both",), config.goal_both_error),
            ("apple_real", "apple", ("real",), config.goal_apple_error)):
        best = _pooled_best(metrics, fruit, regimes)
        if best is not None:
            out[key] = {"bar": bar, "best": best[0], "by": best[1], "ok": bool(best[0] <= bar)}
    return out


def _pct(v: float) -> str:
    return "n/a" if v != v else f"{100 * v:.1f}"


def _report(metrics: dict, config: FruitCountRealConfig) -> str:
    lines = ["## Counting on real labelled images", "",
             "Scored images are never among the images a model was trained or tuned on "
             "(k-fold by file name; the folds are listed in `metrics.json` under `folds`). "
             "`sim`: default models from the synthetic calibration canopies only; `sim-dr`: "
             "the same canopies randomised over the other folds' measured image statistics "
             "(no real pixel trained on); `real`: trained and tuned on the other folds; `both`: "
             "synthetic canopies and the other folds together. Count error: mean over images "
             "of |machine - manual| / manual.",
             ""]
    for name, s in metrics["sets"].items():
        lines += [f"### {name} ({s['fruit']}, {s['images']} images, {s['labelled_fruit']} "
                  f"labelled fruit, {s['label_format']} labels"
                  f"{', weak pixel labels' if s['weak_pixel_labels'] else ''}, "
                  f"{s['folds'] or 'no'} folds)", "",
                  "| regime | method | sensitivity % | FER % | F1 | % fruit predicted | R^2 | "
                  "count error % |", "|---|---|---|---|---|---|---|---|"]
        for regime, by_m in s["regimes"].items():
            for m, st in by_m.items():
                lines.append(f"| {regime} | {m} | {_pct(st['sensitivity'])} | {_pct(st['fer'])} "
                             f"| {st['f1']:.2f} | {_pct(st['fruit_predicted'])} | "
                             f"{st['r2']:.2f} | {_pct(st['count_error'])} |")
        lines.append("")
    if "simulated" in metrics:
        sim = metrics["simulated"]
        lines += [f"### Simulated beside real: `sim` models on simulated set {sim['set']} "
                  f"({sim['images']} images)", "",
                  "| method | F1 sim | count error sim % | " + " | ".join(
                      f"F1 {n} | count error {n} %" for n in metrics["sets"]) + " |",
                  "|---|---|---|" + "---|---|" * len(metrics["sets"])]
        for m, st in sim["methods"].items():
            cells = []
            for s in metrics["sets"].values():
                r = s["regimes"].get("sim", {}).get(m)
                cells.append(f"{r['f1']:.2f} | {_pct(r['count_error'])}" if r else "n/a | n/a")
            lines.append(f"| {m} | {st['f1']:.2f} | {_pct(st['count_error'])} | "
                         + " | ".join(cells) + " |")
        lines.append("")
    lines += ["### Goals (mean absolute count error per image over every scored image of the "
              "fruit, best regime and method)", "",
              "| goal | bar % | best % | method | met |", "|---|---|---|---|---|"]
    for k, g in metrics["goals"].items():
        lines.append(f"| {k} | {_pct(g['bar'])} | {_pct(g['best'])} | {g['by']} | "
                     f"{'yes' if g['ok'] else 'no'} |")
    return "\n".join(lines) + "\n"


def _plot(ctx: RunContext, metrics: dict, config: FruitCountRealConfig) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(metrics["sets"])
    fig, axes = plt.subplots(1, len(names), figsize=(4.5 * len(names), 3.6), squeeze=False)
    for ax, name in zip(axes[0], names):
        regimes = metrics["sets"][name]["regimes"]
        width = 0.8 / max(len(regimes), 1)
        for j, (regime, by_m) in enumerate(regimes.items()):
            xs = np.arange(len(config.methods)) + j * width
            ax.bar(xs, [100 * by_m[m]["count_error"] if m in by_m else np.nan
                        for m in config.methods], width, label=regime)
        ax.set_xticks(np.arange(len(config.methods)) + 0.4 - width / 2, config.methods)
        ax.set_title(name)
        ax.set_ylabel("count error per image (%)")
        ax.legend()
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "count_error_by_regime.png")
