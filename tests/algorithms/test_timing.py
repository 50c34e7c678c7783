import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.timing import associate


def test_associate_nearest_within_tolerance():
    rgb = np.array([0.00, 0.033, 0.066, 0.100])
    depth = np.array([0.010, 0.045, 0.300])
    pairs = associate(rgb, depth, 0.02)
    np.testing.assert_array_equal(pairs, [[0, 0], [1, 1]])


def test_associate_resolves_conflicts_by_closest():
    pairs = associate([0.0, 0.009], [0.008], 0.02)
    np.testing.assert_array_equal(pairs, [[1, 0]])


def test_associate_offset():
    pairs = associate([1.0, 2.0], [0.5, 1.5], 0.01, offset_s=0.5)
    np.testing.assert_array_equal(pairs, [[0, 0], [1, 1]])


def test_associate_matches_greedy_reference():
    rng = np.random.default_rng(11)
    a = np.sort(rng.uniform(0, 10, 300))
    b = np.sort(a[rng.permutation(300)[:200]] + rng.normal(0, 0.004, 200))
    ref = []  # TUM associate.py: all candidates sorted by |diff|, taken greedily
    cands = sorted((abs(x - y), i, j) for i, x in enumerate(a) for j, y in enumerate(b)
                   if abs(x - y) < 0.01)
    used_a, used_b = set(), set()
    for _, i, j in cands:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            ref.append((i, j))
    got = set(map(tuple, associate(a, b, 0.01).tolist()))
    assert got == set(ref)


def test_associate_errors_name_streams_and_tolerance():
    with pytest.raises(ValidationError, match=r"stream 'rgb'.*within 0.02 s.*'depth'.*offset 0"):
        associate([0.0, 1.0], [5.0], 0.02, names=("rgb", "depth"))
    with pytest.raises(ValidationError, match="'depth' time stamps go backwards at index 1"):
        associate([0.0], [1.0, 0.5], 0.1, names=("rgb", "depth"))
    assert associate([0.0], [5.0], 0.1, allow_empty=True).shape == (0, 2)
