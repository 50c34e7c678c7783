"""Image statistics for domain randomisation: each measures what it says on a known image."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from algorithms.image_stats import image_statistics, noise_sigma
from recordings.image_masks import jpeg_quality


def test_noise_sigma_recovers_added_gaussian_noise_on_a_smooth_image():
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:240, 0:320]
    smooth = 100 + 0.2 * xx + 0.1 * yy
    for sigma in (1.0, 4.0, 10.0):
        assert noise_sigma(smooth + sigma * rng.standard_normal(smooth.shape)) == \
            pytest.approx(sigma, rel=0.05)
    assert noise_sigma(smooth) < 0.05


def test_jpeg_quality_reads_the_encoders_quality(tmp_path):
    from PIL import Image

    rgb = np.random.default_rng(1).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    for q in (50, 75, 95):
        p = tmp_path / f"q{q}.jpg"
        Image.fromarray(rgb).save(p, quality=q)
        assert jpeg_quality(p) == pytest.approx(q, abs=1)
    png = tmp_path / "x.png"
    Image.fromarray(rgb).save(png)
    assert math.isnan(jpeg_quality(png))


def test_colour_and_exposure_of_a_two_colour_image():
    rgb = np.zeros((100, 100, 3), np.uint8)
    rgb[:] = (30, 90, 30)
    fruit = np.zeros((100, 100), bool)
    fruit[40:60, 40:60] = True
    rgb[fruit] = (220, 180, 40)
    s = image_statistics(rgb, fruit, 20.0)
    ycc = cv2.cvtColor(np.array([[[220, 180, 40]]], np.uint8), cv2.COLOR_RGB2YCrCb)[0, 0]
    assert s["fruit_y"] == pytest.approx(ycc[0]) and s["fruit_cb"] == pytest.approx(ycc[2])
    assert s["fruit_cr"] == pytest.approx(ycc[1])
    assert s["fruit_fraction"] == pytest.approx(0.04)
    assert s["clipped_fraction"] == 0 and s["fruit_px"] == 20.0
    assert s["fruit_b"] > 40  # yellow: strongly positive b*
