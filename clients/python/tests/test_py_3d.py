"""The 3-D world from Python: ``uavsim/FlyToPoint3D-v0`` and its vector env
have 27 observations and 4 rotor commands, pass gymnasium's checker, render
in the vertical plane through the UAV and D, and step; ``uavsim/Evade3D-v0``
shows its interceptor; torchrl's ``UavEnv(dimensions=3)`` passes its spec
check; ``uavsim/Intercept3D-v0`` passes gymnasium's checker against the server's pilot,
and the PettingZoo env with ``dimensions=3`` passes PettingZoo's API test with both
quadrotors learning, as torchrl's multi-agent env passes its spec check; the plane view of a hand-built observation has the 2-D layout's values."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uavsim.envs3d import FlyToPoint3DEnv
from uavsim.render import TARGET, plane_view


def test_the_3d_id_has_27_observations_and_4_actions(address):
    env = gym.make("uavsim/FlyToPoint3D-v0", address=address, seed=3)
    try:
        assert env.observation_space.shape == (27,) and env.action_space.shape == (4,)
        assert env.unwrapped.spec_info.dimensions == 3
        obs, _ = env.reset(seed=3)
        assert obs.shape == (27,) and env.observation_space.contains(obs)
        # The direction of gravity in the body frame is a unit vector.
        assert np.linalg.norm(obs[4:7]) == pytest.approx(1.0)
        total, done = 0.0, False
        for _ in range(50):
            obs, reward, term, trunc, _ = env.step(np.array([0.6, 0.6, 0.6, 0.6]))
            total += reward
            done = term or trunc
            if done:
                break
        assert np.isfinite(total) and env.observation_space.contains(obs)
    finally:
        env.close()


def test_the_env_checker_passes_in_3d_with_rendering(address):
    env = FlyToPoint3DEnv(address, render_mode="rgb_array")
    try:
        check_env(env, skip_render_check=False)
        env.reset(seed=1)
        first = env.render()
        for _ in range(40):
            env.step(np.array([0.7, 0.55, 0.55, 0.7]))
        later = env.render()
        assert first.shape == (480, 640, 3) and not np.array_equal(first, later)
        assert np.all(later == np.array(TARGET, dtype=np.uint8), axis=-1).sum() > 10
    finally:
        env.close()


def test_the_3d_vector_env_steps_every_world(address):
    envs = gym.make_vec("uavsim/FlyToPoint3D-v0", num_envs=4, address=address, seed=5)
    try:
        obs, _ = envs.reset(seed=5)
        assert obs.shape == (4, 27) and envs.single_action_space.shape == (4,)
        obs2, rewards, term, trunc, _ = envs.step(np.full((4, 4), 0.6))
        assert obs2.shape == (4, 27) and rewards.shape == (4,)
        assert not np.array_equal(obs, obs2)
    finally:
        envs.close()


def test_torchrl_env_specs_pass_in_3d(address):
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    from uavsim.torchrl import UavEnv

    env = UavEnv(address, "fly_to_point", num_envs=2, dimensions=3, seed=1)
    try:
        assert env.action_spec.shape[-1] == 4
        check_env_specs(env, break_when_any_done="both")
    finally:
        env.close()


def test_the_3d_intercept_id_passes_the_checker(address):
    env = gym.make("uavsim/Intercept3D-v0", address=address, seed=6)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, _ = env.reset(seed=6)
        assert obs.shape == (27,) and env.action_space.shape == (4,)
        # The evader sees the interceptor's quadrotor, and the pilot flies it.
        assert obs[19] > 0.0 and np.linalg.norm(obs[20:23]) == pytest.approx(1.0)
        first = obs[19]
        for _ in range(40):
            obs, _, term, trunc, _ = env.step(np.full(4, 0.5837))
            if term or trunc:
                break
        assert obs[19] != first
    finally:
        env.close()


def test_torchrl_multi_agent_specs_pass_in_3d(address):
    pytest.importorskip("torchrl")
    from torchrl.envs.utils import check_env_specs

    from uavsim.torchrl import UavMultiAgentEnv

    env = UavMultiAgentEnv(address, num_envs=2, dimensions=3, seed=4)
    try:
        assert env.action_spec["interceptor", "action"].shape[-1] == 4
        check_env_specs(env, break_when_any_done="both")
    finally:
        env.close()


def test_pettingzoo_in_3d_passes_the_api_test(address):
    from pettingzoo.test import parallel_api_test

    import uavsim.pettingzoo

    env = uavsim.pettingzoo.parallel_env(address=address, seed=2, dimensions=3)
    try:
        assert all(env.action_space(a).shape == (4,) for a in env.possible_agents)
        assert all(env.observation_space(a).shape == (27,) for a in env.possible_agents)
        parallel_api_test(env, num_cycles=300)
    finally:
        env.close()


def test_the_3d_evade_id_shows_the_interceptor(address):
    env = gym.make("uavsim/Evade3D-v0", address=address, seed=4, render_mode="rgb_array")
    try:
        obs, _ = env.reset(seed=4)
        assert obs.shape == (27,) and obs[19] >= 200.0  # L_M: it spawns at least 200 m away
        assert obs[23] > 0.0 and np.linalg.norm(obs[20:23]) == pytest.approx(1.0)
        # The plane view keeps the interceptor's distance when it lies in that plane, and
        # never reports it nearer than it is.
        assert 0.0 < plane_view(obs)[9] <= obs[19] + 1e-9
        assert env.render().shape == (480, 640, 3)
    finally:
        env.close()


def test_plane_view_of_a_level_uav_with_d_ahead_and_above():
    # Level, at rest, D 50 m away along (0.6, 0, 0.8) in the body frame,
    # v_D 3 m/s along the body's x.
    obs = np.zeros(27)
    obs[0] = 100.0
    obs[4:7] = [0.0, 0.0, -1.0]
    obs[11], obs[12:15] = 50.0, [0.6, 0.0, 0.8]
    obs[15], obs[16:19] = 3.0, [1.0, 0.0, 0.0]
    v = plane_view(obs)
    los = math.atan2(0.8, 0.6)
    assert v[0] == 100.0 and v[3] == pytest.approx(0.0) and v[4] == 0.0
    assert v[5] == pytest.approx(50.0) and v[6] == pytest.approx(3.0)
    assert v[7] == pytest.approx(los) and v[8] == pytest.approx(los)
    # Nose 0.3 rad up (gravity in the body frame: (-sin 0.3, 0, -cos 0.3)),
    # D level and dead ahead in the world (in the body frame: (cos 0.3, 0,
    # -sin 0.3)): the 2-D beta is +0.3 (thrust tilted back), phi_D -0.3.
    tilted = obs.copy()
    tilted[4:7] = [-math.sin(0.3), 0.0, -math.cos(0.3)]
    tilted[12:15] = [math.cos(0.3), 0.0, -math.sin(0.3)]
    w = plane_view(tilted)
    assert w[3] == pytest.approx(0.3) and w[7] == pytest.approx(-0.3)


def test_train_evaluate_and_plot_in_3d(uavsim_server, tmp_path):  # noqa: F811 - fixture from conftest
    """``python -m uavsim.train --dimensions 3`` learns on 27 observations and 4 actions,
    evaluate picks the dimensions up from the run and records the server's world states, and
    the trajectory plot draws the flight from them."""
    pytest.importorskip("torchrl")
    pytest.importorskip("matplotlib")
    from _train_helpers import SHORT, train_small

    from uavsim import evaluate, plot

    out, summary = train_small(
        tmp_path, uavsim_server.address, "--algo", "td3", "--scenario", "fly_to_point", "--dimensions", "3"
    )
    assert summary["frames"] >= 2500
    npz = tmp_path / "traj.npz"
    args = ["--address", uavsim_server.address, "--checkpoint", str(out / "policy_evader.pt"), "--episodes", "4"]
    args += [
        "--seed",
        "1",
        "--trajectories",
        str(npz),
        "--num-trajectories",
        "1",
        "--json",
        str(tmp_path / "r.json"),
        *SHORT,
    ]
    assert evaluate.main(args) == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["dimensions"] == 3 and rep["policy"]["episodes"] == 4 and "pilot" not in rep
    # The recorded world states are where the observations say: the distance to D is L_D.
    data = np.load(npz)
    names = [str(x) for x in data["state_names"]]
    states, obs = data["policy_states"][0], data["policy_evader_obs"][0]
    n = int(data["policy_length"][0]) + 1
    col = {k: states[:n, names.index(k)] for k in names}
    gap = np.stack([col[f"target_{a}"] - col[f"evader_{a}"] for a in "xyh"], axis=1)
    assert np.allclose(np.linalg.norm(gap, axis=1), obs[:n, 11], rtol=1e-5)
    assert np.allclose(col["evader_h"], obs[:n, 0], rtol=1e-5)
    pngs = plot.trajectory_plots(npz, tmp_path / "fig")
    assert len(pngs) == 1 and pngs[0].stat().st_size > 5_000


def test_self_play_trains_and_evaluates_in_3d(uavsim_server, tmp_path):  # noqa: F811 - fixture from conftest
    """``--self-play single --scenario intercept --dimensions 3`` trains both quadrotors in
    one session, and evaluate flies the evader against the trained interceptor."""
    pytest.importorskip("torchrl")
    from _train_helpers import SHORT, train_small

    from uavsim import evaluate

    out, summary = train_small(
        tmp_path,
        uavsim_server.address,
        *("--algo", "td3", "--scenario", "intercept", "--self-play", "single", "--dimensions", "3"),
    )
    assert summary["frames"] >= 2500
    args = ["--address", uavsim_server.address, "--checkpoint", str(out / "policy_evader.pt")]
    args += ["--opponent-checkpoint", str(out / "policy_interceptor.pt"), "--episodes", "3", "--seed", "2"]
    args += ["--json", str(tmp_path / "r.json"), *SHORT]
    assert evaluate.main(args) == 0
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["dimensions"] == 3 and rep["policy"]["episodes"] == 3
