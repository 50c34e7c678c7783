"""ATE and RPE: exact small cases, properties, and agreement with evo where it is installed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.geometry import matrix_from_rotvec, quaternion_wxyz_from_matrix
from algorithms.trajectory_metrics import (
    absolute_trajectory_errors,
    relative_pose_errors,
    trajectory_errors,
    transforms_from_trajectory,
    umeyama_alignment,
)
from algorithms.types import Trajectory


def _trajectory(t_s, transforms) -> Trajectory:
    g = np.asarray(transforms)
    return Trajectory(np.asarray(t_s, np.float64), g[:, :3, 3].copy(),
                      np.stack([quaternion_wxyz_from_matrix(r) for r in g[:, :3, :3]]))


def _transform(rotvec, translation) -> np.ndarray:
    g = np.eye(4)
    g[:3, :3] = matrix_from_rotvec(np.asarray(rotvec, np.float64))
    g[:3, 3] = translation
    return g


def _random_walk(rng: np.random.Generator, n: int) -> np.ndarray:
    """A camera path: smooth random steps (about 5 cm, 2 degrees per frame)."""
    out = [np.eye(4)]
    for _ in range(n - 1):
        step = _transform(rng.normal(0, 0.035, 3), rng.normal(0, 0.05, 3) + [0.03, 0, 0])
        out.append(out[-1] @ step)
    return np.stack(out)


OFFSET = _transform([0.3, -1.2, 0.7], [2.0, -1.0, 0.5])  # estimate world from truth world


def test_identical_trajectories_give_zero():
    g = _random_walk(np.random.default_rng(7), 20)
    traj = _trajectory(np.arange(20) * 0.1, g)
    e = trajectory_errors(traj, traj)
    assert e.pairs == 20 and e.rpe_delta_frames == 1
    assert e.ate_rmse_m < 1e-12 and e.ate_max_m < 1e-12
    assert e.rpe_trans_rmse_m < 1e-12 and e.rpe_rot_rmse_deg < 1e-6
    assert e.rpe_trans_m.shape == (19,) and e.ate_m.shape == (20,)


def test_a_rigid_offset_is_removed_by_the_alignment():
    g = _random_walk(np.random.default_rng(11), 30)
    truth = _trajectory(np.arange(30) * 0.1, g)
    estimate = _trajectory(np.arange(30) * 0.1, OFFSET @ g)
    e = trajectory_errors(estimate, truth)
    assert e.ate_max_m < 1e-9 and e.rpe_trans_rmse_m < 1e-9 and e.rpe_rot_rmse_deg < 1e-6
    rotation, translation, scale = umeyama_alignment(estimate.positions_m, truth.positions_m)
    truth_from_est = np.linalg.inv(OFFSET)
    np.testing.assert_allclose(rotation, truth_from_est[:3, :3], atol=1e-12)
    np.testing.assert_allclose(translation, truth_from_est[:3, 3], atol=1e-12)
    assert scale == 1.0
    # unaligned, the same positions are metres apart
    assert np.min(np.linalg.norm(estimate.positions_m - truth.positions_m, axis=1)) > 0.5


def test_the_scale_is_recovered_only_when_asked():
    x = np.random.default_rng(3).normal(size=(40, 3))
    y = 2.5 * x @ OFFSET[:3, :3].T + OFFSET[:3, 3]
    rotation, translation, scale = umeyama_alignment(x, y, with_scale=True)
    assert scale == pytest.approx(2.5, rel=1e-12)
    np.testing.assert_allclose(rotation, OFFSET[:3, :3], atol=1e-12)
    np.testing.assert_allclose(translation, OFFSET[:3, 3], atol=1e-12)
    assert absolute_trajectory_errors(y, x, with_scale=True).max() < 1e-12
    assert absolute_trajectory_errors(y, x).max() > 1.0


def test_a_reflection_is_never_the_alignment():
    x = np.random.default_rng(5).normal(size=(10, 3))
    rotation, _, _ = umeyama_alignment(x, x * [1, 1, -1])  # a mirror image fits best
    assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-12)


def test_collinear_positions_still_give_the_ate():
    """A straight path fixes no rotation about its line; no error depends on that rotation."""
    t = np.arange(10) * 0.1
    line = np.tile(np.eye(4), (10, 1, 1))
    line[:, 0, 3] = np.arange(10) * 0.2
    e = trajectory_errors(_trajectory(t, OFFSET @ line), _trajectory(t, line))
    assert e.ate_max_m < 1e-12 and e.rpe_trans_rmse_m < 1e-12


def test_a_known_per_frame_drift_gives_the_known_rpe():
    """Truth moves 0.1 m along x per frame; the estimate moves 0.11 m and turns 1 degree."""
    n, a = 7, math.radians(1.0)
    truth = np.tile(np.eye(4), (n, 1, 1))
    truth[:, 0, 3] = 0.1 * np.arange(n)
    step = _transform([0, 0, a], [0.11, 0, 0])
    est = np.stack([np.linalg.matrix_power(step, k) for k in range(n)])
    trans, rot = relative_pose_errors(truth, est)
    np.testing.assert_allclose(trans, 0.01, rtol=1e-12)
    np.testing.assert_allclose(rot, a, rtol=1e-12)

    # two frames apart: pairs (0, 2), (2, 4), (4, 6), each E = [Rz(2a), D^2 t - (0.2, 0, 0)]
    trans, rot = relative_pose_errors(truth, est, delta_frames=2)
    expect = math.hypot(0.11 * (1 + math.cos(a)) - 0.2, 0.11 * math.sin(a))
    assert trans.shape == (3,)
    np.testing.assert_allclose(trans, expect, rtol=1e-12)
    np.testing.assert_allclose(rot, 2 * a, rtol=1e-12)

    e = trajectory_errors(_trajectory(np.arange(n) / 30, est), _trajectory(np.arange(n) / 30,
                                                                            truth))
    assert e.rpe_trans_rmse_m == pytest.approx(0.01, rel=1e-12)
    assert e.rpe_rot_rmse_deg == pytest.approx(1.0, rel=1e-12)


def test_streams_meet_by_time_stamp():
    """A truth at three times the estimate's rate: only the poses at matching stamps count."""
    g = _random_walk(np.random.default_rng(2), 31)
    truth = _trajectory(np.arange(31) / 90, g)
    estimate = _trajectory(np.arange(11) / 30 + 0.004, OFFSET @ g[::3])
    e = trajectory_errors(estimate, truth)
    assert e.pairs == 11 and e.ate_max_m < 1e-9


def test_streams_that_do_not_overlap_are_named():
    g = _random_walk(np.random.default_rng(1), 10)
    truth = _trajectory(np.arange(10) * 0.1, g)
    late = _trajectory(np.arange(10) * 0.1 + 100.0, g)
    with pytest.raises(ValidationError, match=r"'estimate'.*within 0\.02 s.*'ground truth'"):
        trajectory_errors(late, truth)
    few = _trajectory(np.array([0.0, 0.1, 50.0, 60.0]), g[:4])
    with pytest.raises(ValidationError, match="only 2 poses"):
        trajectory_errors(few, truth)
    with pytest.raises(ValidationError, match="delta_frames"):
        trajectory_errors(truth, truth, delta_frames=0)


def test_transforms_round_trip_the_trajectory():
    g = _random_walk(np.random.default_rng(4), 12)
    np.testing.assert_allclose(transforms_from_trajectory(_trajectory(np.arange(12), g)), g,
                               atol=1e-12)


# ---------------------------------------------------------------------------------------------
# oracle: evo (GPL-3.0, an optional test dependency)
# ---------------------------------------------------------------------------------------------


def _evo_errors(estimate: Trajectory, truth: Trajectory, max_diff_s: float, delta: int) -> dict:
    """What ``scenarios/evaluation/trajectory.py`` computed with evo before the port."""
    evo_metrics = pytest.importorskip("evo.core.metrics")
    from evo.core import sync
    from evo.core.trajectory import PoseTrajectory3D

    def evo(traj: Trajectory) -> PoseTrajectory3D:
        return PoseTrajectory3D(positions_xyz=np.array(traj.positions_m),
                                orientations_quat_wxyz=np.array(traj.orientations_wxyz),
                                timestamps=np.array(traj.t_s))

    ref, est = sync.associate_trajectories(evo(truth), evo(estimate), max_diff=max_diff_s)
    st = evo_metrics.StatisticsType
    out = {"pairs": ref.num_poses}
    for key, relation in (("rpe_trans_rmse_m", evo_metrics.PoseRelation.translation_part),
                          ("rpe_rot_rmse_deg", evo_metrics.PoseRelation.rotation_angle_deg)):
        rpe = evo_metrics.RPE(relation, delta=delta, delta_unit=evo_metrics.Unit.frames)
        rpe.process_data((ref, est))
        out[key] = rpe.get_statistic(st.rmse)
    est.align(ref, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    out.update(ate_rmse_m=ape.get_statistic(st.rmse), ate_mean_m=ape.get_statistic(st.mean),
               ate_max_m=ape.get_statistic(st.max))
    return out


@pytest.mark.parametrize(("seed", "n", "delta"), [(0, 50, 1), (1, 120, 1), (2, 200, 1),
                                                  (3, 80, 3), (4, 151, 7)])
def test_agrees_with_evo(seed, n, delta):
    pytest.importorskip("evo")
    rng = np.random.default_rng(seed)
    g = _random_walk(rng, n)
    noise = np.stack([_transform(rng.normal(0, 0.01, 3), rng.normal(0, 0.02, 3))
                      for _ in range(n)])
    t = np.arange(n) / 30.0
    truth = _trajectory(t, g)
    # the estimate: noisy, in another world frame, its stamps a few ms off the truth's
    estimate = _trajectory(t + rng.uniform(-0.004, 0.004, n), OFFSET @ g @ noise)
    ours = trajectory_errors(estimate, truth, max_diff_s=0.02, delta_frames=delta).summary()
    theirs = _evo_errors(estimate, truth, 0.02, delta)
    assert ours["pairs"] == theirs["pairs"] == n
    assert ours["ate_rmse_m"] > 0.01 and ours["rpe_rot_rmse_deg"] > 0.5  # not a trivial case
    for key, value in theirs.items():
        assert ours[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
