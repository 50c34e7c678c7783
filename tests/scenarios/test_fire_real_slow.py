"""Issue 22's goals on the shared real clips, leave-one-clip-out (``python -m pytest -m slow``).

``fire-calibrate-real`` at seed 2: its synthetic calibration and hard sets are generated at a
seed never used to choose anything (the frozen parameters came from seed 1), and every real
clip is scored with the parameters the rule chose without it. Skipped where
``../shared/data/fire`` is absent (CI has no shared data).
"""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario
from tests.scenarios.honest_seeds import bar_seed

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def loo(tmp_path_factory):
    from tests.conftest import SHARED_DATA

    if not (SHARED_DATA / "fire").is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    folder, _ = run_scenario(resolve("fire-calibrate-real"),
                             seed=bar_seed("fire-calibrate-real", 2),
                             out_dir=tmp_path_factory.mktemp("fire-real") / "run")
    return json.loads((folder / "metrics.json").read_text())["leave_one_clip_out"]


@pytest.mark.xfail(strict=True, reason="not met: leave-one-clip-out at seed 1 flags 19.1 % of the "
                   "real distractor frames (worst 89.3 %, D14); the grid has no setting that "
                   "finds fires with <= 1 %")
def test_false_alarms_on_real_distractors(loo):
    """Goal: mean distractor frame error rate <= 1 %, none above 3 %."""
    s = loo["real"]
    assert s["mean_distractor_frame_error_rate"] <= 0.01, s
    assert s["max_distractor_frame_error_rate"] <= 0.03, s


@pytest.mark.xfail(strict=True, reason="not met: leave-one-clip-out at seed 1 finds 4 of the 10 "
                   "real fire clips (F03, F17, F29, S04, S05 missed besides F01)")
def test_every_fire_clip_but_f01_is_found(loo):
    """Goal: every fire clip found except the 40 m distant F01."""
    missed = [c for c in loo["real"]["missed"] if not c.startswith("F01")]
    assert not missed, loo["real"]
