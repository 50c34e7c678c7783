"""What a sweep's worker process runs: one scenario run, never raising.

Kept free of heavy imports at module level: a pool worker imports this module to run its
initialiser, and the thread limits it sets (BLAS, OpenMP, Mesa's llvmpipe rasteriser) only take
effect if numpy, OpenCV and the renderer are imported afterwards.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["RunResult", "RunTask", "execute", "thread_env", "worker_init"]

#: environment variables that cap a library's threads
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "LP_NUM_THREADS",
               "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS")


@dataclass(frozen=True)
class RunTask:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep's run order (the results table's row order).
    scenario : ScenarioSpec
    seed : int
    overrides : tuple of str
        ``key.path=value``, constant ones (the sweep's ``set``) first.
    params : dict
        The swept values of this run (``key.path`` -> value), the table's parameter columns.
    folder : str
        The run folder, relative to the sweep folder (POSIX separators).
    """

    index: int
    scenario: Any
    seed: int
    overrides: tuple[str, ...]
    params: dict[str, Any]
    folder: str


@dataclass
class RunResult:
    """What came back from a run.

    ``files`` (relative path -> bytes) is set when the run was made on another machine and its
    folder travels back to the driver; otherwise the worker wrote the folder in place.
    """

    index: int
    ok: bool
    error: str = ""
    traceback: str = ""
    wall_s: float = 0.0
    passed: bool | None = None
    files: dict[str, bytes] | None = field(default=None, repr=False)


def thread_env(threads: int) -> dict[str, str]:
    """The environment that limits every library to ``threads`` threads."""
    return {k: str(max(1, int(threads))) for k in THREAD_VARS}


#: how often a pool worker checks that the sweep that started it is still alive
PARENT_CHECK_S = 1.0


def _exit_with(parent_pid: int) -> None:
    """Watch ``parent_pid`` from a daemon thread; end this process when it is gone.

    A pool worker whose sweep was killed (``kill -9`` leaves no chance to shut the pool down)
    would otherwise finish the queued runs and then idle for ever.
    """
    import threading

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_CHECK_S)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def worker_init(threads: int, parent_pid: int | None = None) -> None:
    """Pool initialiser: cap the threads of BLAS, OpenMP and llvmpipe in this process.

    With ``parent_pid``, the worker also ends within :data:`PARENT_CHECK_S` of that process's
    death.
    """
    os.environ.update(thread_env(threads))
    if parent_pid is not None:
        _exit_with(parent_pid)


def _read_tree(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes()
            for p in sorted(root.rglob("*")) if p.is_file()}


def execute(task: RunTask, root: str | None) -> RunResult:
    """Run ``task``; write its folder under ``root``, or return its files when ``root`` is None.

    Any exception of the run is caught and returned as a failed result (its one-line message and
    traceback), so one failing run does not stop a sweep.
    """
    t0 = time.perf_counter()
    tmp = None
    try:
        from scenarios.runner import run_scenario

        if root is None:
            tmp = Path(tempfile.mkdtemp(prefix="testbed-run-"))
            out = tmp / "run"
        else:
            out = Path(root) / task.folder
        # force: the sweep owns its run folders (its own claim checked the sweep file), so a run
        # made by an earlier version of the scenario is replaced
        _, outcome = run_scenario(task.scenario, seed=task.seed, overrides=list(task.overrides),
                                  out_dir=out, force=True)
        files = _read_tree(out) if tmp is not None else None
        return RunResult(task.index, True, wall_s=time.perf_counter() - t0,
                         passed=outcome.passed, files=files)
    except Exception as exc:  # noqa: BLE001 - a run's failure is data for the sweep
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        return RunResult(task.index, False, error=msg, traceback=traceback.format_exc(),
                         wall_s=time.perf_counter() - t0)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
