"""Tabulate a closed-loop sweep: per pursuer, mode, scene and walk, the issue's bar figures.

Run: ``python benchmarks/eval_closed_loop.py SWEEP_DIR [--out FILE.md]`` on the folder of
``testbed sweep pursuit-closed-loop-learned`` (or ``pursuit-closed-loop``, or any sweep of the
closed-loop scenarios). For each case (``flight.pursuer`` x ``mode`` where the sweep varies them)
it prints a Markdown table over scenes and path kinds: the mean and lowest fraction of frames
with the person in view, flights with at least 95 % in view, crashes, the tracked fraction
(IoU >= 0.5), the RMS distance error and the scripted truth follower's in-view fraction in the
same worlds; then one line per case over every flight (the goal: >= 95 % in view on every
flight, no crash).
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
from collections import defaultdict
from pathlib import Path

GOAL = 0.95
SCENES = {"pursuit-closed-loop-park": "park", "pursuit-closed-loop-room": "room",
          "pursuit-closed-loop-corridor": "corridor"}


def _num(row: dict, key: str) -> float | None:
    v = row.get(key, "")
    try:
        x = float(v)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def _fmt(xs: list[float], pct: bool = True) -> str:
    if not xs:
        return "-"
    return f"{100 * statistics.fmean(xs):.1f} %" if pct else f"{statistics.fmean(xs):.2f}"


def _summary(rows: list[dict]) -> dict:
    view = [v for r in rows if (v := _num(r, "closed_loop.in_view_fraction")) is not None]
    tracked = [v for r in rows if (v := _num(r, "closed_loop.tracked_fraction")) is not None]
    dist = [v for r in rows if (v := _num(r, "closed_loop.distance_error_rms_m")) is not None]
    ref = [v for r in rows
           if (v := _num(r, "closed_loop.reference_scripted.in_view_fraction")) is not None]
    crashes = sum(r.get("closed_loop.crashed") in ("True", "true", "1") for r in rows)
    return {"n": len(rows), "view": view, "met": sum(v >= GOAL for v in view),
            "crashes": crashes, "tracked": tracked, "dist": dist, "ref": ref}


def tabulate(folder: Path) -> str:
    """The Markdown tables of the sweep in ``folder``."""
    with open(folder / "results.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("status") == "ok"]
    if not rows:
        raise SystemExit(f"{folder}/results.csv: no finished runs")
    case_keys = [k for k in ("flight.pursuer", "mode") if k in rows[0]]
    cases: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        cases[tuple(r[k] for k in case_keys)].append(r)
    out = [f"Sweep `{folder}`: {len(rows)} finished flights.", ""]
    totals = []
    for case, rs in sorted(cases.items()):
        name = ", ".join(f"{k} {v}" for k, v in zip(case_keys, case)) or "all flights"
        out += [f"### {name}", "",
                "| scene | walk | in view mean (min) | flights >= 95 % | crashes | tracked | "
                "distance error RMS [m] | scripted truth follower in view |",
                "|---|---|---|---|---|---|---|---|"]
        groups: dict[tuple, list[dict]] = defaultdict(list)
        for r in rs:
            groups[(SCENES.get(r["scenario"], r["scenario"]),
                    r.get("flight.world.path.kind", "-"))].append(r)
        for (scene, kind), g in sorted(groups.items(), key=lambda kv: (
                list(SCENES.values()).index(kv[0][0]) if kv[0][0] in SCENES.values() else 9,
                kv[0][1])):
            s = _summary(g)
            low = f"{100 * min(s['view']):.1f} %" if s["view"] else "-"
            out.append(f"| {scene} | {kind} | {_fmt(s['view'])} ({low}) | {s['met']}/{s['n']} | "
                       f"{s['crashes']} | {_fmt(s['tracked'])} | {_fmt(s['dist'], False)} | "
                       f"{_fmt(s['ref'])} |")
        s = _summary(rs)
        totals.append(f"- {name}: in view {_fmt(s['view'])} on average, {s['met']}/{s['n']} "
                      f"flights >= 95 %, {s['crashes']} crashes, tracked {_fmt(s['tracked'])}, "
                      f"distance error RMS {_fmt(s['dist'], False)} m")
        out.append("")
    return "\n".join(out + ["### All flights", "", *totals, ""])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("sweep", type=Path, help="a closed-loop sweep's folder")
    ap.add_argument("--out", type=Path, help="also write the tables to this Markdown file")
    args = ap.parse_args()
    text = tabulate(args.sweep)
    print(text)
    if args.out:
        from recordings.atomic import write_text_atomic

        write_text_atomic(args.out, text)


if __name__ == "__main__":
    main()
