"""torchrl environments against a real server."""

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from torchrl.envs.utils import check_env_specs  # noqa: E402

from uavsim.torchrl import UavEnv, UavMultiAgentEnv  # noqa: E402


@pytest.mark.parametrize("scenario", ["fly_to_point", "evade", "intercept"])
def test_check_env_specs(address, scenario):
    env = UavEnv(address=address, scenario=scenario, num_envs=4, seed=1)
    try:
        assert env.batch_size == torch.Size([4])
        check_env_specs(env, break_when_any_done="both")
    finally:
        env.close()


def _spin_policy(td):
    n = td.batch_size[0]
    td["action"] = torch.tensor([[0.0, 1.0]]).expand(n, 2).clone()
    return td


def test_batched_rollout_with_partial_resets(address):
    env = UavEnv(address=address, scenario="fly_to_point", num_envs=6, seed=2)
    try:
        td = env.rollout(60, policy=_spin_policy, break_when_any_done=False)
        assert td.batch_size == torch.Size([6, 60])
        assert td["next", "observation"].shape == (6, 60, 13)
        done = td["next", "done"].squeeze(-1)
        assert done.any(dim=1).all(), "every world should have spun out within 60 steps"
        assert (td["next", "outcome"][td["next", "terminated"]] > 0).all()
        # the step after a done starts a new episode: its observation is a reset one
        w, t = [int(x) for x in done.nonzero()[0]]
        assert t + 1 < 60
        assert not torch.equal(td["observation"][w, t + 1], td["next", "observation"][w, t])
        assert torch.isfinite(td["next", "reward"]).all()
    finally:
        env.close()


def test_explicit_partial_reset_keeps_other_worlds(address):
    env = UavEnv(address=address, scenario="fly_to_point", num_envs=3, seed=3)
    try:
        td = env.reset()
        td["action"] = torch.full((3, 2), 0.6)
        td = env.step(td)
        nxt = td["next"].clone()
        nxt["_reset"] = torch.tensor([[False], [True], [False]])
        out = env.reset(nxt)
        assert torch.equal(out["observation"][[0, 2]], td["next", "observation"][[0, 2]])
        assert not torch.equal(out["observation"][1], td["next", "observation"][1])
    finally:
        env.close()


def test_set_seed_is_deterministic(address):
    env = UavEnv(address=address, scenario="evade", num_envs=2)
    try:
        env.set_seed(42)
        a = env.rollout(5, policy=_spin_policy)
        env.set_seed(42)
        b = env.rollout(5, policy=_spin_policy)
        assert torch.equal(a["next", "observation"], b["next", "observation"])
    finally:
        env.close()


def test_multi_agent_specs_and_rollout(address):
    env = UavMultiAgentEnv(address=address, num_envs=3, seed=4)
    try:
        assert env.group_map == {"evader": ["evader"], "interceptor": ["interceptor"]}
        check_env_specs(env, break_when_any_done="both")
        td = env.rollout(40, break_when_any_done=False)
        assert td.batch_size == torch.Size([3, 40])
        for g in ("evader", "interceptor"):
            assert td["next", g, "observation"].shape == (3, 40, 1, 13)
            assert td[g, "action"].shape == (3, 40, 1, 2)
            assert td["next", g, "reward"].shape == (3, 40, 1, 1)
            assert td["next", g, "done"].shape == (3, 40, 1, 1)
        assert td["next", "done"].shape == (3, 40, 1)
        assert not torch.equal(td["next", "evader", "observation"], td["next", "interceptor", "observation"])
    finally:
        env.close()


def test_multi_agent_partial_resets(address):
    env = UavMultiAgentEnv(address=address, num_envs=4, seed=6)

    def spin_both(td):
        for g in ("evader", "interceptor"):
            td[g, "action"] = torch.tensor([0.0, 1.0]).expand(4, 1, 2).clone()
        return td

    try:
        td = env.rollout(60, policy=spin_both, break_when_any_done=False)
        done = td["next", "done"].squeeze(-1)
        assert done.any(dim=1).all()
        assert torch.equal(
            td["next", "evader", "done"].squeeze(-1).squeeze(-1)
            | td["next", "interceptor", "done"].squeeze(-1).squeeze(-1),
            done,
        )
        w, t = [int(x) for x in done.nonzero()[0]]
        assert t + 1 < 60
        assert not torch.equal(td["evader", "observation"][w, t + 1], td["next", "evader", "observation"][w, t])
        assert (td["next", "outcome"][td["next", "done"]] > 0).all()
    finally:
        env.close()


def test_worlds_spread_over_two_addresses(address):
    env = UavEnv(address=[address, address], scenario="fly_to_point", num_envs=5, seed=1)
    try:
        assert env.batch_size == torch.Size([5])
        check_env_specs(env)
        td = env.rollout(30, policy=_spin_policy, break_when_any_done=False)
        assert td["next", "observation"].shape == (5, 30, 13)
        assert td["next", "done"].any()
    finally:
        env.close()
