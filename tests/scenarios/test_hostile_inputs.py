"""The kept list of hostile inputs (issue 20): every command, one clear line, exit code 2.

Each case is a command line run against a small folder of bad files (a binary file, an empty
file, an empty folder, a still image, broken YAML, a half TUM folder); the assertion is the
exit code, that no traceback is printed, that the error is one line naming what is wrong, and
that no output folder was left. Cases found by hand go here, so that they stay fixed.
"""

from __future__ import annotations

import shlex

import cv2
import numpy as np
import pytest

from scenarios.cli import main

CASES = [
    ("show ../etc/passwd", "no such scenario file"),
    ("run rgbd-orbit --seed -1 --out o", "seed: expected a non-negative integer, got -1"),
    ("run rgbd-orbit --set nokey=1 --out o", "config.nokey: unknown key"),
    ("run rgbd-orbit --set camera.width --out o", "expected key.path=value"),
    ("run rgbd-orbit --set =5 --out o", "empty key"),
    ("run rgbd-orbit --set camera.width=1e400 --out o", "camera.width: expected an integer"),
    ("run rgbd-orbit --set camera=5 --out o", "expected a mapping for CameraConfig"),
    ("run bad.yaml --out o", "bad.yaml: not valid YAML"),
    ("run list.yaml --out o", "expected a mapping (key: value lines)"),
    ("run rgbd-orbit --out a.png", "is a file; expected a folder"),
    ("pursue nosuch.avi --out o", "no such video file or image folder"),
    ("pursue bin.bin --out o", "OpenCV cannot open it as a video"),
    ("pursue emptydir --out o", "no images"),
    ("pursue imgs --out o", "no initial box: pass --init x,y,w,h"),
    ("pursue imgs --init 1,2,3 --out o", "expected x,y,w,h"),
    ("pursue imgs --init nan,1,2,3 --out o", "expected four numbers"),
    ("pursue imgs --init 1000,1000,10,10 --out o", "less than half of it lies inside"),
    ("pursue imgs --init 10,10,20,20 --fps nan --out o", "--fps"),
    ("pursue imgs --init 10,10,20,20 --navdata bin.bin --out o", "not a UTF-8 text file"),
    ("pursue imgs --init 10,10,20,20 --navdata empty.txt --out o", "empty file"),
    ("pursue imgs --init 10,10,20,20 --mavlink bin.bin --out o", "no MAVLink message"),
    ("pursue imgs --init 10,10,20,20 --intrinsics 0,0,0,0 --out o", "fx: expected a positive"),
    ("fire a.png --out o", "1 frame(s) read; fire detection needs a video"),
    ("fire bin.bin --out o", "OpenCV cannot open it as a video"),
    ("fire emptydir --out o", "no such video file"),
    ("reconstruct emptydir --out o", "rgb.txt: file not found"),
    ("reconstruct tum --out o", "depth.txt: file not found"),
    ("reconstruct a.png --out o", "not a folder"),
    ("reconstruct tum --depth-scale nan --out o", "depth_scale"),
    ("count emptydir --method A --out o", "no image files"),
    ("count a.png --method E --out o", "expected one of ['A', 'B', 'C', 'D']"),
    ("count a.png --method A --scale -1 --out o", "scale: expected a positive number"),
    ("count a.png --method B --model emptydir --out o", "not a counting model folder"),
    ("count bin.bin --method A --out o", "not an image file or folder"),
    ("segment train --images imgs --masks bin.bin --out o.npz", "not a UTF-8 text file"),
    ("segment train --images imgs --masks emptydir --out o.npz", "no mask in emptydir"),
    ("segment train --images imgs --masks imgs --out o.npz --neighbours -1", "neighbours"),
    ("segment predict bin.bin imgs --out o", "not a .npz zip archive"),
    ("segment predict emptydir imgs --out o", "is a folder; expected a segmentation model"),
    ("sweep bad.yaml", "bad.yaml: not valid YAML"),
    ("sweep list.yaml", "expected a mapping (key: value lines)"),
    ("report emptydir", "not a sweep folder"),
    ("results emptydir --out o", "no finished run or sweep under emptydir"),
    ("demo --seed -5 --out o", "seed: expected a non-negative integer"),
]


@pytest.fixture()
def bad_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rng = np.random.default_rng(0)
    cv2.imwrite("a.png", rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
    (tmp_path / "imgs").mkdir()
    cv2.imwrite("imgs/a.png", rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
    (tmp_path / "empty.txt").write_text("")
    (tmp_path / "bin.bin").write_bytes(bytes(range(256)))
    (tmp_path / "emptydir").mkdir()
    (tmp_path / "tum").mkdir()
    (tmp_path / "tum" / "rgb.txt").write_text("0 rgb/0.png\n")
    (tmp_path / "bad.yaml").write_text("a: [\n")
    (tmp_path / "list.yaml").write_text("- 1\n")
    return tmp_path


@pytest.mark.parametrize("command, words", CASES, ids=[c for c, _ in CASES])
def test_hostile_input_gets_one_line_and_exit_code_2(command, words, bad_files, capsys):
    before = sorted(p.name for p in bad_files.iterdir())
    rc = main(shlex.split(command))
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    line = err.strip().splitlines()[-1]
    assert line.startswith("testbed") and "error: " in line, err
    assert words in line, line
    assert sorted(p.name for p in bad_files.iterdir()) == before  # no output left behind
