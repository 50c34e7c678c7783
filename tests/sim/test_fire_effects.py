import numpy as np
import pytest

from algorithms.fire.blocks import FlameColorParams, flame_color_mask
from sim.errors import SceneError
from sim.fire_effects import FlameEffect, FlameParams, SmokeEffect, SmokeParams, composite

H, W = 240, 320


def bg():
    img = np.full((H, W, 3), 80, np.uint8)
    img[200:] = (60, 70, 55)
    return img


def frames(seed, n=40, fps=10.0, flame=True, smoke=True):
    rng = np.random.default_rng(seed)
    fl = [FlameEffect(FlameParams(ignition_s=1.0, growth_s=3.0), rng)] if flame else []
    sm = [SmokeEffect(SmokeParams(start_s=1.0), rng)] if smoke else []
    return [composite(bg(), k / fps, fl, sm) for k in range(n)]


def test_ignition_growth_and_truth():
    out = frames(1, smoke=False)
    areas = [m.sum() for _, m, _ in out]
    first = next(i for i, a in enumerate(areas) if a > 0)
    assert first == 10  # ignition at 1.0 s, 10 fps
    assert all(a == 0 for a in areas[:first])
    assert np.mean(areas[25:35]) > 3 * np.mean(areas[11:14])  # grows
    img, mask, _ = out[30]
    # the hot core passes the chapter's flame colour model; the flame is brighter than the room
    assert flame_color_mask(img, FlameColorParams()).sum() > 20
    assert img[mask].mean() > 150
    # glow lights the floor below the base without being part of the flame truth
    below = img[203:215, 150:170].astype(int).mean(axis=(0, 1))
    assert below[0] > 60 + 5 and not out[30][1][203:215, 150:170].any()


def test_flicker_moves_the_flame_and_seed_reproduces():
    a, b = frames(2, smoke=False), frames(2, smoke=False)
    c = frames(3, smoke=False)
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(a, b))
    assert not np.array_equal(a[30][0], c[30][0])
    diff = np.abs(a[30][0].astype(int) - a[31][0].astype(int)).sum(axis=2)
    assert (diff > 40).sum() > 20  # flicker changes pixels from frame to frame


def test_smoke_is_semi_transparent_and_spreads():
    out = frames(4, flame=False)
    early, late = out[22][2].sum(), out[39][2].sum()  # thickens slowly after 1 s
    assert late > early > 0
    img, _, smoke = out[39]
    assert img[smoke].mean() > 80  # lighter than the background
    assert img[smoke].mean() < 215  # but the background shows through
    with pytest.raises(SceneError, match="flicker_hz"):
        FlameParams(flicker_hz=(5.0, 1.0))
