"""Redwood / Open3D RGB-D folders and ``.log`` trajectories (recordings.redwood)."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from algorithms.geometry import transform_from_twist
from algorithms.types import CameraIntrinsics
from recordings.errors import RecordingFormatError
from recordings.redwood import RedwoodSequence, read_open3d_intrinsics, read_redwood_log

K = CameraIntrinsics(8, 6, 5.0, 5.0, 3.5, 2.5)
SHARED_ICL = (Path(__file__).resolve().parents[3] / "shared" / "data" / "rgbd"
              / "iclnuim_aug_livingroom1_clean_211f_open3d")


def _log(poses) -> str:
    out = []
    for i, g in enumerate(poses):
        out.append(f"{i} {i} {i + 1}")
        out += [" ".join(f"{v:.9f}" for v in row) for row in g]
    return "\n".join(out) + "\n"


def _folder(tmp_path: Path, n_colour=2, n_depth=2, camera=True) -> Path:
    for d in ("image", "depth"):
        (tmp_path / d).mkdir()
    for i in range(n_colour):
        cv2.imwrite(str(tmp_path / "image" / f"{i:05d}.jpg"), np.full((6, 8, 3), 40 * i, np.uint8))
    for i in range(n_depth):
        cv2.imwrite(str(tmp_path / "depth" / f"{i:05d}.png"),
                    np.full((6, 8), 1000 + 500 * i, np.uint16))
    if camera:
        (tmp_path / "camera_test.json").write_text(json.dumps(
            {"width": 8, "height": 6, "intrinsic_matrix": [5, 0, 0, 0, 5, 0, 3.5, 2.5, 1]}))
    return tmp_path


def test_log_round_trip(tmp_path):
    poses = [transform_from_twist([0.1 * i, 0, 0.05, i, 0.5, 0]) for i in range(3)]
    (tmp_path / "t.log").write_text(_log(poses))
    traj = read_redwood_log(tmp_path / "t.log", fps=10)
    np.testing.assert_allclose(traj.t_s, [0, 0.1, 0.2])
    for i, g in enumerate(poses):
        np.testing.assert_allclose(traj.pose(i).matrix, g, atol=1e-8)


@pytest.mark.parametrize("text, match", [
    ("0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n", "blocks of 5"),
    ("0 0\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "metadata"),
    ("0 0 1\n1 0 0 0\n0 1 x 0\n0 0 1 0\n0 0 0 1\n", ":3: expected 4 numbers"),
    ("0 0 1\n2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "rotation"),
    ("0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
     "does not increase"),
])
def test_bad_logs_name_file_and_line(tmp_path, text, match):
    (tmp_path / "t.log").write_text(text)
    with pytest.raises(RecordingFormatError, match=match):
        read_redwood_log(tmp_path / "t.log")


def test_folder_reads_frames_paired_by_position(tmp_path):
    seq = RedwoodSequence(_folder(tmp_path), fps=10)
    assert len(seq) == 2 and seq.intrinsics == K
    frames = list(seq)
    assert frames[1].t_s == pytest.approx(0.1)
    np.testing.assert_allclose(frames[1].depth_m, 1.5)
    assert frames[0].rgb.shape == (6, 8, 3)


def test_folder_errors(tmp_path):
    for sub in "abc":
        (tmp_path / sub).mkdir()
    with pytest.raises(RecordingFormatError, match="colour and 1 depth"):
        RedwoodSequence(_folder(tmp_path / "a", n_depth=1))
    with pytest.raises(RecordingFormatError, match="camera"):
        RedwoodSequence(_folder(tmp_path / "b", camera=False))
    with pytest.raises(RecordingFormatError, match="depth/ folder"):
        RedwoodSequence(tmp_path / "b" / "image")
    seq = RedwoodSequence(_folder(tmp_path / "c"), intrinsics=CameraIntrinsics(
        16, 12, 5.0, 5.0, 3.5, 2.5))
    with pytest.raises(RecordingFormatError, match="intrinsics are for 16x12"):
        seq.frame(0)


def test_bad_intrinsics_json(tmp_path):
    (tmp_path / "camera.json").write_text('{"width": 8}')
    with pytest.raises(RecordingFormatError, match="intrinsic_matrix"):
        read_open3d_intrinsics(tmp_path / "camera.json")


@pytest.mark.skipif(not SHARED_ICL.is_dir(), reason="shared ICL-NUIM frames absent")
def test_shared_icl_nuim_folder():
    base = SHARED_ICL / "reconstruction_system" / "livingroom1_clean_micro"
    seq = RedwoodSequence(base)
    assert len(seq) == 211 and seq.intrinsics.fx == 525.0
    ref = read_redwood_log(base / "test_scene" / "trajectory.log")
    assert len(ref) == 211
    f = seq.frame(0)
    assert f.depth_m.max() < 10 and f.rgb.dtype == np.uint8
