"""``uavsim.pilot`` runs the sim's own baseline pilot and Bezier curve: the
pilot's thrust follows the session's own UAV model and ISA air density, its
flights reach the target of a session with changed settings, and the curve
meets its boundary conditions."""

import math

import gymnasium as gym
import numpy as np
import pytest

from uavsim.pilot import Pilot, bezier_curve

G = 9.80665
RHO0, T0, LAPSE, K = 1.225, 288.15, 0.0065, 4.255876


def fmax(h, fmax0=42.0):
    """One rotor's thrust at height h: Fmax(0) cbrt(rho(H) / rho0), rho from ISA."""
    rho = RHO0 * (1.0 - LAPSE * h / T0) ** K
    return fmax0 * (rho / RHO0) ** (1.0 / 3.0)


def climb_row(h):
    """At rest and level at height h, the target 2 m straight up: the pilot
    asks for 1 m/s upwards, i.e. an acceleration of 1 m/s^2 (gain 1/s) plus g."""
    return np.array([h, 0, 0, 0, 0, 2.0, 0, math.pi / 2, 0, 0, 0, 0, 0], dtype=np.float64)


@pytest.mark.parametrize("mass,height", [(5.0, 1000.0), (6.0, 1000.0), (5.0, 3000.0)])
def test_climb_thrust_follows_the_model_of_the_settings(mass, height):
    pilot = Pilot({"uav": {"mass": mass}})
    a = pilot.act_as("evader", climb_row(height))
    want = mass * (G + 1.0) / (2.0 * fmax(height))
    assert a.shape == (1, 2)
    assert a[0, 0] == pytest.approx(want, rel=1e-9) and a[0, 1] == pytest.approx(want, rel=1e-9)


def test_the_guard_interceptor_flies_as_the_evader_and_the_pursuer_does_not():
    rng = np.random.default_rng(4)
    obs = np.tile(climb_row(1200.0), (64, 1))
    obs[:, 5] = rng.uniform(5.0, 900.0, 64)  # L_D
    obs[:, 7] = rng.uniform(-math.pi, math.pi, 64)  # phi_D
    obs[:, 9] = rng.uniform(50.0, 900.0, 64)  # L_M
    obs[:, 11] = rng.uniform(-math.pi, math.pi, 64)  # phi_M
    guard = Pilot({"intercept": {"objective": "guard", "arrival_penalty": 100}})
    paper = Pilot()
    assert np.array_equal(guard.act_as("interceptor", obs), paper.act(obs))
    assert not np.allclose(paper.act_as("interceptor", obs), paper.act(obs))
    assert np.all((paper.act_as("interceptor", obs) >= 0) & (paper.act_as("interceptor", obs) <= 1))


def test_bad_settings_and_shapes_are_refused():
    with pytest.raises(ValueError, match="uav.mass"):
        Pilot({"uav": {"mass": -1.0}})
    with pytest.raises(ValueError, match="arrival_penalty"):
        Pilot({"intercept": {"arrival_penalty": 100}})  # the paper's pursuit has none
    with pytest.raises(ValueError, match=r"\[N, 13\]"):
        Pilot().act_as("evader", np.zeros((3, 12)))
    with pytest.raises(ValueError):
        Pilot().act_as("nobody", np.zeros(13))


def test_bezier_curve_meets_its_boundary_conditions():
    a, va, d, vd, t = (
        np.array([-50.0, 900.0]),
        np.array([12.0, 3.0]),
        np.array([400.0, 1100.0]),
        np.array([0.0, -4.0]),
        30.0,
    )
    pts = bezier_curve(a, va, d, vd, t, n=1001)
    assert pts.shape == (1001, 2)
    assert np.allclose(pts[0], a) and np.allclose(pts[-1], d)
    # r'(tau) / T at the ends is the velocity there; tau steps are 1/1000.
    assert np.allclose((pts[1] - pts[0]) * 1000 / t, va, atol=0.05)
    assert np.allclose((pts[-1] - pts[-2]) * 1000 / t, vd, atol=0.05)
    # The midpoint of a cubic Bezier: (A + 3B + 3C + D) / 8.
    b, c = a + va * t / 3, d - vd * t / 3
    assert np.allclose(pts[500], (a + 3 * b + 3 * c + d) / 8)


def test_the_pilot_of_a_heavier_uav_reaches_its_target(address):
    env = gym.make(
        "uavsim/FlyToPoint-v0",
        address=address,
        seed=11,
        settings={"uav.mass": 6.0, "spawn.x.min": -300, "spawn.x.max": 300},
    )
    try:
        pilot = Pilot(env.unwrapped.spec_info.config_json)
        reached = 0
        for episode in range(3):
            obs, _ = env.reset(seed=100 + episode)
            while True:
                obs, _, term, trunc, info = env.step(pilot.act(obs)[0])
                if term or trunc:
                    break
            reached += info["outcome"].name == "REACHED"
        assert reached == 3
    finally:
        env.close()
