"""Parameters of the dense odometry, and the checks the package's parameter records share.

:class:`DvoParams` holds the settings of :func:`~algorithms.reconstruction.odometry.dvo_odometry`
(DVO's ``DenseTracker::Config`` defaults, dissertation 6.2.1). The ``_check_*`` helpers validate
the fields of every parameter record of the package (closed choices go through
:func:`algorithms.checks.coerce_enum`) and name the record and field that is wrong.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from algorithms.checks import coerce_enum
from algorithms.errors import ValidationError

__all__ = ["DvoParams", "DvoResiduals"]


class DvoResiduals(enum.StrEnum):
    """Which residuals DVO stacks (a ``str`` enum: ``"intensity_depth"`` is accepted).

    ``INTENSITY`` is the photometric residual alone, Eq. 6.6 with a univariate t-distribution
    (Kerl et al. ICRA 2013); ``INTENSITY_DEPTH`` adds the depth residual, Eq. 6.7, as DVO-SLAM
    does (Kerl et al. IROS 2013). The ``PLANE`` variants add the geometric point-to-plane
    residual ``r_P = n'(x') . (G p - P'(x'))`` (the warped point's distance to the target's
    tangent plane, the ICP term of KinectFusion and ElasticFusion): ``INTENSITY_DEPTH_PLANE``
    beside both, ``INTENSITY_PLANE`` instead of the depth term (ElasticFusion's pair), and
    ``DEPTH_PLANE`` without the photometric term, for colour that is misregistered against
    depth or missing. Every residual enters one multivariate t-distribution whose scale matrix
    EM re-estimates on every iteration, so the terms weight themselves by their spread, as
    DVO-SLAM weights its two (a blurred or shifted colour image widens ``sigma_I`` and so
    lowers the photometric weight); the testbed's addition, not the chapter's.
    """

    INTENSITY = "intensity"
    INTENSITY_DEPTH = "intensity_depth"
    INTENSITY_DEPTH_PLANE = "intensity_depth_plane"
    INTENSITY_PLANE = "intensity_plane"
    DEPTH_PLANE = "depth_plane"

    @property
    def channels(self) -> tuple[str, ...]:
        """The stacked residuals in order, of ``"intensity"``, ``"depth"``, ``"plane"``."""
        return {"intensity": ("intensity",), "intensity_depth": ("intensity", "depth"),
                "intensity_depth_plane": ("intensity", "depth", "plane"),
                "intensity_plane": ("intensity", "plane"),
                "depth_plane": ("depth", "plane")}[self.value]

    @property
    def geometric(self) -> bool:
        """A depth or plane residual is stacked (the target's depth is sampled)."""
        return self is not DvoResiduals.INTENSITY


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


def _is_real(v: Any) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)


def _check_int(owner: str, name: str, value: Any, minimum: int) -> None:
    if not _is_int(value) or value < minimum:
        raise ValidationError(f"{owner}.{name}: expected an integer >= {minimum}, got {value!r}")


def _check_real(owner: str, name: str, value: Any, *, minimum: float = 0.0,
                strict: bool = False, allow_inf: bool = False) -> None:
    ok = _is_real(value) and not math.isnan(value) and (allow_inf or math.isfinite(value))
    ok = ok and (value > minimum if strict else value >= minimum)
    if not ok:
        rel = ">" if strict else ">="
        extra = " (inf allowed)" if allow_inf else ""
        raise ValidationError(f"{owner}.{name}: expected a finite number {rel} {minimum}{extra}, "
                              f"got {value!r}")


@dataclass(frozen=True, kw_only=True)
class DvoParams:
    """Parameters of the dense odometry (dissertation 6.2.1; DVO ``DenseTracker::Config``).

    Attributes
    ----------
    first_level : int
        Coarsest pyramid level, where the iterations start (DVO ``FirstLevel``: 3, i.e. 80x60 for
        a 640x480 input).
    last_level : int
        Finest level used (DVO ``LastLevel``: 1, i.e. 320x240 for a 640x480 input; 0 runs at
        full resolution at four times the cost).
    max_iterations_per_level : int
        Gauss-Newton iterations per level at most (DVO ``MaxIterationsPerLevel``: 100; the
        likelihood or increment criterion ends a level after 5-15 in practice).
    precision : float
        A level ends when the largest component of the increment (rad and m) is below this (DVO
        ``Precision``: 5e-7).
    dof : float
        Degrees of freedom ``nu`` of the t-distribution (dissertation Eq. 6.8 and DVO: 5);
        ``inf`` gives unit weights (plain Gaussian least squares, DVO ``UseWeighting=false``).
    residuals : DvoResiduals
        Photometric only, or photometric and depth (dissertation 6.2.1 / DVO-SLAM: both,
        the default), or with the point-to-plane term (:class:`DvoResiduals`).
    scale_em_iterations : int
        EM iterations at most (E step: weights, M step: ``Sigma_r``) per Gauss-Newton
        iteration, started from the last ``Sigma_r``; they stop early once ``Sigma_r`` changes
        by less than 0.1 %. The dissertation asks for the EM re-estimate on each iteration
        without a count; DVO's tracker does 1. 3 is the testbed's choice: it cut the
        Gauss-Newton iterations per pair from 34 to 16 (ICL-NUIM frames) and from 30 to 22
        (TUM fr1/desk) at the same error (measured on the shared frames).
    min_depth_m, max_depth_m : float
        Source and target depths outside this range count as missing (Open3D
        ``OdometryOption`` defaults 0 and 4 m; a Kinect v1 measures up to about 4-5 m).
    intensity_gradient_threshold : float
        Pixel selection (DVO's ``ValidPointAndGradientThresholdPredicate``): a source pixel
        with valid depth is used when ``|dI/du|`` or ``|dI/dv|`` (intensity in [0, 1] per pixel
        of the level) reaches this, or ``|dZ/du|`` or ``|dZ/dv|`` reaches
        ``depth_gradient_threshold`` (DVO ``IntensityDerivativeThreshold``: 0). Either
        threshold at 0 therefore keeps every valid pixel, DVO's default. Both positive is
        DVO's documented speed option: textureless, flat pixels carry little information.
    depth_gradient_threshold : float
        The depth test of the same rule, metres per pixel of the level (DVO
        ``DepthDerivativeThreshold``: 0).
    occlusion_sigmas : float
        A correspondence is dropped when the target depth is in front of the warped point by
        more than this many sigma_z of Kinect noise (DVO's occlusion test: 20); ``inf`` keeps
        all.
    max_depth_slope : float
        With the depth term, a correspondence is dropped where the target surface is steeper
        than this, ``|dZ/dX|`` or ``|dZ/dY|`` (3: about 72 degrees from the image plane). Not in
        DVO; the testbed's choice (module docstring): on depth edges and grazing surfaces
        the depth gradient is meaningless and stalls Gauss-Newton. ``inf`` keeps all.
    min_constraints : int
        Fewer valid correspondences than this end a level (DVO: 6, the number of unknowns).
    """

    first_level: int = 3
    last_level: int = 1
    max_iterations_per_level: int = 100
    precision: float = 5e-7
    dof: float = 5.0
    residuals: DvoResiduals = DvoResiduals.INTENSITY_DEPTH
    scale_em_iterations: int = 3
    min_depth_m: float = 0.0
    max_depth_m: float = 4.0
    intensity_gradient_threshold: float = 0.0
    depth_gradient_threshold: float = 0.0
    occlusion_sigmas: float = 20.0
    max_depth_slope: float = 3.0
    min_constraints: int = 6

    def __post_init__(self) -> None:
        o = "DvoParams"
        _check_int(o, "first_level", self.first_level, 0)
        _check_int(o, "last_level", self.last_level, 0)
        if self.last_level > self.first_level:
            raise ValidationError(f"{o}: last_level ({self.last_level}) must not exceed "
                                  f"first_level ({self.first_level}); level 0 is the finest")
        _check_int(o, "max_iterations_per_level", self.max_iterations_per_level, 1)
        _check_real(o, "precision", self.precision)
        _check_real(o, "dof", self.dof, strict=True, allow_inf=True)
        object.__setattr__(self, "residuals",
                           coerce_enum(f"{o}.residuals", self.residuals, DvoResiduals))
        _check_int(o, "scale_em_iterations", self.scale_em_iterations, 1)
        _check_real(o, "min_depth_m", self.min_depth_m)
        _check_real(o, "max_depth_m", self.max_depth_m, strict=True)
        if self.max_depth_m <= self.min_depth_m:
            raise ValidationError(f"{o}: max_depth_m ({self.max_depth_m}) must exceed "
                                  f"min_depth_m ({self.min_depth_m})")
        _check_real(o, "intensity_gradient_threshold", self.intensity_gradient_threshold)
        _check_real(o, "depth_gradient_threshold", self.depth_gradient_threshold)
        _check_real(o, "occlusion_sigmas", self.occlusion_sigmas, strict=True, allow_inf=True)
        _check_real(o, "max_depth_slope", self.max_depth_slope, strict=True, allow_inf=True)
        _check_int(o, "min_constraints", self.min_constraints, 6)

    @property
    def _frame_key(self) -> tuple:
        """The fields a :class:`DvoFrame` depends on."""
        return (self.first_level, self.last_level, self.min_depth_m, self.max_depth_m,
                self.intensity_gradient_threshold, self.depth_gradient_threshold,
                "plane" in self.residuals.channels)
