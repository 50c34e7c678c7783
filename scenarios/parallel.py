"""Forked worker pools for runners whose jobs share large read-only data.

A runner puts the data its jobs read in a module global, then maps the jobs with
:func:`fork_imap`: forked workers see the global without pickling it. One worker, or a platform
without ``fork``, runs the jobs in this process, in order, with the same results.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

__all__ = ["fork_imap"]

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
