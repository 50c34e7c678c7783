"""Run a scenario into one folder: ``config.yaml``, ``metrics.json``, plots, ``report.md``.

The run folder is assembled in a temporary sibling and renamed into place when complete, so a
folder that exists is always a finished run. ``metrics.json`` holds only values that depend on
the seed and configuration (never wall times), so the same seed gives a byte-identical file;
timings go to ``timing.json``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from recordings.atomic import atomic_path, write_text_atomic
from scenarios.config import ConfigError, apply_overrides, build, to_dict
from scenarios.outputs import output_folder
from scenarios.registry import ScenarioSpec, get_runner

__all__ = ["Progress", "RunContext", "RunOutcome", "cpu_model", "default_out_dir",
           "flatten_metrics",
           "provenance", "resolve_config", "run_scenario", "save_figure"]

log = logging.getLogger(__name__)

#: progress(done, total, message)
Progress = Callable[[int, int, str], None]


@dataclass
class RunContext:
    """What a runner gets besides its configuration.

    Attributes
    ----------
    out_dir : Path
        The (temporary) run folder to write artefacts into.
    seed : int
    seeds : numpy.random.SeedSequence
        Root of the run's randomness; spawn one child per source (world, sensors, noise) so
        adding a source does not shift the others.
    progress : Progress
    timings : dict
        Wall times in seconds the runner wants reported (written to ``timing.json``).
    """

    out_dir: Path
    seed: int
    seeds: np.random.SeedSequence
    progress: Progress
    timings: dict[str, float] = field(default_factory=dict)

    def rng(self, *path: int) -> np.random.Generator:
        """A generator for one named source, ``SeedSequence(seed, spawn_key=path)``."""
        return np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=tuple(path)))


@dataclass
class RunOutcome:
    """What a runner returns.

    Attributes
    ----------
    metrics : dict
        Nested, JSON-serialisable, deterministic.
    report : str
        Markdown body of the report (the runner's sections).
    plots : list of str
        File names of PNG plots the runner wrote into ``out_dir``.
    passed : bool or None
        Whether the scenario's own checks held, when it has any.
    """

    metrics: dict[str, Any]
    report: str = ""
    plots: list[str] = field(default_factory=list)
    passed: bool | None = None


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    return obj


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what :mod:`platform` knows of it."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def provenance() -> dict[str, str]:
    """Where and when a result was made: ``commit``, ``machine``, ``date_utc``.

    ``commit`` is the testbed's git commit (``+dirty`` when its tree has uncommitted changes),
    or ``unknown`` outside a git checkout. Written to ``timing.json`` and ``sweep.json``, never to
    ``metrics.json`` (which must depend on the seed and configuration only).
    """
    import datetime
    import subprocess

    root = Path(__file__).resolve().parents[1]
    commit = "unknown"
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, timeout=10)
        if head.returncode == 0:
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                    "--untracked-files=no"], capture_output=True, text=True,
                                   timeout=10)
            commit = head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return {"commit": commit,
            "machine": f"{platform.node()} ({platform.processor() or platform.machine()}, "
                       f"{os.cpu_count()} cores)",
            "date_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M")}


def save_figure(fig: Any, path: str | Path, *, dpi: int = 100) -> str:
    """Save a matplotlib figure as PNG atomically and close it; returns the file name."""
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return Path(path).name


def resolve_config(spec: ScenarioSpec, overrides: Sequence[str] = ()) -> tuple[Any, int]:
    """The runner's configuration dataclass and the seed, after ``--set`` overrides.

    ``seed=N`` among the overrides sets the seed; other keys address ``config``.
    """
    runner = get_runner(spec.runner)
    seed_over = [o for o in overrides if o.split("=", 1)[0].strip() == "seed"]
    rest = [o for o in overrides if o not in seed_over]
    seed = spec.seed
    if seed_over:
        seed = apply_overrides({}, seed_over[-1:])["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"seed: expected a non-negative integer, got {seed!r}")
    data = apply_overrides(spec.config, rest)
    return build(runner.config_cls, data, "config"), int(seed)


def default_out_dir(spec: ScenarioSpec, seed: int) -> Path:
    """``runs/<name>/seed-<seed>`` under the current directory."""
    return Path("runs") / spec.name / f"seed-{seed}"


def run_scenario(spec: ScenarioSpec, *, seed: int | None = None,
                 overrides: Sequence[str] = (), out_dir: str | Path | None = None,
                 progress: Progress | None = None, force: bool = False
                 ) -> tuple[Path, RunOutcome]:
    """Run a scenario and write its folder.

    Parameters
    ----------
    spec : ScenarioSpec
    seed : int, optional
        Overrides the scenario's seed (and a ``seed=`` override).
    overrides : sequence of str
        ``key.path=value`` overrides of ``config``.
    out_dir : path, optional
        Run folder; default :func:`default_out_dir`. It must be absent, empty or an earlier run
        of the same scenario, seed and resolved configuration, which is replaced once the new
        run is complete (:func:`scenarios.outputs.output_folder`); checked before the run.
    progress : callable, optional
        ``progress(done, total, message)``.
    force : bool
        Replace an earlier run in ``out_dir`` made with another configuration (never a folder
        holding files that are not a run's).

    Returns
    -------
    (Path, RunOutcome)
    """
    config, spec_seed = resolve_config(spec, overrides)
    seed = spec_seed if seed is None else int(seed)
    if seed < 0:
        raise ConfigError(f"seed: expected a non-negative integer, got {seed}")
    runner = get_runner(spec.runner)
    out = Path(out_dir) if out_dir is not None else default_out_dir(spec, seed)
    resolved = {"scenario": spec.name, "id": spec.id, "runner": spec.runner,
                "family": spec.family.value, "seed": seed,
                "overrides": list(overrides), "config": to_dict(config)}
    identity = {k: resolved[k] for k in ("scenario", "runner", "seed", "config")}
    with output_folder(out, "run", identity=identity, force=force) as tmp:
        write_text_atomic(tmp / "config.yaml", yaml.safe_dump(resolved, sort_keys=False))
        ctx = RunContext(tmp, seed, np.random.SeedSequence(seed),
                         progress or (lambda done, total, msg: None))
        t0 = time.perf_counter()
        outcome: RunOutcome = runner.run(config, ctx)
        ctx.timings.setdefault("total_s", time.perf_counter() - t0)
        metrics = _jsonable(outcome.metrics)
        write_text_atomic(tmp / "metrics.json", json.dumps(metrics, indent=2, sort_keys=True)
                          + "\n")
        timing = {**provenance(), **{k: round(v, 6) for k, v in ctx.timings.items()}}
        write_text_atomic(tmp / "timing.json", json.dumps(timing, indent=2) + "\n")
        write_text_atomic(tmp / "report.md", _report(spec, seed, overrides, metrics, outcome,
                                                     ctx.timings))
    return out, outcome


def flatten_metrics(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested metrics as ``{"a.b": value}``, in order."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten_metrics(v, key + "."))
        else:
            out[key] = v
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _report(spec: ScenarioSpec, seed: int, overrides: Sequence[str], metrics: Mapping[str, Any],
            outcome: RunOutcome, timings: Mapping[str, float]) -> str:
    lines = [f"# {spec.name} (seed {seed})", "", spec.description.strip(), ""]
    if outcome.passed is not None:
        lines += [f"**Checks: {'passed' if outcome.passed else 'FAILED'}**", ""]
    if overrides:
        lines += ["Overrides: " + ", ".join(f"`{o}`" for o in overrides), ""]
    if outcome.report:
        lines += [outcome.report.strip(), ""]
    lines += ["## Metrics", "", "| metric | value |", "|---|---|"]
    lines += [f"| `{k}` | {_fmt(v)} |" for k, v in flatten_metrics(metrics).items()]
    lines += ["", "## Plots", ""]
    lines += [f"![{p}]({p})" for p in outcome.plots] or ["(none)"]
    lines += ["", "## Timing (this machine; not part of metrics.json; key suffix = unit)", ""]
    lines += [f"- {k}: {v:.3f}" for k, v in timings.items()]  # keys carry the unit
    lines += ["", "Configuration: `config.yaml`; metrics: `metrics.json`.", ""]
    return "\n".join(lines)
