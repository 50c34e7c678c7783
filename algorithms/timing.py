"""Association of time-stamped streams (streams meet by time stamp, never by index)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from algorithms.errors import ValidationError

__all__ = ["associate"]


def associate(
    t_a: ArrayLike,
    t_b: ArrayLike,
    max_diff_s: float,
    offset_s: float = 0.0,
    *,
    names: tuple[str, str] = ("a", "b"),
    allow_empty: bool = False,
) -> NDArray[np.int64]:
    """One-to-one association of two time-stamp sequences by nearest time.

    All candidate pairs with ``|t_a - (t_b + offset_s)| <= max_diff_s`` are taken greedily in
    order of increasing difference, each stamp used at most once: the rule of TUM's
    ``associate.py``. Candidates are found with ``np.searchsorted`` (O((N + M) log M) plus the
    candidates), not by comparing every pair.

    Parameters
    ----------
    t_a, t_b : (N,) and (M,) array_like, seconds
        Time stamps, each sorted ascending.
    max_diff_s : float
        Largest accepted ``|t_a - (t_b + offset_s)|``.
    offset_s : float
        Added to ``t_b`` before matching.
    names : tuple of str
        Stream names used in error messages.
    allow_empty : bool
        Return an empty result instead of raising when nothing associates.

    Returns
    -------
    (K, 2) int64 ndarray
        Index pairs ``(i_a, i_b)``, increasing in ``i_a``.

    Raises
    ------
    ValidationError
        On unsorted or non-finite stamps, or when no pair is within tolerance (unless
        ``allow_empty``).
    """
    a = np.asarray(t_a, dtype=np.float64).ravel()
    b = np.asarray(t_b, dtype=np.float64).ravel() + float(offset_s)
    for name, t in zip(names, (a, b)):
        if not np.all(np.isfinite(t)):
            raise ValidationError(f"associate: stream '{name}' has NaN or infinite time stamps")
        if t.size > 1 and np.any(np.diff(t) < 0):
            i = int(np.argmax(np.diff(t) < 0)) + 1
            raise ValidationError(f"associate: stream '{name}' time stamps go backwards at "
                                  f"index {i} ({t[i - 1]!r} then {t[i]!r})")
    if max_diff_s < 0 or not np.isfinite(max_diff_s):
        raise ValidationError(f"associate: max_diff_s must be a finite value >= 0, got "
                              f"{max_diff_s!r}")
    pairs = np.zeros((0, 2), dtype=np.int64)
    if a.size and b.size:
        lo = np.searchsorted(b, a - max_diff_s, side="left")
        hi = np.searchsorted(b, a + max_diff_s, side="right")
        counts = hi - lo
        ia = np.repeat(np.arange(a.size), counts)
        starts = np.repeat(lo - np.cumsum(counts) + counts, counts)
        ib = starts + np.arange(ia.size)
        diff = np.abs(a[ia] - b[ib])
        keep = diff <= max_diff_s
        ia, ib, diff = ia[keep], ib[keep], diff[keep]
        order = np.lexsort((ib, ia, diff))  # by difference, then index: deterministic ties
        used_a = np.zeros(a.size, dtype=bool)
        used_b = np.zeros(b.size, dtype=bool)
        chosen = []
        for k in order.tolist():
            i, j = ia[k], ib[k]
            if not used_a[i] and not used_b[j]:
                used_a[i] = used_b[j] = True
                chosen.append((i, j))
        if chosen:
            pairs = np.array(sorted(chosen), dtype=np.int64)
    if pairs.shape[0] == 0 and not allow_empty:
        def span(t: NDArray[np.float64]) -> str:
            return f"[{t[0]:.6f}, {t[-1]:.6f}] ({t.size} stamps)" if t.size else "(no stamps)"

        raise ValidationError(
            f"associate: no time stamp of stream '{names[0]}' {span(a)} lies within "
            f"{max_diff_s} s of one of stream '{names[1]}' {span(b - offset_s)} "
            f"with offset {offset_s} s")
    return pairs
