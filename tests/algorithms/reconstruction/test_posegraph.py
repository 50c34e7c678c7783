"""Keyframe pose-graph optimisation."""

import math

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.geometry import transform_from_twist
from algorithms.reconstruction.posegraph import PoseGraphEdge, PoseGraphParams, optimize_pose_graph

INV = np.linalg.inv


# --------------------------------------------------------------------------------------------
# pose graph
# --------------------------------------------------------------------------------------------


def _circle(n=24, radius=2.0):
    """world_from_camera poses on a circle, looking inwards-ish (rotation about y)."""
    out = []
    for k in range(n):
        a = 2 * math.pi * k / n
        out.append(transform_from_twist([0, a, 0, radius * math.cos(a), 0.1 * math.sin(3 * a),
                                         radius * math.sin(a)]))
    return np.array(out)


def _edge(truth, s, t, info, noise=None, kind="odometry"):
    z = INV(truth[t]) @ truth[s]                         # target_from_source
    if noise is not None:
        z = transform_from_twist(noise) @ z
    return PoseGraphEdge(s, t, z, info, kind=kind)


def _chain(truth, edges):
    poses = [truth[0]]
    for e in edges:
        poses.append(poses[-1] @ INV(e.target_from_source))
    return np.array(poses)


def test_consistent_edges_leave_poses_unchanged():
    truth = _circle()
    info = np.diag([1e4, 2e4, 3e4, 1e3, 2e3, 3e3])
    n = len(truth)
    edges = [_edge(truth, k - 1, k, info) for k in range(1, n)]
    edges += [_edge(truth, n - 1, 0, info, kind="loop"), _edge(truth, 3, 7, info, kind="loop")]
    res = optimize_pose_graph(truth, edges)
    np.testing.assert_allclose(res.world_from_node, truth, atol=1e-9)
    assert res.converged and res.initial_cost < 1e-15 and res.final_cost <= res.initial_cost
    np.testing.assert_array_equal(res.world_from_node[0], truth[0])


def test_loop_edge_corrects_drift():
    rng = np.random.default_rng(5)
    truth = _circle()
    n = len(truth)
    info = np.eye(6) * 1e4
    odo = [_edge(truth, k - 1, k, info, noise=0.004 * rng.normal(size=6)) for k in range(1, n)]
    init = _chain(truth, odo)
    loop = _edge(truth, n - 1, 0, info * 100, noise=1e-4 * rng.normal(size=6), kind="loop")
    res = optimize_pose_graph(init, odo + [loop])
    before = np.linalg.norm(init[:, :3, 3] - truth[:, :3, 3], axis=1)
    after = np.linalg.norm(res.world_from_node[:, :3, 3] - truth[:, :3, 3], axis=1)
    assert before[-1] > 0.02                               # centimetres of drift at the end
    assert after[-1] < 0.05 * before[-1]
    assert after.max() < before.max()
    assert res.converged and res.final_cost < 0.1 * res.initial_cost
    assert res.edge_chi2.shape == (n,)


def test_information_weights_a_weighted_mean():
    # two nodes, two translation-only measurements: the optimum is their information-weighted mean
    p0 = np.eye(4)
    z1, z2 = np.eye(4), np.eye(4)
    z1[:3, 3] = [0.10, 0.0, 0.0]
    z2[:3, 3] = [0.13, 0.03, 0.0]
    a, b = 1e4, 3e4
    edges = [PoseGraphEdge(0, 1, z1, np.eye(6) * a), PoseGraphEdge(0, 1, z2, np.eye(6) * b)]
    start = np.eye(4)
    start[:3, 3] = [0.5, -0.2, 0.1]
    res = optimize_pose_graph(np.stack([p0, start]), edges)
    expected = -(a * z1[:3, 3] + b * z2[:3, 3]) / (a + b)    # world_from_1 = inv(z)
    np.testing.assert_allclose(res.world_from_node[1][:3, 3], expected, atol=1e-10)
    np.testing.assert_allclose(res.world_from_node[1][:3, :3], np.eye(3), atol=1e-10)


def test_huber_kernel_resists_a_false_loop_edge():
    rng = np.random.default_rng(9)
    truth = _circle(12)
    n = len(truth)
    info = np.eye(6) * 1e4
    odo = [_edge(truth, k - 1, k, info, noise=1e-3 * rng.normal(size=6)) for k in range(1, n)]
    # skip edges make the graph redundant: only then can a robust kernel tell the bad edge
    skip = [_edge(truth, k - 2, k, info, noise=1e-3 * rng.normal(size=6), kind="loop")
            for k in range(2, n)]
    init = _chain(truth, odo)
    wrong = _edge(truth, 6, 0, info, noise=np.array([0.3, 0, 0, 0.5, 0, 0]), kind="loop")
    plain = optimize_pose_graph(init, odo + skip + [wrong])
    robust = optimize_pose_graph(init, odo + skip + [wrong], PoseGraphParams(huber_delta=1.0,
                                                                             max_iterations=50))

    def err(p):
        return np.linalg.norm(p[:, :3, 3] - truth[:, :3, 3], axis=1).max()

    assert robust.converged
    assert err(plain.world_from_node) > 0.2                  # the bad edge bends the graph
    assert err(robust.world_from_node) < 0.2 * err(plain.world_from_node)
    assert robust.edge_chi2[-1] > 10 * robust.edge_chi2[:-1].max()


def test_graph_input_validation():
    truth = _circle(4)
    info = np.eye(6)
    with pytest.raises(ValidationError, match="out of range"):
        optimize_pose_graph(truth, [_edge(truth, 0, 1, info), PoseGraphEdge(2, 9, np.eye(4),
                                                                            info)])
    with pytest.raises(ValidationError, match="positive definite"):
        PoseGraphEdge(0, 1, np.eye(4), -np.eye(6))
    with pytest.raises(ValidationError, match="proper rotation"):
        PoseGraphEdge(0, 1, np.diag([1.0, 1.0, -1.0, 1.0]), info)
    with pytest.raises(ValidationError, match="both node"):
        PoseGraphEdge(1, 1, np.eye(4), info)
    with pytest.raises(ValidationError, match="world_from_node"):
        optimize_pose_graph(np.eye(4), [])
    with pytest.raises(ValidationError, match="max_iterations"):
        PoseGraphParams(max_iterations=0)
    with pytest.raises(ValidationError, match="huber_delta"):
        PoseGraphParams(huber_delta=0)


def test_single_node_or_no_edges_is_a_no_op():
    truth = _circle(3)
    res = optimize_pose_graph(truth, [])
    np.testing.assert_array_equal(res.world_from_node, truth)
    assert res.converged and res.iterations == 0
