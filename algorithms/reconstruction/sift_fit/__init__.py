"""Ellipsoid fit by minimising dense-SIFT differences between two key-frames (dissertation 6.2.4).

The "SIFT differences" method of chapter 6.2.4 ("Nonlinear Optimization") refines an ellipsoid
``Q``, initialised from the direct least-squares fit of the k-means-cleaned fruit point cloud, so
that the fruit pixels of key-frame ``I`` (image A here) and the pixels they map to in key-frame
``I'`` (image B) through the hypothesised surface look alike. For every fruit pixel ``x_i`` of A
(the 9-step summary of 6.2.4):

1. the ray of ``x_i`` is intersected with ``Q``: ``p_i`` is the nearest intersection in front of
   camera A (the smaller positive root of the ray-quadric quadratic
   ``[o + t d, 1] Q [o + t d, 1]^T = 0``, solved in the ellipsoid's unit-sphere frame);
2. ``p_i`` is reprojected into B, ``x'_i``;
3. - 4. the dense SIFT descriptor ``D(x_i)`` of A and ``D(x'_i)`` of B are read by cubic B-spline
   interpolation of the dense descriptor grids (``x'_i`` is sub-pixel; the grid of
   :func:`~algorithms.segmentation.dsift.dense_sift` is centred on half pixels, so ``D(x_i)`` is
   read the same way at the pixel centre);
5. the residual is the Euclidean distance ``d(D(x_i), D(x'_i))``;
6. a ray that misses ``Q`` gets the cost ``rho`` instead;
7. - 8. a major/minor axis ratio ``r`` outside ``(1, 2)`` adds ``sigma = 5``;
9. a mean depth of the back-projected points that differs from the point cloud's average depth
   by more than 1 % adds ``zeta = 5``.

The cost is Eq. 6.23,
``chi = sum_{x'_i exists} d(D(x_i), D(x'_i))^2 + sum_{x'_i does not exist} rho + sigma + zeta``,
written as a residual vector whose sum of squares is ``chi``: one entry per fruit pixel (the
distance, or ``sqrt(rho)`` for a miss) and two entries ``sqrt(sigma)``, ``sqrt(zeta)`` (zero
when the penalty is inactive). It is minimised by Levenberg-Marquardt (Madsen et al. 2004,
sec. 3.2, with Nielsen's damping update) over nine parameters: the centre offset in metres, the
logarithms of the semi-axes relative to the initial ones (axes stay positive), and a rotation
vector ``omega`` with ``R = R_0 exp([omega]_x)`` (the initial rotation perturbed in its own
frame; :func:`~algorithms.geometry.matrix_from_rotvec_scalar`). The variables are scaled so
that a unit step of any of them moves the surface by about ``SiftFitParams.fd_step_px`` pixels
of image A at the reference depth, and the Jacobian is taken by forward differences of that
unit step.

Decisions the chapter leaves open, and what this module does:

* **Misses** ("a cost rho in place of d"): a miss adds ``rho`` to ``chi``, as Eq. 6.23 writes it
  (not ``rho^2``). A ray whose surface point lies behind camera B or outside the part of B that has
  dense-SIFT descriptors (``2 b - 0.5`` pixels from the border, ``b`` the bin size) has no
  ``x'_i`` either and is charged ``rho`` the same way; the result counts the two kinds apart
  (``n_missed``, ``n_outside``). Self-occlusion in B is not tested, as in the chapter.
* **Step penalties and LM.** ``rho``, ``sigma`` and ``zeta`` are step functions of the parameters,
  so LM sees them only through the finite differences: a difference step that flips one of them
  gives a large Jacobian entry, and a trial step that switches a penalty on is rejected like any
  step that raises the cost, which makes the ratio and depth penalties barriers rather than
  gradients. :attr:`PenaltyForm.HINGE` replaces ``sigma`` and ``zeta`` by a ramp that reaches the
  step's value ``hinge_width`` past the bound (an option; the default is the chapter's step).
  The miss penalty stays a step in both forms.
* **Ratio bounds.** ``r = max(a) / min(a) >= 1`` always; the chapter's strict ``1 < r`` would
  penalise an exact sphere, so the penalty applies outside the closed range ``[1, 2]``.
* **Mean depth.** The depth of ``p_i`` is its ``z`` in camera A, averaged over the rays that hit
  ``Q``. The reference is the point cloud's average depth in camera A (``cloud_mean_depth_m``);
  without one, the initial ellipsoid's own mean depth is used.
* **Speed.** At most ``max_points`` fruit pixels are used, on an even sub-lattice of the mask,
  and dense SIFT is computed only on padded crops around the fruit in A and around its
  reprojection in B (identical to the whole-image descriptors there); the B crop is rebuilt when
  the reprojection wanders near its edge. A fit of about 3000 fruit pixels at 640x480 takes
  about 1 s on two CPU cores (10-20 LM steps of 10 cost evaluations each; most of the time is
  the 4x4-tap spline gather of 128-D descriptors).

The package:

* :mod:`~algorithms.reconstruction.sift_fit.params` -- :class:`SiftFitParams`, :class:`PenaltyForm`
  and the result :class:`SiftFit`;
* :mod:`~algorithms.reconstruction.sift_fit.fit` -- :func:`fit_sift_differences` and its input
  checks;
* :mod:`~algorithms.reconstruction.sift_fit.spline` -- dense SIFT as a cubic B-spline field (steps
  3-4);
* :mod:`~algorithms.reconstruction.sift_fit.cost` -- the residuals of Eq. 6.23 (steps 1-9);
* :mod:`~algorithms.reconstruction.sift_fit.lm` -- Levenberg-Marquardt.

What the cost can and cannot see. Eq. 6.23 charges fruit rays that miss ``Q`` but nothing for a
``Q`` that reaches past the mask, and two nearby views see only the front cap, so the extent along
the viewing direction is weakly determined (the smallest non-zero curvature of ``chi`` at the
truth is along "that axis longer, centre further back"). On the tests' synthetic scene (8 cm
baseline, fruit at 0.7 m) the fits reach ``chi`` at the level of the true ellipsoid's; from 12
seeded starts 1 cm off with axes 15 % off and turned by about 5 degrees the mean volume error
went from 22 % to 11 % (range -23 % to +24 %); an ellipsoid 15 % too large everywhere comes down
only from +52 % to +18 %. The chapter's Table 6.1 likewise shows SIFT differences ending close to
its MSAC start.

References
----------
Dissertation 6.2.4 (Eqs. 6.22-6.23 and the 9-step summary) and 6.3.1 (two manually chosen
key-frames per fruit, penalties tuned experimentally). K. Madsen, H. B. Nielsen, O. Tingleff,
"Methods for non-linear least squares problems", 2nd ed., IMM DTU 2004, sec. 3.2 (damping update).
M. Unser, "Splines: a perfect fit for signal and image processing", IEEE SPM 1999 (cubic B-spline
prefilter and interpolation).
"""

from __future__ import annotations

from algorithms.reconstruction.sift_fit.fit import fit_sift_differences
from algorithms.reconstruction.sift_fit.params import (
    METHOD,
    MIN_POINTS,
    PenaltyForm,
    SiftFit,
    SiftFitParams,
)

# a private name imported from the module before it became a package (the spline tests)
from algorithms.reconstruction.sift_fit.spline import _DescriptorSpline as _DescriptorSpline

__all__ = [
    "METHOD",
    "MIN_POINTS",
    "PenaltyForm",
    "SiftFit",
    "SiftFitParams",
    "fit_sift_differences",
]
