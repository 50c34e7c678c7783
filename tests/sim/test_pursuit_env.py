import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # noqa: F401  (registers testbed/Pursuit-v0)
from algorithms.errors import ValidationError
from sim.pursuit_env import PursuitEnv, Randomization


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


# -- fast modes, randomisation, vector envs ------------------------------------------------



def test_box_mode_renders_nothing_and_passes_the_checker():
    made = gym.make("testbed/Pursuit-v0", observation="box")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(made.unwrapped)
    assert not [w for w in caught if "render" not in str(w.message)]
    made.close()
    env = PursuitEnv(observation="box")
    obs, _ = env.reset(seed=3)
    assert set(obs) == {"box", "navdata"} and obs["box"][0] == 1.0
    assert env._world._renderer is None
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert info["sensor_box"] is not None and env.observation_space.contains(obs)
    env.close()


def test_geometry_truth_matches_the_label_pass_when_unoccluded():
    a = PursuitEnv(image_size=(64, 48), truth="labels")
    b = PursuitEnv(image_size=(64, 48))
    for e in (a, b):
        e.reset(seed=5)
    for _ in range(5):
        ia = a.step(np.zeros(4, np.float32))[4]
        ib = b.step(np.zeros(4, np.float32))[4]
    # the projected bounding cylinder is a little larger than the rendered person
    assert np.abs(ia["box"] - ib["box"]).max() < 6 and ib["visible_fraction"] == 1.0
    np.testing.assert_allclose(ia["target_drone_m"], ib["target_drone_m"])
    a.close()
    b.close()


def test_randomization_is_seeded_and_validated():
    env = PursuitEnv(observation="box", randomize=True)
    env.reset(seed=11)
    p1 = env.episode_params
    env.reset(seed=11)
    assert env.episode_params == p1
    env.reset(seed=12)
    p2 = env.episode_params
    assert p2 != p1 and 0.6 <= p2.light_scale <= 1.4 and not p2.wind.calm
    env.close()
    off = PursuitEnv(observation="box", randomize={"clothing": False, "wind_mean_mps": None,
                                                   "wind_gust_sigma_mps": None})
    off.reset(seed=1)
    assert off.episode_params.wind.calm
    assert off.episode_params.person == off.world_params.person
    with pytest.raises(ValidationError, match="light_scale"):
        Randomization(light_scale=(2.0, 1.0))
    with pytest.raises(ValidationError, match="unknown field"):
        PursuitEnv(randomize={"fog": (0, 1)})
    with pytest.raises(ValidationError, match="observation"):
        PursuitEnv(observation="lidar")
    with pytest.raises(ValidationError, match="drone"):
        PursuitEnv(drone="racing")


def test_async_vector_env_with_spawned_workers():
    envs = gym.make_vec("testbed/Pursuit-v0", num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn"}, observation="box")
    try:
        obs, _ = envs.reset(seed=4)
        assert obs["box"].shape == (2, 5) and obs["navdata"].shape == (2, 7)
        for _ in range(3):
            obs, rew, term, trunc, _ = envs.step(np.zeros((2, 4), np.float32))
        assert rew.shape == (2,) and not term.any()
        assert np.all(obs["box"][:, 0] == 1.0)  # both drones see their person
    finally:
        envs.close()
