"""Tracking scores: the chapter's Experiment IV rates and the OTB measures.

- ``correct_fraction``: of the target-present frames, those whose box overlaps the truth with
  IoU >= 0.5 (the customary OTB success threshold; the dissertation's "tracked correctly").
- ``false_box_fraction``: of the target-absent frames, those where the tracker reports a box.
- OTB (Wu, Lim & Yang 2013): success = fraction of frames with IoU > t for t in 0:0.05:1, ranked
  by its area (mean of the 21 values); precision = fraction of frames with centre error <= 20 px.
  Frames without truth are excluded; a missing prediction counts as IoU 0 and infinite centre
  error. Boxes are continuous ``[x, x + w)``, centres ``x + w / 2`` (OTB's 1-based inclusive
  convention differs by at most half a pixel).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from algorithms.types import BoundingBox

__all__ = ["OTB_THRESHOLDS", "experiment_iv_rates", "otb_scores"]

OTB_THRESHOLDS = np.linspace(0.0, 1.0, 21)


def _ious(pred: Sequence[BoundingBox | None], truth: Sequence[BoundingBox | None]) -> np.ndarray:
    return np.array([p.iou(t) if (p is not None and t is not None) else 0.0
                     for p, t in zip(pred, truth)])


def experiment_iv_rates(pred: Sequence[BoundingBox | None], truth: Sequence[BoundingBox | None],
                        present: Sequence[bool], absent: Sequence[bool],
                        iou_threshold: float = 0.5) -> dict[str, float | int]:
    """Correct-tracking and false-box rates (Table 3.1's "true" and "false" columns)."""
    if not (len(pred) == len(truth) == len(present) == len(absent)):
        raise ValueError("pred, truth, present and absent must have the same length")
    iou = _ious(pred, truth)
    pres = np.asarray(present, bool)
    absn = np.asarray(absent, bool)
    has = np.array([p is not None for p in pred])
    return {
        "present_frames": int(pres.sum()), "absent_frames": int(absn.sum()),
        "correct_fraction": float(np.mean(iou[pres] >= iou_threshold)) if pres.any() else 0.0,
        "false_box_fraction": float(np.mean(has[absn])) if absn.any() else 0.0,
        "tracked_fraction": float(np.mean(has)) if len(has) else 0.0,
        "mean_iou_present": float(np.mean(iou[pres])) if pres.any() else 0.0,
    }


def otb_scores(pred: Sequence[BoundingBox | None], truth: Sequence[BoundingBox | None]
               ) -> dict[str, float]:
    """OTB success AUC and precision at 20 px over frames that have a truth box."""
    valid = [i for i, t in enumerate(truth) if t is not None and t.area > 0]
    if not valid:
        return {"success_auc": float("nan"), "precision_20px": float("nan")}
    iou = _ious([pred[i] for i in valid], [truth[i] for i in valid])
    success = np.array([np.mean(iou > t) for t in OTB_THRESHOLDS])
    pairs = [(pred[i], truth[i]) for i in valid]             # every truth box here is set
    err = np.array([np.hypot(p.center[0] - t.center[0], p.center[1] - t.center[1])
                    if p is not None and t is not None else np.inf for p, t in pairs])
    return {"success_auc": float(success.mean()), "precision_20px": float(np.mean(err <= 20.0))}
