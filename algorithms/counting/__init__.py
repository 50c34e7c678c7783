"""Night-time mango fruit counting in canopy images (dissertation chapter 5).

Method A (:mod:`algorithms.counting.method_a`, after Payne et al. 2014): colour, variance,
local-mean and Hessian filters, then labelled blobs above an area threshold. Method B
(:mod:`algorithms.counting.method_b`, after Linker et al. 2012, extended): KNN pixel
classification on colour and smoothness, blob extension, contour arcs grouped into ellipses
scored by the model distance ``Delta_T``, and the trunk-colour index ``sigma``. Method D is
method A run on an image masked by method C's segmentation (``count_method_a(..., mask=)``).
:mod:`algorithms.counting.evaluation` matches detections to true fruit and computes the
statistics of Table 5.4 and the error causes of Table 5.5.

Every method takes an ``(H, W, 3)`` uint8 RGB image and ``scale`` = image width / 4752, the
camera's native width (5.2.1); pixel lengths in the parameters are multiplied by ``scale`` and
areas by ``scale**2``, so the parameter values stay those of the chapter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from algorithms.checks import check_rgb
from algorithms.errors import ValidationError

__all__ = ["NATIVE_FRUIT_PX", "NATIVE_WIDTH_PX", "CountResult", "FruitDetection", "check_mask",
           "check_rgb", "check_scale", "scale_for"]

#: width of the Canon 50D images of chapter 5 (4752 x 3168, 5.2.1)
NATIVE_WIDTH_PX = 4752
#: length of a mango in those images: a 10 cm fruit 2 m from the camera (5.2.1's geometry),
#: in native pixels; the fruit size a real image's labels are compared with to find its scale
NATIVE_FRUIT_PX = 170.0


@dataclass(frozen=True, slots=True)
class FruitDetection:
    """One detected fruit.

    Attributes
    ----------
    centre_xy : (2,) float64 ndarray
        Centre in pixels (x right, y down).
    area_px : float
        Pixels of the fruit region (method A: the blob; method B: the fitted ellipse).
    bbox : tuple of int
        ``(x0, y0, x1, y1)``, half-open pixel bounds.
    ellipse : tuple of float or None
        ``(cx, cy, a, b, angle_deg)``: semi-axes ``a >= b`` in pixels, the angle of ``a`` from
        the x axis towards y (image coordinates), degrees.
    score : float
        Method-specific confidence, larger is better (method A: 1; method B:
        ``1 / (1 + Delta_T)``).
    """

    centre_xy: NDArray[np.float64]
    area_px: float
    bbox: tuple[int, int, int, int]
    ellipse: tuple[float, float, float, float, float] | None = None
    score: float = 1.0

    def __post_init__(self) -> None:
        c = np.array(self.centre_xy, dtype=np.float64)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValidationError(f"centre_xy: expected 2 finite numbers, got {self.centre_xy!r}")
        c.flags.writeable = False
        object.__setattr__(self, "centre_xy", c)
        if len(self.bbox) != 4:
            raise ValidationError(f"bbox: expected (x0, y0, x1, y1), got {self.bbox!r}")
        object.__setattr__(self, "bbox", tuple(int(v) for v in self.bbox))
        if self.ellipse is not None:
            if len(self.ellipse) != 5:
                raise ValidationError("ellipse: expected (cx, cy, a, b, angle_deg), got "
                                      f"{self.ellipse!r}")
            object.__setattr__(self, "ellipse", tuple(float(v) for v in self.ellipse))


@dataclass(frozen=True, eq=False)
class CountResult:
    """One image's detections.

    Attributes
    ----------
    detections : tuple of FruitDetection
    mask : (H, W) bool ndarray or None
        The fruit-pixel mask the detections were taken from.
    stages : dict of str to (H, W) ndarray
        Named intermediate masks (for overlays and debugging), in pipeline order.
    """

    detections: tuple[FruitDetection, ...]
    mask: NDArray[np.bool_] | None = None
    stages: dict[str, NDArray] = field(default_factory=dict)

    @property
    def count(self) -> int:
        """Number of detections."""
        return len(self.detections)

    def centres_xy(self) -> NDArray[np.float64]:
        """(N, 2) centres of the detections."""
        return np.array([d.centre_xy for d in self.detections], np.float64).reshape(-1, 2)


def check_mask(name: str, mask: object, shape: tuple[int, int]) -> NDArray[np.bool_]:
    """``mask`` as an (H, W) bool array of ``shape``, else raise naming ``name``."""
    if not isinstance(mask, np.ndarray) or mask.shape != tuple(shape):
        raise ValidationError(f"{name}: expected an (H, W) mask of shape {tuple(shape)}, got "
                              f"{getattr(mask, 'shape', type(mask).__name__)}")
    if mask.dtype != np.bool_ and not np.issubdtype(mask.dtype, np.integer):
        raise ValidationError(f"{name}: expected a bool or integer mask, got {mask.dtype}")
    return mask.astype(bool, copy=False)


def check_scale(scale: object) -> float:
    """``scale`` as a positive finite float, else raise naming it."""
    try:
        s = float(scale)  # type: ignore[arg-type]  # any object: float() says if it is a number
    except (TypeError, ValueError):
        raise ValidationError(f"scale: expected a positive number (image width / "
                              f"{NATIVE_WIDTH_PX}), got {scale!r}") from None
    if not np.isfinite(s) or s <= 0:
        raise ValidationError(f"scale: expected a positive number (image width / "
                              f"{NATIVE_WIDTH_PX}), got {s}")
    return s


def scale_for(rgb: NDArray) -> float:
    """The ``scale`` of an image: its width over the native 4752 px (5.2.1)."""
    return rgb.shape[1] / NATIVE_WIDTH_PX
