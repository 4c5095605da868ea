"""gymnasium's AsyncVectorEnv, whose workers are forked after the parent has made and used a
client of its own, steps uavsim envs over either transport without a hang."""

import gymnasium
import numpy as np
import pytest

import uavsim
from uavsim.testing import HOVER

#: Seconds any one reset or step of the vector env may take before the test calls it a hang.
WAIT = 60.0


@pytest.mark.parametrize("transport", ["grpcio", "native"])
def test_forked_workers_step_their_own_sessions(address, transport, monkeypatch):
    monkeypatch.setenv("UAVSIM_TRANSPORT", transport)
    with uavsim.Client(address) as parent:  # its threads and connection exist at the fork
        assert parent.transport == transport
        parent.server_info()
        envs = gymnasium.make_vec(
            "uavsim/FlyToPoint-v0",
            num_envs=2,
            vectorization_mode="async",
            vector_kwargs={"context": "fork"},
            address=address,
        )
        try:
            envs.reset_async(seed=[1, 2])
            obs, _ = envs.reset_wait(timeout=WAIT)
            assert obs.shape == (2, 13)
            assert not np.array_equal(obs[0], obs[1])  # two seeds, two sessions
            for _ in range(5):
                envs.step_async(np.array([HOVER, HOVER], dtype=np.float32))
                obs, reward, terminated, truncated, _ = envs.step_wait(timeout=WAIT)
            assert np.isfinite(obs).all() and np.isfinite(reward).all()
        finally:
            envs.close(terminate=True)
        parent.server_info()  # the parent's own connection survived its children
