"""Domain randomisation: each step brings its statistic to the value drawn."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.image_stats import image_statistics
from sim.errors import SceneError
from sim.fruit_domain import ImageDomainRanges, randomise_image
from tests.algorithms.counting import FRUIT, scene


@pytest.fixture(scope="module")
def canopy():
    sc = scene(2)
    fruit = sc.classes == FRUIT
    return sc.rgb, fruit, float(np.median(2 * sc.axes[:, 0]))


def test_each_statistic_reaches_the_drawn_value(canopy):
    rgb, fruit, size = canopy
    before = image_statistics(rgb, fruit, size)
    target = dict(luma_p50=before["luma_p50"] * 1.8, background_cb=124.0, background_cr=131.0,
                  fruit_cb=118.0, fruit_cr=140.0, sharpness=before["sharpness"] * 0.3,
                  noise_sigma=before["noise_sigma"] + 3.0)
    ranges = ImageDomainRanges(**{k: (v, v) for k, v in target.items() if k != "noise_sigma"})
    out, drawn = randomise_image(rgb, fruit, size, ranges, np.random.default_rng(0))
    assert out.dtype == np.uint8 and out.shape == rgb.shape
    after = image_statistics(out, fruit, size)
    assert drawn["luma_p50"] == target["luma_p50"] and drawn["blur_sigma_px"] > 0
    assert after["luma_p50"] == pytest.approx(target["luma_p50"], abs=1)
    for k in ("background_cb", "background_cr", "fruit_cb", "fruit_cr"):
        assert after[k] == pytest.approx(target[k], abs=2.0), k
    assert after["sharpness"] == pytest.approx(target["sharpness"], rel=0.1)
    # noise last (it raises the sharpness again, and lifts a dark median where it clips at 0)
    noisy, _ = randomise_image(rgb, fruit, size, ImageDomainRanges(
        noise_sigma=(target["noise_sigma"],) * 2), np.random.default_rng(0))
    assert image_statistics(noisy, fruit, size)["noise_sigma"] == pytest.approx(
        target["noise_sigma"], rel=0.15)


def test_no_ranges_leave_the_image_as_it_was_and_jpeg_is_lossy(canopy):
    rgb, fruit, size = canopy
    same, drawn = randomise_image(rgb, fruit, size, ImageDomainRanges(),
                                  np.random.default_rng(0))
    assert np.array_equal(same, rgb) and drawn["luma_p50"] is None
    jpg, _ = randomise_image(rgb, fruit, size, ImageDomainRanges(jpeg_quality=(30, 30)),
                             np.random.default_rng(0))
    assert 0 < np.abs(jpg.astype(int) - rgb).mean() < 10


def test_from_statistics_takes_the_5_to_95_percentiles_and_bad_ranges_are_refused():
    r = ImageDomainRanges.from_statistics({
        "noise_sigma": {"median": 1.0, "p05": 0.5, "p95": 2.0, "n": 9},
        "jpeg_quality": {"median": float("nan"), "p05": float("nan"), "p95": float("nan"),
                         "n": 0}})
    assert r.noise_sigma == (0.5, 2.0) and r.jpeg_quality is None and r.luma_p50 is None
    with pytest.raises(SceneError, match="lo <= hi"):
        ImageDomainRanges(noise_sigma=(2.0, 1.0))
    with pytest.raises(SceneError, match="1-100"):
        ImageDomainRanges(jpeg_quality=(50, 120))
