from dataclasses import replace

import cv2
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


def flame_frames(n=30, seed=0, heights=None, base=None):
    """A flame that grows upward from a base at (160, 200) and grows more turbulent: its rows
    sway further from frame to frame as it grows (``heights``: its height per frame; ``base``:
    frames to draw it on instead of the plain scene)."""
    rng = np.random.default_rng(seed)
    out = []
    heights = [10 + 3 * k for k in range(n)] if heights is None else heights
    for k, height in enumerate(heights):
        img = scene(rng)  # drawn either way, so the flame's own draws do not change
        if base is not None:
            img = base[k].copy()
        sway = 1 + (height - 10) // 6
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


def smoke_frames(n=30, seed=0, source_x=160):
    """Grey-white puffs born at (``source_x``, 180) every 2.5 frames on average, rising 2 px a
    frame, spreading and fading over 60 frames, their opacity modulated by coarse noise (the
    shape of ``sim.fire_effects.SmokeEffect``, in numpy)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    births = np.cumsum(rng.exponential(2.5, 40))
    jitter = rng.normal(0, 1, (40, 3))
    out = []
    for k in range(n):
        img = scene(rng).astype(np.float32)
        transmit = np.ones((H, W), np.float32)
        for born, j in zip(births, jitter):
            age = k - born
            if not 0 <= age <= 60:
                continue
            cx, cy = source_x + 0.3 * age + 3 * j[0], 180 - 2.0 * (1 + 0.2 * j[1]) * age
            radius = 3 + 0.33 * age * (1 + 0.2 * j[2])
            opacity = 0.5 * (1 - age / 60) * min(1.0, age / 7 + 0.2)
            transmit *= 1 - opacity * np.exp(-2 * ((xx - cx) ** 2 + (yy - cy) ** 2) / radius ** 2)
        noise = rng.uniform(-1, 1, (H // 8, W // 8)).astype(np.float32)
        alpha = np.clip((1 - transmit) * (1 + 0.35 * cv2.resize(noise, (W, H))), 0, 0.95)
        img = img * (1 - alpha[..., None]) + np.float32([215, 218, 225]) * alpha[..., None]
        out.append(np.clip(img + 0.5, 0, 255).astype(np.uint8))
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


def _first(alarms):
    return next((i for i, a in enumerate(alarms) if a), None)


@pytest.mark.parametrize("seed", [0, 1])
def test_quickblaze_is_the_or_of_its_streams_so_never_later_than_either(seed):
    """By construction, not a finding: QuickBlaze runs the two streams side by side on the same
    frames and alarms when either confirms a region, so frame by frame its alarm is the OR of
    the single-stream detectors' alarms and its regions are theirs; its first alarm is
    therefore never later than either stream's. Checked on flame only, smoke only, both, and
    a balloon (neither)."""
    p = calibrated()
    p = replace(p, motion=replace(p.motion, smoke_threshold=6.0),  # slow smoke (the frozen
                smoke_color=replace(p.smoke_color, channel_difference=15))  # tau and T)
    smoke = smoke_frames(seed=seed)
    beside = smoke_frames(seed=seed, source_x=250)  # smoke to the right of the flame
    videos = {"flame": flame_frames(seed=seed), "smoke": smoke,
              "both": flame_frames(seed=seed, base=beside),
              "balloon": balloon_frames(seed=seed)}
    expected = {"flame": (True, False), "smoke": (False, True), "both": (True, True),
                "balloon": (False, False)}
    for name, frames in videos.items():
        qb, fl, sm = QuickBlaze(p), mongkol_detector(p), anton_detector(p)
        alarms: dict = {"qb": [], "flame": [], "smoke": []}
        for f in frames:
            r, rf, rs = qb.step(f), fl.step(f), sm.step(f)
            assert r.alarm == (rf.alarm or rs.alarm), name
            assert r.regions == rf.regions + rs.regions, name
            for k, res in (("qb", r), ("flame", rf), ("smoke", rs)):
                alarms[k].append(res.alarm)
        assert (any(alarms["flame"]), any(alarms["smoke"])) == expected[name], name
        firsts = [i for i in (_first(alarms["flame"]), _first(alarms["smoke"])) if i is not None]
        assert _first(alarms["qb"]) == (min(firsts) if firsts else None), name


def test_bad_frames():
    det = QuickBlaze()
    with pytest.raises(ValidationError, match=r"\(H, W, 3\) uint8"):
        det.step(np.zeros((10, 10), np.uint8))
    det.step(np.zeros((100, 100, 3), np.uint8))  # an all-black frame is processed
    with pytest.raises(ValidationError, match="frame 1 is 100x101, earlier frames are 100x100"):
        det.step(np.zeros((101, 100, 3), np.uint8))
    with pytest.raises(ValidationError, match="frame 1 is 50x50, earlier frames are 100x100"):
        det.step(np.zeros((50, 50, 3), np.uint8))
    with pytest.raises(ValidationError, match="streams"):
        QuickBlaze(streams=("water",))
    assert anton_detector().smoke is not None and anton_detector().flame is None


def test_fast_paths_equal_the_reference_rules():
    from algorithms.fire.quickblaze import flame_candidates, smoke_candidates

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    rgb[:30] = np.sort(rgb[:30], axis=2)[..., ::-1]  # many R >= G >= B pixels
    prev = rng.integers(0, 256, rgb.shape, dtype=np.uint8)
    moving = rng.random((60, 80)) < 0.5
    fp = FlameColorParams(red_threshold=150, intensity_threshold=100)
    ref = moving & flame_color_mask(rgb, fp)
    assert ref.sum() > 20
    assert np.array_equal(flame_candidates(rgb, moving, fp), ref)
    grey = np.repeat(rng.integers(0, 256, (60, 80, 1), dtype=np.uint8), 3, axis=2)
    sp = SmokeColorParams()
    change_ok = np.all(np.abs(grey.astype(int) - prev.astype(int)) < 60, axis=2)
    ref = moving & smoke_color_mask(grey, sp) & change_ok
    assert 0 < ref.sum() < moving.sum()
    assert np.array_equal(smoke_candidates(grey, prev, moving, sp, 60), ref)
    assert np.array_equal(smoke_candidates(grey, None, moving, sp, 60),
                          moving & smoke_color_mask(grey, sp))
    # Eqs. 2.1-2.3 through OpenCV equal the formulas
    i0, i1, i2, bg = (rng.uniform(0, 255, (60, 80)).astype(np.float32) for _ in range(4))
    t = rng.uniform(5, 60, (60, 80)).astype(np.float32)
    m = motion_map(i0, i1, i2, bg, t)
    assert np.array_equal(m, (np.abs(i0 - i1) > t) & (np.abs(i0 - i2) > t)
                          & (np.abs(i0 - bg) > t))
    b2, t2 = update_flame_background(bg, t, i0, m, 0.02)
    b_ref = np.where(m, bg, 0.02 * bg + 0.98 * i0)
    assert np.allclose(b2, b_ref, atol=1e-4)
    assert np.allclose(t2, np.where(m, t, 0.02 * t + 0.98 * np.abs(i0 - b_ref)), atol=1e-3)


def test_intensity_and_shared_features_equal_the_plain_computations():
    from algorithms.fire.quickblaze import (
        FlameStream,
        FrameFeatures,
        SmokeStream,
        _intensity,
        smoke_candidates,
    )

    # every sum R + G + B (0..765) in many orders: equal to OpenCV's 8-bit transform
    rg = np.stack(np.meshgrid(np.arange(256), np.arange(256), indexing="ij"), -1)
    for b in (0, 1, 2, 127, 128, 253, 254, 255):
        rgb = np.concatenate([rg, np.full((256, 256, 1), b)], axis=2).astype(np.uint8)
        third = np.full((1, 3), 1.0 / 3.0, np.float32)
        assert np.array_equal(_intensity(rgb), cv2.transform(rgb, third).astype(np.float32))
    # smoke candidates from the frames' planes equal those from the frames, colourful frames
    # and a fractional colour threshold included
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    rgb[:30] = (rgb[:30, :, :1] + rng.integers(-12, 13, (30, 80, 3))).clip(0, 255)
    prev = (rgb.astype(int) + rng.integers(-70, 71, rgb.shape)).clip(0, 255).astype(np.uint8)
    moving = rng.random((60, 80)) < 0.6
    for sp in (SmokeColorParams(), SmokeColorParams(channel_difference=10.5)):
        ref = (moving & smoke_color_mask(rgb, sp)
               & np.all(np.abs(rgb.astype(int) - prev.astype(int)) < 60, axis=2))
        assert 0 < ref.sum() < moving.sum()
        assert np.array_equal(smoke_candidates(rgb, prev, moving, sp, 60), ref)
        assert np.array_equal(smoke_candidates(rgb, prev, moving, sp, 60, cv2.split(rgb),
                                               cv2.split(prev)), ref)
        # one moving pixel in a corner: a window of at least 5 x 5 (no 1 x 1 "scalar")
        corner = np.zeros_like(moving)
        corner[0, -1] = True
        assert np.array_equal(smoke_candidates(rgb, prev, corner, sp, 256),
                              corner & smoke_color_mask(rgb, sp))
    # a stream fed QuickBlaze's shared features equals the stream computing its own
    p = calibrated()
    frames = flame_frames(seed=2, base=smoke_frames(seed=2, source_x=250))
    for cls in (FlameStream, SmokeStream):
        alone, fed = cls(p), cls(p)
        last: list = []
        for k, f in enumerate(frames):
            feats = FrameFeatures.of(f, last)
            if len(last) == 2:
                assert np.array_equal(feats.frame_diff,
                                      np.minimum(np.abs(feats.intensity - last[-1]),
                                                 np.abs(feats.intensity - last[-2])))
            last = [*last, feats.intensity][-2:]
            a, b = alone.step(f, k), fed.step(f, k, feats)
            assert np.array_equal(a[0], b[0]) and a[1] == b[1]
            assert [(r.id, r.rect) for r in a[2]] == [(r.id, r.rect) for r in b[2]]


def test_morphology_on_the_candidates_rectangle_equals_the_whole_frame():
    from algorithms.fire.blocks import (
        FlameMorphologyParams,
        SmokeMorphologyParams,
        _remove_small_perimeter,
        _vertical_element,
        flame_morphology,
        smoke_morphology,
    )

    def flame_ref(m, p):
        m = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_CLOSE, _vertical_element(p.close_size))
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((p.open_size,) * 2, np.uint8))
        return _remove_small_perimeter(m, p.min_perimeter_px)

    def smoke_ref(m, p):
        k = np.ones((p.size, p.size), np.uint8)
        return _remove_small_perimeter(cv2.erode(cv2.dilate(m.astype(np.uint8), k), k),
                                       p.min_perimeter_px)

    rng = np.random.default_rng(5)
    for trial in range(60):
        m = np.zeros((48, 64), bool)
        y, x = rng.integers(-6, 48), rng.integers(-6, 64)  # blobs at and across the borders
        h, w = rng.integers(2, 20, 2)
        m[max(0, y):y + h, max(0, x):x + w] = rng.random((48, 64))[max(0, y):y + h,
                                                                    max(0, x):x + w] < 0.7
        m |= rng.random(m.shape) < 0.002
        fp = FlameMorphologyParams(close_size=int(rng.integers(2, 8)),
                                   open_size=int(rng.integers(1, 5)))
        sp = SmokeMorphologyParams(size=int(rng.integers(1, 6)))
        assert np.array_equal(flame_morphology(m, fp), flame_ref(m, fp)), trial
        assert np.array_equal(smoke_morphology(m, sp), smoke_ref(m, sp)), trial


def test_region_tracker_labels_inside_the_bounding_rectangle():
    tr = RegionTracker()
    a = np.zeros((50, 60), bool)
    a[30:35, 40:46] = True
    a[5:8, 2:4] = True
    first = tr.update(a, 0)
    assert sorted((r.birth_box.x, r.birth_box.y, r.birth_box.w, r.birth_box.h)
                  for r in first) == [(2, 5, 2, 3), (40, 30, 6, 5)]
    b = np.zeros_like(a)
    b[31:37, 41:47] = True  # overlaps the second region: continued, not born
    (r,) = tr.update(b, 1)
    assert r.age == 1 and r.born == 0 and r.mask.sum() == 36
    assert r.box.xyxy == (41.0, 31.0, 47.0, 37.0)
    assert np.array_equal(r.mask, b)  # the whole-frame mask, made from the kept crop
    for margin in (0, 1, 5, 40):
        assert np.array_equal(r.crop(margin), b[max(0, 31 - margin):37 + margin,
                                                 max(0, 41 - margin):47 + margin])
    assert tr.update(np.zeros_like(a), 2) == []


def test_region_ids_follow_the_whole_frame_label_order():
    rng = np.random.default_rng(3)
    for _ in range(50):
        m = cv2.dilate((rng.random((120, 160)) < 0.01).astype(np.uint8), np.ones((2, 2)))
        m[: rng.integers(1, 40)] = 0
        m[:, : rng.integers(1, 40)] = 0
        _, _, stats, _ = cv2.connectedComponentsWithStats(m, 8)
        regions = RegionTracker().update(m.astype(bool), 0)
        assert [r.rect for r in regions] == [tuple(int(v) for v in s[:4]) for s in stats[1:]]


def test_a_flame_that_grows_late_is_confirmed_in_a_later_window():
    """A flame that flickers in place for 12 frames and only then grows upward: judged once
    (repeat_windows off) it is rejected for good; with repeated windows it is confirmed."""
    frames = flame_frames(seed=4, heights=[16] * 12 + [16 + 3 * k for k in range(1, 25)])
    p = calibrated()
    found = {}
    for repeat in (False, True):
        q = replace(p, growth=replace(p.growth, repeat_windows=repeat))
        det = mongkol_detector(q)
        found[repeat] = next((i for i, f in enumerate(frames) if det.step(f).alarm), None)
    assert found[False] is None
    assert found[True] is not None and found[True] > 12
