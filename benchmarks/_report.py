"""Shared parts of the benchmark scripts: the timing loop, the machine, the summary rows, output.

Every timing goes through :func:`median_time`: ``warmup`` untimed calls first (imports, JIT
compilation, caches, allocator), then the median of ``repeats`` timed calls. A benchmark that
has a peer (the field's usual tool: OpenCV, Open3D, scikit-image, ...) times it on the same
input in the same run with :func:`median_times`, which interleaves the timed calls of ours and
the peer's so that load from other processes falls on both alike, and adds one
:func:`summary_row` per comparison to its results under ``"summary"``;
``benchmarks/run_all.py`` collects those rows into one table.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scenarios.runner import cpu_model

#: the real recordings beside the repository (``../shared/data``; read-only)
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

#: The ``summary`` row fields, in table order (run_all.py writes them as columns).
SUMMARY_FIELDS = ("component", "ours", "peer", "ours_s", "peer_s", "ratio", "accuracy", "input",
                  "resolution", "machine", "date", "note")


@dataclass(frozen=True)
class Timing:
    """The outcome of :func:`median_time` (seconds)."""

    median_s: float
    min_s: float
    max_s: float
    repeats: int
    warmup: int
    times_s: tuple[float, ...] = field(repr=False)
    result: Any = field(default=None, repr=False, compare=False)

    @classmethod
    def of(cls, times: list[float], warmup: int, result: Any = None) -> Timing:
        """A Timing of runs timed elsewhere (loops whose runs differ, e.g. one image each)."""
        if not times:
            raise ValueError("no timed runs")
        return cls(statistics.median(times), min(times), max(times), len(times), warmup,
                   tuple(times), result)

    def as_dict(self, unit: str = "s", digits: int = 4) -> dict:
        """``{"median_<unit>", "min_<unit>", "max_<unit>", "repeats", "warmup"}``.

        ``unit`` is ``"s"``, ``"ms"`` or ``"us"``.
        """
        scale = {"s": 1.0, "ms": 1e3, "us": 1e6}[unit]
        return {f"median_{unit}": round(self.median_s * scale, digits),
                f"min_{unit}": round(self.min_s * scale, digits),
                f"max_{unit}": round(self.max_s * scale, digits),
                "repeats": self.repeats, "warmup": self.warmup}


def median_time(fn: Callable[..., Any], repeats: int = 3, warmup: int = 1,
                setup: Callable[[], Any] | None = None) -> Timing:
    """Median wall time of ``fn()`` over ``repeats`` calls after ``warmup`` untimed calls.

    Parameters
    ----------
    fn : callable
        Called with no argument, or with ``setup()``'s return value when ``setup`` is given.
    repeats : int
        Timed calls (at least 1).
    warmup : int
        Untimed calls before them (0 for a cold timing; say so where it is used).
    setup : callable, optional
        Called before every call of ``fn``, untimed (fresh state, e.g. an empty output folder).

    Returns
    -------
    Timing
        ``result`` is the last call's return value.
    """
    return median_times({"fn": fn if setup is None else (fn, setup)}, repeats, warmup)["fn"]


def median_times(fns: Mapping[str, Callable[..., Any] | tuple[Callable[..., Any],
                                                             Callable[[], Any]]],
                 repeats: int = 3, warmup: int = 1) -> dict[str, Timing]:
    """:func:`median_time` of several functions (ours and its peers), interleaved.

    Each function is warmed up first, then the timed calls go round robin (call 1 of each,
    call 2 of each, ...), so that a change in the machine's load during the measurement
    slows every side alike instead of the one that happened to run then. A value may be
    ``(fn, setup)`` as :func:`median_time`'s arguments.

    Returns
    -------
    dict
        A :class:`Timing` per name, in the order given.
    """
    if repeats < 1 or warmup < 0:
        raise ValueError(f"repeats >= 1 and warmup >= 0 expected, got {repeats}, {warmup}")
    calls = {k: (v if isinstance(v, tuple) else (v, None)) for k, v in fns.items()}
    results: dict[str, Any] = {}
    times: dict[str, list[float]] = {k: [] for k in calls}

    def once(name: str) -> float:
        fn, setup = calls[name]
        arg = setup() if setup is not None else None
        t0 = time.perf_counter()
        results[name] = fn(arg) if setup is not None else fn()
        return time.perf_counter() - t0

    for name in calls:
        for _ in range(warmup):
            once(name)
    for _ in range(repeats):
        for name in calls:
            times[name].append(once(name))
    return {k: Timing.of(times[k], warmup, results[k]) for k in calls}


def add_repeats(ap: Any, default: int) -> None:
    """Add the common ``--repeats`` option to an ``argparse`` parser."""
    ap.add_argument("--repeats", type=int, default=default,
                    help=f"timed runs per measurement, after one warm-up run; the median is "
                         f"reported (default {default})")


def machine() -> str:
    """A short description of this machine."""
    return f"{platform.node()} {platform.machine()}"


def machine_info() -> dict:
    """What the timings depend on: CPU, cores, load, library-independent facts."""
    return {"node": platform.node(), "arch": platform.machine(), "cpu": cpu_model(),
            "cpus": os.cpu_count(), "python": platform.python_version(),
            "load_avg_1min": round(os.getloadavg()[0], 2)}


def short_machine() -> str:
    """``x86_64, 2 CPUs, load 1.2``: the table's machine column."""
    return (f"{platform.machine()}, {os.cpu_count()} CPUs, "
            f"load {os.getloadavg()[0]:.1f}")


def today() -> str:
    """ISO date and time (minutes) of now, local time."""
    return datetime.datetime.now().isoformat(timespec="minutes")


def summary_row(component: str, *, ours: str, peer: str | None, ours_s: float | None,
                peer_s: float | None, accuracy: str = "", input: str = "",
                resolution: str = "", note: str = "") -> dict:
    """One comparison for ``run_all.py``'s table.

    ``ours_s`` and ``peer_s`` are medians in seconds of the same unit of work (a frame, a pair,
    a pass); ``ratio`` is ``ours_s / peer_s`` (below 1: ours is faster). ``peer`` None: no peer,
    the row reports our time alone.
    """
    ratio = (round(ours_s / peer_s, 3) if ours_s is not None and peer_s else None)
    return {"component": component, "ours": ours, "peer": peer or "",
            "ours_s": None if ours_s is None else round(ours_s, 5),
            "peer_s": None if peer_s is None else round(peer_s, 5), "ratio": ratio,
            "accuracy": accuracy, "input": input, "resolution": resolution,
            "machine": short_machine(), "date": today(), "note": note}


def skipped_row(component: str, reason: str) -> dict:
    """A summary row for a part that did not run (missing data, missing package)."""
    row = summary_row(component, ours="", peer=None, ours_s=None, peer_s=None,
                      note=f"skipped: {reason}")
    return row


def emit(results: dict, out: str | None) -> None:
    """Print ``results`` as JSON and write them atomically to ``out`` when given."""
    text = json.dumps(results, indent=2)
    print(text)
    if out:
        from recordings.atomic import write_text_atomic

        write_text_atomic(out, text + "\n")
