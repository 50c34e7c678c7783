"""Runner ``field_segmentation``: chapter 4's experiments on the simulated pineapple field.

Frames come from :func:`sim.field.row_pass`: the robot's camera drives along some rows for
training and along other rows for testing, so no plant appears in both (4.3.1). The foreground
is chosen by ``targets``: ``plant`` (young plants against the ground, Experiment I), ``fruit``
(the fruit's skin, crown not included) or ``fruit+crown`` (Experiment II's two ground truths).
For each target the dictionary is shared, and one SVM (and CRF weight) is trained per
neighbourhood size ``N``; the report reproduces Fig. 4.6 (per-pixel accuracy against N, with
and without the CRF) and Table 4.1 (pixel accuracy, hits, misses and false alarms of the
proposed method with the CRF, the sparse-keypoint baseline and the colour baseline), with
overlays like Fig. 4.9.

Table 4.1's N is ``table_neighbours``, 4.3's N = 2, which 4.3.2 read off Fig. 4.6 ("the
classifier performs best with N = 2 and CRF post-processing"), i.e. the N of the best
per-pixel accuracy with the CRF. Fig. 4.6 here is measured on the test rows, so choosing from
it would tune on the test set; ``select_neighbours`` applies the same criterion to a row-wise
cross-validation inside the training rows instead (for data other than the chapter's). The
report gives every N's test figures (and the cross-validated accuracies when selecting).
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field, replace

import numpy as np

from algorithms.checks import UNIT, validated
from algorithms.segmentation.baselines import ColorBackprojection, SparseKeypoints
from algorithms.segmentation.dense import DenseSegmenter, SegmentationParams, image_features
from algorithms.segmentation.metrics import SegmentationScores, score_frames
from scenarios.config import ConfigError
from scenarios.runner import RunContext, RunOutcome, save_figure
from sim.field import FIELD_LABELS, FieldCameraParams, FieldParams

__all__ = ["FieldSegmentationConfig", "run"]

class Target(enum.StrEnum):
    """What the segmenter is trained to find (its foreground labels)."""

    PLANT = "plant"              # plants against the ground (4.3.1): leaves, crowns and fruit
    FRUIT = "fruit"              # the fruit's skin alone (4.3.2, Table 4.1)
    FRUIT_CROWN = "fruit+crown"  # the fruit with its crown

    @property
    def labels(self) -> tuple[str, ...]:
        """The :data:`sim.field.FIELD_LABELS` that make up the foreground."""
        return {Target.PLANT: ("plant", "crown", "fruit"), Target.FRUIT: ("fruit",),
                Target.FRUIT_CROWN: ("fruit", "crown")}[self]

#: Table 4.1, the proposed method (fractions)
TABLE_4_1 = {"pixel_accuracy": 0.97657, "hit_rate": 0.9667, "false_alarm_rate": 0.00645}


@dataclass(frozen=True, kw_only=True)
@validated(min_fruit_fraction=UNIT)
class FieldSegmentationConfig:
    """Configuration of the ``field_segmentation`` runner.

    Attributes
    ----------
    world : FieldParams
        The field (rows layout).
    camera : FieldCameraParams
        The robot's camera (720 x 480 at 25 fps by default, 4.3).
    train_rows, test_rows : list of int
        Disjoint rows (4.3.2 trains on rows 1, 2, 4, 5, 6 and tests on row 3).
    frames_per_row : int
        Frames taken from each training row's pass, ``stride`` video frames apart.
    test_frames_per_row : int or None
        Frames from each test row (default: ``frames_per_row``).
    min_fruit_fraction : float
        A fruit counts for hits and misses in a frame when at least this fraction of the frame's
        pixels show it (0.0005: 173 px at 720 x 480; slivers at the image edge are left out).
    stride : int
    targets : list of {'plant', 'fruit', 'fruit+crown'}
    neighbours : list of int
        The N of Fig. 4.6.
    table_neighbours : int
        The N of Table 4.1's proposed method (4.3: 2) unless ``select_neighbours``.
    select_neighbours : bool
        Instead choose Table 4.1's N among ``neighbours`` by the best out-of-fold per-pixel
        accuracy with the CRF (Fig. 4.6's criterion) in a cross-validation over ``cv_folds``
        groups of whole training rows (rows dealt round-robin); ties go to the smaller N.
        Off by default: on the simulated field it picked N = 1 for seed 2 (out-of-fold
        accuracies within 0.1 % of each other) and did not change the hits.
    cv_folds : int
    segmentation : SegmentationParams
    baselines : bool
        Also train and score the sparse-keypoint and colour baselines.
    overlays : int
        Test frames drawn in the Fig. 4.9 style figure.
    """

    world: FieldParams = field(default_factory=FieldParams)
    camera: FieldCameraParams = field(default_factory=FieldCameraParams)
    train_rows: list[int] = field(default_factory=lambda: [0, 1, 3])
    test_rows: list[int] = field(default_factory=lambda: [2])
    frames_per_row: int = 12
    test_frames_per_row: int | None = None
    min_fruit_fraction: float = 0.0005
    stride: int = 12
    targets: list[Target] = field(default_factory=lambda: [Target.FRUIT, Target.FRUIT_CROWN])
    neighbours: list[int] = field(default_factory=lambda: [0, 1, 2, 3])
    table_neighbours: int = 2
    select_neighbours: bool = False
    cv_folds: int = 2
    segmentation: SegmentationParams = field(default_factory=SegmentationParams)
    baselines: bool = True
    overlays: int = 3

    def __post_init__(self) -> None:
        if set(self.train_rows) & set(self.test_rows):
            raise ConfigError(f"train_rows and test_rows share rows "
                              f"{sorted(set(self.train_rows) & set(self.test_rows))}")
        if not self.train_rows or not self.test_rows:
            raise ConfigError("train_rows and test_rows must not be empty")
        if self.select_neighbours and not 2 <= self.cv_folds <= len(self.train_rows):
            raise ConfigError(f"cv_folds: expected 2 to {len(self.train_rows)} (the training "
                              f"rows), got {self.cv_folds}")
        if not self.select_neighbours and self.table_neighbours not in self.neighbours:
            raise ConfigError(f"table_neighbours {self.table_neighbours} must be one of "
                              f"neighbours {self.neighbours}")




def _foreground(labels: np.ndarray, target: Target) -> np.ndarray:
    ids = {n: i for i, n in enumerate(FIELD_LABELS)}
    return np.isin(labels, [ids[n] for n in target.labels])


def _frames(config: FieldSegmentationConfig, world: object, rows: list[int], ctx: RunContext,
            what: str, per_row: int) -> list:
    from sim.field import row_pass

    out = []
    for r in rows:
        for f in row_pass(world, r, config.camera, per_row,  # type: ignore
                          stride=config.stride):
            out.append(f)
            ctx.progress(len(out), len(rows) * per_row, f"render {what}")
    return out


def _scores(s: SegmentationScores) -> dict:
    return {"pixel_accuracy": s.pixel_accuracy, "hit_rate": s.hit_rate,
            "miss_rate": s.miss_rate, "false_alarm_rate": s.false_alarm_rate, "iou": s.iou,
            "fruits": s.fruits, "hits": s.hits, "frames": s.frames,
            "edge_fruits": s.edge_fruits, "edge_hits": s.edge_hits,
            "interior_fruits": s.interior_fruits, "interior_hits": s.interior_hits,
            "interior_hit_rate": s.interior_hit_rate}


def run(config: FieldSegmentationConfig, ctx: RunContext) -> RunOutcome:
    """Render, train, segment and tabulate (see the module docstring)."""
    from sim.field import build_field
    from sim.pineapple import FRUIT_LEAF_DELTA_E

    t0 = time.perf_counter()
    world = build_field(config.world, ctx.seeds.spawn(1)[0])
    try:
        train = _frames(config, world, config.train_rows, ctx, "training rows",
                        config.frames_per_row)
        test = _frames(config, world, config.test_rows, ctx, "test rows",
                       config.test_frames_per_row or config.frames_per_row)
    finally:
        world.close()
    ctx.timings["render_s"] = time.perf_counter() - t0
    p = config.segmentation
    t1 = time.perf_counter()
    feats_train = [image_features(f.rgb, p) for f in train]
    t2 = time.perf_counter()
    feats_test = [image_features(f.rgb, p) for f in test]
    ctx.timings["features_s_per_test_frame"] = (time.perf_counter() - t2) / len(test)
    ctx.timings["features_s"] = time.perf_counter() - t1
    metrics: dict = {"frames": {"train": len(train), "test": len(test)},
                     "rows": {"train": config.train_rows, "test": config.test_rows},
                     "fruit_leaf_delta_e76": FRUIT_LEAF_DELTA_E, "targets": {}}
    shared_dictionary = None
    lines: list[str] = []
    overlay_sets = []
    all_passed = []
    for ti, target in enumerate(config.targets):
        ytr = [_foreground(f.labels, target) for f in train]
        yte = [_foreground(f.labels, target) for f in test]
        inst = [f.plant_ids for f in test] if target is not Target.PLANT else None
        min_px = max(1, round(config.min_fruit_fraction * test[0].labels.size))

        def score(masks: list, yte: list = yte, inst: list | None = inst,
                  min_px: int = min_px) -> SegmentationScores:
            return score_frames(masks, yte, instances=inst, min_fruit_px=min_px)

        fig46: dict = {}
        results: dict = {}
        for n in config.neighbours:
            seg = DenseSegmenter(replace(p, neighbours=n))
            seg.centroids = shared_dictionary
            seg.fit([f.rgb for f in train], ytr, seed=ctx.seed + ti, features=feats_train)
            shared_dictionary = seg.centroids
            ts = time.perf_counter()
            res = [seg.predict(f.rgb, features=ft) for f, ft in zip(test, feats_test)]
            ctx.timings[f"{target}_N{n}_classify_s_per_frame"] = (time.perf_counter() - ts) \
                / len(test)
            with_crf = score([r.mask for r in res])
            without = score([r.svm_mask for r in res])
            fig46[str(n)] = {"svm": _scores(without), "svm_crf": _scores(with_crf),
                             "crf_weight": seg.crf_weight, "svm_c": seg.svm.c}
            results[n] = (with_crf, [r.mask for r in res])  # masks only: 4 N x all frames
            ctx.progress(config.neighbours.index(n) + 1, len(config.neighbours),
                         f"{target}: N")
        if config.select_neighbours:
            cv = _cross_validate_neighbours(config, train, feats_train, ytr, shared_dictionary,
                                            ctx.seed + ti, ctx)
            chosen = max(cv, key=lambda n: (cv[n], -n))
        else:
            cv, chosen = {}, config.table_neighbours
        best = results[chosen]
        table = {"proposed": _scores(best[0])}
        # each miss of the proposed method, to tell fruit cut by the frame from others
        table["proposed"]["missed"] = [
            {"frame": m.frame, "fruit": m.fruit, "visible_px": m.visible_px,
             "predicted_fraction": round(m.predicted_fraction, 4), "at_edge": m.at_edge}
            for m in best[0].misses]
        masks = {"proposed": best[1]}
        if config.baselines:
            sk = SparseKeypoints().fit([f.rgb for f in train], ytr, seed=ctx.seed)
            masks["sparse_keypoints"] = [sk.predict(f.rgb) for f in test]
            table["sparse_keypoints"] = _scores(score(masks["sparse_keypoints"]))
            col = ColorBackprojection().fit([f.rgb for f in train], ytr)
            masks["colour"] = [col.predict(f.rgb) for f in test]
            table["colour"] = _scores(score(masks["colour"]))
        target_metrics = {"fig_4_6": fig46, "table_4_1": table, "table_neighbours": chosen,
                          "cv_pixel_accuracy": {str(n): v for n, v in cv.items()}}
        if target is not Target.PLANT and config.baselines:
            pr, sk_ = table["proposed"], table["sparse_keypoints"]
            bars = {"pixel_accuracy": pr["pixel_accuracy"] >= TABLE_4_1["pixel_accuracy"],
                    "hit_rate": pr["hit_rate"] >= TABLE_4_1["hit_rate"],
                    "false_alarm_rate":
                        pr["false_alarm_rate"] <= TABLE_4_1["false_alarm_rate"],
                    "better_than_sparse": pr["pixel_accuracy"] > sk_["pixel_accuracy"]
                    and pr["hit_rate"] >= sk_["hit_rate"]
                    and pr["false_alarm_rate"] <= sk_["false_alarm_rate"]}
            target_metrics["bars"] = bars
            all_passed.append(all(bars.values()))
        metrics["targets"][target] = target_metrics
        lines += _report_target(target, fig46, table, chosen, cv)
        overlay_sets.append((target, test, yte, masks))
    plots = [_plot_fig46(ctx, metrics["targets"], config)]
    plots.append(_plot_overlays(ctx, overlay_sets, config.overlays))
    header = [f"Fruit-leaf colour distance (CIE76 Delta E*ab of the base colours): "
              f"{FRUIT_LEAF_DELTA_E:.1f}.", "",
              "Definitions: pixel accuracy = correctly labelled pixels / all pixels; a fruit "
              "seen in a frame (its visible pixels, by the simulator's fruit ids; at least "
              f"{100 * config.min_fruit_fraction:g} % of the frame) is hit when >= 50 % of its "
              "visible pixels are predicted fruit, missed otherwise; for the plant target each "
              "connected region of plant pixels counts; false alarms = predicted foreground "
              "pixels outside the truth, as a fraction of the frame, averaged over frames.",
              ""]
    return RunOutcome(metrics, "\n".join(header + lines), plots,
                      passed=all(all_passed) if all_passed else None)


def _pct(v: float) -> str:
    return "n/a" if v != v else f"{100 * v:.2f} %"


def _report_target(target: str, fig46: dict, table: dict, chosen: int, cv: dict
                   ) -> list[str]:
    cv_head = " CV accuracy (training rows) |" if cv else ""
    lines = [f"## Target `{target}`", "", "### Fig. 4.6: per-pixel accuracy against N (test "
             "rows)", "", f"| N | SVM | SVM + CRF | CRF weight | hits (SVM + CRF) |{cv_head}",
             "|---|---|---|---|---|" + ("---|" if cv else "")]
    for n, r in fig46.items():
        c = r["svm_crf"]
        cv_cell = f" {_pct(cv[int(n)])} |" if cv else ""
        lines.append(f"| {n} | {_pct(r['svm']['pixel_accuracy'])} | "
                     f"{_pct(c['pixel_accuracy'])} | {r['crf_weight']:g} | "
                     f"{c['hits']}/{c['fruits']} |{cv_cell}")
    how = ("chosen by the best cross-validated accuracy with the CRF inside the training "
           "rows" if cv else "fixed by the configuration (4.3: 2)")
    lines += ["", f"### Table 4.1 (proposed: N = {chosen} with CRF, {how})", "",
              "| method | pixel accuracy | hits | misses | false alarms |", "|---|---|---|---|---|"]
    for m, s in table.items():
        lines.append(f"| {m} | {_pct(s['pixel_accuracy'])} | {_pct(s['hit_rate'])} | "
                     f"{_pct(s['miss_rate'])} | {100 * s['false_alarm_rate']:.3f} % |")
    lines += ["| dissertation, proposed | 97.657 % | 96.67 % | 3.22 % | 0.645 % |",
              "| dissertation, Moonrinta et al. | 84.94 % | 90 % | 10 % | 0.887 % |", "",
              "Hits apart for fruit wholly inside the frame and fruit cut by the frame's edge "
              "(a visible pixel on its border); the hits above count both.", "",
              "| method | hits, inside the frame | hits, cut by the edge |", "|---|---|---|"]
    for m, s in table.items():
        lines.append(f"| {m} | {s['interior_hits']}/{s['interior_fruits']} "
                     f"({_pct(s['interior_hit_rate'])}) | {s['edge_hits']}/{s['edge_fruits']} |")
    lines.append("")
    missed = table["proposed"].get("missed", [])
    if missed:
        cut = sum(m["at_edge"] for m in missed)
        lines += [f"Misses of the proposed method: {len(missed)} ({cut} of them fruit cut by "
                  "the frame's edge).", "",
                  "| test frame | fruit id | visible px | predicted | cut by the frame edge |",
                  "|---|---|---|---|---|"]
        lines += [f"| {m['frame']} | {m['fruit']} | {m['visible_px']} | "
                  f"{100 * m['predicted_fraction']:.0f} % | {'yes' if m['at_edge'] else 'no'} |"
                  for m in missed]
        lines.append("")
    return lines


def _cross_validate_neighbours(config: FieldSegmentationConfig, train: list, feats: list,
                               truth: list, dictionary: np.ndarray, seed: int,
                               ctx: RunContext) -> dict[int, float]:
    """Out-of-fold per-pixel accuracy with the CRF of each N, folds of whole training rows."""
    folds = [set(config.train_rows[k::config.cv_folds]) for k in range(config.cv_folds)]
    rows = [f.row for f in train]
    out: dict[int, float] = {}
    for n in config.neighbours:
        pred: list = [None] * len(train)
        for k, held in enumerate(folds):
            fit_idx = [i for i, r in enumerate(rows) if r not in held]
            val_idx = [i for i, r in enumerate(rows) if r in held]
            seg = DenseSegmenter(replace(config.segmentation, neighbours=n))
            seg.centroids = dictionary
            seg.fit([train[i].rgb for i in fit_idx], [truth[i] for i in fit_idx], seed=seed,
                    features=[feats[i] for i in fit_idx])
            for i in val_idx:
                pred[i] = seg.predict(train[i].rgb, features=feats[i]).mask
            ctx.progress(config.neighbours.index(n) * len(folds) + k + 1,
                         len(config.neighbours) * len(folds), "cross-validating N")
        out[n] = score_frames(pred, truth).pixel_accuracy
    return out


def _plot_fig46(ctx: RunContext, targets: dict, config: FieldSegmentationConfig) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(targets), figsize=(5 * len(targets), 3.6), squeeze=False)
    for ax, (target, m) in zip(axes[0], targets.items()):
        ns = [int(n) for n in m["fig_4_6"]]
        for key, lab, c in (("svm", "SVM", "C0"), ("svm_crf", "SVM + CRF", "C3")):
            ax.plot(ns, [100 * m["fig_4_6"][str(n)][key]["pixel_accuracy"] for n in ns],
                    marker="o", color=c, label=lab)
        ax.set_xticks(ns)
        ax.set_xlabel("N (neighbouring superpixels, hops)")
        ax.set_ylabel("per-pixel accuracy [%]")
        ax.set_title(f"target: {target}")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "fig4_6.png")


def _plot_overlays(ctx: RunContext, sets: list, count: int) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from scenarios.commands.segment import overlay

    target, test, truth, masks = sets[0]
    idx = [i for i in range(len(test)) if truth[i].any()][:count] or list(range(min(count,
                                                                                   len(test))))
    fig, axes = plt.subplots(len(idx), len(masks), figsize=(4 * len(masks), 2.8 * len(idx)),
                             squeeze=False)
    for r, i in enumerate(idx):
        for c, (name, ms) in enumerate(masks.items()):
            axes[r][c].imshow(overlay(test[i].rgb, ms[i], truth[i]))
            axes[r][c].set_title(f"{name} (truth yellow)", fontsize=8)
            axes[r][c].axis("off")
    fig.suptitle(f"target {target}: as Fig. 4.9 / 4.10")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "overlays.png")
