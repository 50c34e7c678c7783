"""Ellipsoid fits of 6.2.4: Li & Griffiths direct fit, Eberly distances, MSAC."""

import doctest
import importlib
import pkgutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from algorithms.errors import ValidationError
from algorithms.reconstruction import ellipsoid as ellipsoid_module
from algorithms.reconstruction.ellipsoid import (
    DirectFitParams,
    EllipsoidFit,
    FitMethod,
    MsacParams,
    closest_points_on_ellipsoid,
    fit_direct,
    fit_ellipsoid,
    fit_msac,
    msac_iterations,
    orthogonal_distance,
)
from algorithms.results import FitFailure
from algorithms.types import Ellipsoid

FRUIT_A = (0.089, 0.051, 0.051)  # Table 6.1, semi-axes in metres
FRUIT_B = (0.078, 0.052, 0.052)
TRIAXIAL = (0.03, 0.02, 0.01)    # axis ratio 3: I^2 / J = 4.76 > 4, needs the search on k
OBLATE = (0.05, 0.05, 0.02)      # ratio 2.5, I^2 / J = 5.4
SPHERE = (0.04, 0.04, 0.04)


def _ellipsoid(axes, seed=0, center=(0.31, -0.22, 1.05)):
    rot = Rotation.from_euler("zyx", np.random.default_rng(seed).uniform(-180, 180, 3),
                              degrees=True).as_matrix()
    return Ellipsoid(np.array(center), np.array(axes), rot)


def _directions(n, rng, region="full"):
    u = rng.normal(size=(20 * n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    keep = {"full": np.ones(len(u), bool), "half": u[:, 2] > 0,
            "quarter": (u[:, 0] > 0) & (u[:, 1] > 0), "cap": u[:, 2] > 0.5}[region]
    return u[keep][:n]


def _surface(ell, n, rng, region="full", noise_m=0.0):
    local = _directions(n, rng, region) * ell.semi_axes
    pts = local @ ell.rotation.T + ell.center
    return pts + rng.normal(0.0, noise_m, pts.shape) if noise_m else pts


def _invariant_ratio(axes):
    """I^2 / J of the axis-aligned quadric (Li & Griffiths): k must exceed it to reach it."""
    a, b, c = 1.0 / np.asarray(axes) ** 2
    return (a + b + c) ** 2 / (a * b + b * c + c * a)


# ---------------------------------------------------------------------------- direct fit


@pytest.mark.parametrize("region", ["full", "half", "quarter", "cap"])
@pytest.mark.parametrize("axes", [FRUIT_A, FRUIT_B, TRIAXIAL, OBLATE, SPHERE])
def test_direct_recovers_exact_ellipsoid(axes, region):
    truth = _ellipsoid(axes, seed=len(region))
    pts = _surface(truth, 1500, np.random.default_rng(1), region)
    fit = fit_direct(pts)
    assert isinstance(fit, EllipsoidFit) and fit
    scale = max(axes)
    np.testing.assert_allclose(fit.axes_m, np.sort(axes)[::-1], rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(fit.ellipsoid.center, truth.center, rtol=0, atol=1e-6 * scale)
    assert fit.volume_m3 == pytest.approx(truth.volume_m3, rel=1e-6)
    assert fit.rms_m < 1e-9 and fit.residuals_m.shape == (len(pts),)
    # the fitted surface is the true one: true surface points lie on it
    check = _surface(truth, 200, np.random.default_rng(2))
    assert orthogonal_distance(check, fit.ellipsoid).max() < 1e-6 * scale
    if len(set(axes)) == 3:  # distinct axes: the same directions (up to sign)
        order = np.argsort(axes)[::-1]
        dots = np.abs(np.sum(fit.ellipsoid.rotation * truth.rotation[:, order], axis=0))
        np.testing.assert_allclose(dots, 1.0, atol=1e-6)


def test_direct_search_on_k_reaches_flat_ellipsoids():
    truth = _ellipsoid(TRIAXIAL, seed=3)
    pts = _surface(truth, 1500, np.random.default_rng(3))
    plain = fit_direct(pts, DirectFitParams(k_max=4.0))  # Li & Griffiths' k = 4 only
    assert plain and plain.constraint_k == 4.0
    assert plain.rms_m > 1e-4  # k = 4 cannot reach a ratio-3 ellipsoid
    searched = fit_direct(pts)
    assert searched.rms_m < 1e-9
    assert searched.constraint_k > _invariant_ratio(TRIAXIAL) > 4.0


def test_direct_search_bisects_when_the_large_k_fit_is_no_ellipsoid():
    # points on a hyperboloid of one sheet with J > 0: the large-k fit is that hyperboloid, so
    # the search halves k and bisects to the largest k whose fit is still an ellipsoid
    rng = np.random.default_rng(4)
    u, z = rng.uniform(0, 2 * np.pi, 600), rng.uniform(-1, 1, 600)
    r = np.sqrt(1 + 0.1 * z**2)
    pts = 0.05 * np.c_[r * np.cos(u), r * np.sin(u), z] + [0.2, 0.1, 0.9]
    fit = fit_direct(pts)
    assert fit and fit.iterations > 10
    ratio = (2 - 0.1) ** 2 / (1 - 0.2)  # I^2 / J of x^2 + y^2 - 0.1 z^2: the hyperboloid's k
    assert 4.0 <= fit.constraint_k < ratio
    finer = fit_direct(pts, DirectFitParams(k_rel_tol=1e-6))
    assert finer.constraint_k == pytest.approx(fit.constraint_k, rel=2e-3)


def test_direct_fit_with_noise_is_close():
    truth = _ellipsoid(FRUIT_A, seed=5)
    pts = _surface(truth, 3000, np.random.default_rng(5), noise_m=0.001)
    fit = fit_direct(pts)
    assert abs(fit.volume_m3 / truth.volume_m3 - 1) < 0.02
    np.testing.assert_allclose(fit.axes_m, FRUIT_A, atol=0.002)
    assert 0.0007 < fit.rms_m < 0.0013
    assert fit.axis_ratio == pytest.approx(FRUIT_A[0] / FRUIT_A[1], rel=0.05)
    assert fit.inliers is None and fit.inlier_count == len(pts)


def test_direct_fit_is_invariant_to_units_and_offset():
    truth = _ellipsoid(TRIAXIAL, seed=6)
    pts = _surface(truth, 800, np.random.default_rng(6), "half", noise_m=0.0005)
    fit = fit_direct(pts)
    moved = fit_direct(pts * 1000.0 + [5e3, -2e3, 7e2])
    np.testing.assert_allclose(moved.axes_m, fit.axes_m * 1000.0, rtol=1e-7)
    np.testing.assert_allclose(moved.ellipsoid.center, fit.ellipsoid.center * 1000.0
                               + [5e3, -2e3, 7e2], rtol=1e-9)
    np.testing.assert_allclose(fit_direct(pts[::-1]).axes_m, fit.axes_m, rtol=1e-9)


def test_direct_fit_does_not_modify_its_input():
    pts = _surface(_ellipsoid(FRUIT_B), 100, np.random.default_rng(7))
    before = pts.copy()
    fit_direct(pts)
    fit_msac(pts, MsacParams(iterations=5), rng=0)
    np.testing.assert_array_equal(pts, before)


def test_sphere_sample_of_ten_points_fits():
    truth = Ellipsoid(np.array([0.1, 0.2, 0.9]), np.full(3, 0.045))
    pts = _surface(truth, 10, np.random.default_rng(8))
    fit = fit_direct(pts)
    assert fit
    np.testing.assert_allclose(fit.axes_m, 0.045, atol=1e-9)
    np.testing.assert_allclose(fit.ellipsoid.center, truth.center, atol=1e-9)


def _two_circles():
    t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.c_[0.04 * np.cos(t), 0.04 * np.sin(t)]
    return np.vstack([np.c_[ring, np.full(12, 0.03)], np.c_[ring, np.full(12, -0.03)]])


@pytest.mark.parametrize("points, reason", [
    (np.zeros((20, 3)) + 0.5, "coincide"),
    (np.c_[np.linspace(0, 1, 20), np.linspace(0, 2, 20), np.linspace(1, 0, 20)], "collinear"),
    (np.c_[np.random.default_rng(0).uniform(size=(50, 2)), np.full(50, 0.7)], "coplanar"),
    (_two_circles(), "more than one quadric"),
])
def test_direct_fit_fails_on_degenerate_points(points, reason):
    fit = fit_direct(points)
    assert isinstance(fit, FitFailure) and not fit
    assert fit.method == FitMethod.DIRECT and fit.points == len(points)
    assert reason in fit.reason


@pytest.mark.parametrize("points, message", [
    (np.zeros((20, 2)), r"points: expected shape \(N, 3\), got \(20, 2\)"),
    (np.zeros(30), r"points: expected shape \(N, 3\)"),
    (np.full((20, 3), np.nan), "points: contains NaN or infinite values"),
    (np.r_[np.zeros((19, 3)), [[0.0, np.inf, 0.0]]], r"NaN or infinite values \(first at row 19"),
    (np.zeros((9, 3)), "points: expected at least 10 points, got 9"),
    ([["a", "b", "c"]] * 12, "points: expected an \\(N, 3\\) array"),
])
def test_malformed_points_raise(points, message):
    with pytest.raises(ValidationError, match=message):
        fit_direct(points)
    with pytest.raises(ValidationError, match=message):
        fit_msac(points, rng=0)


@pytest.mark.parametrize("make, message", [
    (lambda: DirectFitParams(k_max=3.0), "DirectFitParams.k_max: expected a finite number >= 4"),
    (lambda: DirectFitParams(k_rel_tol=0.0), "DirectFitParams.k_rel_tol"),
    (lambda: MsacParams(iterations=0), "MsacParams.iterations: expected a positive integer"),
    (lambda: MsacParams(threshold_m=-0.01), "MsacParams.threshold_m: expected a positive"),
    (lambda: MsacParams(sample_size=9), "MsacParams.sample_size: expected an integer >= 10"),
    (lambda: MsacParams(refit_rounds=-1), "MsacParams.refit_rounds"),
    (lambda: MsacParams(max_scored_points=5), "MsacParams.max_scored_points"),
    (lambda: MsacParams(direct=4), "MsacParams.direct: expected DirectFitParams, got int"),
])
def test_bad_parameters_raise(make, message):
    with pytest.raises(ValidationError, match=message):
        make()


# ------------------------------------------------------------------------ Eberly distances


def _surface_at(theta, phi, axes):
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)],
                    -1) * axes


def _brute_force_distance(points, axes, starts=4, levels=14):
    """Minimum distance over the surface by exhaustive search: a dense angular grid, then
    repeated zooms (an 11 x 11 local grid shrinking 4-fold per level) around the best few grid
    points; independent of Eberly's equations."""
    theta, phi = np.meshgrid(np.linspace(0, np.pi, 181), np.linspace(-np.pi, np.pi, 361))
    theta, phi = theta.ravel(), phi.ravel()
    grid = _surface_at(theta, phi, axes)
    step0 = np.pi / 180
    offsets = np.linspace(-5, 5, 11)
    dt, dp = (a.ravel() for a in np.meshgrid(offsets, offsets))
    out = []
    for y in points:
        d2 = np.sum((grid - y) ** 2, axis=1)
        best = d2.min()
        for i in np.argsort(d2)[:starts]:
            t0, p0, step = theta[i], phi[i], step0
            for _ in range(levels):
                tt, pp = t0 + step * dt, p0 + step * dp
                cand = np.sum((_surface_at(tt, pp, axes) - y) ** 2, axis=1)
                j = int(np.argmin(cand))
                t0, p0, step = tt[j], pp[j], step / 4
                best = min(best, cand[j])
        out.append(np.sqrt(best))
    return np.array(out)


def _test_points(axes, rng):
    e = np.asarray(axes)
    special = [np.zeros(3)]                                      # the centre
    for i in range(3):
        for f in (0.3, 0.999, 1.0, 1.7):                          # on each axis, in and out
            p = np.zeros(3)
            p[i] = f * e[i]
            special += [p, -p]
    special += [[0.4 * e[0], 0.3 * e[1], 0.0], [0.9 * e[0], 0.0, 0.0],   # in the plane of the
                [0.0, 0.2 * e[1], 0.0], [0.5 * e[0], 0.0, 0.1 * e[2]],   # longer axes, inside
                [0.98 * e[0], 0.1 * e[1], 1e-4 * e[2]]]                  # near the rim
    u = rng.normal(size=(25, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    scaled = u * e * rng.uniform(0.05, 2.5, (25, 1))              # inside and outside
    return np.vstack([np.array(special, float), scaled])


@pytest.mark.parametrize("axes", [FRUIT_A, TRIAXIAL, (0.05, 0.05, 0.01), (0.02, 0.06, 0.04),
                                  SPHERE])
def test_eberly_distance_matches_brute_force(axes):
    pts = _test_points(axes, np.random.default_rng(9))
    closest, dist = closest_points_on_ellipsoid(pts, axes)
    brute = _brute_force_distance(pts, np.asarray(axes))
    scale = max(axes)
    np.testing.assert_allclose(dist, brute, rtol=1e-6, atol=1e-9 * scale)
    # the closest points are on the surface and at the reported distance
    np.testing.assert_allclose(np.sum((closest / axes) ** 2, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(closest - pts, axis=1), dist, atol=1e-15)


def test_eberly_closest_point_is_a_foot_of_the_normal():
    axes = np.array(TRIAXIAL)
    rng = np.random.default_rng(10)
    pts = rng.normal(size=(5000, 3)) * 0.03
    closest, dist = closest_points_on_ellipsoid(pts, axes)
    normal = closest / axes**2
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    far = dist > 1e-6
    offset = (pts - closest)[far] / dist[far, None]
    np.testing.assert_allclose(np.abs(np.sum(offset * normal[far], axis=1)), 1.0, atol=1e-9)


def test_orthogonal_distance_world_frame_and_sign():
    ell = _ellipsoid(FRUIT_A, seed=11)
    inside = ell.center + 0.5 * ell.rotation[:, 1] * FRUIT_A[1]
    outside = ell.center + ell.rotation[:, 0] * (FRUIT_A[0] + 0.01)
    d = orthogonal_distance(np.array([inside, outside, ell.center]), ell, signed=True)
    np.testing.assert_allclose(d, [-0.5 * FRUIT_A[1], 0.01, -FRUIT_A[1]], atol=1e-12)
    np.testing.assert_allclose(orthogonal_distance([inside, outside], ell), np.abs(d[:2]))
    assert orthogonal_distance(np.zeros((0, 3)), ell).shape == (0,)


def test_eberly_rejects_bad_axes():
    with pytest.raises(ValidationError, match="semi_axes: expected three positive"):
        closest_points_on_ellipsoid(np.zeros((3, 3)), [0.1, 0.0, 0.1])


# ------------------------------------------------------------------------------------ MSAC


def _contaminated(fraction, n=2000, seed=12, region="full"):
    """Fruit A with 2 mm noise and a fraction of outliers uniform in a 30 cm box around it."""
    rng = np.random.default_rng(seed)
    truth = _ellipsoid(FRUIT_A, seed=seed)
    n_out = int(round(fraction * n))
    good = _surface(truth, n - n_out, rng, region, noise_m=0.002)
    bad = rng.uniform(truth.center - 0.15, truth.center + 0.15, (n_out, 3))
    return truth, np.vstack([good, bad]), np.r_[np.ones(n - n_out, bool), np.zeros(n_out, bool)]


def test_msac_survives_outliers_that_break_the_direct_fit():
    truth, pts, is_good = _contaminated(0.3)
    direct = fit_direct(pts)
    assert not direct or abs(direct.volume_m3 / truth.volume_m3 - 1) > 0.5
    fit = fit_msac(pts, rng=0)
    assert isinstance(fit, EllipsoidFit) and fit.method == FitMethod.MSAC
    assert abs(fit.volume_m3 / truth.volume_m3 - 1) < 0.03
    np.testing.assert_allclose(fit.axes_m, FRUIT_A, atol=0.003)
    assert fit.inliers is not None and fit.inliers.shape == (len(pts),)
    assert np.mean(fit.inliers[is_good]) > 0.95       # true points kept
    assert np.mean(fit.inliers[~is_good]) < 0.05      # few outliers (some lie near the surface)
    assert fit.rms_m < 0.003 and fit.residuals_m.shape == (len(pts),)
    assert fit.cost_m2 == pytest.approx(np.sum(np.minimum(fit.residuals_m**2, 0.005**2)))
    assert fit.iterations == 500


def test_msac_is_deterministic_for_a_seed():
    _, pts, _ = _contaminated(0.2, n=800, seed=13)
    params = MsacParams(iterations=60)
    a = fit_msac(pts, params, rng=7)
    b = fit_msac(pts, params, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a.residuals_m, b.residuals_m)
    np.testing.assert_array_equal(a.ellipsoid.center, b.ellipsoid.center)
    np.testing.assert_array_equal(a.inliers, b.inliers)
    c = fit_msac(pts, MsacParams(iterations=60, refit_rounds=0), rng=8)
    assert not np.array_equal(a.ellipsoid.center, c.ellipsoid.center)


def test_msac_scoring_subset_and_refit_rounds():
    truth, pts, _ = _contaminated(0.2, n=1500, seed=14)
    plain = fit_msac(pts, MsacParams(iterations=200, refit_rounds=0), rng=1)
    refit = fit_msac(pts, MsacParams(iterations=200), rng=1)
    assert refit.cost_m2 <= plain.cost_m2
    subset = fit_msac(pts, MsacParams(iterations=200, max_scored_points=500), rng=1)
    assert abs(subset.volume_m3 / truth.volume_m3 - 1) < 0.05
    assert subset.residuals_m.shape == (len(pts),)


def test_msac_fails_when_every_sample_is_degenerate():
    pts = np.c_[np.random.default_rng(15).uniform(size=(40, 2)), np.zeros(40)]
    fit = fit_msac(pts, MsacParams(iterations=20), rng=0)
    assert isinstance(fit, FitFailure) and not fit
    assert fit.reason == "all 20 samples were degenerate" and fit.method == "msac"


def test_msac_rejects_a_bad_rng():
    _, pts, _ = _contaminated(0.0, n=50)
    with pytest.raises(ValidationError, match="rng: expected a numpy.random.Generator"):
        fit_msac(pts, rng="seed")


def test_fit_ellipsoid_dispatches():
    truth, pts, _ = _contaminated(0.0, n=300, seed=16)
    assert fit_ellipsoid(pts).method == "direct"
    fit = fit_ellipsoid(pts, "msac", params=MsacParams(iterations=30), rng=0)
    assert fit.method == FitMethod.MSAC
    with pytest.raises(ValidationError, match="fit_ellipsoid.method: expected a FitMethod or one "
                       "of 'direct', 'msac', got 'lm'"):
        fit_ellipsoid(pts, "lm")
    with pytest.raises(ValidationError, match="rng: the 'msac' fit needs"):
        fit_ellipsoid(pts, FitMethod.MSAC)


def test_msac_iterations_formula():
    assert msac_iterations(1.0) == 1
    assert msac_iterations(0.7) == 161
    assert msac_iterations(0.63) <= 500 < msac_iterations(0.62)
    with pytest.raises(ValidationError, match="inlier_fraction"):
        msac_iterations(0.0)


def test_docstring_examples():
    # the package's modules (doctest.testmod of the package itself skips re-exported names)
    attempted = 0
    for info in pkgutil.iter_modules(ellipsoid_module.__path__):
        module = importlib.import_module(f"{ellipsoid_module.__name__}.{info.name}")
        failed, tried = doctest.testmod(module, extraglobs={"np": np})
        assert failed == 0, info.name
        attempted += tried
    assert attempted >= 4  # orthogonal_distance's and msac_iterations' examples
