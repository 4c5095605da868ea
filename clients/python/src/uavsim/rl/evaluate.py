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

The pilot: :class:`uavsim.pilot.Pilot`, the server's baseline pilot (``sim/src/pilot.rs``)
run on this session's config. In intercept the role not under test is flown
by the server's own pilot (a session whose ``agent_roles`` holds only the
evaluated role), or by a second checkpoint (``--opponent-checkpoint``, both
roles then agents).

``--trajectories FILE.npz`` stores the raw observations and dt_min of the
first ``--num-trajectories`` episodes for :mod:`uavsim.plot`, and the
server's world states (positions in world coordinates: a 3-D flight's
bearing is not in the observations).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..client import Client, reset_together, step_together
from ..enums import AutoresetMode, Outcome, Role, Scenario
from ..envs import resolve_address
from ..pilot import Pilot
from ..testing import running_server
from .options import add_set_option, parse_settings


def checkpoint_policy(path, device: str = "cpu") -> Callable[[np.ndarray], np.ndarray]:
    """A deterministic numpy policy (NORMALIZED observations -> actions in [0, 1]) from a checkpoint."""
    # (torch only here, so that --help and a pilot-only evaluation load none)
    from .checkpoint import load_policy
    from .policies import actor_policy

    actor, _ = load_policy(path, device)
    return actor_policy(actor)


def normalized(policy: Callable[[np.ndarray], np.ndarray], scale) -> Callable[[np.ndarray], np.ndarray]:
    """A raw-observation policy from a NORMALIZED-observation one (raw = NORMALIZED x ``scale``)."""
    return lambda raw: policy(raw / scale)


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
    action_repeat: int = 1,
    dimensions: int = 2,
) -> dict:
    """One episode in each of ``episodes`` worlds; ``policies`` maps each agent role to a raw-observation policy.

    Returns per-world arrays (outcome, length in control periods, return, final
    reward per role) and, with ``record`` > 0, the raw observations / dt_min of
    the first ``record`` worlds, one row per decision, and their world states
    (:meth:`uavsim.Agent.world_states`). ``action_repeat``: the
    control periods each decision holds (a policy trained with it must be
    evaluated with it).
    """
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
            action_repeat=action_repeat,
            dimensions=dimensions,
        ) as sess:
            agents = [sess.join(r) for r in roles]
            res = reset_together(agents) if len(agents) > 1 else [agents[0].reset()]
            obs = {r: np.asarray(x[0]) for r, x in zip(roles, res)}
            dtm = {r: np.asarray(x[1]) for r, x in zip(roles, res)}
            active = np.ones(episodes, dtype=bool)
            length = np.zeros(episodes, dtype=np.int64)  # control periods
            decisions = np.zeros(episodes, dtype=np.int64)
            outcome = np.zeros(episodes, dtype=np.int64)
            ret = {r: np.zeros(episodes) for r in roles}
            final = {r: np.zeros(episodes) for r in roles}
            dt0 = dtm[roles[0]].copy()
            traj = (
                {r: {"obs": [obs[r][:record].copy()], "dt_min": [dtm[r][:record].copy()]} for r in roles}
                if record
                else None
            )
            states = [agents[0].world_states()] if record else None
            steps = 0
            shown = time.monotonic()
            while active.any() and steps < max_steps:
                if time.monotonic() - shown > 5.0:
                    # A line every few seconds: a long evaluation is not silent.
                    shown = time.monotonic()
                    done_n = episodes - int(active.sum())
                    print(f"evaluate: step {steps}, {done_n} of {episodes} episodes ended", file=sys.stderr, flush=True)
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
                if states is not None and active[:record].any():
                    states.append(agents[0].world_states())
                length[active] = out[0].episode_steps[active]
                decisions[active] += 1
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
                "action_repeat": int(action_repeat),
            }
            if traj is not None:
                keep = int(decisions[:record].max()) + 1  # the recorded worlds' episodes, not the slowest world's
                result["traj"] = {
                    r: {k: np.stack(v[:keep], axis=1).astype(np.float32) for k, v in d.items()} for r, d in traj.items()
                }
                result["traj_length"] = decisions[:record].copy()
                result["states"] = np.stack([s.states[:record] for s in states[:keep]], axis=1)
                result["state_names"] = np.array(states[0].names)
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
    p = float(success.mean())
    return {
        "episodes": int(n),
        "success_rate": p,
        # The binomial standard error of the success rate over these episodes.
        "success_se": math.sqrt(p * (1.0 - p) / n) if n else float("nan"),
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


def obs_scale(
    address: str, scenario: Scenario, role: Role, settings=None, *, with_config: bool = False, dimensions: int = 2
):
    """The divisor that turns ``role``'s raw observations into NORMALIZED ones (the spec's ``scale``);
    with ``with_config``, also the effective settings of a session made with ``settings``."""
    roles = [Role.EVADER, Role.INTERCEPTOR] if scenario == Scenario.INTERCEPT else [Role.EVADER]
    with Client(address) as c:
        with c.create_session(
            scenario, num_worlds=1, seed=0, agent_roles=roles, settings=settings, dimensions=dimensions
        ) as s:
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
    action_repeat: int = 1,
    dimensions: int = 2,
) -> dict:
    """Evaluate a checkpoint (and the pilot) and return a report dict. The checkpoints decide
    every ``action_repeat`` control periods, as they were trained; the pilot every period. In
    3-D (``dimensions=3``) the client-side pilot is 2-D only, so it is left out (the sim's
    3-D pilot is checked by its own tests)."""
    scenario = Scenario.parse(scenario)
    role = Role.parse(role)
    other = Role.INTERCEPTOR if role == Role.EVADER else Role.EVADER
    scale, config = {}, None
    for r in [role, other] if scenario == Scenario.INTERCEPT else [role]:
        scale[r], config = obs_scale(address, scenario, r, settings, with_config=True, dimensions=dimensions)
    report: dict = {"scenario": scenario.short_name, "role": role.short_name, "episodes": episodes, "seed": seed}
    if action_repeat != 1:
        report["action_repeat"] = int(action_repeat)
    if dimensions != 2:
        report["dimensions"] = int(dimensions)
    trajs = {}
    cases = []
    if checkpoint:
        pol = {role: normalized(checkpoint_policy(checkpoint), scale[role])}
        if opponent_checkpoint:
            pol[other] = normalized(checkpoint_policy(opponent_checkpoint), scale[other])
        cases.append(("policy", pol, action_repeat))
    if pilot and dimensions == 2 and (role == Role.EVADER or scenario == Scenario.INTERCEPT):
        cases.append(("pilot", {role: Pilot(config).act}, 1))
    for name, pol, repeat in cases:
        rec = num_trajectories if trajectories else 0
        res = run_episodes(
            address,
            scenario,
            episodes,
            seed,
            pol,
            settings=settings,
            record=rec,
            max_steps=max_steps,
            action_repeat=repeat,
            dimensions=dimensions,
        )
        report[name] = summarize(res, role)
        period = res["control_period"]
        if scenario == Scenario.INTERCEPT:
            report[name]["opponent"] = "checkpoint" if other in pol else "server pilot"
            if other in pol:
                report[name]["opponent_view"] = summarize(res, other)
        if rec:
            for r, d in res["traj"].items():
                trajs[f"{name}_{r.short_name}_obs"] = d["obs"]
                trajs[f"{name}_{r.short_name}_dt_min"] = d["dt_min"]
            trajs[f"{name}_length"] = res["traj_length"]
            trajs[f"{name}_states"] = res["states"]
            trajs["state_names"] = res["state_names"]
            trajs[f"{name}_action_repeat"] = np.int64(res["action_repeat"])
            trajs[f"{name}_outcome"] = res["outcome"][:rec]
    if trajectories and trajs:
        Path(trajectories).parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(trajectories, scenario=scenario.short_name, control_period=period, **trajs)
    return report


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m uavsim.evaluate``."""
    p = argparse.ArgumentParser(
        prog="python -m uavsim.evaluate",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--checkpoint", help="policy_<role>.pt / checkpoint_<role>.pt from uavsim.train (omit: pilot only)")
    p.add_argument(
        "--scenario",
        choices=["fly_to_point", "evade", "intercept"],
        help="default: the scenario in the config.json beside --checkpoint (its training run's)",
    )
    p.add_argument(
        "--role",
        choices=["evader", "interceptor"],
        help="default: the role in the checkpoint's name (policy_<role>.pt), else evader",
    )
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
        "--action-repeat",
        type=int,
        help="control periods each of the policy's decisions holds (default: the one the checkpoint was "
        "trained with, from the checkpoint or the config.json beside it, else 1; the pilot decides every period)",
    )
    p.add_argument(
        "--dimensions",
        type=int,
        choices=[2, 3],
        help="the world's dimensions (default: the checkpoint's run's, else 2)",
    )
    add_set_option(p, "server setting override (must match the training run's)")
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    return p


def _from_run(args, parser) -> None:
    """Fill ``--scenario``, ``--role`` and ``--action-repeat`` from the checkpoint's run when left out."""
    ckpt = Path(args.checkpoint) if args.checkpoint else None
    if args.role is None:
        stem = ckpt.stem if ckpt else ""
        args.role = next((r for r in ("interceptor", "evader") if stem.endswith("_" + r)), "evader")
    if args.scenario is None:
        cfg = ckpt.parent / "config.json" if ckpt else None
        if cfg is None or not cfg.is_file():
            parser.error("--scenario is needed (no training run's config.json beside --checkpoint)")
        args.scenario = json.loads(cfg.read_text())["scenario"]
    if args.action_repeat is None:
        args.action_repeat = _trained(ckpt, "action_repeat", 1) if ckpt else 1
    if args.dimensions is None:
        args.dimensions = _trained(ckpt, "dimensions", 2) if ckpt else 2


def _trained(ckpt: Path, key: str, default: int) -> int:
    """What a checkpoint was trained with (``action_repeat``, ``dimensions``): its own
    record, else its run's config.json, else ``default`` (runs from before the option)."""
    import torch

    meta = torch.load(ckpt, map_location="cpu", weights_only=False) if ckpt.is_file() else {}
    if key in meta:
        return int(meta[key])
    cfg = ckpt.parent / "config.json"
    run = json.loads(cfg.read_text()) if cfg.is_file() else {}
    return int(run.get(key, default))


def _finite(x):
    """The report with NaN and infinities as null: strict JSON (``json.dumps``
    writes bare NaN, which JSON parsers refuse)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def main(argv: list[str] | None = None) -> int:
    """``python -m uavsim.evaluate``: print (and with ``--json`` write) the report."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _from_run(args, parser)
    if args.checkpoint or args.opponent_checkpoint:
        import torch

        torch.set_num_threads(max(1, args.threads))
    with contextlib.ExitStack() as stack:
        address = args.address
        if args.spawn_server:
            address = stack.enter_context(running_server(binary=args.server_bin)).address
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
            settings=parse_settings(args.settings) or None,
            max_steps=args.max_steps,
            action_repeat=args.action_repeat,
            dimensions=args.dimensions,
        )
    text = json.dumps(_finite(report), indent=1, allow_nan=False)
    print(text)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    return 0
