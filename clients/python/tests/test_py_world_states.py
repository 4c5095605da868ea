"""``Agent.world_states()`` (GetWorldStates) over both transports: one row of 23 named values
per world, in agreement with the observations (height, distances to D and to the
interceptor, speeds), a 2-D world in the y = 0 plane, and NOT_FOUND once the agent left."""

import numpy as np
import pytest

import uavsim


@pytest.mark.parametrize("transport", ["grpcio", "native"])
def test_states_agree_with_the_observations(address, transport):
    with uavsim.Client(address, transport=transport) as c:
        with c.create_session("evade", num_worlds=3, seed=5) as s:
            agent = s.join("evader")
            obs, _ = agent.reset()
            for _ in range(20):
                st = agent.world_states()
                assert st.states.shape == (3, 23) and st.tick == agent.last_tick
                a, d, m = st.vector("evader"), st.vector("target"), st.vector("opponent")
                assert np.allclose(st["evader_h"], obs[:, 0])
                assert np.allclose(np.linalg.norm(st.vector("evader", "v"), axis=1), obs[:, 4])
                assert np.allclose(np.linalg.norm(d - a, axis=1), obs[:, 5])
                assert np.allclose(np.linalg.norm(m - a, axis=1), obs[:, 9])
                assert np.all(a[:, 1] == 0.0) and np.all(d[:, 1] == 0.0)
                obs = agent.step(np.full((3, 2), 0.6)).observations
            with pytest.raises(KeyError, match="no world state"):
                st["nothing"]
            agent.leave()
            with pytest.raises(uavsim.NotFound):
                agent.world_states()
