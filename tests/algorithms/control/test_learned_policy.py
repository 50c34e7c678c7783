"""The learned policy's input vector and its NumPy actor (no learning library needed)."""

import numpy as np
import pytest

from algorithms.control.learned import (
    POLICY_INPUT_NAMES,
    POLICY_INPUT_SIZE,
    MlpPolicy,
    policy_input,
)
from algorithms.errors import ValidationError


def _policy(rng, hidden=(8, 6), activation="tanh", metadata=None):
    sizes = (POLICY_INPUT_SIZE, *hidden, 4)
    return MlpPolicy(weights=tuple(rng.normal(0, 0.5, (b, a)) for a, b in zip(sizes, sizes[1:])),
                     biases=tuple(rng.normal(0, 0.1, b) for b in sizes[1:]),
                     activation=activation, obs_mean=rng.normal(0, 1, POLICY_INPUT_SIZE),
                     obs_var=rng.uniform(0.5, 2.0, POLICY_INPUT_SIZE),
                     metadata={"input": list(POLICY_INPUT_NAMES)} if metadata is None
                     else metadata)


def test_policy_input_order_drops_the_yaw_and_clips_the_action():
    box = [1.0, 0.1, -0.2, 0.05, 0.3]
    nav = [0.01, -0.02, 2.5, 1.4, 0.5, -0.1, 0.05]
    x = policy_input(box, nav, [0.5, -2.0, 0.0, 1.0])
    assert x.shape == (POLICY_INPUT_SIZE,) and x.dtype == np.float32
    np.testing.assert_allclose(x, [*box, 0.01, -0.02, 1.4, 0.5, -0.1, 0.05, 0.5, -1.0, 0.0, 1.0],
                               rtol=1e-6)
    with pytest.raises(ValidationError, match="5, navdata of 7"):
        policy_input(box[:4], nav, np.zeros(4))


def test_forward_is_the_normalised_perceptron():
    rng = np.random.default_rng(0)
    p = _policy(rng)
    obs = rng.normal(0, 3, POLICY_INPUT_SIZE)
    x = np.clip((obs - p.obs_mean) / np.sqrt(p.obs_var + 1e-8), -10, 10)
    for w, b in zip(p.weights[:-1], p.biases[:-1]):
        x = np.tanh(w @ x + b)
    expected = np.clip(p.weights[-1] @ x + p.biases[-1], -1, 1)
    np.testing.assert_allclose(p(obs), expected, rtol=1e-12)
    batch = rng.normal(0, 1, (5, POLICY_INPUT_SIZE))
    np.testing.assert_allclose(p(batch)[2], p(batch[2]), rtol=1e-12)
    relu = _policy(np.random.default_rng(0), activation="relu")
    assert not np.allclose(relu(obs), p(obs))
    big = MlpPolicy(weights=(np.full((4, POLICY_INPUT_SIZE), 100.0),), biases=(np.zeros(4),),
                    activation="tanh", obs_mean=np.zeros(POLICY_INPUT_SIZE),
                    obs_var=np.ones(POLICY_INPUT_SIZE))
    assert np.array_equal(big(np.ones(POLICY_INPUT_SIZE)), np.ones(4))  # clipped to the space


def test_bad_observations_and_shapes_are_refused():
    p = _policy(np.random.default_rng(1))
    with pytest.raises(ValidationError, match="observation of 15"):
        p(np.zeros(12))
    with pytest.raises(ValidationError, match="NaN"):
        p(np.full(POLICY_INPUT_SIZE, np.nan))
    with pytest.raises(ValidationError, match="layer 1"):
        MlpPolicy(weights=(np.zeros((8, POLICY_INPUT_SIZE)), np.zeros((4, 7))),
                  biases=(np.zeros(8), np.zeros(4)), activation="tanh",
                  obs_mean=np.zeros(POLICY_INPUT_SIZE), obs_var=np.ones(POLICY_INPUT_SIZE))
    with pytest.raises(ValidationError, match="activation"):
        _policy(np.random.default_rng(1), activation="gelu")
    with pytest.raises(ValidationError, match="obs_var"):
        MlpPolicy(weights=(np.zeros((4, POLICY_INPUT_SIZE)),), biases=(np.zeros(4),),
                  activation="tanh", obs_mean=np.zeros(POLICY_INPUT_SIZE),
                  obs_var=-np.ones(POLICY_INPUT_SIZE))


def test_file_round_trip_and_clear_errors(tmp_path):
    rng = np.random.default_rng(2)
    p = _policy(rng, metadata={"input": list(POLICY_INPUT_NAMES), "timesteps": 123})
    path = p.save(tmp_path / "policy.npz")
    q = MlpPolicy.load(path)
    obs = rng.normal(0, 1, POLICY_INPUT_SIZE)
    assert np.array_equal(q(obs), p(obs)) and q.metadata["timesteps"] == 123
    with pytest.raises(ValidationError, match="no such model file"):
        MlpPolicy.load(tmp_path / "absent.npz")
    (tmp_path / "text.npz").write_text("not a policy")
    with pytest.raises(ValidationError, match="text.npz: not a testbed policy file"):
        MlpPolicy.load(tmp_path / "text.npz")
    other = _policy(rng, metadata={"input": ["detected", "u"]}).save(tmp_path / "other.npz")
    with pytest.raises(ValidationError, match="other.npz: the policy's input"):
        MlpPolicy.load(other)
    assert MlpPolicy.load(other, input_names=None).input_size == POLICY_INPUT_SIZE
    from algorithms.model_files import save_npz_model

    save_npz_model(tmp_path / "cut.npz", {"format": "testbed-mlp-policy", "version": 1,
                                          "layers": 2, "activation": "tanh",
                                          "metadata": {"input": list(POLICY_INPUT_NAMES)}},
                   {"obs_mean": np.zeros(15), "obs_var": np.ones(15), "action_low": -np.ones(4),
                    "action_high": np.ones(4), "weight_0": np.zeros((4, 15)),
                    "bias_0": np.zeros(4)})
    with pytest.raises(ValidationError, match="cut.npz: not a testbed policy file.*weight_1"):
        MlpPolicy.load(tmp_path / "cut.npz")
