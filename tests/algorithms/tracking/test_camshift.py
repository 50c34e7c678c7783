import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.tracking.camshift import (
    CamshiftParams,
    CamshiftTracker,
    Phase,
    bhattacharyya,
    hs_histogram,
)
from algorithms.tracking.evaluation import experiment_iv_rates, otb_scores
from algorithms.types import BoundingBox

W, H = 320, 240


def background(rng):
    img = np.empty((H, W, 3), np.uint8)
    img[:] = (60, 120, 50)  # grass
    noise = rng.integers(-12, 13, (H, W, 3))
    return np.clip(img.astype(int) + noise, 0, 255).astype(np.uint8)


def person(img, x, y, w=30, h=90):
    img[y:y + h // 2, x:x + w] = (200, 30, 30)  # red shirt
    img[y + h // 2:y + h, x + 3:x + w - 3] = (30, 40, 140)  # blue trousers
    return BoundingBox(x, y, w, h)


def test_tracks_suspends_and_redetects():
    rng = np.random.default_rng(0)
    frames, truth = [], []
    for k in range(60):
        img = background(rng)
        if 25 <= k < 35:
            truth.append(None)  # target gone (occluded / left the view)
        else:
            x = 40 + 3 * k if k < 25 else 230 - 2 * (k - 35)
            truth.append(person(img, x, 70))
        frames.append(img)
    trk = CamshiftTracker(frames[0], truth[0])
    results = [trk.step(f) for f in frames[1:]]
    pred = [r.box for r in results]
    t = truth[1:]
    present = [b is not None for b in t]
    rates = experiment_iv_rates(pred, t, present, [not p for p in present])
    assert rates["false_box_fraction"] == 0.0
    assert rates["correct_fraction"] >= 0.9
    phases = [r.phase for r in results]
    assert Phase.REDETECTING in phases and Phase.CONFIRMING in phases
    # re-acquired within three frames of reappearing
    back = 35 - 1
    assert any(r.box is not None and r.box.iou(t[i]) > 0.5
               for i, r in enumerate(results[back:back + 3], start=back))


def test_similarity_functions():
    p = CamshiftParams()
    rng = np.random.default_rng(1)
    hsv = np.zeros((10, 10, 3), np.uint8)
    hsv[..., 0] = 10
    hsv[..., 1:] = 200
    h1 = hs_histogram(hsv, None, p)
    assert bhattacharyya(h1, h1) == pytest.approx(0.0, abs=1e-6)
    other = hsv.copy()
    other[..., 0] = 100
    assert bhattacharyya(h1, hs_histogram(other, None, p)) == pytest.approx(1.0, abs=1e-6)
    dark = hsv.copy()
    dark[..., 2] = 5  # below min_value: masked out
    assert float(hs_histogram(dark, None, p).sum()) == 0.0
    assert bhattacharyya(h1, hs_histogram(dark, None, p)) == 1.0
    del rng


@pytest.mark.parametrize("box, match", [
    (BoundingBox(400, 10, 20, 20), "less than half of it lies inside"),
    (BoundingBox(10, 10, 0, 20), "at least 4x4"),
])
def test_bad_initial_boxes(box, match):
    img = background(np.random.default_rng(2))
    with pytest.raises(ValidationError, match=match):
        CamshiftTracker(img, box)


def test_grey_box_and_bad_frames():
    img = np.full((H, W, 3), 128, np.uint8)
    with pytest.raises(ValidationError, match="no pixel is bright and saturated"):
        CamshiftTracker(img, BoundingBox(10, 10, 30, 30))
    rng = np.random.default_rng(3)
    img = background(rng)
    b = person(img, 50, 50)
    trk = CamshiftTracker(img, b)
    with pytest.raises(ValidationError, match="initialised on 320x240"):
        trk.step(np.zeros((100, 100, 3), np.uint8))
    with pytest.raises(ValidationError, match=r"\(H, W, 3\) uint8"):
        trk.step(img.astype(np.float32))


def test_otb_scores():
    gt = [BoundingBox(10, 10, 20, 40)] * 10
    perfect = otb_scores(gt, gt)
    assert perfect["precision_20px"] == 1.0
    assert perfect["success_auc"] == pytest.approx(20 / 21)  # IoU > 1 never holds
    none = otb_scores([None] * 10, gt)
    assert none["success_auc"] == 0.0 and none["precision_20px"] == 0.0
    shifted = otb_scores([BoundingBox(20, 10, 20, 40)] * 10, gt)
    assert shifted["precision_20px"] == 1.0 and 0 < shifted["success_auc"] < 0.5
