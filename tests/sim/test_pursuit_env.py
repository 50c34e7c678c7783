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


# -- what learning needs: walks per episode, a base world, latency, crash penalty ------------


def test_path_kinds_are_drawn_per_episode_from_the_seed():
    env = PursuitEnv(observation="box", path_kind=["zigzag", "loop", "random"])
    kinds = []
    for s in range(8):
        env.reset(seed=s)
        kinds.append(env.episode_params.path.kind)
    again = []
    for s in range(8):
        env.reset(seed=s)
        again.append(env.episode_params.path.kind)
    assert kinds == again and set(kinds) == {"zigzag", "loop", "random"}
    env.close()
    with pytest.raises(ValidationError, match="path_kind"):
        PursuitEnv(observation="box", path_kind=["zigzag", "swim"])
    with pytest.raises(ValidationError, match="path_kind"):
        PursuitEnv(observation="box", path_kind=[])


def test_base_world_keeps_its_settings_under_the_env_options():
    from dataclasses import replace

    from sim.ardrone import ArDroneParams
    from sim.pursuit_world import PursuitWorldParams

    base = PursuitWorldParams(scene="room", bystanders=1, drone=ArDroneParams.outdoor())
    base = replace(base, path=replace(base.path, length_m=12.0, speed_mps=0.9))
    env = PursuitEnv(observation="box", world=base, scene=None, drone=None,
                     path_kind="loop", image_size=(160, 120))
    p = env.world_params
    assert p.scene == "room" and p.bystanders == 1 and p.drone == ArDroneParams.outdoor()
    assert (p.path.length_m, p.path.speed_mps, p.path.kind) == (12.0, 0.9, "loop")
    assert p.camera.width == 160 and p.truth_source == "geometry"
    assert PursuitEnv(observation="box", world=base).world_params.scene == "park"  # explicit
    with pytest.raises(ValidationError, match="world"):
        PursuitEnv(observation="box", world={"scene": "room"})
    with pytest.raises(ValidationError, match="drone"):
        PursuitEnv(observation="box", drone="racing")


def test_command_latency_delays_each_action_by_whole_frames():
    def speeds(latency):
        env = PursuitEnv(observation="box", command_latency_s=latency)
        env.reset(seed=4)
        out = []
        for _ in range(6):
            obs, *_ = env.step(np.array([0.0, 1.0, 0.0, 0.0], np.float32))
            out.append(float(obs["navdata"][1]))  # pitch
        env.close()
        return out

    now, late = speeds(0.0), speeds(0.1)  # 0.1 s at 20 fps: two frames
    assert now[1] > 0.05 and max(abs(v) for v in late[:3]) < 0.01  # the pitch holds two frames
    np.testing.assert_allclose(late[3:], now[1:4], atol=0.01)  # then answers as without
    with pytest.raises(ValidationError, match="command_latency_s"):
        PursuitEnv(observation="box", command_latency_s=-0.1)


def test_crash_penalty_is_charged_once_at_the_crash():
    env = PursuitEnv(observation="box", scene="corridor", crash_penalty=50.0)
    env.reset(seed=0)
    for _ in range(200):
        _, r, term, _, info = env.step(np.array([0.0, 0.0, 0.0, -1.0], np.float32))
        parts = (info["reward_centering"] + info["reward_distance"] + info["reward_control"]
                 + info["reward_crash"])
        assert parts == pytest.approx(r)
        if term:
            break
    assert term and info["crashed"] and info["reward_crash"] == -50.0
    env.close()


def test_policy_observation_flattens_the_box_mode():
    from algorithms.control.learned import POLICY_INPUT_SIZE
    from sim.pursuit_env import PolicyObservation

    env = PolicyObservation(PursuitEnv(observation="box", scene="room"))
    obs, _ = env.reset(seed=2)
    assert obs.shape == (POLICY_INPUT_SIZE,) and obs[0] == 1.0 and not obs[11:].any()
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(np.array([0.2, -0.4, 3.0, 0.0], np.float32))
    np.testing.assert_allclose(obs[11:], [0.2, -0.4, 1.0, 0.0], atol=1e-6)  # clipped
    env.close()
    with pytest.raises(ValidationError, match="observation='box'"):
        PolicyObservation(PursuitEnv(image_size=(64, 48)))


def test_centring_term_aims_at_the_desired_depression():
    import math

    for dep in (0.0, math.radians(6.0)):
        env = PursuitEnv(observation="box", scene="room", desired_depression_rad=dep)
        env.reset(seed=1)
        _, _, _, _, info = env.step(np.zeros(4, np.float32))
        x0, y0, x1, y1 = info["box"]
        k = env.camera
        row = k.cy + k.fy * math.tan(dep)
        e = (((x0 + x1) / 2 - k.cx) / (k.width / 2)) ** 2 + \
            (((y0 + y1) / 2 - row) / (k.height / 2)) ** 2
        assert info["reward_centering"] == pytest.approx(1.0 - min(1.0, e))
        env.close()
    with pytest.raises(ValidationError, match="desired_depression_rad"):
        PursuitEnv(observation="box", desired_depression_rad=2.0)
