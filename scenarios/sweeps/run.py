"""Running a sweep on a local process pool or a Ray cluster, and its results table.

See :mod:`scenarios.sweeps.spec` for the sweep file. Every run is one ``testbed run`` of its
scenario, written atomically to ``SWEEP_DIR/runs/<scenario>/<case>/seed-<n>``; a complete run is
skipped when the sweep is started again (resume); a failing run is recorded (its error in the
results table, its traceback in ``errors/``) and the others go on.
"""

from __future__ import annotations

import csv
import enum
import io
import json
import logging
import math
import os
import shutil
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from algorithms.checks import coerce_enum
from algorithms.optional import require
from recordings.atomic import atomic_dir, write_bytes_atomic, write_text_atomic
from scenarios.config import ConfigError, to_dict
from scenarios.outputs import claim_output, write_marker
from scenarios.runner import flatten_metrics, provenance
from scenarios.sweeps.spec import SweepSpec, expand, is_complete
from scenarios.sweeps.worker import RunResult, RunTask, execute, thread_env, worker_init

__all__ = ["MAX_ATTEMPTS", "SweepBackend", "SweepProgress", "SweepSummary", "metric_column",
           "run_sweep"]

log = logging.getLogger(__name__)

#: how often a run whose worker process died is tried before it is recorded as failed
MAX_ATTEMPTS = 3

class SweepBackend(enum.StrEnum):
    """Where a sweep's runs execute (the same ``results.csv`` bytes either way)."""

    LOCAL = "local"  # a process pool on this machine
    RAY = "ray"      # Ray tasks: a local instance or a cluster (the ``cluster`` extra)


#: progress(done, failed, skipped, total, elapsed_s)
SweepProgress = Callable[[int, int, int, int, float], None]

# --------------------------------------------------------------------------------------------
# results table
# --------------------------------------------------------------------------------------------


def _read_metrics(root: Path, task: RunTask) -> dict[str, Any]:
    return flatten_metrics(json.loads((root / task.folder / "metrics.json").read_text(
        encoding="utf-8")))


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, (list, dict)):
        return json.dumps(v, sort_keys=True)
    return str(v)


@dataclass
class _Row:
    task: RunTask
    status: str = "pending"  # pending | ok | failed
    error: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)


#: the table's columns besides the swept parameters and the metrics
FIXED_COLUMNS = ("run", "scenario", "seed", "status", "error", "overrides")
#: the values of results.csv's ``status`` column
ROW_STATUSES = ("pending", "ok", "failed")


def metric_column(metric: str, param_keys: Sequence[str]) -> str:
    """A metric's column name: its dotted name, or ``metrics.<name>`` if a parameter has it."""
    return f"metrics.{metric}" if metric in param_keys or metric in FIXED_COLUMNS else metric


def _table(rows: Sequence[_Row], param_keys: Sequence[str]) -> str:
    metric_keys = sorted({k for r in rows for k in r.metrics})
    head = ["run", "scenario", "seed", *param_keys, "status", "error", "overrides",
            *(metric_column(k, param_keys) for k in metric_keys)]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for r in rows:
        t = r.task
        w.writerow([t.folder, t.scenario.name, t.seed,
                    *(_cell(t.params.get(k)) for k in param_keys), r.status, r.error,
                    "; ".join(t.overrides), *(_cell(r.metrics.get(k)) for k in metric_keys)])
    return buf.getvalue()


def _error_file(root: Path, task: RunTask) -> Path:
    return root / "errors" / (task.folder.removeprefix("runs/").replace("/", "__") + ".txt")


# --------------------------------------------------------------------------------------------
# running
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSummary:
    """How a sweep invocation ended."""

    out_dir: Path
    total: int
    done: int
    skipped: int
    failed: int
    elapsed_s: float

    @property
    def ok(self) -> bool:
        """Every run is complete and none failed."""
        return self.failed == 0 and self.done + self.skipped == self.total


def _clean_partials(root: Path) -> None:
    """Remove temporary run folders left by a sweep that was killed."""
    runs = root / "runs"
    if runs.is_dir():
        for p in runs.rglob(".*.part"):
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)


def _local_results(tasks: Sequence[RunTask], root: Path, workers: int
                   ) -> Iterable[tuple[RunTask, RunResult]]:
    """Run ``tasks`` on a spawn-started process pool; a dead worker's runs are retried."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    threads = max(1, (os.cpu_count() or 1) // workers)
    attempts: dict[int, int] = {}
    pending = list(tasks)
    while pending:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(pending)),
                                   mp_context=mp.get_context("spawn"),
                                   initializer=worker_init, initargs=(threads, os.getpid()))
        futures = {pool.submit(execute, t, str(root)): t for t in pending}
        pending = []
        try:
            for fut in as_completed(futures):
                t = futures[fut]
                try:
                    yield t, fut.result()
                except BrokenProcessPool:
                    attempts[t.index] = attempts.get(t.index, 0) + 1
                    if attempts[t.index] >= MAX_ATTEMPTS:
                        yield t, RunResult(t.index, False, error=(
                            f"WorkerDied: the worker process running it died {MAX_ATTEMPTS} "
                            "times (killed, or crashed outside Python)"))
                    else:
                        log.warning("worker process died; %s will be retried", t.folder)
                        pending.append(t)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        pending.sort(key=lambda t: t.index)


def _ray_results(tasks: Sequence[RunTask], workers: int, address: str | None
                 ) -> Iterable[tuple[RunTask, RunResult]]:
    """Run ``tasks`` as Ray tasks; each run's folder travels back to the driver.

    ``address`` None starts a local Ray instance with ``workers`` CPUs (or joins the cluster
    named by ``RAY_ADDRESS``); otherwise it joins that cluster, whose nodes must have the
    testbed installed (``pip install -e .[cluster]`` on each).
    """
    with require("ray", extra="cluster", purpose="the sweep backend 'ray'"):
        import ray
    started = not ray.is_initialized()
    if started:
        kwargs: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False,
                                      runtime_env={"env_vars": thread_env(1)})
        if address is None and "RAY_ADDRESS" not in os.environ:
            kwargs["num_cpus"] = workers
        ray.init(address=address, **kwargs)
    try:
        remote = ray.remote(num_cpus=1, max_retries=MAX_ATTEMPTS - 1)(execute)
        refs = {remote.remote(t, None): t for t in tasks}
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                t = refs.pop(ref)
                try:
                    yield t, ray.get(ref)
                except ray.exceptions.RayError as exc:
                    msg = " ".join(f"{type(exc).__name__}: {exc}".split())[:500]
                    yield t, RunResult(t.index, False, error=msg)
    finally:
        if started:
            ray.shutdown()


#: seconds to wait for a Ray cluster's address to answer before giving up
RAY_CONNECT_TIMEOUT_S = 5.0


def _check_ray_address(address: str) -> None:
    """Fail fast, with one line, on a Ray address nothing answers at (``ray.init`` waits long).

    ``HOST:PORT`` is the cluster's GCS address (``ray start --head`` prints it; port 6379 by
    default), what the ``cluster`` extra's plain ``ray`` joins; ``ray://HOST:PORT`` is Ray
    Client, which needs ``ray[client]``. ``auto`` and ``local`` pass through.
    """
    import importlib.util
    import socket

    if address in ("auto", "local"):
        return
    client = address.startswith("ray://")
    if client and importlib.util.find_spec("grpc") is None:
        raise ConfigError(f"--address {address}: Ray Client (ray://) needs `pip install "
                          "'ray[client]'`; or give the cluster's GCS address HOST:6379")
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(f"--address {address}: expected HOST:PORT (the cluster's GCS address, "
                          "e.g. 10.0.0.5:6379), ray://HOST:PORT, auto or local")
    try:
        socket.create_connection((host.strip("[]"), int(port)),
                                 timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        reason = (f"no answer within {RAY_CONNECT_TIMEOUT_S:g} s" if isinstance(exc, TimeoutError)
                  else exc.strerror or type(exc).__name__)
        raise ConfigError(f"--address {address}: no Ray cluster answers there "
                          f"({reason})") from None


def run_sweep(sweep: SweepSpec, out_dir: str | os.PathLike[str] | None = None, *,
              backend: SweepBackend | str = SweepBackend.LOCAL, workers: int | None = None,
              address: str | None = None,
              progress: SweepProgress | None = None, force: bool = False) -> SweepSummary:
    """Run every incomplete run of ``sweep`` and write ``results.csv``.

    The sweep folder must be absent, empty or a folder of the same sweep (its ``name``), which
    is resumed: complete runs are kept, the others run (:mod:`scenarios.outputs`). A folder of
    another sweep is refused unless ``force``, which removes it first; a folder holding other
    files is always refused. Checked before any run starts.

    Parameters
    ----------
    sweep : SweepSpec
    out_dir : path, optional
        Sweep folder; default ``runs/sweeps/<name>``.
    backend : SweepBackend
    workers : int, optional
        Processes (local) or CPUs of a local Ray instance; default: every core.
    address : str, optional
        Ray cluster address (``ray`` backend only).
    progress : callable, optional
        ``progress(done, failed, skipped, total, elapsed_s)`` after each run.
    force : bool
        Replace the folder of another sweep.
    """
    backend = coerce_enum("--backend", backend, SweepBackend, error=ConfigError)
    if address is not None and backend is not SweepBackend.RAY:
        raise ConfigError("--address: only for --backend ray")
    if address is not None:
        _check_ray_address(address)
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"--workers: expected a positive integer, got {workers}")
    root = Path(out_dir) if out_dir is not None else Path("runs") / "sweeps" / sweep.name
    tasks = expand(sweep)
    identity = {"sweep": sweep.name}
    with claim_output(root, "sweep", identity=identity, force=force) as claim:
        if claim.replace:  # the folder of another sweep (its marker checked), and --force
            shutil.rmtree(root)
        root.mkdir(parents=True, exist_ok=True)
        write_marker(root, "sweep", identity)
        return _run_tasks(sweep, tasks, root, backend, workers, address, progress)


def _run_tasks(sweep: SweepSpec, tasks: Sequence[RunTask], root: Path, backend: SweepBackend,
               workers: int, address: str | None, progress: SweepProgress | None
               ) -> SweepSummary:
    """Run the incomplete ``tasks`` into the claimed folder ``root``."""
    _clean_partials(root)
    write_text_atomic(root / "sweep.yaml", yaml.safe_dump(to_dict(sweep), sort_keys=False))
    rows = [_Row(t) for t in tasks]
    todo: list[RunTask] = []
    for t in tasks:
        if is_complete(root, t):
            rows[t.index].status = "ok"
            rows[t.index].metrics = _read_metrics(root, t)
        else:
            todo.append(t)
    keys = sweep.swept_keys()
    skipped = len(tasks) - len(todo)
    write_text_atomic(root / "results.csv", _table(rows, keys))
    t0 = time.perf_counter()
    done = failed = 0
    timings: dict[str, float] = {}
    report = progress or (lambda *a: None)
    report(done, failed, skipped, len(tasks), 0.0)
    results = (_local_results(todo, root, workers) if backend is SweepBackend.LOCAL
               else _ray_results(todo, workers, address))
    try:
        for task, res in results:
            row = rows[task.index]
            err = _error_file(root, task)
            if res.ok and res.files is not None:
                with atomic_dir(root / task.folder) as tmp:
                    for rel, data in res.files.items():
                        write_bytes_atomic(tmp / rel, data)
            if res.ok:
                row.status, row.error = "ok", ""
                row.metrics = _read_metrics(root, task)
                err.unlink(missing_ok=True)
                done += 1
            else:
                row.status, row.error, row.metrics = "failed", res.error, {}
                write_text_atomic(err, f"{task.folder}\n{res.error}\n\n{res.traceback}")
                failed += 1
            timings[task.folder] = round(res.wall_s, 3)
            write_text_atomic(root / "results.csv", _table(rows, keys))
            report(done, failed, skipped, len(tasks), time.perf_counter() - t0)
    finally:
        elapsed = time.perf_counter() - t0
        info = {**provenance(), "sweep": sweep.name, "source": sweep.source,
                "backend": backend.value,
                "workers": workers, "address": address, "runs": len(tasks), "done": done,
                "skipped": skipped, "failed": failed,
                "pending": len(tasks) - done - skipped - failed, "elapsed_s": round(elapsed, 3),
                "run_wall_s": timings}
        write_text_atomic(root / "sweep.json", json.dumps(info, indent=2) + "\n")
    return SweepSummary(root, len(tasks), done, skipped, failed, elapsed)
