"""Pose-graph optimisation over keyframes (dissertation 6.2.1, DVO-SLAM back end).

The SE(3) maps and their conventions (twists ``[omega, v]``, rotation first; perturbations and
covariances on the **left**) are those of :mod:`algorithms.geometry`
(:func:`~algorithms.geometry.transform_from_twist`,
:func:`~algorithms.geometry.twist_from_transform`,
:func:`~algorithms.geometry.adjoint_from_transform`), shared with
:mod:`algorithms.reconstruction.odometry`.

Pose graph. Nodes are keyframe poses ``world_from_node``; an edge ``(source, target)`` carries a
measured ``target_from_source`` (the odometry estimate between the two keyframes) and its 6x6
information matrix (inverse covariance, left perturbation of ``target_from_source``). The error of
an edge is ``e = log(P_t^-1 P_s Z^-1)`` with ``P = world_from_node``; :func:`optimize_pose_graph`
minimises ``sum_e rho(e^T Omega e)`` over left increments of the free nodes with
Levenberg-Marquardt on the sparse normal equations (re-linearised at every iteration, so every
Jacobian is taken at a zero increment); ``rho`` is the identity or, with a finite
``huber_delta``, Huber's function of ``sqrt(e^T Omega e)`` as g2o's robust kernel, which DVO-SLAM
switches on, applied by iteratively reweighted least squares. The first node is held fixed
(the gauge).

References
----------
Dissertation 6.2.1 (Eqs. 6.1, 6.2 and the keyframe pose graph). C. Kerl, J. Sturm, D. Cremers,
"Dense visual SLAM for RGB-D cameras", IROS 2013 (DVO-SLAM; tum-vision/dvo_slam
``KeyframeGraphConfig``). R. Kuemmerle et al., "g2o: a general framework for graph
optimization", ICRA 2011. T. Barfoot, *State Estimation for Robotics*, 2017, ch. 7 (SE(3)
exponential, logarithm and adjoint).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from algorithms.errors import ValidationError
from algorithms.geometry import (
    adjoint_from_transform,
    skew,
    transform_from_twist,
    twist_from_transform,
)

__all__ = [
    "PoseGraphEdge",
    "PoseGraphParams",
    "PoseGraphResult",
    "optimize_pose_graph",
]

#: Tolerance of the rotation / homogeneous-row checks on input matrices.
_MATRIX_TOL = 1e-6


def _check_transform(name: str, value: ArrayLike) -> NDArray[np.float64]:
    m = np.array(value, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValidationError(f"{name}: expected a (4, 4) rigid transform, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValidationError(f"{name}: contains NaN or infinite values")
    if np.max(np.abs(m[3] - [0, 0, 0, 1])) > _MATRIX_TOL:
        raise ValidationError(f"{name}: last row must be [0, 0, 0, 1], got {m[3].tolist()}")
    r = m[:3, :3]
    err = float(np.max(np.abs(r @ r.T - np.eye(3))))
    if err > _MATRIX_TOL or np.linalg.det(r) < 0:
        raise ValidationError(f"{name}: rotation block is not a proper rotation "
                              f"(|R R^T - I| = {err:.3g}, det {np.linalg.det(r):.6g})")
    return m


# --------------------------------------------------------------------------------------------
# pose graph
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PoseGraphEdge:
    """A relative-pose measurement between two nodes.

    Attributes
    ----------
    source, target : int
        Node indices.
    target_from_source : (4, 4) float64 ndarray
        Measured transform mapping points of the source node's camera frame into the target's
        (Open3D's odometry convention).
    information : (6, 6) float64 ndarray
        Inverse covariance of the measurement, left perturbation, ``[omega, v]`` order;
        symmetric positive definite.
    kind : str
        Free label: ``"odometry"`` for consecutive keyframes, ``"loop"`` for the extra edges.
    """

    source: int
    target: int
    target_from_source: NDArray[np.float64]
    information: NDArray[np.float64]
    kind: str = "odometry"

    def __post_init__(self) -> None:
        for name in ("source", "target"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                raise ValidationError(f"PoseGraphEdge.{name}: expected a node index >= 0, "
                                      f"got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.source == self.target:
            raise ValidationError(f"PoseGraphEdge: source and target are both node {self.source}")
        m = _check_transform("PoseGraphEdge.target_from_source", self.target_from_source)
        m.flags.writeable = False
        object.__setattr__(self, "target_from_source", m)
        info = np.array(self.information, dtype=np.float64)
        if info.shape != (6, 6) or not np.all(np.isfinite(info)):
            raise ValidationError("PoseGraphEdge.information: expected a finite (6, 6) matrix, "
                                  f"got shape {info.shape}")
        info = 0.5 * (info + info.T)
        try:
            np.linalg.cholesky(info)
        except np.linalg.LinAlgError:
            raise ValidationError("PoseGraphEdge.information: expected a symmetric positive "
                                  f"definite matrix (edge {self.source} -> {self.target}); "
                                  f"eigenvalues {np.linalg.eigvalsh(info).tolist()}") from None
        info.flags.writeable = False
        object.__setattr__(self, "information", info)


@dataclass(frozen=True, kw_only=True)
class PoseGraphParams:
    """Levenberg-Marquardt on the keyframe pose graph (DVO-SLAM back end).

    Attributes
    ----------
    max_iterations : int
        Iterations of the solver (DVO-SLAM ``KeyframeGraphConfig.OptimizationIterations``: 20
        while tracking; its final optimisation allows 5000).
    huber_delta : float
        Huber threshold on ``sqrt(e^T Omega e)`` of an edge; ``inf`` is plain least squares.
        DVO-SLAM switches g2o's robust kernel on (``UseRobustKernel``); it is off by default
        here because the information matrices of dense odometry ignore the correlation between
        neighbouring pixels and so are too confident by a large, unknown factor, which would
        put every edge on the linear branch of the kernel.
    initial_damping : float
        Initial Levenberg-Marquardt damping ``lambda``: the normal equations are solved as
        ``(H + lambda diag(H)) d = -b`` (Marquardt's scaling; g2o's ``tau`` default 1e-5).
    increment_tolerance : float
        Stop when the largest component of an accepted increment is below this (rad or m).
    cost_tolerance : float
        Stop when an accepted step lowers the cost by less than this fraction.
    """

    max_iterations: int = 20
    huber_delta: float = math.inf
    initial_damping: float = 1e-5
    increment_tolerance: float = 1e-10
    cost_tolerance: float = 1e-12

    def __post_init__(self) -> None:
        v = self.max_iterations
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise ValidationError(f"PoseGraphParams.max_iterations: expected an integer >= 1, "
                                  f"got {v!r}")
        if not (isinstance(self.huber_delta, int | float) and self.huber_delta > 0):
            raise ValidationError("PoseGraphParams.huber_delta: expected a number > 0 (inf for "
                                  f"plain least squares), got {self.huber_delta!r}")
        for name in ("initial_damping", "increment_tolerance", "cost_tolerance"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValidationError(f"PoseGraphParams.{name}: expected a finite number >= 0, "
                                      f"got {v!r}")


@dataclass(frozen=True, eq=False)
class PoseGraphResult:
    """Output of :func:`optimize_pose_graph`.

    Attributes
    ----------
    world_from_node : (N, 4, 4) float64 ndarray
        Optimised node poses (node 0 unchanged).
    initial_cost, final_cost : float
        ``0.5 sum rho(e^T Omega e)`` before and after.
    iterations : int
        Accepted and rejected Levenberg-Marquardt iterations.
    edge_chi2 : (E,) float64 ndarray
        ``e^T Omega e`` of every edge at the solution, in the order given.
    converged : bool
        A tolerance was met (or the graph was already consistent) before ``max_iterations``.
    """

    world_from_node: NDArray[np.float64]
    initial_cost: float
    final_cost: float
    iterations: int
    edge_chi2: NDArray[np.float64]
    converged: bool


def _edge_errors(poses: NDArray, src: NDArray, dst: NDArray, z_inv: NDArray) -> NDArray:
    """``log(P_t^-1 P_s Z^-1)`` of every edge, (E, 6)."""
    pt_inv = _invert(poses[dst])
    return twist_from_transform(pt_inv @ poses[src] @ z_inv)


def _invert(g: NDArray) -> NDArray:
    out = np.zeros_like(g)
    rt = np.swapaxes(g[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, g[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _ad_twist(e: NDArray) -> NDArray:
    """``ad(e)`` for ``[omega, v]`` twists, (E, 6, 6): ``[[w^, 0], [v^, w^]]``."""
    out = np.zeros(e.shape[:-1] + (6, 6))
    wx, vx = skew(e[..., :3]), skew(e[..., 3:])
    out[..., :3, :3] = wx
    out[..., 3:, 3:] = wx
    out[..., 3:, :3] = vx
    return out


def _robust_weights(chi2: NDArray, delta: float) -> NDArray:
    if not math.isfinite(delta):
        return np.ones_like(chi2)
    chi = np.sqrt(chi2)
    return np.where(chi <= delta, 1.0, delta / np.maximum(chi, 1e-300))


def _robust_cost(chi2: NDArray, delta: float) -> float:
    if not math.isfinite(delta):
        return 0.5 * float(np.sum(chi2))
    chi = np.sqrt(chi2)
    rho = np.where(chi <= delta, chi2, 2.0 * delta * chi - delta * delta)
    return 0.5 * float(np.sum(rho))


def optimize_pose_graph(world_from_node: ArrayLike | Sequence[ArrayLike],
                        edges: Sequence[PoseGraphEdge],
                        params: PoseGraphParams | None = None) -> PoseGraphResult:
    """Optimise node poses so that they agree with the edge measurements.

    Parameters
    ----------
    world_from_node : (N, 4, 4) array_like
        Initial poses (for keyframes: chained odometry). Node 0 is held fixed.
    edges : sequence of PoseGraphEdge
        Measurements between nodes ``0 .. N-1``.
    params : PoseGraphParams, optional

    Returns
    -------
    PoseGraphResult

    Notes
    -----
    Each iteration linearises ``e_k(exp(d_s) P_s, exp(d_t) P_t)`` at ``d = 0``:
    ``de/dd_s = J_l(e)^-1 Ad(P_t^-1)`` and ``de/dd_t = -J_l(e)^-1 Ad(P_t^-1)`` with the left
    Jacobian's inverse to first order, ``J_l(e)^-1 ~ I - ad(e) / 2``. The damped normal
    equations are sparse (6x6 blocks on the edges) and solved with SuperLU; a step that does
    not lower the cost is rejected and the damping raised tenfold, an accepted one lowers it
    threefold.

    References
    ----------
    Dissertation 6.2.1 (key-frame pose graph, edges weighted by the uncertainty of the motion
    estimate); Kerl et al. IROS 2013; Kuemmerle et al. ICRA 2011.
    """
    params = params or PoseGraphParams()
    poses = np.array(world_from_node, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or poses.shape[0] < 1:
        raise ValidationError(f"world_from_node: expected shape (N, 4, 4) with N >= 1, got "
                              f"{poses.shape}")
    for i in range(poses.shape[0]):
        _check_transform(f"world_from_node[{i}]", poses[i])
    n = poses.shape[0]
    for k, e in enumerate(edges):
        if not isinstance(e, PoseGraphEdge):
            raise ValidationError(f"edges[{k}]: expected a PoseGraphEdge, got {type(e).__name__}")
        if e.source >= n or e.target >= n:
            raise ValidationError(f"edges[{k}]: nodes {e.source} -> {e.target} out of range for "
                                  f"{n} nodes")
    if not edges or n == 1:
        return PoseGraphResult(poses, 0.0, 0.0, 0, np.zeros(len(edges)), True)
    src = np.array([e.source for e in edges])
    dst = np.array([e.target for e in edges])
    z_inv = _invert(np.stack([e.target_from_source for e in edges]))
    info = np.stack([e.information for e in edges])

    def chi2_of(p: NDArray) -> tuple[NDArray, NDArray]:
        err = _edge_errors(p, src, dst, z_inv)
        return err, np.einsum("ei,eij,ej->e", err, info, err)

    err, chi2 = chi2_of(poses)
    cost = _robust_cost(chi2, params.huber_delta)
    initial_cost = cost
    n_free = n - 1
    # the four 6x6 blocks of every edge in the normal equations: (s, s), (t, t), (s, t), (t, s)
    blk_row = np.concatenate([src, dst, src, dst])
    blk_col = np.concatenate([src, dst, dst, src])
    blk_sign = np.repeat([1.0, 1.0, -1.0, -1.0], len(edges))
    blk_edge = np.tile(np.arange(len(edges)), 4)
    keep = (blk_row != 0) & (blk_col != 0)                 # node 0 is fixed
    blk_row, blk_col, blk_sign, blk_edge = (blk_row[keep], blk_col[keep], blk_sign[keep],
                                            blk_edge[keep])
    ar6 = np.arange(6)
    shape = (len(blk_row), 6, 6)
    rows = np.broadcast_to((6 * (blk_row - 1))[:, None, None] + ar6[None, :, None], shape)
    cols = np.broadcast_to((6 * (blk_col - 1))[:, None, None] + ar6[None, None, :], shape)
    eye6 = np.eye(6)
    lam = params.initial_damping       # Marquardt's lambda, set before the first linearisation
    converged = False
    iterations = 0
    linearize = True
    while iterations < params.max_iterations:
        if cost == 0.0:
            converged = True
            break
        if linearize:
            w = _robust_weights(chi2, params.huber_delta)
            jinv = eye6 - 0.5 * _ad_twist(err)
            # de/dd_source; de/dd_target = -a
            a = jinv @ adjoint_from_transform(_invert(poses[dst]))
            wi = info * w[:, None, None]
            hss = np.swapaxes(a, 1, 2) @ wi @ a             # a^T W a; the blocks are +- this
            bs = np.einsum("eji,ejk,ek->ei", a, wi, err)    # a^T W e
            vals = blk_sign[:, None, None] * hss[blk_edge]
            hmat = sp.coo_matrix((vals.ravel(), (rows.ravel(), cols.ravel())),
                                 shape=(6 * n_free, 6 * n_free)).tocsc()
            b_nodes = np.zeros((n, 6))
            np.add.at(b_nodes, src, bs)
            np.add.at(b_nodes, dst, -bs)
            b = b_nodes[1:].ravel()
            diag = hmat.diagonal()
            # Marquardt's scaling: damp each unknown by its own curvature (floored, so that
            # an unconstrained unknown still gets some damping)
            floor = np.maximum(diag, 1e-12 * max(float(np.max(diag)), 1e-300))
            linearize = False
        iterations += 1
        damped = (hmat + sp.diags(lam * floor, format="csc")).tocsc()
        delta = -spla.spsolve(damped, b)
        if np.all(np.isfinite(delta)):
            cand = poses.copy()
            cand[1:] = transform_from_twist(delta.reshape(n_free, 6)) @ poses[1:]
            c_err, c_chi2 = chi2_of(cand)
            c_cost = _robust_cost(c_chi2, params.huber_delta)
        else:
            c_cost = math.inf
        if c_cost < cost:
            decrease = (cost - c_cost) / cost
            poses, err, chi2, cost = cand, c_err, c_chi2, c_cost
            lam /= 3.0
            linearize = True
            if (np.max(np.abs(delta)) < params.increment_tolerance
                    or decrease < params.cost_tolerance):
                converged = True
                break
        else:
            if np.max(np.abs(delta)) < params.increment_tolerance:
                converged = True                               # at a minimum already
                break
            lam *= 10.0
    return PoseGraphResult(poses, float(initial_cost), float(cost), iterations, chi2, converged)
