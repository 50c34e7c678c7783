"""Loop closure of the keyframe tracker: appearance check, RANSAC start, compact keyframes.

The frames are ray-cast from the synthetic textured room of ``test_odometry`` (exact depth), so
every true motion is known.
"""

import functools

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.geometry import transform_from_twist
from algorithms.reconstruction.odometry import (
    AppearanceParams,
    CameraTrackingParams,
    DvoParams,
    DvoTracker,
    KeyframeParams,
    compact_frame,
    describe_keyframe,
    dvo_odometry,
    expand_frame,
    intensity_from_rgb,
    match_keyframes,
    prepare_frame,
    track_sequence,
)
from tests.algorithms.reconstruction.test_odometry import K, _errors, _frame


def _path(steps: int = 8, step_m: float = 0.03) -> list[np.ndarray]:
    """Out along x and back: the return leg passes the keyframes of the outward one."""
    out = [transform_from_twist([0.0, 0.01 * i, 0.0, step_m * i, 0.0, 0.0])
           for i in range(steps)]
    return out + out[-2::-1]


@functools.cache
def _frames() -> list:
    return [_frame(g, i / 30) for i, g in enumerate(_path())]


def _appearance(frame):
    return describe_keyframe(intensity_from_rgb(frame.rgb), frame.depth_m, K)


def test_match_keyframes_finds_the_true_motion():
    a, b = _frame(np.eye(4)), _frame(transform_from_twist([0.0, 0.08, 0.0, 0.15, 0.0, 0.0]))
    m = match_keyframes(_appearance(a), _appearance(b))
    assert m and m.inliers >= 12 and m.matches >= m.inliers
    truth = np.linalg.inv(transform_from_twist([0.0, 0.08, 0.0, 0.15, 0.0, 0.0]))
    t_mm, r_deg = _errors(m.target_from_source, truth)
    # a coarse start for dense odometry: within a few centimetres and degrees
    assert t_mm < 30 and r_deg < 2


def test_match_keyframes_rejects_unrelated_views():
    a = _frame(np.eye(4))
    # turned 180 degrees about the vertical axis: the far wall is out of view
    b = _frame(transform_from_twist([0.0, np.pi, 0.0, 0.0, 0.0, 0.0]))
    m = match_keyframes(_appearance(a), _appearance(b), AppearanceParams(min_inliers=30))
    assert not m and m.target_from_source is None


def test_match_keyframes_is_deterministic():
    a, b = _frame(np.eye(4)), _frame(transform_from_twist([0, 0.05, 0, 0.1, 0, 0]))
    m1, m2 = (match_keyframes(_appearance(a), _appearance(b)) for _ in range(2))
    np.testing.assert_array_equal(m1.target_from_source, m2.target_from_source)


def test_compact_keyframe_expands_to_the_same_frame():
    params = DvoParams()
    full = prepare_frame(_frame(np.eye(4)), params=params)
    small = compact_frame(full)
    again = expand_frame(small, params)
    assert small.nbytes < 0.2 * sum(lv.lookup_i.nbytes + lv.lookup_z.nbytes + lv.points.nbytes
                                    for lv in full.levels.values())
    assert again.levels.keys() == full.levels.keys()
    for level, lv in full.levels.items():
        np.testing.assert_array_equal(again.levels[level].lookup_i, lv.lookup_i)
        np.testing.assert_array_equal(again.levels[level].points, lv.points)
    target = _frame(transform_from_twist([0, 0.01, 0, 0.02, 0, 0]))
    r1 = dvo_odometry(full, target, params=params)
    r2 = dvo_odometry(again, target, params=params)
    np.testing.assert_array_equal(r1.target_from_source, r2.target_from_source)
    with pytest.raises(ValidationError, match="other pyramid"):
        expand_frame(small, DvoParams(first_level=2))


def _track(**keyframes):
    return _tracked(tuple(sorted(keyframes.items())))


@functools.cache
def _tracked(keyframes: tuple):
    kp = KeyframeParams(max_translation_m=0.025, loop_window=1, **dict(keyframes))
    return track_sequence(_frames(), params=CameraTrackingParams(keyframes=kp),
                          world_from_camera0=np.eye(4))


def test_return_leg_closes_loops_with_older_keyframes():
    res = _track()
    kinds = [e.kind for e in res.edges]
    assert kinds.count("loop_closure") >= 2, kinds
    assert res.optimizations >= 1 and res.keyframe_store_bytes > 0
    truth = _path()
    for i, g in enumerate(truth):
        assert _errors(res.trajectory.pose(i).matrix, g)[0] < 2.0
    # a loop edge joins keyframes that are not neighbours in time
    for e in res.edges:
        if e.kind == "loop_closure":
            assert e.target - e.source > 2      # outside the window (loop_window + 2 nodes)


def test_loop_closure_off_gives_the_window_graph():
    res = _track(loop_closure_candidates=0)
    assert "loop_closure" not in [e.kind for e in res.edges]
    assert res.optimizations == 0 and res.keyframe_store_bytes == 0


def test_loop_closure_without_appearance_starts_from_the_graph():
    res = _track(appearance=None)
    assert "loop_closure" in [e.kind for e in res.edges]


def test_inconsistent_loops_are_refused():
    # no tolerance at all: every measured loop edge disagrees with the graph a little
    res = _track(loop_consistency_m=0.0, loop_drift_per_m=0.0)
    assert "loop_closure" not in [e.kind for e in res.edges]


def test_odometry_trajectory_is_the_bare_chain():
    res = _track()
    # frames tracked against a keyframe keep their relative pose in both trajectories
    kf_of = dict(enumerate(res.keyframe_of))
    for i, kf in kf_of.items():
        if i in res.keyframes:
            continue
        a = np.linalg.inv(res.odometry_trajectory.pose(kf).matrix) @ \
            res.odometry_trajectory.pose(i).matrix
        b = np.linalg.inv(res.trajectory.pose(kf).matrix) @ res.trajectory.pose(i).matrix
        np.testing.assert_allclose(a, b, atol=1e-6)


@pytest.mark.parametrize("field, value, match", [
    ("loop_closure_candidates", -1, "loop_closure_candidates"),
    ("appearance", "orb", "appearance"),
    ("optimize_on_loop", 1, "optimize_on_loop"),
    ("loop_max_angle_deg", float("nan"), "loop_max_angle_deg"),
])
def test_keyframe_params_are_checked(field, value, match):
    with pytest.raises(ValidationError, match=match):
        KeyframeParams(**{field: value})


@pytest.mark.parametrize("field, value", [("ratio", 1.5), ("min_inliers", 2), ("inlier_m", 0)])
def test_appearance_params_are_checked(field, value):
    with pytest.raises(ValidationError, match=field):
        AppearanceParams(**{field: value})


def test_tracker_keeps_compact_keyframes_only():
    tracker = DvoTracker(CameraTrackingParams(keyframes=KeyframeParams(max_translation_m=0.025)))
    for f in _frames()[:6]:
        tracker.step(f)
    full = prepare_frame(_frames()[0])
    full_bytes = sum(lv.lookup_i.nbytes + lv.lookup_z.nbytes + lv.points.nbytes
                     for lv in full.levels.values())
    assert len(tracker.keyframes) >= 3
    assert tracker.stored_bytes < 0.25 * full_bytes * len(tracker.keyframes)


def test_constant_velocity_prior_starts_nearer_the_motion():
    """Steady 3 cm steps: starting each frame from the last motion needs fewer Gauss-Newton
    iterations than starting from the previous pose, at the same accuracy."""
    runs = {}
    for prior in ("constant_position", "constant_velocity"):
        kp = KeyframeParams(loop_closure_candidates=0, motion_prior=prior)
        res = track_sequence(_frames()[:8], params=CameraTrackingParams(keyframes=kp),
                             world_from_camera0=np.eye(4))
        err = max(_errors(res.trajectory.pose(i).matrix, g)[0]
                  for i, g in enumerate(_path()[:8]))
        runs[prior] = (sum(o.iterations for o in res.odometry if o), err)
    (its_p, err_p), (its_v, err_v) = runs["constant_position"], runs["constant_velocity"]
    assert its_v < its_p and err_v < 1.0 and err_p < 1.0, runs
    with pytest.raises(ValidationError, match="motion_prior"):
        KeyframeParams(motion_prior="newton")
