"""``testbed rl train``: PPO on the box observation, exported to the NumPy policy."""

import json
import pickle
import sys

import numpy as np
import pytest

from algorithms.control.learned import POLICY_INPUT_SIZE, MlpPolicy
from scenarios.cli import main
from scenarios.commands.rl import PpoConfig, RlUnavailable, train_ppo, training_env_specs
from scenarios.config import ConfigError
from scenarios.outputs import OutputFolderError

TINY = dict(timesteps=512, n_envs=2, n_steps=256, batch_size=128, n_epochs=1)


def test_config_is_validated():
    PpoConfig()
    for bad, match in (({"timesteps": 0}, "timesteps"), ({"gamma": 1.5}, "gamma"),
                       ({"net_arch": ()}, "net_arch"), ({"activation": "gelu"}, "activation"),
                       ({"crash_penalty": -1.0}, "crash_penalty"), ({"seed": -2}, "seed")):
        with pytest.raises(ValueError, match=match):  # ConfigError or ValidationError
            PpoConfig(**bad)


def test_training_worlds_are_the_closed_loop_scenarios():
    specs = training_env_specs(("pursuit-closed-loop-park", "pursuit-closed-loop-corridor"))
    park, corridor = specs
    assert park.world.scene == "park" and park.world.bystanders == 1
    assert park.world.path.length_m == 40.0 and corridor.world.path.speed_mps == 1.0
    assert set(park.path_kinds) == {"straight", "zigzag", "random", "stop_and_go", "loop"}
    assert park.latency_s == 0.1 and park.desired_distance_m == 4.0
    with pytest.raises(ConfigError, match="not a closed-loop pursuit scenario"):
        training_env_specs(("pursuit-demo",))


def test_train_writes_a_policy_equal_to_sb3s_own(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    out = tmp_path / "ppo"
    seen = []
    r = train_ppo(PpoConfig(**TINY, scenarios=("pursuit-closed-loop-room",)), out,
                  progress=lambda i, n, m: seen.append((i, n)))
    assert seen and seen[-1] == (512, 512)
    for name in ("policy.npz", "ppo_model.zip", "vec_normalize.pkl", "training.json",
                 "learning_curve.png"):
        assert (out / name).is_file(), name
    meta = json.loads((out / "training.json").read_text())
    assert meta["timesteps"] == 512 == r.meta["timesteps"] and meta["hyperparameters"]["n_steps"]
    assert "cores" in meta["machine"] and meta["versions"]["stable_baselines3"]
    policy = MlpPolicy.load(out / "policy.npz")
    model = PPO.load(out / "ppo_model.zip", device="cpu")
    with open(out / "vec_normalize.pkl", "rb") as f:
        norm = pickle.load(f)
    obs = np.random.default_rng(0).normal(0, 1, (20, POLICY_INPUT_SIZE)).astype(np.float32)
    sb3, _ = model.predict(norm.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(policy(obs), sb3, atol=1e-5)
    # never over an earlier model of another configuration without --force, never over a
    # folder it did not write
    with pytest.raises(OutputFolderError, match="--force"):
        train_ppo(PpoConfig(**TINY), out)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("a user's file")
    with pytest.raises(OutputFolderError):
        train_ppo(PpoConfig(**TINY), foreign, force=True)
    assert (foreign / "notes.txt").read_text() == "a user's file"
    # the same seed trains the same policy
    again = train_ppo(PpoConfig(**TINY, scenarios=("pursuit-closed-loop-room",)),
                      tmp_path / "again").out_dir
    twin = MlpPolicy.load(again / "policy.npz")
    assert all(np.array_equal(a, b) for a, b in zip(twin.weights, policy.weights))


def test_missing_library_is_a_clear_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(RlUnavailable, match=r'pip install -e "\.\[rl\]"'):
        train_ppo(PpoConfig(**TINY), tmp_path / "x")
    assert main(["rl", "train", "--out", str(tmp_path / "y"), "--timesteps", "64"]) == 2
    assert "stable-baselines3" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
