"""Evaluate trained policies (and the baseline pilot) on a fixed seed set.

    python -m uavsim.evaluate --checkpoint runs/fly_to_point-sac-evader-s0/policy_evader.pt \\
        --scenario fly_to_point --episodes 200 --seed 1000 --spawn-server

Runs ``--episodes`` K worlds of one session seeded with ``--seed`` S, one
episode per world (world i's first episode is fixed by (S, i), so every
policy sees the same K start states), and reports the success, interception
and crash (out of bounds or spin) rates, the time-out rate, the mean final
reward and the mean time to target (seconds, over the successful episodes),
next to the baseline pilot on the same episodes. Policies act
deterministically (SAC: the TanhNormal's mode; TD3/DDPG: no noise).

The pilot: :class:`Pilot` is a numpy port of ``sim/src/pilot.rs`` (cascaded
velocity / attitude control from the 13 raw observations). In intercept the
role not under test is flown by the server's own pilot (a session whose
``agent_roles`` holds only the evaluated role), or by a second checkpoint
(``--opponent-checkpoint``, both roles then agents).

``--trajectories FILE.npz`` stores the raw observations and dt_min of the
first ``--num-trajectories`` episodes for :mod:`uavsim.plot`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .enums import AutoresetMode, Outcome, Role, Scenario
from .train import _parse_settings

# ------------------------------------------------------------------ the pilot (numpy port of sim/src/pilot.rs)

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

    def __init__(self, interceptor_guards: bool = False):
        """``interceptor_guards``: fly the interceptor to its target terms (the
        server's pilot under ``intercept.target: evader_target``) instead of
        pursuing the evader."""
        self.interceptor_guards = interceptor_guards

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


# ------------------------------------------------------------------ policies


def actor_policy(actor) -> Callable[[np.ndarray], np.ndarray]:
    """A deterministic numpy policy (normalized observations -> actions in [0, 1]) from a torchrl actor."""
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    def act(obs_normalized: np.ndarray) -> np.ndarray:
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            td = TensorDict(
                {"observation": torch.as_tensor(obs_normalized, dtype=torch.float32)}, batch_size=[len(obs_normalized)]
            )
            a = actor(td).get("action").double().numpy()
        return np.clip(a, 0.0, 1.0)  # float32 rounding only; the squashing keeps it in [0, 1]

    return act


def checkpoint_policy(path) -> Callable[[np.ndarray], np.ndarray]:
    """A deterministic numpy policy (normalized observations -> actions in [0, 1]) from a checkpoint."""
    from . import _rl

    actor, _ = _rl.load_policy(path)
    return actor_policy(actor)


def run_episodes(
    address: str,
    scenario: Scenario,
    episodes: int,
    seed: int,
    policies: dict[Role, Callable],
    *,
    settings=None,
    record: int = 0,
    max_steps: int = 10**6,
) -> dict:
    """One episode in each of ``episodes`` worlds; ``policies`` maps each agent role to a raw-observation policy.

    Returns per-world arrays (outcome, length, return, final reward per role) and,
    with ``record`` > 0, the raw observations / dt_min of the first ``record`` worlds.
    """
    from .client import Client, reset_together, step_together

    roles = list(policies)
    with Client(address, timeout=60.0) as client:
        with client.create_session(
            scenario,
            num_worlds=episodes,
            seed=seed,
            settings=settings,
            autoreset=AutoresetMode.NEXT_STEP,
            agent_roles=roles,
            label="uavsim.evaluate",
        ) as sess:
            agents = [sess.join(r) for r in roles]
            res = reset_together(agents) if len(agents) > 1 else [agents[0].reset()]
            obs = {r: np.asarray(x[0]) for r, x in zip(roles, res)}
            dtm = {r: np.asarray(x[1]) for r, x in zip(roles, res)}
            active = np.ones(episodes, dtype=bool)
            length = np.zeros(episodes, dtype=np.int64)
            outcome = np.zeros(episodes, dtype=np.int64)
            ret = {r: np.zeros(episodes) for r in roles}
            final = {r: np.zeros(episodes) for r in roles}
            dt0 = dtm[roles[0]].copy()
            traj = (
                {r: {"obs": [obs[r][:record].copy()], "dt_min": [dtm[r][:record].copy()]} for r in roles}
                if record
                else None
            )
            steps = 0
            while active.any() and steps < max_steps:
                acts = [np.clip(np.asarray(policies[r](obs[r]), dtype=np.float64), 0.0, 1.0) for r in roles]
                out = step_together(agents, acts) if len(agents) > 1 else [agents[0].step(acts[0])]
                steps += 1
                done = out[0].terminated | out[0].truncated
                for r, o in zip(roles, out):
                    ret[r][active] += o.rewards[active]
                    obs[r] = o.observations
                    if traj is not None:
                        traj[r]["obs"].append(o.observations[:record].copy())
                        traj[r]["dt_min"].append(o.dt_min[:record].copy())
                length[active] += 1
                ended = active & done
                for r, o in zip(roles, out):
                    final[r][ended] = o.rewards[ended]
                outcome[ended] = out[0].outcome[ended]
                active &= ~done
            result = {
                "outcome": outcome,
                "length": length,
                "return": ret,
                "final": final,
                "dt_min0": dt0,
                "control_period": sess.spec.control_period,
            }
            if traj is not None:
                keep = int(length[:record].max()) + 1  # the recorded worlds' episodes, not the slowest world's
                result["traj"] = {
                    r: {k: np.stack(v[:keep], axis=1).astype(np.float32) for k, v in d.items()} for r, d in traj.items()
                }
                result["traj_length"] = length[:record].copy()
            return result


def summarize(result: dict, role: Role) -> dict:
    """Rates and means of one evaluation, seen from ``role``."""
    o = result["outcome"]
    n = len(o)
    crash = {
        Role.EVADER: (Outcome.EVADER_OUT_OF_BOUNDS, Outcome.EVADER_SPIN),
        Role.INTERCEPTOR: (Outcome.INTERCEPTOR_OUT_OF_BOUNDS, Outcome.INTERCEPTOR_SPIN),
    }[role]
    reached = o == Outcome.REACHED
    success = reached if role == Role.EVADER else o == Outcome.INTERCEPTED
    t = result["length"] * result["control_period"]
    return {
        "episodes": int(n),
        "success_rate": float(success.mean()),
        "reached_rate": float(reached.mean()),
        "interception_rate": float((o == Outcome.INTERCEPTED).mean()),
        "crash_rate": float(np.isin(o, crash).mean()),
        "other_crash_rate": float(np.isin(o, [c for c in range(3, 7) if c not in crash]).mean()),
        "timeout_rate": float((o == Outcome.TIME_LIMIT).mean()),
        "unfinished_rate": float((o == Outcome.RUNNING).mean()),
        "mean_time_to_target_s": float(t[reached].mean()) if reached.any() else float("nan"),
        "mean_time_to_intercept_s": float(t[o == Outcome.INTERCEPTED].mean())
        if (o == Outcome.INTERCEPTED).any()
        else float("nan"),
        "mean_final_reward": float(result["final"][role].mean()) if role in result["final"] else float("nan"),
        "mean_return": float(result["return"][role].mean()) if role in result["return"] else float("nan"),
    }


def _normalized(policy, scale):
    return lambda raw: policy(raw / scale)


def obs_scale(address: str, scenario: Scenario, role: Role, settings=None, *, with_config: bool = False):
    """The divisor that turns ``role``'s raw observations into NORMALIZED ones (the spec's ``scale``);
    with ``with_config``, also the effective settings of a session made with ``settings``."""
    from .client import Client

    roles = [Role.EVADER, Role.INTERCEPTOR] if scenario == Scenario.INTERCEPT else [Role.EVADER]
    with Client(address) as c:
        with c.create_session(scenario, num_worlds=1, seed=0, agent_roles=roles, settings=settings) as s:
            scale = np.asarray(s.spec.role(role).observation.scale, dtype=np.float64)
            return (scale, s.spec.config) if with_config else scale


def evaluate(
    address: str,
    scenario,
    episodes: int,
    seed: int,
    checkpoint: str | None = None,
    *,
    role="evader",
    opponent_checkpoint: str | None = None,
    settings=None,
    pilot: bool = True,
    trajectories: str | None = None,
    num_trajectories: int = 4,
    max_steps: int = 10**6,
) -> dict:
    """Evaluate a checkpoint (and the pilot) and return a report dict."""
    scenario = Scenario.parse(scenario)
    role = Role.parse(role)
    other = Role.INTERCEPTOR if role == Role.EVADER else Role.EVADER
    scale = {
        r: obs_scale(address, scenario, r, settings)
        for r in ([role, other] if scenario == Scenario.INTERCEPT else [role])
    }
    report: dict = {"scenario": scenario.short_name, "role": role.short_name, "episodes": episodes, "seed": seed}
    trajs = {}
    cases = []
    if checkpoint:
        pol = {role: _normalized(checkpoint_policy(checkpoint), scale[role])}
        if opponent_checkpoint:
            pol[other] = _normalized(checkpoint_policy(opponent_checkpoint), scale[other])
        cases.append(("policy", pol))
    if pilot and (role == Role.EVADER or scenario == Scenario.INTERCEPT):
        cases.append(("pilot", {role: Pilot().act}))
    for name, pol in cases:
        rec = num_trajectories if trajectories else 0
        res = run_episodes(address, scenario, episodes, seed, pol, settings=settings, record=rec, max_steps=max_steps)
        report[name] = summarize(res, role)
        if scenario == Scenario.INTERCEPT:
            report[name]["opponent"] = "checkpoint" if other in pol else "server pilot"
            if other in pol:
                report[name]["opponent_view"] = summarize(res, other)
        if rec:
            for r, d in res["traj"].items():
                trajs[f"{name}_{r.short_name}_obs"] = d["obs"]
                trajs[f"{name}_{r.short_name}_dt_min"] = d["dt_min"]
            trajs[f"{name}_length"] = res["traj_length"]
            trajs[f"{name}_outcome"] = res["outcome"][:rec]
    if trajectories and trajs:
        Path(trajectories).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(trajectories, scenario=scenario.short_name, control_period=0.05, **trajs)
    return report


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m uavsim.evaluate",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--checkpoint", help="policy_<role>.pt / checkpoint_<role>.pt from uavsim.train (omit: pilot only)")
    p.add_argument("--scenario", choices=["fly_to_point", "evade", "intercept"], required=True)
    p.add_argument("--role", choices=["evader", "interceptor"], default="evader")
    p.add_argument(
        "--opponent-checkpoint", help="intercept: checkpoint flying the other role (else the server's pilot)"
    )
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=1000, help="session seed of the fixed episode set")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--address")
    g.add_argument("--spawn-server", action="store_true")
    p.add_argument("--server-bin")
    p.add_argument("--no-pilot", action="store_true", help="skip the baseline pilot")
    p.add_argument("--trajectories", help="write the first --num-trajectories episodes' raw observations here (.npz)")
    p.add_argument("--num-trajectories", type=int, default=4)
    p.add_argument("--json", type=Path, help="also write the report here")
    p.add_argument(
        "--max-steps", type=int, default=10**6, help="stop after this many steps (unfinished episodes count as running)"
    )
    p.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="server setting override (must match the training run's)",
    )
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    args = p.parse_args(argv)
    if args.checkpoint or args.opponent_checkpoint:
        import torch

        torch.set_num_threads(max(1, args.threads))
    with contextlib.ExitStack() as stack:
        address = args.address
        if args.spawn_server:
            from .testing import running_server

            address = stack.enter_context(running_server(binary=args.server_bin)).address
        from .envs import resolve_address

        address = resolve_address(address)
        report = evaluate(
            address,
            args.scenario,
            args.episodes,
            args.seed,
            args.checkpoint,
            role=args.role,
            opponent_checkpoint=args.opponent_checkpoint,
            pilot=not args.no_pilot,
            trajectories=args.trajectories,
            num_trajectories=args.num_trajectories,
            settings=_parse_settings(args.settings) or None,
            max_steps=args.max_steps,
        )
    text = json.dumps(report, indent=1)
    print(text)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
