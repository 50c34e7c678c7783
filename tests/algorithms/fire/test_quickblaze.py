from dataclasses import replace

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.fire.blocks import (
    FlameColorParams,
    RegionTracker,
    SmokeColorParams,
    flame_color_mask,
    gray_world,
    growth_counts,
    irregularity,
    motion_map,
    smoke_color_mask,
    update_flame_background,
)
from algorithms.fire.quickblaze import (
    QuickBlaze,
    QuickBlazeParams,
    anton_detector,
    mongkol_detector,
)
from algorithms.types import BoundingBox

H, W = 240, 320


def scene(rng):
    img = np.full((H, W, 3), 90, np.uint8)
    img[150:, :] = (70, 90, 60)  # floor
    return np.clip(img.astype(int) + rng.integers(-3, 4, img.shape), 0, 255).astype(np.uint8)


def flame_frames(n=30, seed=0):
    """A flame that grows upward from a base at (160, 200) and grows more turbulent: its rows
    sway further from frame to frame as it grows."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        img = scene(rng)
        height = 10 + 3 * k
        sway = 1 + k // 2
        phase = rng.uniform(0, 2 * np.pi)
        for y in range(200 - height, 200):
            up = (200 - y) / max(height, 1)
            half = int(3 + 6 * (1 - up) + 2 * rng.uniform())
            x0 = 160 + int(sway * up * np.sin(phase + 0.3 * y))
            img[y, x0 - half:x0 + half] = (255, int(rng.uniform(150, 230)), 40)
        out.append(img)
    return out


def balloon_frames(n=30, seed=0):
    """A rigid orange disc moving sideways: flame-coloured but not growing upward."""
    rng = np.random.default_rng(seed)
    out = []
    yy, xx = np.mgrid[0:H, 0:W]
    for k in range(n):
        img = scene(rng)
        m = (xx - (40 + 6 * k)) ** 2 + (yy - 100) ** 2 < 15 ** 2
        img[m] = (255, 170, 40)
        out.append(img)
    return out


def test_colour_rules():
    px = np.array([[[255, 200, 40], [255, 30, 200], [120, 100, 50], [200, 200, 205]]], np.uint8)
    assert flame_color_mask(px, FlameColorParams()).tolist() == [[True, False, False, False]]
    assert smoke_color_mask(px, SmokeColorParams()).tolist() == [[False, False, False, True]]


def test_gray_world_and_dark_guard():
    img = np.zeros((4, 4, 3), np.uint8)
    img[..., 0] = 100
    img[..., 1] = 50
    img[..., 2] = 30
    out = gray_world(img)
    assert np.allclose(out.reshape(-1, 3).mean(0), 60, atol=1)
    black = np.zeros((4, 4, 3), np.uint8)
    assert np.array_equal(gray_world(black), black)
    red_only = np.zeros((4, 4, 3), np.uint8)
    red_only[..., 0] = 200  # absent channels stay unscaled instead of dividing by zero
    assert np.all(np.isfinite(gray_world(red_only)))


def test_motion_map_and_background_update():
    i2, i1, i0 = np.zeros((2, 2)), np.zeros((2, 2)), np.array([[100.0, 10.0], [0.0, 0.0]])
    b, t = np.zeros((2, 2), np.float32), np.full((2, 2), 40.0, np.float32)
    m = motion_map(i0, i1, i2, b, t)
    assert m.tolist() == [[True, False], [False, False]]
    b2, t2 = update_flame_background(b, t, i0, m, 0.02)
    assert b2[0, 0] == 0.0  # moving pixel: background kept
    assert b2[0, 1] == pytest.approx(0.98 * 10.0)  # stationary: follows the frame


def test_region_association_and_growth_counts():
    tr = RegionTracker()
    a = np.zeros((20, 20), bool)
    a[5:8, 5:8] = True
    r0 = tr.update(a, 0)[0]
    b = np.zeros((20, 20), bool)
    b[4:8, 5:9] = True  # overlaps: same region
    c = np.zeros((20, 20), bool)
    c[15:18, 15:18] = True  # new
    regions = tr.update(b | c, 1)
    assert {r.id for r in regions} == {r0.id, r0.id + 1}
    assert [r.age for r in regions if r.id == r0.id] == [1]
    cand = np.zeros((20, 20), bool)
    cand[3, 5:8] = True  # just above the birth box
    g = growth_counts(cand, BoundingBox(5, 5, 3, 3), 2)
    assert g["up"] == 3 and g["down"] == g["left"] == g["right"] == 0
    circle = np.zeros((60, 60), bool)
    yy, xx = np.mgrid[0:60, 0:60]
    circle[(xx - 30) ** 2 + (yy - 30) ** 2 < 400] = True
    assert irregularity(circle)[0] == pytest.approx(1.0, abs=0.1)


def calibrated():
    p = QuickBlazeParams()
    return replace(p, flow=replace(p.flow, growth_threshold=0.2),
                   turbulence=replace(p.turbulence, omega_threshold=0.05))


def test_growing_flame_raises_alarm_and_balloon_does_not():
    det = mongkol_detector(calibrated())
    results = [det.step(f) for f in flame_frames()]
    assert any(r.alarm for r in results)
    first = next(i for i, r in enumerate(results) if r.alarm)
    assert first < 20 and all(reg.kind == "flame" for reg in results[first].regions)
    box = results[first].regions[0].box
    assert 130 < box.center[0] < 190
    balloon = mongkol_detector(calibrated())
    assert not any(balloon.step(f).alarm for f in balloon_frames())


def test_quickblaze_alarms_no_later_than_its_streams():
    frames = flame_frames()
    qb, fl = QuickBlaze(calibrated()), mongkol_detector(calibrated())
    a = next(i for i, f in enumerate(frames) if qb.step(f).alarm)
    b = next(i for i, f in enumerate(frames) if fl.step(f).alarm)
    assert a <= b


def test_bad_frames():
    det = QuickBlaze()
    with pytest.raises(ValidationError, match=r"\(H, W, 3\) uint8"):
        det.step(np.zeros((10, 10), np.uint8))
    det.step(np.zeros((100, 100, 3), np.uint8))  # an all-black frame is processed
    with pytest.raises(ValidationError, match="frame 1 is 50x50, earlier frames are 100x100"):
        det.step(np.zeros((50, 50, 3), np.uint8))
    with pytest.raises(ValidationError, match="streams"):
        QuickBlaze(streams=("water",))
    assert anton_detector().smoke is not None and anton_detector().flame is None
