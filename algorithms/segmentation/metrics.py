"""Segmentation scores as Table 4.1 reports them.

- pixel accuracy: pixels whose fruit / non-fruit label is right, over all pixels;
- hits and misses: each fruit seen in a frame (its visible pixels: those of one instance id when
  instance maps are given, as a simulator knows them, else each 8-connected region of the truth
  mask), with at least ``min_fruit_px`` visible pixels, is hit when at least ``hit_fraction``
  of them are predicted fruit, missed otherwise; rates are over all fruits of all frames;
  fruits with a visible pixel on the frame's border (cut by the frame) are also counted apart,
  as ``edge_fruits`` and ``edge_hits``, so that hits inside the frame can be told from hits on
  slivers the frame cuts;
- false alarms (per frame): predicted fruit pixels outside the truth fruit mask, as a fraction
  of the frame's pixels, averaged over frames.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError

__all__ = ["Miss", "SegmentationScores", "score_frames"]


@dataclass(frozen=True)
class Miss:
    """One missed fruit: where it was and how much of it was predicted.

    Attributes
    ----------
    frame : int
        Index of the frame in the scored lists.
    fruit : int
        Its instance id (or connected-region label without instance maps).
    visible_px : int
    predicted_fraction : float
        Share of its visible pixels predicted fruit (below the hit fraction).
    at_edge : bool
        Some of its visible pixels lie on the frame's border: the frame cuts it.
    """

    frame: int
    fruit: int
    visible_px: int
    predicted_fraction: float
    at_edge: bool


@dataclass(frozen=True)
class SegmentationScores:
    """Table 4.1's columns over a set of frames (fractions in [0, 1]), and each miss.

    ``edge_fruits`` and ``edge_hits`` are the part of ``fruits`` and ``hits`` cut by the frame
    (a visible pixel on its border); the rest lie wholly inside it.
    """

    pixel_accuracy: float
    hit_rate: float
    miss_rate: float
    false_alarm_rate: float
    fruits: int
    hits: int
    frames: int
    iou: float
    misses: tuple[Miss, ...] = ()
    edge_fruits: int = 0
    edge_hits: int = 0

    @property
    def interior_fruits(self) -> int:
        """Fruits wholly inside the frame."""
        return self.fruits - self.edge_fruits

    @property
    def interior_hits(self) -> int:
        """Hits on fruits wholly inside the frame."""
        return self.hits - self.edge_hits

    @property
    def interior_hit_rate(self) -> float:
        """Hits over fruits wholly inside the frame (NaN when there are none)."""
        n = self.interior_fruits
        return self.interior_hits / n if n else float("nan")


def score_frames(predicted: Sequence[NDArray], truth: Sequence[NDArray], *,
                 instances: Sequence[NDArray] | None = None, hit_fraction: float = 0.5,
                 min_fruit_px: int = 20) -> SegmentationScores:
    """Score predicted fruit masks against truth masks (see the module docstring).

    ``instances`` (optional, one int map per frame) names the fruit each truth pixel belongs
    to; without it each connected region of the truth mask counts as one fruit.
    """
    if len(predicted) != len(truth) or not truth:
        raise ValidationError(f"predicted, truth: expected equal non-empty lists, got "
                              f"{len(predicted)} and {len(truth)}")
    if instances is not None and len(instances) != len(truth):
        raise ValidationError(f"instances: expected {len(truth)} maps, got {len(instances)}")
    correct = total = fruits = hits = edge_fruits = edge_hits = 0
    fa, inter, union = [], 0, 0
    misses: list[Miss] = []
    for i, (p, t) in enumerate(zip(predicted, truth)):
        p, t = np.asarray(p, bool), np.asarray(t, bool)
        if p.shape != t.shape:
            raise ValidationError(f"predicted[{i}]: shape {p.shape}, truth {t.shape}")
        correct += int((p == t).sum())
        total += p.size
        fa.append(float((p & ~t).sum()) / p.size)
        inter += int((p & t).sum())
        union += int((p | t).sum())
        if instances is not None:
            ids = np.where(t, np.asarray(instances[i]), -1)
        else:
            _, ids = cv2.connectedComponents(t.astype(np.uint8), connectivity=8)
            ids = np.where(t, ids, -1)
        flat = ids[t]
        if flat.size:
            uniq, inv, size = np.unique(flat, return_inverse=True, return_counts=True)
            covered = np.bincount(inv, p[t].astype(np.float64), minlength=len(uniq))
            keep = (size >= min_fruit_px) & (uniq >= 0)
            hit = covered / size >= hit_fraction
            at_edge = np.isin(uniq, np.concatenate([ids[0], ids[-1], ids[:, 0], ids[:, -1]]))
            fruits += int(keep.sum())
            hits += int((hit & keep).sum())
            edge_fruits += int((keep & at_edge).sum())
            edge_hits += int((keep & hit & at_edge).sum())
            missed = keep & ~hit
            misses += [Miss(i, int(u), int(n), float(c / n), bool(e)) for u, n, c, e in
                       zip(uniq[missed], size[missed], covered[missed], at_edge[missed])]
    return SegmentationScores(correct / total, hits / fruits if fruits else float("nan"),
                              1 - hits / fruits if fruits else float("nan"), float(np.mean(fa)),
                              fruits, hits, len(truth), inter / union if union else 1.0,
                              tuple(misses), edge_fruits, edge_hits)
