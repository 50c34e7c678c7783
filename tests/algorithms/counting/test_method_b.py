"""Method B: KNN pixels, arcs and ellipses, the trunk index sigma, model files."""

import cv2
import numpy as np
import pytest

from algorithms.counting import scale_for
from algorithms.counting.evaluation import match_detections
from algorithms.counting.method_b import (
    MODEL_VERSION,
    MethodB,
    MethodBParams,
    fit_arcs_ellipse,
    model_distance,
    split_contour_into_arcs,
)
from algorithms.errors import ValidationError
from tests.algorithms.counting import FRUIT, TRUNK, layout, render, scene


def train(sc, params=None, trunk=True, seed=0):
    return MethodB(params).fit([sc.rgb], [sc.fruit_mask], [sc.trunk_mask if trunk else None],
                               scale_for(sc.rgb), np.random.default_rng(seed))


@pytest.fixture(scope="module")
def model():
    return train(scene(1))


@pytest.fixture(scope="module")
def test_scene():
    return scene(2)


def on_class(sc, result, cls):
    return sum(int(sc.classes[int(d.centre_xy[1]), int(d.centre_xy[0])]) == cls
               for d in result.detections)


def test_counts_another_image_within_tolerance(model, test_scene):
    sc = test_scene
    r = model.count(sc.rgb, scale_for(sc.rgb))
    n = len(sc.centres_xy)
    assert abs(r.count - n) <= 2
    m = match_detections(r.detections, sc.centres_xy, sc.fruit_ids, max_distance_px=10)
    assert m.tp >= n - 2 and m.fp <= 2
    assert on_class(sc, r, TRUNK) == 0
    for d in r.detections:
        assert 0 < d.score <= 1 and d.ellipse is not None
        assert d.area_px == pytest.approx(np.pi * d.ellipse[2] * d.ellipse[3])


def test_a_precomputed_fruit_fraction_gives_the_same_count(model, test_scene):
    sc, s = test_scene, scale_for(test_scene.rgb)
    direct = model.count(sc.rgb, s)
    reused = model.count(sc.rgb, s, fraction=model.fruit_fraction(sc.rgb, s))
    assert np.array_equal([d.centre_xy for d in reused.detections],
                          [d.centre_xy for d in direct.detections])
    assert np.array_equal(reused.mask, direct.mask)
    with pytest.raises(ValidationError, match="fraction: expected the image's shape"):
        model.count(sc.rgb, s, fraction=np.zeros((3, 4), np.float32))


def test_parameters_changed_after_fit_rebuild_the_knn_or_are_refused(test_scene):
    from dataclasses import replace

    sc, s = test_scene, scale_for(test_scene.rgb)
    m = train(scene(1))
    m.fruit_fraction(sc.rgb, s)                        # builds the k = 5 classifier
    m.params = replace(m.params, k_neighbours=1)
    fresh = train(scene(1), replace(m.params, k_neighbours=1))
    assert np.array_equal(m.fruit_fraction(sc.rgb, s), fresh.fruit_fraction(sc.rgb, s))
    m.params = replace(m.params, smoothness_window_px=m.params.smoothness_window_px + 6)
    with pytest.raises(ValidationError, match="smoothness_window_px: the model was trained"):
        m.fruit_fraction(sc.rgb, s)
    m.params = replace(fresh.params, colour_bins=fresh.params.colour_bins * 2)
    with pytest.raises(ValidationError, match="colour_bins: the model's histograms"):
        m.count(sc.rgb, s)


def test_training_is_deterministic_per_seed():
    sc = scene(1)
    a, b, c = train(sc, seed=3), train(sc, seed=3), train(sc, seed=4)
    assert np.array_equal(a.samples, b.samples) and np.array_equal(a.labels, b.labels)
    assert not np.array_equal(a.samples, c.samples)


def test_sigma_rejects_trunk_blobs_the_knn_calls_fruit():
    # a trunk whose colour is close to lit fruit: the KNN classifies much of it as fruit
    trunk_rgb = (175, 150, 70)
    tr, te = scene(1, trunk_rgb=trunk_rgb), scene(2, trunk_rgb=trunk_rgb)
    with_sigma, without = train(tr), train(tr, trunk=False)
    r, r0 = (m.count(te.rgb, scale_for(te.rgb)) for m in (with_sigma, without))
    assert on_class(te, r0, TRUNK) >= 5            # without sigma the trunk yields fruit
    assert on_class(te, r, TRUNK) == 0             # sigma rejects those blobs
    assert r.stages["trunk_rejected"][te.classes == TRUNK].mean() > 0.2
    assert on_class(te, r, FRUIT) >= len(te.centres_xy) - 2
    # sigma as defined: mean of P(I|fruit) - P(I|trunk)
    px = te.rgb[te.classes == TRUNK]
    assert with_sigma.trunk_index(px) < 0 < with_sigma.trunk_index(te.rgb[te.classes == FRUIT])


def ellipse_points(cx, cy, a, b, ang, n=400, t0=0.0, t1=2 * np.pi):
    t = np.linspace(t0, t1, n, endpoint=False)
    r = np.radians(ang)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.stack([cx + x * np.cos(r) - y * np.sin(r), cy + x * np.sin(r) + y * np.cos(r)], 1)


def test_fit_and_model_distance_of_an_exact_ellipse():
    pts = ellipse_points(200, 150, 39, 30, 25)
    ell = fit_arcs_ellipse(pts)
    assert ell == pytest.approx((200, 150, 39, 30, 25), abs=0.05)
    s = 0.5  # native radius sqrt(39 * 30) / 0.5 = 68.4 px
    sc = model_distance([pts], ell, s, MethodBParams())
    assert sc.visible_fraction == pytest.approx(1.0, abs=0.01)
    assert abs(sc.radial) < 1e-3 and abs(sc.angular) < 1e-2 and abs(sc.visible) < 0.02
    assert sc.aspect == pytest.approx((1.3 - 1.3) / 0.6, abs=1e-3)
    assert sc.radius == pytest.approx((np.sqrt(39 * 30) / s - 75) / 100, abs=1e-3)
    # half the contour: Pv = 0.5, dV = 0.5 / 0.8
    half = model_distance([pts[:200]], ell, s, MethodBParams())
    assert half.visible_fraction == pytest.approx(0.5, abs=0.01)
    assert half.visible == pytest.approx(0.5 / 0.8, abs=0.02)
    assert half.distance > sc.distance


def two_touching(width=1200):
    """Two touching ellipses, semi-axes 40 x 31 px (158 x 123 native px at this width)."""
    h = width * 2 // 3
    img = np.full((h, width, 3), 10, np.uint8)
    truth = [(560, 330, 40, 31, 10.0), (638, 340, 40, 31, -20.0)]
    mask = np.zeros((h, width), np.uint8)
    for cx, cy, a, b, ang in truth:
        cv2.ellipse(mask, (int(cx), int(cy)), (int(a), int(b)), ang, 0, 360, 1, -1)
    img[mask.astype(bool)] = (190, 180, 80)
    rng = np.random.default_rng(0)
    img = np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8)
    return img, mask.astype(bool), truth


def test_touching_ellipses_give_two_detections():
    img, mask, truth = two_touching()
    assert cv2.connectedComponents(mask.astype(np.uint8))[0] == 2  # one blob
    s = scale_for(img)
    m = MethodB().fit([img], [mask], [None], s, np.random.default_rng(0))
    r = m.count(img, s)
    assert r.count == 2
    got = sorted((d.centre_xy.tolist() for d in r.detections))
    for (gx, gy), (cx, cy, _a, _b, _) in zip(got, truth):
        assert np.hypot(gx - cx, gy - cy) < 4
    for d, (_, _, a, b, _) in zip(sorted(r.detections, key=lambda d: d.centre_xy[0]), truth):
        assert d.ellipse[2] == pytest.approx(a, rel=0.15)
        assert d.ellipse[3] == pytest.approx(b, rel=0.15)


def test_contour_splits_at_the_neck_of_touching_ellipses():
    _, mask, _ = two_touching()
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    arcs = split_contour_into_arcs(cs[0].reshape(-1, 2), mask.shape, 3.0, 10)
    assert len(arcs) == 2
    single = np.zeros_like(mask, np.uint8)
    cv2.ellipse(single, (100, 100), (40, 30), 0, 0, 360, 1, -1)
    cs, _ = cv2.findContours(single, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    assert len(split_contour_into_arcs(cs[0].reshape(-1, 2), mask.shape, 3.0, 10)) == 1


def test_scale_invariance(model):
    lay = layout(5)
    small, big = render(lay, 720), render(lay, 1440)
    a = model.count(small.rgb, scale_for(small.rgb)).count
    b = model.count(big.rgb, scale_for(big.rgb)).count
    assert abs(a - b) <= 2 and a >= len(small.centres_xy) - 3


def test_save_load_round_trip(model, test_scene, tmp_path):
    p = model.save(tmp_path / "b.npz")
    m2 = MethodB.load(p)
    assert m2.params == model.params and m2.training == model.training
    sc = test_scene
    a, b = model.count(sc.rgb, scale_for(sc.rgb)), m2.count(sc.rgb, scale_for(sc.rgb))
    assert [d.centre_xy.tolist() for d in a.detections] == \
        [d.centre_xy.tolist() for d in b.detections]


def test_load_rejects_wrong_files(model, tmp_path):
    missing = tmp_path / "none.npz"
    with pytest.raises(ValidationError, match="none.npz"):
        MethodB.load(missing)
    text = tmp_path / "text.npz"
    text.write_text("not a model")
    with pytest.raises(ValidationError, match="text.npz"):
        MethodB.load(text)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(ValidationError, match="other.npz"):
        MethodB.load(other)
    # a model file from a different version
    import json
    p = model.save(tmp_path / "v.npz")
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["header"]))
    header["version"] = MODEL_VERSION + 1
    arrays["header"] = np.array(json.dumps(header))
    np.savez(tmp_path / "v2.npz", **arrays)
    with pytest.raises(ValidationError, match="version"):
        MethodB.load(tmp_path / "v2.npz")


def test_bad_inputs_raise_naming_them(model):
    with pytest.raises(ValidationError, match="rgb"):
        model.count(np.zeros((20, 30, 3), np.float64), 0.1)
    with pytest.raises(ValidationError, match="rgb"):
        model.count(np.zeros((20, 30), np.uint8), 0.1)
    with pytest.raises(ValidationError, match="scale"):
        model.count(np.zeros((20, 30, 3), np.uint8), -1)
    img = np.zeros((20, 30, 3), np.uint8)
    with pytest.raises(ValidationError, match="fruit_masks"):
        MethodB().fit([img], [np.zeros((5, 5), bool)], [None], 0.1, np.random.default_rng(0))
    with pytest.raises(ValidationError, match="rng"):
        MethodB().fit([img], [np.zeros((20, 30), bool)], [None], 0.1, 0)
    with pytest.raises(ValidationError, match="images"):
        MethodB().fit([], [], [], 0.1, np.random.default_rng(0))
    with pytest.raises(ValidationError, match="model"):
        MethodB().count(img, 0.1)
    with pytest.raises(ValidationError, match="k_neighbours"):
        MethodBParams(k_neighbours=0)
    with pytest.raises(ValidationError, match="overlap_max"):
        MethodBParams(overlap_max=1.5)
