"""Issue 6's Table 4.1 on a simulated field of mature rows (``python -m pytest -m slow``)."""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario
from tests.scenarios.honest_seeds import bar_seed

pytestmark = pytest.mark.slow

#: Table 4.1's fruit row only, at its N = 2 (field-mature-rows also computes Fig. 4.6's other
#: N and the crown target, which Table 4.1 does not use). Measured on seed 9: hits 24 / 24,
#: pixel accuracy 99.886 %, false alarms 0.0996 %; the full scenario's four N on the same field
#: give 24 / 24, 99.890 % and 0.0958 % at N = 2 (the visual dictionary is drawn in another fit).
TABLE_4_1_RUN = ["targets=[fruit]", "neighbours=[2]", "table_neighbours=2"]


def test_table_4_1_on_a_fresh_field(tmp_path):
    """Seed 9, out of sample (field-mature-rows' tuning seeds are 1-8: Table 4.1's N was
    compared on 1-4 and checked on 5-8, CRF and unary variants tried on 1, 2, 5 and 6).

    Bars of Table 4.1, asserted: pixel accuracy >= 97.66 % and false alarms <= 0.645 % for the
    proposed method (N = 2 with CRF), each better than the sparse keypoints'.

    Regression guard, not a bar: detection. Measured 24 of 24 fruits hit on seed 9 (the
    sparse keypoints also 24 of 24); the chapter's bar is 96.67 %, met on this field but not on
    seeds 1-8 (pooled 178 of 191 = 93.2 %, 12 of the 13 misses fruit cut by the frame's edge;
    issue 6), so this asserts at most one miss, not that the bar is met.
    """
    folder, _ = run_scenario(resolve("field-mature-rows"),
                             seed=bar_seed("field-mature-rows", 9), overrides=TABLE_4_1_RUN,
                             out_dir=tmp_path / "run")
    fruit = json.loads((folder / "metrics.json").read_text())["targets"]["fruit"]
    assert fruit["table_neighbours"] == 2
    table = fruit["table_4_1"]
    proposed, sparse = table["proposed"], table["sparse_keypoints"]
    assert proposed["frames"] == 20, proposed
    # the bars (met)
    assert proposed["pixel_accuracy"] >= 0.97657, proposed
    assert proposed["false_alarm_rate"] <= 0.00645, proposed
    assert proposed["pixel_accuracy"] > sparse["pixel_accuracy"], (proposed, sparse)
    assert proposed["false_alarm_rate"] < sparse["false_alarm_rate"], (proposed, sparse)
    # the regression guard (detection)
    assert proposed["fruits"] == 24, proposed
    assert proposed["hits"] >= proposed["fruits"] - 1, proposed["missed"]
    assert len(proposed["missed"]) == proposed["fruits"] - proposed["hits"]
