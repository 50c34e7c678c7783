"""The cost of Eq. 6.23 as a residual vector (6.2.4, steps 1-9).

``_Problem`` holds the rays of the fruit pixels of key-frame A, the descriptors read there and
the spline field of key-frame B; for a parameter vector (centre offset, log semi-axes, rotation
vector) it intersects the rays with the ellipsoid, reprojects the points into B and returns the
residuals whose sum of squares is ``chi``, with the miss, ratio and depth penalties.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from algorithms.geometry import matrix_from_rotvec_scalar
from algorithms.reconstruction.sift_fit.params import PenaltyForm, SiftFitParams
from algorithms.reconstruction.sift_fit.spline import _DescriptorSpline
from algorithms.types import CameraIntrinsics, Ellipsoid, Pose

__all__: list[str] = []


@dataclass(frozen=True)
class _Geometry:
    semi_axes: NDArray[np.float64]
    hit: NDArray[np.bool_]       # (N,) ray meets Q in front of camera A
    depth_a: NDArray[np.float64]  # (N,) camera-A z of p_i (valid where hit)
    valid: NDArray[np.bool_]     # (N,) hit, and x'_i exists inside B's descriptor area
    uv_b: NDArray[np.float64]    # (n_valid, 2) x'_i


@dataclass(frozen=True)
class _Evaluation:
    n_missed: int
    n_outside: int
    ratio_penalty: float
    depth_penalty: float
    mean_depth_m: float


@dataclass
class _Problem:
    origin: NDArray[np.float64]       # camera A centre, world
    directions: NDArray[np.float64]   # (N, 3) world ray directions, camera-A z component 1
    desc_a: NDArray[np.float32]       # (N, 128)
    camera_b_from_world: Pose
    intrinsics: CameraIntrinsics
    field_b: _DescriptorSpline
    grid_limits: tuple[float, float, float, float]  # x0, x1, y0, y1 of the descriptor centres
    center0: NDArray[np.float64]
    log_axes0: NDArray[np.float64]
    rotation0: NDArray[np.float64]
    params: SiftFitParams
    reference_depth_m: float
    metres_per_px: float = float("nan")  # a pixel of A at the reference depth

    def unpack(self, theta: NDArray[np.float64]
               ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Centre, semi-axes and rotation of the parameter vector."""
        return (self.center0 + theta[:3], np.exp(self.log_axes0 + theta[3:6]),
                self.rotation0 @ matrix_from_rotvec_scalar(theta[6:9]))

    def ellipsoid(self, theta: NDArray[np.float64]) -> Ellipsoid:
        c, a, r = self.unpack(theta)
        return Ellipsoid(c, a, r)

    def fd_steps(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """Parameter steps that move the surface by about ``fd_step_px`` pixels of A."""
        a = np.exp(self.log_axes0 + theta[3:6])
        h = self.params.fd_step_px * self.metres_per_px
        return np.r_[np.full(3, h), h / a, np.full(3, h / a.max())]

    def step_is_wild(self, theta: NDArray[np.float64], step: NDArray[np.float64]) -> bool:
        """Whether LM must not try ``step`` (treated as a rejected step).

        That is an axis changed by more than a factor e, a turn of more than 1 rad, or the
        centre moved by more than the largest axis: a guard against huge steps along nearly
        singular directions, such as the spin of a spheroid about its major axis.
        """
        a = np.exp(self.log_axes0 + theta[3:6])
        return bool(np.max(np.abs(step[3:6])) > 1.0 or np.linalg.norm(step[6:9]) > 1.0
                    or np.linalg.norm(step[:3]) > a.max())

    def geometry(self, theta: NDArray[np.float64]) -> _Geometry:
        """Steps 1-2: ray-quadric intersections and their reprojections into B."""
        c, a, r = self.unpack(theta)
        # in the ellipsoid's unit-sphere frame the quadric is |y| = 1 (Ellipsoid.quadric = 0)
        o = (r.T @ (self.origin - c)) / a
        d = (self.directions @ r) / a
        qa = np.einsum("ij,ij->i", d, d)
        qb = d @ o
        qc = float(o @ o) - 1.0
        disc = qb * qb - qa * qc
        hit = disc >= 0.0
        root = np.sqrt(np.where(hit, disc, 0.0))
        t_near = (-qb - root) / qa
        t_far = (-qb + root) / qa
        t = np.where(t_near > 0.0, t_near, t_far)  # far root: camera inside the ellipsoid
        hit &= t > 0.0
        points = self.origin + t[hit, None] * self.directions[hit]
        cam_b = self.camera_b_from_world.apply(points) if len(points) else np.zeros((0, 3))
        front = cam_b[:, 2] > 1e-9
        uv = np.full((len(points), 2), -1.0)
        if np.any(front):
            uv[front] = self.intrinsics.project(cam_b[front])
        x0, x1, y0, y1 = self.grid_limits
        inside = front & (uv[:, 0] >= x0) & (uv[:, 0] <= x1) & (uv[:, 1] >= y0) & (uv[:, 1] <= y1)
        valid = hit.copy()
        valid[hit] = inside
        return _Geometry(a, hit, t, valid, uv[inside])

    def residuals(self, theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], _Evaluation]:
        """Residual vector whose sum of squares is ``chi`` of Eq. 6.23, and its breakdown."""
        p = self.params
        g = self.geometry(theta)
        n = len(g.hit)
        res = np.empty(n + 2)
        res[:n] = math.sqrt(p.miss_penalty)
        if len(g.uv_b):
            diff = self.field_b.sample(g.uv_b) - self.desc_a[g.valid]
            res[:n][g.valid] = np.sqrt(np.einsum("ij,ij->i", diff, diff, dtype=np.float64))
        # ratio penalty (steps 7-8)
        ratio = float(g.semi_axes.max() / g.semi_axes.min())
        r_min, r_max = p.ratio_range
        ratio_excess = max(ratio / r_max - 1.0, r_min / ratio - 1.0, 0.0)
        res[n] = self._penalty_residual(ratio_excess, ratio > r_max or ratio < r_min,
                                        p.ratio_penalty)
        # mean-depth penalty (step 9); no hit at all counts as a full violation
        n_hit = int(np.count_nonzero(g.hit))
        if n_hit:
            mean_depth = float(np.mean(g.depth_a[g.hit]))
            change = abs(mean_depth / self.reference_depth_m - 1.0)
            res[n + 1] = self._penalty_residual(change - p.depth_tolerance,
                                                change > p.depth_tolerance, p.depth_penalty)
        else:
            mean_depth = float("nan")
            res[n + 1] = math.sqrt(p.depth_penalty)
        ev = _Evaluation(n_missed=n - n_hit, n_outside=n_hit - int(np.count_nonzero(g.valid)),
                         ratio_penalty=float(res[n] ** 2), depth_penalty=float(res[n + 1] ** 2),
                         mean_depth_m=mean_depth)
        return res, ev

    def _penalty_residual(self, excess: float, violated: bool, value: float) -> float:
        if not violated:
            return 0.0
        if self.params.penalty_form is PenaltyForm.STEP:
            return math.sqrt(value)
        return math.sqrt(value) * min(1.0, max(excess, 0.0) / self.params.hinge_width)
