"""Dense RGB-D odometry between two frames in the manner of DVO (dissertation 6.2.1).

**DVO** (:func:`dvo_odometry`, Kerl, Sturm & Cremers 2013). For every selected source pixel x
with depth Z(x), the point ``p = pi^-1(x, Z(x))`` (Eq. 6.5) is moved by G, ``q = G p``, and
projected into the target, ``x' = pi(q)`` (Eqs. 6.3-6.4), with ``pi(p) = (f_u p1/p3 + c_u,
f_v p2/p3 + c_v)`` and ``pi^-1(x, Z) = ((u - c_u) Z / f_u, (v - c_v) Z / f_v, Z)`` (the
dissertation prints the signs of ``c`` the other way round in both equations; these are the
pinhole model's). The residuals are photometric, ``r_I = I'(x') - I(x)`` (Eq. 6.6), and
geometric, ``r_Z = Z'(x') - [G p]_z`` (Eq. 6.7 in the form of Kerl et al. 2013 and DVO's code:
the warped point's depth, not Z(x), is compared with the target depth). The stacked
``r = [r_I, r_Z]`` follows a bivariate t-distribution with ``nu`` degrees of freedom and scale
matrix ``Sigma_r``. Each Gauss-Newton iteration (Eq. 6.9) re-estimates the weights
``w = (nu + 1) / (nu + r^T Sigma_r^-1 r)`` (Eq. 6.8) and ``Sigma_r = mean(w r r^T)`` by
expectation-maximisation: up to ``scale_em_iterations`` E and M steps, started from the
previous iteration's ``Sigma_r`` (on the first iteration of a level from unit weights, as DVO).
The weights use the dissertation's ``nu + 1``; DVO's code uses the bivariate maximum-likelihood
``nu + 2``. A level stops (DVO ``DenseTracker::match``) when the increment's largest component
falls below ``precision``; when the negative log-likelihood ``0.5 log det Sigma_r +
0.5 (nu + 1) mean log(1 + r^T Sigma_r^-1 r / nu)`` (the objective these weights reweight) rises,
and then the last step is undone; or after ``max_iterations_per_level``.

*Warp and Jacobian: forward compositional.* The increment is applied on the left,
``G <- exp(dxi) G``, and the Jacobian is taken at the current estimate from the target images'
gradients (central differences) sampled at x', which are precomputed once per target frame and
level (DVO's "acceleration structure"): with ``g = grad I'(x') dpi/dq(q)`` (a 3-vector),
``dr_I/dxi = [q x g, g]``, and ``dr_Z/dxi = [q x h, h]`` with
``h = grad Z'(x') dpi/dq(q) - e_z``. Sampling is bilinear (``cv2.remap``). A correspondence is
used when x' and its 2x2 neighbourhood lie in the target image and, with the depth term, when
the four target depths and their gradients are valid, the point passes DVO's occlusion test
(the target depth is not in front of the warped point by more than ``occlusion_sigmas``
standard deviations of Kinect noise, ``sigma_z = 0.0012 + 0.0019 (z - 0.4)^2`` m, Nguyen et al.
2012), and the target surface there is not steeper than ``max_depth_slope`` (``|dZ/dX|`` and
``|dZ/dY|``, i.e. ``|dZ/du| f / Z``). That last test is not DVO's: on depth edges the bilinear
depth ramps across one pixel, its huge gradient dominates the normal equations and every step
shrinks to a fraction of a pixel. Dropping those points (with one EM step per iteration) cut
the Gauss-Newton iterations per pair from 102 to 34 on the shared ICL-NUIM frames and from 40
to 30 on TUM fr1/desk, and lowered the mean error from 0.09 to 0.05 mm and from 2.80 to
2.64 mm. The normal equations are the Gram matrix of the whitened, weighted Jacobian stacked
with the residual, a (7, 2M) float32 array.

Covariance: ``(sum_i w_i J_i^T Sigma_r^-1 J_i)^-1`` at the last accepted estimate of the
finest level, in rad^2 / m^2; pixels are treated as independent, so it is over-confident by a
large factor, which the keyframe rule (a ratio) and the pose graph (relative weights) tolerate.

References
----------
Dissertation 6.2.1, Eqs. 6.1-6.9. C. Kerl, J. Sturm, D. Cremers, "Robust odometry estimation
for RGB-D cameras", ICRA 2013 (tum-vision/dvo_slam ``DenseTracker``). C. V. Nguyen, S. Izadi,
D. Lovell, "Modeling Kinect sensor noise for improved 3D reconstruction and tracking",
3DIMPVT 2012.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError
from algorithms.geometry import transform_from_twist
from algorithms.reconstruction.odometry.frames import DvoFrame, _as_dvo_frame, _Level
from algorithms.reconstruction.odometry.params import DvoParams
from algorithms.reconstruction.odometry.result import OdometryResult
from algorithms.results import FitFailure
from algorithms.types import CameraIntrinsics, Pose, RGBDFrame

__all__ = ["ResidualImages", "dvo_odometry", "dvo_residual_images"]

#: Floors of the scale matrix's diagonal: the variance of uint8 intensity quantisation,
#: (1/255)^2 / 12, and of TUM's depth quantisation, (1/5000 m)^2 / 12. They keep Sigma_r
#: invertible when the residuals vanish (identical or noise-free rendered frames).
_MIN_INTENSITY_VAR = (1.0 / 255.0) ** 2 / 12.0
_MIN_DEPTH_VAR_M2 = (1.0 / 5000.0) ** 2 / 12.0
#: Relative change of Sigma_r below which the EM iterations of one Gauss-Newton step stop.
_EM_RELATIVE_TOL = 1e-3


@dataclass
class _Eval:
    """Residuals and Jacobian ingredients at one estimate (M valid correspondences).

    ``r[k]`` is the (M,) residual of channel ``names[k]`` and ``g[k]`` its (3, M) derivative
    with respect to the warped point ``q``.
    """

    count: int
    q: NDArray         # (3, M) warped points
    sel: NDArray       # (M,) indices into the level's source points
    names: tuple[str, ...]
    r: list[NDArray]
    g: list[NDArray]

    def channel(self, name: str) -> NDArray | None:
        """The residual of channel ``name``, None when it is not stacked."""
        return self.r[self.names.index(name)] if name in self.names else None


#: Columns of the remap maps: OpenCV's remap wants both map dimensions below 32767.
_REMAP_COLUMNS = 1024


def _sample(image: NDArray[np.float32], u: NDArray[np.float32],
            v: NDArray[np.float32]) -> NDArray[np.float32]:
    """Bilinear samples of a (H, W, C) image at (u, v), as a (C, M) array.

    OpenCV 5.1's ``remap`` with float maps interpolates 1-, 3- and 4-channel float images
    exactly, but rounds the coordinates of 2-, 5- and 6-channel images to 1/32 pixel (measured),
    which turns the cost into a staircase and stalls Gauss-Newton; hence 3- and 4-channel
    lookups only. It touches all four neighbours, so a missing (NaN) neighbour gives NaN.
    """
    m = u.size
    if m == 0:
        return np.zeros((image.shape[2] if image.ndim == 3 else 1, 0), np.float32)
    rows = -(-m // _REMAP_COLUMNS)
    mu = np.zeros(rows * _REMAP_COLUMNS, np.float32)
    mv = np.zeros(rows * _REMAP_COLUMNS, np.float32)
    mu[:m], mv[:m] = u, v
    out = cv2.remap(image, mu.reshape(rows, _REMAP_COLUMNS), mv.reshape(rows, _REMAP_COLUMNS),
                    cv2.INTER_LINEAR)
    return np.ascontiguousarray(out.reshape(rows * _REMAP_COLUMNS, -1)[:m].T)


def _evaluate(src: _Level, tgt: _Level, g: NDArray, params: DvoParams) -> _Eval:
    """Warp the source points by ``g``, sample the target and form residuals and gradients."""
    names = params.residuals.channels
    r = g[:3, :3].astype(np.float32)
    t = g[:3, 3].astype(np.float32)
    # 3x3 times 3xN without BLAS: OpenBLAS threads stall on a busy 2-core machine
    q = np.einsum("ij,jn->in", r, src.points)
    q += t[:, None]
    fx, fy = np.float32(tgt.fx), np.float32(tgt.fy)
    with np.errstate(divide="ignore", invalid="ignore"):
        iz = np.float32(1.0) / q[2]
        u = q[0] * iz
        u *= fx
        u += np.float32(tgt.cx)
        v = q[1] * iz
        v *= fy
        v += np.float32(tgt.cy)
        ok = q[2] > 0
        ok &= u >= 0
        ok &= v >= 0
        ok &= u < tgt.width - 1
        ok &= v < tgt.height - 1
    sel = np.flatnonzero(ok)
    us, vs = np.take(u, sel), np.take(v, sel)
    val = _sample(tgt.lookup_i, us, vs) if "intensity" in names else None  # I, dI/du, dI/dv
    zval = nval = None
    if params.residuals.geometric:
        zval = _sample(tgt.lookup_z, us, vs)        # (3, M): Z, dZ/du, dZ/dv
        izs = np.take(iz, sel)
        gap = zval[0] - np.take(q[2], sel)
        # NaN (missing target depth or gradient) fails every comparison below
        with np.errstate(invalid="ignore"):
            if math.isfinite(params.occlusion_sigmas):
                # DVO's occlusion test: the target is in front of the point by > k sigma_z
                gap += np.float32(params.occlusion_sigmas) * np.take(src.sigma_z, sel)
                keep = gap > 0
            else:
                keep = np.isfinite(gap)
            # surface slope |dZ/dX|, |dZ/dY| = |dZ/du| f / Z at the warped point
            slope = np.float32(params.max_depth_slope)
            keep &= np.abs(zval[1]) * izs <= slope / fx
            keep &= np.abs(zval[2]) * izs <= slope / fy
        if "plane" in names:
            assert tgt.lookup_n is not None       # prepared with the plane term (frame key)
            nval = _sample(tgt.lookup_n, us, vs)    # (4, M): n, n . P
            keep &= np.isfinite(nval[3])
        if not keep.all():
            k = np.flatnonzero(keep)
            sel = np.take(sel, k)
            zval = np.take(zval, k, axis=1)
            if val is not None:
                val = np.take(val, k, axis=1)
            if nval is not None:
                nval = np.take(nval, k, axis=1)
    q = np.take(q, sel, axis=1)
    iz = np.take(iz, sel)
    rs: list[NDArray] = []
    gs: list[NDArray] = []
    for name in names:
        if name == "intensity":
            assert val is not None
            rs.append(val[0] - np.take(src.intensity, sel))
            gs.append(_projected_gradient(val[1], val[2], q, iz, fx, fy))
        elif name == "depth":
            assert zval is not None
            rs.append(zval[0] - q[2])
            g_z = _projected_gradient(zval[1], zval[2], q, iz, fx, fy)
            g_z[2] -= np.float32(1.0)                      # d(-q_z)/dq
            gs.append(g_z)
        else:                                              # plane: n . q - n . P'
            assert nval is not None
            rs.append(np.einsum("in,in->n", nval[:3], q) - nval[3])
            gs.append(np.ascontiguousarray(nval[:3]))
    return _Eval(sel.size, q, sel, names, rs, gs)


def _projected_gradient(du: NDArray, dv: NDArray, q: NDArray, iz: NDArray,
                        fx: np.float32, fy: np.float32) -> NDArray:
    """``grad f(x') dpi/dq`` for image gradients ``(du, dv)`` at ``x' = pi(q)``, (3, M)."""
    out = np.empty((3, du.size), np.float32)
    np.multiply(du, iz, out=out[0])
    out[0] *= fx
    np.multiply(dv, iz, out=out[1])
    out[1] *= fy
    np.multiply(out[0], q[0], out=out[2])
    out[2] += out[1] * q[1]
    out[2] *= -iz
    return out


def _scale_floor(names: tuple[str, ...]) -> NDArray:
    """Diagonal floor of ``Sigma_r``, per channel."""
    return np.array([_MIN_INTENSITY_VAR if n == "intensity" else _MIN_DEPTH_VAR_M2
                     for n in names])


def _stack(ev: _Eval) -> NDArray:
    """Residuals as (d, M) float32."""
    return ev.r[0][None, :] if len(ev.r) == 1 else np.stack(ev.r)


def _mahalanobis(res: NDArray, prec: NDArray) -> NDArray:
    if res.shape[0] == 1:
        return res[0] * res[0] * np.float32(prec[0, 0])
    if res.shape[0] == 2:
        a, b, c = (np.float32(prec[0, 0]), np.float32(prec[0, 1]), np.float32(prec[1, 1]))
        r0, r1 = res[0], res[1]
        return r0 * (a * r0 + np.float32(2.0) * b * r1) + c * r1 * r1
    return np.einsum("in,in->n", res, prec.astype(np.float32) @ res)


def _t_weights(delta: NDArray, dof: float) -> NDArray:
    if math.isinf(dof):
        return np.ones_like(delta)
    return np.float32(dof + 1.0) / (np.float32(dof) + delta)


def _weighted_scale(res: NDArray, w: NDArray, floor: NDArray) -> NDArray:
    s = _gram(np.concatenate([res * np.sqrt(w)])) / res.shape[1]
    s = 0.5 * (s + s.T)
    s[np.diag_indices_from(s)] = np.maximum(np.diag(s), floor)
    return s


def _estimate_scale(res: NDArray, scale: NDArray | None, params: DvoParams,
                    floor: NDArray) -> tuple[NDArray, NDArray, float]:
    """EM for the t-distribution's scale: returns ``Sigma_r``, the weights and the objective."""
    if scale is None:                          # first iteration of a level: unit weights
        scale = _weighted_scale(res, np.ones(res.shape[1], np.float32), floor)
    for _ in range(params.scale_em_iterations):
        w = _t_weights(_mahalanobis(res, np.linalg.inv(scale)), params.dof)
        new = _weighted_scale(res, w, floor)
        change = np.max(np.abs(new - scale) / np.sqrt(np.outer(np.diag(scale), np.diag(scale))))
        scale = new
        if change < _EM_RELATIVE_TOL:
            break
    prec = np.linalg.inv(scale)
    delta = _mahalanobis(res, prec)
    w = _t_weights(delta, params.dof)
    _, logdet = np.linalg.slogdet(scale)
    if math.isinf(params.dof):
        nll = 0.5 * logdet + 0.5 * float(np.mean(delta, dtype=np.float64))
    else:
        # float32 log(1 + x), not log1p: numpy's float32 log1p is not vectorised (3x slower)
        terms = np.log(np.float32(1.0) + delta * np.float32(1.0 / params.dof))
        nll = 0.5 * logdet + 0.5 * (params.dof + 1.0) * float(np.mean(terms, dtype=np.float64))
    return scale, w, nll


def _gram(rows: NDArray) -> NDArray[np.float64]:
    """``rows @ rows.T`` (float64) by one dot product per pair of rows.

    ``np.dot`` of two float32 vectors (BLAS ``sdot``) is 3-4x faster here than ``einsum`` or a
    matrix product, and accumulates more accurately.
    """
    k = rows.shape[0]
    out = np.empty((k, k))
    for i in range(k):
        for j in range(i, k):
            out[i, j] = out[j, i] = np.dot(rows[i], rows[j])
    return out


def _normal_equations(ev: _Eval, w: NDArray, scale: NDArray) -> tuple[NDArray, NDArray]:
    """``H = sum w J^T Sigma^-1 J`` and ``b = sum w J^T Sigma^-1 r`` (float64).

    The residuals are whitened, ``Sigma^-1 = U^T U`` with U upper triangular, so every
    correspondence gives ``d`` rows ``sqrt(w) U J`` (one per residual: row k combines the
    residuals ``j >= k`` with weights ``U[k, j]``), and the weighted, whitened Jacobian and
    residual are stacked as one (7, d M) array whose Gram matrix holds ``H`` and ``b``.
    """
    u = np.linalg.cholesky(np.linalg.inv(scale)).T.astype(np.float32)
    sw = np.sqrt(w)
    m = ev.count
    q = ev.q
    d = len(ev.r)
    parts: list[tuple[NDArray, NDArray, NDArray]] = []
    for k in range(d):
        if d == 1:
            parts.append((ev.g[0], ev.r[0], u[0, 0] * sw))
        elif k == d - 1:
            parts.append((ev.g[k], ev.r[k], u[k, k] * sw))
        else:
            a = u[k, k] * ev.g[k]
            r = u[k, k] * ev.r[k]
            for j in range(k + 1, d):
                a = a + u[k, j] * ev.g[j]
                r = r + u[k, j] * ev.r[j]
            parts.append((a, r, sw))
    aug = np.empty((7, m * len(parts)), np.float32)
    for k, (a, r, scale_k) in enumerate(parts):
        cols = slice(k * m, (k + 1) * m)
        a = a * scale_k
        # d r / d xi = [q x a, a] for xi = [omega, v] (left perturbation)
        np.multiply(q[1], a[2], out=aug[0, cols])
        aug[0, cols] -= q[2] * a[1]
        np.multiply(q[2], a[0], out=aug[1, cols])
        aug[1, cols] -= q[0] * a[2]
        np.multiply(q[0], a[1], out=aug[2, cols])
        aug[2, cols] -= q[1] * a[0]
        aug[3:6, cols] = a
        np.multiply(r, scale_k, out=aug[6, cols])
    gram = _gram(aug)
    return gram[:6, :6], gram[:6, 6]


@dataclass(frozen=True)
class _Accepted:
    """A level's last accepted estimate: its Gauss-Newton matrix, ``Sigma_r`` and evaluation."""

    hessian: NDArray
    scale: NDArray
    ev: _Eval


@dataclass
class _LevelOutcome:
    g: NDArray
    accepted: _Accepted | None       # None when no iteration was accepted
    iterations: int
    reason: str
    points: int


def _run_level(src: _Level, tgt: _Level, g: NDArray, params: DvoParams) -> _LevelOutcome:
    floor = _scale_floor(params.residuals.channels)
    scale = None                       # DVO: unit weights on a level's first iteration
    best_nll = math.inf
    prev: tuple[NDArray, _Accepted] | None = None   # g and the last accepted estimate
    iterations = 0
    reason = "iteration limit"
    for _ in range(params.max_iterations_per_level):
        ev = _evaluate(src, tgt, g, params)
        if ev.count < params.min_constraints:
            reason = "too few constraints"
            if prev is not None:
                g = prev[0]
            break
        res = _stack(ev)
        new_scale, w, nll = _estimate_scale(res, scale, params, floor)
        if prev is not None and nll > best_nll:   # best_nll is inf until one is accepted
            g = prev[0]
            reason = "likelihood increased"
            break
        iterations += 1
        hess, b = _normal_equations(ev, w, new_scale)
        prev = (g, _Accepted(hess, new_scale, ev))
        scale, best_nll = new_scale, nll
        try:
            step = -np.linalg.solve(hess, b)
        except np.linalg.LinAlgError:
            reason = "singular normal equations"
            break
        g = transform_from_twist(step) @ g
        if np.max(np.abs(step)) < params.precision:
            reason = "increment below precision"
            break
    n = src.points.shape[1]
    return _LevelOutcome(g, None if prev is None else prev[1], iterations, reason, n)


def dvo_odometry(source: RGBDFrame | DvoFrame | tuple[NDArray, NDArray],
                 target: RGBDFrame | DvoFrame | tuple[NDArray, NDArray],
                 intrinsics: CameraIntrinsics | None = None,
                 params: DvoParams | None = None,
                 init: NDArray | None = None) -> OdometryResult | FitFailure:
    """Dense RGB-D odometry between two frames (DVO, dissertation Eqs. 6.1-6.9).

    Parameters
    ----------
    source, target : RGBDFrame, DvoFrame or (gray, depth_m) tuple
        The frames F and F' of Eq. 6.4; a :class:`DvoFrame` from :func:`prepare_frame` skips
        the pyramid construction. Both must have the same size.
    intrinsics : CameraIntrinsics, optional
        Of both frames; required with tuples, otherwise taken from the frames. Lens
        distortion coefficients are ignored (pinhole model, as DVO and Open3D).
    params : DvoParams, optional
    init : (4, 4) array_like, optional
        Initial ``target_from_source`` (identity by default), a rigid transform.

    Returns
    -------
    OdometryResult or FitFailure
        ``target_from_source`` maps source-camera points into the target camera. The
        residual statistics and the covariance are those of the last accepted iteration of
        the finest level that ran. A falsy failure (method ``"dvo"``) when no pyramid level
        offered ``min_constraints`` valid correspondences (for example the source has no valid
        depth in range, the target has none under the warped points, or the initial motion
        moves everything out of view).

    Raises
    ------
    ValidationError
        Frames of different sizes or intrinsics, or malformed inputs.

    Examples
    --------
    >>> res = dvo_odometry(frame_a, frame_b)                       # doctest: +SKIP
    >>> camera_b_from_a = res.target_from_source                   # doctest: +SKIP

    References
    ----------
    Dissertation 6.2.1; Kerl, Sturm & Cremers, ICRA 2013 and IROS 2013.
    """
    params = params or DvoParams()
    src = _as_dvo_frame(source, intrinsics, params, "source")
    tgt = _as_dvo_frame(target, intrinsics, params, "target")
    if (src.width, src.height) != (tgt.width, tgt.height):
        raise ValidationError(f"source is {src.width}x{src.height} but target is "
                              f"{tgt.width}x{tgt.height}; both frames must have the same size")
    if src.intrinsics != tgt.intrinsics:
        raise ValidationError(f"source and target intrinsics differ ({src.intrinsics} vs "
                              f"{tgt.intrinsics}); DVO assumes one camera")
    g = _initial_transform(init)
    finest = src.levels[params.last_level]
    if finest.points.shape[1] < params.min_constraints:
        return FitFailure(
            "dvo", f"source frame has {finest.points.shape[1]} pixels with valid depth in "
            f"({params.min_depth_m}, {params.max_depth_m}] m at pyramid level "
            f"{params.last_level}; DVO needs at least {params.min_constraints}",
            finest.points.shape[1])
    total_iterations = 0
    # the finest level that accepted an estimate (normally last_level), and that estimate
    finest_run: tuple[_LevelOutcome, _Accepted] | None = None
    for level in range(params.first_level, params.last_level - 1, -1):
        out = _run_level(src.levels[level], tgt.levels[level], g, params)
        g = out.g
        total_iterations += out.iterations
        if out.accepted is not None:
            finest_run = (out, out.accepted)
    last = out
    if finest_run is None:
        return FitFailure(
            "dvo", "no valid correspondences between source and target at any pyramid level "
            f"(levels {params.first_level}..{params.last_level}; fewer than "
            f"{params.min_constraints}): the target has no valid depth under the warped source "
            "points, or the initial motion moves them out of view", finest.points.shape[1])
    outcome, accepted = finest_run
    # the covariance is that of the finest level that ran (normally last_level)
    try:
        covariance = np.linalg.inv(accepted.hessian)
    except np.linalg.LinAlgError:
        covariance = np.full((6, 6), np.inf)
    covariance = 0.5 * (covariance + covariance.T)
    ev = accepted.ev
    converged = (last.accepted is not None
                 and last.reason in ("increment below precision", "likelihood increased"))
    r_i = ev.channel("intensity")
    r_g = ev.channel("depth")
    r_g = ev.channel("plane") if r_g is None else r_g

    def rms(x: NDArray | None) -> float:
        return math.nan if x is None else float(np.sqrt(np.mean(x.astype(np.float64) ** 2)))

    return OdometryResult(
        target_from_source=_orthonormalize(g),
        covariance=covariance,
        iterations=total_iterations,
        residual_rms=rms(r_i),
        valid_fraction=ev.count / max(1, outcome.points),
        converged=bool(converged),
        reason=last.reason,
        depth_residual_rms_m=rms(r_g),
        residual_scale=accepted.scale,
        engine="dvo",
    )


def _initial_transform(init: Any) -> NDArray:
    """``init`` as a (4, 4) float64 rigid transform (identity for None), or raise."""
    if init is None:
        return np.eye(4)
    try:
        return Pose.from_matrix(init).matrix
    except ValidationError as exc:
        raise ValidationError(f"init: expected a rigid (4, 4) target_from_source; {exc}") from None


def _orthonormalize(g: NDArray) -> NDArray:
    """Project the rotation block onto SO(3) (float32 products drift by ~1e-7)."""
    out = np.array(g, dtype=np.float64)
    u, _, vt = np.linalg.svd(out[:3, :3])
    r = u @ vt
    if np.linalg.det(r) < 0:
        u[:, -1] *= -1
        r = u @ vt
    out[:3, :3] = r
    out[3] = [0.0, 0.0, 0.0, 1.0]
    return out


@dataclass(frozen=True, eq=False)
class ResidualImages:
    """Per-pixel residuals and weights of one pair at one level (for inspection and tests).

    Attributes
    ----------
    intensity, depth_m, plane_m, weight : (H_l, W_l) float32 ndarray
        ``r_I``, ``r_Z``, ``r_P`` and the t-distribution weight at each source pixel; NaN
        where the pixel gives no valid correspondence or the residual is not stacked.
    scale : (d, d) float64 ndarray
        ``Sigma_r`` estimated by EM at this estimate (order of ``DvoResiduals.channels``).
    level : int
    """

    intensity: NDArray[np.float32]
    depth_m: NDArray[np.float32]
    weight: NDArray[np.float32]
    scale: NDArray[np.float64]
    level: int
    plane_m: NDArray[np.float32] | None = None


def dvo_residual_images(source: RGBDFrame | DvoFrame | tuple[NDArray, NDArray],
                        target: RGBDFrame | DvoFrame | tuple[NDArray, NDArray],
                        target_from_source: NDArray,
                        intrinsics: CameraIntrinsics | None = None,
                        params: DvoParams | None = None,
                        level: int | None = None,
                        em_iterations: int = 20) -> ResidualImages:
    """Residual and weight images of Eqs. 6.6-6.8 at a given estimate.

    Parameters
    ----------
    source, target, intrinsics, params
        As for :func:`dvo_odometry`.
    target_from_source : (4, 4) array_like
    level : int, optional
        Pyramid level (default ``params.last_level``).
    em_iterations : int
        EM iterations for ``Sigma_r``, started from unit weights.

    Returns
    -------
    ResidualImages
    """
    params = params or DvoParams()
    src = _as_dvo_frame(source, intrinsics, params, "source")
    tgt = _as_dvo_frame(target, intrinsics, params, "target")
    level = params.last_level if level is None else level
    if level not in src.levels:
        raise ValidationError(f"level: expected one of {sorted(src.levels)}, got {level!r}")
    g = np.array(target_from_source, dtype=np.float64)
    ev = _evaluate(src.levels[level], tgt.levels[level], g, params)
    lv = src.levels[level]
    shape = (lv.height, lv.width)
    images = {name: np.full(shape, np.nan, np.float32)
              for name in ("intensity", "depth", "plane", "weight")}
    d = len(ev.names)
    if ev.count == 0:
        return ResidualImages(images["intensity"], images["depth"], images["weight"],
                              np.full((d, d), np.nan), level, images["plane"])
    res = _stack(ev)
    em = dataclasses.replace(params, scale_em_iterations=em_iterations)
    scale, w, _ = _estimate_scale(res, None, em, _scale_floor(ev.names))
    pix = lv.pixel_index[ev.sel]
    for name, r in zip(ev.names, ev.r):
        images[name].ravel()[pix] = r
    images["weight"].ravel()[pix] = w
    return ResidualImages(images["intensity"], images["depth"], images["weight"], scale, level,
                          images["plane"])
