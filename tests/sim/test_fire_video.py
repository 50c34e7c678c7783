import numpy as np
import pytest

from recordings.video import VideoReader
from sim.errors import SceneError
from sim.fire_effects import FlameParams, SmokeParams
from sim.fire_video import (
    DistractorSpec,
    FireVideoSpec,
    generate,
    render_background,
    write_fire_video,
)


@pytest.fixture(scope="module")
def room():
    return render_background("room", (160, 120), 1)


def test_fire_video_truth_and_determinism(room, tmp_path):
    spec = FireVideoSpec(name="fire", duration_s=3.0, fps=10.0, size=(160, 120),
                         flames=(FlameParams(base_uv=(80, 100), full_height_px=40,
                                             full_width_px=15, ignition_s=1.0),),
                         smokes=(SmokeParams(source_uv=(80, 85), start_s=1.0),))
    a, ta = generate(spec, 5, background=room)
    b, tb = generate(spec, 5, background=room)
    assert all(np.array_equal(x.rgb, y.rgb) for x, y in zip(a, b))
    assert ta.first_fire_frame == 10 and ta.has_flame and ta.has_smoke
    assert not ta.flame_masks[:10].any() and ta.flame_masks[15:].any(axis=(1, 2)).all()
    video = write_fire_video(tmp_path, spec, a, ta)
    assert len(list(VideoReader(video))) == 30
    z = np.load(tmp_path / "fire.truth.npz")
    flame = np.unpackbits(z["flame"], axis=-1)[..., : int(z["width"])].astype(bool)
    assert np.array_equal(flame, ta.flame_masks) and int(z["first_fire_frame"]) == 10


def test_distractor_video_has_no_fire_truth(room):
    spec = FireVideoSpec(name="d", duration_s=2.0, fps=10.0, size=(160, 120),
                         distractors=(DistractorSpec(kind="balloon", size_px=20),
                                      DistractorSpec(kind="neon_sign", start_uv=(100, 20),
                                                     size_px=40),
                                      DistractorSpec(kind="dust", start_uv=(20, 100),
                                                     end_uv=(140, 95))))
    frames, truth = generate(spec, 1, background=room)
    assert truth.first_fire_frame is None and not truth.has_flame and not truth.has_smoke
    assert not np.array_equal(frames[0].rgb, frames[-1].rgb)  # things move
    with pytest.raises(SceneError, match="background is"):
        generate(spec, 1, background=np.zeros((10, 10, 3), np.uint8))


def test_camera_effects_move_the_truth_with_the_image(room):
    from sim.fire_video import CameraEffects

    flame = FlameParams(base_uv=(80, 100), full_height_px=40, full_width_px=15, ignition_s=0.0)
    still = FireVideoSpec(name="s", duration_s=1.0, fps=10.0, size=(160, 120), flames=(flame,),
                          noise_sigma=0.0)
    shaky = FireVideoSpec(name="k", duration_s=1.0, fps=10.0, size=(160, 120), flames=(flame,),
                          noise_sigma=0.0, camera=CameraEffects(shake_px=3.0, jpeg_quality=30,
                                                                exposure_swing=0.2))
    a, ta = generate(still, 2, background=room)
    b, tb = generate(shaky, 2, background=room)
    c, _ = generate(shaky, 2, background=room)
    assert all(np.array_equal(x.rgb, y.rgb) for x, y in zip(b, c))  # deterministic
    moved = [not np.array_equal(m0, m1) for m0, m1 in zip(ta.flame_masks, tb.flame_masks)]
    assert any(moved)
    for frame, mask in zip(b, tb.flame_masks):  # the truth follows the flame's pixels
        assert frame.rgb[mask][:, 0].mean() > frame.rgb[~mask][:, 0].mean() + 40


def test_hard_distractors_draw_and_carry_no_truth(room):
    kinds = ("traffic", "grey_person", "orange_vest", "headlight_glare", "steam", "fog", "rain")
    spec = FireVideoSpec(name="h", duration_s=1.0, fps=10.0, size=(160, 120),
                         distractors=tuple(DistractorSpec(kind=k, start_uv=(20, 60),
                                                          end_uv=(140, 62), size_px=30)
                                           for k in kinds))
    frames, truth = generate(spec, 3, background=room)
    assert truth.first_fire_frame is None and not truth.smoke_masks.any()
    assert not np.array_equal(frames[0].rgb, frames[-1].rgb)


def test_composite_over_real_frames_keeps_them_outside_the_truth():
    from sim.fire_video import composite_over

    rng = np.random.default_rng(0)
    real = [rng.integers(0, 255, (120, 160, 3), dtype=np.uint8) for _ in range(12)]
    flame = FlameParams(base_uv=(80, 100), full_height_px=40, full_width_px=15, ignition_s=0.5)
    frames, truth = composite_over(real, 10.0, (flame,), (), seed=4)
    assert truth.first_fire_frame == 5 and truth.has_flame and not truth.has_smoke
    assert all(np.array_equal(f.rgb, r) for f, r in zip(frames[:5], real))
    with pytest.raises(SceneError, match="frame 1 is 10x10"):
        composite_over([real[0], real[0][:10, :10]], 10.0, (flame,), (), seed=4)
