"""Scoring fruit counts against ground truth (dissertation 5.2.5, Tables 5.4 and 5.5).

Matching rule (:func:`match_detections`): a detection and a counted true fruit form an
*admissible* pair when the detection's centre lies on that fruit's visible pixels (the
fruit-id image) or within ``max_distance_px`` of the fruit's centre. Among admissible pairs a
one-to-one assignment minimising the summed centre distances is found (Hungarian algorithm,
:func:`scipy.optimize.linear_sum_assignment`). Matched pairs are true positives, unmatched
detections false positives, unmatched counted fruit false negatives.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TypedDict, TypeGuard

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.counting import FruitDetection
from algorithms.errors import ValidationError

__all__ = ["FN_CAUSES", "FP_CAUSES", "ErrorAttribution", "ErrorTable", "MatchResult",
           "attribute_errors", "error_table", "match_detections", "set_statistics"]

#: false-negative causes of 5.2.5 / Table 5.5, in the priority order they are assigned
FN_CAUSES = ("bunch", "illumination", "small_area", "other")
#: false-positive causes of 5.2.5 / Table 5.5 (``leaf`` and any other caller-named class),
#: ``split`` first: it is decided before the class under the detection
FP_CAUSES = ("split", "sign", "old_leaf", "young_leaf", "leaf", "trunk", "other")


@dataclass(frozen=True, eq=False)
class MatchResult:
    """One image's matching.

    Attributes
    ----------
    pairs : (K, 2) int64 ndarray
        ``(detection index, fruit index)`` of each true positive.
    distances_px : (K,) float64 ndarray
        Centre distance of each pair.
    unmatched_detections : (FP,) int64 ndarray
    unmatched_fruits : (FN,) int64 ndarray
    """

    pairs: NDArray[np.int64]
    distances_px: NDArray[np.float64]
    unmatched_detections: NDArray[np.int64]
    unmatched_fruits: NDArray[np.int64]

    @property
    def tp(self) -> int:
        """True positives."""
        return len(self.pairs)

    @property
    def fp(self) -> int:
        """False positives (unmatched detections)."""
        return len(self.unmatched_detections)

    @property
    def fn(self) -> int:
        """False negatives (unmatched counted fruit)."""
        return len(self.unmatched_fruits)

    def row(self) -> dict[str, int]:
        """``{"tp", "fp", "fn"}`` for :func:`set_statistics`."""
        return {"tp": self.tp, "fp": self.fp, "fn": self.fn}


def _are_detections(detections: object) -> TypeGuard[Sequence[FruitDetection]]:
    """A sequence of FruitDetection records (judged by its first; an empty one counts)."""
    return isinstance(detections, Sequence) and (len(detections) == 0 or
                                                 isinstance(detections[0], FruitDetection))


def _centres(detections: Sequence[FruitDetection] | ArrayLike) -> NDArray[np.float64]:
    if _are_detections(detections):
        return np.array([d.centre_xy for d in detections], np.float64).reshape(-1, 2)
    c = np.asarray(detections, np.float64)
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValidationError(f"detections: expected FruitDetection records or an (N, 2) "
                              f"array of centres, got shape {c.shape}")
    return c


def match_detections(detections: Sequence[FruitDetection] | ArrayLike,
                     fruit_centres_xy: ArrayLike, fruit_ids_image: NDArray | None = None, *,
                     max_distance_px: float, fruit_ids: ArrayLike | None = None
                     ) -> MatchResult:
    """One-to-one matching of detections to counted true fruit (rule in the module notes).

    Parameters
    ----------
    detections : sequence of FruitDetection, or (N, 2) array_like
        Detections or their centres, pixels.
    fruit_centres_xy : (M, 2) array_like
        Centres of the counted true fruit, pixels.
    fruit_ids_image : (H, W) int ndarray, optional
        Visible pixels of each fruit: value ``fruit_ids[k]`` on fruit ``k``'s pixels.
    max_distance_px : float
        Largest centre distance of an admissible pair off the fruit's pixels.
    fruit_ids : (M,) array_like of int, optional
        Label of each fruit in ``fruit_ids_image``; default ``k + 1`` for fruit ``k``
        (0 = no fruit).

    Returns
    -------
    MatchResult

    Examples
    --------
    >>> r = match_detections([[10, 10], [50, 50]], [[12, 10]], max_distance_px=5)
    >>> (r.tp, r.fp, r.fn)
    (1, 1, 0)
    """
    from scipy.optimize import linear_sum_assignment

    det = _centres(detections)
    fr = np.asarray(fruit_centres_xy, np.float64).reshape(-1, 2) \
        if np.size(fruit_centres_xy) else np.zeros((0, 2))
    try:
        dmax = float(max_distance_px)
    except (TypeError, ValueError):
        raise ValidationError(f"max_distance_px: expected a number, got "
                              f"{max_distance_px!r}") from None
    if not dmax >= 0:
        raise ValidationError(f"max_distance_px: expected >= 0, got {max_distance_px!r}")
    n, m = len(det), len(fr)
    dist = np.hypot(det[:, None, 0] - fr[None, :, 0], det[:, None, 1] - fr[None, :, 1])
    ok = dist <= dmax
    if fruit_ids_image is not None and n and m:
        ids_img = np.asarray(fruit_ids_image)
        if ids_img.ndim != 2 or not np.issubdtype(ids_img.dtype, np.integer):
            raise ValidationError(f"fruit_ids_image: expected an (H, W) integer array, got "
                                  f"{ids_img.shape} {ids_img.dtype}")
        ids = np.arange(1, m + 1) if fruit_ids is None else np.asarray(fruit_ids).ravel()
        if ids.shape != (m,):
            raise ValidationError(f"fruit_ids: expected {m} labels (one per fruit), got "
                                  f"{ids.shape}")
        h, w = ids_img.shape
        xi = np.floor(det[:, 0]).astype(np.int64)
        yi = np.floor(det[:, 1]).astype(np.int64)
        inside = (xi >= 0) & (yi >= 0) & (xi < w) & (yi < h)
        under = np.full(n, np.iinfo(np.int64).min)
        under[inside] = ids_img[yi[inside], xi[inside]]
        ok |= under[:, None] == ids[None, :]
    if n == 0 or m == 0 or not ok.any():
        return MatchResult(np.zeros((0, 2), np.int64), np.zeros(0), np.arange(n),
                           np.arange(m))
    big = 1e6 + dist.max() * (n + m + 1)
    cost = np.where(ok, dist, big)
    r, c = linear_sum_assignment(cost)
    keep = ok[r, c]
    r, c = r[keep], c[keep]
    pairs = np.stack([r, c], axis=1).astype(np.int64)
    return MatchResult(pairs, dist[r, c], np.setdiff1d(np.arange(n), r),
                       np.setdiff1d(np.arange(m), c))


def _get(row: object, key: str) -> float:
    if isinstance(row, Mapping):
        if key not in row:
            raise ValidationError(f"rows: each row needs {key!r}, got keys {sorted(row)}")
        return float(row[key])
    if not hasattr(row, key):
        raise ValidationError(f"rows: each row needs {key!r} (a mapping or a MatchResult), "
                              f"got {type(row).__name__}")
    return float(getattr(row, key))


def set_statistics(rows: Iterable[Mapping | MatchResult]) -> dict[str, float]:
    """The statistics of Table 5.4 over the images of a set (5.2.5).

    Parameters
    ----------
    rows : iterable of mapping or MatchResult
        Per image ``tp``, ``fp``, ``fn``. The manual (true) count of an image is
        ``tp + fn`` and the machine count ``tp + fp``, unless a mapping gives ``manual`` and
        ``machine`` explicitly.

    Returns
    -------
    dict of str to float
        ``sensitivity`` = sum TP / (sum TP + sum FN); ``fer`` (false error rate) =
        sum FP / (sum TP + sum FP); ``precision`` = 1 - FER; ``f1`` = harmonic mean of
        precision and sensitivity; the least-squares line **manual = slope * machine +
        intercept** (y = manual count, x = machine count, "a regression of manual count to
        machine count") with its ``r2``, ``slope``, ``intercept`` and ``rmse`` (root mean
        square of its residuals, divided by the number of images); ``fruit_predicted`` =
        sum (TP + FP) / sum (TP + FN) (a fraction; Table 5.4 prints it in %); ``images``,
        ``tp``, ``fp``, ``fn``. Undefined ratios (zero denominators, fewer than two images or
        a constant machine count for the line) are NaN.

    Examples
    --------
    >>> s = set_statistics([{"tp": 8, "fp": 2, "fn": 2}, {"tp": 4, "fp": 0, "fn": 4}])
    >>> round(s["sensitivity"], 3), round(s["fer"], 3)
    (0.667, 0.143)
    """
    rows = list(rows)
    if not rows:
        raise ValidationError("rows: expected at least one image")
    tp = np.array([_get(r, "tp") for r in rows])
    fp = np.array([_get(r, "fp") for r in rows])
    fn = np.array([_get(r, "fn") for r in rows])
    manual = np.array([float(r["manual"]) if isinstance(r, Mapping) and "manual" in r
                       else t + f for r, t, f in zip(rows, tp, fn)])
    machine = np.array([float(r["machine"]) if isinstance(r, Mapping) and "machine" in r
                        else t + f for r, t, f in zip(rows, tp, fp)])

    def ratio(a: float, b: float) -> float:
        return float(a / b) if b else float("nan")

    stp, sfp, sfn = tp.sum(), fp.sum(), fn.sum()
    sens = ratio(stp, stp + sfn)
    fer = ratio(sfp, stp + sfp)
    prec = 1.0 - fer
    f1 = ratio(2 * prec * sens, prec + sens) if np.isfinite(prec + sens) else float("nan")
    slope = intercept = r2 = rmse = float("nan")
    if len(rows) >= 2 and np.ptp(machine) > 0:
        x, y = machine, manual
        slope, intercept = (float(v) for v in np.polyfit(x, y, 1))
        resid = y - (slope * x + intercept)
        sst = float(np.sum((y - y.mean()) ** 2))
        r2 = 1.0 - float(np.sum(resid ** 2)) / sst if sst > 0 else float("nan")
        rmse = float(np.sqrt(np.mean(resid ** 2)))
    return {"images": float(len(rows)), "tp": float(stp), "fp": float(sfp), "fn": float(sfn),
            "sensitivity": sens, "fer": fer, "precision": prec, "f1": f1, "r2": r2,
            "slope": slope, "intercept": intercept, "rmse": rmse,
            "fruit_predicted": ratio(machine.sum(), manual.sum())}


@dataclass(frozen=True, eq=False)
class ErrorAttribution:
    """One image's error causes (Table 5.5).

    Attributes
    ----------
    fn_causes : dict of str to int
        Count of false negatives per cause of :data:`FN_CAUSES`.
    fp_causes : dict of str to int
        Count of false positives per cause (:data:`FP_CAUSES` and caller-named classes).
    fn_cause_of : dict of int to str
        Cause of each unmatched fruit index.
    fp_cause_of : dict of int to str
        Cause of each unmatched detection index.
    n_true : int
        Counted true fruit in the image (the denominator of Table 5.5's percentages).
    """

    fn_causes: dict[str, int]
    fp_causes: dict[str, int]
    fn_cause_of: dict[int, str] = field(default_factory=dict)
    fp_cause_of: dict[int, str] = field(default_factory=dict)
    n_true: int = 0


def _region_pixels(det: FruitDetection | NDArray, shape: tuple[int, int]
                   ) -> tuple[NDArray, NDArray]:
    """Pixels of a detection's ellipse (or, lacking one, its centre pixel)."""
    h, w = shape
    if isinstance(det, FruitDetection) and det.ellipse is not None:
        cx, cy, a, b, ang = det.ellipse
        r = int(np.ceil(max(a, b))) + 1
        x0, x1 = max(int(cx) - r, 0), min(int(cx) + r + 1, w)
        y0, y1 = max(int(cy) - r, 0), min(int(cy) + r + 1, h)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        t = np.radians(ang)
        dx, dy = xx + 0.5 - cx, yy + 0.5 - cy
        u = dx * np.cos(t) + dy * np.sin(t)
        v = -dx * np.sin(t) + dy * np.cos(t)
        m = (u / max(a, 1e-9)) ** 2 + (v / max(b, 1e-9)) ** 2 <= 1
        if m.any():
            return yy[m], xx[m]
    c = det.centre_xy if isinstance(det, FruitDetection) else np.asarray(det, float)
    x, y = int(np.clip(np.floor(c[0]), 0, w - 1)), int(np.clip(np.floor(c[1]), 0, h - 1))
    return np.array([y]), np.array([x])


def attribute_errors(match: MatchResult, detections: Sequence[FruitDetection], *,
                     class_image: NDArray, fruit_ids_image: NDArray,
                     classes: Mapping[str, Sequence[int]],
                     in_bunch: ArrayLike, visible_fraction: ArrayLike, visible_px: ArrayLike,
                     illumination: ArrayLike, fruit_ids: ArrayLike | None = None,
                     min_illumination: float = 0.35, min_visible_px: float = 30.0,
                     min_visible_fraction: float = 0.25) -> ErrorAttribution:
    """Assign each false negative and false positive of one image to a cause (5.2.5, 5.3.3).

    False negatives (unmatched counted fruit ``k``), first rule that holds:

    - ``bunch``: ``in_bunch[k]``, the fruit is occluded by fruit of its bunch;
    - ``illumination``: ``illumination[k] < min_illumination`` (insufficient light; the
      caller's measure, e.g. the mean irradiance on the visible part relative to a fully lit
      fruit);
    - ``small_area``: ``visible_px[k] < min_visible_px`` or
      ``visible_fraction[k] < min_visible_fraction`` (small or well occluded fruit);
    - ``other``.

    False positives (unmatched detections), first rule that holds:

    - ``split``: most of the detection's pixels lie on one true fruit that is matched to
      another detection, or its centre lies on such a fruit (one fruit recognised as two,
      e.g. when crossed by a leaf or stem);
    - otherwise the class (a key of ``classes``, e.g. ``sign``, ``trunk``, ``old_leaf``,
      ``young_leaf``, ``leaf``) covering most of the detection's pixels (its ellipse, or its
      centre pixel when it has none); ``other`` when that class is none of them (including a
      counted-out fruit or background).

    Parameters
    ----------
    match : MatchResult
        From :func:`match_detections` for the same detections and fruit.
    detections : sequence of FruitDetection
    class_image : (H, W) int ndarray
        Semantic class of each pixel.
    fruit_ids_image : (H, W) int ndarray
        As in :func:`match_detections`.
    classes : mapping of str to sequence of int
        FP cause name -> class codes of ``class_image``, e.g. ``{"trunk": [2], "sign": [3],
        "leaf": [1]}``.
    in_bunch, visible_fraction, visible_px, illumination : (M,) array_like
        Per counted fruit truth flags, in the order of the fruit given to the matching.
    fruit_ids : (M,) array_like of int, optional
        Labels in ``fruit_ids_image``; default ``k + 1``.
    min_illumination, min_visible_px, min_visible_fraction : float
        Thresholds of the false-negative causes (testbed choices; ``min_visible_px`` is in
        the image's pixels).

    Returns
    -------
    ErrorAttribution
    """
    cls_img = np.asarray(class_image)
    ids_img = np.asarray(fruit_ids_image)
    if cls_img.ndim != 2 or ids_img.shape != cls_img.shape:
        raise ValidationError(f"class_image, fruit_ids_image: expected two (H, W) arrays of "
                              f"one shape, got {cls_img.shape} and {ids_img.shape}")
    flags = {k: np.asarray(v).ravel() for k, v in (("in_bunch", in_bunch),
                                                  ("visible_fraction", visible_fraction),
                                                  ("visible_px", visible_px),
                                                  ("illumination", illumination))}
    m = len(match.pairs) + len(match.unmatched_fruits)
    for k, v in flags.items():
        if len(v) != m:
            raise ValidationError(f"{k}: expected {m} values (one per counted fruit), got "
                                  f"{len(v)}")
    ids = np.arange(1, m + 1) if fruit_ids is None else np.asarray(fruit_ids).ravel()
    fn_of: dict[int, str] = {}
    for k in match.unmatched_fruits.tolist():
        if bool(flags["in_bunch"][k]):
            fn_of[k] = "bunch"
        elif float(flags["illumination"][k]) < min_illumination:
            fn_of[k] = "illumination"
        elif float(flags["visible_px"][k]) < min_visible_px or \
                float(flags["visible_fraction"][k]) < min_visible_fraction:
            fn_of[k] = "small_area"
        else:
            fn_of[k] = "other"
    matched_ids = set(ids[match.pairs[:, 1]].tolist()) if len(match.pairs) else set()
    code_to_cause = {int(c): name for name, codes in classes.items() for c in codes}
    fp_of: dict[int, str] = {}
    for j in match.unmatched_detections.tolist():
        ys, xs = _region_pixels(detections[j], cls_img.shape)
        under = ids_img[ys, xs]
        vals, counts = np.unique(under, return_counts=True)
        top_id = int(vals[np.argmax(counts)])
        c = detections[j].centre_xy
        cy = int(np.clip(np.floor(c[1]), 0, cls_img.shape[0] - 1))
        cx = int(np.clip(np.floor(c[0]), 0, cls_img.shape[1] - 1))
        if top_id in matched_ids or int(ids_img[cy, cx]) in matched_ids:
            fp_of[j] = "split"
            continue
        vals, counts = np.unique(cls_img[ys, xs], return_counts=True)
        fp_of[j] = code_to_cause.get(int(vals[np.argmax(counts)]), "other")
    fn_causes = {c: 0 for c in FN_CAUSES}
    for c in fn_of.values():
        fn_causes[c] += 1
    fp_causes = {c: 0 for c in ("split", *classes, "other")}
    for c in fp_of.values():
        fp_causes[c] = fp_causes.get(c, 0) + 1
    return ErrorAttribution(fn_causes, fp_causes, fn_of, fp_of, m)


class ErrorTable(TypedDict):
    """Table 5.5 for a set, as :func:`error_table` returns it."""

    false_negative: dict[str, float]
    false_positive: dict[str, float]
    n_true: float


def error_table(attributions: Iterable[ErrorAttribution]) -> ErrorTable:
    """Table 5.5 for a set: each cause as a percentage of the set's ground-truth fruit.

    Returns
    -------
    dict
        ``{"false_negative": {cause: %}, "false_positive": {cause: %}, "n_true": N}``;
        "values are presented as percentages of the ground truth number of fruit per set"
        (5.3.3).
    """
    atts = list(attributions)
    n = sum(a.n_true for a in atts)
    fn: dict[str, float] = {}
    fp: dict[str, float] = {}
    for a in atts:
        for c, v in a.fn_causes.items():
            fn[c] = fn.get(c, 0) + v
        for c, v in a.fp_causes.items():
            fp[c] = fp.get(c, 0) + v
    pct = (lambda v: 100.0 * v / n) if n else (lambda v: float("nan"))
    return {"false_negative": {c: pct(v) for c, v in fn.items()},
            "false_positive": {c: pct(v) for c, v in fp.items()}, "n_true": float(n)}
