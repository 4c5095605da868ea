"""CleanRL out of the box: its continuous-action scripts build their envs as
``gym.vector.SyncVectorEnv([make_env(env_id, ...)])`` with ``gym.make(env_id)``
and no keyword arguments. ``--env-id uavsim:uavsim/FlyToPoint-v0`` imports the
package (which registers the ids) and ``$UAVSIM_ADDRESS`` names the server;
the episode statistics CleanRL logs come through its wrapper, and its
action rescaling (tanh onto [low, high]) fits the [0, 1] box."""

import gymnasium as gym
import numpy as np
import pytest


def make_env(env_id, seed):
    """CleanRL's ``make_env`` (sac_continuous_action.py, td3_continuous_action.py), unchanged."""

    def thunk():
        env = gym.make(env_id)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env.action_space.seed(seed)
        return env

    return thunk


@pytest.mark.parametrize("env_id", ["uavsim:uavsim/FlyToPoint-v0", "uavsim:uavsim/Evade-v0"])
def test_cleanrl_env_construction(address, monkeypatch, env_id):
    monkeypatch.setenv("UAVSIM_ADDRESS", address)
    envs = gym.vector.SyncVectorEnv([make_env(env_id, 1), make_env(env_id, 2)])
    try:
        assert isinstance(envs.single_action_space, gym.spaces.Box)
        low, high = envs.single_action_space.low, envs.single_action_space.high
        # The actor's rescaling: action = tanh(x) * (high - low) / 2 + (high + low) / 2.
        scale, bias = (high - low) / 2.0, (high + low) / 2.0
        assert np.allclose(np.tanh([-50.0, 50.0])[:, None] * scale + bias, [low, high])
        obs, _ = envs.reset(seed=1)
        assert obs.shape == (2, 13) and np.isfinite(obs).all()
        episodes = []
        for _ in range(400):
            # Full thrust on one rotor spins the UAV out within a few seconds: episodes end.
            actions = np.tile([1.0, 0.0], (2, 1))
            obs, rewards, terminations, truncations, infos = envs.step(actions)
            assert rewards.shape == (2,) and np.isfinite(rewards).all()
            if "episode" in infos:
                episodes += [float(r) for r, done in zip(infos["episode"]["r"], infos["_episode"]) if done]
            if len(episodes) >= 2:
                break
        assert len(episodes) >= 2, "CleanRL's episode statistics never came"
        assert all(np.isfinite(episodes))
    finally:
        envs.close()
