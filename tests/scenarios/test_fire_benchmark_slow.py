"""Issue 5's detection bars on the full fire-benchmark (``python -m pytest -m slow``)."""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario

pytestmark = pytest.mark.slow


def test_quickblaze_detects_every_fire_without_false_alarms(tmp_path):
    """With the parameters frozen from fire-calibrate: all 20 fire videos detected, never later
    than the better single stream, mean distractor frame error rate <= 1 %."""
    folder, outcome = run_scenario(resolve("fire-benchmark"), out_dir=tmp_path / "fb")
    m = json.loads((folder / "metrics.json").read_text())
    qb = m["summary"]["quickblaze"]
    assert qb["fire_videos"] == 20 and qb["fire_videos_detected"] == 20, m["summary"]
    assert m["quickblaze_never_later_than_single_streams"] is True
    assert qb["mean_distractor_frame_error_rate"] <= 0.01
    assert outcome.passed is True
