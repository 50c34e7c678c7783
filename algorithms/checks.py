"""Input checks shared by the algorithm families (messages name the argument and the form)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from algorithms.errors import ValidationError

__all__ = ["check_rgb"]


def check_rgb(name: str, rgb: object) -> NDArray[np.uint8]:
    """``rgb`` if it is a non-empty (H, W, 3) uint8 array, else raise naming ``name``."""
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or \
            rgb.shape[2] != 3 or rgb.shape[0] < 1 or rgb.shape[1] < 1:
        raise ValidationError(f"{name}: expected an (H, W, 3) uint8 RGB image, got "
                              f"{getattr(rgb, 'shape', type(rgb).__name__)} "
                              f"{getattr(rgb, 'dtype', '')}".rstrip())
    return rgb
