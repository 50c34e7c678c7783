"""Dense segmentation on small synthetic images: same colour, different texture."""

from dataclasses import asdict

import cv2
import numpy as np
import pytest
from scipy import ndimage

from algorithms.errors import ValidationError
from algorithms.segmentation.baselines import ColorBackprojection, SparseKeypoints
from algorithms.segmentation.dense import (
    DenseSegmenter,
    SegmentationParams,
    SvmParams,
    _params_from_dict,
    _training_rows,
    crf_labels,
    feature_size,
    image_features,
    neighbour_histograms,
    real_image_params,
    superpixel_features,
)
from algorithms.segmentation.metrics import score_frames
from algorithms.segmentation.superpixels import (
    SuperpixelParams,
    superpixel_graph,
    superpixels,
)

H, W = 96, 128
BASE = np.array([96, 128, 64], float)  # one green for leaves and fruit


def textured(seed, fruit_centres=((64, 48),)):
    """Leaves: long diagonal stripes; fruit: an ellipse of round 'eyes'. Same mean colour."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W].astype(float)
    phase = rng.uniform(0, 2 * np.pi)
    leaves = 30 * np.sin((xx + yy) * 2 * np.pi / 9 + phase)
    img = BASE[None, None, :] + leaves[..., None]
    mask = np.zeros((H, W), bool)
    for cx, cy in fruit_centres:
        cx, cy = cx + rng.uniform(-6, 6), cy + rng.uniform(-4, 4)
        m = ((xx - cx) / 22) ** 2 + ((yy - cy) / 16) ** 2 < 1
        eyes = 30 * np.cos(xx * 2 * np.pi / 6) * np.cos(yy * 2 * np.pi / 6)
        img[m] = BASE + eyes[m][:, None]
        mask |= m
    img += rng.normal(0, 3, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), mask


def small_params(**kw):
    return SegmentationParams(superpixels=SuperpixelParams(method="slic", slic_region_px=60),
                              words=20, dictionary_descriptors=20000,
                              svm=SvmParams(per_image=40, c_grid=(1.0, 10.0),
                                            gamma_grid=(1.0,)), **kw)


def test_superpixel_graph_adjacency_boundaries_and_hops():
    labels = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [2, 2, 3, 3]], np.int32)
    rgb = np.zeros((3, 4, 3), np.uint8)
    rgb[labels == 3] = 255
    g = superpixel_graph(labels, rgb)
    assert g.n == 4
    a = g.adjacency.toarray()
    assert a.tolist() == [[0, 1, 1, 0], [1, 0, 0, 1], [1, 0, 0, 1], [0, 1, 1, 0]]
    assert g.boundary_px[0, 1] == 2 and g.boundary_px[0, 2] == 2 and g.boundary_px[2, 3] == 1
    assert g.within_hops(0).toarray().sum() == 4
    assert g.within_hops(2).toarray().all()
    assert g.mean_lab[3, 0] == pytest.approx(100, abs=0.5) and g.size_px.tolist() == [4, 4, 2, 2]
    with pytest.raises(ValidationError, match="labels: expected shape"):
        superpixel_graph(labels[:2], rgb)


def test_quickshift_is_the_default_and_labels_are_dense():
    img, _ = textured(0)
    lab = superpixels(img)
    assert lab.min() == 0 and len(np.unique(lab)) == lab.max() + 1
    assert 20 < lab.max() < 2000
    with pytest.raises(ValidationError, match="method"):
        SuperpixelParams(method="watershed")
    with pytest.raises(ValidationError, match=r"rgb: expected an \(H, W, 3\) uint8"):
        superpixels(np.zeros((5, 5), np.uint8))


def test_features_recompute_descriptors_from_a_private_copy_of_the_image():
    from algorithms.segmentation.dsift import dense_sift

    img, _ = textured(0)
    p = small_params()
    f = image_features(img, p)
    want = dense_sift(img, p.sift).flat()
    img[:] = 0                                        # the caller's array may change
    np.testing.assert_array_equal(f.descriptors, want)
    assert len(f.owner) == len(want) and f.owner.max() < f.graph.n


def test_neighbour_histograms_are_l1_and_grow_with_hops():
    img, _ = textured(1)
    p = small_params()
    f = image_features(img, p)
    counts = np.random.default_rng(0).integers(0, 5, (f.graph.n, 20)).astype(float)
    h0, h2 = neighbour_histograms(counts, f.graph, 0), neighbour_histograms(counts, f.graph, 2)
    ok = counts.sum(1) > 0
    assert np.allclose(h0[ok].sum(1), 1) and np.allclose(h2.sum(1), 1)
    assert (h2 > 0).sum() > (h0 > 0).sum()  # denser with neighbours


def test_crf_smooths_an_isolated_superpixel_and_weight_zero_is_the_threshold():
    labels = np.repeat(np.arange(5, dtype=np.int32)[None, :], 4, axis=0).repeat(4, axis=1)
    g = superpixel_graph(labels, np.full((4, 20, 3), 100, np.uint8))
    prob = np.array([0.9, 0.9, 0.4, 0.9, 0.9])
    assert crf_labels(prob, g, 0.0).tolist() == [True, True, False, True, True]
    assert crf_labels(prob, g, 1.0).all()


def test_texture_decides_where_colour_fails(tmp_path):
    train = [textured(s) for s in range(6)]
    test = [textured(100 + s, ((40, 40), (90, 60))) for s in range(3)]
    seg = DenseSegmenter(small_params(neighbours=0)).fit(*zip(*train), seed=0)
    pred = [seg.predict(im).mask for im, _ in test]
    dense = score_frames(pred, [m for _, m in test])
    colour = ColorBackprojection().fit(*zip(*train))
    col = score_frames([colour.predict(im) for im, _ in test], [m for _, m in test])
    assert dense.pixel_accuracy > 0.88 and dense.hit_rate == 1.0, dense
    assert dense.iou > col.iou + 0.2, (dense, col)
    # the model file round-trips and is validated
    path = seg.save(tmp_path / "m.npz")
    again = DenseSegmenter.load(path)
    r1, r2 = seg.predict(test[0][0]), again.predict(test[0][0])
    assert np.array_equal(r1.mask, r2.mask) and np.allclose(r1.confidence, r2.confidence)
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(ValidationError, match="bad.npz: not a segmentation model"):
        DenseSegmenter.load(bad)
    with pytest.raises(ValidationError, match="no such model file"):
        DenseSegmenter.load(tmp_path / "none.npz")


def gapped(seed):
    """Two fruit with a dark, flat shadow between them (outside the truth), as on a belt."""
    img, mask = textured(seed, ((40, 48), (88, 48)))
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:H, 0:W]
    shadow = ~mask & (np.abs(xx - 64) < 14) & (np.abs(yy - 52) < 18)
    img[shadow] = np.clip(rng.normal(25, 3, (shadow.sum(), 3)), 0, 255).astype(np.uint8)
    return img, mask, shadow


def test_own_histogram_keeps_the_shadow_between_fruit_out():
    train = [gapped(s) for s in range(6)]
    test = [gapped(100 + s) for s in range(3)]
    shadow_as_fruit = {}
    for own in (False, True):
        seg = DenseSegmenter(small_params(own_histogram=own)).fit(
            [a for a, _, _ in train], [b for _, b, _ in train], seed=0)
        pred = [seg.predict(a).mask for a, _, _ in test]
        assert score_frames(pred, [b for _, b, _ in test]).hit_rate == 1.0
        shadow_as_fruit[own] = np.mean([(p & sh).sum() / sh.sum()
                                        for p, (_, _, sh) in zip(pred, test)])
    # the neighbourhood histogram alone sees the fruit around the shadow (0.73 of it fruit)
    assert shadow_as_fruit[True] < shadow_as_fruit[False] - 0.1, shadow_as_fruit


def test_additions_features_model_file_and_old_models(tmp_path):
    p = small_params(own_histogram=True, colour_words=6, colour_descriptors=3000,
                     neighbours=1)
    assert feature_size(p) == 2 * 20 + 6
    train = [textured(s) for s in range(4)]
    seg = DenseSegmenter(p).fit(*zip(*train), seed=0)
    assert seg.colours.shape == (6, 3) and seg.svm.support.shape[1] == 46
    f = image_features(train[0][0], p)
    x = superpixel_features(f, p, seg.centroids, seg.colours)
    # three L1 parts side by side, each a third of the whole
    np.testing.assert_allclose(x[:, :20].sum(1), 1 / 3)
    np.testing.assert_allclose(x[:, 40:].sum(1), 1 / 3)
    again = DenseSegmenter.load(seg.save(tmp_path / "m.npz"))
    np.testing.assert_array_equal(again.colours, seg.colours)
    r1, r2 = seg.predict(train[0][0]), again.predict(train[0][0])
    assert np.array_equal(r1.mask, r2.mask) and np.allclose(r1.confidence, r2.confidence)
    # a model written before the additions reads as the chapter's
    chapter = SegmentationParams()
    header = {k: v for k, v in asdict(chapter).items()
              if k not in ("own_histogram", "colour_words", "colour_descriptors")}
    del header["svm"]["near_fraction"], header["svm"]["near_hops"]
    assert _params_from_dict(header) == chapter
    real = real_image_params()
    assert real.own_histogram and real.colour_words == 32 and real.svm.near_fraction == 1.0
    assert (real.words, real.neighbours, real.superpixels) == (100, 2, chapter.superpixels)
    with pytest.raises(ValidationError, match="colour_words: expected 0"):
        SegmentationParams(colour_words=1)
    with pytest.raises(ValidationError, match="near_fraction"):
        SvmParams(near_fraction=1.5)


def test_near_negatives_come_from_around_the_fruit():
    img, m = textured(0)
    f = image_features(img, small_params())
    t = np.bincount(f.labels.ravel(), m.ravel(), minlength=f.graph.n) * 2 > \
        np.bincount(f.labels.ravel(), minlength=f.graph.n)
    near = (f.graph.within_hops(2).astype(float) @ t.astype(float)) > 0
    rows = _training_rows(t, f.graph, SvmParams(per_image=40, near_fraction=1.0),
                          np.random.default_rng(0))
    fruit = np.concatenate([i for i, want in rows if want])
    other = np.concatenate([i for i, want in rows if not want])
    assert t[fruit].all() and not t[other].any()
    assert near[other].all() and len(other) == min(20, int((near & ~t).sum()))
    # the chapter's draw: any non-fruit superpixel
    rows = _training_rows(t, f.graph, SvmParams(per_image=40), np.random.default_rng(0))
    assert len(np.concatenate([i for i, want in rows if not want])) == 20


def _closing(mask, size):
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, k).astype(bool)


def test_sparse_keypoint_baseline_runs_and_masks_are_closed():
    """Closed: each mask equals its own closing with the method's structuring element (closing
    is idempotent), so it has no hole at all here; and it finds the fruit."""
    train = [textured(s) for s in range(4)]
    sk = SparseKeypoints().fit(*zip(*train))
    size = sk.params.close_px
    for seed in (50, 51):
        im, m = textured(seed)
        pred = sk.predict(im)
        assert pred.shape == m.shape and pred.dtype == bool
        assert score_frames([pred], [m]).hit_rate == 1.0
        assert np.array_equal(_closing(pred, size), pred), seed
        holes = ndimage.binary_fill_holes(pred) & ~pred
        assert not holes.any(), seed
        # the check has teeth: a one-pixel hole inside the mask is not closed
        ys, xs = np.nonzero(ndimage.binary_erosion(pred, iterations=3))
        punched = pred.copy()
        punched[ys[len(ys) // 2], xs[len(xs) // 2]] = False
        assert not np.array_equal(_closing(punched, size), punched)


def test_scores_define_hits_misses_and_false_alarms():
    t = np.zeros((10, 10), bool)
    t[1:4, 1:4] = True
    t[6:9, 6:9] = True
    p = np.zeros_like(t)
    p[1:4, 1:4] = True
    p[0, 9] = True
    s = score_frames([p], [t], min_fruit_px=1)
    assert (s.fruits, s.hits) == (2, 1) and s.hit_rate == 0.5 and s.miss_rate == 0.5
    assert s.false_alarm_rate == pytest.approx(0.01)
    assert s.pixel_accuracy == pytest.approx(1 - 10 / 100)
    (miss,) = s.misses                        # the unpredicted square, inside the frame
    assert (miss.frame, miss.visible_px, miss.predicted_fraction, miss.at_edge) == \
        (0, 9, 0.0, False)
    # a fruit cut by the frame's edge, a third predicted: missed, and flagged as cut
    t2 = np.zeros((10, 10), bool)
    t2[3:6, 7:10] = True
    p2 = np.zeros_like(t2)
    p2[3, 7:10] = True
    s2 = score_frames([p, p2], [t, t2], min_fruit_px=1)
    assert [(m.frame, m.at_edge) for m in s2.misses] == [(0, False), (1, True)]
    assert s2.misses[1].predicted_fraction == pytest.approx(1 / 3)
    # counted apart: of 3 fruits one is cut by the edge (missed); 1 of 2 inside is hit
    assert (s2.fruits, s2.hits, s2.edge_fruits, s2.edge_hits) == (3, 1, 1, 0)
    assert s2.interior_hit_rate == 0.5
    p2[4, 7:10] = True                        # now two thirds predicted: a hit at the edge
    s3 = score_frames([p2], [t2], min_fruit_px=1)
    assert (s3.fruits, s3.hits, s3.edge_fruits, s3.edge_hits) == (1, 1, 1, 1)
    assert s3.interior_hit_rate != s3.interior_hit_rate  # no fruit inside the frame: NaN
    with pytest.raises(ValidationError, match="predicted"):
        score_frames([p], [])


def test_training_input_errors():
    img, m = textured(0)
    with pytest.raises(ValidationError, match=r"masks\[0\]"):
        DenseSegmenter(small_params()).fit([img], [m[:10]])
    with pytest.raises(ValidationError, match="not trained"):
        DenseSegmenter().predict(img)


def test_a_model_using_colour_words_without_them_is_refused(tmp_path):
    p = small_params(colour_words=6, colour_descriptors=3000)
    seg = DenseSegmenter(p).fit(*zip(*[textured(s) for s in range(3)]), seed=0)
    seg.colours = None
    with pytest.raises(ValidationError, match="colour dictionary is missing"):
        seg.predict(textured(5)[0])
    path = tmp_path / "m.npz"
    seg.colours = np.zeros((6, 3), np.float32)
    seg.save(path)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "colour_centroids"}
    np.savez(path, **arrays)
    with pytest.raises(ValidationError, match=r"m.npz: colour_centroids of shape None"):
        DenseSegmenter.load(path)
