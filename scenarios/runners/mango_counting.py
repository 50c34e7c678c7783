"""Runner ``mango_counting``: chapter 5's methods A-D on the simulated night canopies.

The calibration set (:func:`sim.mango.image_set`) trains method B's KNN pixel classifier and
method C's dense segmenter and fixes C's Cb threshold; nothing is tuned on a validation set
(5.2.5). Every set of Table 5.1's mirror is then counted by every method; detections are matched
one-to-one to the truth's counted fruit (:func:`algorithms.counting.evaluation.match_detections`:
a detection and a counted fruit may pair when the detection's centre lies on the fruit's visible
pixels or within ``match_distance_px`` (at the native 4752 px width, scaled) of its centre; the
Hungarian assignment minimises the total centre distance; the rest are FP and FN). The report
gives Table 5.4 per set and method (sensitivity, FER, F1, R^2, slope and RMSE of the regression
of manual on machine count, % fruit predicted), Fig. 5.3's scatter plots with regression lines,
and a Table 5.5-style breakdown of error causes that the truth attributes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from algorithms.checks import NON_NEGATIVE, POSITIVE, UNIT, validated
from algorithms.counting.method_a import MethodAParams
from algorithms.counting.method_b import MethodBParams
from algorithms.counting.method_c import MethodCParams
from algorithms.errors import ValidationError
from algorithms.segmentation.dense import SegmentationParams
from scenarios.config import ConfigError
from scenarios.runner import RunContext, RunOutcome, save_figure
from sim.mango import MangoImagingParams

__all__ = ["MangoCountingConfig", "run"]

METHODS = ("A", "B", "C", "D")


def _segmentation() -> SegmentationParams:
    # 5.2.4: Qureshi et al.'s parameters with one neighbouring superpixel
    return SegmentationParams(neighbours=1, dictionary_descriptors=200_000)


@dataclass(frozen=True, kw_only=True)
@validated(match_distance_px=POSITIVE, bar_count_range=NON_NEGATIVE, bar_f1=UNIT)
class MangoCountingConfig:
    """Configuration of the ``mango_counting`` runner.

    Attributes
    ----------
    sets : list of str
        Validation sets of Table 5.1 to count (the calibration set is always counted too).
    images_per_set : int or None
        Images rendered per set (None: :mod:`sim.mango`'s per-set default).
    calibration_images : int or None
    imaging : MangoImagingParams
        Image size (default 1188 x 792, a quarter of the 4752 x 3168 camera), lamps' exposure
        and the counting rule of the truth (:mod:`sim.mango`).
    methods : list of {"A", "B", "C", "D"}
    method_a, method_b, method_c : parameters of the methods (A and B are then tuned on the
        calibration set, :func:`calibrate`, when ``calibrate`` is on)
    method_a_d : MethodAParams or None
        Method A's parameters inside method D (tuned separately on C-masked calibration images;
        None: ``method_a``).
    calibrate : bool
    count_bias_weight, count_tolerance : float
        The calibration's objective (:func:`calibration_score`): the count F1 on the
        calibration set, less ``count_bias_weight`` times the log-ratio of machine to manual
        count beyond ``count_tolerance`` (10 %: the chapter's B and C counted 89-101 % of the
        fruit). ``count_bias_weight = 0``: the F1 alone.
    calibration_passes : int
        Most passes of the coordinate ascent of :func:`calibrate` (it stops earlier when a
        pass changes nothing).
    segmentation : SegmentationParams
        Method C's segmenter (5.2.4: N = 1, CRF on).
    neighbour_candidates : list of int
        Neighbourhood sizes N tried for method C's histograms; the one with the best count F1
        in a two-fold cross-validation inside the calibration set is kept. 5.2.4 chose N = 1
        "taking into consideration the size of the fruit in the Calibration Set images"; the
        simulated fruit are smaller (about 25 x 17 px at 720 x 480).
    match_distance_px : float
        Matching radius at the native 4752-px width (scaled to the rendered size).
    bar_sets : list of str
        The issue's bar: on these sets methods B and C count within ``bar_count_range`` of the
        true count with F1 >= ``bar_f1``.
    bar_count_range : (float, float)
    bar_f1 : float
    """

    sets: list[str] = field(default_factory=lambda: ["0", "1", "2", "3", "3A", "3B", "4",
                                                     "4A"])
    images_per_set: int | None = None
    calibration_images: int | None = None
    imaging: MangoImagingParams = field(default_factory=MangoImagingParams)
    methods: list[str] = field(default_factory=lambda: list(METHODS))
    method_a: MethodAParams = field(default_factory=MethodAParams)
    method_b: MethodBParams = field(default_factory=MethodBParams)
    method_c: MethodCParams = field(default_factory=MethodCParams)
    method_a_d: MethodAParams | None = None
    calibrate: bool = True
    calibration_passes: int = 3
    count_bias_weight: float = 1.0
    count_tolerance: float = 0.10
    segmentation: SegmentationParams = field(default_factory=_segmentation)
    neighbour_candidates: list[int] = field(default_factory=lambda: [1, 0])
    match_distance_px: float = 200.0
    bar_sets: list[str] = field(default_factory=lambda: ["0", "1", "2"])
    bar_count_range: tuple[float, float] = (0.85, 1.15)
    bar_f1: float = 0.68

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in METHODS]
        if bad or not self.methods:
            raise ConfigError(f"methods: expected some of {list(METHODS)}, got {self.methods}")
        if not self.count_bias_weight >= 0 or not self.count_tolerance >= 0:
            raise ConfigError(f"count_bias_weight, count_tolerance: expected >= 0, got "
                              f"{self.count_bias_weight}, {self.count_tolerance}")
        if self.calibration_passes < 1:
            raise ConfigError(f"calibration_passes: expected >= 1, got {self.calibration_passes}")




def train_models(calibration: list, config: MangoCountingConfig, seed: int,
                 progress=None) -> dict:  # noqa: ANN001
    """Method B's classifier, and method C's segmenter and Cb threshold when C or D is run."""
    import cv2

    from algorithms.counting.method_b import MethodB
    from algorithms.counting.method_c import calibrate_cb_threshold
    from algorithms.segmentation.dense import DenseSegmenter, image_features
    from sim.mango import MANGO_CLASSES

    fruit, wood = MANGO_CLASSES.index("fruit"), MANGO_CLASSES.index("wood")
    models: dict = {}
    t0 = time.perf_counter()
    models["B"] = MethodB(config.method_b).fit(
        [im.rgb for im in calibration], [im.classes == fruit for im in calibration],
        [im.classes == wood for im in calibration], [im.scale for im in calibration],
        rng=np.random.default_rng(seed))
    models["train_b_s"] = time.perf_counter() - t0
    models["train_c_s"] = 0.0
    if not {"C", "D"} & set(config.methods):
        return models  # method C's segmenter is needed by C and D only
    pc = config.method_c
    t0 = time.perf_counter()
    small = [cv2.resize(im.rgb, (pc.width, pc.height), interpolation=cv2.INTER_AREA)
             for im in calibration]
    masks = [cv2.resize((im.classes == fruit).astype(np.uint8), (pc.width, pc.height),
                        interpolation=cv2.INTER_NEAREST).astype(bool) for im in calibration]
    feats = []
    for i, s in enumerate(small):
        feats.append(image_features(s, config.segmentation))
        if progress:
            progress(i + 1, len(small), "method C features")
    from dataclasses import replace

    from algorithms.counting.method_c import count_method_c

    def fit_c(idx: list[int], nb: int):  # noqa: ANN202
        segp = replace(config.segmentation, neighbours=nb)
        model = DenseSegmenter(segp).fit([small[i] for i in idx], [masks[i] for i in idx],
                                         seed=seed, features=[feats[i] for i in idx])
        seg = [model.predict(small[i]).mask for i in idx]
        cb = calibrate_cb_threshold([small[i] for i in idx], [masks[i] for i in idx], pc,
                                    segmentation_masks=seg)
        return model, replace(pc, cb_max=cb), seg

    candidates = config.neighbour_candidates or [config.segmentation.neighbours]
    chosen = candidates[0]
    if len(candidates) > 1 and len(calibration) >= 2:
        # two-fold cross-validation inside the calibration set: the count F1 of a model on
        # calibration images it was not trained on (on its own training images every
        # segmenter looks better, and N = 1 won there while N = 0 generalised better)
        half = len(calibration) // 2
        folds = [(list(range(half)), list(range(half, len(calibration)))),
                 (list(range(half, len(calibration))), list(range(half)))]
        for nb in candidates:
            rows = []
            for train_idx, test_idx in folds:
                model, params_c, _ = fit_c(train_idx, nb)
                rows += [_evaluate(calibration[i], count_method_c(
                    calibration[i].rgb, model, params_c), config)[0] for i in test_idx]
            models.setdefault("neighbour_f1", {})[nb] = calibration_score(rows, 0.0)
        chosen = max(candidates, key=lambda nb: models["neighbour_f1"][nb])
    models.setdefault("neighbour_f1", {})
    models["C"], models["method_c_params"], seg = fit_c(list(range(len(calibration))), chosen)
    # the final segmenter's masks of the calibration images, for :func:`calibrate` ("C")
    models["calibration_segmentation"] = ([im.name for im in calibration], seg)
    models["neighbours"] = chosen
    models["train_c_s"] = time.perf_counter() - t0
    return models


#: Parameters tuned on the calibration set by coordinate ascent (:func:`calibrate`; 5.2.3: the
#: methods' thresholds were set on the calibration set), each over factors of its default value.
CALIBRATION_GRID: dict[str, dict[str, tuple[float, ...]]] = {
    "A": {"dark_y_min": (0.2, 0.4, 0.7, 1.0), "min_area_px": (0.25, 0.5, 1.0, 2.0),
          "variance_max": (0.5, 1.0, 2.0, 4.0), "hessian_max": (0.5, 1.0, 2.0, 4.0),
          "mean_max": (0.7, 1.0, 1.3), "trunk_cb_min": (0.95, 1.05, 1.1, 1.2),
          "foliage_cr_min": (0.9, 1.1)},
    # B: the model-distance cut and the contour split depth are the testbed's (not Table
    # 5.3's); their ranges reach far enough that the best value is inside them
    "B": {"d_min_px": (0.5, 1.0, 1.5), "distance_max": (0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0),
          "min_fill": (0.7, 0.83, 1.0, 1.2), "l_int_px": (0.5, 1.0, 1.5),
          "concavity_depth_px": (0.25, 0.5, 1.0, 1.5)},
    # C: the Cb threshold starts from its pixel-level fit; the count decides the rest
    "C": {"cb_max": (0.96, 0.98, 1.0, 1.02, 1.04, 1.06, 1.1, 2.2), "blue_fraction": (0.5, 1.0),
          "min_blob_px": (0.5, 1.0, 2.0)},
}


def calibration_score(rows: list[dict], count_bias_weight: float,
                      count_tolerance: float = 0.0) -> float:
    """What :func:`calibrate` maximises: the count F1, less a penalty for a biased count.

    The penalty is ``w * max(0, |ln r| - ln(1 + tol))`` with ``r`` the % fruit predicted
    (machine over manual count): none while the count is within ``tol`` of the manual count,
    then growing with the log of the ratio, so that counting half and twice the fruit are
    equally bad. Table 5.4 judges a counting method by its detections (F1) and by its count
    (% fruit predicted); the F1 alone prefers cautious settings that under-count (on the
    calibration set it chose method B's settings with 78-86 % of the fruit predicted), and a
    penalty without tolerance trades much F1 for the last per cent of count. ``w = 0`` is the
    F1 alone.
    """
    from algorithms.counting.evaluation import set_statistics

    st = set_statistics(rows)
    f1 = st["f1"] if st["f1"] == st["f1"] else 0.0
    ratio = st["fruit_predicted"]
    if count_bias_weight == 0:
        return f1
    if not ratio > 0 or ratio != ratio:
        return f1 - count_bias_weight * 10.0  # nothing detected (or no fruit): worst bias
    excess = max(0.0, abs(float(np.log(ratio))) - float(np.log1p(count_tolerance)))
    return f1 - count_bias_weight * excess


def calibrate(method: str, images: list, models: dict, config: MangoCountingConfig,
              progress=None) -> MangoCountingConfig:  # noqa: ANN001
    """Tune ``CALIBRATION_GRID[method]`` on the calibration images by coordinate ascent.

    Each pass tries every value of every parameter in turn, keeping a change when it raises
    :func:`calibration_score` (count F1 and count bias); passes repeat until one changes
    nothing or ``config.calibration_passes`` are done (a candidate already scored is not
    scored again). Method D reuses method A's grid on the images masked by method C (computed
    once).
    """
    from dataclasses import replace

    import cv2

    from algorithms.counting.method_a import count_method_a
    from algorithms.counting.method_b import MethodB
    from algorithms.counting.method_c import count_method_c, method_c_mask

    key = {"A": "method_a", "B": "method_b", "C": "method_c", "D": "method_a_d"}[method]
    grid = CALIBRATION_GRID["A" if method == "D" else method]
    masked = []
    segs = []
    if method in ("C", "D"):
        # the segmenter's masks of these images: kept from training when they are its images
        pc = models["method_c_params"]
        names, segs = models.get("calibration_segmentation", ([], []))
        if names != [im.name for im in images]:
            segs = [models["C"].predict(cv2.resize(im.rgb, (pc.width, pc.height),
                                                   interpolation=cv2.INTER_AREA)).mask
                    for im in images]
    if method == "C":
        config = replace(config, method_c=models["method_c_params"])
    if method == "D":
        for im, sg in zip(images, segs):
            _, st = method_c_mask(im.rgb, None, models["method_c_params"], segmentation=sg)
            full = cv2.resize(st["filtered"].astype(np.uint8), (im.rgb.shape[1],
                              im.rgb.shape[0]), interpolation=cv2.INTER_NEAREST).astype(bool)
            masked.append((np.where(full[..., None], im.rgb, 0).astype(np.uint8), full))
    base = getattr(config, "method_a" if method == "D" else key)

    fractions: dict = {}

    def score(params) -> float:  # noqa: ANN001
        rows = []
        for i, im in enumerate(images):
            if method == "A":
                res = count_method_a(im.rgb, im.scale, params)
            elif method == "D":
                res = count_method_a(masked[i][0], im.scale, params, mask=masked[i][1])
            elif method == "C":
                res = count_method_c(im.rgb, None, params, segmentation=segs[i])
            else:
                b = MethodB.__new__(MethodB)
                b.__dict__.update(models["B"].__dict__)
                b.params = params
                # the KNN map depends on these two parameters only; the grid varies the
                # later stages, so each image's map is computed once
                cached = (i, params.smoothness_window_px, params.k_neighbours)
                if cached not in fractions:
                    fractions[cached] = b.fruit_fraction(im.rgb, im.scale)
                res = b.count(im.rgb, im.scale, fraction=fractions[cached])
            rows.append(_evaluate(im, res, config)[0])
        return calibration_score(rows, config.count_bias_weight, config.count_tolerance)

    best, best_f1 = base, score(base)
    scored = {base: best_f1}
    steps = sum(len(v) for v in grid.values()) * config.calibration_passes
    done = 0
    for _ in range(config.calibration_passes):
        start = best
        for name, factors in grid.items():
            default = getattr(base, name)
            for f in factors:
                done += 1
                if progress:
                    progress(done, steps, f"calibrating method {method}")
                value = type(default)(default * f)
                if name == "cb_max":
                    value = min(value, 255.0)
                try:
                    cand = replace(best, **{name: value})
                except ValidationError:  # a value out of the parameter's range is skipped
                    continue
                if cand in scored:
                    continue
                try:
                    sc = scored[cand] = score(cand)
                except Exception:  # noqa: BLE001 - a candidate the method rejects is skipped
                    scored[cand] = float("-inf")
                    continue
                if sc > best_f1:
                    best, best_f1 = cand, sc
        if best == start:
            break
    if method == "C":
        models["method_c_params"] = best
    return replace(config, **{key: best})


def count_image(method: str, rgb: np.ndarray, scale: float, models: dict,
                config: MangoCountingConfig):  # noqa: ANN201
    """One method on one image (a :class:`algorithms.counting.CountResult`)."""
    from algorithms.counting.method_a import count_method_a
    from algorithms.counting.method_c import count_method_c, count_method_d

    if method == "A":
        return count_method_a(rgb, scale, config.method_a)
    if method == "B":
        return models["B"].count(rgb, scale)
    if method == "C":
        return count_method_c(rgb, models["C"], models["method_c_params"])
    return count_method_d(rgb, scale, models["C"], models["method_c_params"],
                          config.method_a_d or config.method_a)


def _evaluate(im, res, config: MangoCountingConfig) -> tuple[dict, object]:  # noqa: ANN001
    from algorithms.counting.evaluation import attribute_errors, match_detections
    from sim.mango import MANGO_CLASSES

    counted = [f for f in im.fruits if f.counted]
    centres = np.array([f.centre_xy for f in counted], float).reshape(-1, 2)
    ids = np.array([f.id for f in counted], int)
    match = match_detections(res.detections, centres, im.fruit_ids,
                             max_distance_px=config.match_distance_px * im.scale,
                             fruit_ids=ids)
    classes = {name: [MANGO_CLASSES.index(name)] for name in ("sign", "leaf")
               if name in MANGO_CLASSES}
    classes["trunk"] = [MANGO_CLASSES.index("wood")]
    for extra in ("old_leaf", "young_leaf"):
        if extra in MANGO_CLASSES:
            classes[extra] = [MANGO_CLASSES.index(extra)]
    att = attribute_errors(
        match, res.detections, class_image=im.classes, fruit_ids_image=im.fruit_ids,
        classes=classes, in_bunch=[f.in_bunch for f in counted],
        visible_fraction=[f.visible_fraction for f in counted],
        visible_px=[f.visible_px for f in counted],
        illumination=[getattr(f, "illumination", 1.0) for f in counted], fruit_ids=ids)
    row = {"image": im.name, "manual": im.true_count, "machine": res.count, "tp": match.tp,
           "fp": match.fp, "fn": match.fn}
    return row, att


def run(config: MangoCountingConfig, ctx: RunContext) -> RunOutcome:
    """Render, train on calibration, count every set with every method, tabulate."""
    from algorithms.counting.evaluation import error_table, set_statistics
    from sim.mango import image_set, set_table

    t0 = time.perf_counter()
    calibration = image_set("calibration", ctx.seed, config.calibration_images,
                            imaging=config.imaging)
    ctx.timings["render_calibration_s"] = time.perf_counter() - t0
    models = train_models(calibration, config, ctx.seed, ctx.progress)
    ctx.timings["train_b_s"] = models.pop("train_b_s")
    ctx.timings["train_c_s"] = models.pop("train_c_s")
    chosen = {"neighbours": models.pop("neighbours", None),
              "calibration_f1_by_neighbours": {str(k): v for k, v in
                                               models.pop("neighbour_f1", {}).items()}}
    if config.calibrate:
        t1 = time.perf_counter()
        for m in ("A", "B", "C", "D"):
            if m in config.methods:
                config = calibrate(m, calibration, models, config, ctx.progress)
        models["B"].params = config.method_b
        ctx.timings["calibrate_s"] = time.perf_counter() - t1
    sets = {"calibration": calibration}
    for name in config.sets:
        t1 = time.perf_counter()
        sets[name] = image_set(name, ctx.seed, config.images_per_set, imaging=config.imaging)
        ctx.timings[f"render_set_{name}_s"] = time.perf_counter() - t1
    from dataclasses import asdict

    c_params = models.get("method_c_params")
    metrics: dict = {"cb_threshold": c_params.cb_max if c_params else None, "method_c": chosen,
                     "calibrated": {"A": asdict(config.method_a), "B": asdict(config.method_b),
                                    "D_method_a": asdict(config.method_a_d or
                                                         config.method_a)},
                     "sets": {}}
    per_method_time: dict[str, list[float]] = {m: [] for m in config.methods}
    scatter: dict = {}
    table55: dict = {}
    total = sum(len(v) for v in sets.values()) * len(config.methods)
    done = 0
    overlay_image = sets.get("1", sets["calibration"])[0]
    overlay_results: dict = {}
    for set_name, images in sets.items():
        metrics["sets"][set_name] = {"images": len(images),
                                     "true_count": int(sum(im.true_count for im in images))}
        for m in config.methods:
            rows, atts = [], []
            for im in images:
                t1 = time.perf_counter()
                res = count_image(m, im.rgb, im.scale, models, config)
                per_method_time[m].append(time.perf_counter() - t1)
                if im is overlay_image:
                    overlay_results[m] = res
                row, att = _evaluate(im, res, config)
                rows.append(row)
                atts.append(att)
                done += 1
                ctx.progress(done, total, f"set {set_name} method {m}")
            stats = set_statistics(rows)
            metrics["sets"][set_name][m] = {**stats, "per_image": rows}
            scatter[(set_name, m)] = rows
            table55[(set_name, m)] = error_table(atts)
            metrics["sets"][set_name][m]["error_causes"] = table55[(set_name, m)]
    for m, ts in per_method_time.items():
        ctx.timings[f"method_{m}_s_per_image"] = float(np.median(ts)) if ts else float("nan")
    # the bar
    lo, hi = config.bar_count_range
    bar = {}
    for s in config.bar_sets:
        for m in ("B", "C"):
            st = metrics["sets"].get(s, {}).get(m)
            if st is None:
                continue
            bar[f"{s}.{m}"] = {"fruit_predicted": st["fruit_predicted"], "f1": st["f1"],
                               "ok": bool(lo <= st["fruit_predicted"] <= hi
                                          and st["f1"] >= config.bar_f1)}
    metrics["bar"] = bar
    passed = bool(bar) and all(v["ok"] for v in bar.values())
    report = _report(metrics, config, set_table())
    plots = [_plot_scatter(ctx, scatter, config),
             _plot_overlays(ctx, overlay_image, overlay_results, config)]
    return RunOutcome(metrics, report, plots, passed=passed)


def _pct(v: float) -> str:
    return "n/a" if v != v else f"{100 * v:.1f}"


def _report(metrics: dict, config: MangoCountingConfig, specs: list[dict]) -> str:
    lines = ["## Image sets (mirror of Table 5.1)", "", "| set | what it varies |", "|---|---|"]
    for spec in specs:
        lines.append(f"| {spec.get('name')} | {spec.get('description', '')} |")
    lines += ["", "Calibration: every method's thresholds by coordinate ascent on the calibration "
              "set only" + (f", maximising the count F1 less {config.count_bias_weight:g} x the "
                            "log-ratio of machine to manual count beyond "
                            f"{100 * config.count_tolerance:g} %" if config.calibrate else
                            " (off in this run)") + "; the chosen values are in metrics.json "
              "(`calibrated`).", "", "## Table 5.4 (simulated)", "",
              "Matching: a detection pairs with a counted fruit when its centre is on the "
              "fruit's visible pixels or within "
              f"{config.match_distance_px:g} px (native width) of its centre; Hungarian "
              "assignment; regression of manual (y) on machine (x) count.", "",
              "| set | method | images | true | sensitivity % | FER % | F1 | R^2 | slope | "
              "RMSE | % fruit predicted |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s, d in metrics["sets"].items():
        for m in config.methods:
            st = d[m]
            lines.append(f"| {s} | {m} | {d['images']} | {d['true_count']} | "
                         f"{_pct(st['sensitivity'])} | {_pct(st['fer'])} | {st['f1']:.2f} | "
                         f"{st['r2']:.2f} | {st['slope']:.2f} | {st['rmse']:.2f} | "
                         f"{_pct(st['fruit_predicted'])} |")
    lines += ["", "## Table 5.5-style error causes (% of true fruit per set)", "",
              "| set | method | false negatives | false positives |", "|---|---|---|---|"]
    for s, d in metrics["sets"].items():
        for m in config.methods:
            e = d[m]["error_causes"]
            fn = ", ".join(f"{k} {v:.1f}" for k, v in e["false_negative"].items() if v)
            fp = ", ".join(f"{k} {v:.1f}" for k, v in e["false_positive"].items() if v)
            lines.append(f"| {s} | {m} | {fn or '-'} | {fp or '-'} |")
    lines += ["", "## Bar (sets " + ", ".join(config.bar_sets) + ", methods B and C)", ""]
    for k, v in metrics["bar"].items():
        lines.append(f"- {k}: {_pct(v['fruit_predicted'])} % of the true count, F1 "
                     f"{v['f1']:.2f}: {'ok' if v['ok'] else 'not met'}")
    return "\n".join(lines)


def _plot_scatter(ctx: RunContext, scatter: dict, config: MangoCountingConfig) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = sorted({s for s, _ in scatter}, key=lambda s: (s != "calibration", s))
    fig, axes = plt.subplots(1, len(config.methods), figsize=(4 * len(config.methods), 4),
                             squeeze=False)
    for ax, m in zip(axes[0], config.methods):
        for s in sets:
            rows = scatter.get((s, m), [])
            x = np.array([r["machine"] for r in rows], float)
            y = np.array([r["manual"] for r in rows], float)
            pts = ax.scatter(x, y, s=14, label=s)
            if len(x) >= 2 and np.ptp(x) > 0:
                k, b = np.polyfit(x, y, 1)
                xs = np.array([x.min(), x.max()])
                ax.plot(xs, k * xs + b, color=pts.get_facecolor()[0], lw=1)
        lim = max([1.0] + [max(r["machine"], r["manual"]) for (s, mm), rows in scatter.items()
                           if mm == m for r in rows])
        ax.plot([0, lim], [0, lim], "k:", lw=0.8)
        ax.set_xlabel("machine count")
        ax.set_ylabel("manual (true) count")
        ax.set_title(f"method {m}")
    axes[0][-1].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "fig5_3.png")


def _plot_overlays(ctx: RunContext, im, results: dict,  # noqa: ANN001
                   config: MangoCountingConfig) -> str:
    import cv2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(config.methods), figsize=(5 * len(config.methods), 3.6),
                             squeeze=False)
    for ax, m in zip(axes[0], config.methods):
        res = results[m]
        img = im.rgb.copy()
        for f in im.fruits:
            if f.counted:
                cv2.circle(img, tuple(int(v) for v in f.centre_xy), max(2, int(8 * im.scale * 6)),
                           (255, 255, 255), 1)
        for d in res.detections:
            x0, y0, x1, y1 = d.bbox
            cv2.rectangle(img, (x0, y0), (x1, y1), (255, 40, 40), 1)
        ax.imshow(img)
        ax.set_title(f"method {m}: {res.count} detected, {im.true_count} true", fontsize=8)
        ax.axis("off")
    fig.tight_layout()
    return save_figure(fig, ctx.out_dir / "overlays.png")
