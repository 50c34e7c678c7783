"""Input checks shared by the algorithm families (messages name the argument and the form)."""

from __future__ import annotations

import enum
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.errors import ValidationError

__all__ = ["check_array", "check_rgb", "coerce_enum"]

_E = TypeVar("_E", bound=enum.Enum)


def check_array(name: str, value: ArrayLike, shape: tuple[int | None, ...],
                dtype: Any = np.float64) -> NDArray[Any]:
    """``value`` as a read-only copy of ``shape`` (``None``: any size), or raise naming ``name``.

    Parameters
    ----------
    name : str
        How the error message names the argument.
    value : array_like
    shape : tuple of (int or None)
        Expected shape; ``None`` accepts any length along that axis.
    dtype : numpy dtype, optional
        Of the copy (default float64). Floating copies must be finite.

    Returns
    -------
    ndarray
        A new, read-only array.

    Raises
    ------
    ValidationError
        ``value`` is not numeric, has another shape, or contains NaN or infinite values.
    """
    try:
        arr = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name}: expected a numeric array of shape {_fmt(shape)}, "
                              f"got {type(value).__name__} ({exc})") from None
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise ValidationError(f"{name}: expected shape {_fmt(shape)}, got {arr.shape}")
    if np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: contains NaN or infinite values")
    arr.flags.writeable = False
    return arr


def _fmt(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1
                                                                          else "") + ")"


def check_rgb(name: str, rgb: object) -> NDArray[np.uint8]:
    """``rgb`` if it is a non-empty (H, W, 3) uint8 array, else raise naming ``name``."""
    if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or \
            rgb.shape[2] != 3 or rgb.shape[0] < 1 or rgb.shape[1] < 1:
        raise ValidationError(f"{name}: expected an (H, W, 3) uint8 RGB image, got "
                              f"{getattr(rgb, 'shape', type(rgb).__name__)} "
                              f"{getattr(rgb, 'dtype', '')}".rstrip())
    return rgb


def coerce_enum(name: str, value: Any, kind: type[_E], *,
                error: type[Exception] = ValidationError) -> _E:
    """``value`` as a member of the enum ``kind``, or raise naming ``name`` and the choices.

    A closed choice is an enum (``enum.StrEnum`` for those a configuration file or the command
    line spells as text); its member passes through unchanged and its value (``"slic"`` for
    ``SuperpixelMethod.SLIC``) converts to the member, so callers may pass either.

    Parameters
    ----------
    name : str
        How the error message names the argument, e.g. ``"SuperpixelParams.method"``.
    value : object
        A member of ``kind`` or one of its values.
    kind : enum type
    error : exception type, optional
        Raised for any other value (default :class:`~algorithms.errors.ValidationError`).

    Returns
    -------
    kind
        The member.

    Raises
    ------
    ValidationError
        (or ``error``) ``value`` is neither a member nor a member's value; the message lists the
        values.

    Examples
    --------
    >>> class Side(enum.StrEnum):
    ...     LEFT = "left"
    ...     RIGHT = "right"
    >>> coerce_enum("side", "left", Side) is Side.LEFT
    True
    >>> coerce_enum("side", "up", Side)
    Traceback (most recent call last):
    ...
    algorithms.errors.ValidationError: side: expected a Side or one of 'left', 'right', got 'up'
    """
    if isinstance(value, kind):
        return value
    try:
        return kind(value)
    except ValueError:
        choices = ", ".join(repr(m.value) for m in kind)
        article = "an" if kind.__name__[:1] in "AEIOU" else "a"
        raise error(f"{name}: expected {article} {kind.__name__} or one of {choices}, got "
                    f"{value!r}") from None
