"""Parameters and result of the SIFT-differences fit (6.2.4).

:class:`SiftFitParams` holds the penalties of Eq. 6.23 and the Levenberg-Marquardt settings,
:class:`PenaltyForm` the shape of the ratio and depth penalties, and :class:`SiftFit` what
:func:`~algorithms.reconstruction.sift_fit.fit_sift_differences` returns; ``_is_real`` is the
number check the package shares.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any, Literal, TypeGuard

import numpy as np

from algorithms.checks import coerce_enum
from algorithms.errors import ValidationError
from algorithms.segmentation.dsift import DenseSiftParams
from algorithms.types import Ellipsoid

__all__ = ["METHOD", "MIN_POINTS", "PenaltyForm", "SiftFit", "SiftFitParams"]

#: The ``method`` of this estimator's :class:`~algorithms.results.FitFailure`.
METHOD = "sift_differences"
#: Fewest fruit pixels the chapter allows ("n >= 10", statement of Eq. 6.22).
MIN_POINTS = 10


class PenaltyForm(enum.StrEnum):
    """Shape of the ratio and depth penalties ``sigma`` and ``zeta``.

    ``STEP`` is the chapter's (6.2.4 steps 8-9): the full penalty as soon as the bound is crossed.
    ``HINGE`` ramps the residual ``sqrt(penalty)`` linearly from 0 at the bound to its full value
    ``hinge_width`` (relative) past it, so that LM's finite differences see a slope.
    """

    STEP = "step"
    HINGE = "hinge"


def _is_real(value: object) -> TypeGuard[float | np.integer[Any] | np.floating[Any]]:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


@dataclass(frozen=True, kw_only=True)
class SiftFitParams:
    """Parameters of :func:`fit_sift_differences`.

    Attributes
    ----------
    miss_penalty : float
        ``rho``, the cost of a ray that misses the ellipsoid (or whose point has no ``x'_i`` in B),
        in squared descriptor distance (Eq. 6.23). 6.2.4 gives no value (6.3.1: "tuned
        experimentally"); 2 is the largest squared distance between two unit descriptors with
        non-negative entries (orthogonal ones), so a miss never costs less than a hit.
    ratio_penalty : float
        ``sigma`` (6.2.4 step 8: 5).
    ratio_range : tuple of float
        ``(r_min, r_max)``, the allowed major/minor axis ratio (6.2.4: "1 < r < 2" for pineapple;
        applied as the closed range, see the module docstring).
    depth_penalty : float
        ``zeta`` (6.2.4 step 9: 5).
    depth_tolerance : float
        Allowed relative change of the mean depth from the point cloud's average (6.2.4:
        "more than +-1.0 %": 0.01).
    penalty_form : PenaltyForm
        Step (the chapter's, default) or hinge shape of ``sigma`` and ``zeta``.
    hinge_width : float
        For ``HINGE``: relative excess past the bound (``r / r_max - 1``, or the relative depth
        change minus ``depth_tolerance``) at which the penalty reaches its step value. 0.01, one
        depth tolerance (not in the dissertation).
    max_iterations : int
        Most accepted LM steps (not in the dissertation; 0 evaluates Eq. 6.23 at the initial
        ellipsoid without optimising).
    max_points : int
        Most fruit pixels used (subsampled on an even lattice; module docstring). 6.2.4 uses all
        of them; 3000 keeps a fit to about a second (module docstring) while a pineapple at
        0.7 m covers 5000-10000 pixels of a 640x480 key-frame.
    fd_step_px : float
        Finite-difference step, as the displacement of the surface in pixels of image A at the
        reference depth (the centre step in metres is ``fd_step_px * depth / f``; the log-axis
        and rotation steps are that over the axis length). Not in the dissertation. 1 pixel: a
        step must flip some rays at the rim between hit and miss for LM to see ``rho`` at all,
        while the descriptors, pooled over 3-pixel bins, are still nearly linear over it. Over
        the 12 seeded starts of the module docstring the mean volume error was 14 % at 0.5 px,
        11 % at 1 px and 12 % at 2 px.
    step_tolerance_px : float
        LM stops when its step moves the surface by less than this many pixels (0.01).
    cost_tolerance : float
        LM stops when an accepted step lowers ``chi`` by less than this fraction (1e-6).
    initial_damping : float
        ``tau``: LM's damping starts at ``tau max(diag(J^T J))`` (1e-3, Madsen et al.'s value
        for a good initial guess).
    dense_sift : DenseSiftParams
        Dense SIFT of both key-frames. 6.2.4 does not give its parameters; the defaults are
        chapter 4.2's (bin size 3, step 1), whose segmentation 6.2.3 reuses.
    """

    miss_penalty: float = 2.0
    ratio_penalty: float = 5.0
    ratio_range: tuple[float, float] = (1.0, 2.0)
    depth_penalty: float = 5.0
    depth_tolerance: float = 0.01
    penalty_form: PenaltyForm = PenaltyForm.STEP
    hinge_width: float = 0.01
    max_iterations: int = 50
    max_points: int = 3000
    fd_step_px: float = 1.0
    step_tolerance_px: float = 0.01
    cost_tolerance: float = 1e-6
    initial_damping: float = 1e-3
    dense_sift: DenseSiftParams = field(default_factory=DenseSiftParams)

    def __post_init__(self) -> None:
        for name in ("miss_penalty", "ratio_penalty", "depth_penalty", "depth_tolerance"):
            _check_real(name, getattr(self, name), minimum=0.0)
        for name in ("hinge_width", "fd_step_px", "step_tolerance_px", "cost_tolerance",
                     "initial_damping"):
            _check_real(name, getattr(self, name), positive=True)
        rr = self.ratio_range
        if (not isinstance(rr, tuple | list) or len(rr) != 2 or not all(map(_is_real, rr))
                or not all(math.isfinite(v) for v in rr) or not 1.0 <= rr[0] < rr[1]):
            raise ValidationError(f"SiftFitParams.ratio_range: expected (r_min, r_max) with "
                                  f"1 <= r_min < r_max, got {rr!r}")
        object.__setattr__(self, "ratio_range", (float(rr[0]), float(rr[1])))
        object.__setattr__(self, "penalty_form", coerce_enum("SiftFitParams.penalty_form",
                                                             self.penalty_form, PenaltyForm))
        for name, low in (("max_iterations", 0), ("max_points", MIN_POINTS)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < low:
                raise ValidationError(f"SiftFitParams.{name}: expected an integer >= {low}, "
                                      f"got {v!r}")
        if not isinstance(self.dense_sift, DenseSiftParams):
            raise ValidationError(f"SiftFitParams.dense_sift: expected DenseSiftParams, got "
                                  f"{type(self.dense_sift).__name__}")


def _check_real(name: str, v: object, *, minimum: float | None = None,
                positive: bool = False) -> None:
    ok = (_is_real(v) and math.isfinite(v) and (not positive or v > 0)
          and (minimum is None or v >= minimum))
    if not ok:
        form = "a finite number > 0" if positive else f"a finite number >= {minimum}"
        raise ValidationError(f"SiftFitParams.{name}: expected {form}, got {v!r}")


@dataclass(frozen=True, eq=False)
class SiftFit:
    """Result of :func:`fit_sift_differences` (truthy).

    Attributes
    ----------
    ellipsoid : Ellipsoid
        The optimised ellipsoid, world frame.
    cost : float
        ``chi`` of Eq. 6.23 at ``ellipsoid`` (squared descriptor distances plus penalties).
    initial_cost : float
        ``chi`` at the initial ellipsoid.
    iterations : int
        Accepted LM steps.
    n_points : int
        Fruit pixels of A used (after subsampling and dropping pixels without a descriptor).
    n_missed : int
        Of those, rays that miss the final ellipsoid (each charged ``rho``).
    n_outside : int
        Rays that hit it but whose point is behind camera B or outside B's descriptor area
        (also charged ``rho``).
    ratio_penalty : float
        ``sigma`` term in ``cost`` (0 when the axis ratio is in range).
    depth_penalty : float
        ``zeta`` term in ``cost``.
    mean_depth_m : float
        Mean camera-A depth of the back-projected points on the final ellipsoid (NaN if none).
    reference_depth_m : float
        The depth ``zeta`` compares against (the point cloud's average, or the initial
        ellipsoid's).
    converged : bool
        LM stopped on a tolerance (step or cost change) rather than on ``max_iterations``.
    """

    ellipsoid: Ellipsoid
    cost: float
    initial_cost: float
    iterations: int
    n_points: int
    n_missed: int
    n_outside: int
    ratio_penalty: float
    depth_penalty: float
    mean_depth_m: float
    reference_depth_m: float
    converged: bool

    def __bool__(self) -> Literal[True]:
        return True

