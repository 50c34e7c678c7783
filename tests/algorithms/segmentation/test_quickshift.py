"""Numba quick-shift against scikit-image's: the same labels, exactly, on small images."""

import math

import numba
import numpy as np
import pytest
from skimage import data
from skimage.color import rgb2lab
from skimage.segmentation import quickshift as skimage_quickshift
from skimage.transform import resize
from skimage.util import img_as_float

from algorithms.colour import skimage_lab_from_rgb
from algorithms.errors import ValidationError
from algorithms.segmentation import quickshift as qs
from algorithms.segmentation.quickshift import quickshift, quickshift_features
from algorithms.segmentation.superpixels import SuperpixelParams, superpixels


def dense(labels):
    """Relabel to 0..K-1 in order of first label value (np.unique's inverse)."""
    return np.unique(labels.ravel(), return_inverse=True)[1].reshape(labels.shape)


def reference(rgb, ratio=0.5, kernel_size=2.0, max_dist=6.0, seed=0):
    return dense(skimage_quickshift(rgb, ratio=ratio, kernel_size=kernel_size,
                                    max_dist=max_dist, convert2lab=True, rng=seed))


def blobs(seed, h=60, w=80):
    """Random coloured discs on a coloured background, plus sensor noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.broadcast_to(rng.uniform(0, 255, 3), (h, w, 3)).copy()
    for _ in range(8):
        cy, cx, rad = rng.uniform(0, h), rng.uniform(0, w), rng.uniform(4, 15)
        img[(yy - cy) ** 2 + (xx - cx) ** 2 < rad ** 2] = rng.uniform(0, 255, 3)
    img += rng.normal(0, 6, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def astronaut():
    small = resize(data.astronaut(), (100, 100), anti_aliasing=True, preserve_range=True)
    return np.round(small).astype(np.uint8)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_skimage_on_random_blobs(seed):
    img = blobs(seed)
    labels = quickshift(img)
    assert labels.dtype == np.int32 and labels.shape == img.shape[:2]
    np.testing.assert_array_equal(labels, reference(img))


@pytest.mark.parametrize(("ratio", "kernel_size", "max_dist", "seed"),
                         [(0.5, 2.0, 6.0, 0), (1.0, 1.5, 10.0, 7), (0.3, 3.0, 4.0, 3),
                          (0.5, 1.0, 50.0, 1)])
def test_matches_skimage_on_astronaut(astronaut, ratio, kernel_size, max_dist, seed):
    labels = quickshift(astronaut, ratio=ratio, kernel_size=kernel_size, max_dist=max_dist,
                        seed=seed)
    np.testing.assert_array_equal(labels, reference(astronaut, ratio, kernel_size, max_dist,
                                                    seed))


@pytest.mark.parametrize("shape", [(2, 2), (2, 9), (13, 3), (7, 50)])
def test_matches_skimage_on_images_smaller_than_the_window(shape):
    img = blobs(4, *shape)
    np.testing.assert_array_equal(quickshift(img), reference(img))


def test_single_colour_ties_are_broken_as_skimage_does():
    img = np.full((30, 40, 3), (90, 140, 60), np.uint8)
    labels = quickshift(img)
    np.testing.assert_array_equal(labels, reference(img))
    assert labels.max() > 0  # the noise, not the colour, decides the modes


def test_superpixels_contract_and_skimage_equality():
    img = blobs(5)
    labels = superpixels(img, SuperpixelParams())
    assert labels.dtype == np.int32
    assert labels.min() == 0 and np.unique(labels).size == labels.max() + 1
    np.testing.assert_array_equal(labels, reference(img))


def test_lab_is_skimage_bit_for_bit():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    img[0, :, :] = np.arange(64)[:, None] * 4  # greys, including the dark linear segment
    img[1, :, :] = np.arange(192, 256)[:, None]
    np.testing.assert_array_equal(skimage_lab_from_rgb(img), rgb2lab(img_as_float(img)))


def test_chunks_and_threads_do_not_change_the_densities():
    img = blobs(6, 90, 50)
    f = np.ascontiguousarray((skimage_lab_from_rgb(img) * 0.5).transpose(2, 0, 1))
    noise = np.random.default_rng(0).normal(scale=qs.NOISE_SCALE, size=img.shape[:2])
    one = qs._densities(f, noise, -0.125, 6, 1)
    for n_chunks in (2, 3, 7, 90):
        np.testing.assert_array_equal(qs._densities(f, noise, -0.125, 6, n_chunks), one)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        single = quickshift(img)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(quickshift(img), single)


def test_rejects_bad_inputs():
    img = blobs(0, 8, 8)
    with pytest.raises(ValidationError, match=r"rgb: expected an \(H, W, 3\) uint8"):
        superpixels(img.astype(np.float32) / 255)
    with pytest.raises(ValidationError, match=r"rgb: expected an \(H, W, 3\) uint8"):
        quickshift(img[..., :2])
    with pytest.raises(ValidationError, match="kernel_size: expected a number >= 1"):
        quickshift(img, kernel_size=0.5)
    with pytest.raises(ValidationError, match="ratio: expected a positive number"):
        quickshift(img, ratio=0.0)
    with pytest.raises(ValidationError, match="max_dist: expected a positive number"):
        quickshift(img, max_dist=float("nan"))
    with pytest.raises(ValidationError, match=r"features: expected an \(H, W, C\) float64"):
        quickshift_features(img, kernel_size=2.0, max_dist=6.0)


def test_vectorised_exp_is_within_one_ulp_of_the_c_library():
    rng = np.random.default_rng(0)
    d2 = np.concatenate([[0.0, 1e-300, 1.0, 2.0], rng.uniform(0, 60, 20000),
                         rng.uniform(0, 5600, 2000), [5599.9, 5600.1, 1e6]])
    scale = -0.125
    n = d2.size
    e, t = np.empty(n), np.empty(n)
    qs._exp_scaled(d2, scale, n, e, e.view(np.int64), t, t.view(np.int64))
    want = np.array([math.exp(x) for x in d2 * scale])  # the C library's, as skimage's
    live = d2 * scale > qs._EXP_MIN
    ulps = np.abs(e[live].view(np.int64) - want[live].view(np.int64))
    assert ulps.max() <= 1
    assert e[0] == 1.0
    assert np.all(e[~live] == 0.0) and np.all(want[~live] < 1e-303)
    # only the first n entries are written
    e2 = np.full(n, -1.0)
    qs._exp_scaled(d2, scale, 10, e2, e2.view(np.int64), t, t.view(np.int64))
    assert np.all(e2[:10] == e[:10]) and np.all(e2[10:] == -1.0)
