"""Every parameter and configuration class refuses NaN and out-of-range numbers on construction.

Enumerates the ``...Params`` and ``...Config`` dataclasses of ``algorithms``, ``sim`` and
``scenarios`` (a class added later is covered without a line here): each numeric field set to
NaN, and each to -1e9, must raise a :class:`TestbedError` naming the field, or (for -1e9) be a
value the field documents as valid (a signed offset, a coordinate).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import pkgutil
import typing

import pytest

import algorithms
import scenarios
import sim
from algorithms.errors import TestbedError

#: fields where any finite number is meaningful: signed offsets, positions, angles, times
SIGNED = {
    "MethodBParams": {"tau"},                   # a blob's sigma threshold (5.2.4), may be < 0
    "PursueConfig": {"navdata_offset_s"},       # a clock offset
    "OrbitConfig": {"height_m", "sweep_deg", "target_height_m"},  # heights and a direction
    "LoopPathConfig": {"height_m", "target_height_m", "start_deg"},  # heights and a direction
    "FieldLoopConfig": {"target_height_m"},    # a height
    "ArDroneParams": {"camera_pos_m"},          # a position in the body frame
    "WindParams": {"mean_mps"},                 # a velocity in the world frame
    "DepthNoiseParams": {"axial_z0_m"},         # the offset of the axial noise model
    "FlameParams": {"base_uv"},                 # image coordinates (may start off-frame)
    "SmokeParams": {"source_uv", "drift_px_s"},
    "FieldCameraParams": {"aim_height_m"},
    "MangoImagingParams": {"exposure_stops"},
    "PineappleParams": {"leaf_twist_rad"},
    "FollowerParams": {"lateral_offset_m", "look_away_rad"},
    "PursuitWorldParams": {"occluder_offset_m"},
}


def _classes() -> list[type]:
    found = []
    for pkg in (algorithms, sim, scenarios):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            try:
                mod = importlib.import_module(info.name)
            except ImportError:  # an optional stack that is not installed
                continue
            for name, obj in vars(mod).items():
                if inspect.isclass(obj) and dataclasses.is_dataclass(obj) and \
                        obj.__module__ == mod.__name__ and name.endswith(("Params", "Config")):
                    found.append(obj)
    return sorted(found, key=lambda c: f"{c.__module__}.{c.__qualname__}")


def _numeric_fields(cls: type) -> list[str]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        args = set(typing.get_args(tp)) - {type(None)}
        if tp is float or (args and args <= {float, int} and float in args):
            out.append(f.name)
    return out


CLASSES = [c for c in _classes() if _numeric_fields(c)]


def test_the_enumeration_finds_the_families():
    names = {c.__name__ for c in CLASSES}
    assert {"CamshiftParams", "QuickBlazeParams", "DvoParams", "FusionParams", "MethodBParams",
            "FlightConfig", "OrbitConfig", "PersonParams", "SmokeParams"} - names <= \
        {"QuickBlazeParams"}  # QuickBlaze holds only its blocks' classes
    assert len(CLASSES) >= 40


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_nan_and_absurd_numbers_are_refused_with_the_field_name(cls):
    try:
        default = cls()
    except TypeError:
        pytest.skip(f"{cls.__name__} has required fields")
    for name in _numeric_fields(cls):
        current = getattr(default, name)

        def like(x: float, current=current):
            return type(current)([x] * len(current)) if isinstance(current, tuple | list) \
                else x
        with pytest.raises((TestbedError, ValueError), match=name):
            dataclasses.replace(default, **{name: like(math.nan)})
        if name in SIGNED.get(cls.__name__, ()):
            continue
        try:
            dataclasses.replace(default, **{name: like(-1e9)})
        except (TestbedError, ValueError) as exc:
            assert name in str(exc), f"{cls.__name__}.{name}: {exc}"
        else:
            pytest.fail(f"{cls.__name__}.{name} = -1e9 accepted (add an Interval to its "
                        "@validated rules, or list the field in SIGNED if it is a signed "
                        "quantity)")
