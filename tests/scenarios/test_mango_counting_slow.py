"""Issue 7's counting bar for method B on validation sets 0-2 (``python -m pytest -m slow``).

Method C's part of the bar (F1 >= 0.68) is not met yet (see the README's mango section), so
only its presence in the tables is asserted here.
"""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario

pytestmark = pytest.mark.slow


def test_method_b_counts_sets_0_to_2_within_the_bar(tmp_path):
    """Seed 1, 20 images a set: B within 85-115 % of the true count with F1 >= 0.68 on each of
    sets 0, 1 and 2, every method reported on every set."""
    folder, _ = run_scenario(resolve("mango-counting"), overrides=['sets=["0","1","2"]'],
                             out_dir=tmp_path / "run")
    metrics = json.loads((folder / "metrics.json").read_text())
    for s in ("0", "1", "2"):
        bar = metrics["bar"][f"{s}.B"]
        assert bar["ok"], (s, bar)
        assert 0.85 <= bar["fruit_predicted"] <= 1.15 and bar["f1"] >= 0.68
        for m in "ABCD":
            st = metrics["sets"][s][m]
            assert st["per_image"] and st["f1"] == st["f1"], (s, m)
    assert "Table 5.4" in (folder / "report.md").read_text()


@pytest.mark.parametrize("seed", [2, 3])
def test_method_b_meets_the_bar_on_other_orchards(tmp_path, seed):
    """Seeds 2 and 3 (other simulated orchards, each calibrated on its own calibration set),
    method B alone: within 85-115 % with F1 >= 0.68 on sets 0, 1 and 2."""
    folder, _ = run_scenario(resolve("mango-counting"), seed=seed,
                             overrides=['sets=["0","1","2"]', "methods=[B]"],
                             out_dir=tmp_path / "run")
    bar = json.loads((folder / "metrics.json").read_text())["bar"]
    assert all(bar[f"{s}.B"]["ok"] for s in ("0", "1", "2")), bar
