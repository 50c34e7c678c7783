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
