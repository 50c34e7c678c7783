"""Sweep files and their expansion into runs: scenarios x parameter overrides x seeds.

A sweep file (YAML; shipped ones live in ``scenarios/library/sweeps/``)::

    name: experiment-1
    description: ...
    scenarios: [pursuit-localization]     # library names or scenario files
    seeds: {start: 1, count: 10}          # or a list: [1, 2, 5]
    set: {plot: false}                    # overrides every run gets
    grid:                                 # cartesian product of these values
      odometry_noise_level: [0.0, 0.1, 0.2]
    cases:                                # optional list of override sets, each x the grid
      - {flight.scene: park}
      - {flight.scene: room}
    report:                               # plots ``testbed report`` draws by default
      - x: odometry_noise_level
        metrics: [rmse_m.joint, rmse_m.no_filter]
    totals:                               # pooled ratios over the seeds (counts summed)
      - {numerator: hits, denominator: fruits, label: detection rate}

Keys are the ``key.path`` of ``testbed run --set``; values are YAML. Every run is one
``testbed run`` of its scenario, written atomically to ``SWEEP_DIR/runs/<scenario>/<case>/
seed-<n>``; a run whose folder is complete (same scenario version, seed and overrides) is
skipped when the sweep is started again (resume). A failing run is recorded (its error in the
results table, its traceback in ``errors/``) and the others go on. ``results.csv`` has one row
per run: scenario, seed, the swept parameters, status, error and every metric (dotted names; a
metric named like a parameter is ``metrics.<name>``); it holds no wall
times, so the same sweep gives the same bytes on any backend and worker count (timings go to
``sweep.json``).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from scenarios import LIBRARY_DIR
from scenarios.config import ConfigError, check_name, load_yaml_spec, resolve_named, to_dict
from scenarios.registry import ScenarioSpec, resolve
from scenarios.runner import resolve_config
from scenarios.sweeps.worker import RunTask

__all__ = ["SWEEPS_DIR", "PlotSpec", "SeedRange", "SweepSpec", "TotalSpec", "expand",
           "is_complete", "load_sweep", "resolve_sweep", "sweep_library"]

log = logging.getLogger(__name__)

SWEEPS_DIR = LIBRARY_DIR / "sweeps"


@dataclass(frozen=True, kw_only=True)
class SeedRange:
    """Seeds ``start, start + 1, ..., start + count - 1``."""

    start: int = 0
    count: int = 1

    def __post_init__(self) -> None:
        if self.start < 0:
            raise ConfigError(f"start: expected an integer >= 0, got {self.start}")
        if self.count < 1:
            raise ConfigError(f"count: expected an integer >= 1, got {self.count}")

    def values(self) -> list[int]:
        """The seeds in order."""
        return list(range(self.start, self.start + self.count))


@dataclass(frozen=True, kw_only=True)
class PlotSpec:
    """One plot of ``testbed report``: metrics (one series each) against a swept parameter.

    Attributes
    ----------
    x : str
        A swept parameter's ``key.path`` (or ``seed``).
    metrics : list of str
        Dotted metric names as in ``results.csv`` (e.g. ``rmse_m.joint``).
    labels : list of str
        Legend labels, one per metric (default: the metric names).
    title, xlabel, ylabel : str
    """

    x: str
    metrics: list[str]
    labels: list[str] = field(default_factory=list)
    title: str = ""
    xlabel: str = ""
    ylabel: str = ""

    def __post_init__(self) -> None:
        if not self.metrics:
            raise ConfigError("metrics: expected at least one metric name")
        if self.labels and len(self.labels) != len(self.metrics):
            raise ConfigError(f"labels: expected {len(self.metrics)} labels (one per metric), "
                              f"got {len(self.labels)}")


@dataclass(frozen=True, kw_only=True)
class TotalSpec:
    """One pooled ratio of ``testbed report``: a metric summed over a group's runs, over another.

    For a detection rate over several fields (hits over fruits), pooling the counts weighs every
    fruit once, where the mean of per-seed rates weighs every field once whatever its number of
    fruit. When both metrics are whole counts with the numerator at most the denominator, the
    report adds a Wilson score interval at the sweep's confidence; it takes the items as
    independent trials, so for the same fruit seen in several frames it is too narrow.

    Attributes
    ----------
    numerator, denominator : str
        Dotted metric names as in ``results.csv``.
    label : str
        Name in the report (default: ``numerator / denominator``).
    """

    numerator: str
    denominator: str
    label: str = ""


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """A sweep as declared in its file (see the module docstring).

    Attributes
    ----------
    name : str
    scenarios : list of str
        Scenario names (``testbed list``) or scenario files.
    seeds : SeedRange or list of int
    set : dict
        ``key.path`` -> value applied to every run.
    grid : dict
        ``key.path`` -> list of values; the runs cover their cartesian product.
    cases : list of dict
        Override sets, each combined with every grid point (default: one empty case).
    report : list of PlotSpec
    totals : list of TotalSpec
    confidence : float
        Level of the intervals over seeds in the report (0.95: the chapter's 95 %).
    description, source : str
    """

    name: str
    scenarios: list[str]
    seeds: SeedRange | list[int] = field(default_factory=SeedRange)
    set: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    cases: list[dict[str, Any]] = field(default_factory=list)
    report: list[PlotSpec] = field(default_factory=list)
    totals: list[TotalSpec] = field(default_factory=list)
    confidence: float = 0.95
    description: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        check_name(self.name)
        if not self.scenarios:
            raise ConfigError("scenarios: expected at least one scenario")
        for k, values in self.grid.items():
            if not values:
                raise ConfigError(f"grid.{k}: expected a non-empty list of values")
        if isinstance(self.seeds, list):
            if not self.seeds or any(s < 0 for s in self.seeds) or \
                    len(set(self.seeds)) != len(self.seeds):
                raise ConfigError(f"seeds: expected distinct non-negative integers, got "
                                  f"{self.seeds}")
        if not 0 < self.confidence < 1:
            raise ConfigError(f"confidence: expected a level in (0, 1), got {self.confidence}")

    def seed_values(self) -> list[int]:
        """The seeds of every run, in order."""
        return self.seeds.values() if isinstance(self.seeds, SeedRange) else list(self.seeds)

    def swept_keys(self) -> list[str]:
        """The parameters that vary between runs (cases' keys, then the grid's)."""
        keys: list[str] = []
        for case in self.cases:
            keys += [k for k in case if k not in keys]
        keys += [k for k in self.grid if k not in keys]
        return keys


def load_sweep(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and validate a sweep file."""
    return load_yaml_spec(SweepSpec, path, "sweep")


def sweep_library() -> dict[str, SweepSpec]:
    """The sweeps shipped in ``scenarios/library/sweeps/``, by name."""
    return {s.name: s for s in (load_sweep(p) for p in sorted(SWEEPS_DIR.glob("*.yaml")))}


def resolve_sweep(name_or_file: str) -> SweepSpec:
    """A shipped sweep by name, or a sweep file by path."""
    return resolve_named(name_or_file, sweep_library, load_sweep, "sweep")


# --------------------------------------------------------------------------------------------
# expansion into runs
# --------------------------------------------------------------------------------------------


def _value_text(v: Any) -> str:
    """A value as YAML text for ``key=value`` (JSON is YAML; floats keep their repr)."""
    return json.dumps(to_dict(v))


def _slug(params: Mapping[str, Any]) -> str:
    if not params:
        return "default"
    raw = ",".join(f"{k}={v if isinstance(v, str) else _value_text(v)}"
                   for k, v in params.items())
    safe = re.sub(r"[^A-Za-z0-9._=,+-]", "_", raw)
    if safe != raw or len(safe) > 80:
        digest = hashlib.sha1(raw.encode()).hexdigest()[:8]
        safe = f"{safe[:80]}-{digest}"
    return safe


def expand(sweep: SweepSpec) -> list[RunTask]:
    """Every run of the sweep in its order: scenario, case, grid point, seed.

    Each run's configuration is resolved here, so a wrong key or value in the sweep file is an
    error before anything runs, naming the scenario and the override.
    """
    specs: list[ScenarioSpec] = []
    for name in sweep.scenarios:
        try:
            specs.append(resolve(name))
        except ConfigError as exc:
            raise ConfigError(f"{sweep.source or sweep.name}: scenarios: {exc}") from None
    keys = list(sweep.grid)
    points = [dict(zip(keys, combo)) for combo in itertools.product(*sweep.grid.values())]
    cases = sweep.cases or [{}]
    fixed = [f"{k}={_value_text(v)}" for k, v in sweep.set.items()]
    tasks: list[RunTask] = []
    folders: set[str] = set()
    for spec in specs:
        for case in cases:
            for point in points:
                params = {**case, **point}
                overrides = (*fixed, *(f"{k}={_value_text(v)}" for k, v in params.items()))
                try:
                    resolve_config(spec, overrides)
                except ConfigError as exc:
                    raise ConfigError(f"{sweep.source or sweep.name}: scenario {spec.name}, "
                                      f"overrides {list(overrides)}: {exc}") from None
                slug = _slug(params)
                for seed in sweep.seed_values():
                    folder = f"runs/{spec.name}/{slug}/seed-{seed}"
                    if folder in folders:
                        raise ConfigError(f"{sweep.source or sweep.name}: two runs share the "
                                          f"folder {folder} (repeated case or grid value?)")
                    folders.add(folder)
                    tasks.append(RunTask(len(tasks), spec, seed, overrides, params, folder))
    return tasks


def is_complete(root: Path, task: RunTask) -> bool:
    """Whether ``task``'s folder holds a finished run of the same scenario version and inputs."""
    folder = root / task.folder
    try:
        cfg = yaml.safe_load((folder / "config.yaml").read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return False
    return (isinstance(cfg, dict) and (folder / "metrics.json").is_file()
            and cfg.get("id") == task.scenario.id and cfg.get("seed") == task.seed
            and list(cfg.get("overrides") or []) == list(task.overrides))


