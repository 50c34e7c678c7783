"""Dense RGB-D odometry (DVO), keyframe tracking and the Open3D baseline.

Synthetic pairs are ray-cast here from a textured room with a box (exact depth, procedural
texture), so the true motion is known to machine precision; the real pairs are the shared
ICL-NUIM and TUM fr1/desk frames (skipped when ``shared/data`` is absent).
"""

import functools
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.geometry import transform_from_twist, twist_from_transform
from algorithms.reconstruction.odometry import (
    CameraTrackingParams,
    DvoFrame,
    DvoParams,
    DvoResiduals,
    DvoTracker,
    KeyframeParams,
    OdometryEngine,
    Open3dMethod,
    Open3dOdometryParams,
    dvo_odometry,
    dvo_residual_images,
    gaussian_entropy,
    intensity_from_rgb,
    open3d_odometry,
    prepare_frame,
    track_sequence,
)
from algorithms.results import FitFailure
from algorithms.types import CameraIntrinsics, RGBDFrame
from recordings.tum import TumRgbdSequence

K = CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)
TUM_K = CameraIntrinsics(640, 480, 517.3, 516.5, 318.6, 255.3)

# --------------------------------------------------------------------------------------------
# a synthetic scene: textured planes (walls, floor, ceiling) and a box, ray-cast exactly
# --------------------------------------------------------------------------------------------

_rng = np.random.default_rng(7)
_DIRS = _rng.normal(size=(16, 3))
_DIRS /= np.linalg.norm(_DIRS, axis=1, keepdims=True)
_WAVES = _DIRS * (2 * np.pi / _rng.uniform(0.03, 0.25, 16))[:, None]
_PHASE = _rng.uniform(0, 2 * np.pi, 16)
# planes n . x = d in the world frame (= camera 0: x right, y down, z forward)
_PLANES = [((0, 0, 1.0), 2.6), ((0, 1.0, 0), 0.9), ((1.0, 0, 0), -1.3), ((1.0, 0, 0), 1.5),
           ((0, 1.0, 0), -1.0)]
_BOX = (np.array([-0.15, 0.05, 1.35]), np.array([0.35, 0.55, 1.8]))
# world_from_camera of frame 1
MOTION = transform_from_twist([0.01, -0.02, 0.005, 0.02, -0.01, 0.015])


def _render(world_from_camera, *, occluder=None, brighten=None):
    v, u = np.mgrid[0:K.height, 0:K.width]
    d = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], -1).reshape(-1, 3)
    r, o = world_from_camera[:3, :3], world_from_camera[:3, 3]
    dw = d @ r.T
    t = np.full(d.shape[0], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for n, off in _PLANES:
            tt = (off - o @ np.array(n)) / (dw @ np.array(n))
            t = np.minimum(t, np.where(tt > 1e-6, tt, np.inf))
        t1, t2 = (_BOX[0] - o) / dw, (_BOX[1] - o) / dw
        tmin = np.nanmax(np.minimum(t1, t2), 1)
        tmax = np.nanmin(np.maximum(t1, t2), 1)
    t = np.where((tmax >= tmin) & (tmin > 0) & (tmin < t), tmin, t)
    intensity = 0.5 + 0.06 * np.sin((o + dw * t[:, None]) @ _WAVES.T + _PHASE).sum(-1)
    depth = t.copy()        # the ray has z = 1 in the camera frame, so t is the z-depth
    if brighten is not None:              # photometric outlier: (u0, v0, u1, v1), delta
        (u0, v0, u1, v1), delta = brighten
        inside = ((u >= u0) & (u < u1) & (v >= v0) & (v < v1)).ravel()
        intensity[inside] += delta
    if occluder is not None:              # a checkered card at a depth: (u0, v0, u1, v1, z)
        u0, v0, u1, v1, zc = occluder
        inside = ((u >= u0) & (u < u1) & (v >= v0) & (v < v1)).ravel()
        depth[inside] = zc
        intensity[inside] = 0.5 + 0.3 * np.sign(np.sin(u.ravel()[inside] / 3.0)
                                                * np.sin(v.ravel()[inside] / 3.0))
    gray = np.round(np.clip(intensity, 0, 1) * 255).astype(np.uint8).reshape(K.height, K.width)
    return gray, depth.astype(np.float32).reshape(K.height, K.width)


def _frame(world_from_camera, t_s=0.0, **kw):
    gray, depth = _render(world_from_camera, **kw)
    return RGBDFrame(t_s, np.repeat(gray[..., None], 3, axis=2), depth, K)


@functools.cache
def _synthetic():
    return _frame(np.eye(4)), _frame(MOTION, 1 / 30)


def _errors(estimate, truth):
    """(translation mm, rotation deg) of ``truth^-1 estimate``."""
    e = twist_from_transform(np.linalg.inv(truth) @ estimate)
    return float(np.linalg.norm(e[3:]) * 1000), float(np.degrees(np.linalg.norm(e[:3])))


TRUE_T = np.linalg.inv(MOTION)          # target_from_source = camera1_from_camera0


# --------------------------------------------------------------------------------------------
# real frames
# --------------------------------------------------------------------------------------------


@functools.cache
def _load_tum(folder: Path):
    seq = TumRgbdSequence(folder, intrinsics=TUM_K, missing="skip")
    frames = list(seq)
    return frames, [seq.groundtruth.interpolate(f.t_s).matrix for f in frames]


@functools.cache
def _load_icl(folder: Path, n: int = 5):
    lines = [ln for ln in (folder / "RGBD" / "trajectory.log").read_text().splitlines()
             if ln.strip()]
    poses = [np.array([[float(x) for x in lines[5 * i + j].split()] for j in range(1, 5)])
             for i in range(n)]                              # camera -> world (Redwood .log)
    images = folder / "reconstruction_system" / "livingroom1_clean_micro"
    frames = []
    for i in range(n):
        rgb = cv2.cvtColor(cv2.imread(str(images / "image" / f"{i:05d}.jpg")), cv2.COLOR_BGR2RGB)
        depth = cv2.imread(str(images / "depth" / f"{i:05d}.png"), cv2.IMREAD_UNCHANGED)
        frames.append(RGBDFrame(i / 30.0, rgb, (depth / 1000.0).astype(np.float32), K))
    return frames, poses


def _tum_folder(shared_data):
    folder = shared_data / "rgbd" / "tum_fr1_desk_9f"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    return folder


def _icl_folder(shared_data):
    folder = shared_data / "rgbd" / "iclnuim_aug_livingroom1_clean_211f_open3d"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    return folder


@pytest.fixture
def tum(shared_data):
    return _load_tum(_tum_folder(shared_data))


@pytest.fixture
def icl(shared_data):
    return _load_icl(_icl_folder(shared_data))


def _pair_errors(frames, poses, odometry):
    out = []
    for i in range(len(frames) - 1):
        res = odometry(frames[i], frames[i + 1])
        assert not isinstance(res, FitFailure), (i, res)
        out.append(_errors(res.target_from_source, np.linalg.inv(poses[i + 1]) @ poses[i]))
    return np.array(out)


@functools.cache
def _open3d_reference(folder: Path, load):
    """Open3D's hybrid RGB-D odometry (the baseline, Open3D's defaults) run here on the same
    frames: per-pair (mm, deg) errors and the chained ``world_from_camera`` poses."""
    frames, poses = load(folder)
    errors, chained = [], [poses[0]]
    for i, (a, b) in enumerate(zip(frames, frames[1:])):
        res = open3d_odometry(a, b)
        assert not isinstance(res, FitFailure), (i, res)
        errors.append(_errors(res.target_from_source, np.linalg.inv(poses[i + 1]) @ poses[i]))
        chained.append(chained[-1] @ np.linalg.inv(res.target_from_source))
    return np.array(errors), chained


@pytest.fixture
def tum_open3d(shared_data):
    return _open3d_reference(_tum_folder(shared_data), _load_tum)


@pytest.fixture
def icl_open3d(shared_data):
    return _open3d_reference(_icl_folder(shared_data), _load_icl)


# --------------------------------------------------------------------------------------------
# DVO on synthetic pairs
# --------------------------------------------------------------------------------------------


def test_known_motion_is_recovered():
    a, b = _synthetic()
    res = dvo_odometry(a, b)
    t_mm, r_deg = _errors(res.target_from_source, TRUE_T)
    assert _errors(np.eye(4), TRUE_T)[0] > 25             # the motion is not small
    assert t_mm < 0.2 and r_deg < 0.01
    assert res.converged and res.engine == "dvo"
    assert 0.8 < res.valid_fraction <= 1.0
    assert res.residual_rms < 0.01 and res.depth_residual_rms_m < 0.005
    assert res.residual_scale.shape == (2, 2)


def test_convention_is_target_from_source_and_swapping_inverts():
    a, b = _synthetic()
    fwd = dvo_odometry(a, b).target_from_source
    bwd = dvo_odometry(b, a).target_from_source
    # a point of the source camera frame, mapped into the target camera frame
    p0 = np.array([0.1, -0.2, 2.0, 1.0])
    np.testing.assert_allclose(fwd @ p0, TRUE_T @ p0, atol=2e-4)
    assert _errors(bwd, MOTION)[0] < 0.2
    assert _errors(fwd @ bwd, np.eye(4))[0] < 0.3


def test_intensity_only_residuals():
    a, b = _synthetic()
    res = dvo_odometry(a, b, params=DvoParams(residuals="intensity"))
    assert _errors(res.target_from_source, TRUE_T)[0] < 0.5
    assert math.isnan(res.depth_residual_rms_m) and res.residual_scale.shape == (1, 1)


def test_identical_frames_give_identity():
    a, _ = _synthetic()
    res = dvo_odometry(a, a)
    np.testing.assert_allclose(res.target_from_source, np.eye(4), atol=1e-6)
    assert res.converged


def test_covariance_is_positive_definite_and_entropy_negative():
    a, b = _synthetic()
    res = dvo_odometry(a, b)
    np.testing.assert_array_equal(res.covariance, res.covariance.T)
    assert np.all(np.linalg.eigvalsh(res.covariance) > 0)
    assert res.entropy < 0 and res.entropy == gaussian_entropy(res.covariance)
    np.testing.assert_allclose(res.information @ res.covariance, np.eye(6), atol=1e-6)
    assert gaussian_entropy(np.eye(6)) == pytest.approx(3 * math.log(2 * math.pi * math.e))


def test_prepared_frames_match_raw_frames_and_tuples():
    a, b = _synthetic()
    pa, pb = prepare_frame(a), prepare_frame(b)
    assert isinstance(pa, DvoFrame) and pa.valid_points > 0
    raw = dvo_odometry(a, b).target_from_source
    np.testing.assert_array_equal(dvo_odometry(pa, pb).target_from_source, raw)
    gray_a, gray_b = a.rgb[..., 0], b.rgb[..., 0]               # gray images: R = G = B
    tup = dvo_odometry((gray_a, a.depth_m), (gray_b, b.depth_m), K).target_from_source
    np.testing.assert_allclose(tup, raw, atol=1e-6)


def test_initial_estimate_is_used():
    a, _ = _synthetic()
    big = transform_from_twist([0.0, 0.12, 0.0, 0.15, 0.0, 0.05])  # 7 degrees and 16 cm: too far
    truth = np.linalg.inv(big)
    b = _frame(big, 0.1)
    assert _errors(dvo_odometry(a, b).target_from_source, truth)[0] > 50
    near = truth @ transform_from_twist([0.01, 0.01, 0.0, 0.01, 0.01, 0.0])
    assert _errors(dvo_odometry(a, b, init=near).target_from_source, truth)[0] < 0.2


def test_robust_weights_down_weight_a_photometric_outlier_patch():
    a, _ = _synthetic()
    patch = (100, 80, 260, 220)                        # target pixels brightened by 0.3
    b = _frame(MOTION, 1 / 30, brighten=(patch, 0.3))
    res = dvo_odometry(a, b)
    assert _errors(res.target_from_source, TRUE_T)[0] < 0.3
    img = dvo_residual_images(a, b, TRUE_T)             # level 1: half resolution
    u0, v0, u1, v1 = (c // 2 for c in patch)
    margin = 10                                          # the motion shifts pixels by < 10
    inside = img.weight[v0 + margin:v1 - margin, u0 + margin:u1 - margin]
    outside = np.ones(img.weight.shape, bool)
    outside[v0 - margin:v1 + margin, u0 - margin:u1 + margin] = False
    w_in, w_out = np.nanmedian(inside), np.nanmedian(img.weight[outside])
    assert w_in < 0.1 * w_out
    assert np.nanmedian(np.abs(img.intensity[v0 + margin:v1 - margin,
                                             u0 + margin:u1 - margin])) > 0.25


def test_occluding_card_does_not_bias_the_estimate():
    a, _ = _synthetic()
    b = _frame(MOTION, 1 / 30, occluder=(380, 250, 560, 420, 0.6))   # 10 % of the image
    res = dvo_odometry(a, b)
    assert _errors(res.target_from_source, TRUE_T)[0] < 0.3
    # the card is dropped by the occlusion test or weighted down: no valid high weights there
    img = dvo_residual_images(a, b, TRUE_T)
    card = img.weight[130:205, 195:275]
    assert np.mean(np.isnan(card) | (card < 0.2)) > 0.95


def test_gaussian_dof_gives_unit_weights():
    a, b = _synthetic()
    img = dvo_residual_images(a, b, TRUE_T, params=DvoParams(dof=math.inf))
    w = img.weight[np.isfinite(img.weight)]
    np.testing.assert_array_equal(w, np.ones_like(w))


# --------------------------------------------------------------------------------------------
# failures and validation
# --------------------------------------------------------------------------------------------


def test_source_without_depth_is_a_failure():
    a, b = _synthetic()
    empty = RGBDFrame(a.t_s, a.rgb, np.zeros_like(a.depth_m), K)
    res = dvo_odometry(empty, b)
    assert isinstance(res, FitFailure) and not res
    assert res.method == "dvo" and res.points == 0 and "valid depth" in res.reason


def test_target_without_depth_fails_with_depth_term_but_not_without():
    a, b = _synthetic()
    empty = RGBDFrame(b.t_s, b.rgb, np.zeros_like(b.depth_m), K)
    failure = dvo_odometry(a, empty)
    assert isinstance(failure, FitFailure) and "no valid correspondences" in failure.reason
    res = dvo_odometry(a, empty, params=DvoParams(residuals=DvoResiduals.INTENSITY))
    assert _errors(res.target_from_source, TRUE_T)[0] < 0.5


def test_iteration_limit_is_reported_as_not_converged():
    a, b = _synthetic()
    res = dvo_odometry(a, b, params=DvoParams(max_iterations_per_level=1))
    assert not res.converged and res.reason == "iteration limit"


def test_mismatched_sizes_and_intrinsics_raise_validation_error():
    a, b = _synthetic()
    k_half = K.scaled(0.5)
    small = RGBDFrame(b.t_s, cv2.resize(b.rgb, (320, 240)), cv2.resize(b.depth_m, (320, 240)),
                      k_half)
    with pytest.raises(ValidationError, match="same size"):
        dvo_odometry(a, small)
    other = RGBDFrame(b.t_s, b.rgb, b.depth_m, CameraIntrinsics(640, 480, 500, 500, 320, 240))
    with pytest.raises(ValidationError, match="intrinsics differ"):
        dvo_odometry(a, other)
    with pytest.raises(ValidationError, match="intrinsics are required"):
        dvo_odometry((a.rgb[..., 0], a.depth_m), (b.rgb[..., 0], b.depth_m))
    with pytest.raises(ValidationError, match="same size"):
        open3d_odometry(a, small)


def test_non_rigid_init_is_refused():
    a, b = _synthetic()
    with pytest.raises(ValidationError, match="init"):
        dvo_odometry(a, b, init=np.diag([2.0, 1.0, 1.0, 1.0]))


def test_frames_prepared_with_other_params_are_refused():
    a, b = _synthetic()
    pa = prepare_frame(a, params=DvoParams(last_level=2))
    with pytest.raises(ValidationError, match="prepared with other"):
        dvo_odometry(pa, b)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"last_level": 4}, "last_level"),
    ({"first_level": -1}, "first_level"),
    ({"dof": 0}, "dof"),
    ({"residuals": "photometric"}, "residuals"),
    ({"max_depth_m": 0.0}, "max_depth_m"),
    ({"precision": float("nan")}, "precision"),
    ({"min_constraints": 3}, "min_constraints"),
])
def test_bad_params_name_the_field(kwargs, field):
    with pytest.raises(ValidationError, match=field):
        DvoParams(**kwargs)


def test_bad_open3d_and_keyframe_params_name_the_field():
    with pytest.raises(ValidationError, match="'hybrid'"):
        Open3dOdometryParams(method="icp")
    with pytest.raises(ValidationError, match="iterations_per_level"):
        Open3dOdometryParams(iterations_per_level=())
    with pytest.raises(ValidationError, match="loop_window"):
        KeyframeParams(loop_window=-1)
    with pytest.raises(ValidationError, match="engine"):
        CameraTrackingParams(engine="orb")


def test_intensity_from_rgb_uses_bt601_weights():
    rgb = np.zeros((2, 2, 3), np.uint8)
    rgb[0, 0] = (255, 0, 0)
    rgb[0, 1] = (0, 255, 0)
    rgb[1, 0] = (0, 0, 255)
    rgb[1, 1] = (255, 255, 255)
    np.testing.assert_allclose(intensity_from_rgb(rgb), [[0.299, 0.587], [0.114, 1.0]],
                               atol=1e-6)
    with pytest.raises(ValidationError, match="uint8"):
        intensity_from_rgb(rgb.astype(np.float32))


# --------------------------------------------------------------------------------------------
# real frames
# --------------------------------------------------------------------------------------------


def test_icl_pairs_are_accurate(icl, icl_open3d):
    """Noise-free ICL-NUIM pairs: DVO within 0.5 mm and 0.05 deg of the truth on every pair,
    and closer than Open3D's hybrid odometry on the same pairs."""
    frames, poses = icl
    err = _pair_errors(frames, poses, dvo_odometry)
    o3d_err, _ = icl_open3d
    assert np.all(err[:, 0] < 0.5) and np.all(err[:, 1] < 0.05)
    assert np.all(err[:, 0] < o3d_err[:, 0]), (err, o3d_err)


def test_tum_pairs_are_as_accurate_as_open3d(tum, tum_open3d):
    """TUM fr1/desk pairs against motion capture: DVO's mean and worst translation error and
    its mean rotation error are no larger than Open3D's hybrid odometry's on the same pairs."""
    frames, poses = tum
    err = _pair_errors(frames, poses, dvo_odometry)
    o3d_err, _ = tum_open3d
    assert err[:, 0].mean() <= o3d_err[:, 0].mean(), (err, o3d_err)
    assert err[:, 0].max() <= o3d_err[:, 0].max(), (err, o3d_err)
    assert err[:, 1].mean() <= o3d_err[:, 1].mean(), (err, o3d_err)


def test_open3d_baseline_shares_the_convention(tum):
    frames, poses = tum
    truth = np.linalg.inv(poses[1]) @ poses[0]
    legacy = open3d_odometry(frames[0], frames[1])
    tensor = open3d_odometry(frames[0], frames[1],
                             params=Open3dOdometryParams(method=Open3dMethod.TENSOR_HYBRID))
    dvo = dvo_odometry(frames[0], frames[1])
    for res in (legacy, tensor):
        assert _errors(res.target_from_source, truth)[0] < 8.0
        assert _errors(res.target_from_source, dvo.target_from_source)[0] < 8.0
        assert np.all(np.linalg.eigvalsh(res.covariance) > 0) and 0.5 < res.valid_fraction <= 1
    assert legacy.engine == "open3d-hybrid" and tensor.engine == "open3d-tensor_hybrid"


# --------------------------------------------------------------------------------------------
# keyframe tracking and the sequence pipeline
# --------------------------------------------------------------------------------------------


def _ate_mm(trajectory, poses):
    """RMSE of positions after a rigid (Umeyama, no scale) alignment, mm; ``trajectory`` is a
    Trajectory or a list of (4, 4) ``world_from_camera``."""
    p = (np.array([g[:3, 3] for g in trajectory]) if isinstance(trajectory, list)
         else np.asarray(trajectory.positions_m))
    q = np.array([g[:3, 3] for g in poses])
    pm, qm = p.mean(0), q.mean(0)
    u, _, vt = np.linalg.svd((p - pm).T @ (q - qm))
    d = np.diag([1, 1, np.sign(np.linalg.det(vt.T @ u.T))])
    r = vt.T @ d @ u.T
    return float(np.sqrt(np.mean(np.sum(((p - pm) @ r.T + qm - q) ** 2, 1))) * 1000)


def test_track_sequence_on_tum(tum, tum_open3d):
    """DVO's tracked trajectory has a lower ATE than Open3D's hybrid odometry chained over the
    same frames."""
    frames, poses = tum
    res = track_sequence(frames, world_from_camera0=poses[0])
    assert res.keyframes[0] == 0 and len(res.trajectory) == len(frames)
    np.testing.assert_allclose(res.trajectory.pose(0).matrix, poses[0], atol=1e-9)
    assert res.odometry[0] is None and all(r is not None for r in res.odometry[1:])
    assert not res.failures
    _, o3d_chain = tum_open3d
    assert _ate_mm(res.trajectory, poses) < _ate_mm(o3d_chain, poses)


def test_keyframes_loop_edges_and_graph(tum, tum_open3d):
    frames, poses = tum
    params = CameraTrackingParams(keyframes=KeyframeParams(max_translation_m=0.03))
    res = track_sequence(frames, params=params, world_from_camera0=poses[0])
    assert len(res.keyframes) >= 3
    kinds = [e.kind for e in res.edges]
    assert kinds.count("odometry") == len(res.keyframes) - 1 and "loop" in kinds
    assert res.graph is not None and res.graph.converged
    assert res.graph.final_cost <= res.graph.initial_cost
    # every non-keyframe keeps its pose relative to its keyframe
    for i, kf in enumerate(res.keyframe_of):
        if i in res.keyframes:
            continue
        before = (np.linalg.inv(res.odometry_trajectory.pose(kf).matrix)
                  @ res.odometry_trajectory.pose(i).matrix)
        after = np.linalg.inv(res.trajectory.pose(kf).matrix) @ res.trajectory.pose(i).matrix
        np.testing.assert_allclose(after, before, atol=1e-6)
    _, o3d_chain = tum_open3d
    assert _ate_mm(res.trajectory, poses) < _ate_mm(o3d_chain, poses)


def test_entropy_rule_starts_keyframes():
    a, b = _synthetic()
    c = _frame(MOTION @ MOTION, 2 / 30)
    tracker = DvoTracker(CameraTrackingParams(keyframes=KeyframeParams(
        min_entropy_ratio=1.0, max_translation_m=math.inf)))
    steps = [tracker.step(f) for f in (a, b, c)]
    assert [s.is_keyframe for s in steps] == [True, False, steps[2].entropy_ratio < 1.0]
    assert steps[1].entropy_ratio == 1.0 and steps[1].keyframe == 0


def test_tracker_survives_a_frame_without_depth():
    a, b = _synthetic()
    blind = RGBDFrame(b.t_s, b.rgb, np.zeros_like(b.depth_m), K)
    c = _frame(MOTION, 2 / 30)
    res = track_sequence([a, blind, c])
    assert set(res.failures) == {1} and "no valid correspondences" in res.failures[1]
    np.testing.assert_allclose(res.trajectory.pose(1).matrix, np.eye(4), atol=1e-12)
    assert _errors(res.trajectory.pose(2).matrix, MOTION)[0] < 0.3


def test_open3d_engine_runs_the_same_pipeline():
    a, b = _synthetic()
    params = CameraTrackingParams(open3d=Open3dOdometryParams(method="tensor_point_to_plane"))
    res = track_sequence([a, b], params=params, engine="open3d")
    assert res.odometry[1].engine == "open3d-tensor_point_to_plane"
    assert _errors(res.trajectory.pose(1).matrix, MOTION)[0] < 2.0
    assert OdometryEngine("dvo") is OdometryEngine.DVO


def test_empty_sequence_is_refused():
    with pytest.raises(ValidationError, match="empty"):
        track_sequence([])


# --------------------------------------------------------------------------------------------
# the point-to-plane term
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("residuals", ["intensity_depth_plane", "intensity_plane",
                                       "depth_plane"])
def test_plane_term_recovers_the_known_motion(residuals):
    a, b = _synthetic()
    params = DvoParams(residuals=residuals)
    res = dvo_odometry(a, b, params=params)
    t_mm, r_deg = _errors(res.target_from_source, TRUE_T)
    assert t_mm < 0.3 and r_deg < 0.02, (residuals, t_mm, r_deg)
    d = len(DvoResiduals(residuals).channels)
    assert res.converged and res.residual_scale.shape == (d, d)
    assert np.all(np.linalg.eigvalsh(res.covariance) > 0)
    assert math.isnan(res.residual_rms) == (residuals == "depth_plane")
    assert res.depth_residual_rms_m < 0.005


def test_plane_lookup_holds_the_planes_of_the_scene():
    """The far wall of the synthetic room is the plane z = 2.6 in camera 0: normal (0, 0, -1)
    facing the camera, n . P = -2.6."""
    a, _ = _synthetic()
    frame = prepare_frame(a, params=DvoParams(residuals="depth_plane"))
    lv = frame.levels[1]
    n = lv.lookup_n
    assert n is not None and n.shape == (lv.height, lv.width, 4)
    centre = n[lv.height // 2 - 30, lv.width // 2 + 60]        # far wall, beside the box
    np.testing.assert_allclose(centre, [0, 0, -1, -2.6], atol=1e-4)
    ok = np.isfinite(n[..., 3])
    np.testing.assert_allclose(np.linalg.norm(n[ok][:, :3], axis=1), 1.0, atol=1e-5)
    assert np.all(n[ok][:, 3] < 0)                             # every normal faces the camera
    assert prepare_frame(a).levels[1].lookup_n is None          # not built without the term


def test_geometric_terms_ignore_colour_shifted_against_depth():
    a, b = _synthetic()
    shift = np.float32([[1, 0, 6], [0, 1, 3]])
    moved = RGBDFrame(b.t_s, cv2.warpAffine(b.rgb, shift, (K.width, K.height),
                                            borderMode=cv2.BORDER_REPLICATE), b.depth_m, K)
    geo = DvoParams(residuals="depth_plane")
    np.testing.assert_allclose(dvo_odometry(a, moved, params=geo).target_from_source,
                               dvo_odometry(a, b, params=geo).target_from_source, atol=1e-9)
    # with the photometric term the shifted colour pulls the estimate away
    photo = _errors(dvo_odometry(a, moved).target_from_source, TRUE_T)[0]
    assert _errors(dvo_odometry(a, moved, params=geo).target_from_source, TRUE_T)[0] < photo


def test_residual_images_hold_the_plane_residual():
    a, b = _synthetic()
    params = DvoParams(residuals="intensity_depth_plane")
    img = dvo_residual_images(a, b, TRUE_T, params=params)
    assert img.plane_m is not None and img.scale.shape == (3, 3)
    ok = np.isfinite(img.plane_m)
    assert ok.mean() > 0.5 and np.median(np.abs(img.plane_m[ok])) < 1e-3
    assert np.all(np.isnan(dvo_residual_images(a, b, TRUE_T).plane_m))
