"""Rendering: ``render_mode="rgb_array"`` gives uint8 frames on every id and
in the vector env; the picture is rebuilt from observations with the right
geometry (the target D stays put, each UAV moves by its own velocity);
``RecordVideo`` writes an mp4; ``"human"`` without a display warns and
steps as usual (so env checkers that make every mode pass headless)."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uavsim.envs import EvadeEnv
from uavsim.pilot import Pilot
from uavsim.render import TARGET, Renderer, world_points

IDS = ["uavsim/FlyToPoint-v0", "uavsim/Evade-v0", "uavsim/Intercept-v0"]


def fly(env, steps, role="evader"):
    """Fly the baseline pilot for ``steps`` steps; returns the raw observations."""
    pilot = Pilot(env.unwrapped.spec_info.config_json)
    obs, _ = env.reset(seed=2)
    seen = [obs]
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(pilot.act_as(role, obs)[0])
        seen.append(obs)
        if term or trunc:
            break
    return np.array(seen)


@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_frames_change_as_the_world_steps(address, env_id):
    env = gym.make(env_id, address=address, seed=1, render_mode="rgb_array")
    try:
        env.reset(seed=1)
        first = env.render()
        assert first.shape == (480, 640, 3) and first.dtype == np.uint8
        for _ in range(40):
            env.step(np.array([0.62, 0.6]))
        later = env.render()
        assert later.shape == first.shape and not np.array_equal(first, later)
        # D's marker is drawn in its colour.
        assert np.all(later == np.array(TARGET, dtype=np.uint8), axis=-1).sum() > 10
        assert env.metadata["render_fps"] == pytest.approx(20.0)
    finally:
        env.close()


def test_the_env_checker_passes_with_rendering(address):
    # Built directly (no spec), so the checker tries this env's own mode and
    # not "human", which needs a display.
    env = EvadeEnv(address, render_mode="rgb_array")
    try:
        check_env(env, skip_render_check=False)
    finally:
        env.close()


def test_geometry_d_stays_put_and_each_uav_moves_by_its_velocity(address):
    env = gym.make("uavsim/Evade-v0", address=address, seed=4)
    try:
        raw = fly(env, 300)
        period = env.unwrapped.spec_info.config["control_period"]
    finally:
        env.close()
    # The evader's frame puts D at x = 0; its height must not change either.
    pts = []
    for o in raw:
        los = o[7] + o[3]
        pts.append(world_points(o, -o[5] * math.cos(los)))
    d = np.array([p["D"] for p in pts])
    assert np.abs(d - d[0]).max() < 1e-6
    # Positions advance by the trapezoid of their velocities (RK4 inside a
    # period: the error is second order in the period, well under 5 cm here).
    for key, vel in (("A", "vA"), ("M", "vM")):
        x = np.array([p[key] for p in pts])
        v = np.array([p[vel] for p in pts])
        predicted = x[:-1] + 0.5 * (v[:-1] + v[1:]) * period
        assert np.abs(predicted - x[1:]).max() < 0.05, key


def test_renderer_draws_without_a_session():
    cfg = {"arena": {"h": {"min": 0.0, "max": 3000.0}}, "control_period": 0.05}
    r = Renderer(cfg, role="interceptor", width=320, height=240)
    obs = np.array([1000.0, 0, 0, 0, 10.0, 300.0, 12.0, 0.3, 0.1, 300.0, 12.0, 0.3, 0.1])
    r.reset(obs, 20.0)
    for k in range(10):
        r.record(obs, [0.6, 0.6], 20.0 - k, 0, k + 1)
    assert r.frame().shape == (240, 320, 3)


def test_vector_env_renders_a_tuple_and_restarts_reset_worlds(address):
    envs = gym.make_vec(
        "uavsim/FlyToPoint-v0",
        num_envs=6,
        vectorization_mode="vector_entry_point",
        address=address,
        seed=3,
        render_mode="rgb_array",
        render_worlds=2,
    )
    try:
        envs.reset(seed=3)
        frames = envs.render()
        assert isinstance(frames, tuple) and len(frames) == 2
        assert all(f.shape == (480, 640, 3) for f in frames)
        # Worlds that crash (full thrust on one rotor) are reset by autoreset.
        for _ in range(120):
            envs.step(np.tile([1.0, 0.0], (6, 1)))
        assert len(envs.render()) == 2
    finally:
        envs.close()


def test_record_video_writes_an_mp4(address, tmp_path):
    env = gym.make("uavsim/FlyToPoint-v0", address=address, render_mode="rgb_array")
    env = gym.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda k: True, disable_logger=True)
    try:
        env.reset(seed=0)
        for _ in range(30):
            env.step(np.array([0.6, 0.6]))
    finally:
        env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_human_mode_without_a_display_says_so_and_still_steps(address, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.warns(UserWarning, match="no display"):
        env = gym.make("uavsim/FlyToPoint-v0", address=address, render_mode="human")
    try:
        env.reset(seed=0)
        env.step(np.array([0.6, 0.6]))
        assert env.render() is None
    finally:
        env.close()


def test_an_unknown_render_mode_is_refused(address):
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("uavsim/FlyToPoint-v0", address=address, render_mode="ansi")
