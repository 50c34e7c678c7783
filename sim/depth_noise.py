"""Structured-light depth noise of a PrimeSense Carmine 1.09 / Kinect v1 style sensor.

:func:`carmine_depth_noise` turns an exact depth image (metres, 0 = nothing) into what such a
sensor returns. The steps, in order, and where each comes from (``shared/reference/rgbd-notes.md``
section 8):

1. **lateral jitter**: every pixel reads the exact depth at ``(u, v) + N(0, sigma_L^2)`` pixels,
   nearest neighbour, which frays object outlines (Handa et al. 2014, ``simkinect``, with
   ``sigma_L = 0.5`` px; Nguyen et al. 2012 measured ``~0.8`` px);
2. **axial noise** growing with depth and with the incidence angle theta (Nguyen, Izadi and Lovell
   2012, Kinect v1)::

       sigma_z(z, theta) = 0.0012 + 0.0019 (z - 0.4)^2
                           + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2

   in metres, theta in radians, estimated from the exact depth gradient;
3. **disparity quantisation**: the sensor measures the disparity ``d = f b / z`` in steps of
   1/8 pixel (Khoshelham and Elberink 2012; Handa et al. 2014), so depth comes in levels whose
   spacing grows as ``z^2`` (0.7 mm at 0.5 m, 2.9 mm at 1 m, 5.6 mm at 1.4 m);
4. **missing returns** (0): outside the working range (0.35-1.4 m for the Carmine 1.09,
   dissertation 6.3.1), in the projector's shadow beside foreground edges (the projector sits
   ``b`` to the camera's right, so the shadow falls on the left of near objects), randomly at depth
   discontinuities, at grazing incidence, and at a higher random rate on thin structures (the
   pineapple's leaves and crown).

All randomness comes from the caller's :class:`numpy.random.Generator`; the input arrays are never
modified.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.checks import validated
from sim.errors import SceneError

__all__ = ["DepthNoiseParams", "carmine_depth_noise", "disparity_levels"]


@dataclass(frozen=True, kw_only=True)
@validated()
class DepthNoiseParams:
    """Parameters of :func:`carmine_depth_noise`.

    Attributes
    ----------
    min_range_m, max_range_m : float
        Working range; depth outside it reads 0. Carmine 1.09 short-range sensor: 0.35-1.4 m
        (dissertation 6.3.1).
    native_width_px : int
        Width of the sensor's own depth image (640); pixel quantities below refer to it and are
        scaled to the width of the image passed in.
    focal_px : float
        Focal length at the native width: ``320 / tan(57.5 deg / 2) = 583`` px for the Carmine's
        57.5 deg horizontal field of view.
    baseline_m : float
        Projector-camera baseline (0.075 m, the Kinect v1 / PrimeSense value used by Handa et al.
        2014).
    disparity_step_px : float
        Disparity resolution in native pixels (1/8 px: Khoshelham and Elberink 2012).
    axial_a_m, axial_b_per_m, axial_z0_m, axial_angle_m : float
        Nguyen et al. (2012): ``sigma_z = a + b (z - z0)^2 + c / sqrt(z) theta^2 /
        (pi/2 - theta)^2`` with a = 0.0012 m, b = 0.0019 1/m, z0 = 0.4 m, c = 0.0001 m.
    axial_scale : float
        Multiplies ``sigma_z``. Nguyen measured a Kinect v1; the short-range Carmine 1.09 is
        reported at about half the error at the same distance (rgbd-notes section 8), so values
        in 0.5-1.0 are plausible; 1.0 keeps Nguyen's numbers.
    max_angle_deg : float
        Incidence angle at which the angle term of ``sigma_z`` is evaluated at most.
    lateral_sigma_px : float
        Standard deviation of the lateral jitter in native pixels (Handa et al. 2014: 0.5).
    projector_shadow : bool
        Remove the pixels the projector cannot light.
    edge_jump_m : float
        A pixel whose 3x3 neighbourhood spans more depth than this lies on a discontinuity.
    edge_dropout : float
        Probability that a discontinuity pixel reads 0.
    grazing_angle_deg : float
        Incidence angle beyond which a pixel may read 0.
    grazing_dropout : float
        Probability that a pixel beyond ``grazing_angle_deg`` reads 0.
    thin_labels : tuple of int
        Label ids of thin structures (default: ``crown`` = 2 and ``plant`` = 3 of
        :data:`sim.field.FIELD_LABELS`).
    thin_dropout : float
        Probability that a pixel of a thin structure reads 0.
    """

    min_range_m: float = 0.35
    max_range_m: float = 1.4
    native_width_px: int = 640
    focal_px: float = 583.0
    baseline_m: float = 0.075
    disparity_step_px: float = 0.125
    axial_a_m: float = 0.0012
    axial_b_per_m: float = 0.0019
    axial_z0_m: float = 0.4
    axial_angle_m: float = 0.0001
    axial_scale: float = 1.0
    max_angle_deg: float = 80.0
    lateral_sigma_px: float = 0.5
    projector_shadow: bool = True
    edge_jump_m: float = 0.03
    edge_dropout: float = 0.5
    grazing_angle_deg: float = 75.0
    grazing_dropout: float = 0.8
    thin_labels: tuple[int, ...] = (2, 3)
    thin_dropout: float = 0.15

    def __post_init__(self) -> None:
        if not 0 < self.min_range_m < self.max_range_m:
            raise SceneError(f"DepthNoiseParams: expected 0 < min_range_m < max_range_m, got "
                             f"{self.min_range_m}, {self.max_range_m}")
        for name in ("focal_px", "baseline_m", "disparity_step_px", "native_width_px"):
            if getattr(self, name) <= 0:
                raise SceneError(f"DepthNoiseParams.{name}: expected > 0, got "
                                 f"{getattr(self, name)}")
        for name in ("axial_a_m", "axial_b_per_m", "axial_angle_m", "axial_scale",
                     "lateral_sigma_px", "edge_jump_m"):
            if getattr(self, name) < 0:
                raise SceneError(f"DepthNoiseParams.{name}: expected >= 0, got "
                                 f"{getattr(self, name)}")
        for name in ("edge_dropout", "grazing_dropout", "thin_dropout"):
            if not 0 <= getattr(self, name) <= 1:
                raise SceneError(f"DepthNoiseParams.{name}: expected a probability in [0, 1], "
                                 f"got {getattr(self, name)}")
        if not 0 < self.max_angle_deg < 90 or not 0 < self.grazing_angle_deg <= 90:
            raise SceneError("DepthNoiseParams: max_angle_deg and grazing_angle_deg must lie in "
                             f"(0, 90), got {self.max_angle_deg}, {self.grazing_angle_deg}")


def disparity_levels(depth_m: NDArray, params: DepthNoiseParams) -> NDArray[np.float64]:
    """Disparity of each depth in units of the sensor's disparity step (integers when quantised).

    Parameters
    ----------
    depth_m : ndarray, metres, positive
    params : DepthNoiseParams

    Returns
    -------
    ndarray of float64, same shape: ``f b / z / step``.
    """
    fb = params.focal_px * params.baseline_m
    with np.errstate(divide="ignore"):
        return fb / np.asarray(depth_m, np.float64) / params.disparity_step_px


def _incidence_rad(depth: NDArray[np.float32], hit: NDArray[np.bool_],
                   focal_img: float) -> NDArray[np.float32]:
    """Angle between the surface normal and the optical axis, from the depth gradient."""
    gy, gx = np.gradient(depth)
    slope = np.hypot(gx, gy) * np.float32(focal_img) / np.where(hit, depth, np.float32(1))
    theta = np.arctan(slope)
    theta[~hit] = 0
    return theta


def _projector_shadow(disp: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Pixels whose projector ray is blocked by a nearer surface to their right.

    With the projector at ``+b`` along the camera's x axis, pixel ``u`` with disparity ``d`` is lit
    by the projector ray through projector column ``u - d``. A pixel ``u + k`` with disparity
    ``d' >= d + k`` lies on that same ray, nearer: it occludes ``u``. ``max_k (d[u + k] - k)`` is
    ``max_{v > u} (d[v] - v) + u``, a reversed running maximum.
    """
    h, w = disp.shape
    cols = np.arange(w, dtype=np.float64)
    e = disp - cols
    run = np.maximum.accumulate(e[:, ::-1], axis=1)[:, ::-1]   # max over v >= u
    best = np.full_like(disp, -np.inf)
    best[:, :-1] = run[:, 1:] + cols[:-1]
    return (disp > 0) & (best >= disp + 1e-9)


def carmine_depth_noise(depth_m: NDArray[np.floating], labels: NDArray[np.integer],
                        rng: np.random.Generator, params: DepthNoiseParams | None = None
                        ) -> NDArray[np.float32]:
    """Sensor depth of a structured-light RGB-D camera from exact depth.

    Parameters
    ----------
    depth_m : (H, W) float ndarray
        Exact depth along the optical axis, metres, 0 where nothing was hit.
    labels : (H, W) int ndarray
        Semantic label ids of the same pixels (:data:`sim.field.FIELD_LABELS`); pixels whose
        label is in ``params.thin_labels`` drop out at ``params.thin_dropout``.
    rng : numpy.random.Generator
        Source of all randomness.
    params : DepthNoiseParams, optional
        Defaults to the Carmine 1.09 values.

    Returns
    -------
    (H, W) float32 ndarray
        Noisy, quantised depth in metres; 0 = missing (out of range, shadow, dropout). Every
        non-zero value lies in ``[min_range_m, max_range_m]`` and on the disparity lattice
        (:func:`disparity_levels` is an integer there).

    References
    ----------
    Nguyen, Izadi, Lovell (2012), "Modeling Kinect sensor noise for improved 3D reconstruction and
    tracking", 3DIMPVT (axial and lateral model). Handa et al. (2014), ICL-NUIM, and
    ``ankurhanda/simkinect`` (lateral jitter, 1/8 px disparity quantisation). Khoshelham and
    Elberink (2012), Sensors (disparity resolution). Dissertation 6.3.1 (Carmine 1.09 range).
    """
    p = params or DepthNoiseParams()
    z_true = np.asarray(depth_m)
    lab = np.asarray(labels)
    if z_true.ndim != 2 or lab.shape != z_true.shape:
        raise SceneError(f"carmine_depth_noise: expected (H, W) depth and labels of the same "
                         f"shape, got {z_true.shape} and {lab.shape}")
    h, w = z_true.shape
    px_scale = w / p.native_width_px            # image pixels per native pixel
    focal_img = p.focal_px * px_scale

    # 1. lateral jitter (nearest neighbour keeps every value a real surface depth)
    z0 = np.ascontiguousarray(z_true, dtype=np.float32)
    lab0 = np.ascontiguousarray(lab, dtype=np.int32)
    if p.lateral_sigma_px > 0:
        sig = p.lateral_sigma_px * px_scale
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        mx = u + np.float32(sig) * rng.standard_normal((h, w), dtype=np.float32)
        my = v + np.float32(sig) * rng.standard_normal((h, w), dtype=np.float32)
        z = cv2.remap(z0, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        lab_j = cv2.remap(lab0.astype(np.float32), mx, my, cv2.INTER_NEAREST,
                          borderMode=cv2.BORDER_REPLICATE).astype(np.int32)
    else:
        z, lab_j = z0.copy(), lab0.copy()
    hit = z > 0
    z_safe = np.where(hit, z, np.float32(1))
    f32 = np.float32

    # 2. axial noise sigma_z(z, theta), Nguyen et al. 2012
    theta = _incidence_rad(z, hit, focal_img)
    th = np.minimum(theta, f32(math.radians(p.max_angle_deg)))
    angle_term = f32(p.axial_angle_m) / np.sqrt(z_safe) * th**2 / (f32(math.pi / 2) - th) ** 2
    sigma = f32(p.axial_scale) * (f32(p.axial_a_m) + f32(p.axial_b_per_m)
                                  * (z - f32(p.axial_z0_m)) ** 2 + angle_term)
    noisy = z + rng.standard_normal((h, w), dtype=np.float32) * sigma

    # 3. disparity quantisation in steps of 1/8 native pixel
    fb = p.focal_px * p.baseline_m
    ok = hit & (noisy > 0)
    levels = np.round(f32(fb / p.disparity_step_px) / np.where(ok, noisy, f32(1)))
    ok &= levels > 0
    out = np.where(ok, f32(fb) / (np.maximum(levels, f32(1)) * f32(p.disparity_step_px)), f32(0))

    # 4. missing returns
    keep = ok & (out >= p.min_range_m) & (out <= p.max_range_m)
    if p.projector_shadow:
        keep &= ~_projector_shadow(np.where(hit, focal_img * p.baseline_m / z_safe.astype(
            np.float64), 0.0))
    kernel = np.ones((3, 3), np.uint8)
    zmax = cv2.dilate(np.where(hit, z, f32(1e3)), kernel)  # nothing hit counts as far away
    zmin = cv2.erode(np.where(hit, z, f32(np.inf)), kernel)
    edge = (zmax - zmin) > p.edge_jump_m
    u01 = rng.random((2, h, w), dtype=np.float32)
    keep &= ~(edge & (u01[0] < p.edge_dropout))
    keep &= ~((theta > math.radians(p.grazing_angle_deg)) & (u01[1] < p.grazing_dropout))
    if p.thin_labels:
        # holes on leaves come in small blobs (about 2 native pixels), not single pixels
        cell = max(1, round(2 * px_scale))
        blobs = rng.random((-(-h // cell), -(-w // cell)))
        blobs = np.repeat(np.repeat(blobs, cell, axis=0), cell, axis=1)[:h, :w]
        thin = np.isin(lab_j, np.asarray(p.thin_labels))
        keep &= ~(thin & (blobs < p.thin_dropout))
    return np.where(keep, out, f32(0)).astype(np.float32)
