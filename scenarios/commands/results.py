"""``testbed results``: each family's results page, generated from finished runs.

The figures of the families are never typed by hand: every page of ``docs/results/`` is written
by :func:`write_results` from run folders (``testbed run``: ``config.yaml``, ``metrics.json``,
``timing.json``, ``report.md``) and sweep folders (``testbed sweep``: ``sweep.yaml``,
``sweep.json``, ``report/report.md``). A page holds, per run, the runner's own report (its
tables and the dissertation's bars beside the measured figures) with the run's provenance: the
commit it ran at, the machine, the date, the seed and the overrides.

Which family a run belongs to is its runner's (:data:`scenarios.registry.RUNNERS`); a page is
written only for the families among the runs given, and only the pages it writes are replaced.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from recordings.atomic import write_text_atomic
from scenarios.config import ConfigError
from scenarios.outputs import claim_output, write_marker

__all__ = ["FAMILY_TITLES", "ResultRun", "ResultsSummary", "collect_runs", "write_results"]

#: family -> title of its page (the dissertation chapter in brackets)
FAMILY_TITLES: dict[str, str] = {
    "fire": "Fire detection with QuickBlaze (chapter 2)",
    "pursuit": "Pursuit: CAMSHIFT tracking and the joint EKF (chapter 3)",
    "segmentation": "Dense textured-fruit segmentation (chapter 4)",
    "counting": "Mango counting, methods A-D (chapter 5)",
    "reconstruction": "RGB-D reconstruction and fruit ellipsoids (chapter 6)",
    "foundation": "Foundation: scenes, sensors and recordings",
}


@dataclass(frozen=True)
class ResultRun:
    """One finished run or sweep found on disk.

    Attributes
    ----------
    folder : Path
    kind : {"run", "sweep"}
    name : str
        Scenario (run) or sweep name.
    family : str
    seed : int or None
        The run's seed (None for a sweep).
    overrides : tuple of str
    report : str
        The report body: everything of ``report.md`` above its metrics table (a run) or the
        whole sweep report.
    provenance : dict
        ``commit``, ``machine``, ``date_utc`` as the run recorded them ("unknown" when absent).
    tuning : bool or None
        Whether the run's seed is one of its scenario's ``tuning_seeds`` (used to tune or
        choose something, so its figures are in-sample); None for a sweep or a scenario file
        outside the library.
    """

    folder: Path
    kind: str
    name: str
    family: str
    seed: int | None
    overrides: tuple[str, ...]
    report: str
    provenance: dict[str, str] = field(default_factory=dict)
    tuning: bool | None = None


@dataclass(frozen=True)
class ResultsSummary:
    """What :func:`write_results` wrote: page path -> the runs on it."""

    pages: dict[Path, list[ResultRun]]


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: not readable as YAML ({exc})") from None


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not readable as JSON ({exc})") from None
    return data if isinstance(data, dict) else {}


def _family_of(scenario: str, runner: str | None = None) -> str:
    """A scenario's family: the library's, or its runner's (a scenario file of the user's)."""
    from scenarios.registry import RUNNERS, library

    spec = library().get(scenario)
    if spec is not None:
        return spec.family.value
    return RUNNERS[runner].family.value if runner in RUNNERS else "other"


def _provenance(info: dict[str, Any]) -> dict[str, str]:
    return {k: str(info.get(k) or "unknown") for k in ("commit", "machine", "date_utc")}


def _run(folder: Path) -> ResultRun:
    cfg = _read_yaml(folder / "config.yaml")
    if not isinstance(cfg, dict) or "scenario" not in cfg:
        raise ConfigError(f"{folder / 'config.yaml'}: not a run's configuration (no 'scenario')")
    text = (folder / "report.md").read_text(encoding="utf-8")
    body = text.split("\n## Metrics\n", 1)[0]
    from scenarios.registry import library

    name, seed = str(cfg["scenario"]), int(cfg.get("seed", 0))
    family = cfg.get("family") or _family_of(name, cfg.get("runner"))
    spec = library().get(name)
    return ResultRun(folder, "run", name, str(family), seed,
                     tuple(str(o) for o in cfg.get("overrides") or ()), body.strip(),
                     _provenance(_read_json(folder / "timing.json")),
                     None if spec is None else seed in spec.tuning_seeds)


def _sweep(folder: Path) -> ResultRun:
    spec = _read_yaml(folder / "sweep.yaml")
    if not isinstance(spec, dict) or "name" not in spec:
        raise ConfigError(f"{folder / 'sweep.yaml'}: not a sweep file (no 'name')")
    scenarios = [str(s) for s in spec.get("scenarios") or ()]
    family = _family_of(Path(scenarios[0]).stem if scenarios else "")
    report = folder / "report" / "report.md"
    body = report.read_text(encoding="utf-8").strip() if report.is_file() else (
        "(no report: run `testbed report` on the sweep folder)")
    return ResultRun(folder, "sweep", str(spec["name"]), family, None, (), body,
                     _provenance(_read_json(folder / "sweep.json")))


def collect_runs(paths: Iterable[str | Path]) -> list[ResultRun]:
    """Every finished run and sweep in or under ``paths``, in path order.

    A folder with ``sweep.yaml`` is a sweep (its own runs are not listed apart); a folder with
    ``config.yaml``, ``metrics.json`` and ``report.md`` is a run. Hidden folders (unfinished
    runs) are skipped.
    """
    found: list[ResultRun] = []
    for p in paths:
        root = Path(p)
        if not root.is_dir():
            raise ConfigError(f"{root}: no such folder (expected a run or sweep folder, or a "
                              "folder holding them)")
        stack = [root]
        while stack:
            d = stack.pop()
            if (d / "sweep.yaml").is_file():
                found.append(_sweep(d))
                continue
            if all((d / f).is_file() for f in ("config.yaml", "metrics.json", "report.md")):
                found.append(_run(d))
                continue
            stack.extend(sorted((c for c in d.iterdir() if c.is_dir()
                                 and not c.name.startswith(".")), reverse=True))
    return found


def _demote(markdown: str) -> str:
    """Headings one level down, so a report's ``#`` title sits under the page's title."""
    return re.sub(r"^(#{1,5}) ", r"#\1 ", markdown, flags=re.MULTILINE)


def _page(family: str, runs: Sequence[ResultRun], command: str) -> str:
    title = FAMILY_TITLES.get(family, family)
    lines = [f"# Results: {title}", "",
             f"Generated by `{command}` from the runs listed below; do not edit by hand (run "
             "the scenarios again and regenerate). Each section is the run's own report: the "
             "dissertation's figure beside the measured one where the chapter gives one.", "",
             "A seed marked *tuning* is one of the scenario's `tuning_seeds` (used to tune or "
             "choose something): its figures are in-sample.", "",
             "| run | seed | overrides | commit | machine | date (UTC) |",
             "|---|---|---|---|---|---|"]
    for r in runs:
        over = ", ".join(f"`{o}`" for o in r.overrides) or "-"
        seed = "-" if r.seed is None else str(r.seed) + (" (*tuning*)" if r.tuning else "")
        p = r.provenance
        lines.append(f"| {r.kind} `{r.name}` | {seed} | {over} | `{p['commit']}` | "
                     f"{p['machine']} | {p['date_utc']} |")
    for r in runs:
        lines += ["", _demote(r.report)]
    return "\n".join(lines).rstrip() + "\n"


def write_results(paths: Sequence[str | Path], out_dir: str | Path = "docs/results", *,
                  command: str | None = None) -> ResultsSummary:
    """Write ``<out_dir>/<family>.md`` for every family among the runs in ``paths``.

    Parameters
    ----------
    paths : sequence of path
        Run folders, sweep folders, or folders holding them (searched recursively).
    out_dir : path
        Folder of the pages; only the pages of the families found are (atomically) replaced.
        It must be absent, empty or an earlier output of ``testbed results``
        (:mod:`scenarios.outputs`).
    command : str, optional
        The command line quoted on each page (default: ``testbed results PATHS``).

    Raises
    ------
    ConfigError
        No finished run under ``paths``, or a run folder that cannot be read.
    """
    runs = collect_runs(paths)
    if not runs:
        raise ConfigError(f"no finished run or sweep under {', '.join(map(str, paths))} "
                          "(a run folder holds config.yaml, metrics.json and report.md)")
    command = command or "testbed results " + " ".join(map(str, paths))
    by_family: dict[str, list[ResultRun]] = {}
    for r in runs:
        by_family.setdefault(r.family, []).append(r)
    out = Path(out_dir)
    pages = {}
    with claim_output(out, "results", inputs=paths):
        out.mkdir(exist_ok=True)
        write_marker(out, "results")
        for family, group in sorted(by_family.items()):
            path = out / f"{family}.md"
            write_text_atomic(path, _page(family, group, command))
            pages[path] = group
    return ResultsSummary(pages)
