"""Method B: KNN colour-smoothness pixels, contour arcs and an elliptical fruit model (5.2.4).

An extension of Linker, Cohen & Naor (2012) from circular apples to elliptical mangoes, as the
dissertation's 5.2.4 "Approach B" describes it:

(a) pixel classification by k nearest neighbours on ``R, G, B`` and the smoothness ``S``, the
    intensity variance in an ``Rs x Rs`` window (0 = perfectly smooth), trained on calibration
    images with fruit / non-fruit ground truth;
(b) connected fruit pixels form blobs (seeds), which are extended to neighbouring pixels with
    similar properties (a lower KNN fruit fraction, within a short distance);
(c) each blob's contour is segmented into arcs at its concavities (where touching or occluding
    objects meet) and where it runs along the image border;
(d) arcs are grouped into ellipses, and every group is compared with the reference object by
    the model distance ``Delta_T``; the best-scoring ellipses that overlap earlier ones by less
    than ``Omega_max`` and use no arc twice are the detections.

Trunk rejection: colour histograms of fruit and of trunk pixels (labelled in calibration
images) give, per blob, ``sigma = mean_i [P(I_i | fruit) - P(I_i | trunk)]``; a blob with
``sigma < tau`` is more likely trunk than fruit and is dropped.

The model distance (5.2.4, extended from Linker et al. 4.4.3) is

``Delta_T = sqrt((dR/dR50)^2 + (dV/dV50)^2 + (dA/dA50)^2
+ (sum_i theta_i dr_i / (dr50 Pv))^2 + (sum_i theta_i da_i / (da50 Pv))^2)``

with, for a group of arcs ``i`` and its fitted ellipse ``(a, b)``:

- ``dR = sqrt(a b) - Rm``, native pixels (the expected radius ``Rm`` of Table 5.3);
- ``Pv = sum_i theta_i / 2 pi``: the visible part of the contour, where ``theta_i`` is the
  angle arc ``i`` subtends at the ellipse centre (``theta_2i - theta_1i``);
- ``dV = 1 - Pv``: the contour missing relative to a fully visible fruit;
- ``dA = a / b - A_object``;
- ``dr_i``: arc ``i``'s mean radial deviation from the ellipse, relative to ``sqrt(a b)``;
- ``da_i``: arc ``i``'s mean angle (radians) between the contour's and the ellipse's tangents.

The package:

* :mod:`~algorithms.counting.method_b.params` -- :class:`MethodBParams`;
* :mod:`~algorithms.counting.method_b.features` -- pixel features and colour histograms (a);
* :mod:`~algorithms.counting.method_b.arcs` -- contour arcs, the ellipse fit and the model
  distance (c, d);
* :mod:`~algorithms.counting.method_b.method` -- :class:`MethodB`: training, counting (a-d) and
  model files.

Interpretations (the chapter gives the formula, not the units): Table 5.3 lists ``dr50`` in
pixels and ``dV50`` in radians; with ``dr_i`` in pixels a normaliser of 0.4 px would reject any
real contour, and with ``dV`` in radians 0.8 rad of missing contour would reject most occluded
fruit, so both deviations are taken as fractions (of the radius and of the full contour). With
these, each ``delta_50`` is, as the chapter says, the deviation at which its term reaches 1.
"""

from __future__ import annotations

from algorithms.counting.method_b.arcs import (
    ArcGroupScore,
    fit_arcs_ellipse,
    model_distance,
    split_contour_into_arcs,
)
from algorithms.counting.method_b.features import colour_histogram_probability, pixel_features
from algorithms.counting.method_b.method import MODEL_FORMAT, MODEL_VERSION, MethodB
from algorithms.counting.method_b.params import MethodBParams

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "ArcGroupScore", "MethodB", "MethodBParams",
           "colour_histogram_probability", "fit_arcs_ellipse", "model_distance",
           "pixel_features", "split_contour_into_arcs"]
