"""Stable-Baselines3 out of the box: its make_vec_env and check_env accept
every id (make_vec_env asks for render_mode="rgb_array"), the symmetric
[-1, 1] action option maps onto the rotors' [0, 1] exactly, and short SAC and
PPO runs learn through a real server."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env

IDS = ["uavsim/FlyToPoint-v0", "uavsim/Evade-v0", "uavsim/Intercept-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_make_vec_env_and_check_env(address, env_id):
    venv = make_vec_env(env_id, n_envs=2, seed=1, env_kwargs=dict(address=address))
    try:
        obs = venv.reset()
        assert obs.shape == (2, 13)
        obs, rewards, dones, infos = venv.step(np.full((2, 2), 0.6))
        assert rewards.shape == (2,) and "dt_min" in infos[0]
        frames = venv.get_images()
        assert len(frames) == 2 and frames[0].shape == (480, 640, 3)
    finally:
        venv.close()
    env = gym.make(env_id, address=address, dtype=np.float32, symmetric_actions=True)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        said = " ".join(str(w.message) for w in caught)
        assert "symmetric" not in said and "float32" not in said, said
    finally:
        env.close()


def test_symmetric_actions_map_linearly_onto_the_rotors(address):
    unit = gym.make("uavsim/FlyToPoint-v0", address=address, seed=5)
    sym = gym.make("uavsim/FlyToPoint-v0", address=address, seed=5, symmetric_actions=True)
    try:
        assert sym.action_space.low.tolist() == [-1.0, -1.0] and sym.action_space.high.tolist() == [1.0, 1.0]
        a, _ = unit.reset(seed=9)
        b, _ = sym.reset(seed=9)
        assert np.array_equal(a, b)
        rng = np.random.default_rng(0)
        for _ in range(50):
            u = rng.uniform(0.0, 1.0, 2)
            a, ra, *_ = unit.step(u)
            b, rb, *_ = sym.step(2.0 * u - 1.0)
            assert np.allclose(a, b, rtol=0, atol=1e-9) and abs(ra - rb) < 1e-9
        with pytest.raises(ValueError, match=r"\[-1, 1\]"):
            sym.step(np.array([1.5, 0.0]))
    finally:
        unit.close()
        sym.close()


def test_short_sac_and_ppo_runs(address):
    venv = make_vec_env(
        "uavsim/FlyToPoint-v0",
        n_envs=4,
        seed=2,
        env_kwargs=dict(address=address, dtype=np.float32, symmetric_actions=True, observation_scaling="normalized"),
    )
    try:
        sac = SAC("MlpPolicy", venv, learning_starts=64, batch_size=64, seed=0, verbose=0)
        sac.learn(256)
        assert sac.num_timesteps >= 256 and sac.replay_buffer.size() > 0
        ppo = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=2, seed=0, verbose=0)
        ppo.learn(256)
        assert ppo.num_timesteps >= 256
        actions, _ = ppo.predict(venv.reset(), deterministic=True)
        assert actions.shape == (4, 2) and np.all(np.abs(actions) <= 1.0)
    finally:
        venv.close()
