"""``testbed report SWEEP_DIR``: metrics against a swept parameter, intervals over seeds.

Reads ``results.csv`` and ``sweep.yaml`` of a sweep folder. For every plot (the sweep file's
``report`` section, or one given on the command line) and every group of runs that share the
scenario and the other swept parameters, it computes per value of ``x`` the mean of each metric
over the seeds and its two-sided confidence interval from Student's t distribution
(``mean +- t_{(1+c)/2, n-1} s / sqrt(n)``, ``c`` the sweep's ``confidence``, 0.95 by default).
For every pooled ratio (the sweep file's ``totals``) and group it sums the numerator and the
denominator over the seeds, with a Wilson score interval when they are whole counts. Failed runs
and missing values are left out and counted. Writes ``report/summary.csv``, ``report/totals.csv``
(when there are totals), one PNG per plot and ``report/report.md``, atomically.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from recordings.atomic import write_text_atomic
from scenarios.config import ConfigError, build, read_yaml_mapping
from scenarios.runner import save_figure
from scenarios.sweeps.run import FIXED_COLUMNS, ROW_STATUSES
from scenarios.sweeps.spec import PlotSpec, SweepSpec, TotalSpec

__all__ = ["PooledRatio", "SeriesPoint", "plot_from_args", "pool", "read_results", "summarise",
           "totals_from_args", "write_report"]


@dataclass(frozen=True)
class SeriesPoint:
    """One metric's statistics at one ``x`` for one group of runs."""

    group: str
    metric: str
    x: str
    n: int
    missing: int
    mean: float
    std: float
    ci_low: float
    ci_high: float


@dataclass(frozen=True)
class PooledRatio:
    """One pooled ratio for one group of runs: sums over the seeds.

    ``ci_low`` and ``ci_high`` are the Wilson score interval, NaN unless both sums are whole
    counts with ``numerator <= denominator``.
    """

    group: str
    label: str
    runs: int
    missing: int
    numerator: float
    denominator: float
    ratio: float
    ci_low: float
    ci_high: float


def read_results(folder: str | Path) -> tuple[SweepSpec, list[dict[str, str]]]:
    """The sweep's specification and its ``results.csv`` rows."""
    folder = Path(folder)
    table, spec_file = folder / "results.csv", folder / "sweep.yaml"
    if not table.is_file() or not spec_file.is_file():
        raise ConfigError(f"{folder}: not a sweep folder (expected results.csv and sweep.yaml "
                          "written by testbed sweep)")
    try:
        sweep = build(SweepSpec, read_yaml_mapping(spec_file, "sweep"))
    except ConfigError as exc:
        raise ConfigError(f"{spec_file}: {exc}") from None
    try:
        with table.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = [c for c in FIXED_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise ConfigError(f"{table}: the header lacks the column(s) {missing} of a "
                                  "sweep's results (written by testbed sweep)")
            rows = []
            for row in reader:
                where = f"{table}:{reader.line_num}"
                if None in row or None in row.values():
                    raise ConfigError(f"{where}: expected {len(reader.fieldnames or [])} "
                                      "comma-separated columns as in the header")
                if row["status"] not in ROW_STATUSES:
                    raise ConfigError(f"{where}: status: expected one of {list(ROW_STATUSES)}, "
                                      f"got {row['status']!r}")
                if not row["seed"].isdigit():
                    raise ConfigError(f"{where}: seed: expected a whole number, got "
                                      f"{row['seed']!r}")
                rows.append(row)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ConfigError(f"{table}: not a results table ({exc})") from None
    return sweep, rows


def _float(text: str | None) -> float:
    if text is None or text == "":
        return math.nan
    if text in ("true", "false"):
        return float(text == "true")
    try:
        return float(text)
    except ValueError:
        return math.nan


def _interval(values: np.ndarray, confidence: float) -> tuple[float, float, float]:
    from scipy import stats

    mean = float(values.mean())
    if len(values) < 2:
        return mean, math.nan, math.nan
    std = float(values.std(ddof=1))
    half = float(stats.t.ppf((1 + confidence) / 2, len(values) - 1) * std
                 / math.sqrt(len(values)))
    return mean, std, half


def _group(row: dict[str, str], keys: Sequence[str]) -> str:
    """The label of a run's group: its scenario and its values of ``keys``."""
    return ", ".join([row["scenario"]] + [f"{k}={row[k]}" for k in keys])


def _cell(v: float) -> str:
    """A float for a CSV cell: exact (``repr``), empty when not finite."""
    return "" if not math.isfinite(v) else repr(v)


def _wilson(k: float, n: float, confidence: float) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (whole counts, ``0 <= k <= n``)."""
    from scipy import stats

    ci = stats.binomtest(int(k), int(n)).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def _check_metrics(sweep: SweepSpec, rows: Sequence[dict[str, str]], names: Sequence[str]
                   ) -> None:
    missing = [m for m in names if m not in rows[0]]
    if missing and any(r["status"] == "ok" for r in rows):
        fixed = {*FIXED_COLUMNS, *sweep.swept_keys()}
        raise ConfigError(f"metrics: {missing} not in results.csv; metrics: "
                          f"{[k for k in rows[0] if k not in fixed]}")


def pool(sweep: SweepSpec, rows: Sequence[dict[str, str]], total: TotalSpec
         ) -> list[PooledRatio]:
    """``total``'s numerator and denominator summed over the seeds of each group of runs.

    A group is the runs that share the scenario and every swept parameter. A run counts when it
    is ok and has both values.
    """
    if not rows:
        raise ConfigError("results.csv has no runs")
    _check_metrics(sweep, rows, [total.numerator, total.denominator])
    keys = sweep.swept_keys()
    groups: dict[str, list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault(_group(r, keys), []).append(r)
    label = total.label or f"{total.numerator} / {total.denominator}"
    out = []
    for group, runs in groups.items():
        pairs = [(_float(r.get(total.numerator)), _float(r.get(total.denominator)))
                 for r in runs if r["status"] == "ok"]
        pairs = [(a, b) for a, b in pairs if math.isfinite(a) and math.isfinite(b)]
        k = float(sum(a for a, _ in pairs))
        n = float(sum(b for _, b in pairs))
        ratio = k / n if n else math.nan
        counts = all(a == int(a) and b == int(b) and 0 <= a <= b for a, b in pairs)
        lo, hi = _wilson(k, n, sweep.confidence) if pairs and counts and n > 0 else \
            (math.nan, math.nan)
        out.append(PooledRatio(group, label, len(pairs), len(runs) - len(pairs), k, n, ratio,
                               lo, hi))
    return out


def _sort_key(x: str) -> tuple[int, float, str]:
    v = _float(x)
    return (0, v, "") if math.isfinite(v) else (1, 0.0, x)


def summarise(sweep: SweepSpec, rows: Sequence[dict[str, str]], plot: PlotSpec
              ) -> list[SeriesPoint]:
    """Statistics of ``plot``'s metrics per group and ``x`` over the seeds."""
    if not rows:
        raise ConfigError("results.csv has no runs")
    if plot.x != "seed" and plot.x not in rows[0]:
        raise ConfigError(f"x: {plot.x!r} is not a column of results.csv; swept parameters: "
                          f"{sweep.swept_keys()}")
    _check_metrics(sweep, rows, plot.metrics)
    others = [k for k in sweep.swept_keys() if k != plot.x]
    groups: dict[str, dict[str, list[dict[str, str]]]] = {}
    for r in rows:
        groups.setdefault(_group(r, others), {}).setdefault(r[plot.x], []).append(r)
    out: list[SeriesPoint] = []
    for label, by_x in groups.items():
        for metric in plot.metrics:
            for x in sorted(by_x, key=_sort_key):
                vals = np.array([_float(r.get(metric)) if r["status"] == "ok" else math.nan
                                 for r in by_x[x]])
                ok = vals[np.isfinite(vals)]
                if len(ok) == 0:
                    out.append(SeriesPoint(label, metric, x, 0, len(vals), math.nan, math.nan,
                                           math.nan, math.nan))
                    continue
                mean, std, half = _interval(ok, sweep.confidence)
                out.append(SeriesPoint(label, metric, x, len(ok), len(vals) - len(ok), mean,
                                       std, mean - half, mean + half))
    return out


def _plot(points: Sequence[SeriesPoint], plot: PlotSpec, confidence: float, path: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = list(dict.fromkeys(p.group for p in points))
    xs = sorted({p.x for p in points}, key=_sort_key)
    numeric = all(math.isfinite(_float(x)) for x in xs)
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    labels = dict(zip(plot.metrics, plot.labels or plot.metrics))
    for gi, g in enumerate(groups):
        for mi, m in enumerate(plot.metrics):
            pts = [p for p in points if p.group == g and p.metric == m and p.n > 0]
            if not pts:
                continue
            x = np.array([_float(p.x) if numeric else xs.index(p.x) for p in pts])
            mean = np.array([p.mean for p in pts])
            lo = np.array([p.mean - p.ci_low if math.isfinite(p.ci_low) else 0.0 for p in pts])
            hi = np.array([p.ci_high - p.mean if math.isfinite(p.ci_high) else 0.0
                           for p in pts])
            name = labels[m] if len(groups) == 1 else f"{labels[m]} ({g})"
            ax.errorbar(x, mean, yerr=[lo, hi], marker="o", ms=3, capsize=3, label=name,
                        color=f"C{(gi * len(plot.metrics) + mi) % 10}")
    if not numeric:
        ax.set_xticks(range(len(xs)), xs, rotation=30, ha="right")
    ax.set_xlabel(plot.xlabel or plot.x)
    ax.set_ylabel(plot.ylabel or (plot.metrics[0] if len(plot.metrics) == 1 else "value"))
    ax.set_title(plot.title or f"mean over seeds, {100 * confidence:g} % intervals")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.4g}"


def write_report(folder: str | Path, plots: Sequence[PlotSpec] = (),
                 totals: Sequence[TotalSpec] = ()) -> Path:
    """Write ``report/`` of a sweep folder; returns the path of ``report.md``.

    ``plots`` default to the sweep file's ``report`` section, or, when it has none, every
    numeric metric against the first swept parameter; ``totals`` to its ``totals``.
    """
    folder = Path(folder)
    sweep, rows = read_results(folder)
    plots = list(plots) or list(sweep.report) or _default_plots(sweep, rows)
    totals = list(totals) or list(sweep.totals)
    out = folder / "report"
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "pending")}
    lines = [f"# Sweep {sweep.name}", "", " ".join(sweep.description.split()), "",
             f"Runs: {len(rows)} ({status['ok']} ok, {status['failed']} failed, "
             f"{status['pending']} pending); seeds: {sweep.seed_values()}; swept: "
             f"{', '.join(f'`{k}`' for k in sweep.swept_keys()) or 'nothing'}.", "",
             f"Points are means over seeds with {100 * sweep.confidence:g} % confidence "
             "intervals from Student's t (n - 1 degrees of freedom); n counts the runs with a "
             "value.", ""]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["plot", "group", "metric", "x", "n", "missing", "mean", "std", "ci_low",
                "ci_high"])
    for i, plot in enumerate(plots):
        points = summarise(sweep, rows, plot)
        name = f"plot-{i + 1}-" + "".join(c if c.isalnum() else "_" for c in plot.x) + ".png"
        png = _plot(points, plot, sweep.confidence, out / name)
        lines += [f"## {plot.title or ', '.join(plot.metrics) + ' vs ' + plot.x}", "",
                  f"![{png}]({png})", "", "| group | metric | " + plot.x + " | n | mean | "
                  f"{100 * sweep.confidence:g} % interval |", "|---|---|---|---|---|---|"]
        for p in points:
            w.writerow([i + 1, p.group, p.metric, p.x, p.n, p.missing,
                        *map(_cell, (p.mean, p.std, p.ci_low, p.ci_high))])
            lines.append(f"| {p.group} | `{p.metric}` | {p.x} | {p.n} | {_fmt(p.mean)} | "
                         f"[{_fmt(p.ci_low)}, {_fmt(p.ci_high)}] |")
        lines.append("")
    if totals:
        lines += _totals_section(sweep, rows, totals, out)
    else:
        (out / "totals.csv").unlink(missing_ok=True)  # from an earlier report with totals
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        lines += ["## Failed runs", "", "| run | error |", "|---|---|"]
        lines += [f"| {r['run']} | {r['error'][:200]} |" for r in failed]
        lines += ["", "Tracebacks: `errors/`.", ""]
    write_text_atomic(out / "summary.csv", buf.getvalue())
    return write_text_atomic(out / "report.md", "\n".join(lines))


def _totals_section(sweep: SweepSpec, rows: Sequence[dict[str, str]],
                    totals: Sequence[TotalSpec], out: Path) -> list[str]:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["group", "label", "numerator", "denominator", "runs", "missing", "sum_numerator",
                "sum_denominator", "ratio", "ci_low", "ci_high"])
    lines = ["## Totals over seeds", "",
             "Each ratio is the sum of its numerator over the seeds divided by the sum of its "
             f"denominator; the {100 * sweep.confidence:g} % interval is Wilson's score interval "
             "(whole counts only), which takes the counted items as independent trials (a fruit "
             "seen in several frames is not, so it is too narrow for such counts).", "",
             f"| group | ratio | runs | sums | value | {100 * sweep.confidence:g} % interval |",
             "|---|---|---|---|---|---|"]
    for total in totals:
        for p in pool(sweep, rows, total):
            w.writerow([p.group, p.label, total.numerator, total.denominator, p.runs, p.missing,
                        *map(_cell, (p.numerator, p.denominator, p.ratio, p.ci_low, p.ci_high))])
            lines.append(f"| {p.group} | {p.label} | {p.runs} | {_fmt(p.numerator)} / "
                         f"{_fmt(p.denominator)} | {_fmt(p.ratio)} | "
                         f"[{_fmt(p.ci_low)}, {_fmt(p.ci_high)}] |")
    write_text_atomic(out / "totals.csv", buf.getvalue())
    return lines + [""]


def _default_plots(sweep: SweepSpec, rows: Sequence[dict[str, str]]) -> list[PlotSpec]:
    keys = sweep.swept_keys()
    x = keys[0] if keys else "seed"
    fixed = {*FIXED_COLUMNS, *keys}
    ok = [r for r in rows if r["status"] == "ok"]
    metrics = [k for k in (rows[0] if rows else {}) if k not in fixed
               and ok and all(math.isfinite(_float(r[k])) or r[k] == "" for r in ok)
               and any(r[k] not in ("", "true", "false") for r in ok)]
    if not metrics:
        raise ConfigError("no numeric metric to plot (is every run failed or pending?)")
    return [PlotSpec(x=x, metrics=[m]) for m in metrics]


def totals_from_args(texts: Sequence[str]) -> list[TotalSpec]:
    """The pooled ratios asked for on the command line (``--total NUMERATOR/DENOMINATOR``)."""
    out = []
    for text in texts:
        parts = text.split("/")
        if len(parts) != 2 or not all(p.strip() for p in parts):
            raise ConfigError(f"--total {text!r}: expected NUMERATOR/DENOMINATOR, two metric "
                              "names of results.csv")
        out.append(TotalSpec(numerator=parts[0].strip(), denominator=parts[1].strip()))
    return out


def plot_from_args(x: str | None, metrics: Sequence[str], sweep: SweepSpec) -> list[PlotSpec]:
    """The plot asked for on the command line (``--x``, ``--metric``), if any."""
    if not metrics:
        if x is not None:
            raise ConfigError("--x needs at least one --metric")
        return []
    keys = sweep.swept_keys()
    return [PlotSpec(x=x or (keys[0] if keys else "seed"), metrics=list(metrics))]

