"""testbed count train: counting models trained on the user's labelled images."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from algorithms.counting import NATIVE_FRUIT_PX, NATIVE_WIDTH_PX
from scenarios.cli import main
from scenarios.commands.count import load_models
from tests.algorithms.counting import scene

TRAIN, TEST = (0, 1, 2), (4, 5)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Generated canopies (``tests.algorithms.counting.scene``, 14 fruit each) with their fruit as
    ACFR circle CSVs and as YOLO boxes, three to train on and two to count."""
    base = tmp_path_factory.mktemp("count_train")
    for part, seeds in (("train", TRAIN), ("test", TEST)):
        (base / part).mkdir()
        for s in seeds:
            sc = scene(s)
            cv2.imwrite(str(base / part / f"canopy{s}.png"), cv2.cvtColor(sc.rgb,
                                                                           cv2.COLOR_RGB2BGR))
    circles, yolo = base / "circles", base / "yolo"
    circles.mkdir()
    yolo.mkdir()
    truth = {}
    for s in TRAIN + TEST:
        sc = scene(s)
        h, w = sc.rgb.shape[:2]
        truth[f"canopy{s}.png"] = len(sc.centres_xy)
        rows = ["#item,c-x,c-y,radius,label"]
        lines = []
        for i, ((x, y), (a, b)) in enumerate(zip(sc.centres_xy, sc.axes)):
            rows.append(f"{i},{x:.2f},{y:.2f},{(a + b) / 2:.2f},1")
            lines.append(f"0 {x / w:.5f} {y / h:.5f} {2 * a / w:.5f} {2 * b / h:.5f}")
        (circles / f"canopy{s}.csv").write_text("\n".join(rows) + "\n")
        (yolo / f"canopy{s}.txt").write_text("\n".join(lines) + "\n")
    return base, truth


def _counts(out: Path) -> dict[str, int]:
    return {r["image"]: int(r["count"]) for r in csv.DictReader((out / "counts.csv").open())}


def test_method_a_trained_on_circle_labels_counts_unseen_canopies(data, capsys):
    """A's thresholds tuned on three labelled canopies count the two others within 20 % (the
    chapter's defaults, untuned, are checked on the same scenes in test_count_command); the
    model's scale rule is the labels' median fruit length against 170 native px."""
    base, truth = data
    model = base / "model_a"
    assert main(["count", "train", "--images", str(base / "train"), "--labels",
                 str(base / "circles"), "--method", "A", "--out", str(model),
                 "--set", "counting.calibration_passes=1"]) == 0
    out = capsys.readouterr().out
    assert "methods A on 3 images (42 fruit, acfr-circles labels)" in out
    meta = json.loads((model / "model.json").read_text())
    assert meta["methods"] == ["A"] and meta["weak_pixel_labels"] is False
    sizes = [2 * (a + b) / 2 for s in TRAIN for a, b in scene(s).axes]
    k = np.median(sizes) / NATIVE_FRUIT_PX / (720 / NATIVE_WIDTH_PX)
    assert meta["scale_per_width"] == pytest.approx(k, rel=0.02)
    assert [i["fruit"] for i in meta["images"]] == [14, 14, 14]
    assert set(load_models(model)["methods"]) == {"A"}
    assert main(["count", str(base / "test"), "--method", "A", "--model", str(model),
                 "--out", str(base / "out_a")]) == 0
    counts = _counts(base / "out_a")
    assert set(counts) == {"canopy4.png", "canopy5.png"}
    for name, n in counts.items():
        assert abs(n - truth[name]) <= 0.2 * truth[name], (name, n, truth[name])


def test_method_b_from_yolo_boxes_is_weak_and_holds_only_b(data, capsys):
    """Boxes are weak pixel labels (their inscribed ellipses), said in model.json and on the
    console; a model of B alone refuses method C by name."""
    base, truth = data
    model = base / "model_b"
    assert main(["count", "train", "--images", str(base / "train"), "--labels",
                 str(base / "yolo"), "--method", "B", "--no-calibrate", "--out",
                 str(model)]) == 0
    assert "(weak)" in capsys.readouterr().out
    meta = json.loads((model / "model.json").read_text())
    assert meta["label_format"] == "yolo" and meta["weak_pixel_labels"] is True
    assert not (model / "segmenter.npz").exists()
    assert main(["count", str(base / "test"), "--method", "B", "--model", str(model),
                 "--out", str(base / "out_b")]) == 0
    counts = _counts(base / "out_b")
    assert sum(counts.values()) == pytest.approx(sum(truth[n] for n in counts), rel=0.3)
    assert main(["count", str(base / "test"), "--method", "C", "--model", str(model),
                 "--out", str(base / "out_c")]) == 2
    assert "holds no model of method C (trained: B)" in capsys.readouterr().err


def test_bad_labels_and_outputs_are_refused_before_training(data, tmp_path, capsys):
    base, _ = data
    lab = tmp_path / "labels"
    lab.mkdir()
    (lab / "canopy0.csv").write_text("#item,c-x,c-y,radius,label\n0,40,40,10,1\n")
    assert main(["count", "train", "--images", str(base / "train"), "--labels", str(lab),
                 "--out", str(tmp_path / "m")]) == 2
    assert "canopy1.png: no label file" in capsys.readouterr().err
    assert not (tmp_path / "m").exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_text("user's")
    assert main(["count", "train", "--images", str(base / "train"), "--labels",
                 str(base / "circles"), "--out", str(mine)]) == 2
    assert (mine / "keep.txt").read_text() == "user's"
    assert main(["count", "train", "--images", str(base / "train"), "--labels",
                 str(base / "circles"), "--format", "darknet", "--out", str(tmp_path / "m")]) == 2
    assert "label_format" in capsys.readouterr().err
