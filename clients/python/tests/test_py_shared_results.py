"""Step results through shared memory (``Agent.share_results``, the vector
env's default on one host), with the steps sent over gRPC or through the
server's doorbell, are the network's results to the bit, over both
transports and every autoreset mode; a region that cannot be opened leaves
the agent on the network."""

import gymnasium
import numpy as np
import pytest

import uavsim
from uavsim.client import shared as shared_module

TRANSPORTS = ("grpcio", "native")


def _run(address, transport, autoreset, share, steps=200, n=32):
    rng = np.random.default_rng(3)
    out = []
    with uavsim.Client(address, transport=transport) as c:
        with c.create_session("evade", num_worlds=n, seed=5, autoreset=autoreset) as s:
            agent = s.join("evader")
            if share:
                assert agent.share_results(doorbell=share == "doorbell")
            assert agent.shares_results == bool(share)
            assert agent.uses_doorbell == (share == "doorbell")
            out.append(agent.reset().observations)
            for _ in range(steps):
                r = agent.step(rng.uniform(0.3, 0.9, (n, 2)))
                out += [r.observations, r.rewards, r.terminated, r.truncated, r.dt_min, r.outcome]
                out += [r.reset, r.episode_steps, np.asarray(r.tick)]
                if r.final_observations is not None:
                    out += [r.final_observations, r.final_dt_min]
            if autoreset == "disabled":
                return out
    return out


@pytest.mark.parametrize("transport", TRANSPORTS)
@pytest.mark.parametrize("autoreset", ["next_step", "same_step"])
@pytest.mark.parametrize("share", ["region", "doorbell"])
def test_shared_results_equal_network_results(address, transport, autoreset, share):
    net = _run(address, transport, autoreset, share=None)
    shm = _run(address, transport, autoreset, share=share)
    assert len(net) == len(shm)
    for a, b in zip(net, shm):
        np.testing.assert_array_equal(a, b)


def test_results_do_not_alias_the_region(address):
    with uavsim.Client(address) as c:
        with c.create_session("fly_to_point", num_worlds=8, seed=1) as s:
            agent = s.join("evader")
            assert agent.share_results()
            agent.reset()
            first = agent.step(np.full((8, 2), 0.9))
            kept = first.observations.copy()
            agent.step(np.full((8, 2), 0.1))
            np.testing.assert_array_equal(first.observations, kept)


def test_vector_env_shares_by_default_and_matches(address):
    results = []
    for shm in (False, True):
        env = gymnasium.make_vec("uavsim/FlyToPoint-v0", num_envs=16, address=address, seed=2, shared_memory=shm)
        assert env.shares_results == shm
        rng = np.random.default_rng(0)
        out = [env.reset(seed=2)[0]]
        for _ in range(100):
            o, r, te, tr, info = env.step(rng.uniform(0.4, 0.8, (16, 2)))
            out += [o, r, te, tr, info["dt_min"]]
        env.close()
        results.append(out)
    for a, b in zip(*results):
        np.testing.assert_array_equal(a, b)
    env = gymnasium.make_vec("uavsim/FlyToPoint-v0", num_envs=4, address=address)
    assert env.shares_results
    env.close()


def test_unopenable_region_falls_back_to_the_network(address, monkeypatch):
    def refuse(*args, **kwargs):
        raise OSError("another host")

    monkeypatch.setattr(shared_module.SharedRegion, "__init__", refuse)
    with uavsim.Client(address) as c:
        with c.create_session("fly_to_point", num_worlds=4, seed=1) as s:
            agent = s.join("evader")
            assert agent.share_results() is False
            assert not agent.shares_results
            agent.reset()
            r = agent.step(np.full((4, 2), 0.6))
            assert r.observations.shape == (4, 13)


def test_results_are_copies_and_leave_unmaps_the_region(address):
    with uavsim.Client(address) as c:
        with c.create_session("fly_to_point", num_worlds=8, seed=1) as s:
            agent = s.join("evader")
            assert agent.share_results()
            agent.reset()
            res = agent.step(np.full((8, 2), 0.5))
            region, tick = agent._shared, res.tick
            # The arrays own their memory; the region's views stay inside it.
            assert res.observations.base is None and res.rewards.flags.owndata
            assert res.observations.dtype == np.float64 and res.episode_steps.dtype == np.uint32
            with pytest.raises(RuntimeError, match="holds tick"):
                region.step_result(tick + 1, 8, 13)
            agent.step(np.full((8, 2), 0.5))
            agent.leave()  # unmapping fails while any view of the map is alive
            assert not agent.shares_results and region._map is None
