"""``fruit-segment-real``: chapter 4's dense segmentation on real labelled images, k-fold.

Each labelled real set (default: the shared conveyor pineapples with their VIA polygons, the
ACFR apples with their per-pixel label images, the MangoNet day trees with their masks;
``../shared/data/fruit/MANIFEST.md``) is split into ``folds`` interleaved folds by file name
(image ``i`` of the sorted list is in fold ``i mod k``: fixed, so that every run scores the same
images). For each fold the segmenter (:class:`algorithms.segmentation.dense.DenseSegmenter`)
with the chapter's parameters (``dense``, 4.2), the same with our additions for real images
(``dense_real``: :func:`algorithms.segmentation.dense.real_image_params`, the settings
``testbed segment train`` uses) and the chapter's colour baseline (Fig. 4.1's CIELAB
back-projection) are trained on the other folds and predict the fold's images, which none of
them saw. The additions were chosen on the pineapples ``i mod 4`` in {0, 1, 2}; the figures on
the pineapples ``i mod 4 = 3`` (``untouched``), never scored while choosing, are reported
apart. Images whose longer side exceeds ``max_side`` are downscaled first (and their masks with
them), as ``testbed segment train --max-side`` does.

The figures are Table 4.1's: pixel accuracy, hit rate (a fruit is hit when most of its pixels
are predicted fruit), miss rate and false-alarm rate (predicted fruit pixels outside the truth,
per frame), with the seconds per frame of each method; the report lists which images trained
and which scored. The simulated figure beside them is Table 4.1 of ``field-mature-rows``
(``docs/results/segmentation.md``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from algorithms.checks import NON_NEGATIVE_INT, POSITIVE_INT, UNIT, validated
from algorithms.segmentation.dense import SegmentationParams, real_image_params
from scenarios.config import ConfigError
from scenarios.runner import RunContext, RunOutcome

__all__ = ["FruitSegmentRealConfig", "RealSegmentSet", "run"]


@dataclass(frozen=True, kw_only=True)
@validated(folds=POSITIVE_INT)
class RealSegmentSet:
    """One labelled real image set.

    Attributes
    ----------
    name : str
    images, masks : str
        Image folder and mask folder or VIA file (:mod:`recordings.image_masks`), relative to
        the repository root unless absolute.
    mask_color : list of int or None
        RGB of the fruit in colour-coded label images (ACFR: 128, 0, 0).
    folds : int
        k of the k-fold split (>= 2).
    fruit : str
    """

    name: str
    images: str
    masks: str
    mask_color: list[int] | None = None
    folds: int = 3
    fruit: str = "pineapple"

    def __post_init__(self) -> None:
        if self.folds < 2:
            raise ConfigError(f"sets.{self.name}.folds: expected >= 2, got {self.folds}")


def _shared_sets() -> list[RealSegmentSet]:
    root = "../shared/data/fruit"
    pine = f"{root}/pineapple_conveyor_measure-pineapple/train"
    return [RealSegmentSet(name="pineapple_conveyor", images=pine,
                           masks=f"{pine}/via_export_PineTrain112images_200928.json", folds=3),
            RealSegmentSet(name="acfr_apples", images=f"{root}/apple_acfr_seg/images",
                           masks=f"{root}/apple_acfr_seg/segmentations",
                           mask_color=[128, 0, 0], folds=3, fruit="apple"),
            RealSegmentSet(name="mangonet_day", images=f"{root}/mango_day_mangonet/images",
                           masks=f"{root}/mango_day_mangonet/masks", folds=2, fruit="mango")]


def _segmentation() -> SegmentationParams:
    return SegmentationParams()


@dataclass(frozen=True, kw_only=True)
@validated(max_side=POSITIVE_INT, workers=POSITIVE_INT, max_images=NON_NEGATIVE_INT,
           goal_accuracy=UNIT, goal_false_alarm=UNIT)
class FruitSegmentRealConfig:
    """Configuration of ``fruit-segment-real``.

    Attributes
    ----------
    sets : list of RealSegmentSet
    segmentation : SegmentationParams
        4.2's method with its defaults (quick-shift, N = 2, CRF): method ``dense``.
    real_segmentation : SegmentationParams or None
        Method ``dense_real``: 4.2 with our additions for real images
        (:func:`~algorithms.segmentation.dense.real_image_params`); None leaves it out. Its
        superpixels and dense SIFT must be those of ``segmentation`` (the two share them).
    untouched : list of int
        ``[k, r]``: the images ``i mod k = r`` of a pineapple set were never scored while the
        additions were chosen; their figures are reported apart (``[]``: none).
    max_side : int
        Longer side the images are downscaled to (720: the chapter's 720 x 480 frames).
    max_images : int
        Images per set at most (the first in name order; 0: all).
    baseline : bool
        Score the colour back-projection baseline too.
    workers : int
        Folds trained in parallel (spawned processes).
    goal_accuracy, goal_false_alarm : float
        The issue's goals on real pineapples: pixel accuracy >= 97.66 % (the chapter's) and
        false alarms <= 1 %.
    """

    sets: list[RealSegmentSet] = field(default_factory=_shared_sets)
    segmentation: SegmentationParams = field(default_factory=_segmentation)
    real_segmentation: SegmentationParams | None = field(default_factory=real_image_params)
    untouched: list[int] = field(default_factory=lambda: [4, 3])
    max_side: int = 720
    max_images: int = 0
    baseline: bool = True
    workers: int = 2
    goal_accuracy: float = 0.9766
    goal_false_alarm: float = 0.01

    def __post_init__(self) -> None:
        names = [s.name for s in self.sets]
        if len(set(names)) != len(names) or not names:
            raise ConfigError(f"sets: expected distinct names, got {names}")
        r = self.real_segmentation
        if r is not None and (r.superpixels != self.segmentation.superpixels
                              or r.sift != self.segmentation.sift):
            raise ConfigError("real_segmentation: its superpixels and sift must equal "
                              "segmentation's (the two methods share them)")
        if self.untouched and not (len(self.untouched) == 2
                                   and 0 <= self.untouched[1] < self.untouched[0]):
            raise ConfigError(f"untouched: expected [k, r] with 0 <= r < k, or [], got "
                              f"{self.untouched}")


def _fold_job(job: tuple[str, int]) -> dict:
    """Train on the other folds of one set, predict the fold."""
    from algorithms.segmentation.baselines import ColorBackprojection
    from algorithms.segmentation.dense import DenseSegmenter, image_features
    from scenarios.parallel import shared

    data = shared()

    name, fold = job
    d = data["sets"][name]
    config: FruitSegmentRealConfig = data["config"]
    k = d["spec"].folds
    train = [i for i in range(len(d["rgb"])) if i % k != fold]
    test = [i for i in range(len(d["rgb"])) if i % k == fold]
    t0 = time.perf_counter()
    feats = [image_features(d["rgb"][i], config.segmentation) for i in train]
    methods: dict[str, Any] = {}
    for name, params in (("dense", config.segmentation),
                         ("dense_real", config.real_segmentation)):
        if params is not None:
            seg = DenseSegmenter(params).fit([d["rgb"][i] for i in train],
                                             [d["mask"][i] for i in train],
                                             seed=data["seed"] + fold, features=feats)
            methods[name] = lambda rgb, seg=seg: seg.predict(rgb).mask
    out: dict[str, Any] = {"job": job, "train_s": time.perf_counter() - t0, "pred": {},
                           "seconds": {}}
    if config.baseline:
        col = ColorBackprojection().fit([d["rgb"][i] for i in train],
                                        [d["mask"][i] for i in train])
        methods["colour"] = col.predict
    for m, predict in methods.items():
        preds, times = [], []
        for i in test:
            t1 = time.perf_counter()
            preds.append(np.asarray(predict(d["rgb"][i]), bool))
            times.append(time.perf_counter() - t1)
        out["pred"][m] = preds
        out["seconds"][m] = times
    out["test"] = test
    return out


def _load(spec: RealSegmentSet, config: FruitSegmentRealConfig) -> dict[str, Any]:
    import cv2

    from recordings.image_masks import read_image_masks
    from scenarios import repo_path

    rgbs, masks, names = [], [], []
    for li in read_image_masks(repo_path(spec.images), repo_path(spec.masks),
                               color=spec.mask_color, colour_images=True):
        if config.max_images and len(rgbs) >= config.max_images:
            break
        rgb, m = li.rgb, li.mask
        if max(rgb.shape[:2]) > config.max_side:
            s = config.max_side / max(rgb.shape[:2])
            size = (round(rgb.shape[1] * s), round(rgb.shape[0] * s))
            rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
            m = cv2.resize(m.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
        rgbs.append(rgb)
        masks.append(m)
        names.append(li.path.name)
    if len(rgbs) < spec.folds:
        raise ConfigError(f"sets.{spec.name}: {len(rgbs)} images for {spec.folds} folds")
    return {"rgb": rgbs, "mask": masks, "names": names, "spec": spec}


def run(config: FruitSegmentRealConfig, ctx: RunContext) -> RunOutcome:
    """Read the sets, train and predict every fold, score, tabulate."""
    from scenarios.parallel import spawn_imap

    t0 = time.perf_counter()
    sets = {s.name: _load(s, config) for s in config.sets}
    ctx.timings["read_s"] = time.perf_counter() - t0
    jobs = [(name, f) for name, d in sets.items() for f in range(d["spec"].folds)]
    preds: dict[str, dict[str, dict[int, np.ndarray]]] = {n: {} for n in sets}
    seconds: dict[str, dict[str, list[float]]] = {n: {} for n in sets}
    folds: dict[str, list[dict]] = {n: [] for n in sets}
    t0 = time.perf_counter()
    results = spawn_imap(_fold_job, jobs, config.workers,
                         shared={"sets": sets, "config": config, "seed": ctx.seed})
    for j, r in enumerate(results):
        name, fold = r["job"]
        d = sets[name]
        for m, ps in r["pred"].items():
            for i, p in zip(r["test"], ps):
                preds[name].setdefault(m, {})[i] = p
            seconds[name].setdefault(m, []).extend(r["seconds"][m])
        ctx.timings[f"train_{name}_fold{fold}_s"] = r["train_s"]
        folds[name].append({"fold": fold, "scored": [d["names"][i] for i in r["test"]],
                            "trained_on": [d["names"][i] for i in range(len(d["rgb"]))
                                           if i not in r["test"]]})
        ctx.progress(j + 1, len(jobs), "training folds")
    ctx.timings["train_and_predict_s"] = time.perf_counter() - t0
    metrics: dict[str, Any] = {"sets": {}, "folds": folds}
    for name, d in sets.items():
        spec = d["spec"]
        idx = list(range(len(d["rgb"])))
        entry: dict[str, Any] = {"fruit": spec.fruit, "images": len(idx), "folds": spec.folds,
                                 "size": list(d["rgb"][0].shape[:2]), "methods": {}}
        untouched = [i for i in idx if config.untouched and spec.fruit == "pineapple"
                     and i % config.untouched[0] == config.untouched[1]]
        if untouched:
            entry["untouched"] = {"images": [d["names"][i] for i in untouched], "methods": {}}
        for m, by_i in preds[name].items():
            entry["methods"][m] = _scores([by_i[i] for i in idx], [d["mask"][i] for i in idx])
            if untouched:
                entry["untouched"]["methods"][m] = _scores(
                    [by_i[i] for i in untouched], [d["mask"][i] for i in untouched])
            ctx.timings[f"{name}_{m}_s_per_frame"] = float(np.median(seconds[name][m]))
        metrics["sets"][name] = entry
    goals = {}
    pine = [e for e in metrics["sets"].values() if e["fruit"] == "pineapple"]
    best = next((m for m in ("dense_real", "dense") if pine and m in pine[0]["methods"]), None)
    if best is not None:
        st = pine[0].get("untouched", pine[0])["methods"][best]
        goals = {"pineapple_accuracy": {"bar": config.goal_accuracy,
                                        "value": st["pixel_accuracy"],
                                        "ok": bool(st["pixel_accuracy"] >= config.goal_accuracy)},
                 "pineapple_false_alarm": {
                     "bar": config.goal_false_alarm, "value": st["false_alarm_rate"],
                     "ok": bool(st["false_alarm_rate"] <= config.goal_false_alarm)}}
        for g in goals.values():
            g["method"] = best
            g["images"] = "untouched" if "untouched" in pine[0] else "all"
    metrics["goals"] = goals
    return RunOutcome(metrics, _report(metrics, ctx.timings), [],
                      passed=all(g["ok"] for g in goals.values()) if goals else None)


def _scores(preds: list[np.ndarray], masks: list[np.ndarray]) -> dict[str, Any]:
    """Table 4.1's figures of some predictions."""
    from algorithms.segmentation.metrics import score_frames

    s = score_frames(preds, masks)
    return {"pixel_accuracy": s.pixel_accuracy, "hit_rate": s.hit_rate,
            "miss_rate": s.miss_rate, "false_alarm_rate": s.false_alarm_rate,
            "iou": s.iou, "fruits": s.fruits}


def _pct(v: float) -> str:
    return "n/a" if v != v else f"{100 * v:.2f}"


def _report(metrics: dict, timings: dict[str, float]) -> str:
    lines = ["## Segmentation on real labelled images", "",
             "k-fold by file name: each image is predicted by models trained on the other folds "
             "only (the folds are listed in `metrics.json` under `folds`). `dense`: chapter 4's "
             "method (4.2); `dense_real`: the same with our additions for real images (own "
             "histogram, colour words, non-fruit training samples near fruit; "
             "`real_image_params`), what `testbed segment train` uses; `colour`: Fig. 4.1's "
             "CIELAB back-projection baseline. The simulated "
             "figure of the same method is Table 4.1 of `field-mature-rows` "
             "(docs/results/segmentation.md).", "",
             "| set | fruit | images (folds) | size | method | pixel accuracy % | hits % | "
             "misses % | false alarms % | IoU | s per frame |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, e in metrics["sets"].items():
        rows = [("", e["images"], e["methods"])]
        if "untouched" in e:
            rows.append((" (untouched)", len(e["untouched"]["images"]),
                         e["untouched"]["methods"]))
        for label, n, methods in rows:
            for m, st in methods.items():
                lines.append(f"| {name}{label} | {e['fruit']} | {n} ({e['folds']}) | "
                             f"{e['size'][1]}x{e['size'][0]} | {m} | "
                             f"{_pct(st['pixel_accuracy'])} | {_pct(st['hit_rate'])} | "
                             f"{_pct(st['miss_rate'])} | {_pct(st['false_alarm_rate'])} | "
                             f"{st['iou']:.3f} | {timings[f'{name}_{m}_s_per_frame']:.2f} |")
    if any("untouched" in e for e in metrics["sets"].values()):
        lines += ["", "*(untouched)*: the images of the set never scored while the additions "
                  "of `dense_real` were chosen (`untouched` in the configuration); the other "
                  "rows include the images they were chosen on."]
    if metrics["goals"]:
        lines += ["", "| goal | method | images | bar % | measured % | met |",
                  "|---|---|---|---|---|---|"]
        for k, g in metrics["goals"].items():
            lines.append(f"| {k} | {g['method']} | {g['images']} | {_pct(g['bar'])} | "
                         f"{_pct(g['value'])} | {'yes' if g['ok'] else 'no'} |")
    return "\n".join(lines) + "\n"
