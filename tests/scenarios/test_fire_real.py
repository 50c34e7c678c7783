"""Fire detection scored on labelled clips, the exact replay of the calibration, and the joint
calibration end to end on clips written by the testbed (no shared data needed)."""

import json
from dataclasses import replace

import numpy as np
import pytest

from algorithms.fire.quickblaze import QuickBlaze, QuickBlazeParams
from algorithms.fire.suppression import (
    GlobalChangeParams,
    PersistenceParams,
    SmokeDynamicsParams,
    SuppressionParams,
)
from recordings.errors import RecordingFormatError
from recordings.fire_labels import ClipClass, FireClipLabel
from recordings.video import VideoWriter
from scenarios.config import ConfigError
from scenarios.evaluation.fire import (
    LoadedClip,
    guard_flags,
    load_clip,
    replay_alarms,
    score_flags,
    stream_marks,
    summarise,
)
from scenarios.registry import resolve
from scenarios.runner import run_scenario
from scenarios.runners.fire_benchmark import load_quickblaze_params
from tests.algorithms.fire.test_quickblaze import calibrated, flame_frames, smoke_frames


def mixed_frames():
    """A flame, then smoke beside it, with the lights dimmed for a while (the guard's case)."""
    flame = flame_frames(50, seed=3)
    smoke = smoke_frames(50, seed=4, source_x=250)
    out = []
    for k, (a, b) in enumerate(zip(flame, smoke)):
        img = a.copy()
        img[:, 200:] = b[:, 200:]
        if 30 <= k < 36:
            img = (img * 0.6).astype(np.uint8)
        out.append(img)
    return out


@pytest.mark.parametrize("guard, persistence", [(False, (1, 1)), (True, (1, 1)),
                                                (False, (3, 5)), (True, (4, 6))])
def test_replay_equals_the_detector_frame_for_frame(guard, persistence):
    base = calibrated()
    base = replace(base, motion=replace(base.motion, smoke_threshold=6.0),
                   turbulence=replace(base.turbulence, omega_threshold=0.25),
                   suppression=SuppressionParams(smoke_dynamics=SmokeDynamicsParams(
                       enabled=True)))
    k, n = persistence
    pp = PersistenceParams(enabled=(k, n) != (1, 1), frames=k, window=n)
    gp = GlobalChangeParams(enabled=guard)
    params = replace(base, suppression=replace(base.suppression, persistence=pp,
                                               global_change=gp))
    clip = LoadedClip("mixed", ClipClass.FIRE_SMOKE, mixed_frames(), 0)
    det = QuickBlaze(params)
    direct = np.array([det.step(f).alarm for f in clip.frames])
    marks = [stream_marks(params, s, clip, pp.cell_px) for s in ("flame", "smoke")]
    held = guard_flags(params, clip, replace(gp, enabled=True)) if guard else None
    replayed = replay_alarms(marks, held, pp)
    assert direct.any() and np.array_equal(direct, replayed)
    if guard:
        assert held[30] and not direct[30]


def test_scores_count_pre_fire_alarms_as_false_frames():
    clip = LoadedClip("c", ClipClass.FIRE, [np.zeros((4, 4, 3), np.uint8)] * 6, 2)
    s = score_flags(clip, [0, 1, 0, 0, 1, 1])
    assert (s.first_alarm, s.delay_frames, s.false_frames, s.frame_error_rate) == (4, 2, 1, 0.5)
    assert s.detected
    d = score_flags(LoadedClip("d", ClipClass.DISTRACTOR, clip.frames, None), [0, 1, 1, 0, 0, 0])
    assert (d.first_alarm, d.delay_frames, d.false_frames) == (1, None, 2)
    assert d.frame_error_rate == pytest.approx(2 / 6) and not d.detected
    m = summarise([s, d])
    assert m["fire_clips_detected"] == 1 and m["worst_distractor"] == "d"
    with pytest.raises(ValueError, match="3 flags for 6 frames"):
        score_flags(clip, [0, 0, 0])


def _write(path, frames, fps=15.0):
    from algorithms.types import ImageFrame

    with VideoWriter(path, fps) as w:
        w.write_all(ImageFrame(k / fps, f, k) for k, f in enumerate(frames))
    return path


def test_load_clip_cuts_the_usable_frames_and_checks_them(tmp_path):
    video = _write(tmp_path / "v.mp4", flame_frames(20))
    lab = FireClipLabel(video, ClipClass.FIRE, 6, first_frame=4, last_frame=15)
    clip = load_clip(lab, (160, 120), max_frames=10)
    assert len(clip.frames) == 10 and clip.frames[0].shape == (120, 160, 3)
    assert clip.first_fire == 2
    with pytest.raises(RecordingFormatError, match="usable frame"):
        load_clip(FireClipLabel(video, ClipClass.DISTRACTOR, None, first_frame=19))
    with pytest.raises(RecordingFormatError, match="is past the 3 frames read"):
        load_clip(FireClipLabel(video, ClipClass.FIRE, 9, first_frame=0), max_frames=3)


def test_joint_calibration_on_labelled_clips(tmp_path):
    clips = tmp_path / "clips"
    clips.mkdir()
    _write(clips / "fire.mp4", flame_frames(40, seed=1))
    _write(clips / "fire2.mp4", flame_frames(40, seed=2))
    _write(clips / "smoke.mp4", smoke_frames(40, seed=5))
    _write(clips / "car.mp4", [np.roll(f, 4 * k, axis=1) for k, f in
                               enumerate(smoke_frames(40, seed=6))])
    labels = tmp_path / "labels.csv"
    labels.write_text("clip,class,first_fire_frame,first_frame,last_frame\n"
                      "fire.mp4,fire,0,,\nfire2.mp4,fire,0,,\nsmoke.mp4,smoke,0,,\n"
                      "car.mp4,distractor,,,\n", encoding="utf-8")
    folder, outcome = run_scenario(
        resolve("fire-calibrate-real"), seed=5, out_dir=tmp_path / "run",
        overrides=[f"labels={labels}", f"clips={clips}", "synthetic_sets=[calibration]",
                   "duration_s=2.0", "fps=8.0", "red_threshold=[200]",
                   "intensity_threshold=[120]", "flow_growth_threshold=[0.0,10.0]",
                   "flame_min_threshold=[0.0]", "workers=2", "ranking_sets=[calibration]",
                   "smoke_threshold=[6.0,40.0]", "omega_threshold=[0.25]",
                   "persistence=[[1,1],[3,5]]"])
    m = json.loads((folder / "metrics.json").read_text())
    assert m["grid"]["combinations"] == 2 * 4 * 2 * 2
    per_clip = m["leave_one_clip_out"]["per_clip"]
    assert [r["clip"] for r in per_clip] == ["fire.mp4", "fire2.mp4", "smoke.mp4", "car.mp4"]
    assert m["data"]["real_clips"] == ["fire.mp4", "fire2.mp4", "smoke.mp4", "car.mp4"]
    assert len(m["data"]["synthetic_videos"]) == 3
    assert m["in_sample"]["real"]["fire_clips"] == 3
    chosen = load_quickblaze_params(folder / "quickblaze.yaml")  # loads as a parameter file
    assert isinstance(chosen, QuickBlazeParams)
    report = (folder / "report.md").read_text()
    assert "Leave one clip out, per real clip" in report and "Sim and real side by side" in report
    assert "Each addition's effect" in report and len(m["ablation"]) >= 4


def test_benchmark_reports_sim_and_real_side_by_side(tmp_path):
    clips = tmp_path / "clips"
    clips.mkdir()
    _write(clips / "fire.mp4", flame_frames(30, seed=1))
    _write(clips / "car.mp4", [np.roll(f, 4 * k, axis=1) for k, f in
                               enumerate(smoke_frames(30, seed=6))])
    labels = tmp_path / "labels.csv"
    labels.write_text("clip,class,first_fire_frame,first_frame,last_frame\n"
                      "fire.mp4,fire,0,,\ncar.mp4,distractor,,,\n", encoding="utf-8")
    small = ["set=calibration", "duration_s=2.0", "fps=8.0", "detectors=[quickblaze]"]
    folder, _ = run_scenario(resolve("fire-benchmark"), seed=5, out_dir=tmp_path / "run",
                             overrides=small + ["real=require", f"real_labels={labels}",
                                                f"real_clips={clips}"])
    m = json.loads((folder / "metrics.json").read_text())
    assert [c["clip"] for c in m["real"]["clips"]] == ["fire.mp4", "car.mp4"]
    assert m["real"]["summary"]["fire_clips"] == 1
    assert "Sim and real side by side" in (folder / "report.md").read_text()
    absent, _ = run_scenario(resolve("fire-benchmark"), seed=5, out_dir=tmp_path / "run2",
                             overrides=small + [f"real_clips={tmp_path / 'none'}"])
    assert "not found" in (absent / "report.md").read_text()
    with pytest.raises(ConfigError, match="not found"):
        run_scenario(resolve("fire-benchmark"), seed=5, out_dir=tmp_path / "run3",
                     overrides=small + ["real=require", f"real_clips={tmp_path / 'none'}"])
