"""Input checks shared by the algorithm families (messages name the argument and the form)."""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.errors import ValidationError

__all__ = ["BYTE", "BYTE_INT", "IMAGE_SIDE", "NON_NEGATIVE", "NON_NEGATIVE_INT", "POSITIVE",
           "POSITIVE_INT", "UNIT", "Interval", "check_array", "check_number", "check_rgb",
           "coerce_enum", "validated"]

_E = TypeVar("_E", bound=enum.Enum)
_C = TypeVar("_C", bound=type)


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


@dataclasses.dataclass(frozen=True)
class Interval:
    """The values a numeric parameter may take.

    Attributes
    ----------
    low, high : float or None
        Bounds (None: unbounded on that side).
    low_open, high_open : bool
        Whether the bound itself is excluded.
    integer : bool
        Only whole numbers (Python or numpy integers, not bool).
    infinite : bool
        Whether an infinite value (within the bounds) is allowed, e.g. a Huber threshold of
        ``inf`` that turns the robust kernel off. NaN is never allowed.
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    infinite: bool = False

    def describe(self) -> str:
        """The interval in words, e.g. ``"an integer >= 1"``, ``"a number in (0, 1]"``."""
        kind = "an integer" if self.integer else "a finite number" if not self.infinite \
            else "a number"
        if self.low is not None and self.high is not None:
            return (f"{kind} in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}"
                    f"{')' if self.high_open else ']'}")
        if self.low is not None:
            return f"{kind} {'>' if self.low_open else '>='} {self.low:g}"
        if self.high is not None:
            return f"{kind} {'<' if self.high_open else '<='} {self.high:g}"
        return kind

    def contains(self, value: object) -> bool:
        """Whether ``value`` is a number (not a bool) inside the interval."""
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer |
                                                     np.floating):
            return False
        v = float(value)
        if math.isnan(v) or (math.isinf(v) and not self.infinite):
            return False
        if self.integer and not isinstance(value, int | np.integer):
            return False
        if self.low is not None and (v < self.low or (self.low_open and v == self.low)):
            return False
        return not (self.high is not None and (v > self.high or
                                               (self.high_open and v == self.high)))


#: common intervals of parameters
POSITIVE = Interval(0.0, low_open=True)
NON_NEGATIVE = Interval(0.0)
UNIT = Interval(0.0, 1.0)
POSITIVE_INT = Interval(1, integer=True)
NON_NEGATIVE_INT = Interval(0, integer=True)
BYTE = Interval(0, 255)
#: a whole 8-bit level (thresholds on uint8 images)
BYTE_INT = Interval(0, 255, integer=True)
#: the side of an image in pixels (a larger frame is a typo, not a camera)
IMAGE_SIDE = Interval(1, 8192, integer=True)
#: any finite number (what every numeric field without a rule must be)
_FINITE = Interval()


def check_number(name: str, value: object, interval: Interval) -> None:
    """Raise :class:`ValidationError` naming ``name`` unless ``value`` lies in ``interval``.

    A tuple or list is checked item by item (``name[i]``).

    Examples
    --------
    >>> check_number("alpha", 0.02, Interval(0, 1, low_open=True))
    >>> check_number("alpha", float("nan"), Interval(0, 1, low_open=True))
    Traceback (most recent call last):
    ...
    algorithms.errors.ValidationError: alpha: expected a finite number in (0, 1], got nan
    """
    if isinstance(value, tuple | list):
        for i, v in enumerate(value):
            check_number(f"{name}[{i}]", v, interval)
        return
    if not interval.contains(value):
        raise ValidationError(f"{name}: expected {interval.describe()}, got {value!r}")


def _is_number(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float | np.integer |
                                                      np.floating)


def validated(**rules: Interval) -> Callable[[_C], _C]:
    """Class decorator for a parameter dataclass: check its numbers on construction.

    Put it below ``@dataclass`` (so that the generated ``__init__`` calls the check). Every
    field holding a number, or a tuple or list of numbers, must be finite (never NaN); a field
    named in ``rules`` must lie in its :class:`Interval` too. A ``__post_init__`` the class
    defines runs after these checks. Errors name the class and the field, e.g.
    ``"MotionParams.alpha: expected a finite number in (0, 1], got -1"``.
    """
    def decorate(cls: _C) -> _C:
        own = cls.__dict__.get("__post_init__")

        def __post_init__(self: Any) -> None:
            names = [f.name for f in dataclasses.fields(self)]
            unknown = set(rules) - set(names)
            if unknown:
                raise TypeError(f"validated: {cls.__name__} has no field {sorted(unknown)}")
            for n in names:
                value = getattr(self, n)
                rule = rules.get(n)
                if value is None:  # an optional parameter left unset
                    continue
                if rule is None:
                    items = value if isinstance(value, tuple | list) else (value,)
                    if not all(_is_number(v) for v in items) or not items:
                        continue
                    rule = _FINITE
                check_number(f"{cls.__name__}.{n}", value, rule)
            if own is not None:
                own(self)

        cls.__post_init__ = __post_init__  # type: ignore[attr-defined]
        return cls

    return decorate
