"""Method B's parameters (dissertation 5.2.4 and Table 5.3).

:class:`MethodBParams`: the KNN pixel classifier, seed extension, contour arcs, the model
distance ``Delta_T`` and its normalisers, and the trunk test; lengths in native pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from algorithms.checks import NON_NEGATIVE, POSITIVE, validated
from algorithms.errors import ValidationError

__all__ = ["MethodBParams"]


@dataclass(frozen=True, kw_only=True)
@validated(extension_px=NON_NEGATIVE, opening_radius_px=NON_NEGATIVE,
           concavity_depth_px=NON_NEGATIVE, d_min_px=NON_NEGATIVE, l_int_px=POSITIVE)
class MethodBParams:
    """Method B's parameters. Lengths are native pixels (4752 px width), scaled at run time.

    Attributes
    ----------
    smoothness_window_px : float
        ``Rs``, side of the window of the smoothness ``S`` (5.2.4; the value is not printed in
        the chapter: testbed, 21 native px = 5 px at 1188 x 792).
    k_neighbours : int
        ``k`` of the KNN pixel classifier (testbed; odd, so a majority is defined).
    samples_per_class : int
        Training pixels drawn per image and class (fruit, non-fruit), uniformly without
        replacement (testbed: keeps the KNN small and fast).
    colour_bins : int
        Bins per RGB channel of the fruit and trunk colour histograms of ``sigma`` (testbed;
        Linker et al. 4.1.2 use colour histograms).
    extend_fraction : float
        Blob extension: pixels whose KNN fruit fraction is at least this (below the 0.5 of a
        seed pixel) join an adjacent blob (testbed).
    extension_px : float
        Blob extension reaches at most this far from the seed blob (testbed).
    opening_radius_px : float
        Opening of the seed pixels before labelling (testbed).
    concavity_depth_px : float
        A contour is split into arcs at convexity defects deeper than this (testbed).
    a_object : float
        ``A_object``, expected aspect ratio ``a / b`` of a mango: 1.3 (Table 5.3).
    delta_a50 : float
        ``dA50``: 0.6 (Table 5.3).
    d_min_px : float
        ``Dmin``: blobs whose equal-area diameter is below 60 px are not analysed (Table 5.3;
        the role is our reading).
    d_max_px : float
        ``Dmax``: arcs are grouped only if their own ellipse centres lie within 250 px of the
        group's ellipse centre (Table 5.3; the role is our reading).
    l_int_px : float
        ``Lint``: arcs shorter than 40 px are dropped (Table 5.3; the role is our reading).
    r_min_px, r_max_px : float
        ``Rmin``, ``Rmax``: 20 and 250 px, bounds on an accepted ellipse's semi-axes
        (``b >= Rmin``, ``a <= Rmax``; Table 5.3).
    delta_ang50_rad : float
        ``da50``: 1.9 rad (Table 5.3).
    delta_v50 : float
        ``dV50``: 0.8 (Table 5.3; as a fraction of the contour, see the module notes).
    delta_r50 : float
        ``dr50``: 0.4 (Table 5.3; relative radial deviation, see the module notes).
    r_model_px : float
        ``Rm``: expected fruit radius, 75 px (Table 5.3).
    delta_big_r50_px : float
        ``dR50``: not in Table 5.3 (the chapter keeps Linker et al.'s, which was for apples);
        testbed 100 px, so that ``Rmin`` and ``Rmax`` lie 0.55 and 1.75 from ``Rm``.
    overlap_max : float
        ``Omega_max``: 0.3 (Table 5.3), the largest overlap (intersection over the smaller
        ellipse) of an accepted ellipse with those accepted before it.
    tau : float
        ``tau``: 0 (Table 5.3); a blob is rejected when ``sigma < tau`` ("rejected if sigma
        is negative", 5.2.4).
    distance_max : float
        Ellipses with ``Delta_T`` above this are rejected (testbed: 1, the value at which each
        normalised term reaches its ``delta_50``).
    min_fill : float
        Fraction of an ellipse's pixels that must be blob pixels (testbed; rejects ellipses
        fitted to short arcs that bulge outside the blob).
    max_arcs : int
        Largest number of arcs grouped into one ellipse (testbed).
    """

    smoothness_window_px: float = 21.0
    k_neighbours: int = 5
    samples_per_class: int = 4000
    colour_bins: int = 16
    extend_fraction: float = 0.2
    extension_px: float = 24.0
    opening_radius_px: float = 8.0
    concavity_depth_px: float = 16.0
    a_object: float = 1.3
    delta_a50: float = 0.6
    d_min_px: float = 60.0
    d_max_px: float = 250.0
    l_int_px: float = 40.0
    r_min_px: float = 20.0
    r_max_px: float = 250.0
    delta_ang50_rad: float = 1.9
    delta_v50: float = 0.8
    delta_r50: float = 0.4
    r_model_px: float = 75.0
    delta_big_r50_px: float = 100.0
    overlap_max: float = 0.3
    tau: float = 0.0
    distance_max: float = 1.0
    min_fill: float = 0.6
    max_arcs: int = 3

    def __post_init__(self) -> None:
        positive = ("smoothness_window_px", "a_object", "delta_a50", "d_max_px", "r_max_px",
                    "delta_ang50_rad", "delta_v50", "delta_r50", "r_model_px",
                    "delta_big_r50_px", "distance_max")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise ValidationError(f"{name}: expected a positive number, got {v!r}")
        for name in ("k_neighbours", "samples_per_class", "colour_bins", "max_arcs"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValidationError(f"{name}: expected a positive integer, got {v!r}")
        for name in ("extend_fraction", "overlap_max", "min_fill"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValidationError(f"{name}: expected a number in [0, 1], got {v!r}")
        if not 0 <= self.r_min_px < self.r_max_px:
            raise ValidationError(f"r_min_px, r_max_px: expected 0 <= r_min_px < r_max_px, "
                                  f"got {self.r_min_px}, {self.r_max_px}")

