"""Replicas: one trainer spreads its worlds over two server processes, and the
episodes are bit-identical to those of a single server holding all worlds
(sessions created with consecutive ``first_world_index`` values)."""

import gymnasium as gym
import numpy as np

import uavsim
from uavsim.testing import running_server

N = 7
STEPS = 60


def _actions(t: int) -> np.ndarray:
    # Deterministic, varied actions that depend only on (world, step).
    w = np.arange(N)[:, None]
    k = np.arange(2)[None, :]
    return 0.56 + 0.05 * (((w * 13 + t + k) % 5) / 5.0)


def _rollout(addresses, seed: int):
    envs = gym.make_vec(
        "uavsim/Evade-v0",
        num_envs=N,
        vectorization_mode="vector_entry_point",
        address=addresses,
        # Short episodes so the rollout crosses autoresets.
        settings={"time_limit.factor": 0, "time_limit.margin": 1.0},
    )
    try:
        sizes = []
        for addr, sid in zip(addresses, envs.unwrapped.session_ids):
            with uavsim.Client(addr) as c:
                sizes.append(c.get_session(sid).spec.num_worlds)
        obs, _ = envs.reset(seed=seed)
        trace = [obs.copy()]
        for t in range(STEPS):
            obs, rew, term, trunc, info = envs.step(_actions(t))
            trace += [obs.copy(), rew.copy(), term.copy(), trunc.copy(), info["dt_min"].copy()]
        return trace, sizes
    finally:
        envs.close()


def test_worlds_spread_over_two_servers_replay_one_server():
    with running_server() as a, running_server() as b:
        spread, sizes = _rollout([a.address, b.address], seed=5)
        # The worlds really are split: 4 on the first server, 3 on the second.
        assert sizes == [4, 3]
        single, _ = _rollout([a.address], seed=5)
    assert len(spread) == len(single)
    for x, y in zip(spread, single):
        np.testing.assert_array_equal(x, y)
    # Sanity: the comparison can fail (another seed differs).
    with running_server() as c:
        other, _ = _rollout([c.address], seed=6)
    assert not np.array_equal(other[0], single[0])


def test_sessions_report_their_first_world_index():
    with running_server() as a:
        with uavsim.Client(a.address) as c:
            with c.create_session("fly_to_point", num_worlds=2, seed=1, first_world_index=5) as s:
                shifted, _ = s.join().reset()
            with c.create_session("fly_to_point", num_worlds=7, seed=1) as whole:
                full, _ = whole.join().reset()
    np.testing.assert_array_equal(shifted, full[5:7])
