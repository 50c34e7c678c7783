import json
from dataclasses import replace

import cv2
import numpy as np
import pytest

from algorithms.fire.quickblaze import QuickBlazeParams
from algorithms.types import ImageFrame
from recordings.errors import RecordingFormatError
from recordings.video import VideoWriter
from scenarios.commands.fire import FireCommandConfig, run_fire
from tests.algorithms.fire.test_quickblaze import balloon_frames, flame_frames


def write(path, frames, fps=15.0):
    with VideoWriter(path, fps) as w:
        for i, f in enumerate(frames):
            w.write(ImageFrame(i / fps, f, i))
    return path


def calibrated(**kwargs):
    p = QuickBlazeParams()
    return FireCommandConfig(params=replace(p, flow=replace(p.flow, growth_threshold=0.2)),
                             **kwargs)


NO_VIDEO = FireCommandConfig(write_video=False)


def test_fire_events_on_a_synthetic_flame(tmp_path):
    video = write(tmp_path / "flame.avi", flame_frames())
    ev = run_fire(video, calibrated(), out_dir=tmp_path / "out")
    saved = json.loads((tmp_path / "out" / "events.json").read_text())
    assert saved == ev.events() and saved["detector"] == "quickblaze"
    assert ev.frames == 30 and ev.first_alarm_frame is not None
    assert ev.alarm_frames == sum(ev.flags) > 0 and ev.fps > 0
    assert str(ev.first_alarm_frame) in ev.regions
    assert (tmp_path / "out" / "annotated.mp4").is_file()
    quiet = run_fire(write(tmp_path / "balloon.avi", balloon_frames()),
                     calibrated(write_video=False), out_dir=tmp_path / "b")
    assert quiet.first_alarm_frame is None and quiet.alarm_frames == 0


def test_fire_bad_and_odd_inputs(tmp_path):
    with pytest.raises(RecordingFormatError, match="no such video file"):
        run_fire(tmp_path / "missing.mp4", out_dir=tmp_path / "x")
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    with pytest.raises(RecordingFormatError, match="empty.mp4"):
        run_fire(empty, out_dir=tmp_path / "x")
    zero = tmp_path / "zero.avi"  # a valid container with no frame in it
    cv2.VideoWriter(str(zero), cv2.VideoWriter_fourcc(*"MJPG"), 10, (80, 60)).release()
    with pytest.raises(RecordingFormatError, match="zero.avi: contains no decodable frame"):
        run_fire(zero, out_dir=tmp_path / "x")
    black = write(tmp_path / "black.avi", [np.zeros((60, 80, 3), np.uint8)] * 10)
    ev = run_fire(black, NO_VIDEO, out_dir=tmp_path / "k")
    assert ev.frames == 10 and ev.first_alarm_frame is None
    gray = tmp_path / "gray.avi"
    w = cv2.VideoWriter(str(gray), cv2.VideoWriter_fourcc(*"MJPG"), 10, (80, 60), isColor=False)
    for i in range(5):
        w.write(np.full((60, 80), 40 * i, np.uint8))
    w.release()
    assert run_fire(gray, NO_VIDEO, out_dir=tmp_path / "g").frames == 5
    assert not (tmp_path / "x").exists()  # failed runs leave no partial output


def test_real_clip(shared_data, tmp_path):
    """shared/data/fire/S02_smoke_element_on_black_every5th.mp4 (see its MANIFEST)."""
    clip = shared_data / "fire" / "S02_smoke_element_on_black_every5th.mp4"
    if not clip.exists():
        pytest.skip("clip not present")
    ev = run_fire(clip, NO_VIDEO, out_dir=tmp_path / "s")
    assert ev.frames == 102 and len(ev.flags) == 102
