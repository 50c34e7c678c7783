"""Sweep scaling: the same rendered sweep with 1 and with 2 workers.

Run: ``python benchmarks/bench_sweep.py [--sweep render-scaling] [--workers 1 2]
[--backend local|ray] [--out FILE.json]``.

Each worker count runs the whole sweep from scratch into its own temporary folder (pool start,
imports and every run included) and is timed from start to finish; the results tables must be
byte-identical. Reports wall seconds per worker count and the speed-up over the first count
(issue 9's goal on this 2-core machine: >= 1.7x with 2 workers).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from _report import emit, machine  # noqa: E402  (benchmarks/ helper)

from scenarios.sweep import resolve_sweep, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sweep", default="render-scaling")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--backend", choices=["local", "ray"], default="local")
    ap.add_argument("--out", help="write the results JSON here")
    args = ap.parse_args()
    sweep = resolve_sweep(args.sweep)
    wall, tables = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.workers:
            t0 = time.perf_counter()
            s = run_sweep(sweep, Path(tmp) / f"w{n}", backend=args.backend, workers=n)
            wall[n] = time.perf_counter() - t0
            if not s.ok:
                raise SystemExit(f"{s.failed} runs failed with {n} workers")
            tables[n] = (Path(tmp) / f"w{n}" / "results.csv").read_bytes()
            print(f"{n} worker(s): {s.total} runs in {wall[n]:.1f} s", flush=True)
    base = args.workers[0]
    emit({"benchmark": "sweep scaling", "machine": machine(), "sweep": sweep.name,
          "backend": args.backend, "runs": s.total,
          "wall_s": {str(n): round(w, 2) for n, w in wall.items()},
          "speedup": {str(n): round(wall[base] / w, 3) for n, w in wall.items()},
          "results_identical": len(set(tables.values())) == 1}, args.out)


if __name__ == "__main__":
    main()
