"""Worker pools for runners whose jobs share large read-only data.

A runner maps a module-level job function over its jobs and hands the data the jobs read as
``shared``; each job reads it back with :func:`shared`. :func:`fork_imap`: forked workers see
the data without pickling. Only for jobs whose libraries survive ``fork()``: Numba's OpenMP
threads (the quick-shift kernel, :mod:`algorithms.segmentation.quickshift`) do not once the
parent has used them, so jobs that segment use :func:`spawn_imap`, which sends the data once per
worker and caps every library's threads at ``cores / workers``. One worker (or one job) runs the
jobs in this process, in order, with the same results.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

__all__ = ["fork_imap", "shared", "spawn_imap"]

J = TypeVar("J")
R = TypeVar("R")

_SHARED: Any = None


def shared() -> Any:
    """The ``shared`` data of the map the running job belongs to (None outside a map)."""
    return _SHARED


def _set_shared(value: Any) -> None:
    global _SHARED
    _SHARED = value


def fork_imap(fn: Callable[[J], R], jobs: Iterable[J], workers: int, *,
              shared: Any = None) -> Iterator[R]:
    """``fn`` over ``jobs`` in job order, in ``workers`` forked processes when more than one."""
    import multiprocessing as mp

    jobs = list(jobs)
    _set_shared(shared)  # before the fork: the workers inherit it
    try:
        if workers > 1 and len(jobs) > 1 and "fork" in mp.get_all_start_methods():
            with mp.get_context("fork").Pool(min(workers, len(jobs))) as pool:
                yield from pool.imap(fn, jobs)
        else:
            yield from map(fn, jobs)
    finally:
        _set_shared(None)


def _spawn_init(threads: int, payload: bytes) -> None:
    # the thread limits first: they only hold for libraries imported after them
    from scenarios.sweeps.worker import thread_env

    os.environ.update(thread_env(threads))
    import pickle

    _set_shared(pickle.loads(payload))


def spawn_imap(fn: Callable[[J], R], jobs: Iterable[J], workers: int, *,
               shared: Any = None) -> Iterator[R]:
    """``fn`` over ``jobs`` in job order, in ``workers`` spawned processes when more than one.

    ``shared`` is pickled once per worker and set there before its first job; ``fn`` must be
    a module-level function.
    """
    import multiprocessing as mp
    import pickle

    jobs = list(jobs)
    if workers > 1 and len(jobs) > 1:
        n = min(workers, len(jobs))
        threads = max(1, (os.cpu_count() or 1) // n)
        with mp.get_context("spawn").Pool(n, initializer=_spawn_init, initargs=(
                threads, pickle.dumps(shared))) as pool:
            yield from pool.imap(fn, jobs)
        return
    _set_shared(shared)
    try:
        yield from map(fn, jobs)
    finally:
        _set_shared(None)
