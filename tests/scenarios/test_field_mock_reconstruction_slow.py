"""Issue 8's bars on the full field-mock-rgbd run (``python -m pytest -m slow``).

The run is on seed 2, out of sample: the pipeline's defaults (constant TSDF weights, BIC
cleanup, the SIFT fit started from MSAC, 400 frames, the keyframe rule) were chosen on seed 1,
field-mock-rgbd's tuning seed. There the trajectory bar is met and the volume bar is not.
"""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario
from tests.scenarios.honest_seeds import bar_seed

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def mock_field(tmp_path_factory):
    """The default scenario (400 frames, segmentation masks) on seed 2, run once."""
    folder, outcome = run_scenario(resolve("field-mock-rgbd"),
                                   seed=bar_seed("field-mock-rgbd", 2),
                                   out_dir=tmp_path_factory.mktemp("mock") / "run")
    return folder, outcome, json.loads((folder / "metrics.json").read_text())["reconstruction"]


def test_mock_field_trajectory_meets_the_bar(mock_field):
    """ATE RMSE <= 1 cm (measured 1.65 mm on seed 2), and the pipeline writes its outputs.

    Regression guard, not a bar: fruit B (the one reconstructed) is found within 1 cm of its
    true centre (measured 4.9 mm) with an MSAC volume error within 10 % (measured -6.9 %; the
    bar is 5 %, see the test below)."""
    folder, _, rec = mock_field
    assert rec["trajectory"]["ate_rmse_m"] <= 0.01, rec["trajectory"]
    b = rec["table_6_1"]["B"]
    assert b["centre_distance_m"] < 0.01, b
    assert b["model.msac"]["ok"] and abs(b["model.msac"]["volume_error"]) <= 0.10, b
    for f in ("mesh.ply", "trajectory.txt", "fits.json"):
        assert (folder / "reconstruction" / f).is_file()


@pytest.mark.xfail(strict=True, reason="not met out of sample: on seed 2 fruit A gets no fit "
                   "(the nearest, fruit B's, is 2.0 m from A) and fruit B's MSAC volume error "
                   "is -6.9 % (bar 5 %)")
def test_mock_field_msac_volumes_meet_the_bar(mock_field):
    """The bar: each true fruit matched to its own reconstructed fruit (within 5 cm), MSAC
    volume error <= 5 % on both from model-based clouds, the direct fit worse than MSAC, and
    the run's checks passed. Not met on seed 2 (strict xfail: it fails when it starts to
    pass)."""
    _, outcome, rec = mock_field
    matched = [row["matched_fruit"] for row in rec["table_6_1"].values()]
    assert len(set(matched)) == len(matched), matched
    for name, row in rec["table_6_1"].items():
        assert row["centre_distance_m"] < 0.05, (name, row["centre_distance_m"])
        msac = row["model.msac"]
        assert msac["ok"] and abs(msac["volume_error"]) <= 0.05, (name, msac)
        direct = row["model.direct"]
        assert not direct["ok"] or abs(direct["volume_error"]) > abs(msac["volume_error"])
    assert outcome.passed is True
