"""gymnasium environments against a real server."""

import threading
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import uavsim
from uavsim.testing import HOVER, SPIN

IDS = ["uavsim/FlyToPoint-v0", "uavsim/Evade-v0", "uavsim/Intercept-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(address, env_id):
    env = gym.make(env_id, address=address)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # unbounded Box warnings for angles/speeds
            check_env(env.unwrapped)
    finally:
        env.close()


def test_check_env_interceptor_role(address):
    env = gym.make("uavsim/Intercept-v0", address=address, role="interceptor")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(env.unwrapped)
        assert env.unwrapped.role is uavsim.Role.INTERCEPTOR
    finally:
        env.close()


def test_spaces_info_and_session_id(address, client):
    env = gym.make("uavsim/FlyToPoint-v0", address=address, seed=3)
    try:
        assert env.observation_space.shape == (13,) and env.observation_space.dtype == np.float64
        assert env.action_space.shape == (2,)
        assert env.action_space.low.tolist() == [0.0, 0.0] and env.action_space.high.tolist() == [1.0, 1.0]
        sid = env.unwrapped.session_id
        assert client.get_session(sid).spec.num_worlds == 1
        obs, info = env.reset(seed=1)
        assert obs.shape == (13,) and info["dt_min"] > 0 and info["outcome"] is uavsim.Outcome.RUNNING
        obs, reward, term, trunc, info = env.step(np.array(HOVER))
        assert isinstance(reward, float) and set(info) >= {"dt_min", "outcome", "episode_steps"}
        assert info["episode_steps"] == 1
        for _ in range(200):
            obs, reward, term, trunc, info = env.step(np.array(SPIN))
            if term or trunc:
                break
        assert term and info["outcome"] is uavsim.Outcome.EVADER_SPIN
    finally:
        env.close()
    with pytest.raises(uavsim.NotFound):
        client.get_session(sid)


def test_float32_and_clip_actions(address):
    env = gym.make("uavsim/FlyToPoint-v0", address=address, dtype=np.float32, clip_actions=True)
    try:
        assert env.observation_space.dtype == np.float32
        env.reset(seed=0)
        obs, *_ = env.step(np.array([1.5, -0.5]))
        assert obs.dtype == np.float32
    finally:
        env.close()
    env = gym.make("uavsim/FlyToPoint-v0", address=address)
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match="outside"):
            env.step(np.array([1.5, 0.5]))
        with pytest.raises(ValueError, match="not finite"):
            env.step(np.array([np.nan, 0.5]))
    finally:
        env.close()


def test_intercept_join_by_ticket(address):
    """One env creates the session (opponent="agent"), the other joins it with
    its join ticket; the bare session id is refused."""
    ev = gym.make("uavsim/Intercept-v0", address=address, role="evader", opponent="agent", seed=5)
    ticket = ev.unwrapped.join_ticket
    assert ticket.startswith(ev.unwrapped.session_id + ":"), ticket
    with pytest.raises(uavsim.PermissionDenied):
        gym.make("uavsim/Intercept-v0", address=address, role="interceptor", session=ev.unwrapped.session_id)
    ic = gym.make("uavsim/Intercept-v0", address=address, role="interceptor", session=ticket)
    # The joiner names the session by its id and hands on the same ticket.
    assert ic.unwrapped.session_id == ev.unwrapped.session_id
    assert ic.unwrapped.join_ticket == ticket
    out = {}

    def run(name, env):
        obs, _ = env.reset(seed=5)
        ticks = []
        for _ in range(25):
            obs, r, term, trunc, info = env.step(np.array(HOVER))
            ticks.append(env.unwrapped.agent.last_tick)
        out[name] = ticks

    try:
        t = threading.Thread(target=run, args=("ic", ic))
        t.start()
        run("ev", ev)
        t.join(timeout=60)
        assert out["ev"] == out["ic"] and len(out["ev"]) == 25
    finally:
        ic.close()
        ev.close()


def test_make_vec_is_one_session_of_n_worlds(address, client):
    envs = gym.make_vec("uavsim/FlyToPoint-v0", num_envs=6, vectorization_mode="vector_entry_point", address=address)
    try:
        assert isinstance(envs, gym.vector.VectorEnv) and envs.num_envs == 6
        assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        assert client.get_session(envs.unwrapped.session_id).spec.num_worlds == 6
        obs, infos = envs.reset(seed=2)
        assert obs.shape == (6, 13) and infos["dt_min"].shape == (6,)
        assert envs.observation_space.shape == (6, 13) and envs.action_space.shape == (6, 2)
        acts = np.tile(SPIN, (6, 1))
        for _ in range(200):
            obs, rew, term, trunc, infos = envs.step(acts)
            if (term | trunc).any():
                break
        done = term | trunc
        assert done.any() and (infos["outcome"][done] > 0).all()
        obs2, rew2, term2, trunc2, infos2 = envs.step(acts)  # NEXT_STEP: those worlds reset
        assert (rew2[done] == 0).all() and not (term2 | trunc2)[done].any()
        assert (infos2["episode_steps"][done] == 0).all()
    finally:
        envs.close()


@pytest.mark.parametrize(
    "mode, expected",
    [("same_step", AutoresetMode.SAME_STEP), ("disabled", AutoresetMode.DISABLED)],
)
def test_make_vec_autoreset_modes(address, mode, expected):
    envs = gym.make_vec(
        "uavsim/Evade-v0", num_envs=3, vectorization_mode="vector_entry_point", address=address, autoreset_mode=mode
    )
    try:
        assert envs.metadata["autoreset_mode"] is expected
        envs.reset(seed=0)
        acts = np.tile(SPIN, (3, 1))
        for _ in range(200):
            obs, rew, term, trunc, infos = envs.step(acts)
            if (term | trunc).any():
                break
        done = term | trunc
        assert done.any()
        if expected is AutoresetMode.SAME_STEP:
            assert infos["_final_obs"].tolist() == done.tolist()
            assert all(infos["final_obs"][i].shape == (13,) for i in np.flatnonzero(done))
        else:
            with pytest.raises(uavsim.FailedPrecondition):
                envs.step(acts)
            obs, infos = envs.reset(options={"reset_mask": done})
            envs.step(np.tile(HOVER, (3, 1)))
    finally:
        envs.close()


def test_make_vec_over_several_addresses(address, client):
    envs = gym.make_vec(
        "uavsim/FlyToPoint-v0", num_envs=5, vectorization_mode="vector_entry_point", address=[address, address]
    )
    try:
        sizes = [client.get_session(s).spec.num_worlds for s in envs.unwrapped.session_ids]
        assert sizes == [3, 2]
        obs, _ = envs.reset(seed=1)
        assert obs.shape == (5, 13)
        obs, rew, term, trunc, infos = envs.step(np.tile(HOVER, (5, 1)))
        assert obs.shape == (5, 13) and infos["episode_steps"].tolist() == [1] * 5
    finally:
        envs.close()
