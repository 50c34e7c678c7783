"""OpenCV results with their numpy dtype, for the type checker.

OpenCV's stubs type every image a function returns as ``cv2.typing.MatLike`` (a ``cv2.Mat`` or
an ndarray of any numeric dtype). At run time the binding returns a plain ndarray whose dtype
follows from the inputs and the flags. These functions state that dtype where the caller knows
it; they return their argument unchanged (``typing.cast``), so they cost nothing and convert
nothing.

Examples
--------
>>> import cv2
>>> import numpy as np
>>> u8(cv2.blur(np.zeros((4, 4), np.uint8), (3, 3))).dtype
dtype('uint8')
"""

from __future__ import annotations

from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["f32", "i32", "u8"]


def u8(image: cv2.typing.MatLike) -> NDArray[np.uint8]:
    """``image``, an OpenCV result known to be uint8."""
    return cast("NDArray[np.uint8]", image)


def f32(image: cv2.typing.MatLike) -> NDArray[np.float32]:
    """``image``, an OpenCV result known to be float32."""
    return cast("NDArray[np.float32]", image)


def i32(image: cv2.typing.MatLike) -> NDArray[np.int32]:
    """``image``, an OpenCV result known to be int32 (labels, statistics)."""
    return cast("NDArray[np.int32]", image)
