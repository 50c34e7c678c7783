"""The shared input checks: closed choices as enums, numbers in their intervals."""

import dataclasses
import doctest
import enum
import math

import pytest

from algorithms import checks
from algorithms.checks import (
    BYTE,
    IMAGE_SIDE,
    NON_NEGATIVE,
    POSITIVE,
    POSITIVE_INT,
    UNIT,
    Interval,
    coerce_enum,
    validated,
)
from algorithms.errors import ValidationError
from algorithms.fire.blocks import FlameColorParams, MotionParams
from algorithms.fire.quickblaze import FireKind, QuickBlaze, QuickBlazeParams
from algorithms.reconstruction.fusion import FusionParams, FusionWeighting
from algorithms.segmentation.dense import SvmKernel, SvmParams
from algorithms.segmentation.superpixels import SuperpixelMethod, SuperpixelParams


class _Side(enum.StrEnum):
    LEFT = "left"
    RIGHT = "right"


def test_coerce_enum_passes_members_converts_values_and_lists_the_choices():
    assert coerce_enum("side", _Side.LEFT, _Side) is _Side.LEFT
    assert coerce_enum("side", "right", _Side) is _Side.RIGHT
    with pytest.raises(ValidationError,
                       match=r"^side: expected a _Side or one of 'left', 'right', got 'up'$"):
        coerce_enum("side", "up", _Side)
    with pytest.raises(ValidationError, match="got None"):
        coerce_enum("side", None, _Side)
    with pytest.raises(KeyError, match="side: expected"):
        coerce_enum("side", "up", _Side, error=KeyError)


def test_docstring_examples():
    failed, attempted = doctest.testmod(checks)
    assert failed == 0 and attempted > 0


@pytest.mark.parametrize("make, field, kind, value", [
    (lambda v: FusionParams(weighting=v), "weighting", FusionWeighting, "dissertation"),
    (lambda v: SuperpixelParams(method=v), "method", SuperpixelMethod, "slic"),
    (lambda v: SvmParams(kernel=v), "kernel", SvmKernel, "chi2"),
])
def test_parameter_choices_take_the_enum_or_its_value(make, field, kind, value):
    got = getattr(make(value), field)
    assert got is kind(value) and got == value  # a StrEnum still equals its text
    with pytest.raises(ValidationError, match=rf"\.{field}: expected a {kind.__name__} or one of"):
        make("bogus")


def test_quickblaze_streams_take_the_enum_or_its_value():
    assert QuickBlaze(streams=("smoke",)).flame is None
    assert QuickBlaze(streams=(FireKind.FLAME,)).smoke is None
    with pytest.raises(ValidationError, match="QuickBlaze.streams: expected a FireKind"):
        QuickBlaze(streams=("water",))
    with pytest.raises(ValidationError, match="QuickBlaze.streams: expected 'flame' and/or"):
        QuickBlaze(streams=())


@pytest.mark.parametrize("interval, inside, outside, words", [
    (POSITIVE, [1e-9, 3, 2.5], [0, -1, math.inf, math.nan, True, "1"], "a finite number > 0"),
    (NON_NEGATIVE, [0, 0.0, 7], [-1e-9, math.nan, None], "a finite number >= 0"),
    (UNIT, [0, 0.5, 1], [-0.1, 1.1], "a finite number in [0, 1]"),
    (POSITIVE_INT, [1, 5], [0, 1.0, 2.5, False], "an integer >= 1"),
    (BYTE, [0, 255, 12.5], [256, -1], "a finite number in [0, 255]"),
    (IMAGE_SIDE, [1, 8192], [0, 8193, 100000, 160.5], "an integer in [1, 8192]"),
    (Interval(0, 1, low_open=True, high_open=True), [0.5], [0, 1], "a finite number in (0, 1)"),
    (Interval(0, infinite=True), [math.inf, 0], [-math.inf, math.nan], "a number >= 0"),
])
def test_intervals(interval, inside, outside, words):
    assert all(interval.contains(v) for v in inside)
    assert not any(interval.contains(v) for v in outside)
    assert interval.describe() == words


@dataclasses.dataclass(frozen=True, kw_only=True)
@validated(rate=POSITIVE, size=IMAGE_SIDE)
class _Params:
    rate: float = 1.0
    size: tuple[int, int] = (4, 3)
    offset: float = 0.0          # no rule: any finite number
    scale: float | None = None   # unset optional
    name: str = "x"
    checked: list = dataclasses.field(default_factory=list)

    def __post_init__(self):
        self.checked.append("own")


def test_validated_checks_every_number_then_runs_the_class_check():
    p = _Params(offset=-3.0, scale=2.0)
    assert p.checked == ["own"]
    for kwargs, message in [
            ({"rate": 0.0}, "_Params.rate: expected a finite number > 0, got 0.0"),
            ({"rate": math.nan}, "_Params.rate: expected a finite number > 0, got nan"),
            ({"size": (4, -3)}, r"_Params.size\[1\]: expected an integer in \[1, 8192\], got -3"),
            ({"offset": math.inf}, "_Params.offset: expected a finite number, got inf"),
            ({"scale": math.nan}, "_Params.scale: expected a finite number, got nan")]:
        with pytest.raises(ValidationError, match=message):
            _Params(**kwargs)

    @dataclasses.dataclass
    @validated(nope=POSITIVE)
    class Wrong:
        x: float = 1.0

    with pytest.raises(TypeError, match="Wrong has no field"):
        Wrong()


def test_fire_parameters_are_checked_on_construction():
    """Table 2.1's thresholds: NaN or negative values made a detector that never alarms."""
    with pytest.raises(ValidationError, match="MotionParams.alpha: expected a finite number in "
                       r"\(0, 1\], got nan"):
        MotionParams(alpha=math.nan)
    with pytest.raises(ValidationError, match="FlameColorParams.red_threshold"):
        FlameColorParams(red_threshold=-5)
    with pytest.raises(ValidationError, match="QuickBlazeParams.analysis_size"):
        QuickBlazeParams(analysis_size=(0, 240))
    QuickBlazeParams()  # the defaults are valid
