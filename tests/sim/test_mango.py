"""The night mango canopy world (issue 7): ground truth, determinism, Table 5.1 set mirror."""

import numpy as np
import pytest

from algorithms.colour import delta_e76
from sim.errors import SceneError
from sim.mango import (
    MANGO_CLASSES,
    MANGO_SETS,
    MangoImagingParams,
    _build,
    _night,
    counted,
    image_set,
    render_tree_image,
    set_table,
)
from sim.mango_tree import (
    FRUIT_GROUP,
    FRUIT_RGB,
    WOOD_FRUIT_DELTA_E,
    WOOD_FRUIT_DELTA_E_MAX,
    WOOD_RGB,
)

#: 1/16 of the native 4752 x 3168 frame
SMALL = MangoImagingParams(width=297, height=198)
FRUIT = MANGO_CLASSES.index("fruit")


@pytest.fixture(scope="module")
def calibration():
    return image_set("calibration", 5, 2, imaging=SMALL)


@pytest.fixture(scope="module")
def set3():
    return {name: image_set(name, 5, 2, imaging=SMALL) for name in ("3", "3A", "3B")}


def test_same_seed_same_images_and_other_seed_differs(calibration):
    again = image_set("calibration", 5, 2, imaging=SMALL)
    for a, b in zip(calibration, again, strict=True):
        assert np.array_equal(a.rgb, b.rgb)
        assert np.array_equal(a.fruit_ids, b.fruit_ids)
        assert np.array_equal(a.classes, b.classes)
        assert a.fruits == b.fruits and a.true_count == b.true_count
    other = image_set("calibration", 6, 1, imaging=SMALL)[0]
    assert not np.array_equal(other.rgb, calibration[0].rgb)


def test_records_have_declared_shapes_and_scale(calibration):
    for img in calibration:
        assert img.rgb.shape == (198, 297, 3) and img.rgb.dtype == np.uint8
        assert img.fruit_ids.dtype == np.int32 and img.classes.dtype == np.uint8
        assert img.scale == pytest.approx(1 / 16)
        assert img.classes.max() < len(MANGO_CLASSES)
        assert img.lamps == 4 and img.camera_distance_m == 2.0
        assert not np.shares_memory(img.rgb, calibration[0].fruit_ids)


def test_fruit_id_image_matches_truth(calibration):
    for img in calibration:
        ids = np.bincount(img.fruit_ids.ravel())
        listed = {f.id for f in img.fruits}
        assert set(np.nonzero(ids)[0][1:]) <= listed       # every visible fruit has a record
        for f in img.fruits:
            n = int(ids[f.id]) if f.id < len(ids) else 0
            assert f.visible_px == n
            assert 0.0 <= f.visible_fraction <= 1.0
            assert f.full_px >= f.visible_px
            if n:
                ys, xs = np.nonzero(img.fruit_ids == f.id)
                assert f.centre_xy == pytest.approx((xs.mean(), ys.mean()))
            else:
                assert f.centre_xy is None and f.ellipse is None
            assert f.in_bunch == (f.bunch_id is not None)
        # fruit pixels of the id image are exactly the fruit class
        assert np.array_equal(img.fruit_ids > 0, img.classes == FRUIT)


def test_some_fruit_are_occluded_and_bunches_exist(calibration):
    fr = [f for img in calibration for f in img.fruits]
    assert any(0 < f.visible_fraction < 0.9 for f in fr)
    assert any(f.visible_fraction == 0 for f in fr)
    assert any(f.in_bunch for f in fr) and any(not f.in_bunch for f in fr)


def test_counted_rule_and_true_count(calibration):
    for img in calibration:
        assert img.true_count == sum(f.counted for f in img.fruits)
        for f in img.fruits:
            if f.counted:
                assert f.visible_fraction >= SMALL.min_visible_fraction
                assert f.visible_px >= SMALL.min_visible_px
            if f.visible_fraction < SMALL.min_visible_fraction:
                assert not f.counted
    assert SMALL.min_visible_px == pytest.approx(400 / 256)
    assert counted(100, 0.5, 80.0, SMALL)
    assert not counted(100, 0.2, 80.0, SMALL)
    assert not counted(100, 0.5, 10.0, SMALL)
    assert not counted(1, 0.5, 80.0, SMALL)
    assert sum(img.true_count for img in calibration) > 5


def test_analytic_full_size_matches_fruit_alone_render():
    """full_px (projected ellipse) agrees with a render of the fruit geoms alone."""
    from sim.render import Renderer, RenderOptions

    spec = MANGO_SETS["calibration"]
    img = render_tree_image(5, spec, 0, SMALL)
    imaging = MangoImagingParams(width=297, height=198)
    scene, fruits = _build(5, spec, 0, imaging, _night(5, 1, 1, imaging), -2.0)
    with Renderer(scene, 297, 198, RenderOptions(skybox=False)) as r:
        scene.place_camera_rig("rig", "cam", img.world_from_camera)
        _, _, geoms = r.render_depth_labels("cam", geomgroups=(FRUIT_GROUP,))
    gid = {scene.model.geom(f.geom).id: k + 1 for k, (_, f) in enumerate(fruits)}
    alone = np.zeros_like(geoms)
    for g, k in gid.items():
        alone[geoms == g] = k
    counts = np.bincount(alone.ravel(), minlength=len(fruits) + 1)
    checked = 0
    for f in img.fruits:
        if f.full_px >= 60 and f.visible_fraction > 0.97:   # unoccluded, so alone == visible
            assert counts[f.id] == pytest.approx(f.full_px, rel=0.12)
            checked += 1
    assert checked >= 1


def test_eight_lamps_brighter_than_four(set3):
    four = np.mean([img.rgb.mean() for img in set3["3"]])
    eight = np.mean([img.rgb.mean() for img in set3["3B"]])
    assert all(img.lamps == 8 for img in set3["3B"])
    assert eight > 1.15 * four


def test_farther_camera_gives_smaller_fruit(set3):
    def median_full(imgs):
        return np.median([f.full_px for img in imgs for f in img.fruits if f.visible_px])

    assert all(img.camera_distance_m == 4.0 for img in set3["3A"])
    assert median_full(set3["3A"]) < 0.6 * median_full(set3["3"])


def test_sets_share_trees_as_table_5_1_says():
    imaging = SMALL
    cal, one, two = MANGO_SETS["calibration"], MANGO_SETS["1"], MANGO_SETS["2"]
    _, fa = _build(5, cal, 0, imaging, _night(5, 1, cal.night, imaging), -2.0)
    _, fb = _build(5, one, 0, imaging, _night(5, 1, one.night, imaging), -2.0)
    _, fc = _build(5, two, 1000 * two.tree_block, imaging, _night(5, 1, 1, imaging), -2.0)
    ca = np.array([f.ellipsoid.center for _, f in fa])
    assert np.array_equal(ca, np.array([f.ellipsoid.center for _, f in fb]))
    assert len(fa) != len(fc) or not np.allclose(ca, [f.ellipsoid.center for _, f in fc])
    # set 1 is another night: other lamp aim and exposure
    assert not np.array_equal(_night(5, 1, 1, imaging).aim, _night(5, 1, 2, imaging).aim)
    assert set(MANGO_SETS) == {"calibration", "0", "1", "2", "3", "3A", "3B", "4", "4A"}
    assert {r["name"] for r in set_table()} == set(MANGO_SETS)
    assert MANGO_SETS["4"].trees.fruit_length_m[1] > cal.trees.fruit_length_m[1]
    assert MANGO_SETS["4"].trees.blush_probability > cal.trees.blush_probability


def test_trunk_colour_close_to_fruit_colour():
    # CIE76 Delta E*ab below 15: distinct side by side, close enough to fool a colour filter
    assert WOOD_FRUIT_DELTA_E == pytest.approx(delta_e76(WOOD_RGB, FRUIT_RGB))
    assert WOOD_FRUIT_DELTA_E < WOOD_FRUIT_DELTA_E_MAX == 15.0


def test_unknown_set_and_bad_params_raise():
    with pytest.raises(SceneError, match="available"):
        image_set("5", 0)
    with pytest.raises(SceneError, match="4 or 8"):
        MangoImagingParams(lamps=6)
    with pytest.raises(SceneError, match="3:2"):
        MangoImagingParams(width=640, height=480)
