"""PettingZoo parallel env of the intercept scenario against a real server."""

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import uavsim
import uavsim.pettingzoo
from uavsim.testing import HOVER


def test_parallel_api(address):
    env = uavsim.pettingzoo.parallel_env(address=address)
    try:
        assert env.possible_agents == ["evader", "interceptor"]
        parallel_api_test(env, num_cycles=1000)
    finally:
        env.close()


def test_parallel_seed(address):
    parallel_seed_test(lambda: uavsim.pettingzoo.parallel_env(address=address), num_cycles=300)


@pytest.mark.filterwarnings("ignore:We recommend agents to be named")
def test_aec_api(address):
    env = uavsim.pettingzoo.env(address=address)
    try:
        api_test(env, num_cycles=200)
    finally:
        env.close()


def test_parallel_step_contents(address):
    env = uavsim.pettingzoo.parallel_env(address=address, seed=7)
    try:
        obs, infos = env.reset(seed=7)
        assert set(obs) == {"evader", "interceptor"} and obs["evader"].shape == (13,)
        assert not np.array_equal(obs["evader"], obs["interceptor"])
        obs, rew, term, trunc, infos = env.step({a: np.array(HOVER) for a in env.agents})
        assert set(rew) == {"evader", "interceptor"}
        assert infos["evader"]["outcome"] is uavsim.Outcome.RUNNING and infos["evader"]["episode_steps"] == 1
    finally:
        env.close()
