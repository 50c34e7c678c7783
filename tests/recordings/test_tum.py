import math

import cv2
import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.types import CameraIntrinsics, Pose, RGBDFrame, Trajectory
from recordings.errors import RecordingFormatError
from recordings.tum import (
    TumRgbdSequence,
    read_tum_trajectory,
    write_tum_rgbd,
    write_tum_trajectory,
)

K = CameraIntrinsics(32, 24, 30.0, 30.0, 15.5, 11.5)


def make_frames(n=5, seed=0):
    rng = np.random.default_rng(seed)
    frames, poses = [], []
    for i in range(n):
        rgb = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
        depth = rng.uniform(0.3, 5.0, (24, 32)).astype(np.float32)
        depth[0, :4] = 0  # missing
        frames.append(RGBDFrame(1305031102.175304 + i / 30, rgb, depth, K))
        q = rng.normal(size=4)
        poses.append(Pose.from_quaternion_wxyz(q / np.linalg.norm(q), rng.normal(size=3)))
    return frames, Trajectory.from_poses([f.t_s for f in frames], poses)


def test_round_trip(tmp_path):
    frames, truth = make_frames()
    assert write_tum_rgbd(tmp_path / "seq", frames, groundtruth=truth) == 5
    for name in ("rgb.txt", "depth.txt", "groundtruth.txt", "intrinsics.txt"):
        assert (tmp_path / "seq" / name).is_file()
    first = (tmp_path / "seq" / "rgb.txt").read_text().splitlines()
    assert first[0].startswith("#") and first[3].split()[1].startswith("rgb/")
    raw = cv2.imread(str(next((tmp_path / "seq" / "depth").iterdir())), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16  # 16-bit PNG at 5000 per metre
    seq = TumRgbdSequence(tmp_path / "seq")
    assert len(seq) == 5 and seq.intrinsics == K
    for f, g in zip(seq, frames):
        assert abs(f.t_s - g.t_s) < 1e-6
        assert np.array_equal(f.rgb, g.rgb)
        np.testing.assert_allclose(f.depth_m, g.depth_m, atol=0.5 / 5000 + 1e-7)
        assert np.all((f.depth_m == 0) == (g.depth_m == 0))
    for i in range(5):
        np.testing.assert_allclose(seq.groundtruth.pose(i).matrix, truth.pose(i).matrix,
                                   atol=1e-8)


def test_trajectory_file_is_tum(tmp_path):
    _, truth = make_frames()
    path = write_tum_trajectory(tmp_path / "traj.txt", truth)
    line = path.read_text().splitlines()[3].split()
    q_xyzw = np.array(line[4:], dtype=float)
    np.testing.assert_allclose(q_xyzw, np.roll(truth.orientations_wxyz[0], -1), atol=1e-9)


def test_evo_reads_the_trajectory_file(tmp_path):
    file_interface = pytest.importorskip("evo.tools.file_interface")
    _, truth = make_frames()
    path = write_tum_trajectory(tmp_path / "traj.txt", truth)
    traj = file_interface.read_tum_trajectory_file(str(path))
    np.testing.assert_allclose(traj.positions_xyz, truth.positions_m, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.sum(traj.orientations_quat_wxyz
                                             * truth.orientations_wxyz, 1)), 1, atol=1e-9)


def test_association_with_offset_depth(tmp_path):
    frames, _ = make_frames()
    write_tum_rgbd(tmp_path / "s", frames, depth_time_offset_s=0.015)
    assert len(TumRgbdSequence(tmp_path / "s")) == 5
    with pytest.raises(RecordingFormatError, match=r"rgb.txt.*within 0.01 s.*depth.txt"):
        TumRgbdSequence(tmp_path / "s", max_diff_s=0.01)


def test_missing_policy_is_validated(tmp_path):
    frames, _ = make_frames(2)
    write_tum_rgbd(tmp_path / "s", frames)
    with pytest.raises(ValidationError, match=r"TumRgbdSequence.missing: expected a "
                       r"MissingImagePolicy or one of 'error', 'skip', got 'drop'"):
        TumRgbdSequence(tmp_path / "s", missing="drop")


def test_missing_rgb_txt_names_the_file(tmp_path):
    frames, _ = make_frames(2)
    write_tum_rgbd(tmp_path / "s", frames)
    (tmp_path / "s" / "rgb.txt").unlink()
    with pytest.raises(RecordingFormatError, match=r"rgb.txt: file not found"):
        TumRgbdSequence(tmp_path / "s")
    with pytest.raises(RecordingFormatError, match="not a folder"):
        TumRgbdSequence(tmp_path / "nothing")


def test_wrong_depth_bit_depth_and_missing_image(tmp_path):
    frames, _ = make_frames(2)
    write_tum_rgbd(tmp_path / "s", frames)
    seq = TumRgbdSequence(tmp_path / "s")
    cv2.imwrite(str(seq.pairs[0].depth), np.zeros((24, 32), np.uint8))
    with pytest.raises(RecordingFormatError, match=r"depth/.*\.png: depth must be a 16-bit"):
        seq.frame(0)
    seq.pairs[1].rgb.unlink()
    with pytest.raises(RecordingFormatError, match=r"rgb/.*\.png: missing or not a readable"):
        seq.frame(1)


def test_bad_lines_are_reported_with_line_numbers(tmp_path):
    frames, truth = make_frames(2)
    write_tum_rgbd(tmp_path / "s", frames, groundtruth=truth)
    p = tmp_path / "s" / "groundtruth.txt"
    p.write_text(p.read_text() + "123.0 1 2 3\n")
    with pytest.raises(RecordingFormatError, match=r"groundtruth.txt:6: expected 8 fields"):
        read_tum_trajectory(p)
    p = tmp_path / "s" / "depth.txt"
    lines = p.read_text().splitlines()
    lines[3], lines[4] = lines[4], lines[3]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingFormatError, match=r"depth.txt:5: timestamp .* does not increase"):
        TumRgbdSequence(tmp_path / "s")


def test_no_intrinsics_is_a_clear_error(tmp_path):
    frames, _ = make_frames(2)
    write_tum_rgbd(tmp_path / "s", frames, write_intrinsics=False)
    seq = TumRgbdSequence(tmp_path / "s")
    with pytest.raises(RecordingFormatError, match="no intrinsics"):
        seq.frame(0)
    assert TumRgbdSequence(tmp_path / "s", intrinsics=K).frame(0).intrinsics == K


def test_real_tum_fr1_desk(shared_data):
    """shared/data/rgbd/tum_fr1_desk_9f: 9 real fr1/desk frames (TUM, CC BY 4.0)."""
    src = shared_data / "rgbd" / "tum_fr1_desk_9f"
    if not src.is_dir():
        pytest.skip("tum_fr1_desk_9f not present")
    fr1 = CameraIntrinsics(640, 480, 517.3, 516.5, 318.6, 255.3)
    # the folder lists the whole sequence in rgb.txt but ships 9 frames
    with pytest.raises(RecordingFormatError, match="listed in rgb.txt but missing.*--skip-missing"):
        TumRgbdSequence(src, intrinsics=fr1)
    seq = TumRgbdSequence(src, intrinsics=fr1, missing="skip")
    assert len(seq) == 9
    f = seq.frame(0)
    assert f.rgb.shape == (480, 640, 3) and f.depth_m.dtype == np.float32
    valid = f.depth_m[f.depth_m > 0]
    assert 0.7 < valid.min() and valid.max() < 3.0 and 0.7 < valid.size / f.depth_m.size < 0.95
    pose = seq.groundtruth.interpolate(f.t_s)
    assert math.isfinite(pose.translation[0]) and len(seq.groundtruth) > 2000
