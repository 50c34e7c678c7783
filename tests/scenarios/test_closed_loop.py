"""The closed-loop pursuit scenarios: flown from the camera and navdata, scored, recorded."""

import json

import pytest

from scenarios.registry import resolve
from scenarios.runner import run_scenario


def test_closed_loop_scenario_flies_records_and_scores(tmp_path):
    over = ["flight.duration_s=3.0", "sample_frames=1"]
    folder, outcome = run_scenario(resolve("pursuit-closed-loop-park"), seed=7,
                                   overrides=over, out_dir=tmp_path / "a")
    m = json.loads((folder / "metrics.json").read_text())
    cl = m["closed_loop"]
    assert cl["frames"] == 60 and not cl["crashed"]
    assert cl["in_view_fraction"] == 1.0 and cl["tracked_fraction"] > 0.8
    assert cl["phase_fractions"]["pursue"] > 0.9
    ref = cl["reference_scripted"]
    assert ref["frames"] == 60 and ref["in_view_fraction"] == 1.0
    assert m["recording"]["consistent"] and set(m["localization"]["rmse_measured_frames_m"]) == {
        "joint", "sensor_correction", "no_filter"}
    assert "## Closed loop" in (folder / "report.md").read_text()
    assert (folder / "closed_loop.png").is_file()
    # same seed, same flight (the metrics carry no wall times)
    again, _ = run_scenario(resolve("pursuit-closed-loop-park"), seed=7,
                            overrides=[*over, "record=false"], out_dir=tmp_path / "b")
    cl2 = json.loads((again / "metrics.json").read_text())["closed_loop"]
    assert cl2 == cl


@pytest.mark.parametrize("scene", ["room", "corridor"])
def test_closed_loop_indoors_rendered(tmp_path, scene):
    folder, _ = run_scenario(resolve(f"pursuit-closed-loop-{scene}"), seed=7,
                             overrides=["flight.duration_s=2.0", "record=false",
                                        "reference=false", "evaluate=false",
                                        "sample_frames=0"], out_dir=tmp_path / scene)
    cl = json.loads((folder / "metrics.json").read_text())["closed_loop"]
    assert cl["frames"] == 40 and not cl["crashed"] and cl["in_view_fraction"] == 1.0


def test_closed_loop_in_box_mode_and_path_mix(tmp_path):
    folder, _ = run_scenario(resolve("pursuit-closed-loop-room"), seed=3,
                             overrides=["mode=box", "record=false", "flight.duration_s=4.0",
                                        "reference=false"], out_dir=tmp_path / "box")
    m = json.loads((folder / "metrics.json").read_text())
    assert m["closed_loop"]["in_view_fraction"] == 1.0 and "reference_scripted" not in \
        m["closed_loop"]
    cfg = (folder / "config.yaml").read_text()
    assert "path_mix" in cfg  # seed 3 of the mix: stop_and_go
    assert "stop_and_go" in (folder / "report.md").read_text()


def _small_policy(path):
    """A hand-made policy: yaw toward the box, pitch forward when the box is small."""
    import numpy as np

    from algorithms.control.learned import POLICY_INPUT_NAMES, POLICY_INPUT_SIZE, MlpPolicy

    w = np.zeros((4, POLICY_INPUT_SIZE))
    w[2, 1] = -4.0          # yaw rate left for a box left of centre (u < 0)
    w[1, 4] = -3.0          # pitch back as the box grows
    return MlpPolicy(weights=(w,), biases=(np.array([0.0, 1.2, 0.0, 0.0]),),
                     activation="tanh", obs_mean=np.zeros(POLICY_INPUT_SIZE),
                     obs_var=np.ones(POLICY_INPUT_SIZE),
                     metadata={"input": list(POLICY_INPUT_NAMES), "algorithm": "hand-made",
                               "timesteps": 0}).save(path)


@pytest.mark.parametrize("mode", ["box", "rendered"])
def test_learned_pursuer_flies_a_policy_file(tmp_path, mode):
    policy = _small_policy(tmp_path / "policy.npz")
    over = ["record=false", "flight.duration_s=3.0", "reference=false", "evaluate=false",
            "sample_frames=0", f"mode={mode}", "flight.pursuer=learned",
            f"flight.policy={policy}"]
    folder, _ = run_scenario(resolve("pursuit-closed-loop-room"), seed=5, overrides=over,
                             out_dir=tmp_path / mode)
    cl = json.loads((folder / "metrics.json").read_text())["closed_loop"]
    assert cl["frames"] == 60 and cl["policy"]["algorithm"] == "hand-made"
    assert cl["phase_fractions"]["pursue"] > 0.5 and "tracked_fraction" in cl
    assert "Flown by the learned policy" in (folder / "report.md").read_text()
    again, _ = run_scenario(resolve("pursuit-closed-loop-room"), seed=5, overrides=over,
                            out_dir=tmp_path / f"{mode}2")
    assert json.loads((again / "metrics.json").read_text())["closed_loop"] == cl


def test_learned_pursuer_errors_name_the_policy_file(tmp_path):
    from algorithms.errors import ValidationError

    with pytest.raises(ValidationError, match="absent.npz: no such model file"):
        run_scenario(resolve("pursuit-closed-loop-room"), seed=5,
                     overrides=["mode=box", "record=false", "flight.pursuer=learned",
                                f"flight.policy={tmp_path / 'absent.npz'}"],
                     out_dir=tmp_path / "x")
