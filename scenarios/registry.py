"""The scenario registry: YAML files in ``scenarios/library/`` and the runners they name.

A scenario file::

    name: rgbd-orbit          # how `testbed run` finds it
    version: 1                # bumped when the scenario's behaviour changes
    runner: rgbd_orbit        # key of RUNNERS
    description: ...
    tags: [smoke, rgbd]
    seed: 1                   # default seed
    tuning_seeds: [1]         # seeds used to tune, calibrate or choose anything (optional)
    config: {...}             # validated against the runner's configuration dataclass
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import os
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from scenarios import LIBRARY_DIR
from scenarios.config import ConfigError, check_name, load_yaml_spec, resolve_named

__all__ = ["LIBRARY_DIR", "RUNNERS", "Family", "Runner", "RunnerEntry", "ScenarioSpec",
           "get_runner", "library", "load_spec", "resolve"]


class Family(enum.StrEnum):
    """The five algorithm families (the dissertation's chapters) and the shared foundation."""

    FIRE = "fire"                      # chapter 2
    PURSUIT = "pursuit"                # chapter 3
    SEGMENTATION = "segmentation"      # chapter 4
    COUNTING = "counting"              # chapter 5
    RECONSTRUCTION = "reconstruction"  # chapter 6
    FOUNDATION = "foundation"          # scenes, sensors and recordings


class RunnerEntry(NamedTuple):
    """Where a runner lives and which family's results it belongs to."""

    entry: str      # ``"module:function"`` of its ``run(config, ctx) -> RunOutcome``
    family: Family


#: runner name -> its entry point and family; the type of the function's ``config`` argument is
#: the runner's configuration dataclass
RUNNERS: dict[str, RunnerEntry] = {
    "rgbd_orbit": RunnerEntry("scenarios.runners.rgbd_orbit:run", Family.FOUNDATION),
    "pursuit": RunnerEntry("scenarios.runners.pursuit:run", Family.PURSUIT),
    "pursuit_fit": RunnerEntry("scenarios.runners.pursuit_experiments:fit_run", Family.PURSUIT),
    "pursuit_localization": RunnerEntry("scenarios.runners.pursuit_experiments:localization_run",
                                        Family.PURSUIT),
    "pursuit_experiment1": RunnerEntry("scenarios.runners.pursuit_experiments:experiment1_run",
                                       Family.PURSUIT),
    "fire_benchmark": RunnerEntry("scenarios.runners.fire_benchmark:run", Family.FIRE),
    "fire_calibrate": RunnerEntry("scenarios.runners.fire_calibrate:run", Family.FIRE),
    "fire_composite": RunnerEntry("scenarios.runners.fire_composite:run", Family.FIRE),
    "fire_calibrate_joint": RunnerEntry("scenarios.runners.fire_calibrate_joint:run",
                                        Family.FIRE),
    "field_segmentation": RunnerEntry("scenarios.runners.field_segmentation:run",
                                      Family.SEGMENTATION),
    "fruit_segment_real": RunnerEntry("scenarios.runners.fruit_segment_real:run",
                                      Family.SEGMENTATION),
    "rgbd_loop": RunnerEntry("scenarios.runners.rgbd_loop:run", Family.RECONSTRUCTION),
    "field_mock": RunnerEntry("scenarios.runners.field_mock:run", Family.RECONSTRUCTION),
    "ellipsoid_robustness": RunnerEntry("scenarios.runners.ellipsoid_robustness:run",
                                        Family.RECONSTRUCTION),
    "mango_counting": RunnerEntry("scenarios.runners.mango_counting:run", Family.COUNTING),
    "fruit_count_real": RunnerEntry("scenarios.runners.fruit_count_real:run", Family.COUNTING),
}


@dataclass(frozen=True)
class ScenarioSpec:
    """A scenario as declared in its file (configuration not yet resolved).

    ``tuning_seeds`` are the seeds used to tune, calibrate or choose anything about this
    scenario (its parameters, its protocol, a method's variant); a test that asserts a
    dissertation bar must not run on them (``tests/scenarios/honest_seeds.bar_seed``).
    """

    name: str
    runner: str
    version: int = 1
    description: str = ""
    tags: tuple[str, ...] = ()
    seed: int = 0
    #: seeds used to tune, calibrate or choose anything about this scenario; bar tests avoid them
    tuning_seeds: tuple[int, ...] = ()
    config: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        check_name(self.name)

    @property
    def family(self) -> Family:
        """The family of its runner, whose results page it belongs to."""
        return RUNNERS[self.runner].family

    @property
    def id(self) -> str:
        """Versioned id, e.g. ``rgbd-orbit-v1``."""
        return f"{self.name}-v{self.version}"


@dataclass(frozen=True)
class Runner:
    """A runner: its configuration dataclass and its run function."""

    name: str
    config_cls: type
    run: Callable[..., Any]


def load_spec(path: str | os.PathLike[str]) -> ScenarioSpec:
    """Read and validate a scenario file's top level."""
    spec = load_yaml_spec(ScenarioSpec, path, "scenario")
    path = Path(path)
    if spec.runner not in RUNNERS:
        raise ConfigError(f"{path}: runner: unknown runner {spec.runner!r}; available: "
                          f"{sorted(RUNNERS)}")
    return spec


def library() -> dict[str, ScenarioSpec]:
    """Every scenario shipped in ``scenarios/library/``, by name."""
    out: dict[str, ScenarioSpec] = {}
    for p in sorted(LIBRARY_DIR.glob("*.yaml")):
        spec = load_spec(p)
        if spec.name in out:
            raise ConfigError(f"{p}: scenario name {spec.name!r} also used by "
                              f"{out[spec.name].source}")
        out[spec.name] = spec
    return out


def resolve(name_or_file: str) -> ScenarioSpec:
    """A library scenario by name, or a scenario file by path."""
    return resolve_named(name_or_file, library, load_spec, "scenario")


def get_runner(name: str) -> Runner:
    """Import and return a runner by name."""
    if name not in RUNNERS:
        raise ConfigError(f"unknown runner {name!r}; available: {sorted(RUNNERS)}")
    module, _, attr = RUNNERS[name].entry.partition(":")
    run = getattr(importlib.import_module(module), attr)
    cfg = typing.get_type_hints(run).get("config")
    if cfg is None or not dataclasses.is_dataclass(cfg):
        raise ConfigError(f"runner {RUNNERS[name].entry} has no configuration dataclass as the "
                          "type of its 'config' argument")
    return Runner(name, cfg, run)
