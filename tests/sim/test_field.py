import math

import cv2
import numpy as np
import pytest

from algorithms.colour import delta_e76, lab_from_rgb
from sim.depth_noise import DepthNoiseParams, carmine_depth_noise, disparity_levels
from sim.errors import SceneError
from sim.field import (
    FIELD_LABELS,
    FieldCameraParams,
    FieldParams,
    build_field,
    handheld_pass,
    handheld_poses,
    row_pass,
    row_poses,
    view_reach_m,
)
from sim.orbit_scene import look_at
from sim.pineapple import (
    FRUIT_BASE_RGB,
    FRUIT_LEAF_DELTA_E,
    FRUIT_LEAF_DELTA_E_MAX,
    LEAF_BASE_RGB,
    leaf_mesh,
)

FRUIT, CROWN, PLANT, SOIL, OTHER = (FIELD_LABELS.index(n) for n in
                                    ("fruit", "crown", "plant", "soil", "other"))
SMALL = FieldCameraParams.robot(width=180, height=120)


@pytest.fixture(scope="module")
def mature():
    w = build_field(FieldParams(rows=3, plants_per_row=4), 7)
    yield w
    w.close()


@pytest.fixture(scope="module")
def mock():
    w = build_field(FieldParams.mock(), 3)
    yield w
    w.close()


# -- the scene ---------------------------------------------------------------------------------


def test_scene_compiles_without_warnings_named_and_modest(capfd):
    w = build_field(FieldParams(rows=2, plants_per_row=3), 1)
    out = capfd.readouterr()
    assert "WARNING" not in (out.out + out.err).upper()
    w.scene.step(5)
    assert w.scene.warnings() == {}
    m = w.scene.model
    assert all(m.geom(i).name for i in range(m.ngeom))
    assert w.scene.labels == FIELD_LABELS
    per_plant = np.bincount(w._geom_plant[w._geom_plant >= 0])
    assert per_plant.max() <= 150
    mature_leaves = [w.scene.model.geom(f"r{p.row}p{p.plant}_leaf0").id for p in w.plants]
    assert len(mature_leaves) == len(w.plants) == 6
    w.close()


def test_leaf_mesh_is_closed_and_outward():
    mesh = leaf_mesh([0, 0, 0.05], 0.3, math.radians(60), 2.0, 0.7, 0.05, twist_rad=0.5)
    v, f = mesh.vertices, mesh.faces
    # signed volume (divergence theorem) is positive for outward-facing triangles
    vol = np.sum(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))) / 6
    assert vol > 0
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)  # every edge shared by exactly two faces: watertight
    assert mesh.centreline[-1, 2] < mesh.centreline[4, 2]  # the tip arches down


def test_labels_fruit_present_for_mature_absent_for_young(mature):
    assert len(mature.fruits) > 0
    frames = list(row_pass(mature, 0, SMALL, 4, stride=40))
    counts = sum(np.bincount(f.labels.ravel(), minlength=len(FIELD_LABELS)) for f in frames)
    assert counts[FRUIT] > 0 and counts[PLANT] > 0 and counts[SOIL] > 0
    young = build_field(FieldParams(stage="young", rows=2, plants_per_row=3), 7)
    assert young.fruits == [] and all(p.stage == "young" for p in young.plants)
    frames = list(row_pass(young, 0, SMALL, 4, stride=30))
    counts = sum(np.bincount(f.labels.ravel(), minlength=len(FIELD_LABELS)) for f in frames)
    assert counts[FRUIT] == 0 and counts[CROWN] == 0 and counts[PLANT] > 0
    young.close()


def test_fruit_truth_reprojects_onto_fruit_pixels(mature):
    fi = 0
    row, plant, ell = mature.fruits[fi]
    assert 0.07 <= ell.semi_axes[0] <= 0.1 and np.all(ell.semi_axes[1:] < 0.06)
    assert ell.volume_m3 == pytest.approx(4 / 3 * math.pi * np.prod(ell.semi_axes))
    pid = next(p.index for p in mature.plants if p.fruit == fi)
    assert (mature.plants[pid].row, mature.plants[pid].plant) == (row, plant)
    best = None
    for az in np.linspace(0, 2 * math.pi, 6, endpoint=False):
        pose = look_at(ell.center + 0.45 * np.array([math.cos(az), math.sin(az), 0.5]),
                       ell.center)
        f = mature.render(pose, SMALL)
        sil = mature.fruit_silhouettes(pose, SMALL) == fi
        mine = (f.labels == FRUIT) & (f.plant_ids == pid)
        assert not np.any(mine & ~sil)          # fruit pixels lie inside the true silhouette
        if best is None or mine.sum() > best[1].sum():
            best = (f, mine, sil, pose)
    f, mine, sil, pose = best
    assert mine.sum() > 0.8 * sil.sum() > 200 and fi in f.visible_fruits
    uv = f.intrinsics.project(pose.inverse().apply(ell.center[None]))[0]
    for mask in (sil, mine):
        v, u = np.nonzero(mask)
        assert np.hypot(u.mean() - uv[0], v.mean() - uv[1]) < 3.0


# -- colour and texture ------------------------------------------------------------------------


def test_lab_matches_skimage_and_delta_e_bound():
    from skimage.color import rgb2lab

    rng = np.random.default_rng(0)
    c = rng.uniform(0, 1, (50, 3))
    np.testing.assert_allclose(lab_from_rgb(c), rgb2lab(c[None])[0], atol=0.01)
    assert delta_e76(FRUIT_BASE_RGB, LEAF_BASE_RGB) == pytest.approx(FRUIT_LEAF_DELTA_E)
    assert 5.0 < FRUIT_LEAF_DELTA_E <= FRUIT_LEAF_DELTA_E_MAX


def test_rendered_fruit_close_in_colour_but_more_textured(mature):
    cam = FieldCameraParams.robot(width=320, height=240)
    hp_fruit, hp_leaf, lab_f, lab_l = [], [], [], []
    for f in row_pass(mature, 0, cam, 4, stride=40):
        g = cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
        hp = g - cv2.GaussianBlur(g, (0, 0), 1.5)
        k = np.ones((5, 5), np.uint8)
        fr = cv2.erode((f.labels == FRUIT).astype(np.uint8), k) > 0
        lf = cv2.erode((f.labels == PLANT).astype(np.uint8), k) > 0
        hp_fruit.append(hp[fr])
        hp_leaf.append(hp[lf])
        lab = lab_from_rgb(f.rgb / 255.0)
        lab_f.append(lab[fr])
        lab_l.append(lab[lf])
    fruit, leaf = np.concatenate(hp_fruit), np.concatenate(hp_leaf)
    assert fruit.size > 300
    assert fruit.var() > 2.0 * leaf.var()
    de = np.linalg.norm(np.concatenate(lab_f).mean(0) - np.concatenate(lab_l).mean(0))
    assert de < 20.0


# -- depth noise -------------------------------------------------------------------------------


def _flat(z, shape=(120, 160), label=SOIL):
    return np.full(shape, z, np.float32), np.full(shape, label, np.int32)


def test_depth_noise_zero_outside_range_and_quantised():
    p = DepthNoiseParams()
    rng = np.random.default_rng(0)
    for z in (0.2, 0.34, 1.45, 3.0):
        d, lab = _flat(z)
        assert not np.any(carmine_depth_noise(d, lab, rng, p))
    d = np.linspace(0.2, 2.0, 160, dtype=np.float32)[None, :].repeat(120, 0)
    out = carmine_depth_noise(d, np.full(d.shape, SOIL, np.int32), rng, p)
    assert out.dtype == np.float32 and out.shape == d.shape
    ok = out > 0
    assert ok.mean() > 0.3
    assert out[ok].min() >= p.min_range_m - 1e-6 and out[ok].max() <= p.max_range_m + 1e-6
    lev = disparity_levels(out[ok], p)
    np.testing.assert_allclose(lev, np.round(lev), atol=1e-3)
    assert not np.any(out[:, d[0] < 0.3]) and not np.any(out[:, d[0] > 1.5])


def test_depth_noise_std_grows_with_depth_and_is_seeded():
    p = DepthNoiseParams()
    stds = []
    for z in (0.5, 0.9, 1.3):
        d, lab = _flat(z)
        out = carmine_depth_noise(d, lab, np.random.default_rng(1), p)
        v = out[out > 0]
        assert v.size > 0.9 * d.size
        stds.append(float(np.sqrt(np.mean((v - z) ** 2))))
    assert stds[0] < stds[1] < stds[2]
    assert 0.0005 < stds[0] < 0.003 and stds[2] < 0.008
    d, lab = _flat(0.8)
    a = carmine_depth_noise(d, lab, np.random.default_rng(5), p)
    b = carmine_depth_noise(d, lab, np.random.default_rng(5), p)
    assert np.array_equal(a, b)
    assert np.array_equal(d, np.full_like(d, 0.8))  # input untouched


def test_depth_noise_thin_structures_edges_and_shadow():
    p = DepthNoiseParams(lateral_sigma_px=0.0)
    rng = np.random.default_rng(2)
    d, soil = _flat(1.0)
    _, plant = _flat(1.0, label=PLANT)
    miss_soil = np.mean(carmine_depth_noise(d, soil, rng, p) == 0)
    miss_plant = np.mean(carmine_depth_noise(d, plant, rng, p) == 0)
    assert miss_plant > miss_soil + 0.08
    # a near box in front of a wall: the projector shadow falls on the wall left of the box
    d = np.full((120, 160), 1.2, np.float32)
    d[40:80, 80:120] = 0.6
    out = carmine_depth_noise(d, soil, rng, DepthNoiseParams(lateral_sigma_px=0.0,
                                                              edge_dropout=0.0))
    width = 0.25 * p.focal_px * p.baseline_m * (1 / 0.6 - 1 / 1.2)   # image is 160/640 wide
    assert np.all(out[45:75, 80 - int(width) + 1:79] == 0)
    assert np.all(out[45:75, 121:150] > 0) and np.all(out[45:75, 20:60] > 0)


# -- passes ------------------------------------------------------------------------------------


def test_same_seed_same_frames_different_seed_differs():
    params = FieldParams(rows=1, plants_per_row=2)
    cam = FieldCameraParams.robot(width=80, height=60)
    frames = []
    for seed in (4, 4, 5):
        w = build_field(params, np.random.SeedSequence(seed))
        frames.append(next(row_pass(w, 0, cam, 1, start_m=0.5)))
        w.close()
    a, b, c = frames
    for name in ("rgb", "labels", "depth_true_m", "plant_ids"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert np.array_equal(a.world_from_camera.matrix, b.world_from_camera.matrix)
    assert not np.array_equal(a.rgb, c.rgb)


def test_rows_are_disjoint_and_frames_well_formed(mature):
    seen = {}
    for r in range(mature.rows):
        ids = set()
        prev = None
        for f in row_pass(mature, r, SMALL, 5, stride=30):
            assert f.row == r and f.rgb.shape == (120, 180, 3) and f.rgb.dtype == np.uint8
            assert f.labels.dtype == np.int32 and f.depth_true_m.dtype == np.float32
            assert f.depth_m is None and f.t_s == pytest.approx(f.index / SMALL.fps)
            assert np.all(np.isfinite(f.depth_true_m))
            assert np.array_equal(f.plant_ids >= 0, np.isin(f.labels, [FRUIT, CROWN, PLANT]))
            if prev is not None:
                assert not np.shares_memory(prev.rgb, f.rgb)
                assert not np.shares_memory(prev.labels, f.labels)
            prev = f
            ids |= set(np.unique(f.plant_ids[f.plant_ids >= 0]).tolist())
        assert ids and {mature.plants[i].row for i in ids} == {r}
        seen[r] = ids
    assert not seen[0] & seen[1]


def test_row_pass_camera_geometry(mature):
    cam = FieldCameraParams.robot()
    poses = row_poses(mature, 1, cam, 3, stride=25)
    xa, xb, y = mature.row_line(1)
    for k, pose in enumerate(poses):
        down = -pose.rotation[2, 2]                 # optical axis (camera z) below horizontal
        assert math.degrees(math.asin(down)) == pytest.approx(cam.pitch_deg, abs=1.5)
        assert pose.translation[2] == pytest.approx(cam.mount_height_m, abs=0.02)
        assert pose.translation[1] < y
        assert pose.translation[0] == pytest.approx(xa - 0.4 + cam.speed_mps * k, abs=0.02)
    with pytest.raises(SceneError, match="at most"):
        row_poses(mature, 0, cam, 10_000)
    assert view_reach_m(cam) < mature.next_row_gap_m(0) - 0.05
    assert view_reach_m(FieldCameraParams.robot(width=640, height=480)) < 1.5
    shallow = FieldCameraParams.robot(pitch_deg=30.0)
    with pytest.raises(SceneError, match="share"):
        row_poses(mature, 0, shallow, 2)
    assert len(row_poses(mature, 0, shallow, 2, exclusive=False)) == 2
    assert len(row_poses(mature, mature.rows - 1, shallow, 2)) == 2  # no row beyond the last


def test_mock_field_and_handheld_rgbd(mock):
    assert len(mock.fruits) == 2
    (_, _, a), (_, _, b) = mock.fruits
    np.testing.assert_allclose(a.semi_axes, [0.089, 0.051, 0.051])   # Table 6.1, fruit A
    np.testing.assert_allclose(b.semi_axes, [0.078, 0.052, 0.052])   # fruit B
    assert np.linalg.norm(a.center[:2] - b.center[:2]) == pytest.approx(2.0, abs=0.1)
    xy = np.array([p.position_m[:2] for p in mock.plants])
    assert np.all(np.abs(xy[:, 0]) <= 2.0) and np.all(np.abs(xy[:, 1]) <= 1.0)
    cam = FieldCameraParams.carmine()
    assert cam.fovy_deg == pytest.approx(44.73, abs=0.01)
    poses = handheld_poses(mock, cam, 400, np.random.default_rng(0))
    centres = np.array([a.center, b.center])
    dist = np.array([np.min(np.linalg.norm(centres - p.translation, axis=1)) for p in poses])
    assert dist.min() > 0.45 and dist.max() < 1.25
    steps = np.linalg.norm(np.diff([p.translation for p in poses], axis=0), axis=1)
    assert steps.max() < 0.03                             # smooth at 30 fps
    small = FieldCameraParams.carmine(width=160, height=120)
    frames = list(handheld_pass(mock, small, 3, seed=1))
    again = list(handheld_pass(mock, small, 3, seed=1))
    assert all(f.row is None for f in frames)
    for f, g in zip(frames, again):
        assert np.array_equal(f.depth_m, g.depth_m) and np.array_equal(f.rgb, g.rgb)
        assert f.depth_m.dtype == np.float32
        ok = f.depth_m > 0
        assert ok.mean() > 0.2
        assert np.all((f.depth_m[ok] >= 0.35 - 1e-6) & (f.depth_m[ok] <= 1.4 + 1e-6))
        assert not np.any(ok & (f.depth_true_m > 1.5))
        assert f.as_rgbd().depth_m is f.depth_m
    assert 0 in frames[0].visible_fruits
    with pytest.raises(SceneError, match="mock"):
        handheld_poses(build_field(FieldParams(rows=1, plants_per_row=1), 0), cam, 2,
                       np.random.default_rng(0))
