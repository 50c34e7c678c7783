"""Frames prepared for DVO: intensity, image pyramids, gradients and point clouds.

*Pyramid.* Level 0 is the input; level ``l`` halves level ``l - 1``: intensity by
``cv2.pyrDown`` (5x5 Gaussian, then every second pixel), depth by taking every second pixel
(DVO's ``pyrDownSubsample``: no averaging across depth edges or holes). Both keep the samples
centred on the even pixels of the finer level, so level ``l`` has ``f / 2^l`` and ``c / 2^l``
(not the half-pixel shifted ``CameraIntrinsics.scaled``). Levels ``first_level`` (coarsest)
down to ``last_level`` are used; DVO's defaults 3 and 1 run at 80x60, 160x120 and 320x240 for a
640x480 input and never touch full resolution. :func:`prepare_frame` builds a frame's pyramid,
target gradients and source point clouds once, as a :class:`DvoFrame`; in a sequence each frame
is the target of one pair and the source of the next, so :class:`DvoTracker` keeps them.

Intensity is ``0.299 R + 0.587 G + 0.114 B`` (ITU-R BT.601, OpenCV's and DVO's gray) scaled to
[0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError
from algorithms.reconstruction.odometry.params import DvoParams
from algorithms.types import CameraIntrinsics, RGBDFrame

__all__ = ["CompactDvoFrame", "DvoFrame", "compact_frame", "expand_frame", "intensity_from_rgb",
           "prepare_frame"]

#: ITU-R BT.601 luma weights of R, G, B (OpenCV's RGB2GRAY, which DVO uses).
_LUMA_RGB = (0.299, 0.587, 0.114)
#: Kinect v1 axial noise ``sigma_z(z) = a + b (z - z0)^2`` in metres (Nguyen et al. 2012),
#: DVO's ``depthStdDevZ`` for the occlusion test.
_NGUYEN_A_M, _NGUYEN_B_PER_M, _NGUYEN_Z0_M = 0.0012, 0.0019, 0.4


def intensity_from_rgb(rgb: NDArray[np.uint8]) -> NDArray[np.float32]:
    """Gray intensity in [0, 1]: ``(0.299 R + 0.587 G + 0.114 B) / 255``.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray

    Returns
    -------
    (H, W) float32 ndarray
    """
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValidationError(f"rgb: expected an (H, W, 3) array, got "
                              f"{getattr(rgb, 'shape', type(rgb).__name__)}")
    if rgb.dtype != np.uint8:
        raise ValidationError(f"rgb: expected dtype uint8, got {rgb.dtype}")
    m = np.array([[c / 255.0 for c in _LUMA_RGB]], dtype=np.float32)
    gray = np.asarray(cv2.transform(rgb.astype(np.float32), m), dtype=np.float32)
    return gray.reshape(rgb.shape[:2])


@dataclass(frozen=True, eq=False)
class _Level:
    """One pyramid level of a prepared frame (all arrays float32 unless noted)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    # target role: (H, W, 3) images [I, dI/du, dI/dv] and [Z, dZ/du, dZ/dv], Z = NaN if missing
    lookup_i: NDArray[np.float32]
    lookup_z: NDArray[np.float32]
    # with the point-to-plane term: (H, W, 4) [n_x, n_y, n_z, n . P], unit normals facing the
    # camera, NaN where a neighbour lacks depth; None otherwise
    lookup_n: NDArray[np.float32] | None
    # source role: selected pixels with valid depth
    points: NDArray[np.float32]         # (3, N) camera-frame points
    intensity: NDArray[np.float32]      # (N,) I(x)
    sigma_z: NDArray[np.float32]        # (N,) Kinect noise of Z(x), for the occlusion test
    pixel_index: NDArray[np.intp]       # (N,) flat index v * W + u


@dataclass(frozen=True, eq=False)
class DvoFrame:
    """A frame prepared for :func:`dvo_odometry` by :func:`prepare_frame`.

    Holds, for pyramid levels ``last_level .. first_level``, the target-side lookup table
    (intensity, depth and their gradients) and the source-side point cloud. Reuse it when a
    frame takes part in several pairs.

    Attributes
    ----------
    width, height : int
        Input size (level 0).
    intrinsics : CameraIntrinsics
        Input intrinsics (level 0).
    levels : dict
        Private per-level data, keyed by level.
    key : tuple
        The :class:`DvoParams` fields the preparation depended on.
    """

    width: int
    height: int
    intrinsics: CameraIntrinsics
    levels: dict[int, _Level]
    key: tuple = field(repr=False)

    @property
    def valid_points(self) -> int:
        """Number of source points at the finest prepared level."""
        return int(self.levels[min(self.levels)].points.shape[1])


def _gray_and_depth(frame: Any, intrinsics: CameraIntrinsics | None, role: str
                    ) -> tuple[NDArray[np.float32], NDArray[np.float32], CameraIntrinsics]:
    if isinstance(frame, RGBDFrame):
        k = intrinsics if intrinsics is not None else frame.intrinsics
        gray, depth = intensity_from_rgb(frame.rgb), frame.depth_m
    elif isinstance(frame, tuple) and len(frame) == 2:
        gray, depth = frame
        if not isinstance(gray, np.ndarray) or gray.ndim != 2:
            raise ValidationError(f"{role}: gray image must be an (H, W) array, got "
                                  f"{getattr(gray, 'shape', type(gray).__name__)}")
        if gray.dtype == np.uint8:
            gray = gray.astype(np.float32) * np.float32(1.0 / 255.0)
        elif np.issubdtype(gray.dtype, np.floating):
            gray = gray.astype(np.float32, copy=False)
        else:
            raise ValidationError(f"{role}: gray image must be uint8 or float in [0, 1], got "
                                  f"{gray.dtype}")
        if not isinstance(depth, np.ndarray) or depth.shape != gray.shape:
            raise ValidationError(f"{role}: depth must be an array of the gray image's shape "
                                  f"{gray.shape}, got "
                                  f"{getattr(depth, 'shape', type(depth).__name__)}")
        depth = np.asarray(depth, dtype=np.float32)
        if intrinsics is None:
            raise ValidationError(f"{role}: intrinsics are required with a (gray, depth) pair")
        k = intrinsics
    else:
        raise ValidationError(f"{role}: expected an RGBDFrame, a DvoFrame or a (gray, depth) "
                              f"tuple, got {type(frame).__name__}")
    if not isinstance(k, CameraIntrinsics):
        raise ValidationError(f"intrinsics: expected CameraIntrinsics, got {type(k).__name__}")
    if (k.height, k.width) != gray.shape:
        raise ValidationError(f"{role}: images are {gray.shape[1]}x{gray.shape[0]} but the "
                              f"intrinsics are for {k.width}x{k.height}")
    return gray, depth, k


def _gradients(img: NDArray[np.float32]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Central differences ``(f(x+1) - f(x-1)) / 2`` (DVO's ``calculateDerivativeX/Y``).

    One-sided half differences on the border; NaN propagates from missing neighbours.
    """
    gx = np.empty_like(img)
    gy = np.empty_like(img)
    gx[:, 1:-1] = 0.5 * (img[:, 2:] - img[:, :-2])
    gx[:, 0] = 0.5 * (img[:, 1] - img[:, 0])
    gx[:, -1] = 0.5 * (img[:, -1] - img[:, -2])
    gy[1:-1] = 0.5 * (img[2:] - img[:-2])
    gy[0] = 0.5 * (img[1] - img[0])
    gy[-1] = 0.5 * (img[-1] - img[-2])
    return gx, gy


def prepare_frame(frame: RGBDFrame | tuple[NDArray, NDArray],
                  intrinsics: CameraIntrinsics | None = None,
                  params: DvoParams | None = None) -> DvoFrame:
    """Build the pyramid, gradients and point clouds of one frame for :func:`dvo_odometry`.

    Parameters
    ----------
    frame : RGBDFrame or (gray, depth_m) tuple
        ``gray``: (H, W) uint8, or float in [0, 1]; ``depth_m``: (H, W) float metres, 0 or NaN
        where missing.
    intrinsics : CameraIntrinsics, optional
        Required with a tuple; overrides the frame's own.
    params : DvoParams, optional

    Returns
    -------
    DvoFrame
    """
    params = params or DvoParams()
    gray, depth, k = _gray_and_depth(frame, intrinsics, "frame")
    if min(k.width, k.height) >> params.first_level < 2:
        raise ValidationError(f"DvoParams.first_level {params.first_level} is too coarse for a "
                              f"{k.width}x{k.height} image")
    with np.errstate(invalid="ignore"):
        z = np.where((depth > params.min_depth_m) & (depth <= params.max_depth_m), depth,
                     np.float32(np.nan)).astype(np.float32)
    img = np.ascontiguousarray(gray, dtype=np.float32)
    for _ in range(params.last_level):
        img = np.asarray(cv2.pyrDown(img), dtype=np.float32)
        z = np.ascontiguousarray(z[::2, ::2])
    return _pyramid(img, z, k, params)


def _pyramid(img: NDArray[np.float32], z: NDArray[np.float32], k: CameraIntrinsics,
             params: DvoParams) -> DvoFrame:
    """Levels ``last_level .. first_level`` from the intensity and depth of ``last_level``."""
    levels: dict[int, _Level] = {}
    for level in range(params.last_level, params.first_level + 1):
        if level > params.last_level:
            img = np.asarray(cv2.pyrDown(img), dtype=np.float32)
            z = np.ascontiguousarray(z[::2, ::2])
        levels[level] = _make_level(img, z, level, k, params)
    return DvoFrame(k.width, k.height, k, levels, params._frame_key)


def _make_level(img: NDArray[np.float32], z: NDArray[np.float32], level: int,
                k: CameraIntrinsics, params: DvoParams) -> _Level:
    """Lookup tables and source points of one level (``z`` NaN where missing)."""
    s = 0.5 ** level
    fx, fy, cx, cy = k.fx * s, k.fy * s, k.cx * s, k.cy * s
    h, w = img.shape
    ix, iy = _gradients(img)
    zx, zy = _gradients(z)
    lookup_i = np.stack([img, ix, iy], axis=-1)
    lookup_z = np.stack([z, zx, zy], axis=-1)
    valid = np.isfinite(z)
    if params.intensity_gradient_threshold > 0 and params.depth_gradient_threshold > 0:
        with np.errstate(invalid="ignore"):
            it, dt = params.intensity_gradient_threshold, params.depth_gradient_threshold
            strong = (np.abs(ix) >= it) | (np.abs(iy) >= it)
            strong |= (np.abs(zx) >= dt) | (np.abs(zy) >= dt)
        valid &= strong
    idx = np.flatnonzero(valid)
    zs = z.ravel()[idx]
    vv, uu = np.divmod(idx, w)
    pts = np.empty((3, idx.size), np.float32)
    pts[0] = (uu.astype(np.float32) - np.float32(cx)) * np.float32(1.0 / fx) * zs
    pts[1] = (vv.astype(np.float32) - np.float32(cy)) * np.float32(1.0 / fy) * zs
    pts[2] = zs
    dz = zs - np.float32(_NGUYEN_Z0_M)
    sigma_z = np.float32(_NGUYEN_A_M) + np.float32(_NGUYEN_B_PER_M) * dz * dz
    lookup_n = _plane_lookup(z, fx, fy, cx, cy) if "plane" in params.residuals.channels else None
    return _Level(w, h, fx, fy, cx, cy, lookup_i, lookup_z, lookup_n, pts, img.ravel()[idx],
                  sigma_z, idx)


def _plane_lookup(z: NDArray[np.float32], fx: float, fy: float, cx: float, cy: float
                  ) -> NDArray[np.float32]:
    """Tangent planes of the depth image: unit normals ``n`` (facing the camera) and ``n . P``.

    ``n = dP/du x dP/dv`` from central differences of the back-projected points (KinectFusion's
    normal map); NaN where a neighbour is missing, on the border, or the cross product vanishes.
    """
    h, w = z.shape
    u = (np.arange(w, dtype=np.float32) - np.float32(cx)) * np.float32(1.0 / fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(cy)) * np.float32(1.0 / fy)
    pts = np.empty((h, w, 3), np.float32)
    pts[..., 0] = u[None, :] * z
    pts[..., 1] = v[:, None] * z
    pts[..., 2] = z
    du = np.full_like(pts, np.nan)
    dv = np.full_like(pts, np.nan)
    du[:, 1:-1] = pts[:, 2:] - pts[:, :-2]
    dv[1:-1] = pts[2:] - pts[:-2]
    n = np.cross(du, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        d = np.sum(n * pts, axis=-1)
        flip = d > 0                         # make every normal face the camera (n . P < 0)
    n[flip] *= -1
    d[flip] *= -1
    out = np.concatenate([n, d[..., None]], axis=-1).astype(np.float32)
    return np.ascontiguousarray(out)


@dataclass(frozen=True, eq=False)
class CompactDvoFrame:
    """A :class:`DvoFrame` reduced to the intensity and depth of its finest level.

    What a keyframe store keeps of frames it may match again (loop closure): two float32
    images at ``last_level`` (0.6 MB for a 640x480 input at DVO's default level 1, against
    about 5 MB for the full pyramid with its lookup tables and point clouds).
    :func:`expand_frame` rebuilds the :class:`DvoFrame`, identical to the original.
    """

    intrinsics: CameraIntrinsics
    intensity: NDArray[np.float32]
    depth: NDArray[np.float32]
    key: tuple = field(repr=False)

    @property
    def nbytes(self) -> int:
        """Bytes held by the two images."""
        return int(self.intensity.nbytes + self.depth.nbytes)


def compact_frame(frame: DvoFrame) -> CompactDvoFrame:
    """The finest level's intensity and depth of a prepared frame (see :class:`CompactDvoFrame`)."""
    finest = frame.levels[min(frame.levels)]
    img = np.ascontiguousarray(finest.lookup_i[..., 0])
    z = np.ascontiguousarray(finest.lookup_z[..., 0])
    return CompactDvoFrame(frame.intrinsics, img, z, frame.key)


def expand_frame(frame: CompactDvoFrame, params: DvoParams) -> DvoFrame:
    """Rebuild the :class:`DvoFrame` a :class:`CompactDvoFrame` came from."""
    if frame.key != params._frame_key:
        raise ValidationError("CompactDvoFrame was prepared with other pyramid, depth-range or "
                              "selection parameters")
    return _pyramid(frame.intensity, frame.depth, frame.intrinsics, params)


def _as_dvo_frame(frame: Any, intrinsics: CameraIntrinsics | None, params: DvoParams,
                  role: str) -> DvoFrame:
    if isinstance(frame, DvoFrame):
        if frame.key != params._frame_key:
            raise ValidationError(f"{role}: DvoFrame was prepared with other pyramid, depth-range "
                                  "or selection parameters; call prepare_frame with these params")
        if intrinsics is not None and intrinsics != frame.intrinsics:
            raise ValidationError(f"{role}: DvoFrame was prepared with other intrinsics")
        return frame
    try:
        return prepare_frame(frame, intrinsics, params)
    except ValidationError as exc:
        raise ValidationError(f"{role}: {exc}") from None
