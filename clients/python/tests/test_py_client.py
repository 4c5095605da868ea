"""uavsim.Client against a real server."""

import time

import grpc
import numpy as np
import pytest

import uavsim
from uavsim.testing import HOVER, SPIN


def _actions(n, pair):
    return np.tile(np.asarray(pair, dtype=np.float64), (n, 1))


def test_server_info(client):
    info = client.server_info()
    assert info.protocol_version == uavsim.PROTOCOL_VERSION
    assert info.limits.max_worlds_per_session >= 1
    assert uavsim.Scenario.FLY_TO_POINT in info.scenarios


def test_create_join_reset_step_shapes(client):
    with client.create_session("fly_to_point", num_worlds=5, seed=3, label="py-shapes") as s:
        spec = s.spec
        assert spec.num_worlds == 5 and spec.observation_size == 13 and spec.action_size == 2
        ev = spec.role("evader")
        assert len(ev.observation.names) == 13 and ev.agent_controlled
        assert ev.action.low.tolist() == [0.0, 0.0] and ev.action.high.tolist() == [1.0, 1.0]
        agent = s.join("evader")
        obs, dt_min = agent.reset()
        assert obs.shape == (5, 13) and obs.dtype == np.float64 and obs.flags.writeable
        assert dt_min.shape == (5,) and np.all(np.isfinite(obs)) and np.all(dt_min > 0)
        res = agent.step(_actions(5, HOVER))
        assert isinstance(res, uavsim.StepResult)
        assert res.observations.shape == (5, 13) and res.rewards.shape == (5,)
        assert res.terminated.dtype == bool and res.truncated.dtype == bool
        assert res.outcome.dtype == np.uint8 and res.episode_steps.dtype == np.uint32
        assert res.episode_steps.tolist() == [1] * 5
        assert res.outcomes() == [uavsim.Outcome.RUNNING] * 5
        res2 = agent.step(_actions(5, HOVER))
        assert res2.tick == res.tick + 1 and res2.episode_steps.tolist() == [2] * 5
        info = s.info()
        assert info.label == "py-shapes" and uavsim.Role.EVADER in info.joined_roles
        assert any(x.session_id == s.session_id for x in client.list_sessions())
    with pytest.raises(uavsim.NotFound):
        client.get_session(s.session_id)


def test_rewards_telescope_to_dt_min_difference(client):
    with client.create_session("fly_to_point", num_worlds=4, seed=11) as s:
        agent = s.join()
        _, dt0 = agent.reset()
        total = np.zeros(4)
        for _ in range(10):
            res = agent.step(_actions(4, HOVER))
            assert not res.done.any()
            total += res.rewards
        np.testing.assert_allclose(total, dt0 - res.dt_min, rtol=1e-9, atol=1e-9)


def test_server_errors_carry_code_and_message(client):
    with pytest.raises(uavsim.NotFound) as e:
        client.join("no-such-session", "evader")
    assert e.value.code is grpc.StatusCode.NOT_FOUND and e.value.details
    with pytest.raises(uavsim.InvalidArgument) as e:
        client.create_session("fly_to_point", settings={"no.such.path": 1})
    assert "no.such.path" in e.value.details
    with client.create_session("fly_to_point", num_worlds=1) as s:
        s.join("evader")
        with pytest.raises(uavsim.AlreadyExists):
            s.join("evader")
        with pytest.raises(uavsim.InvalidArgument):
            s.join("interceptor")


def test_non_finite_actions_rejected_client_and_server_side(client):
    with client.create_session("fly_to_point", num_worlds=3, seed=1) as s:
        agent = s.join()
        agent.reset()
        bad = _actions(3, HOVER)
        bad[1, 0] = np.nan
        with pytest.raises(ValueError, match=r"actions\[1, 0\]: nan is not finite"):
            agent.step(bad)
        # bypassing the client check, the server rejects it and names the field
        with pytest.raises(uavsim.InvalidArgument) as e:
            agent.step(bad, validate=False)
        assert "actions" in e.value.details
        with pytest.raises(uavsim.InvalidArgument):
            agent.step(_actions(3, (0.5, 1.5)), validate=False)
        with pytest.raises(ValueError, match="outside"):
            agent.step(_actions(3, (0.5, 1.5)))
        # nothing advanced: the session is still usable
        res = agent.step(_actions(3, (0.5, 1.5)), clip=True)
        assert res.episode_steps.tolist() == [1, 1, 1]


def test_dead_server_mid_session_raises_unavailable():
    from uavsim.testing import running_server

    with running_server() as srv:
        c = uavsim.Client(srv.address)
        s = c.create_session("fly_to_point", num_worlds=2, seed=0)
        agent = s.join()
        agent.reset()
    t0 = time.monotonic()
    with pytest.raises(uavsim.Unavailable) as e:
        agent.step(_actions(2, HOVER))
    assert time.monotonic() - t0 < 10.0
    assert srv.address in str(e.value)
    c.close()


def _trajectory(client, seed, n=4, steps=40, pair=HOVER):
    with client.create_session("evade", num_worlds=n, seed=seed) as s:
        agent = s.join()
        obs, dt = agent.reset()
        out = [obs]
        rng = np.random.default_rng(0)
        for _ in range(steps):
            res = agent.step(rng.uniform(0.4, 0.8, size=(n, 2)))
            out.append(res.observations)
            out.append(res.rewards[:, None].repeat(13, 1))
        return np.stack(out)


def test_determinism_from_the_same_seed(client):
    a = _trajectory(client, 1234)
    b = _trajectory(client, 1234)
    c = _trajectory(client, 1235)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], c[0])


def test_reset_seed_restarts_episodes_and_mask_keeps_others(client):
    with client.create_session("fly_to_point", num_worlds=3, seed=5) as s:
        agent = s.join()
        first, _ = agent.reset(seed=77)
        second, _ = agent.reset()
        assert not np.array_equal(first, second)  # next episode
        again, _ = agent.reset(seed=77)
        np.testing.assert_array_equal(first, again)
        agent.step(_actions(3, HOVER))
        before = agent.step(_actions(3, HOVER)).observations
        obs, _ = agent.reset(mask=np.array([False, True, False]))
        np.testing.assert_array_equal(obs[[0, 2]], before[[0, 2]])
        assert not np.array_equal(obs[1], before[1])


@pytest.fixture(params=["grpcio", "native"])
def any_client(request, address):
    """A client on each transport (the stream tests run on both)."""
    with uavsim.Client(address, transport=request.param) as c:
        yield c


def test_stream_matches_unary_and_pipelines(any_client):
    client = any_client
    n, steps = 3, 30
    acts = np.random.default_rng(1).uniform(0.3, 0.9, size=(steps, n, 2))
    with client.create_session("fly_to_point", num_worlds=n, seed=9) as s:
        agent = s.join()
        agent.reset()
        unary = [agent.step(a) for a in acts]
    with client.create_session("fly_to_point", num_worlds=n, seed=9) as s:
        agent = s.join()
        with agent.stream() as st:
            r0 = st.reset()
            assert isinstance(r0, uavsim.ResetResult)
            for a in acts[:4]:  # four requests in flight at once
                st.send_step(a)
            assert st.in_flight == 4
            streamed = [st.recv() for _ in range(4)]
            for a in acts[4:]:
                streamed.append(st.step(a))
            # a rejected request gives an error and the stream stays open
            st.send_step(acts[0])
            st.send_reset(mask=np.ones(n, bool), seed=1)
            st.recv()
            st.recv()
    for u, v in zip(unary, streamed):
        np.testing.assert_array_equal(u.observations, v.observations)
        np.testing.assert_array_equal(u.rewards, v.rewards)
        assert u.episode_steps.tolist() == v.episode_steps.tolist()
    assert [v.tick for v in streamed] == sorted(v.tick for v in streamed)


def test_stream_error_response_keeps_stream_open(any_client):
    client = any_client
    with client.create_session("fly_to_point", num_worlds=2, seed=9) as s:
        agent = s.join()
        with agent.stream() as st:
            st.reset()
            bad = agent._step_request(_actions(2, HOVER))
            bad.actions = np.array([0.5, 2.0, 0.5, 0.5], "<f8").tobytes()
            st._send(step=bad)
            with pytest.raises(uavsim.InvalidArgument):
                st.recv()
            assert st.step(_actions(2, HOVER)).episode_steps.tolist() == [1, 1]


def _run_until_done(agent, n, max_steps=200):
    for _ in range(max_steps):
        res = agent.step(_actions(n, SPIN))
        if res.done.any():
            return res
    raise AssertionError("no episode ended while spinning")


def test_autoreset_next_step(client):
    with client.create_session("fly_to_point", num_worlds=2, seed=2, autoreset="next_step") as s:
        agent = s.join()
        agent.reset()
        end = _run_until_done(agent, 2)
        assert end.outcome[end.done].min() > 0
        nxt = agent.step(_actions(2, SPIN))
        assert nxt.reset[end.done].all() and not nxt.done[end.done].any()
        assert np.all(nxt.rewards[end.done] == 0.0)
        assert end.final_observations is None


def test_autoreset_same_step(client):
    with client.create_session("fly_to_point", num_worlds=2, seed=2, autoreset="same_step") as s:
        agent = s.join()
        agent.reset()
        end = _run_until_done(agent, 2)
        d = end.done
        assert end.reset[d].all() and end.final_observations is not None and end.final_dt_min is not None
        assert not np.array_equal(end.final_observations[d], end.observations[d])
        nxt = agent.step(_actions(2, HOVER))
        assert nxt.episode_steps[d].tolist() == [1] * int(d.sum())


def test_autoreset_disabled_requires_reset(client):
    with client.create_session("fly_to_point", num_worlds=2, seed=2, autoreset="disabled") as s:
        agent = s.join()
        agent.reset()
        end = _run_until_done(agent, 2)
        with pytest.raises(uavsim.FailedPrecondition):
            agent.step(_actions(2, SPIN))
        agent.reset(mask=end.done)
        assert agent.step(_actions(2, HOVER)).episode_steps[end.done].tolist() == [1] * int(end.done.sum())


def test_two_roles_from_one_process(client):
    with client.create_session("intercept", num_worlds=3, seed=4) as s:
        assert set(s.spec.agent_roles) == {uavsim.Role.EVADER, uavsim.Role.INTERCEPTOR}
        ev, ic = s.join("evader"), s.join("interceptor")
        r_ev, r_ic = uavsim.reset_together([ev, ic], seed=4)
        assert r_ev.observations.shape == r_ic.observations.shape == (3, 13)
        assert not np.array_equal(r_ev.observations, r_ic.observations)
        ticks = []
        for _ in range(20):
            a, b = uavsim.step_together([ev, ic], [_actions(3, HOVER), _actions(3, HOVER)])
            assert a.tick == b.tick
            np.testing.assert_array_equal(a.done, b.done)
            ticks.append(a.tick)
        assert ticks == list(range(ticks[0], ticks[0] + 20))
        # futures: both in flight, then gathered
        f1, f2 = ev.step_async(_actions(3, HOVER)), ic.step_async(_actions(3, HOVER))
        assert f1.result().tick == f2.result().tick == ticks[-1] + 1


def test_sharded_agent_concatenates_worlds(client):
    sessions = [client.create_session("fly_to_point", num_worlds=n, seed=1) for n in (2, 3)]
    try:
        sharded = uavsim.ShardedAgent([s.join() for s in sessions])
        assert sharded.num_worlds == 5
        obs, dt = sharded.reset(seed=8)
        assert obs.shape == (5, 13) and dt.shape == (5,)
        res = sharded.step(_actions(5, HOVER))
        assert res.observations.shape == (5, 13) and res.episode_steps.tolist() == [1] * 5
        obs2, _ = sharded.reset(mask=np.array([0, 0, 1, 0, 0], bool))
        np.testing.assert_array_equal(obs2[[0, 1, 3, 4]], res.observations[[0, 1, 3, 4]])
    finally:
        for s in sessions:
            s.close()


def test_settings_and_normalized_scaling(client):
    with client.create_session("fly_to_point", num_worlds=2, seed=6, settings={"dt_min.v_max": 30}) as s:
        assert s.spec.config["dt_min"]["v_max"] == 30
    with (
        client.create_session("fly_to_point", num_worlds=2, seed=6) as raw_s,
        client.create_session("fly_to_point", num_worlds=2, seed=6, observation_scaling="normalized") as norm_s,
    ):
        assert norm_s.spec.observation_scaling is uavsim.ObservationScaling.NORMALIZED
        scale = raw_s.spec.role("evader").observation.scale
        raw, _ = raw_s.join().reset()
        norm, _ = norm_s.join().reset()
        np.testing.assert_allclose(norm * scale, raw, rtol=1e-12, atol=1e-12)


def test_wrong_role_or_missing_address_is_a_value_error(address, monkeypatch):
    import gymnasium as gym

    with pytest.raises(ValueError, match="only the evader role"):
        gym.make("uavsim/FlyToPoint-v0", address=address, role="interceptor")
    monkeypatch.delenv("UAVSIM_ADDRESS", raising=False)
    with pytest.raises(ValueError, match="UAVSIM_ADDRESS"):
        gym.make("uavsim/FlyToPoint-v0")
