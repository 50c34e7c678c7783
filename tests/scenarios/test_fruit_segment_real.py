"""fruit-segment-real: k-fold segmentation, folds disjoint, figures from the predictions."""

from __future__ import annotations

import json

import cv2
import pytest

from recordings.image_masks import write_mask_png
from scenarios.registry import resolve
from scenarios.runner import run_scenario
from tests.algorithms.segmentation.test_dense import textured

pytest.importorskip("maxflow")


def test_every_image_is_predicted_once_by_a_model_that_never_saw_it(tmp_path):
    img, msk = tmp_path / "img", tmp_path / "msk"
    img.mkdir()
    msk.mkdir()
    for k in range(4):
        rgb, m = textured(k)
        cv2.imwrite(str(img / f"f{k}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        write_mask_png(msk / f"f{k}.png", m)
    sets = f"[{{name: gen, images: {img}, masks: {msk}, folds: 2}}]"
    folder, outcome = run_scenario(
        resolve("fruit-segment-real"), seed=2, out_dir=tmp_path / "run",
        overrides=[f"sets={sets}", "segmentation.neighbours=0", "workers=2",
                   "segmentation.dictionary_descriptors=20000", "segmentation.words=20",
                   "real_segmentation.neighbours=0", "real_segmentation.words=20",
                   "real_segmentation.dictionary_descriptors=20000",
                   "real_segmentation.colour_words=8"])
    m = json.loads((folder / "metrics.json").read_text())
    folds = m["folds"]["gen"]
    assert sorted(f["fold"] for f in folds) == [0, 1]
    assert sorted(s for f in folds for s in f["scored"]) == [f"f{k}.png" for k in range(4)]
    for f in folds:
        assert not set(f["scored"]) & set(f["trained_on"])
    st = m["sets"]["gen"]["methods"]
    assert set(st) == {"dense", "dense_real", "colour"}
    assert st["dense"]["pixel_accuracy"] > 0.8  # as segment train/predict on these scenes
    assert st["dense_real"]["pixel_accuracy"] > 0.8
    # image i mod 4 = 3 was never used to choose the additions: the goals are scored on it
    untouched = m["sets"]["gen"]["untouched"]
    assert untouched["images"] == ["f3.png"]
    goal = m["goals"]["pineapple_accuracy"]
    assert (goal["method"], goal["images"]) == ("dense_real", "untouched")
    assert goal["value"] == untouched["methods"]["dense_real"]["pixel_accuracy"]
    report = (folder / "report.md").read_text()
    assert "| gen | pineapple | 4 (2) |" in report
    assert "| gen (untouched) | pineapple | 1 (2) |" in report
