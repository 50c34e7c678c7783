"""Calibration of the counting methods: the objective and the coordinate ascent."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import scenarios.runners.mango_counting as mc
from algorithms.counting.method_a import count_method_a
from scenarios.runners.mango_counting import MangoCountingConfig, calibrate, calibration_score
from sim.mango import MangoImagingParams, image_set


def rows(tp, fp, fn):
    return [{"image": "x", "manual": tp + fn, "machine": tp + fp, "tp": tp, "fp": fp, "fn": fn}]


def test_score_is_f1_less_the_log_count_bias():
    assert calibration_score(rows(10, 0, 0), 1.0) == pytest.approx(1.0)
    f1 = 2 * 5 / (2 * 5 + 0 + 5)
    assert calibration_score(rows(5, 0, 5), 1.0) == pytest.approx(f1 - np.log(2))
    assert calibration_score(rows(5, 0, 5), 0.0) == pytest.approx(f1)
    # twice the count is as bad a bias as half of it
    over = calibration_score(rows(10, 10, 0), 1.0) - 2 * 10 / (2 * 10 + 10)
    assert over == pytest.approx(-np.log(2))
    assert calibration_score(rows(0, 0, 8), 1.0) < -5       # nothing found
    # within the tolerance the F1 alone decides; beyond it the excess log-ratio counts
    assert calibration_score(rows(9, 0, 1), 1.0, 0.2) == pytest.approx(18 / 19)
    assert calibration_score(rows(5, 0, 5), 1.0, 0.2) == pytest.approx(
        f1 - (np.log(2) - np.log(1.2)))


def test_config_rejects_bad_calibration_settings():
    with pytest.raises(ValueError, match="count_bias_weight"):
        MangoCountingConfig(count_bias_weight=-1)
    with pytest.raises(ValueError, match="calibration_passes"):
        MangoCountingConfig(calibration_passes=0)


def test_calibrate_picks_the_best_candidate_on_the_calibration_images(monkeypatch):
    images = image_set("calibration", 5, 2, imaging=MangoImagingParams(width=396, height=264))
    grid = {"min_area_px": (0.25, 0.5, 1.0, 2.0, 4.0)}
    monkeypatch.setitem(mc.CALIBRATION_GRID, "A", grid)
    config = MangoCountingConfig()

    def score(params):
        r = [mc._evaluate(im, count_method_a(im.rgb, im.scale, params), config)[0]
             for im in images]
        return calibration_score(r, config.count_bias_weight, config.count_tolerance)

    base = config.method_a
    cands = [replace(base, min_area_px=base.min_area_px * f) for f in grid["min_area_px"]]
    scores = [score(c) for c in cands]
    out = calibrate("A", images, {}, config)
    assert out.method_a in cands
    assert score(out.method_a) == max(scores)           # ties keep the earlier candidate


def test_method_c_is_trained_only_when_c_or_d_runs(monkeypatch):
    images = image_set("calibration", 5, 2, imaging=MangoImagingParams(width=396, height=264))
    calls = []
    monkeypatch.setattr("algorithms.segmentation.dense.image_features",
                        lambda *a, **k: calls.append(1))
    models = mc.train_models(images, MangoCountingConfig(methods=["A", "B"]), 1)
    assert "B" in models and "C" not in models and "method_c_params" not in models
    assert models["train_c_s"] == 0.0 and not calls
