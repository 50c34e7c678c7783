"""Issue 4's bars, on full-size runs (``python -m pytest -m slow``)."""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import resolve_config, run_scenario
from tests.scenarios.honest_seeds import bar_seed

pytestmark = pytest.mark.slow


#: Experiment IV on seed 4 (this file's first run, 2026-12-18): frames where the target is
#: present / correct there, absent / with a false box there
MEASURED_SEED_4 = {
    "pursuit-occlusion": {"present": 748, "correct": 585, "absent": 10, "false": 1},
    "pursuit-leave-fov": {"present": 611, "correct": 442, "absent": 188, "false": 91},
}


@pytest.fixture(scope="module", params=sorted(MEASURED_SEED_4))
def experiment_iv(request, tmp_path_factory):
    """One full flight of the scenario on seed 4, out of sample (its tuning seeds are 1, the
    tracker's, and 3, this bar's seed while the tracker was still being changed)."""
    name = request.param
    folder, _ = run_scenario(resolve(name), seed=bar_seed(name, 4), overrides=["record=false"],
                             out_dir=tmp_path_factory.mktemp("exp4") / name)
    return name, json.loads((folder / "metrics.json").read_text())["tracker"]["experiment_iv"]


@pytest.mark.xfail(strict=True, reason="not met out of sample: on seed 4 occlusion 78.2 % "
                   "correct (bar 95 %) and 1 false box in only 10 target-absent frames; "
                   "leave-view 72.3 % correct and 48.4 % false boxes (bar 5 %). Met on seeds 1 "
                   "and 3 (tuning seeds).")
def test_experiment_iv_tracker_bars(experiment_iv):
    """The bar, on seed 4: >= 95 % of target-present frames correct (IoU >= 0.5), <= 5 % false
    boxes on target-absent frames, with enough frames of each kind to judge (> 300, > 50).
    Not met (strict xfail: the test fails when it starts to pass, so the marker is removed)."""
    _, e = experiment_iv
    assert e["present_frames"] > 300 and e["absent_frames"] > 50, e
    assert e["correct_fraction"] >= 0.95, e
    assert e["false_box_fraction"] <= 0.05, e


def test_experiment_iv_tracker_holds_its_measured_level(experiment_iv):
    """Regression guard, not a bar: on seed 4 the frame counts are as measured and the tracker
    gets at most 3 % of the target-present frames fewer right, and at most 5 % of the
    target-absent frames (at least one) more wrong, than measured (MEASURED_SEED_4): occlusion
    78.2 % correct of 748, 1 false box of 10; leave-view 72.3 % of 611, 48.4 % of 188. The
    chapter's bar (>= 95 % and <= 5 %; dissertation 95.6 % and 4.4 %) is not met on seed 4."""
    name, e = experiment_iv
    want = MEASURED_SEED_4[name]
    assert (e["present_frames"], e["absent_frames"]) == (want["present"], want["absent"]), e
    correct = round(e["correct_fraction"] * e["present_frames"])
    false = round(e["false_box_fraction"] * e["absent_frames"])
    assert correct >= want["correct"] - 0.03 * want["present"], (name, correct, want)
    assert false <= want["false"] + max(1, 0.05 * want["absent"]), (name, false, want)


def test_experiment_i_joint_filter_wins_up_to_30_percent(tmp_path):
    """Seed 1 (world seeds 1-10 at each noise level), out of sample: the joint EKF's nine
    parameters were fitted on world seeds 1001-1004 (pursuit-ekf-fit) and nothing was chosen on
    these flights. The joint filter has the lowest mean RMSE at every level up to 30 %, and at
    15 % it beats no filter in the paired test."""
    flights = resolve_config(resolve("pursuit-experiment-1"))[0].seeds  # per noise level
    folder, _ = run_scenario(resolve("pursuit-experiment-1"),
                             seed=bar_seed("pursuit-experiment-1", 1, span=flights),
                             out_dir=tmp_path / "e1")
    m = json.loads((folder / "metrics.json").read_text())
    assert m["seeds_per_level"] == flights == 10
    assert m["joint_best_up_to_30_percent"], m["rmse_by_noise"]
    assert m["paired_test_at_15_percent"]["no_filter"]["p_value"] < 0.05
