import json
import math
from dataclasses import asdict, replace

import cv2
import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.segmentation.dsift import (
    DenseSift,
    DenseSiftParams,
    DenseSiftWindow,
    _normalise_clamp,
    dense_sift,
    grid_centres,
)

H, W = 96, 128
# OpenCV smooths its base image to sigma 1.6 assuming the input already has 0.5
OPENCV_SIGMA = math.sqrt(1.6**2 - 0.5**2)


def textured(seed=0, h=H, w=W):
    """Seeded fine texture over a smooth pattern, uint8 gray."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w]
    smooth = 128 + 60 * np.sin(x / 9.0) * np.cos(y / 13.0)
    texture = cv2.GaussianBlur(rng.normal(0, 40, (h, w)), (0, 0), 1.5)
    return np.clip(smooth + texture, 0, 255).astype(np.uint8)


def opencv_descriptors(image, centres, bin_size=3):
    """cv2 SIFT at the given centres, upright, bin width 3 * size / 2 = bin_size; L2-normalised."""
    kps = [cv2.KeyPoint(float(x), float(y), 2.0 * bin_size / 3.0, 0.0) for x, y in centres]
    kept, desc = cv2.SIFT_create().compute(image, kps)
    assert len(kept) == len(kps)
    desc = desc.astype(np.float32)
    return desc / np.linalg.norm(desc, axis=1, keepdims=True)


def reference_descriptor(gray, cx, cy, p: DenseSiftParams):
    """One descriptor straight from the definition, in float64, for an unsmoothed image.

    Every pixel within reach of the 4x4 bins votes into bin (ky, kx, o) with weight
    magnitude x triangle(dx) x triangle(dy) x orientation triangle x window; pixels outside
    the image replicate the nearest border pixel's gradient.
    """
    b, sw = p.bin_size, p.window_size * p.bin_size
    gy, gx = np.gradient(gray.astype(np.float64))  # central, one-sided on the border
    gy_up = -gy
    mag = np.hypot(gx, gy_up)
    t = np.mod(np.arctan2(gy_up, gx), 2 * np.pi) / (2 * np.pi / 8)
    xs = np.arange(math.floor(cx - 3 * b), math.ceil(cx + 3 * b) + 1)
    ys = np.arange(math.floor(cy - 3 * b), math.ceil(cy + 3 * b) + 1)
    X, Y = np.meshgrid(xs, ys)
    Xc, Yc = np.clip(X, 0, gray.shape[1] - 1), np.clip(Y, 0, gray.shape[0] - 1)
    m, tt = mag[Yc, Xc], t[Yc, Xc]
    dx, dy = X - cx, Y - cy
    centres = (np.arange(4) - 1.5) * b

    def tri(d):
        return np.clip(1 - np.abs(d) / b, 0, None)

    def window_mean(c):  # mean of the window over the pixels a bin's triangle reaches
        d = xs - cx
        d = d[np.abs(d - c) < b]
        return np.exp(-0.5 * (d / sw) ** 2).mean()

    hist = np.zeros((4, 4, 8))
    for ky in range(4):
        for kx in range(4):
            if p.window is DenseSiftWindow.GAUSSIAN:
                g = np.exp(-0.5 * (dx**2 + dy**2) / sw**2)
            else:
                g = window_mean(centres[ky]) * window_mean(centres[kx])
            ws = m * tri(dx - centres[kx]) * tri(dy - centres[ky]) * g
            for o in range(8):
                dist = np.abs(np.mod(tt - o + 4, 8) - 4)
                hist[ky, kx, o] = (ws * np.clip(1 - dist, 0, None)).sum()
    v = hist.ravel()
    u = v / np.linalg.norm(v)
    c = np.minimum(u, p.clamp)
    return c / np.linalg.norm(c)


# ------------------------------------------------------------------------------------------
# agreement with OpenCV and with the definition
# ------------------------------------------------------------------------------------------


def test_matches_opencv_sift_on_the_same_centres():
    img = textured()
    for params, bar in [
        # measured: mean cosine 0.983 (GAUSSIAN) and 0.982 (FAST) with OpenCV's smoothing;
        # 0.945 with the defaults (FAST, sigma 0.866 instead of OpenCV's 1.52)
        (DenseSiftParams(window=DenseSiftWindow.GAUSSIAN, smoothing_sigma=OPENCV_SIGMA), 0.97),
        (DenseSiftParams(smoothing_sigma=OPENCV_SIGMA), 0.97),
        (DenseSiftParams(), 0.93),
    ]:
        d = dense_sift(img, params)
        # OpenCV rounds a keypoint to the pixel grid; ours sit on half pixels (5.5, 6.5, ...),
        # so OpenCV's descriptors are half a pixel off in x and y
        ref = opencv_descriptors(img, d.centres() + 0.5)
        cos = np.einsum("ij,ij->i", d.flat(), ref)
        assert cos.mean() >= bar, (params, cos.mean())
        # same layout, no permutation: VLFeat's reversed orientation order would be far off
        rev = d.descriptors.reshape(-1, 4, 4, 8)[..., (-np.arange(8)) % 8].reshape(-1, 128)
        assert np.einsum("ij,ij->i", rev, ref).mean() < 0.6


@pytest.mark.parametrize("window", list(DenseSiftWindow))
@pytest.mark.parametrize("bin_size", [2, 3, 4])
def test_matches_the_definition(window, bin_size):
    img = textured(seed=1, h=40, w=48).astype(np.float64) / 255.0
    p = DenseSiftParams(bin_size=bin_size, smoothing_sigma=0.0, window=window, step=3)
    d = dense_sift(img, p)
    hg, wg = d.descriptors.shape[:2]
    # corners (replicated border) and some interior points
    picks = [(0, 0), (0, wg - 1), (hg - 1, 0), (hg - 1, wg - 1), (hg // 2, wg // 3), (1, 2)]
    for i, j in picks:
        cx, cy = d.x0 + j * d.step, d.y0 + i * d.step
        want = reference_descriptor(img, cx, cy, p)
        got = d.descriptors[i, j]
        # cv2.cartToPolar is an approximate atan2 (OpenCV: about 0.3 degrees at worst)
        assert np.abs(got - want).max() < 5e-4, (i, j)  # measured <= 9.3e-5
        assert got @ want > 0.9999


def test_smoothing_is_the_same_as_smoothing_the_image_first_away_from_the_border():
    img = textured(seed=2).astype(np.float32)
    sigma = 1.2
    a = dense_sift(img, DenseSiftParams(smoothing_sigma=sigma)).descriptors
    pre = cv2.GaussianBlur(img, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
    b = dense_sift(pre, DenseSiftParams(smoothing_sigma=0.0)).descriptors
    m = 6  # descriptors whose taps are at least 3 sigma from the border
    np.testing.assert_allclose(a[m:-m, m:-m], b[m:-m, m:-m], atol=1e-4)


def test_default_smoothing_is_vlfeats_rule():
    assert DenseSiftParams().resolved_sigma == pytest.approx(math.sqrt(0.75))
    assert DenseSiftParams(bin_size=6).resolved_sigma == pytest.approx(math.sqrt(4 - 0.25))
    assert DenseSiftParams(bin_size=1).resolved_sigma == 0.0
    assert DenseSiftParams(smoothing_sigma=0.4).resolved_sigma == 0.4


# ------------------------------------------------------------------------------------------
# geometry
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("step", "bin_size", "shape"),
    [(1, 3, (85, 117)), (4, 3, (22, 30)), (1, 2, (89, 121)), (5, 4, (17, 23))],
)
def test_grid_shape_and_centres(step, bin_size, shape):
    d = dense_sift(textured(), DenseSiftParams(step=step, bin_size=bin_size))
    hg, wg = shape
    assert isinstance(d, DenseSift)
    assert d.descriptors.shape == (hg, wg, 128)
    assert d.descriptors.dtype == np.float32
    c0 = 2 * bin_size - 0.5
    assert (d.x0, d.y0, d.step) == (c0, c0, step)
    centres = d.centres()
    assert centres.shape == (hg * wg, 2) and centres.dtype == np.float32
    np.testing.assert_array_equal(centres[0], [c0, c0])
    np.testing.assert_array_equal(centres[1], [c0 + step, c0])
    np.testing.assert_array_equal(centres[wg], [c0, c0 + step])
    last = centres[-1]
    # the last 4b x 4b square of bins ends inside the image, one more step would not
    half = 2 * bin_size
    assert last[0] + half <= W - 0.5 < last[0] + step + half
    assert last[1] + half <= H - 0.5 < last[1] + step + half
    flat = d.flat()
    assert flat.shape == (hg * wg, 128) and np.shares_memory(flat, d.descriptors)
    np.testing.assert_array_equal(flat[wg + 2], d.descriptors[1, 2])
    # the geometry alone, without computing descriptors
    np.testing.assert_array_equal(grid_centres(H, W, DenseSiftParams(step=step,
                                                                  bin_size=bin_size)), centres)


def test_coarser_step_samples_the_step_one_grid():
    img = textured(seed=3)
    for window in DenseSiftWindow:
        fine = dense_sift(img, DenseSiftParams(window=window)).descriptors
        coarse = dense_sift(img, DenseSiftParams(window=window, step=4)).descriptors
        np.testing.assert_allclose(coarse, fine[::4, ::4], atol=1e-6)


def test_descriptors_follow_the_image_content():
    # a descriptor depends on its centre's neighbourhood only: crop the image and the same
    # centres give the same descriptors, away from the crop's border
    img = textured(seed=4)
    full = dense_sift(img)
    crop = dense_sift(img[5:, 9:])
    m = 6  # descriptor m's taps start at pixel m - 1, which smoothing (4 px) and the
    # gradient (1 px) tie to pixels from m - 6 on
    np.testing.assert_allclose(
        crop.descriptors[m:-m, m:-m], full.descriptors[5 + m : -m, 9 + m : -m], atol=1e-5
    )


# ------------------------------------------------------------------------------------------
# invariants
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("window", list(DenseSiftWindow))
def test_zero_gradient_gives_zero_descriptors(window):
    for img in (np.full((H, W), 77, np.uint8), np.full((H, W), 0.3), np.zeros((H, W, 3), np.uint8)):
        d = dense_sift(img, DenseSiftParams(window=window))
        assert not d.descriptors.any()


@pytest.mark.parametrize("window", list(DenseSiftWindow))
def test_unit_norm_and_non_negative(window):
    d = dense_sift(textured(seed=5), DenseSiftParams(window=window)).flat()
    assert np.isfinite(d).all() and (d >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-5)


def test_normalise_clamp_is_sifts_rule():
    # c = min(v / |v|, clamp), returned as c / |c|: the clamp bounds the components *before*
    # the second normalisation, after it a clamped component exceeds the clamp
    v = np.zeros((3, 128), np.float32)
    v[0, :2] = [3.0, 4.0]  # unit (0.6, 0.8) -> (0.2, 0.2) -> (0.7071, 0.7071)
    v[1, :50] = 1.0  # every component 1 / sqrt(50) = 0.141 < 0.2: untouched
    out = v.copy()
    _normalise_clamp(out, 0.2)
    np.testing.assert_allclose(out[0, :2], [math.sqrt(0.5)] * 2, rtol=1e-6)
    assert not out[0, 2:].any()
    np.testing.assert_allclose(out[1], v[1] / np.linalg.norm(v[1]), rtol=1e-6)
    assert not out[2].any()  # zero stays zero
    rng = np.random.default_rng(6)
    v = rng.exponential(size=(200, 128)).astype(np.float32) ** 4  # spiky, often clamped
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    c = np.minimum(u, 0.2)
    want = c / np.linalg.norm(c, axis=1, keepdims=True)
    _normalise_clamp(v, 0.2)
    np.testing.assert_allclose(v, want, atol=1e-6)


@pytest.mark.parametrize(
    ("left", "right", "transpose", "orientation"),
    [
        (50, 200, False, 0),  # brighter to the right: gradient +x
        (200, 50, False, 4),  # brighter to the left: -x
        (50, 200, True, 6),  # brighter downwards: -y in the y-up convention
        (200, 50, True, 2),  # brighter upwards
    ],
)
def test_an_edge_fills_the_orientation_bin_of_its_gradient(left, right, transpose, orientation):
    img = np.full((48, 48), left, np.uint8)
    img[:, 24:] = right
    if transpose:
        img = np.ascontiguousarray(img.T)
    d = dense_sift(img)
    # descriptor centred on the edge (between columns 23 and 24, or rows)
    i = j = int(23.5 - d.x0)
    assert d.x0 + j == 23.5
    energy = d.descriptors[i, j].reshape(4, 4, 8) ** 2
    per_orientation = energy.sum(axis=(0, 1))
    assert per_orientation[orientation] > 0.99 * per_orientation.sum()
    # and the energy sits in the two middle columns (rows) of bins, symmetric about the edge
    per_col = energy.sum(axis=(0, 2)) if not transpose else energy.sum(axis=(1, 2))
    assert per_col[1] == pytest.approx(per_col[2], rel=1e-4)
    assert per_col[1] > 10 * per_col[0]


def test_rgb_is_converted_to_gray_and_inputs_are_not_modified():
    rng = np.random.default_rng(7)
    rgb = np.stack([textured(seed=s) for s in (8, 9, 10)], axis=-1)
    keep = rgb.copy()
    gray = cv2.cvtColor(rgb.astype(np.float32), cv2.COLOR_RGB2GRAY)
    a = dense_sift(rgb).descriptors
    np.testing.assert_array_equal(rgb, keep)
    np.testing.assert_allclose(a, dense_sift(gray).descriptors, atol=1e-6)
    f = rng.random((H, W)).astype(np.float32)
    fk = f.copy()
    dense_sift(f)
    np.testing.assert_array_equal(f, fk)


def test_intensity_scale_does_not_matter():
    img = textured(seed=11)
    a = dense_sift(img).descriptors
    b = dense_sift(img.astype(np.float64) / 255.0).descriptors
    np.testing.assert_allclose(a, b, atol=1e-5)


# ------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros(50), r"shape \(H, W\) or \(H, W, 3\)"),
        (np.zeros((20, 20, 3, 1)), r"shape \(H, W\) or \(H, W, 3\)"),
        (np.zeros((20, 20, 4), np.uint8), r"shape \(H, W\) or \(H, W, 3\)"),
        (np.zeros((20, 20, 3), np.float32), "uint8 RGB"),
        (np.zeros((0, 0)), "non-empty"),
        (np.zeros((11, 40)), "at least 12x12"),
        (np.zeros((20, 20), bool), "integer or floating dtype"),
        (np.full((20, 20), np.nan), "finite"),
        (np.array([[0.0, np.inf] * 10] * 20), "finite"),
        ([[0] * 20] * 20, "numpy array"),
    ],
)
def test_bad_images_raise(image, match):
    with pytest.raises(ValidationError, match=match):
        dense_sift(image)


def test_params_round_trip_through_json():
    p = DenseSiftParams(window=DenseSiftWindow.GAUSSIAN, step=2)
    back = DenseSiftParams(**json.loads(json.dumps(asdict(p))))
    assert back == p and back.window is DenseSiftWindow.GAUSSIAN


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("bin_size", 0),
        ("bin_size", -3),
        ("bin_size", 2.5),
        ("bin_size", True),
        ("step", 0),
        ("step", 1.0),
        ("smoothing_sigma", -1.0),
        ("smoothing_sigma", float("nan")),
        ("clamp", 0.0),
        ("clamp", float("inf")),
        ("window", "exact"),
        ("window", 1),
        ("window_size", 0.0),
    ],
)
def test_bad_params_raise_naming_the_field(field, value):
    with pytest.raises(ValidationError, match=field):
        replace(DenseSiftParams(), **{field: value})
