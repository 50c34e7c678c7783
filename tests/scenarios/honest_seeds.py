"""Seeds for slow tests: never one used to tune, calibrate or choose anything.

Each scenario file lists its ``tuning_seeds`` (with the evidence in a comment beside them). A
slow test that asserts a dissertation bar, or guards a measured level, takes its seed from
:func:`bar_seed`, which refuses a tuning seed; ``tests/scenarios/test_honest_seeds.py`` checks
that every run of the slow tests does.
"""

from __future__ import annotations

import functools

from scenarios.registry import library, resolve

__all__ = ["bar_seed"]


def bar_seed(name: str, seed: int, span: int = 1) -> int:
    """``seed`` for a bar test of scenario ``name``, refused when tuning used it.

    Parameters
    ----------
    name : str
        Library scenario, as given to ``resolve``.
    seed : int
        The run's seed.
    span : int
        How many consecutive seeds the run uses from ``seed`` (``pursuit-experiment-1`` flies
        world seeds ``seed .. seed + seeds - 1``); every one of them must be out of sample.

    Returns
    -------
    int
        ``seed``, unchanged.

    Raises
    ------
    AssertionError
        When ``seed .. seed + span - 1`` holds one of the scenario's ``tuning_seeds``.
    """
    if span < 1:
        raise ValueError(f"span: expected at least 1, got {span}")
    tuning = _tuning_seeds(name)
    used = sorted(set(range(seed, seed + span)) & set(tuning))
    assert not used, (f"{name}: seed {seed} (span {span}) uses tuning seed(s) {used}; a bar "
                      f"test must run out of sample (tuning_seeds {list(tuning)})")
    return seed


def _tuning_seeds(name: str) -> tuple[int, ...]:
    spec = _library().get(name)
    return (spec if spec is not None else resolve(name)).tuning_seeds


@functools.cache
def _library() -> dict:
    return library()
