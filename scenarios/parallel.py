"""Worker pools for runners whose jobs share large read-only data.

:func:`fork_imap`: the runner puts the data in a module global, and forked workers see it
without pickling. Only for jobs whose libraries survive ``fork()``: Numba's OpenMP threads
(the quick-shift kernel, :mod:`algorithms.segmentation.quickshift`) do not once the parent has
used them, so jobs that segment use :func:`spawn_imap`, which sends the data once per worker and
caps every library's threads at ``cores / workers``. One worker (or one job) runs the jobs in
this process, in order, with the same results.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

__all__ = ["fork_imap", "spawn_imap"]

J = TypeVar("J")
R = TypeVar("R")


def fork_imap(fn: Callable[[J], R], jobs: Iterable[J], workers: int) -> Iterator[R]:
    """``fn`` over ``jobs`` in job order, in ``workers`` forked processes when more than one."""
    import multiprocessing as mp

    jobs = list(jobs)
    if workers > 1 and len(jobs) > 1 and "fork" in mp.get_all_start_methods():
        with mp.get_context("fork").Pool(min(workers, len(jobs))) as pool:
            yield from pool.imap(fn, jobs)
    else:
        yield from map(fn, jobs)


def _spawn_init(threads: int, payload: bytes, setter: str) -> None:
    # the thread limits first: they only hold for libraries imported after them
    from scenarios.sweeps.worker import thread_env

    os.environ.update(thread_env(threads))
    import importlib
    import pickle

    module, _, attr = setter.partition(":")
    getattr(importlib.import_module(module), attr)(pickle.loads(payload))


def spawn_imap(fn: Callable[[J], R], jobs: Iterable[J], workers: int, *, shared: Any,
               setter: str) -> Iterator[R]:
    """``fn`` over ``jobs`` in job order, in ``workers`` spawned processes when more than one.

    ``setter`` (``"module:function"``) is called with ``shared`` in each worker before its
    first job (and here, when the jobs run in this process); ``fn`` must be a module-level
    function.
    """
    import importlib
    import multiprocessing as mp
    import pickle

    jobs = list(jobs)
    module, _, attr = setter.partition(":")
    if workers > 1 and len(jobs) > 1:
        n = min(workers, len(jobs))
        threads = max(1, (os.cpu_count() or 1) // n)
        with mp.get_context("spawn").Pool(n, initializer=_spawn_init, initargs=(
                threads, pickle.dumps(shared), setter)) as pool:
            yield from pool.imap(fn, jobs)
    else:
        getattr(importlib.import_module(module), attr)(shared)
        yield from map(fn, jobs)
