"""One tracker interface: the chapter's tracker and OpenCV's behind init/update."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.errors import MissingDependencyError, ValidationError
from algorithms.tracking import peers
from algorithms.tracking.evaluation import otb_scores
from algorithms.tracking.peers import (
    CONTRIB_INSTALL,
    TRACKER_NAMES,
    TrackerName,
    available_trackers,
    make_tracker,
)
from algorithms.types import BoundingBox
from tests.algorithms.tracking.test_camshift import background, person


def _walk(frames: int = 12):
    rng = np.random.default_rng(1)
    out, truth = [], []
    for k in range(frames):
        img = background(rng)
        truth.append(person(img, 40 + 4 * k, 70))
        out.append(img)
    return out, truth


def _track(name: str, frames, truth):
    t = make_tracker(name)
    t.init(frames[0], truth[0])
    updates = [t.update(f) for f in frames[1:]]
    return t, updates


@pytest.mark.parametrize("name", ["camshift", "staple", "mil"])  # in every OpenCV build
def test_trackers_follow_a_walking_person_through_the_common_interface(name):
    frames, truth = _walk()
    t, updates = _track(name, frames, truth)
    assert t.name == name
    scores = otb_scores([u.box for u in updates], truth[1:])
    assert scores["precision_20px"] == 1.0 and scores["success_auc"] > 0.5, scores
    if name == "staple":  # a sharp correlation peak on a clean walk
        assert all(u.confidence is not None and u.confidence > 0.5 for u in updates)
    if name == "camshift":  # 1 - Bhattacharyya distance to the colour model
        assert all(u.confidence is not None and 0.5 < u.confidence <= 1 for u in updates)
        assert t.last is not None and t.last.box == updates[-1].box


def test_contrib_trackers_run_when_installed_and_say_how_to_install_them_otherwise(monkeypatch):
    frames, truth = _walk(6)
    for name in ("csrt", "kcf", "medianflow", "mosse", "tld", "boosting"):
        if name in available_trackers():
            _, updates = _track(name, frames, truth)
            assert len(updates) == 5
    monkeypatch.setattr(peers, "_opencv_constructor", lambda name: None)
    with pytest.raises(MissingDependencyError, match="csrt") as err:
        make_tracker("csrt")
    assert CONTRIB_INSTALL in str(err.value)
    assert available_trackers() == ["camshift", "staple"]  # ours need no contrib module


def test_names_errors_and_the_order_of_calls():
    assert TRACKER_NAMES == tuple(m.value for m in TrackerName)
    assert TRACKER_NAMES[0] == "camshift" and "mil" in available_trackers()
    assert make_tracker(TrackerName.MIL).name == "mil"
    with pytest.raises(ValidationError, match="expected one of"):
        make_tracker("siamese")
    frames, truth = _walk(2)
    for name in ("camshift", "mil"):
        with pytest.raises(ValidationError, match=r"update\(\) before init\(\)"):
            make_tracker(name).update(frames[0])
    with pytest.raises(ValidationError, match="inside the 320x240 image"):
        make_tracker("mil").init(frames[0], truth[0].__class__(500, 500, 10, 10))


def test_staple_reports_the_target_lost_while_it_is_gone_and_finds_it_again():
    """The chapter's loss cue on top of the correlation filter: gone for 23 frames, the
    target is reported lost within ``lost_frames`` and found within two frames of its return."""
    from algorithms.tracking.staple import StapleTracker

    rng = np.random.default_rng(2)
    frames, truth = [], []
    for k in range(60):
        img = background(rng)
        truth.append(None if 12 <= k < 35 else person(img, 100 + min(k, 12), 70))
        frames.append(img)
    t = StapleTracker()
    t.init(frames[0], truth[0])
    boxes = [t.update(f).box for f in frames[1:]]
    gone = boxes[11:34]   # frames 12..34
    assert all(b is None for b in gone[t.params.lost_frames:])
    assert all(b is not None and b.iou(truth[k]) > 0.7 for k, b in
               enumerate(boxes[36:], start=37))



def _fast_walk(speed_px: float):
    """A person accelerating to ``speed_px`` per frame (more than the box's width) on grass."""
    rng = np.random.default_rng(3)
    x, frames, truth = 20.0, [], []
    for k in range(40):
        img = np.clip(np.array((60, 120, 50)) + rng.integers(-12, 13, (200, 1400, 3)), 0,
                      255).astype(np.uint8)
        truth.append(person(img, int(x), 60))
        frames.append(img)
        x += min(2.0 * k, speed_px)
    return frames, truth


def test_staple_motion_prediction_keeps_a_fast_target_centred():
    """The constant-velocity window (``motion_rate``) holds a target that moves 35 px per
    frame (its box is 30 px wide) tightly; searching around the last position, as Staple does,
    lags behind and slips."""
    from algorithms.tracking.staple import StapleParams, StapleTracker

    frames, truth = _fast_walk(35.0)

    def last_ious(params):
        t = StapleTracker(params)
        t.init(frames[0], truth[0])
        boxes = [t.update(f).box for f in frames[1:]]
        return [b.iou(g) if b is not None else 0.0 for b, g in zip(boxes[-8:], truth[-8:])]

    assert min(last_ious(StapleParams())) > 0.85
    assert np.mean(last_ious(StapleParams(motion_rate=0.0))) < 0.6


def test_staple_learns_only_from_confident_frames():
    """``psr_train``: a frame whose peak is weak (the target covered by clutter) leaves the
    filter and the colour model as they were; a clean frame updates them."""
    from algorithms.tracking.staple import StapleTracker

    frames, truth = _walk(3)
    t = StapleTracker()
    t.init(frames[0], truth[0])
    num, fg = t.num.copy(), t.fg.copy()
    covered = frames[1].copy()
    rng = np.random.default_rng(4)
    covered[:] = rng.integers(0, 256, covered.shape)  # the whole search window cluttered
    t.update(covered)
    assert t.psr < t.params.psr_train
    assert np.array_equal(t.num, num) and np.array_equal(t.fg, fg)
    t.update(frames[2])
    assert t.psr >= t.params.psr_train and not np.array_equal(t.num, num)


def test_staple_reports_a_target_leaving_the_image_lost_and_never_a_box_outside_it():
    """``min_inside_fraction``: once less than half of the tracked box lies in the image the
    target has left the view (reported lost at once, not after ``lost_frames``); the boxes
    reported before that are cut to the image."""
    from algorithms.tracking.staple import StapleTracker

    rng = np.random.default_rng(6)
    frames, truth = [], []
    for k in range(30):
        img = background(rng)
        x = 200 + 8 * k
        if x < 320:
            truth.append(person(img, min(x, 319), 70))
        else:
            truth.append(None)
        frames.append(img)
    t = StapleTracker()
    t.init(frames[0], truth[0])
    boxes = [t.update(f).box for f in frames[1:]]
    assert all(b is None or (b.x >= 0 and b.x + b.w <= 320) for b in boxes)
    gone = next(k for k, g in enumerate(truth) if g is None)
    # the person is half out of the image 2 frames before it is gone (30 px wide, 8 px/frame)
    assert all(b is None for b in boxes[gone - 1:])  # boxes[k] is frame k + 1


def test_staple_uses_no_colour_cue_for_a_grey_target():
    """``min_hued_fraction``: a target whose pixels mostly lack hue (grey clothes) gets no
    hue-saturation model, so the chapter's colour loss cue and redetection stay off."""
    from algorithms.tracking.staple import StapleTracker

    rng = np.random.default_rng(7)
    img = background(rng)
    img[70:160, 100:130] = (120, 120, 125)  # a grey person
    img[70:80, 110:120] = (200, 40, 40)     # a red cap: a little hue, under half the box
    t = StapleTracker()
    t.init(img, BoundingBox(100, 70, 30, 90))
    assert t.hs_model is None and t.bp_model is None
    coloured = StapleTracker()
    frames, truth = _walk(2)
    coloured.init(frames[0], truth[0])
    assert coloured.hs_model is not None
