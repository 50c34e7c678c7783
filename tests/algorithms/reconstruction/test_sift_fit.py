"""Tests of the SIFT-differences ellipsoid fit (dissertation 6.2.4).

The scene is rendered here with numpy alone: a textured ellipsoid (pineapple-sized, semi-axes
89 x 51 x 51 mm, about 0.7 m in front of camera A) over a textured background plane, seen by two
cameras 8 cm apart (camera B verges on the fruit), by per-pixel ray casting with 2x2
supersampling. The fruit's texture is a field of random blobs on the ellipsoid's unit sphere (its
"eyes"), so it moves with the surface; Lambertian shading under a fixed light is view-independent.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.reconstruction.sift_fit import (
    METHOD,
    PenaltyForm,
    SiftFit,
    SiftFitParams,
    _DescriptorSpline,
    fit_sift_differences,
)
from algorithms.results import FitFailure
from algorithms.segmentation.dsift import DenseSiftParams, dense_sift
from algorithms.types import CameraIntrinsics, Ellipsoid, Pose

WIDTH, HEIGHT = 640, 480
BASELINE_M = 0.08
PLANE_Z_M = 0.95


def _rotation(rotvec) -> np.ndarray:
    w = np.asarray(rotvec, dtype=float)
    angle = float(np.linalg.norm(w))
    if angle == 0:
        return np.eye(3)
    k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / angle
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _look_at(eye, target) -> Pose:
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return Pose(np.stack([x, np.cross(z, x), z], axis=1), np.asarray(eye, float))


def _ray_ellipsoid(origin, dirs, e: Ellipsoid) -> np.ndarray:
    """Distance along each ray to the ellipsoid's near surface, inf where the ray misses."""
    o = (e.rotation.T @ (origin - e.center)) / e.semi_axes
    d = (dirs @ e.rotation) / e.semi_axes
    a, b, c = np.einsum("ij,ij->i", d, d), d @ o, o @ o - 1
    disc = b * b - a * c
    t = (-b - np.sqrt(np.maximum(disc, 0))) / a
    return np.where((disc >= 0) & (t > 0), t, np.inf)


class _Scene:
    def __init__(self, seed: int = 7, fovy_deg: float = 60.0) -> None:
        rng = np.random.default_rng(seed)
        self.intrinsics = CameraIntrinsics.from_fovy(WIDTH, HEIGHT, math.radians(fovy_deg))
        self.truth = Ellipsoid(np.array([0.01, -0.005, 0.7]), np.array([0.089, 0.051, 0.051]),
                               _rotation([0, 0, 0.35]) @ _rotation([0, 0.45, 0]))
        centres = rng.normal(size=(900, 3))
        self._blob_centres = centres / np.linalg.norm(centres, axis=1, keepdims=True)
        self._blob_amplitudes = rng.uniform(-1, 1, 900)
        self._background = rng.uniform(0, 1, (400, 400))
        light = np.array([-0.3, -0.5, -1.0])
        self._light = light / np.linalg.norm(light)
        self.pose_a = Pose.identity()
        self.pose_b = _look_at(np.array([BASELINE_M, 0.0, 0.0]), self.truth.center)
        self.image_a, self.mask_a, self.depth_a = self._render(self.pose_a, noise_seed=1)
        self.image_b, _, _ = self._render(self.pose_b, noise_seed=2)
        self.cloud_mean_depth_m = float(self.depth_a[self.mask_a].mean())

    def _shade(self, origin, dirs) -> tuple[np.ndarray, np.ndarray]:
        e = self.truth
        t_fruit = _ray_ellipsoid(origin, dirs, e)
        t_plane = (PLANE_Z_M - origin[2]) / dirs[:, 2]
        p = origin + t_plane[:, None] * dirs
        # background: bilinear value noise on a 6 mm grid, wrapped
        gx, gy = (p[:, 0] + 0.6) / 0.006, (p[:, 1] + 0.6) / 0.006
        x0, y0 = np.floor(gx).astype(int), np.floor(gy).astype(int)
        fx, fy = gx - x0, gy - y0
        n = self._background.shape[0]
        g = self._background

        def at(dy, dx):
            return g[(y0 + dy) % n, (x0 + dx) % n]

        value = 0.25 + 0.5 * ((1 - fy) * ((1 - fx) * at(0, 0) + fx * at(0, 1))
                              + fy * ((1 - fx) * at(1, 0) + fx * at(1, 1)))
        hit = np.isfinite(t_fruit)
        q = origin + t_fruit[hit, None] * dirs[hit]
        y = ((q - e.center) @ e.rotation) / e.semi_axes
        unit = y / np.linalg.norm(y, axis=1, keepdims=True)
        # blobs exp(-|u - c|^2 / (2 s^2)) with |u - c|^2 = 2 - 2 u.c, s = 0.07 on the unit sphere
        blobs = np.exp((unit @ self._blob_centres.T - 1.0) / 0.07**2) @ self._blob_amplitudes
        normal = (y / e.semi_axes) @ e.rotation.T
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        shade = 0.55 + 0.45 * np.clip(-(normal @ self._light), 0, 1)
        value[hit] = (0.5 + 0.45 * np.tanh(2.0 * blobs)) * shade
        return value, t_fruit

    def _render(self, pose: Pose, noise_seed: int):
        v, u = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
        acc = np.zeros(HEIGHT * WIDTH)
        for oy in (-0.25, 0.25):
            for ox in (-0.25, 0.25):
                uv = np.stack([(u + ox).ravel(), (v + oy).ravel()], axis=1)
                rays = self.intrinsics.backproject(uv, np.ones(len(uv))) @ pose.rotation.T
                acc += self._shade(pose.translation, rays)[0]
        uv = np.stack([u.ravel(), v.ravel()], axis=1)
        rays = self.intrinsics.backproject(uv, np.ones(len(uv))) @ pose.rotation.T
        t = _ray_ellipsoid(pose.translation, rays, self.truth)  # rays have z = 1: t is depth
        noise = np.random.default_rng(noise_seed).normal(0, 1.0, HEIGHT * WIDTH)
        image = np.clip(acc / 4 * 255 + noise, 0, 255).astype(np.uint8).reshape(HEIGHT, WIDTH)
        mask = np.isfinite(t).reshape(HEIGHT, WIDTH)
        return image, mask, np.where(np.isfinite(t), t, 0.0).reshape(HEIGHT, WIDTH)

    def fit(self, initial: Ellipsoid, params: SiftFitParams | None = None, *,
            mask=None, cloud_depth="scene"):
        params = SiftFitParams() if params is None else params
        depth = self.cloud_mean_depth_m if cloud_depth == "scene" else cloud_depth
        return fit_sift_differences(self.image_a, self.mask_a if mask is None else mask,
                                    self.pose_a, self.image_b, self.pose_b, self.intrinsics,
                                    initial, depth, params)


@pytest.fixture(scope="module")
def scene() -> _Scene:
    return _Scene()


def _perturbed(truth: Ellipsoid, offset_dir, axis_factors, rotvec=(0.0, 0.0, 0.0)) -> Ellipsoid:
    offset = np.asarray(offset_dir, float)
    offset *= 0.01 / np.linalg.norm(offset)  # 1 cm
    return Ellipsoid(truth.center + offset, truth.semi_axes * np.asarray(axis_factors),
                     truth.rotation @ _rotation(rotvec))


EVALUATE = SiftFitParams(max_iterations=0)


# --------------------------------------------------------------------------------------------
# the fit on the synthetic two-view scene
# --------------------------------------------------------------------------------------------


def test_scene_is_what_the_tests_assume(scene):
    assert 4000 < scene.mask_a.sum() < 5500
    assert abs(scene.cloud_mean_depth_m - 0.66) < 0.01
    at_truth = scene.fit(scene.truth, EVALUATE)
    assert at_truth.n_missed == 0 and at_truth.n_outside == 0
    # matched descriptors: mean squared distance well below that of unrelated ones (~1)
    assert at_truth.cost / at_truth.n_points < 0.12


@pytest.mark.parametrize(
    ("offset_dir", "axis_factors"),
    [
        ((-0.7, 0.2, 0.7), (0.85, 1.15, 1.15)),  # major too short, minors too fat (+12 %)
        ((0.3, 0.8, -0.5), (0.85, 0.85, 0.85)),  # too small everywhere (volume -39 %)
        ((0.5, 0.5, 0.7), (0.85, 1.15, 0.85)),   # mixed (volume -17 %)
    ],
)
def test_fit_lowers_cost_and_moves_toward_truth(scene, offset_dir, axis_factors):
    # centre 1 cm off, axes 15 % off, axes turned by about 4 degrees
    initial = _perturbed(scene.truth, offset_dir, axis_factors, (0.03, -0.04, 0.05))
    fit = scene.fit(initial)
    assert isinstance(fit, SiftFit) and fit
    truth_volume = scene.truth.volume_m3
    initial_error = abs(initial.volume_m3 / truth_volume - 1)
    error = abs(fit.ellipsoid.volume_m3 / truth_volume - 1)
    assert fit.cost < 0.5 * fit.initial_cost
    assert error < 0.10 and error < initial_error  # measured: +2.3 %, -3.3 %, +2.8 %
    # measured: 3.3, 5.7, 1.1 mm, from 10 mm
    assert np.linalg.norm(fit.ellipsoid.center - scene.truth.center) < 0.008
    # the silhouette is covered: (almost) every fruit ray meets the fitted ellipsoid
    assert fit.n_missed <= 0.02 * fit.n_points
    assert fit.iterations >= 1 and fit.converged


def test_fit_cannot_see_an_ellipsoid_that_overhangs_the_mask(scene):
    # Eq. 6.23 charges rays of the mask that miss Q, but nothing for Q reaching past the mask:
    # a too-large ellipsoid pushed back keeps a front cap that matches about as well as the
    # truth's, so the fit lowers chi to the truth's level while the volume stays too large.
    initial = _perturbed(scene.truth, (0.6, -0.6, 0.5), (1.15, 1.15, 1.15))  # volume +52 %
    fit = scene.fit(initial)
    at_truth = scene.fit(scene.truth, dataclasses.replace(EVALUATE, max_points=3000))
    assert at_truth.n_points == fit.n_points
    assert fit.cost < 1.01 * at_truth.cost
    error = fit.ellipsoid.volume_m3 / scene.truth.volume_m3 - 1
    assert 0.0 < error < 0.4  # from +52 %; measured: +18 %, chi 243.3 against the truth's 245.9


def test_fit_from_truth_stays_near_truth(scene):
    fit = scene.fit(scene.truth)
    assert fit.cost <= fit.initial_cost
    assert abs(fit.ellipsoid.volume_m3 / scene.truth.volume_m3 - 1) < 0.05
    assert np.linalg.norm(fit.ellipsoid.center - scene.truth.center) < 0.003


def test_fit_is_deterministic(scene):
    initial = _perturbed(scene.truth, (1, -1, 1), (1.1, 0.9, 1.1))
    params = SiftFitParams(max_iterations=3, max_points=800)
    a, b = scene.fit(initial, params), scene.fit(initial, params)
    assert np.array_equal(a.ellipsoid.center, b.ellipsoid.center)
    assert np.array_equal(a.ellipsoid.semi_axes, b.ellipsoid.semi_axes)
    assert np.array_equal(a.ellipsoid.rotation, b.ellipsoid.rotation)
    assert a.cost == b.cost and a.iterations == b.iterations == 3
    assert not a.converged  # stopped by max_iterations
    assert a.cost < a.initial_cost


def test_rgb_and_gray_key_frames_agree(scene):
    s = scene
    rgb_a, rgb_b = (np.repeat(im[:, :, None], 3, axis=2) for im in (s.image_a, s.image_b))
    params = dataclasses.replace(EVALUATE, max_points=500)
    gray = s.fit(s.truth, params)
    rgb = fit_sift_differences(rgb_a, s.mask_a, s.pose_a, rgb_b, s.pose_b, s.intrinsics,
                               s.truth, s.cloud_mean_depth_m, params)
    assert rgb.cost == pytest.approx(gray.cost, rel=1e-4)


# --------------------------------------------------------------------------------------------
# the terms of Eq. 6.23
# --------------------------------------------------------------------------------------------


def test_too_small_initial_ellipsoid_is_charged_rho_per_miss(scene):
    small = Ellipsoid(scene.truth.center, scene.truth.semi_axes * 0.8, scene.truth.rotation)
    base = scene.fit(small, EVALUATE)
    assert base.n_missed > 0.2 * base.n_points  # the rim of the mask misses
    doubled = scene.fit(small, dataclasses.replace(EVALUATE, miss_penalty=4.0))
    # chi grows by exactly the extra rho of every ray without an x'_i
    extra = (doubled.cost - base.cost) / 2.0
    assert extra == pytest.approx(base.n_missed + base.n_outside, rel=1e-9)
    assert base.cost == base.initial_cost and base.iterations == 0 and not base.converged
    # and the fit grows the ellipsoid to cover the mask
    fit = scene.fit(small, SiftFitParams(max_points=1500))
    assert fit.n_missed < 0.1 * base.n_missed  # measured: 1062 of 2890 miss; none after
    assert fit.ellipsoid.volume_m3 > 1.4 * small.volume_m3  # measured: x 1.61 (truth x 1.95)


def test_ratio_penalty(scene):
    t = scene.truth
    long = Ellipsoid(t.center, [0.1275, 0.051, 0.051], t.rotation)  # ratio 2.5
    fit = scene.fit(long, EVALUATE)
    assert fit.ratio_penalty == pytest.approx(5.0)
    assert scene.fit(t, EVALUATE).ratio_penalty == 0.0  # ratio 1.75
    sphere = Ellipsoid(t.center, [0.06, 0.06, 0.06], t.rotation)  # r = 1: inside [1, 2]
    assert scene.fit(sphere, EVALUATE).ratio_penalty == 0.0
    no_sigma = scene.fit(long, dataclasses.replace(EVALUATE, ratio_penalty=0.0))
    assert fit.cost - no_sigma.cost == pytest.approx(5.0)
    hinge = dataclasses.replace(EVALUATE, penalty_form=PenaltyForm.HINGE)
    assert scene.fit(long, hinge).ratio_penalty == pytest.approx(5.0)  # far past the ramp
    near = Ellipsoid(t.center, [0.1025, 0.051, 0.051], t.rotation)  # r = 2.0098: on the ramp
    excess = 0.1025 / 0.051 / 2.0 - 1.0  # 0.0049, relative to r_max; the ramp ends at 0.01
    assert scene.fit(near, hinge).ratio_penalty == pytest.approx(5.0 * (excess / 0.01) ** 2)
    assert scene.fit(near, EVALUATE).ratio_penalty == pytest.approx(5.0)


def test_depth_penalty(scene):
    t = scene.truth
    deeper = Ellipsoid(t.center + [0, 0, 0.02], t.semi_axes, t.rotation)  # ~3 % deeper
    fit = scene.fit(deeper, EVALUATE)
    assert fit.depth_penalty == pytest.approx(5.0)
    assert fit.mean_depth_m > 1.01 * fit.reference_depth_m
    assert fit.reference_depth_m == scene.cloud_mean_depth_m
    # without a point-cloud depth the reference is the initial ellipsoid's own mean depth
    own = scene.fit(deeper, EVALUATE, cloud_depth=None)
    assert own.depth_penalty == 0.0 and own.reference_depth_m == pytest.approx(own.mean_depth_m)
    assert scene.fit(t, EVALUATE).depth_penalty == 0.0


def test_subsampling_caps_points(scene):
    fit = scene.fit(scene.truth, dataclasses.replace(EVALUATE, max_points=500))
    assert 400 < fit.n_points <= 500
    full = scene.fit(scene.truth, dataclasses.replace(EVALUATE, max_points=10**6))
    assert full.n_points == scene.mask_a.sum()  # the fruit is away from the image border


# --------------------------------------------------------------------------------------------
# interpolated dense SIFT
# --------------------------------------------------------------------------------------------


def test_descriptor_spline_reproduces_dense_sift_on_its_grid(scene):
    image = scene.image_b
    full = dense_sift(image, DenseSiftParams())
    field = _DescriptorSpline(image, DenseSiftParams())
    # grid centres around the fruit and next to the image corner (the crop touches the border)
    jj, ii = np.meshgrid(np.arange(250, 330, 7), np.arange(180, 260, 9))
    jj = np.r_[jj.ravel(), 0, 3, 628]
    ii = np.r_[ii.ravel(), 0, 2, 468]
    uv = np.stack([full.x0 + jj, full.y0 + ii], axis=1).astype(float)
    sampled = _DescriptorSpline(image, DenseSiftParams()).sample(uv[:-1])
    np.testing.assert_allclose(sampled, full.descriptors[ii[:-1], jj[:-1]], atol=2e-5)
    # a lone far sample grows the window and still matches
    field.sample(uv[:3])
    np.testing.assert_allclose(field.sample(uv[-1:]), full.descriptors[ii[-1:], jj[-1:]],
                               atol=2e-5)
    # between grid points the cubic spline stays close to its neighbours
    mid = field.sample(uv[:1] + 0.5)
    neighbours = full.descriptors[ii[0]:ii[0] + 2, jj[0]:jj[0] + 2].reshape(4, -1)
    assert np.linalg.norm(mid[0] - neighbours.mean(axis=0)) < 0.2


# --------------------------------------------------------------------------------------------
# failures and validation
# --------------------------------------------------------------------------------------------


def test_empty_mask_is_a_failure(scene):
    result = scene.fit(scene.truth, mask=np.zeros_like(scene.mask_a))
    assert isinstance(result, FitFailure) and not result
    assert result.method == METHOD and result.points == 0
    assert "0 usable fruit pixel" in result.reason


def test_few_pixels_is_a_failure(scene):
    mask = np.zeros_like(scene.mask_a)
    rows, cols = np.nonzero(scene.mask_a)
    mask[rows[:9], cols[:9]] = True
    assert not scene.fit(scene.truth, mask=mask)
    mask[rows[:10], cols[:10]] = True
    assert scene.fit(scene.truth, EVALUATE, mask=mask)


def test_mask_pixels_on_the_border_have_no_descriptor(scene):
    mask = np.zeros_like(scene.mask_a)
    mask[:5, :] = True  # within 2b - 0.5 = 5.5 px of the border
    result = scene.fit(scene.truth, mask=mask)
    assert not result and "usable" in result.reason


def test_ellipsoid_no_ray_meets_is_a_failure(scene):
    far = Ellipsoid(scene.truth.center + [0.5, 0, 0], scene.truth.semi_axes, scene.truth.rotation)
    result = scene.fit(far)
    assert isinstance(result, FitFailure) and result.points > 0
    assert "none of the" in result.reason and "meets the initial ellipsoid" in result.reason
    behind = Ellipsoid([0.0, 0.0, -1.0], scene.truth.semi_axes)
    assert not scene.fit(behind)


def test_validation_errors(scene):
    s = scene
    with pytest.raises(ValidationError, match=r"mask_a: expected shape \(480, 640\)"):
        s.fit(s.truth, mask=s.mask_a[:-1])
    with pytest.raises(ValidationError, match="mask_a: expected an \\(H, W\\) bool"):
        s.fit(s.truth, mask=s.mask_a.astype(np.uint8))
    with pytest.raises(ValidationError, match="image_b: expected 480x640"):
        fit_sift_differences(s.image_a, s.mask_a, s.pose_a, s.image_b[:, :-2], s.pose_b,
                             s.intrinsics, s.truth)
    nan_pose = s.pose_b.matrix
    nan_pose[0, 3] = np.nan
    with pytest.raises(ValidationError, match="world_from_camera_b"):
        fit_sift_differences(s.image_a, s.mask_a, s.pose_a, s.image_b, nan_pose, s.intrinsics,
                             s.truth)
    # a (4, 4) matrix is accepted in place of a Pose
    assert fit_sift_differences(s.image_a, s.mask_a, s.pose_a.matrix, s.image_b, s.pose_b.matrix,
                                s.intrinsics, s.truth, params=EVALUATE)
    with pytest.raises(ValidationError, match="initial: expected an Ellipsoid"):
        fit_sift_differences(s.image_a, s.mask_a, s.pose_a, s.image_b, s.pose_b, s.intrinsics,
                             s.truth.quadric)
    with pytest.raises(ValidationError, match="cloud_mean_depth_m"):
        s.fit(s.truth, cloud_depth=-0.7)
    with pytest.raises(ValidationError, match="image_a: expected an \\(H, W, 3\\) image to be"):
        fit_sift_differences(np.zeros((480, 640, 3), np.float32), s.mask_a, s.pose_a, s.image_b,
                             s.pose_b, s.intrinsics, s.truth)
    with pytest.raises(ValidationError, match="params: expected SiftFitParams"):
        fit_sift_differences(s.image_a, s.mask_a, s.pose_a, s.image_b, s.pose_b, s.intrinsics,
                             s.truth, None, {"max_iterations": 0})
    with pytest.raises(ValidationError, match="image_a: contains NaN"):
        bad = s.image_a.astype(np.float32)
        bad[0, 0] = np.nan
        fit_sift_differences(bad, s.mask_a, s.pose_a, s.image_b, s.pose_b, s.intrinsics, s.truth)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("ratio_range", (2.0, 1.0), "ratio_range: expected"),
        ("ratio_range", (0.5, 2.0), "ratio_range: expected"),
        ("miss_penalty", -1.0, "miss_penalty: expected a finite number >= 0"),
        ("fd_step_px", 0.0, "fd_step_px: expected a finite number > 0"),
        ("max_points", 5, "max_points: expected an integer >= 10"),
        ("max_iterations", True, "max_iterations: expected an integer"),
        ("penalty_form", "smooth", "penalty_form: expected a PenaltyForm or one of"),
    ],
)
def test_params_validation(field, value, match):
    with pytest.raises(ValidationError, match=match):
        SiftFitParams(**{field: value})


def test_params_defaults_are_the_chapters():
    p = SiftFitParams()
    assert (p.ratio_penalty, p.depth_penalty, p.depth_tolerance) == (5.0, 5.0, 0.01)
    assert p.ratio_range == (1.0, 2.0) and p.penalty_form is PenaltyForm.STEP
    assert p.dense_sift.bin_size == 3 and p.dense_sift.step == 1
    assert SiftFitParams(penalty_form="hinge").penalty_form is PenaltyForm.HINGE
