"""Sweep scaling: the same rendered sweep with 1 and with 2 workers, caches warm on both sides.

Run: ``python benchmarks/bench_sweep.py [--sweep render-scaling] [--workers 1 2] [--seeds N]
[--duration S] [--repeats 1] [--warm each|shared] [--backend local|ray] [--out FILE.json]``.

Each pass runs the whole sweep from scratch into its own empty temporary folder (pool start,
imports and every run included) and is timed from start to finish. So that the first worker count
does not pay alone for cold caches (the page cache of the Python and native libraries, Numba's
on-disk cache, compiled shaders), every worker count first runs one untimed warm-up pass of its
own (``--warm each``, the default), then ``--repeats`` timed passes, the worker counts taking
turns (``_report.median_times``); the median is reported. ``--warm shared`` runs instead one
untimed pass of the sweep's first run alone, with one worker, before any timing (cheaper; the
caches it warms are the machine's, shared by every later process). The results tables of every
pass must be byte-identical. Reported: wall seconds per worker count and the speed-up over the
first count (issue 9's goal on this 2-core machine: >= 1.7x with 2 workers). ``--seeds`` and
``--duration`` shrink the sweep (its first N seeds, ``flight.duration_s``) for a quick check.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

from _report import add_repeats, emit, machine, machine_info, median_times, summary_row

from scenarios.sweeps import resolve_sweep, run_sweep
from scenarios.sweeps.spec import SeedRange


def _seeds(sweep) -> list[int]:
    return sweep.seeds.values() if isinstance(sweep.seeds, SeedRange) else list(sweep.seeds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sweep", default="render-scaling")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--seeds", type=int, help="run only the sweep's first N seeds")
    ap.add_argument("--duration", type=float, help="set flight.duration_s (pursuit sweeps)")
    add_repeats(ap, 1)
    ap.add_argument("--warm", choices=["each", "shared"], default="each",
                    help="one warm-up pass per worker count, or one shared warm-up run first")
    ap.add_argument("--backend", choices=["local", "ray"], default="local")
    ap.add_argument("--out", help="write the results JSON here")
    args = ap.parse_args()
    sweep = resolve_sweep(args.sweep)
    if args.seeds is not None:
        sweep = replace(sweep, seeds=_seeds(sweep)[:args.seeds])
    if args.duration is not None:
        sweep = replace(sweep, set={**sweep.set, "flight.duration_s": args.duration})
    runs = 0
    with tempfile.TemporaryDirectory() as tmp:
        passes = iter(range(10 ** 6))

        def fresh() -> Path:
            return Path(tmp) / f"pass{next(passes)}"

        if args.warm == "shared":
            first = replace(sweep, seeds=_seeds(sweep)[:1])
            run_sweep(first, Path(tmp) / "warm", backend=args.backend, workers=1)
        warmup = 1 if args.warm == "each" else 0

        def one_pass(folder: Path, n: int) -> int:
            s = run_sweep(sweep, folder, backend=args.backend, workers=n)
            if not s.ok:
                raise SystemExit(f"{s.failed} runs failed with {n} workers")
            return s.total

        timings = median_times({n: (lambda folder, n=n: one_pass(folder, n), fresh)
                                for n in args.workers}, args.repeats, warmup=warmup)
        for n, t in timings.items():
            runs = t.result
            print(f"{n} worker(s): {runs} runs, median {t.median_s:.1f} s of {t.repeats} "
                  f"timed pass(es), warm-up: {args.warm}", flush=True)
        tables = {(folder / "results.csv").read_bytes() for folder in Path(tmp).iterdir()
                  if folder.name != "warm"}
    base = args.workers[0]
    res: dict = {"benchmark": "sweep scaling", "machine": machine(),
                 "machine_info": machine_info(), "sweep": sweep.name, "backend": args.backend,
                 "runs": runs, "seeds": _seeds(sweep), "set": sweep.set,
                 "repeats": args.repeats, "warm": args.warm,
                 "wall_s": {str(n): round(t.median_s, 2) for n, t in timings.items()},
                 "wall_s_all": {str(n): [round(x, 2) for x in t.times_s]
                                for n, t in timings.items()},
                 "speedup": {str(n): round(timings[base].median_s / t.median_s, 3)
                             for n, t in timings.items()},
                 "results_identical": len(tables) == 1, "summary": []}
    warm_text = ("one untimed pass per worker count" if args.warm == "each"
                 else "one shared untimed run")
    for n, t in timings.items():
        if n == base:
            continue
        res["summary"].append(summary_row(
            f"sweep, {n} workers vs {base}", ours=f"{n} workers", peer=f"{base} worker(s)",
            ours_s=t.median_s, peer_s=timings[base].median_s,
            accuracy=f"results identical: {len(tables) == 1}",
            input=f"{sweep.name}: {runs} runs (s per sweep)", resolution="640x480 render",
            note=f"warm caches ({warm_text} first); speed-up "
                 f"{timings[base].median_s / t.median_s:.2f}x"))
    emit(res, args.out)


if __name__ == "__main__":
    main()
