"""The chapter's two comparison methods.

- :class:`ColorBackprojection` (Fig. 4.1): a CIELAB colour histogram of fruit pixels and one of
  the other pixels from the training images; each test pixel gets the posterior
  ``P(fruit | colour)`` from the two (histogram back-projection) and is fruit above a
  threshold. It sees colour only, so fruit whose colour is close to the leaves' defeats it.
- :class:`SparseKeypoints` (Moonrinta et al. 2010, Chaivivatrakul et al. 2010): Harris corners,
  a local descriptor at each (OpenCV's SIFT at a fixed scale, the descriptor available in the
  installed OpenCV), an RBF SVM that labels keypoints fruit or not, and a morphological closing
  of disks around the fruit keypoints into a fruit mask.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import (
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    UNIT,
    Interval,
    validated,
)
from algorithms.colour import opencv_lab_from_rgb
from algorithms.errors import ValidationError

__all__ = ["ColorBackprojection", "ColorParams", "SparseKeypointParams", "SparseKeypoints"]


@dataclass(frozen=True, kw_only=True)
@validated(bins=Interval(2, 256, integer=True), threshold=UNIT)
class ColorParams:
    """Colour back-projection: ``bins`` per CIELAB axis, posterior ``threshold``."""

    bins: int = 16
    threshold: float = 0.5


class ColorBackprojection:
    """CIELAB colour-histogram classifier (Fig. 4.1's colour baseline)."""

    def __init__(self, params: ColorParams | None = None) -> None:
        self.params = params or ColorParams()
        self.posterior: NDArray[np.float64] | None = None

    def _index(self, rgb: NDArray[np.uint8]) -> NDArray[np.int64]:
        b = self.params.bins
        q = (opencv_lab_from_rgb(rgb).astype(np.int64) * b) // 256
        return (q[..., 0] * b + q[..., 1]) * b + q[..., 2]

    def fit(self, images: Sequence[NDArray[np.uint8]], masks: Sequence[NDArray]
            ) -> ColorBackprojection:
        """Histogram the fruit and non-fruit colours of the training images."""
        if not images or len(images) != len(masks):
            raise ValidationError("images, masks: expected equal non-empty lists")
        n = self.params.bins ** 3
        fruit, other = np.zeros(n), np.zeros(n)
        for im, m in zip(images, masks):
            idx = self._index(im).ravel()
            m = np.asarray(m, bool).ravel()
            fruit += np.bincount(idx[m], minlength=n)
            other += np.bincount(idx[~m], minlength=n)
        pf, po = fruit / max(fruit.sum(), 1), other / max(other.sum(), 1)
        prior = fruit.sum() / max(fruit.sum() + other.sum(), 1)
        den = pf * prior + po * (1 - prior)
        self.posterior = np.divide(pf * prior, den, out=np.zeros(n), where=den > 0)
        return self

    def predict(self, rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """Fruit mask of one image."""
        if self.posterior is None:
            raise ValidationError("colour baseline: not trained")
        return self.posterior[self._index(rgb)] > self.params.threshold


@dataclass(frozen=True, kw_only=True)
@validated(max_corners=POSITIVE_INT, quality=Interval(0.0, 1.0, low_open=True),
           min_distance_px=NON_NEGATIVE, descriptor_size_px=POSITIVE,
           disk_radius_px=NON_NEGATIVE_INT, close_px=NON_NEGATIVE_INT, per_image=POSITIVE_INT)
class SparseKeypointParams:
    """Sparse-keypoint baseline.

    Attributes
    ----------
    max_corners, quality, min_distance_px : Harris corner selection (``cv2.goodFeaturesToTrack``
        with the Harris response).
    descriptor_size_px : float
        SIFT keypoint size (support of the local descriptor).
    disk_radius_px : int
        Each fruit keypoint paints a disk of this radius before the closing.
    close_px : int
        Size of the elliptical structuring element of the closing.
    per_image : int
        Training keypoints per image (balanced when possible).
    """

    max_corners: int = 3000
    quality: float = 0.001
    min_distance_px: float = 3.0
    descriptor_size_px: float = 12.0
    disk_radius_px: int = 6
    close_px: int = 15
    per_image: int = 200


class SparseKeypoints:
    """Harris keypoints + SIFT descriptors + RBF SVM + morphological closing."""

    def __init__(self, params: SparseKeypointParams | None = None) -> None:
        self.params = params or SparseKeypointParams()
        self.svm = None
        self._sift = cv2.SIFT.create()

    def _keypoints(self, rgb: NDArray[np.uint8]) -> tuple[NDArray[np.float32], NDArray]:
        p = self.params
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        pts = cv2.goodFeaturesToTrack(gray, p.max_corners, p.quality, p.min_distance_px,
                                      useHarrisDetector=True, k=0.04)
        if pts is None:
            return np.zeros((0, 2), np.float32), np.zeros((0, 128), np.float32)
        kps = [cv2.KeyPoint(float(x), float(y), p.descriptor_size_px) for x, y in
               pts.reshape(-1, 2)]
        computed, desc = self._sift.compute(gray, kps)
        xy = np.array([k.pt for k in computed], np.float32).reshape(-1, 2)
        return xy, (desc if desc is not None else np.zeros((0, 128), np.float32))

    def fit(self, images: Sequence[NDArray[np.uint8]], masks: Sequence[NDArray],
            seed: int = 0) -> SparseKeypoints:
        """Train the keypoint SVM (C and gamma by 3-fold cross-validation)."""
        from sklearn.model_selection import GridSearchCV
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler
        from sklearn.svm import SVC

        rng = np.random.default_rng(seed)
        xs, ys = [], []
        for im, m in zip(images, masks):
            xy, d = self._keypoints(im)
            if not len(xy):
                continue
            m = np.asarray(m, bool)
            lab = m[np.clip(xy[:, 1].astype(int), 0, m.shape[0] - 1),
                    np.clip(xy[:, 0].astype(int), 0, m.shape[1] - 1)]
            for want in (True, False):
                idx = np.flatnonzero(lab == want)
                if idx.size:
                    pick = rng.choice(idx, min(idx.size, self.params.per_image // 2), False)
                    xs.append(d[pick])
                    ys.append(np.full(len(pick), want))
        if not xs:
            raise ValidationError("sparse baseline: no keypoints in the training images")
        x, y = np.concatenate(xs), np.concatenate(ys)
        if y.all() or not y.any():
            raise ValidationError("sparse baseline: training keypoints of one class only")
        search = GridSearchCV(make_pipeline(StandardScaler(), SVC(kernel="rbf")),
                              {"svc__C": [1.0, 10.0], "svc__gamma": ["scale"]}, cv=3)
        self.svm = search.fit(x, y).best_estimator_
        return self

    def predict(self, rgb: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """Fruit mask: disks at fruit keypoints, closed morphologically."""
        if self.svm is None:
            raise ValidationError("sparse baseline: not trained")
        p = self.params
        mask = np.zeros(rgb.shape[:2], np.uint8)
        xy, d = self._keypoints(rgb)
        if len(xy):
            for x, y in xy[self.svm.predict(d).astype(bool)]:
                cv2.circle(mask, (int(round(x)), int(round(y))), p.disk_radius_px, 1, -1)
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (p.close_px, p.close_px))
        return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k).astype(bool)
