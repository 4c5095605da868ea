"""The step doorbell (``Agent.share_results``' default on the server's host)
refuses what a Step RPC refuses, losing nothing; two agents in two threads
step one session through their own doorbells as over gRPC; a doorbell that
closes or cannot be reached leaves the agent stepping over gRPC; a forked
child cannot write on the parent's socket; the envs ring it by default."""

import os
import threading

import numpy as np
import pytest

import uavsim
from uavsim.client import shared as shared_module


def _agent(c, scenario="fly_to_point", n=3, role="evader"):
    s = c.create_session(scenario, num_worlds=n, seed=4)
    agent = s.join(role)
    assert agent.share_results()
    assert agent.uses_doorbell
    return s, agent


def test_bad_actions_are_refused_and_lose_nothing(client):
    s, agent = _agent(client)
    agent.reset()
    with pytest.raises(uavsim.InvalidArgument) as err:
        agent.step(np.full(5, 0.5), validate=False)
    assert err.value.reason == "INVALID_ACTION"
    with pytest.raises(uavsim.InvalidArgument):
        agent.step(np.array([[0.5, np.nan]] * 3), validate=False)
    assert agent.uses_doorbell, "a refusal keeps the doorbell"
    r = agent.step(np.full((3, 2), 0.5))
    np.testing.assert_array_equal(r.episode_steps, [1, 1, 1])
    s.close()


def _self_play(address, doorbell, steps=60):
    out = {}
    with uavsim.Client(address) as c:
        s = c.create_session("intercept", num_worlds=4, seed=9)
        agents = {role: s.join(role) for role in ("evader", "interceptor")}

        def fly(role):
            agent = agents[role]
            if doorbell:
                assert agent.share_results() and agent.uses_doorbell
            rng = np.random.default_rng(len(role))
            seen = [agent.reset().observations]
            for _ in range(steps):
                r = agent.step(rng.uniform(0.2, 0.9, (4, 2)))
                seen += [r.observations, r.rewards, r.dt_min, r.outcome]
            out[role] = seen

        threads = [threading.Thread(target=fly, args=(role,)) for role in agents]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        s.close()
    return out


def test_two_agents_step_one_session_through_their_doorbells(address):
    net, bell = _self_play(address, False), _self_play(address, True)
    assert set(bell) == {"evader", "interceptor"}
    for role in net:
        for a, b in zip(net[role], bell[role], strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_closed_doorbell_leaves_steps_on_grpc(client):
    s, agent = _agent(client, n=2)
    agent.reset()
    agent._doorbell.close()
    assert not agent.uses_doorbell and agent.shares_results
    r = agent.step(np.full((2, 2), 0.5))
    np.testing.assert_array_equal(r.episode_steps, [1, 1])
    s.close()


def test_an_unreachable_doorbell_leaves_steps_on_grpc(client, monkeypatch):
    def unreachable(*args, **kwargs):
        raise OSError("another network namespace")

    monkeypatch.setattr(shared_module.Doorbell, "__init__", unreachable)
    s = client.create_session("fly_to_point", num_worlds=2, seed=1)
    agent = s.join("evader")
    assert agent.share_results()
    assert agent.shares_results and not agent.uses_doorbell
    agent.reset()
    assert agent.step(np.full((2, 2), 0.5)).observations.shape == (2, 13)
    s.close()


def test_the_single_env_steps_through_the_doorbell_by_default(address):
    import gymnasium

    episodes = []
    for shm in (False, True):
        env = gymnasium.make("uavsim/FlyToPoint-v0", address=address, seed=6, shared_memory=shm)
        inner = env.unwrapped
        assert inner.shares_results == shm and inner.agent.uses_doorbell == shm
        rng = np.random.default_rng(1)
        out = [env.reset(seed=6)[0]]
        for _ in range(80):
            o, r, te, tr, info = env.step(rng.uniform(0.3, 0.9, 2))
            out += [o, np.asarray([r, te, tr, info["dt_min"]])]
            if te or tr:
                out.append(env.reset()[0])
        env.close()
        episodes.append(out)
    for a, b in zip(*episodes, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_torchrl_env_shares_by_default(address):
    pytest.importorskip("torchrl")
    from uavsim.torchrl import UavEnv

    env = UavEnv(address, num_envs=4, seed=2)
    try:
        assert env.shares_results and env._agent.uses_doorbell
        td = env.rand_step(env.reset())
        assert td["next", "observation"].shape == (4, 13)
    finally:
        env.close()


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_forked_child_cannot_ring_the_parents_doorbell(client):
    s, agent = _agent(client, n=2)
    agent.reset()
    pid = os.fork()
    if pid == 0:  # the child: the parent's socket must not be used from here
        code = 1
        try:
            agent.step(np.full((2, 2), 0.5))
        except RuntimeError as exc:
            code = 0 if "os.fork" in str(exc) else 2
        except BaseException:
            code = 3
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    # The parent's doorbell is untouched: the next step is the first.
    np.testing.assert_array_equal(agent.step(np.full((2, 2), 0.5)).episode_steps, [1, 1])
    s.close()
