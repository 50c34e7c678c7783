from dataclasses import dataclass, field
from typing import Literal

import pytest

from scenarios.config import ConfigError, apply_overrides, build, describe, to_dict


@dataclass(frozen=True, kw_only=True)
class Inner:
    width: int = 640
    scale: float = 1.0
    mode: Literal["fast", "exact"] = "fast"
    size: tuple[int, int] = (4, 5)


@dataclass(frozen=True, kw_only=True)
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    flag: bool = False
    maybe: float | None = None


@dataclass(frozen=True, kw_only=True)
class Tuned:
    """Defaults that differ from the nested classes' own (as a scenario's factories give)."""

    inner: Inner = field(default_factory=lambda: Inner(width=320, mode="exact"))
    outer: Outer = field(default_factory=lambda: Outer(name="t", inner=Inner(scale=3.0)))
    optional: Inner | None = field(default_factory=lambda: Inner(size=(7, 8)))


def test_nested_mapping_changes_only_its_keys_of_the_fields_default():
    c = build(Tuned, {"inner": {"scale": 2.0}, "outer": {"inner": {"width": 100}},
                      "optional": {"width": 1}})
    assert c.inner == Inner(width=320, mode="exact", scale=2.0)
    assert c.outer == Outer(name="t", inner=Inner(scale=3.0, width=100))
    assert c.optional == Inner(size=(7, 8), width=1)
    assert build(Tuned, {}) == Tuned()
    assert build(Tuned, {"optional": None}).optional is None
    # an override on the command line goes the same way
    assert build(Tuned, apply_overrides({}, ["outer.inner.mode=exact"])).outer == \
        Outer(name="t", inner=Inner(scale=3.0, mode="exact"))


def test_build_fills_defaults_and_round_trips():
    c = build(Outer, {"inner": {"width": 320, "scale": 2}})
    assert c.inner.width == 320 and c.inner.scale == 2.0 and isinstance(c.inner.scale, float)
    assert build(Outer, to_dict(c)) == c
    assert to_dict(c)["inner"]["size"] == [4, 5]


@pytest.mark.parametrize("data, match", [
    ({"inner": {"widht": 3}}, r"config.inner.widht: unknown key; Inner accepts"),
    ({"inner": {"width": "640"}}, r"config.inner.width: expected an integer, got '640'"),
    ({"inner": {"width": 1.5}}, r"config.inner.width: expected an integer"),
    ({"flag": 1}, r"config.flag: expected true or false"),
    ({"inner": {"mode": "slow"}}, r"config.inner.mode: expected one of \['fast', 'exact'\]"),
    ({"inner": {"size": [1]}}, r"config.inner.size: expected 2 items"),
    ({"inner": 3}, r"config.inner: expected a mapping for Inner"),
    ({"maybe": "a"}, r"config.maybe: expected float \| null"),
])
def test_errors_name_the_key_path(data, match):
    with pytest.raises(ConfigError, match=match):
        build(Outer, data, "config")


def test_overrides_parse_yaml_values():
    d = apply_overrides({"inner": {"width": 640}}, ["inner.width=320", "inner.mode=exact",
                                                     "flag=true", "new.key=[1, 2]"])
    assert d == {"inner": {"width": 320, "mode": "exact"}, "flag": True, "new": {"key": [1, 2]}}
    with pytest.raises(ConfigError, match="expected key.path=value"):
        apply_overrides({}, ["nonsense"])
    with pytest.raises(ConfigError, match="inner.width is not a mapping"):
        apply_overrides({"inner": {"width": 3}}, ["inner.width.x=1"])


def test_describe_lists_every_leaf():
    rows = {k: (t, d) for k, t, d in describe(Outer)}
    assert rows["inner.width"] == ("int", 640)
    assert rows["inner.mode"][0] == "'fast' | 'exact'"


def test_scenario_override_keeps_the_runner_s_nested_defaults():
    from scenarios.registry import resolve
    from scenarios.runner import resolve_config

    plain, _ = resolve_config(resolve("mango-counting"), [])
    tuned, _ = resolve_config(resolve("mango-counting"), ["segmentation.svm.kernel=chi2"])
    assert tuned.segmentation.svm.kernel == "chi2"
    assert tuned.segmentation.dictionary_descriptors == \
        plain.segmentation.dictionary_descriptors == 200_000
    cam, _ = resolve_config(resolve("field-mock-rgbd"), ["camera.width=320"])
    assert cam.camera.width == 320 and cam.camera.depth_noise is not None
