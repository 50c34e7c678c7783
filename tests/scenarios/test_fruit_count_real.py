"""fruit-count-real: k-fold counting on labelled images, folds disjoint, figures from the rows."""

from __future__ import annotations

import json

import cv2
import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario
from scenarios.runners.fruit_count_real import count_error
from tests.algorithms.counting import scene


def test_count_error_is_the_mean_relative_error_over_images_with_fruit():
    rows = [{"manual": 10, "machine": 12}, {"manual": 4, "machine": 2},
            {"manual": 0, "machine": 3}]
    assert count_error(rows) == pytest.approx((0.2 + 0.5) / 2)
    assert count_error([{"manual": 0, "machine": 1}]) != count_error([])  # both NaN


def test_folds_are_disjoint_and_every_image_is_scored_once(tmp_path):
    """Four generated canopies with circle labels, two folds, the ``real`` regime of method A
    (forked workers): each image is scored once, by a model trained on the other fold only."""
    img, lab = tmp_path / "img", tmp_path / "lab"
    img.mkdir()
    lab.mkdir()
    for s in range(4):
        sc = scene(s)
        cv2.imwrite(str(img / f"c{s}.png"), cv2.cvtColor(sc.rgb, cv2.COLOR_RGB2BGR))
        rows = ["#item,c-x,c-y,radius,label"] + [
            f"{i},{x:.1f},{y:.1f},{(a + b) / 2:.1f},1"
            for i, ((x, y), (a, b)) in enumerate(zip(sc.centres_xy, sc.axes))]
        (lab / f"c{s}.csv").write_text("\n".join(rows) + "\n")
    sets = f"[{{name: gen, images: {img}, labels: {lab}, folds: 2, fruit: apple}}]"
    folder, outcome = run_scenario(
        resolve("fruit-count-real"), seed=3, out_dir=tmp_path / "run",
        overrides=[f"sets={sets}", "regimes=[real]", "methods=[A]", "calibration_passes=1",
                   "sim_validation_images=0", "workers=2"])
    m = json.loads((folder / "metrics.json").read_text())
    folds = m["folds"]["gen"]
    assert [f["scored"] for f in folds] == [["c0.png", "c2.png"], ["c1.png", "c3.png"]]
    for f in folds:
        assert not set(f["scored"]) & set(f["trained_on"])
    st = m["sets"]["gen"]["regimes"]["real"]["A"]
    rows = st["per_image"]
    assert sorted(r["image"] for r in rows) == [f"c{s}.png" for s in range(4)]
    assert all(r["manual"] == 14 for r in rows)
    assert st["count_error"] == pytest.approx(count_error(rows))
    assert "apple_real" in m["goals"]
    assert "| real | A |" in (folder / "report.md").read_text()
