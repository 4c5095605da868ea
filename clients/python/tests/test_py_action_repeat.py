"""Action repeat: a session made with ``action_repeat=k`` steps k control periods per call,
the envs and the trainer pass it through, and evaluate flies a policy with its run's k."""

import json

import numpy as np
import pytest
from _train_helpers import train_small

from uavsim import Client, UavsimError


def _session(client, k, seed=5):
    return client.create_session("fly_to_point", num_worlds=3, seed=seed, autoreset="disabled", action_repeat=k)


def test_one_step_of_k_is_k_steps_of_one(client):
    acts = np.array([[0.62, 0.6], [0.55, 0.57], [0.6, 0.61]])
    with _session(client, 4) as held, _session(client, 1) as single:
        assert held.spec.action_repeat == 4 and single.spec.action_repeat == 1
        a4, a1 = held.join("evader"), single.join("evader")
        a4.reset()
        a1.reset()
        for _ in range(3):
            r4 = a4.step(acts)
            total = np.zeros(3)
            for _ in range(4):
                r1 = a1.step(acts)
                total += r1.rewards
            np.testing.assert_array_equal(r4.observations, r1.observations)
            np.testing.assert_array_equal(r4.dt_min, r1.dt_min)
            np.testing.assert_array_equal(r4.rewards, total)
            np.testing.assert_array_equal(r4.episode_steps, r1.episode_steps)
        assert (r4.episode_steps == 12).all()


def test_more_than_100_periods_is_refused(client):
    with pytest.raises(UavsimError, match="action_repeat"):
        client.create_session("fly_to_point", num_worlds=1, action_repeat=101)


def test_envs_pass_it_through(address):
    torch = pytest.importorskip("torch")
    from uavsim.envs import UavEnv as GymEnv
    from uavsim.torchrl import UavEnv

    env = UavEnv(address=address, scenario="fly_to_point", num_envs=2, seed=1, action_repeat=3)
    try:
        assert env.spec_info.action_repeat == 3
        td = env.rollout(2, policy=lambda td: td.set("action", torch.full((2, 2), 0.6)))
        assert td.batch_size == torch.Size([2, 2])
    finally:
        env.close()
    gym_env = GymEnv(address=address, scenario="fly_to_point", seed=1, action_repeat=2)
    try:
        gym_env.reset()
        gym_env.step(np.array([0.6, 0.6], dtype=np.float32))
        assert gym_env.spec_info.action_repeat == 2
    finally:
        gym_env.close()


def test_trainer_records_it_and_evaluate_uses_it(tmp_path, address, monkeypatch):
    pytest.importorskip("torch")
    from uavsim.rl import evaluate as rl_evaluate

    out, summary = train_small(tmp_path, address, "--algo", "td3", "--scenario", "fly_to_point", "--action-repeat", "2")
    assert json.loads((out / "config.json").read_text())["action_repeat"] == 2
    assert summary["frames"] >= 2500
    seen = []
    real = rl_evaluate.run_episodes

    def spy(*args, **kwargs):
        seen.append(kwargs.get("action_repeat", 1))
        return real(*args, **kwargs)

    monkeypatch.setattr(rl_evaluate, "run_episodes", spy)
    rl_evaluate.main(
        ["--address", address, "--checkpoint", str(out / "policy_evader.pt"), "--episodes", "2", "--max-steps", "3"]
    )
    # The policy decides every 2 periods, as trained; the pilot every period.
    assert seen == [2, 1]


def test_a_joined_session_keeps_its_creators_repeat(address):
    with Client(address) as c:
        with c.create_session("intercept", num_worlds=1, seed=2, action_repeat=7) as s:
            with Client(address) as other:
                joined = other.join(s.join_ticket, "interceptor")
                assert joined.spec.action_repeat == 7
