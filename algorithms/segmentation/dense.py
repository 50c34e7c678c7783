"""Dense textured-fruit segmentation (dissertation 4.2, after Fulkerson et al. 2009).

Training (4.2.1): superpixels of every training image; dense SIFT; a dictionary of ``V`` visual
words by k-means over ``D`` randomly chosen descriptors; per superpixel a histogram of the words
of the descriptors centred in it, summed with those of the superpixels within ``N`` hops in the
adjacency graph and L1-normalised; ``H`` histograms per image (half fruit, half not, each
labelled by the majority of its pixels) train an RBF SVM (or an RBF on the chi-squared
distance, as Fulkerson et al.'s code does) whose ``C`` and ``gamma`` are chosen by
cross-validation; a CRF over the superpixel graph whose pairwise weight is fitted on training
images by grid search on intersection-over-union.

Testing (4.2.2): superpixels, words, histograms, the SVM's fruit probability per superpixel
(the confidence map), a threshold, and optionally the CRF, solved exactly by a graph cut.
"""

from __future__ import annotations

import enum
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from algorithms.checks import NON_NEGATIVE, UNIT, Interval, check_rgb, coerce_enum, validated
from algorithms.colour import skimage_lab_from_rgb
from algorithms.errors import ValidationError
from algorithms.model_files import load_npz_model, save_npz_model
from algorithms.segmentation.dsift import DenseSiftParams, dense_sift, grid_centres
from algorithms.segmentation.superpixels import (
    SuperpixelGraph,
    SuperpixelParams,
    superpixel_graph,
    superpixels,
)

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "CrfParams", "DenseSegmenter", "ImageFeatures",
           "SegmentationParams", "SegmentationResult", "SvmKernel", "SvmParams", "crf_labels",
           "feature_size", "image_features", "neighbour_histograms", "real_image_params",
           "superpixel_features", "train_colour_dictionary"]

#: what a model file says it is, and the version of its layout
MODEL_FORMAT = "vismon-dense-segmenter"
MODEL_VERSION = 1

Progress = Callable[[int, int, str], None]


class SvmKernel(enum.StrEnum):
    """The distance inside the superpixel classifier's kernel ``K = exp(-gamma d(p, q))``."""

    #: Squared Euclidean distance of the L1-normalised histograms (the chapter's RBF SVM).
    RBF = "rbf"
    #: Chi-squared distance ``sum (p - q)^2 / (p + q)`` (Fulkerson et al.'s code).
    CHI2 = "chi2"


@dataclass(frozen=True, kw_only=True)
@validated(threshold=UNIT, near_fraction=UNIT, near_hops=Interval(1, 10, integer=True))
class SvmParams:
    """The superpixel classifier (4.2.3).

    Attributes
    ----------
    kernel : SvmKernel
        RBF on the L1-normalised histograms (the chapter), or an RBF on the chi-squared
        distance (Fulkerson et al.'s code, ``K = exp(-gamma chi2(p, q))``).
    c_grid, gamma_grid : list of float
        Candidates for ``C`` and ``gamma`` (``gamma`` as a multiple of ``1 / mean distance``
        of the training histograms, so the grid suits either kernel); chosen by
        ``folds``-fold cross-validation.
    folds : int
    per_image : int
        Training histograms drawn per image, half fruit and half not (4.2.3: 100).
    threshold : float
        A superpixel is fruit when its fruit probability exceeds this (4.2.3's threshold).
    near_fraction : float
        Our addition: the share of an image's non-fruit histograms drawn from the non-fruit
        superpixels within ``near_hops`` of fruit (the crowns, the shadows between fruit, the
        belt at their edge), the rest from the others. 0 is the chapter's uniform draw, in
        which the easy far background dominates.
    near_hops : int
        What "near" means for ``near_fraction``, in superpixel hops.
    """

    kernel: SvmKernel = SvmKernel.RBF
    c_grid: tuple[float, ...] = (1.0, 10.0, 100.0)
    gamma_grid: tuple[float, ...] = (0.5, 1.0, 2.0)
    folds: int = 3
    per_image: int = 100
    threshold: float = 0.5
    near_fraction: float = 0.0
    near_hops: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "kernel", coerce_enum("SvmParams.kernel", self.kernel, SvmKernel))


@dataclass(frozen=True, kw_only=True)
@validated(weight_grid=NON_NEGATIVE,
           min_probability=Interval(0.0, 0.5, low_open=True, high_open=True))
class CrfParams:
    """The CRF over the superpixel graph (Fulkerson et al. 2009).

    Unary: ``-log p`` of each label from the SVM. Pairwise (Potts, between adjacent superpixels
    that take different labels): ``weight * boundary_px / (1 + |Lab_i - Lab_j|)``. ``weight`` is
    chosen from ``weight_grid`` on training images (largest mean intersection-over-union).
    """

    weight_grid: tuple[float, ...] = (0.0, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
    min_probability: float = 1e-4


@dataclass(frozen=True, kw_only=True)
class SegmentationParams:
    """All of the method's parameters (defaults: dissertation 4.2.3).

    Attributes
    ----------
    words : int
        Dictionary size ``V`` (100).
    dictionary_descriptors : int
        ``D``, descriptors drawn over all training images for k-means (1 000 000).
    neighbours : int
        ``N``: superpixels within this many hops join a histogram (4.3: 2 is best).
    use_crf : bool
    own_histogram : bool
        Our addition: the superpixel's own word histogram (``N = 0``) beside the
        ``N``-neighbour one. The neighbourhood says that fruit is near, the superpixel's own
        words whether it is fruit itself: on real conveyor images the chapter's histograms
        call the crowns and the shadows between touching fruit "fruit" (False: the chapter's).
    colour_words : int
        Our addition: a dictionary of this many CIELAB colours (k-means over
        ``colour_descriptors`` training pixels), and the superpixel's own histogram of them
        beside the word histograms (0: none, the chapter's texture-only signature).
    colour_descriptors : int
        Pixels drawn over all training images for the colour dictionary.

    The feature of a superpixel is its parts (``N``-neighbour words, then its own words and
    its colours when switched on), each L1-normalised, side by side and divided by their
    number, so that it still sums to 1.
    """

    superpixels: SuperpixelParams = field(default_factory=SuperpixelParams)
    sift: DenseSiftParams = field(default_factory=DenseSiftParams)
    words: int = 100
    dictionary_descriptors: int = 1_000_000
    neighbours: int = 2
    svm: SvmParams = field(default_factory=SvmParams)
    crf: CrfParams = field(default_factory=CrfParams)
    use_crf: bool = True
    own_histogram: bool = False
    colour_words: int = 0
    colour_descriptors: int = 200_000

    def __post_init__(self) -> None:
        if self.words < 2:
            raise ValidationError(f"words: expected >= 2, got {self.words}")
        if self.dictionary_descriptors < self.words:
            raise ValidationError("dictionary_descriptors: expected at least `words` "
                                  f"({self.words}), got {self.dictionary_descriptors}")
        if not 0 <= self.neighbours <= 10:
            raise ValidationError(f"neighbours: expected 0..10, got {self.neighbours}")
        if self.colour_words != 0 and not 2 <= self.colour_words <= 4096:
            raise ValidationError(f"colour_words: expected 0 (none) or 2..4096, got "
                                  f"{self.colour_words}")
        if self.colour_words and self.colour_descriptors < self.colour_words:
            raise ValidationError("colour_descriptors: expected at least `colour_words` "
                                  f"({self.colour_words}), got {self.colour_descriptors}")


def real_image_params() -> SegmentationParams:
    """4.2's method with our additions for real images (own histogram, colours, near negatives).

    On the shared conveyor pineapples (``../shared/data/fruit/pineapple_conveyor_measure-
    pineapple``, 720 px wide) the chapter's histograms take the crowns and the shadows between
    touching fruit for fruit: 4.09 % of the frame falsely fruit, 94.56 % pixel accuracy.
    Chosen on images ``i mod 4`` in {0, 1} (training) and ``i mod 4 = 2`` (scoring) of that
    set's sorted list, never on ``i mod 4 = 3``: the superpixel's own word histogram beside
    the ``N = 2`` one, 32 CIELAB colour words, and all non-fruit training superpixels drawn
    near fruit gave 96.66 % and 1.75 % there (a 300-word dictionary, ``N = 1`` or 3, the
    neighbours' colours, 970 px frames and finer superpixels each changed the accuracy by
    0.2 points or less). The chapter's values otherwise (4.2.3).
    """
    return SegmentationParams(own_histogram=True, colour_words=32,
                              svm=SvmParams(near_fraction=1.0))


# --------------------------------------------------------------------------------------------
# features
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ImageFeatures:
    """An image's superpixels, graph and, once a dictionary exists, its word counts.

    The dense SIFT descriptors are not held: at step 1 they are 128 float32 per pixel (177 MB
    for a 720x480 frame, so a scenario's 60 frames took 12 GB), and they are needed only to
    draw the dictionary's sample and to count each dictionary's words, so
    :attr:`descriptors` recomputes them from the image (about 0.12 s at 720x480) each time.

    Attributes
    ----------
    labels : (H, W) int32 superpixel ids
    graph : SuperpixelGraph
    owner : (M,) int64
        Superpixel containing each descriptor's centre (descriptors whose centre lies in the
        image, in :meth:`DenseSift.flat` order).
    rgb : (H, W, 3) uint8
        The image (a private copy).
    sift : DenseSiftParams
    """

    labels: NDArray[np.int32]
    graph: SuperpixelGraph
    owner: NDArray[np.int64]
    rgb: NDArray[np.uint8]
    sift: DenseSiftParams
    _counts: dict = field(default_factory=dict, init=False, repr=False)

    @property
    def descriptors(self) -> NDArray[np.float32]:
        """(M, 128) float32 dense SIFT descriptors, recomputed from :attr:`rgb`."""
        return dense_sift(self.rgb, self.sift).flat()

    def word_counts(self, centroids: NDArray[np.float32]) -> NDArray[np.float64]:
        """(K, V) counts of each word among the descriptors of each superpixel.

        Remembered per dictionary, so models that share one (one per N, per target) assign
        the words of an image once.
        """
        key = (centroids.shape, centroids.tobytes())
        if key not in self._counts:
            self._counts[key] = _counts_per_superpixel(
                self.owner, assign_words(self.descriptors, centroids), self.graph.n,
                len(centroids))
        return self._counts[key]

    def colour_counts(self, colours: NDArray[np.float32]) -> NDArray[np.float64]:
        """(K, C) counts of each CIELAB colour word among the pixels of each superpixel."""
        key = ("colour", colours.shape, colours.tobytes())
        if key not in self._counts:
            self._counts[key] = _counts_per_superpixel(
                self.labels.ravel().astype(np.int64), assign_words(self.lab_pixels(), colours),
                self.graph.n, len(colours))
        return self._counts[key]

    def lab_pixels(self) -> NDArray[np.float32]:
        """(H * W, 3) float32 CIELAB of the pixels, in raster order."""
        return skimage_lab_from_rgb(self.rgb).reshape(-1, 3).astype(np.float32)


def _counts_per_superpixel(owner: NDArray[np.int64], words: NDArray[np.int64], n: int, v: int
                           ) -> NDArray[np.float64]:
    """(n, v) float64: how often each of ``v`` words occurs in each of ``n`` superpixels."""
    return np.bincount(owner * v + words, minlength=n * v).reshape(n, v).astype(np.float64)


def image_features(rgb: NDArray[np.uint8], params: SegmentationParams) -> ImageFeatures:
    """Superpixels, their graph and the dense SIFT grid of one image."""
    labels = superpixels(rgb, params.superpixels)
    graph = superpixel_graph(labels, rgb)
    h, w = labels.shape
    c = grid_centres(h, w, params.sift)
    xi = np.clip(np.floor(c[:, 0]).astype(np.int64), 0, w - 1)
    yi = np.clip(np.floor(c[:, 1]).astype(np.int64), 0, h - 1)
    return ImageFeatures(labels, graph, labels[yi, xi].astype(np.int64),
                         np.array(rgb, np.uint8, copy=True), params.sift)


def assign_words(descriptors: NDArray[np.float32], centroids: NDArray[np.float32],
                 chunk: int = 65536) -> NDArray[np.int64]:
    """Nearest centroid of each descriptor (squared Euclidean), in chunks."""
    c = centroids.astype(np.float32)
    cc = np.einsum("ij,ij->i", c, c)
    out = np.empty(len(descriptors), np.int64)
    for s in range(0, len(descriptors), chunk):
        d = descriptors[s:s + chunk]
        out[s:s + chunk] = np.argmin(cc[None, :] - 2.0 * (d @ c.T), axis=1)
    return out


def neighbour_histograms(counts: NDArray[np.float64], graph: SuperpixelGraph, hops: int
                         ) -> NDArray[np.float64]:
    """Each superpixel's word counts summed over those within ``hops``, L1-normalised."""
    return _l1(graph.within_hops(hops).astype(np.float64) @ counts)


def _l1(counts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows divided by their sums (rows of zeros stay zero)."""
    total = counts.sum(axis=1, keepdims=True)
    return np.divide(counts, total, out=np.zeros_like(counts), where=total > 0)


def superpixel_features(f: ImageFeatures, params: SegmentationParams,
                        centroids: NDArray[np.float32], colours: NDArray[np.float32] | None
                        ) -> NDArray[np.float64]:
    """(K, D) feature of each superpixel (:class:`SegmentationParams` says which parts).

    Its ``N``-neighbour word histogram (4.2.1), then its own word histogram and its
    colour-word histogram where ``params`` switches them on (each L1-normalised, side by side,
    divided by their number).
    """
    counts = f.word_counts(centroids)
    parts = [neighbour_histograms(counts, f.graph, params.neighbours)]
    if params.own_histogram:
        parts.append(_l1(counts))
    if params.colour_words:
        if colours is None:
            raise ValidationError("model: colour_words is set but the colour dictionary is "
                                  "missing")
        parts.append(_l1(f.colour_counts(colours)))
    return parts[0] if len(parts) == 1 else np.hstack(parts) / len(parts)


def _training_rows(t: NDArray[np.bool_], graph: SuperpixelGraph, svm: SvmParams,
                   rng: np.random.Generator) -> list[tuple[NDArray[np.int64], bool]]:
    """The superpixels of one image that train the SVM, with their label.

    ``per_image // 2`` fruit and as many non-fruit superpixels (fewer where an image has
    fewer), drawn without replacement; with ``near_fraction`` that share of the non-fruit ones
    comes from those within ``near_hops`` of fruit.
    """
    half = svm.per_image // 2
    if svm.near_fraction == 0:
        pools = [(np.flatnonzero(t), half, True), (np.flatnonzero(~t), half, False)]
    else:
        near = (graph.within_hops(svm.near_hops).astype(np.float64)
                @ t.astype(np.float64)) > 0
        n_near = int(round(half * svm.near_fraction))
        pools = [(np.flatnonzero(t), half, True), (np.flatnonzero(~t & near), n_near, False),
                 (np.flatnonzero(~t & ~near), half - n_near, False)]
    out = []
    for idx, n, want in pools:
        if idx.size and n:
            out.append((rng.choice(idx, size=min(n, idx.size), replace=False), want))
    return out


def majority_labels(labels: NDArray[np.int32], mask: NDArray[np.bool_], n: int
                    ) -> NDArray[np.bool_]:
    """Whether most pixels of each superpixel are in ``mask``."""
    fruit = np.bincount(labels.ravel(), mask.ravel().astype(np.float64), minlength=n)
    size = np.bincount(labels.ravel(), minlength=n)
    return fruit * 2 > size


# --------------------------------------------------------------------------------------------
# SVM (kept as arrays so the model file needs no pickle)
# --------------------------------------------------------------------------------------------


def _distances(x: NDArray, y: NDArray, kernel: SvmKernel) -> NDArray[np.float64]:
    if kernel is SvmKernel.RBF:
        xx = np.einsum("ij,ij->i", x, x)[:, None]
        yy = np.einsum("ij,ij->i", y, y)[None, :]
        return np.maximum(xx + yy - 2.0 * x @ y.T, 0.0)
    from sklearn.metrics.pairwise import additive_chi2_kernel

    return -additive_chi2_kernel(x, y)  # sum (x - y)^2 / (x + y)


@dataclass(frozen=True, eq=False)
class _Svm:
    kernel: SvmKernel
    gamma: float
    support: NDArray[np.float64]
    dual: NDArray[np.float64]
    intercept: float
    prob_a: float
    prob_b: float
    c: float

    def decision(self, x: NDArray) -> NDArray[np.float64]:
        k = np.exp(-self.gamma * _distances(np.asarray(x, np.float64), self.support,
                                            self.kernel))
        return k @ self.dual + self.intercept

    def probability(self, x: NDArray) -> NDArray[np.float64]:
        """Platt-scaled probability of the fruit class."""
        f = self.decision(x)
        return 1.0 / (1.0 + np.exp(np.clip(self.prob_a * f + self.prob_b, -50, 50)))


def _fit_svm(x: NDArray, y: NDArray[np.bool_], p: SvmParams, seed: int) -> _Svm:
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import GridSearchCV, StratifiedKFold, cross_val_predict
    from sklearn.svm import SVC

    d = _distances(x, x, p.kernel)
    scale = 1.0 / max(float(d[np.triu_indices(len(x), 1)].mean()), 1e-12)
    folds = min(p.folds, int(y.sum()), int((~y).sum()))
    if folds < 2:
        raise ValidationError("training: need at least two fruit and two non-fruit superpixels")
    best: tuple[float, float, float] | None = None
    cv = StratifiedKFold(folds, shuffle=True, random_state=seed)
    for gamma in (g * scale for g in p.gamma_grid):
        search = GridSearchCV(SVC(kernel="precomputed"), {"C": list(p.c_grid)}, cv=cv)
        search.fit(np.exp(-gamma * d), y)
        if best is None or search.best_score_ > best[0]:
            best = (search.best_score_, gamma, search.best_params_["C"])
    assert best is not None  # gamma_grid is not empty
    _, gamma, c = best
    k = np.exp(-gamma * d)
    svc = SVC(kernel="precomputed", C=c).fit(k, y)
    # Platt scaling on cross-validated decision values: P(fruit) = 1 / (1 + exp(A f + B))
    f = cross_val_predict(SVC(kernel="precomputed", C=c), k, y, cv=cv,
                          method="decision_function")
    lr = LogisticRegression(C=1e6).fit(f[:, None], y)
    sv = svc.support_
    # SVC's decision is positive for classes_[1] (True = fruit)
    return _Svm(p.kernel, float(gamma), x[sv].astype(np.float64),
                svc.dual_coef_[0].astype(np.float64), float(svc.intercept_[0]),
                float(-lr.coef_[0, 0]), float(-lr.intercept_[0]), float(c))


# --------------------------------------------------------------------------------------------
# CRF
# --------------------------------------------------------------------------------------------


def crf_labels(prob: NDArray[np.float64], graph: SuperpixelGraph, weight: float,
               min_probability: float = 1e-4) -> NDArray[np.bool_]:
    """Exact binary CRF labelling (graph cut) of the superpixels; True = fruit."""
    import maxflow

    p = np.clip(prob, min_probability, 1 - min_probability)
    if weight <= 0 or graph.n == 0:
        return p > 0.5
    g = maxflow.Graph[float](graph.n, graph.adjacency.nnz)
    nodes = g.add_nodes(graph.n)
    # source side = fruit: a fruit node pays its sink capacity, -log p
    g.add_grid_tedges(nodes, -np.log(1 - p), -np.log(p))
    upper = sp.triu(graph.boundary_px, k=1).tocoo()
    dlab = np.linalg.norm(graph.mean_lab[upper.row] - graph.mean_lab[upper.col], axis=1)
    w = weight * upper.data / (1.0 + dlab)
    for i, j, c in zip(upper.row.tolist(), upper.col.tolist(), w.tolist()):
        g.add_edge(i, j, c, c)
    g.maxflow()
    return np.asarray(g.get_grid_segments(nodes)) == 0


# --------------------------------------------------------------------------------------------
# the segmenter
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SegmentationResult:
    """One image's output.

    Attributes
    ----------
    mask : (H, W) bool
        Fruit pixels (after the CRF when it is used).
    confidence : (H, W) float32
        The SVM's fruit probability of each pixel's superpixel.
    superpixels : (H, W) int32
    svm_mask : (H, W) bool
        Fruit pixels before the CRF.
    """

    mask: NDArray[np.bool_]
    confidence: NDArray[np.float32]
    superpixels: NDArray[np.int32]
    svm_mask: NDArray[np.bool_]


def _check_pair(i: int, rgb: NDArray, mask: NDArray) -> None:
    check_rgb(f"images[{i}]", rgb)
    if not isinstance(mask, np.ndarray) or mask.shape != rgb.shape[:2]:
        raise ValidationError(f"masks[{i}]: expected an (H, W) mask of the image's size "
                              f"{rgb.shape[:2]}, got {getattr(mask, 'shape', None)}")


class DenseSegmenter:
    """Train on images with fruit masks; segment new images (4.2.1-4.2.2).

    Parameters
    ----------
    params : SegmentationParams
    """

    def __init__(self, params: SegmentationParams | None = None) -> None:
        self.params = params or SegmentationParams()
        self.centroids: NDArray[np.float32] | None = None
        #: CIELAB colour words (``colour_words`` x 3), when the parameters use them
        self.colours: NDArray[np.float32] | None = None
        self.svm: _Svm | None = None
        self.crf_weight: float = 0.0
        self.training: dict = {}

    # ---------------------------------------------------------------- training
    def fit(self, images: Sequence[NDArray[np.uint8]], masks: Sequence[NDArray],
            seed: int = 0, progress: Progress | None = None,
            features: Sequence[ImageFeatures] | None = None) -> DenseSegmenter:
        """Train the dictionary, the SVM and the CRF weight.

        ``features`` (from :func:`image_features` with the same parameters) may be passed to
        reuse work across several fits (e.g. one per ``N``).
        """
        if len(images) != len(masks) or not images:
            raise ValidationError(f"images, masks: expected equal non-empty lists, got "
                                  f"{len(images)} and {len(masks)}")
        for i, (im, m) in enumerate(zip(images, masks)):
            _check_pair(i, im, m)
        report = progress or (lambda *a: None)
        p = self.params
        rng = np.random.default_rng(seed)
        feats = list(features) if features is not None else []
        for i, im in enumerate(images[len(feats):], start=len(feats)):
            feats.append(image_features(im, p))
            report(i + 1, len(images), "training features")
        self.centroids = self.centroids if self.centroids is not None else \
            train_dictionary(feats, p.words, p.dictionary_descriptors, rng)
        if p.colour_words and self.colours is None:
            self.colours = train_colour_dictionary(feats, p.colour_words,
                                                   p.colour_descriptors, rng)
        xs, ys, hists = [], [], []
        for f, m in zip(feats, masks):
            h = superpixel_features(f, p, self.centroids, self.colours)
            t = majority_labels(f.labels, np.asarray(m, bool), f.graph.n)
            hists.append(h)
            for pick, want in _training_rows(t, f.graph, p.svm, rng):
                xs.append(h[pick])
                ys.append(np.full(len(pick), want))
        x, y = np.concatenate(xs), np.concatenate(ys)
        self.svm = _fit_svm(x, y, p.svm, seed)
        report(1, 1, "svm")
        # CRF weight: best mean IoU of the training images' superpixel labellings
        scores = {}
        for wgt in p.crf.weight_grid:
            ious = []
            for f, h, m in zip(feats, hists, masks):
                lab = crf_labels(self.svm.probability(h), f.graph, wgt, p.crf.min_probability)
                pred = lab[f.labels]
                m = np.asarray(m, bool)
                union = (pred | m).sum()
                ious.append((pred & m).sum() / union if union else 1.0)
            scores[wgt] = float(np.mean(ious))
        self.crf_weight = max(scores, key=lambda k: (scores[k], -k))
        self.training = {"images": len(images), "histograms": len(x), "fruit_histograms":
                         int(y.sum()), "svm_c": self.svm.c, "svm_gamma": self.svm.gamma,
                         "support_vectors": len(self.svm.support), "crf_weight":
                         self.crf_weight, "crf_iou_by_weight": scores}
        return self

    # ---------------------------------------------------------------- testing
    def predict(self, rgb: NDArray[np.uint8], features: ImageFeatures | None = None,
                use_crf: bool | None = None) -> SegmentationResult:
        """Segment one image (``features`` reuses :func:`image_features` output)."""
        if self.svm is None or self.centroids is None:
            raise ValidationError("model: not trained (call fit or load a model file)")
        check_rgb("rgb", rgb)
        p = self.params
        f = features or image_features(rgb, p)
        prob = self.svm.probability(superpixel_features(f, p, self.centroids, self.colours))
        svm_lab = prob > p.svm.threshold
        crf = p.use_crf if use_crf is None else use_crf
        lab = crf_labels(prob, f.graph, self.crf_weight, p.crf.min_probability) if crf \
            else svm_lab
        return SegmentationResult(lab[f.labels], prob[f.labels].astype(np.float32), f.labels,
                                  svm_lab[f.labels])

    # ---------------------------------------------------------------- files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model (``.npz``: arrays and a JSON header, no pickle), atomically."""
        if self.svm is None or self.centroids is None:
            raise ValidationError("model: not trained")
        header = {"format": MODEL_FORMAT, "version": MODEL_VERSION,
                  "params": asdict(self.params), "svm": {
                      "kernel": self.svm.kernel, "gamma": self.svm.gamma, "c": self.svm.c,
                      "intercept": self.svm.intercept, "prob_a": self.svm.prob_a,
                      "prob_b": self.svm.prob_b}, "crf_weight": self.crf_weight,
                  "training": self.training}
        arrays: dict[str, NDArray] = {"centroids": self.centroids,
                                      "support": self.svm.support, "dual": self.svm.dual}
        if self.colours is not None:
            arrays["colour_centroids"] = self.colours
        return save_npz_model(path, header, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> DenseSegmenter:
        """Read a model written by :meth:`save`; a wrong file gives an error naming it."""
        path = Path(path)
        header, arrays = load_npz_model(
            path, ("centroids", "support", "dual"), model_format=MODEL_FORMAT,
            version=MODEL_VERSION, what="segmentation model written by testbed segment train",
            optional=("colour_centroids",))
        params = _params_from_dict(header["params"])
        c, s, d = arrays["centroids"], arrays["support"], arrays["dual"]
        dims = feature_size(params)
        if c.shape != (params.words, 128) or s.ndim != 2 or s.shape[1] != dims or \
                d.shape != (len(s),):
            raise ValidationError(f"{path}: inconsistent arrays (centroids {c.shape}, support "
                                  f"{s.shape}, dual {d.shape}) for {params.words} words and "
                                  f"features of {dims}")
        m = cls(params)
        m.centroids = c.astype(np.float32)
        if params.colour_words:
            colours = arrays.get("colour_centroids")
            if colours is None or colours.shape != (params.colour_words, 3):
                raise ValidationError(f"{path}: colour_centroids of shape "
                                      f"{getattr(colours, 'shape', None)}, expected "
                                      f"({params.colour_words}, 3)")
            m.colours = colours.astype(np.float32)
        sv = header["svm"]
        m.svm = _Svm(coerce_enum(f"{path}: svm.kernel", sv["kernel"], SvmKernel),
                     float(sv["gamma"]), s, d, float(sv["intercept"]),
                     float(sv["prob_a"]), float(sv["prob_b"]), float(sv["c"]))
        m.crf_weight = float(header["crf_weight"])
        m.training = header.get("training", {})
        return m


def feature_size(params: SegmentationParams) -> int:
    """Length of :func:`superpixel_features`' rows under ``params``."""
    return params.words * (2 if params.own_histogram else 1) + params.colour_words


def train_colour_dictionary(feats: Sequence[ImageFeatures], words: int, count: int,
                            rng: np.random.Generator) -> NDArray[np.float32]:
    """k-means (mini-batch) CIELAB colour words of ``count`` pixels drawn over all images."""
    sizes = np.array([f.labels.size for f in feats])
    if int(sizes.sum()) < words:
        raise ValidationError(f"training: {int(sizes.sum())} pixels, fewer than {words} "
                              "colour words")
    share = np.maximum(1, np.round(count * sizes / sizes.sum()).astype(np.int64))
    sample = np.concatenate([
        f.lab_pixels()[rng.choice(f.labels.size, size=min(int(n), f.labels.size),
                                  replace=False)] for f, n in zip(feats, share)])
    return _kmeans_centres(sample, words, rng)


def _kmeans_centres(sample: NDArray, words: int, rng: np.random.Generator
                    ) -> NDArray[np.float32]:
    """Mini-batch k-means centres of ``sample`` (its seed drawn from ``rng``)."""
    from sklearn.cluster import MiniBatchKMeans

    km = MiniBatchKMeans(n_clusters=words, batch_size=4096, n_init=3, max_iter=50,
                         random_state=int(rng.integers(2**31 - 1)))
    km.fit(sample)
    return km.cluster_centers_.astype(np.float32)


def train_dictionary(feats: Sequence[ImageFeatures], words: int, count: int,
                     rng: np.random.Generator) -> NDArray[np.float32]:
    """k-means (mini-batch) centroids of ``count`` descriptors drawn over all images."""
    sizes = np.array([len(f.owner) for f in feats])
    total = int(sizes.sum())
    if total < words:
        raise ValidationError(f"training: {total} descriptors, fewer than {words} words")
    pick = np.sort(rng.choice(total, size=min(count, total), replace=False))
    starts = np.concatenate([[0], np.cumsum(sizes)])
    sample = np.concatenate([f.descriptors[pick[(pick >= a) & (pick < b)] - a]
                             for f, a, b in zip(feats, starts[:-1], starts[1:])])
    return _kmeans_centres(sample, words, rng)


def _tuples(fields: dict[str, Any]) -> dict[str, Any]:
    """JSON fields with their lists turned back into the tuples the parameter classes hold."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}


def _params_from_dict(d: dict) -> SegmentationParams:
    try:
        return replace(
            SegmentationParams(),
            superpixels=SuperpixelParams(**d["superpixels"]),
            sift=DenseSiftParams(**d["sift"]),
            svm=SvmParams(**_tuples(d["svm"])),
            crf=CrfParams(**_tuples(d["crf"])),
            **{k: d[k] for k in ("words", "dictionary_descriptors", "neighbours", "use_crf")},
            # our additions: absent from models written before them (the chapter's: off)
            **{k: d[k] for k in ("own_histogram", "colour_words", "colour_descriptors")
               if k in d})
    except (KeyError, TypeError) as exc:
        raise ValidationError(f"model parameters: {exc}") from None

