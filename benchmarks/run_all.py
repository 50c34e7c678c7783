"""Run the benchmarks that have a peer (and the cheap others) and write one table of the results.

Run: ``python benchmarks/run_all.py [--quick] [--out DIR] [--only NAME ...] [--list]``.

Each benchmark runs as its own process (``python benchmarks/bench_<name>.py ... --out
DIR/<name>.json``; its output goes to ``DIR/<name>.log``), one after the other, so that no
two timings share the machine with each other. Each script's ``summary`` rows (one per
comparison, :func:`_report.summary_row`) are collected into ``DIR/summary.md`` (markdown, with
the machine, the date, the load average and each script's wall time and exit status) and
``DIR/summary.csv`` (the same rows). A script that fails or times out, or a part whose data is
absent, shows as a row saying so; the others still run.

``--quick`` picks small sizes, subsets and 1-2 timed repeats (after the warm-up every timing
has), for a run of about 5 minutes on an idle 2-core machine; without it the scripts run at
their documented settings (about 30 minutes). ``--only`` also accepts the expensive benchmarks
without a peer, which are not run by default (``--list`` shows all).

Every ``ours_s`` / ``peer_s`` is a median in seconds of the same unit of work (the ``input``
column names it); ``ratio`` is ours / peer, below 1 where ours is faster. Other processes on the
machine slow both sides; the load average is recorded with every row.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from _report import SUMMARY_FIELDS, machine_info, skipped_row, today

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


@dataclass(frozen=True)
class Bench:
    """One benchmark script and its arguments for the two modes."""

    name: str
    script: str
    peer: str                      # what it is compared with ("" = no peer)
    default: tuple[str, ...] = ()
    quick: tuple[str, ...] = ()
    in_default_set: bool = True    # False: only with --only (expensive, no peer)
    timeout_s: int = 3600


BENCHES = (
    Bench("odometry", "bench_odometry.py", "Open3D RGB-D odometry (legacy and tensor hybrid)",
          default=("--repeats", "3"),
          quick=("--repeats", "2", "--sets", "tum_fr1_desk_9f,icl_livingroom1_0-4", "--no-tracking",
                 "--no-threads")),
    Bench("fusion", "bench_fusion.py", "Open3D VoxelBlockGrid.integrate",
          default=("--repeats", "2", "--mock-frames", "150"),
          quick=("--repeats", "2", "--icl-frames", "15", "--no-icl-dvo", "--no-mock")),
    Bench("loop_closure", "bench_loop_closure.py",
          "Open3D tensor hybrid odometry in the same keyframe pipeline",
          default=(), quick=("--sets", "tum_fr1_desk_9f")),
    Bench("misregistered", "bench_misregistered.py", "Open3D tensor point-to-plane odometry",
          default=(), quick=("--sets", "tum_fr1_desk_9f", "--shifts", "0,5")),
    Bench("multires_fusion", "bench_multires_fusion.py", "Open3D VoxelBlockGrid.integrate, 5 mm",
          default=("--frames", "60", "--icl-frames", "30"),
          quick=("--frames", "12", "--icl-frames", "8")),
    Bench("dsift", "bench_dsift.py", "OpenCV SIFT descriptors on a dense keypoint grid",
          default=("--sizes", "640x480,720x480", "--repeats", "3"),
          quick=("--sizes", "320x240", "--repeats", "2")),
    Bench("quickshift", "bench_quickshift.py", "skimage.segmentation.quickshift",
          default=("--sizes", "720x480", "--repeats", "3"),
          quick=("--sizes", "320x240", "--repeats", "2")),
    Bench("trackers", "bench_trackers.py",
          "OpenCV's trackers (MIL; CSRT, KCF, MedianFlow, ... with contrib), CamShift tutorial",
          default=(),
          quick=("--sequences", "otb_Crossing", "--frames", "60", "--rendered", "")),
    Bench("pursuit_algorithms", "bench_pursuit_algorithms.py",
          "OpenCV CamShift tutorial loop; filterpy EKF update",
          default=("--seconds", "20", "--repeats", "3"),
          quick=("--seconds", "4", "--repeats", "2")),
    Bench("sweep", "bench_sweep.py", "1 worker against 2 (speed-up)",
          default=("--repeats", "1"),
          quick=("--seeds", "2", "--duration", "2", "--warm", "shared")),
    Bench("foundation", "bench_foundation.py", "",
          default=("--repeats", "30"), quick=("--repeats", "5")),
    Bench("fire", "bench_fire.py", "", default=("--repeats", "3"),
          quick=("--repeats", "1"), in_default_set=False),
    Bench("field", "bench_field.py", "", default=("--repeats", "15"),
          quick=("--repeats", "3"), in_default_set=False),
    Bench("mango", "bench_mango.py", "", default=("--repeats", "3"),
          quick=("--repeats", "1"), in_default_set=False),
    Bench("segmentation", "bench_segmentation.py", "", default=("--repeats", "3"),
          quick=("--train", "2", "--test", "2", "--repeats", "1"), in_default_set=False),
    Bench("counting", "bench_counting.py", "", default=("--repeats", "3"),
          quick=("--images", "1", "--repeats", "1"), in_default_set=False),
    Bench("pursuit", "bench_pursuit.py", "", default=("--repeats", "1"),
          quick=("--duration", "5"), in_default_set=False),
    Bench("env", "bench_env.py", "", default=("--steps", "600"),
          quick=("--steps", "60", "--scenes", "park", "--modes", "image,box"),
          in_default_set=False),
)
BY_NAME = {b.name: b for b in BENCHES}


def _fmt_s(v: float | None) -> str:
    if v is None:
        return ""
    if v >= 1:
        return f"{v:.2f} s"
    if v >= 1e-3:
        return f"{1e3 * v:.2f} ms"
    return f"{1e6 * v:.1f} us"


def _fmt_ratio(r: float | None) -> str:
    if r is None:
        return ""
    if r <= 1:
        return f"{r:.2f} (ours {1 / r:.2f}x faster)" if r > 0 else f"{r:.2f}"
    return f"{r:.2f} (ours {r:.2f}x slower)"


def _cell(v: object) -> str:
    return str(v).replace("|", "/").replace("\n", " ")


def markdown(rows: list[dict], runs: list[dict], info: dict, mode: str) -> str:
    """The table and its header."""
    lines = [f"# Benchmarks ({mode})", "",
             f"Machine: {info['cpu']}, {info['cpus']} CPUs, {info['arch']}, Python "
             f"{info['python']}; no GPU used. Date: {info['date']}. 1-min load average "
             f"{info['load_before']} before, {info['load_after']} after (other processes on "
             f"the machine slow both sides of every comparison).", "",
             "Times are medians after a warm-up run; ratio = ours / peer (below 1: ours is "
             "faster). Each row's input column names the unit of work.", "",
             "| component | ours | peer | ours (median) | peer (median) | ratio ours/peer | "
             "accuracy | input | resolution | machine | date |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        note = f" ({r['note']})" if r.get("note") else ""
        lines.append("| " + " | ".join(_cell(v) for v in (
            r["component"], r["ours"], r["peer"] or "-", _fmt_s(r["ours_s"]),
            _fmt_s(r["peer_s"]), _fmt_ratio(r["ratio"]), r["accuracy"] + note, r["input"],
            r["resolution"], r["machine"], r["date"])) + " |")
    lines += ["", "| benchmark | peer | exit | wall | arguments |", "|---|---|---|---|---|"]
    for run in runs:
        lines.append(f"| {run['name']} | {_cell(run['peer'] or '-')} | {run['status']} | "
                     f"{run['wall_s']:.0f} s | `{' '.join(run['args'])}` |")
    return "\n".join(lines) + "\n"


def to_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["benchmark", *SUMMARY_FIELDS], extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def run_one(bench: Bench, quick: bool, out: Path) -> tuple[dict, list[dict]]:
    """Run one script; its run record and summary rows."""
    json_path = out / f"{bench.name}.json"
    json_path.unlink(missing_ok=True)
    args = list(bench.quick if quick else bench.default)
    cmd = [sys.executable, str(HERE / bench.script), *args, "--out", str(json_path)]
    print(f"== {bench.name}: {' '.join(cmd[1:])}", flush=True)
    t0 = time.perf_counter()
    with open(out / f"{bench.name}.log", "w") as log:
        try:
            proc = subprocess.run(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
                                  timeout=bench.timeout_s, check=False)
            status = "ok" if proc.returncode == 0 else f"exit {proc.returncode}"
        except subprocess.TimeoutExpired:
            status = f"timed out after {bench.timeout_s} s"
    wall = time.perf_counter() - t0
    run = {"name": bench.name, "peer": bench.peer, "status": status, "wall_s": wall,
           "args": args}
    print(f"   {status} in {wall:.0f} s", flush=True)
    rows: list[dict] = []
    if status == "ok" and json_path.exists():
        rows = json.loads(json_path.read_text()).get("summary", [])
        for r in rows:
            r.setdefault("benchmark", bench.name)
    else:
        why = status if status != "ok" else "no results file written"
        rows = [{**skipped_row(bench.name, f"{why}; see {bench.name}.log"),
                 "benchmark": bench.name}]
    return run, rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="small sizes and repeats (about 5 minutes on an idle 2-core machine)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "benchmarks",
                    help="folder for the JSON, logs and the table (default runs/benchmarks)")
    ap.add_argument("--only", nargs="+", metavar="NAME",
                    help="run only these benchmarks (any of --list, also the expensive ones)")
    ap.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    ap.add_argument("--page", type=Path, help="also write the table as a results page (e.g. "
                    "docs/results/benchmarks.md), with the command and the commit")
    args = ap.parse_args()
    if args.list:
        for b in BENCHES:
            tag = "" if b.in_default_set else "  (only with --only)"
            print(f"{b.name:20s} {b.script:30s} peer: {b.peer or '-'}{tag}")
        return
    if args.only:
        unknown = [n for n in args.only if n not in BY_NAME]
        if unknown:
            ap.error(f"--only: unknown {', '.join(unknown)}; one of {', '.join(BY_NAME)}")
        chosen = [BY_NAME[n] for n in args.only]
    else:
        chosen = [b for b in BENCHES if b.in_default_set]
    args.out.mkdir(parents=True, exist_ok=True)
    info = machine_info()
    info["load_before"] = info.pop("load_avg_1min")
    info["date"] = today()
    runs, rows = [], []
    for bench in chosen:
        run, bench_rows = run_one(bench, args.quick, args.out)
        runs.append(run)
        rows += bench_rows
    info["load_after"] = round(os.getloadavg()[0], 2)
    mode = "quick" if args.quick else "default"
    from recordings.atomic import write_text_atomic

    md = markdown(rows, runs, info, mode)
    write_text_atomic(args.out / "summary.md", md)
    write_text_atomic(args.out / "summary.csv", to_csv(rows))
    write_text_atomic(args.out / "summary.json",
                      json.dumps({"mode": mode, "machine": info, "runs": runs, "rows": rows},
                                 indent=2) + "\n")
    print(md)
    print(f"written: {args.out / 'summary.md'}, {args.out / 'summary.csv'}")
    if args.page:
        from scenarios.runner import provenance

        command = "python benchmarks/run_all.py" + (" --quick" if args.quick else "") + (
            " --only " + " ".join(args.only) if args.only else "")
        head = (f"Generated by `{command}` at commit `{provenance()['commit']}`; do not edit by "
                "hand (run it again).\n\n")
        write_text_atomic(args.page, md.replace("\n\n", "\n\n" + head, 1))
        print(f"written: {args.page}")
    if any(r["status"] != "ok" for r in runs):
        sys.exit(1)


if __name__ == "__main__":
    main()
