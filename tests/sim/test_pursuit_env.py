import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # noqa: F401  (registers testbed/Pursuit-v0)


@pytest.fixture(scope="module")
def env():
    e = gym.make("testbed/Pursuit-v0", image_size=(160, 120), render_mode="rgb_array")
    yield e
    e.close()


def test_check_env_passes(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    allowed = ("render", )  # none expected; keep an allow-list for gymnasium's advice
    assert not [w for w in caught if not any(a in str(w.message) for a in allowed)]


def test_equal_seeds_equal_rollouts_and_reward_terms(env):
    def rollout(seed):
        obs, _ = env.reset(seed=seed)
        images, rewards = [obs["image"].copy()], []
        for _ in range(8):
            obs, r, term, trunc, info = env.step(np.array([0.0, 0.3, 0.1, 0.0], np.float32))
            images.append(obs["image"].copy())
            rewards.append(r)
            total = info["reward_centering"] + info["reward_distance"] + info["reward_control"]
            assert total == pytest.approx(r)
            assert info["target_drone_m"].shape == (3,) and not term
        return images, rewards

    a, ra = rollout(7)
    b, rb = rollout(7)
    _, rc = rollout(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b)) and ra == rb and ra != rc
    assert env.observation_space.contains(env.reset(seed=1)[0])
    assert env.render().shape == (240, 320, 3)
    assert env.spec.max_episode_steps == 600
