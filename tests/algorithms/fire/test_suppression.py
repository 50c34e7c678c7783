"""The false-alarm suppression of algorithms/fire/suppression.py (our additions, off by default)."""

from dataclasses import replace

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.fire.quickblaze import QuickBlaze, QuickBlazeParams
from algorithms.fire.suppression import (
    GlobalChangeGuard,
    GlobalChangeParams,
    PersistenceFilter,
    PersistenceParams,
    SmokeDynamicsParams,
    SuppressionParams,
)
from algorithms.types import BoundingBox
from tests.algorithms.fire.test_quickblaze import H, W, calibrated, flame_frames, smoke_frames

BOX = BoundingBox(100, 100, 20, 30)


def test_persistence_needs_k_of_the_last_n_frames_at_the_same_place():
    f = PersistenceFilter(PersistenceParams(enabled=True, frames=3, window=4), (W, H))
    far = BoundingBox(10, 10, 5, 5)
    assert f.update([BOX]) == [False]
    assert f.update([]) == []
    assert f.update([BOX, far]) == [False, False]
    assert f.update([BoundingBox(104, 98, 20, 30)]) == [True]  # 3 of 4, shifted a few px
    assert f.update([]) == []
    assert f.update([far]) == [False]  # BOX's count fell to 2 of the last 4; far has 2
    assert f.update([]) == [] and f.update([]) == []
    assert f.update([BOX]) == [False]  # the window forgot the earlier frames
    with pytest.raises(ValidationError, match="frames: expected at most window"):
        PersistenceParams(frames=5, window=3)


def test_global_change_guard_holds_a_lighting_step_and_the_frames_after():
    g = GlobalChangeGuard(GlobalChangeParams(enabled=True, hold_frames=2))
    rng = np.random.default_rng(0)
    frames = [np.full((H, W), 100, np.float32) + rng.normal(0, 1, (H, W)).astype(np.float32)
              for _ in range(8)]
    for k in range(4, 8):
        frames[k] = frames[k] * 0.6  # the lights dim at frame 4
    frames[2][50:60, 50:60] += 80  # a small moving thing is no global change
    assert [g.update(f) for f in frames] == [False, False, False, False, True, True, True, False]


def test_all_off_by_default_is_the_chapter_detector():
    p = QuickBlazeParams()
    assert not p.suppression.persistence.enabled
    assert not p.suppression.smoke_dynamics.enabled
    assert not p.suppression.global_change.enabled
    det = QuickBlaze(calibrated())
    for f in flame_frames(30):
        r = det.step(f)
        assert r.regions == r.confirmed and not r.global_change


def test_persistence_delays_the_alarm_but_keeps_it():
    frames = flame_frames(40)
    off = calibrated()
    on = replace(off, suppression=SuppressionParams(
        persistence=PersistenceParams(enabled=True, frames=4, window=6)))

    def first(p):
        det = QuickBlaze(p, ("flame",))
        return next(k for k, f in enumerate(frames) if det.step(f).alarm)

    assert first(off) < first(on) <= first(off) + 3


def grey_car_frames(n=40, seed=0):
    """A grey box with sharp dark windows driving across a textured grey road."""
    rng = np.random.default_rng(seed)
    road = np.full((H, W, 3), 118, np.uint8)
    road[::12, :] = 150  # texture the smoke would hide and a car does not
    out = []
    for k in range(n):
        img = road.copy()
        x = 20 + 5 * k
        img[120:150, x:x + 45] = 170
        img[124:132, x + 10:x + 30] = 60
        noise = rng.integers(-2, 3, img.shape)
        noise[118:152, x - 2:x + 47] = rng.integers(-12, 13, (34, 49, 1))  # a codec's blocks
        out.append(np.clip(img.astype(int) + noise, 0, 255).astype(np.uint8))
    return out


def _smoke_alarm(frames, dynamics):
    p = QuickBlazeParams()
    p = replace(p, motion=replace(p.motion, smoke_threshold=6.0),
                turbulence=replace(p.turbulence, omega_threshold=0.25),
                smoke_color=replace(p.smoke_color, channel_difference=15),
                suppression=SuppressionParams(
                    smoke_dynamics=SmokeDynamicsParams(enabled=dynamics)))
    det = QuickBlaze(p, ("smoke",))
    return [det.step(f).alarm for f in frames]


def test_smoke_dynamics_rejects_a_grey_car_and_keeps_rising_smoke():
    car = grey_car_frames()
    assert any(_smoke_alarm(car, False))  # Eq. 2.1 with tau 6 passes the moving grey car
    assert not any(_smoke_alarm(car, True))
    assert any(_smoke_alarm(smoke_frames(60), True))


def test_global_change_guard_holds_a_moving_camera_not_traffic():
    rng = np.random.default_rng(1)
    world = rng.uniform(0, 255, (H // 4, W // 4 + 40)).astype(np.float32)
    world = np.kron(world, np.ones((4, 4), np.float32))  # texture at a few pixels' scale
    pan = GlobalChangeGuard(GlobalChangeParams(enabled=True, hold_frames=0))
    held = [pan.update(np.ascontiguousarray(world[:, 2 * k:2 * k + W])) for k in range(6)]
    assert held == [False] + [True] * 5  # 2 px a frame
    fixed = GlobalChangeGuard(GlobalChangeParams(enabled=True, hold_frames=0))
    frames = []
    for k in range(6):  # a fixed camera; a car crosses
        f = world[:, :W].copy()
        f[100:130, 20 + 8 * k:60 + 8 * k] = 200
        frames.append(f)
    assert not any(fixed.update(f) for f in frames)


def test_box_edge_energy_equals_the_whole_image_cut_to_the_box():
    from algorithms.fire.suppression import box_edge_energy, edge_energy

    img = np.random.default_rng(2).uniform(0, 255, (40, 50)).astype(np.float32)
    full = edge_energy(img)
    for x, y, w, h in [(0, 0, 10, 8), (5, 7, 20, 11), (40, 30, 10, 10), (0, 0, 50, 40)]:
        assert np.allclose(box_edge_energy(img, x, y, w, h), full[y:y + h, x:x + w])
