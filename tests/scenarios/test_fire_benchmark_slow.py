"""Issue 5's detection bars on the full fire-benchmark (``python -m pytest -m slow``)."""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario
from tests.scenarios.honest_seeds import bar_seed

pytestmark = pytest.mark.slow


@pytest.mark.xfail(strict=True, reason="not met out of sample since the parameters were re-chosen "
                   "on real clips (2026-12-23, fire-calibrate-real): seed 4 finds 19 of 20 "
                   "fires; seed 14 finds 20 of 20 with 23.3 % of distractor frames flagged")
def test_quickblaze_detects_every_fire_without_false_alarms(tmp_path):
    """Seed 4, out of sample: all 20 fire videos detected, mean distractor frame error rate
    <= 1 %, with the frozen parameters (fire-calibrate-real at seed 1).

    fire-benchmark's tuning seeds are 1 (its videos share their seeds with the calibration
    set) and 2 (the bar fell short there, then the smoke grid was widened and
    ``growth.repeat_windows`` added); seed 3 was the check after that change, so the bar is
    asserted on a seed nobody had run. "Never later than the better single stream" holds by
    construction (QuickBlaze's alarm is the OR of its streams); it is a unit property test
    (``tests/algorithms/fire/test_quickblaze.py``), not evidence here.
    """
    folder, _ = run_scenario(resolve("fire-benchmark"), seed=bar_seed("fire-benchmark", 4),
                             out_dir=tmp_path / "fb")
    m = json.loads((folder / "metrics.json").read_text())
    qb = m["summary"]["quickblaze"]
    assert qb["fire_videos"] == 20 and qb["fire_videos_detected"] == 20, m["summary"]
    assert sum(r["kind"] == "distractor" for r in m["videos"]) == 10
    assert qb["mean_distractor_frame_error_rate"] <= 0.01, m["summary"]
