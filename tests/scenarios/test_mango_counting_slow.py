"""Issue 7's counting figures on validation sets 0-2 (``python -m pytest -m slow``).

Every run is out of sample: mango-counting's tuning seeds are 1 (the calibration objective was
chosen on its validation sets), 2 and 3 (20 images per set were adopted after method B fell
short on them), so the bar is asserted on seeds 4, 5 and 6, which nobody had run when these
tests were written. Method B's bar (85-115 % of the true count, F1 >= 0.68) is asserted: met
on seeds 4 and 6, not on seed 5's set 1 (a strict xfail below). Methods A, C and D get
regression guards at the levels measured on seed 4, labelled as such:
method C's part of the bar is not met (see docs/results/counting.md), and the issue sets no
bar for A and D.
"""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario
from tests.scenarios.honest_seeds import bar_seed

pytestmark = pytest.mark.slow

SETS = ("0", "1", "2")

#: measured on seed 4, 20 images a set (this file's first run, 2026-12-18): fraction of the
#: true count predicted and count F1 per (method, set)
MEASURED_SEED_4 = {
    ("A", "0"): (1.077, 0.247), ("A", "1"): (0.847, 0.270), ("A", "2"): (1.177, 0.290),
    ("C", "0"): (0.356, 0.284), ("C", "1"): (0.407, 0.304), ("C", "2"): (0.417, 0.324),
    ("D", "0"): (0.390, 0.277), ("D", "1"): (0.407, 0.284), ("D", "2"): (0.344, 0.314),
}


@pytest.fixture(scope="module")
def orchard_4(tmp_path_factory):
    """All four methods on sets 0-2 of seed 4 (one run, shared by the tests below)."""
    folder, _ = run_scenario(resolve("mango-counting"), seed=bar_seed("mango-counting", 4),
                             overrides=['sets=["0","1","2"]'],
                             out_dir=tmp_path_factory.mktemp("mango") / "run")
    return folder, json.loads((folder / "metrics.json").read_text())


def test_method_b_counts_sets_0_to_2_within_the_bar(orchard_4):
    """Seed 4, 20 images a set: B within 85-115 % of the true count with F1 >= 0.68 on each of
    sets 0, 1 and 2 (measured 100.7 % / 0.743, 96.9 % / 0.755, 102.9 % / 0.793), every method
    reported on every set."""
    folder, metrics = orchard_4
    for s in SETS:
        bar = metrics["bar"][f"{s}.B"]
        assert bar["ok"], (s, bar)
        assert 0.85 <= bar["fruit_predicted"] <= 1.15 and bar["f1"] >= 0.68, (s, bar)
        for m in "ABCD":
            st = metrics["sets"][s][m]
            assert len(st["per_image"]) == 20 and st["f1"] == st["f1"], (s, m)
    assert "Table 5.4" in (folder / "report.md").read_text()


@pytest.mark.parametrize("method", ["A", "C", "D"])
def test_methods_a_c_d_hold_their_measured_levels(orchard_4, method):
    """Regression guard, not a bar: on seed 4, sets 0-2, the count F1 stays within 0.03 below
    and the fraction of fruit predicted within 0.10 of the levels measured (MEASURED_SEED_4).

    Measured (% predicted / F1, sets 0, 1, 2): A 107.7 / 0.247, 84.7 / 0.270, 117.7 / 0.290;
    C 35.6 / 0.284, 40.7 / 0.304, 41.7 / 0.324; D 39.0 / 0.277, 40.7 / 0.284, 34.4 / 0.314.
    The chapter's bar for C is 85-115 % with F1 >= 0.68 and is not met (on this orchard C
    under-counts by more than half; on seeds 1-3 its F1 was 0.39-0.68). The issue sets no bar
    for A and D (Table 5.4 ranks them; its figures are not in the dissertation's text).
    """
    _, metrics = orchard_4
    for s in SETS:
        st = metrics["sets"][s][method]
        predicted, f1 = MEASURED_SEED_4[(method, s)]
        assert st["f1"] >= f1 - 0.03, (method, s, st["f1"], f1)
        assert abs(st["fruit_predicted"] - predicted) <= 0.10, (method, s,
                                                                 st["fruit_predicted"], predicted)


@pytest.mark.parametrize("seed", [
    pytest.param(5, marks=pytest.mark.xfail(
        strict=True, reason="not met out of sample: on seed 5 method B counts 87.0, 83.9 and "
        "89.3 % of the fruit on sets 0, 1, 2 (F1 0.74-0.76): set 1 is below 85 %")),
    6])
def test_method_b_meets_the_bar_on_other_orchards(tmp_path, seed):
    """Seeds 5 and 6 (other simulated orchards, each calibrated on its own calibration set,
    out of sample), method B alone: within 85-115 % with F1 >= 0.68 on sets 0, 1 and 2.

    Measured: seed 6 86.0 / 0.78, 94.7 / 0.79, 88.0 / 0.77 (met); seed 5 87.0 / 0.74,
    83.9 / 0.76, 89.3 / 0.74 (set 1 under-counts: not met, a strict xfail, so the test fails
    when it starts to pass). Over the fresh seeds 4-6 B's bar holds on 8 of 9 sets.
    """
    folder, _ = run_scenario(resolve("mango-counting"), seed=bar_seed("mango-counting", seed),
                             overrides=['sets=["0","1","2"]', "methods=[B]"],
                             out_dir=tmp_path / "run")
    bar = json.loads((folder / "metrics.json").read_text())["bar"]
    assert set(bar) == {f"{s}.B" for s in SETS}, bar
    assert all(bar[f"{s}.B"]["ok"] for s in SETS), bar
