"""The shared input checks: closed choices as enums through coerce_enum."""

import doctest
import enum

import pytest

from algorithms import checks
from algorithms.checks import coerce_enum
from algorithms.errors import ValidationError
from algorithms.fire.quickblaze import FireKind, QuickBlaze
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
