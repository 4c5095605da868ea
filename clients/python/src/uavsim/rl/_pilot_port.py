"""Temporary numpy port of ``sim/src/pilot.rs``, until :mod:`uavsim.pilot` replaces it."""

from __future__ import annotations

import json

import numpy as np

from ..enums import Role

G0 = 9.80665


def density(h, rho0=1.225, t0=288.15, lapse=0.0065, k=4.255876):
    """ISA troposphere density (kg/m^3) at height ``h`` (m)."""
    return rho0 * np.power(np.maximum(1.0 - lapse * np.asarray(h) / t0, 1e-9), k)


def wrap_angle(a):
    """Map to (-pi, pi]."""
    w = np.mod(np.asarray(a) + np.pi, 2 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


class Pilot:
    """The baseline pilot of ``sim/src/pilot.rs``, vectorised over rows of raw observations."""

    mass = 5.0
    inertia = 1.25
    drag_area = 0.2
    arm = 0.5
    fmax0 = 42.0
    floor = 0.0
    cruise_speed = 25.0
    approach_decel = 2.0
    velocity_gain = 1.0
    max_accel = 6.0
    max_tilt = 0.8
    attitude_kp = 30.0
    attitude_kd = 11.0

    def __init__(self, config: dict | str | None = None):
        """``config``: the session's effective config (a dict or its JSON); under
        ``intercept.target: evader_target`` the interceptor flies to its target
        terms (guards D) instead of pursuing the evader."""
        if isinstance(config, str):
            config = json.loads(config)
        self.interceptor_guards = (config or {}).get("intercept", {}).get("target") == "evader_target"

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Rotor commands [N, 2] in [0, 1] for raw observations [N, 13]: fly to the target, slowing on the approach."""
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        los = obs[:, 7] + obs[:, 3]
        v_cmd = np.minimum(
            self.cruise_speed, np.sqrt(2.0 * self.approach_decel * np.maximum(obs[:, 5] - 3.0, 0.0)) + 1.0
        )
        return self.track(obs, np.cos(los) * v_cmd, np.sin(los) * v_cmd)

    def act_as(self, role: Role, obs: np.ndarray) -> np.ndarray:
        """Rotor commands for raw observations of ``role``, as ``Pilot::act_as``.

        The interceptor pursues without slowing down: 28 m/s along the line of
        sight plus the evader's own velocity (from the M terms), capped at
        34 m/s; with ``interceptor_guards`` it flies to its target terms."""
        if Role.parse(role) == Role.EVADER or self.interceptor_guards:
            return self.act(obs)
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        los = obs[:, 11] + obs[:, 3]
        theta_m = los - obs[:, 12]
        dvx = 28.0 * np.cos(los) + obs[:, 10] * np.cos(theta_m)
        dvy = 28.0 * np.sin(los) + obs[:, 10] * np.sin(theta_m)
        n = np.hypot(dvx, dvy)
        f = np.where(n > 34.0, 34.0 / np.maximum(n, 1e-300), 1.0)
        return self.track(obs, dvx * f, dvy * f)

    def track(self, obs: np.ndarray, dvx: np.ndarray, dvy: np.ndarray) -> np.ndarray:
        """Rotor commands [N, 2] that track the world-frame velocity (dvx, dvy), m/s, from raw observations."""
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        h, omega, alpha, beta, speed = (obs[:, j] for j in range(5))
        theta_v = alpha + beta
        vx, vy = speed * np.cos(theta_v), speed * np.sin(theta_v)
        height = h - self.floor
        dvy = np.where(height < 40.0, np.maximum(dvy, -0.4 * (height - 4.0)), dvy)
        rho = density(h)
        k = self.drag_area * rho / (2.0 * self.mass)
        ax = self.velocity_gain * (dvx - vx)
        ay = self.velocity_gain * (dvy - vy)
        norm = np.hypot(ax, ay)
        f = np.where(norm > self.max_accel, self.max_accel / np.maximum(norm, 1e-300), 1.0)
        ax, ay = ax * f, ay * f
        ax = ax + k * speed * vx
        ay = np.maximum(ay + k * speed * vy + G0, 0.3 * G0)
        beta_des = np.clip(np.arctan2(-ax, ay), -self.max_tilt, self.max_tilt)
        sb, cb = np.sin(beta), np.cos(beta)
        along = np.maximum(-sb * ax + cb * ay, 0.0)
        fmax = self.fmax0 * np.cbrt(rho / 1.225)
        total = np.clip(along * self.mass / fmax, 0.0, 2.0)
        ang_acc = self.attitude_kp * wrap_angle(beta_des - beta) - self.attitude_kd * omega
        diff = np.clip(ang_acc * self.inertia / (self.arm * fmax), -1.0, 1.0)
        total = np.clip(total, np.abs(diff), 2.0 - np.abs(diff))
        return np.stack([np.clip((total - diff) * 0.5, 0.0, 1.0), np.clip((total + diff) * 0.5, 0.0, 1.0)], axis=1)


def bezier_curve(a, va, d, vd, t, n=60):
    """The cubic Bezier estimate from (A, v_A) to (D, v_D) over T = t."""
    tau = np.linspace(0.0, 1.0, n)[:, None]
    b = a + va * t / 3.0
    c = d - vd * t / 3.0
    return (1 - tau) ** 3 * a + 3 * tau * (1 - tau) ** 2 * b + 3 * tau**2 * (1 - tau) * c + tau**3 * d
