"""Issue 4's bars, on full-size runs (``python -m pytest -m slow``)."""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["pursuit-occlusion", "pursuit-leave-fov"])
def test_experiment_iv_tracker_bars(name, tmp_path):
    """>= 95 % of target-present frames correct, <= 5 % false boxes (seed 3: not the seed the
    tracker was tuned on)."""
    folder, _ = run_scenario(resolve(name), seed=3, overrides=["record=false"],
                             out_dir=tmp_path / name)
    e = json.loads((folder / "metrics.json").read_text())["tracker"]["experiment_iv"]
    assert e["present_frames"] > 300 and e["absent_frames"] > 50
    assert e["correct_fraction"] >= 0.95
    assert e["false_box_fraction"] <= 0.05


def test_experiment_i_joint_filter_wins_up_to_30_percent(tmp_path):
    folder, outcome = run_scenario(resolve("pursuit-experiment-1"), seed=1,
                                   out_dir=tmp_path / "e1")
    m = json.loads((folder / "metrics.json").read_text())
    assert m["joint_best_up_to_30_percent"], m["rmse_by_noise"]
    assert m["paired_test_at_15_percent"]["no_filter"]["p_value"] < 0.05
