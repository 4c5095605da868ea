"""The numpy baseline (bench/numpy_env.py) flies the server's world.

Starts a uavsim server (``uavsim.testing.running_server``: ``$UAVSIM_SERVER_BIN`` or
``target/{release,debug}/uavsim-server``), resets fly_to_point worlds, rebuilds
each world's state in the numpy env from the server's initial observation
(H, omega, alpha, beta, |v|, L_D, |v_D|, phi_D, gamma_D: the state up to a
horizontal translation) and steps both with the same actions, comparing
observations, rewards, dt_min and episode ends step by step.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import uavsim  # noqa: E402
from numpy_env import NumpyFlyToPointEnv, wrap_angle  # noqa: E402
from uavsim.testing import running_server  # noqa: E402

STEPS = 300
# dt_min is exact up to the stopping rule of its iterations: the port stops its
# Newton iteration on the speed bound at a 1e-8 relative step (within 2e-8 of
# exact, as sim/src/bezier.rs at the time of writing); the server may be more
# exact. So dt_min is compared to 1e-7 relative and a reward (a difference of
# two dt_min) to 1e-7 of the dt_min it comes from. The physics (RK4 on the same
# equations) is compared to 1e-7 relative (it agrees to about 1e-12).
DT_REL = 1e-7
# Angles compared modulo 2 pi (alpha, beta, phi_D, gamma_D).
ANGLES = [2, 3, 7, 8]


@pytest.fixture(scope="module")
def address():
    with running_server() as server:
        yield server.address


def _pilot(env: NumpyFlyToPointEnv) -> np.ndarray:
    """A PD pilot on the numpy twin's state: tilt the thrust towards the target."""
    x, h, vx, vy, beta, omega = env.y
    ex, ey = env.target_pos[0] - x, env.target_pos[1] - h
    ax = np.clip(0.15 * ex - 0.8 * vx, -6.0, 6.0)
    ay = np.clip(0.15 * ey - 0.8 * vy, -6.0, 6.0) + 9.80665
    beta_des = np.arctan2(-ax, ay)
    total = np.hypot(ax, ay) * 5.0 / 42.0  # a1 + a2 at sea-level thrust
    diff = np.clip(2.0 * (beta_des - beta) - 0.8 * omega, -0.3, 0.3)
    return np.clip([0.5 * (total - diff), 0.5 * (total + diff)], 0.0, 1.0)


def _policy(kind: str, rng: np.random.Generator, k: int, env: NumpyFlyToPointEnv) -> np.ndarray:
    if kind == "pilot":
        return _pilot(env)
    if kind == "hover":
        return np.clip(0.59 + 0.04 * rng.standard_normal(2), 0.0, 1.0)
    if kind == "random":
        return rng.uniform(0.0, 1.0, 2)
    if kind == "spin":  # spins up past 20 rad/s after ~24 steps: terminated, -100
        return np.array([0.0, 1.0])
    if kind == "climb":  # full thrust, wobbling
        return np.array([1.0, 0.97]) if (k // 10) % 2 else np.array([0.97, 1.0])
    if kind == "fall":  # idle rotors: falls out of the arena (H < 0) from low heights
        return np.array([0.0, 0.0])
    raise ValueError(kind)


def _compare(a: np.ndarray, b: np.ndarray, what: str, step: int, world: int):
    d = a - b
    for i in ANGLES:
        d[i] = wrap_angle(d[i])
    scale = np.maximum(1.0, np.abs(b))
    err = np.abs(d) / scale
    assert np.all(err < 1e-7), f"world {world} step {step}: {what} differ: server {b}, numpy {a}, rel err {err}"


@pytest.mark.parametrize(
    "settings",
    [
        {},  # the default arena: the speed bound of dt_min binds
        # start and target close: the acceleration quartics of dt_min bind, and arrivals happen
        {"spawn.x": {"min": -40.0, "max": 40.0}, "spawn.h": {"min": 1000.0, "max": 1060.0}},
        # start low: the idle-rotor world falls out of the arena
        {"spawn.h": {"min": 0.0, "max": 40.0}},
    ],
    ids=["default", "near-target", "low"],
)
def test_numpy_env_matches_server(address, settings):
    kinds = ["hover", "random", "spin", "climb", "fall", "pilot", "pilot", "pilot"]
    n = len(kinds)
    rng = np.random.default_rng(7)
    outcomes = set()
    with uavsim.Client(address) as client:
        with client.create_session(
            "fly_to_point", num_worlds=n, seed=11, settings=settings, autoreset="disabled"
        ) as sess:
            agent = sess.join("evader")
            obs0, dt0 = agent.reset()
            envs = []
            for i in range(n):
                env = NumpyFlyToPointEnv()
                o, info = env.reset(options={"observation": obs0[i]})
                _compare(o, obs0[i], "initial observations", 0, i)
                assert abs(info["dt_min"] - dt0[i]) <= DT_REL * max(1.0, dt0[i]), (info["dt_min"], dt0[i])
                envs.append(env)
            prev_dt = np.array(dt0, dtype=np.float64)
            max_err = [0.0, 0.0]
            for k in range(1, STEPS + 1):
                acts = np.stack([_policy(kinds[i], rng, k, envs[i]) for i in range(n)])
                res = agent.step(acts)
                ended = np.zeros(n, dtype=bool)
                for i in range(n):
                    o, r, term, trunc, info = envs[i].step(acts[i])
                    _compare(o, res.observations[i], "observations", k, i)
                    tol = DT_REL * max(1.0, prev_dt[i], res.dt_min[i])
                    assert abs(r - res.rewards[i]) <= tol, (
                        f"world {i} step {k}: reward server {res.rewards[i]} numpy {r}"
                    )
                    assert abs(info["dt_min"] - res.dt_min[i]) <= DT_REL * max(1.0, res.dt_min[i]), (
                        f"world {i} step {k}: dt_min server {res.dt_min[i]} numpy {info['dt_min']}"
                    )
                    max_err[0] = max(max_err[0], float(np.max(np.abs(o[:2] - res.observations[i][:2]))))
                    max_err[1] = max(max_err[1], abs(r - res.rewards[i]))
                    assert (term, trunc) == (bool(res.terminated[i]), bool(res.truncated[i])), (i, k, info)
                    assert info["outcome"] == int(res.outcome[i])
                    if term or trunc:
                        outcomes.add(info["outcome"])
                        ended[i] = True
                prev_dt = np.array(res.dt_min, dtype=np.float64)
                if ended.any():
                    # autoreset is disabled: reset the ended worlds on the server and
                    # restart their numpy twins from the new initial observations
                    obs_r, dt_r = agent.reset(mask=ended)
                    for i in np.flatnonzero(ended):
                        o, info = envs[i].reset(options={"observation": obs_r[i]})
                        prev_dt[i] = dt_r[i]
                        _compare(o, obs_r[i], "initial observations", k, i)
                        assert abs(info["dt_min"] - dt_r[i]) <= DT_REL * max(1.0, dt_r[i])
    # the spin world always ends by spinning; the low start crashes; arrivals near the target
    assert 4 in outcomes
    if "spawn.h" in settings and "spawn.x" not in settings:
        assert 3 in outcomes, outcomes
    print("outcomes", sorted(outcomes), "max |dH|,|domega|", max_err[0], "max |dreward|", max_err[1])
