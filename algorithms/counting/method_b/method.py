"""The method-B counter: :class:`MethodB` trains on calibration images and counts fruit.

Training stores the KNN samples and the fruit and trunk colour histograms (and writes them to a
versioned model file, no pickle); counting classifies pixels, grows seeds into blobs, splits
their contours into arcs, groups the arcs into ellipses and keeps the best-scoring ones that
overlap little (5.2.4 (a)-(d)).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.counting import (
    CountResult,
    FruitDetection,
    check_mask,
    check_rgb,
    check_scale,
)
from algorithms.counting.blobs import disk
from algorithms.counting.method_b.arcs import (
    ArcGroupScore,
    _ellipse_box,
    _ellipse_mask,
    fit_arcs_ellipse,
    model_distance,
    split_contour_into_arcs,
)
from algorithms.counting.method_b.features import (
    _cell_centres,
    _colour_bin,
    _quantise,
    colour_histogram_probability,
    pixel_features,
)
from algorithms.counting.method_b.params import MethodBParams
from algorithms.cvtypes import u8
from algorithms.errors import ValidationError
from algorithms.model_files import load_npz_model, save_npz_model

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "MethodB"]

#: what a method-B model file says it is, and the version of its layout
MODEL_FORMAT = "vismon-mango-method-b"
MODEL_VERSION = 1


@dataclass(frozen=True)
class _Candidate:
    score: ArcGroupScore
    ellipse: tuple[float, float, float, float, float]
    arcs: frozenset
    box: tuple[int, int, int, int]
    mask: NDArray[np.bool_]


def _scales(scale: float | Sequence[float], n: int) -> list[float]:
    if isinstance(scale, int | float | np.floating | np.integer):
        return [check_scale(scale)] * n
    s = list(scale)
    if len(s) != n:
        raise ValidationError(f"scale: expected one number or {n} (one per image), got {len(s)}")
    return [check_scale(v) for v in s]


class MethodB:
    """Train on calibration images, then count fruit in new images (5.2.4 "Approach B").

    Parameters
    ----------
    params : MethodBParams

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((40, 60, 3), np.uint8); img[10:30, 20:45] = (200, 190, 80)
    >>> fruit = np.zeros((40, 60), bool); fruit[10:30, 20:45] = True
    >>> m = MethodB().fit([img], [fruit], [None], scale=60 / 4752,
    ...                   rng=np.random.default_rng(0))
    >>> m.count(np.zeros((40, 60, 3), np.uint8), scale=60 / 4752).count
    0
    """

    def __init__(self, params: MethodBParams | None = None) -> None:
        self.params = params or MethodBParams()
        self.samples: NDArray[np.float32] | None = None   # (N, 4) R, G, B, sqrt(S)
        self.labels: NDArray[np.bool_] | None = None      # (N,) True = fruit
        self.feature_mean: NDArray[np.float64] | None = None
        self.feature_std: NDArray[np.float64] | None = None
        self.fruit_hist: NDArray[np.float64] | None = None
        self.trunk_hist: NDArray[np.float64] | None = None
        self.training: dict = {}
        self._knn = None

    # ---------------------------------------------------------------- training
    def fit(self, images: Sequence[NDArray[np.uint8]], fruit_masks: Sequence[NDArray],
            trunk_masks: Sequence[NDArray | None], scale: float | Sequence[float],
            rng: np.random.Generator) -> MethodB:
        """Train the KNN pixel classifier and the fruit and trunk colour histograms.

        Parameters
        ----------
        images : sequence of (H, W, 3) uint8 ndarray
            Calibration images.
        fruit_masks : sequence of (H, W) bool ndarray
            Ground truth fruit pixels (everything else is non-fruit).
        trunk_masks : sequence of (H, W) bool ndarray or None
            Trunk pixels where labelled (the chapter labelled 8 of the 20 images), else None.
            With no trunk pixels at all the trunk histogram is zero and ``sigma`` rejects
            nothing.
        scale : float or sequence of float
            Image width / 4752, one for all or one per image.
        rng : numpy.random.Generator
            Draws the training pixels: per image, ``samples_per_class`` fruit and as many
            non-fruit pixels (all of a class when it has fewer), uniformly without replacement.

        Returns
        -------
        MethodB
            ``self``.
        """
        n = len(images)
        if n == 0 or len(fruit_masks) != n or len(trunk_masks) != n:
            raise ValidationError(f"images, fruit_masks, trunk_masks: expected equal non-empty "
                                  f"sequences, got {n}, {len(fruit_masks)}, {len(trunk_masks)}")
        if not isinstance(rng, np.random.Generator):
            raise ValidationError(f"rng: expected a numpy.random.Generator, got "
                                  f"{type(rng).__name__}")
        scales = _scales(scale, n)
        p = self.params
        xs, ys, fruit_px, trunk_px = [], [], [], []
        for i, (im, fm, tm, s) in enumerate(zip(images, fruit_masks, trunk_masks, scales)):
            check_rgb(f"images[{i}]", im)
            f = check_mask(f"fruit_masks[{i}]", fm, im.shape[:2])
            feat = pixel_features(im, s, p).reshape(-1, 4)
            flat = f.ravel()
            for want in (True, False):
                idx = np.flatnonzero(flat == want)
                if idx.size:
                    pick = rng.choice(idx, size=min(p.samples_per_class, idx.size),
                                      replace=False)
                    xs.append(feat[pick])
                    ys.append(np.full(pick.size, want))
            fruit_px.append(im[f])
            if tm is not None:
                trunk_px.append(im[check_mask(f"trunk_masks[{i}]", tm, im.shape[:2])])
        y = np.concatenate(ys)
        if y.all() or not y.any():
            raise ValidationError("fruit_masks: training needs both fruit and non-fruit pixels")
        x = np.concatenate(xs).astype(np.float32)
        self.samples, self.labels = x, y
        self.feature_mean = x.mean(axis=0).astype(np.float64)
        self.feature_std = np.maximum(x.std(axis=0), 1e-6).astype(np.float64)
        self.fruit_hist = colour_histogram_probability(np.concatenate(fruit_px), p.colour_bins)
        tp = np.concatenate(trunk_px) if trunk_px else np.zeros((0, 3), np.uint8)
        self.trunk_hist = colour_histogram_probability(tp, p.colour_bins)
        self.training = {"images": n, "samples": int(len(y)), "fruit_samples": int(y.sum()),
                         "trunk_pixels": int(len(tp)), "fruit_pixels":
                         int(sum(len(f) for f in fruit_px)),
                         # the samples' S feature depends on it: later params must agree
                         "smoothness_window_px": p.smoothness_window_px}
        self._knn = None
        return self

    def _check_params(self) -> None:
        """Reject parameters the trained arrays were not made with (they need a refit).

        The samples' smoothness feature was computed over the fit-time window and the colour
        histograms have the fit-time bin count; ``k_neighbours`` may change freely (the KNN is
        rebuilt).
        """
        p = self.params
        fitted = self.training.get("smoothness_window_px")
        if fitted is not None and int(fitted) != p.smoothness_window_px:
            raise ValidationError(f"MethodB.params.smoothness_window_px: the model was trained "
                                  f"with S over {fitted} px windows, got "
                                  f"{p.smoothness_window_px}; fit again with the new value")
        if self.fruit_hist is not None and self.fruit_hist.shape != (p.colour_bins ** 3,):
            raise ValidationError(f"MethodB.params.colour_bins: the model's histograms have "
                                  f"{len(self.fruit_hist)} cells, got colour_bins "
                                  f"{p.colour_bins} ({p.colour_bins ** 3} cells); fit again")

    def _classifier(self):
        if self.samples is None:
            raise ValidationError("model: not trained (call fit or load a model file)")
        self._check_params()
        k = min(self.params.k_neighbours, len(self.samples))
        if self._knn is None or self._knn.n_neighbors != k:  # params may change after fit
            from sklearn.neighbors import KNeighborsClassifier

            mean, std = self.feature_mean, self.feature_std
            assert mean is not None and std is not None  # fit and load set them with samples
            self._knn = KNeighborsClassifier(n_neighbors=k, algorithm="kd_tree").fit(
                (self.samples - mean) / std, self.labels)
        return self._knn

    # ---------------------------------------------------------------- pixels
    def fruit_fraction(self, rgb: NDArray[np.uint8], scale: float) -> NDArray[np.float32]:
        """(H, W) fraction of the ``k`` nearest training pixels that are fruit.

        Features are quantised (RGB in steps of 4 grey levels, ``sqrt(S)`` in steps of 1) and
        the KNN is evaluated once per distinct cell present in the image, at its centre: exact
        KNN on the quantised features, and far fewer queries than pixels.
        """
        rgb = check_rgb("rgb", rgb)
        s = check_scale(scale)
        knn = self._classifier()
        codes = _quantise(pixel_features(rgb, s, self.params)).ravel()
        uniq, inverse = np.unique(codes, return_inverse=True)
        mean, std = self.feature_mean, self.feature_std
        assert mean is not None and std is not None  # set with the samples _classifier checked
        cells = (_cell_centres(uniq) - mean) / std
        prob = knn.predict_proba(cells)
        fruit_col = list(knn.classes_).index(True) if True in knn.classes_ else None
        frac = prob[:, fruit_col] if fruit_col is not None else np.zeros(len(uniq))
        return frac[inverse].reshape(rgb.shape[:2]).astype(np.float32)

    def trunk_index(self, rgb_pixels: NDArray[np.uint8]) -> float:
        """``sigma = mean_i [P(I_i | fruit) - P(I_i | trunk)]`` of (N, 3) blob pixels (5.2.4)."""
        if self.fruit_hist is None or self.trunk_hist is None:
            raise ValidationError("model: not trained (call fit or load a model file)")
        self._check_params()
        b = _colour_bin(np.asarray(rgb_pixels).reshape(-1, 3), self.params.colour_bins)
        return float(np.mean(self.fruit_hist[b] - self.trunk_hist[b])) if b.size else 0.0

    # ---------------------------------------------------------------- counting
    def count(self, rgb: NDArray[np.uint8], scale: float,
              fraction: NDArray[np.floating] | None = None) -> CountResult:
        """Count fruit in one image.

        Parameters
        ----------
        rgb : (H, W, 3) uint8 ndarray
        scale : float
            Image width / 4752.
        fraction : (H, W) float ndarray, optional
            :meth:`fruit_fraction` of this image by this model, when already computed (a
            calibration that varies only the later stages' parameters reuses it).

        Returns
        -------
        CountResult
            Detections are the accepted ellipses (centre, ``pi a b``, bounding box, ellipse,
            score ``1 / (1 + Delta_T)``). ``mask``: the extended blobs that passed the trunk
            test. ``stages``: ``fruit_pixels`` (KNN majority), ``seeds`` (opened),
            ``extended``, ``trunk_rejected`` (blobs with ``sigma < tau``) and ``ellipses``.

        References
        ----------
        Dissertation 5.2.4 "Approach B" and Table 5.3; Linker, Cohen & Naor (2012), Comput.
        Electron. Agric. 81:45-57.
        """
        rgb = check_rgb("rgb", rgb)
        s = check_scale(scale)
        p = self.params
        h, w = rgb.shape[:2]
        if fraction is None:
            frac = self.fruit_fraction(rgb, s)
        else:
            frac = np.asarray(fraction)
            if frac.shape != (h, w):
                raise ValidationError(f"fraction: expected the image's shape {(h, w)}, got "
                                      f"{frac.shape}")
        st: dict[str, NDArray] = {"fruit_pixels": frac > 0.5}
        r_open = p.opening_radius_px * s
        seeds = st["fruit_pixels"].astype(np.uint8)
        if r_open >= 0.5:
            seeds = u8(cv2.morphologyEx(seeds, cv2.MORPH_OPEN, disk(r_open)))
        st["seeds"] = seeds.astype(bool)
        reach = cv2.dilate(seeds, disk(p.extension_px * s)).astype(bool)
        grow = ((frac >= p.extend_fraction) & reach) | st["seeds"]
        n, labels = cv2.connectedComponents(grow.astype(np.uint8), connectivity=8)
        has_seed = np.zeros(n, bool)
        has_seed[np.unique(labels[st["seeds"]])] = True
        has_seed[0] = False
        extended = has_seed[labels]
        st["extended"] = extended
        labels = np.where(extended, labels, 0)
        rejected = np.zeros((h, w), bool)
        accepted_blobs = np.zeros((h, w), bool)
        candidates: list[_Candidate] = []
        min_area = np.pi * (p.d_min_px * s / 2.0) ** 2
        objs = _label_slices(labels, n)
        for lab, (ys, xs) in objs.items():
            if len(ys) < min_area:
                continue
            if self.trunk_index(rgb[ys, xs]) < p.tau:
                rejected[ys, xs] = True
                continue
            accepted_blobs[ys, xs] = True
            candidates.extend(self._blob_candidates(lab, ys, xs, labels, s, (h, w)))
        st["trunk_rejected"] = rejected
        dets, ell_mask = self._select(candidates, (h, w))
        st["ellipses"] = ell_mask
        return CountResult(detections=dets, mask=accepted_blobs, stages=st)

    def _blob_candidates(self, lab: int, ys: NDArray, xs: NDArray, labels: NDArray,
                         s: float, shape: tuple[int, int]) -> list[_Candidate]:
        p = self.params
        h, w = shape
        pad = 2
        x0, y0 = max(int(xs.min()) - pad, 0), max(int(ys.min()) - pad, 0)
        x1, y1 = min(int(xs.max()) + pad + 1, w), min(int(ys.max()) + pad + 1, h)
        blob = (labels[y0:y1, x0:x1] == lab)
        contours, _ = cv2.findContours(blob.astype(np.uint8), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_NONE)
        if not contours:
            return []
        c = max(contours, key=len).reshape(-1, 2) + np.array([x0, y0])
        arcs = split_contour_into_arcs(c, shape, max(p.concavity_depth_px * s, 1.5),
                                       p.l_int_px * s)
        arcs = sorted(arcs, key=len, reverse=True)[:8]
        single: dict[int, tuple | None] = {}
        out = []
        for size in range(1, min(p.max_arcs, len(arcs)) + 1):
            for group in itertools.combinations(range(len(arcs)), size):
                pts = np.concatenate([arcs[i] for i in group])
                ell = fit_arcs_ellipse(pts)
                if size == 1:
                    single[group[0]] = ell
                if ell is None:
                    continue
                cx, cy, a, b, _ = ell
                if b < p.r_min_px * s or a > p.r_max_px * s:
                    continue
                if size > 1 and any((e := single.get(i)) is not None and np.hypot(
                        e[0] - cx, e[1] - cy) > p.d_max_px * s for i in group):
                    continue
                box = _ellipse_box(ell, shape)
                em = _ellipse_mask(ell, box)
                if not em.any():
                    continue
                inside = labels[box[1]:box[3], box[0]:box[2]] == lab
                if (em & inside).sum() < p.min_fill * em.sum():
                    continue
                score = model_distance([arcs[i] for i in group], ell, s, p)
                if score.distance <= p.distance_max:
                    out.append(_Candidate(score, ell, frozenset((lab, i) for i in group),
                                          box, em))
        return out

    def _select(self, cands: list[_Candidate], shape: tuple[int, int]
                ) -> tuple[tuple[FruitDetection, ...], NDArray[np.bool_]]:
        p = self.params
        chosen: list[_Candidate] = []
        used: set = set()
        for c in sorted(cands, key=lambda c: c.score.distance):
            if c.arcs & used:
                continue
            ok = True
            for o in chosen:
                ix0, iy0 = max(c.box[0], o.box[0]), max(c.box[1], o.box[1])
                ix1, iy1 = min(c.box[2], o.box[2]), min(c.box[3], o.box[3])
                if ix1 <= ix0 or iy1 <= iy0:
                    continue
                a = c.mask[iy0 - c.box[1]:iy1 - c.box[1], ix0 - c.box[0]:ix1 - c.box[0]]
                b = o.mask[iy0 - o.box[1]:iy1 - o.box[1], ix0 - o.box[0]:ix1 - o.box[0]]
                inter = int((a & b).sum())
                if inter > p.overlap_max * min(c.mask.sum(), o.mask.sum()):
                    ok = False
                    break
            if ok:
                chosen.append(c)
                used |= c.arcs
        ell_mask = np.zeros(shape, bool)
        dets = []
        for c in chosen:
            x0, y0, x1, y1 = c.box
            ell_mask[y0:y1, x0:x1] |= c.mask
            cx, cy, semi_a, semi_b, _ = c.ellipse
            dets.append(FruitDetection(centre_xy=np.array([cx, cy]),
                                       area_px=float(np.pi * semi_a * semi_b),
                                       bbox=c.box, ellipse=c.ellipse,
                                       score=1.0 / (1.0 + c.score.distance)))
        return tuple(dets), ell_mask

    # ---------------------------------------------------------------- files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model as ``.npz`` (arrays and a JSON header, no pickle), atomically."""
        arrays = {
            "samples": self.samples, "labels": self.labels, "feature_mean": self.feature_mean,
            "feature_std": self.feature_std, "fruit_hist": self.fruit_hist,
            "trunk_hist": self.trunk_hist}
        if any(v is None for v in arrays.values()):  # fit and load set all of them together
            raise ValidationError("model: not trained")
        header = {"format": MODEL_FORMAT, "version": MODEL_VERSION,
                  "params": asdict(self.params), "training": self.training}
        return save_npz_model(path, header, {k: v for k, v in arrays.items() if v is not None})

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MethodB:
        """Read a model written by :meth:`save`; a wrong file gives an error naming it."""
        path = Path(path)
        names = ("samples", "labels", "feature_mean", "feature_std", "fruit_hist",
                 "trunk_hist")
        header, arrays = load_npz_model(path, names, model_format=MODEL_FORMAT,
                                        version=MODEL_VERSION,
                                        what="method-B model written by MethodB.save")
        known = {f.name for f in fields(MethodBParams)}
        raw = header.get("params", {})
        unknown = sorted(set(raw) - known)
        if unknown:
            raise ValidationError(f"{path}: unknown parameters {unknown}")
        params = MethodBParams(**raw)
        x, y = arrays["samples"], arrays["labels"]
        nb = params.colour_bins ** 3
        if x.ndim != 2 or x.shape[1] != 4 or y.shape != (len(x),) or y.dtype != np.bool_ or \
                arrays["feature_mean"].shape != (4,) or arrays["feature_std"].shape != (4,) or \
                arrays["fruit_hist"].shape != (nb,) or arrays["trunk_hist"].shape != (nb,):
            raise ValidationError(f"{path}: inconsistent arrays (samples {x.shape}, labels "
                                  f"{y.shape} {y.dtype}, histograms "
                                  f"{arrays['fruit_hist'].shape}; expected (N, 4), (N,) bool, "
                                  f"({nb},))")
        m = cls(params)
        m.samples, m.labels = x.astype(np.float32), y
        m.feature_mean, m.feature_std = arrays["feature_mean"], arrays["feature_std"]
        m.fruit_hist, m.trunk_hist = arrays["fruit_hist"], arrays["trunk_hist"]
        m.training = header.get("training", {})
        return m


def _label_slices(labels: NDArray[np.int32], n: int) -> dict[int, tuple[NDArray, NDArray]]:
    """Pixel coordinates ``(ys, xs)`` of each non-zero label."""
    ys, xs = np.nonzero(labels)
    lab = labels[ys, xs]
    order = np.argsort(lab, kind="stable")
    ys, xs, lab = ys[order], xs[order], lab[order]
    bounds = np.flatnonzero(np.diff(lab)) + 1
    out = {}
    for seg_y, seg_x, seg_l in zip(np.split(ys, bounds), np.split(xs, bounds),
                                   np.split(lab, bounds)):
        if seg_l.size:
            out[int(seg_l[0])] = (seg_y, seg_x)
    return out
