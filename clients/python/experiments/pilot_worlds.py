"""Experiment: the baseline pilot flies a role in some worlds of self-play, optionally cloned.

    python clients/python/experiments/pilot_worlds.py --algo td3 --scenario intercept --self-play single \\
        --interceptor-pilot-worlds 64 [--bc-weight 0.8 [--bc-states all]] ...

``--interceptor-pilot-worlds K`` / ``--evader-pilot-worlds K`` (with
``--self-play single``): the baseline pilot (:class:`uavsim.pilot.Pilot`,
``act_as``, on the session's config) flies the interceptor in the first K
worlds / the evader in the last K, after the random warm-up. The other role
meets a scripted opponent there; both learners learn from every world, so
the flown role's learner also learns from the pilot's transitions. Those
worlds' episodes go to ``episodes_<role>_pilot.csv``; ``episodes_<role>.csv``,
``--max-episodes`` and the evaluations count the other worlds only. A resume
keeps the run's K unless given.

``--bc-weight W`` (TD3, DDPG) adds a behaviour-cloning term to the actor's
loss of each role the pilot flies somewhere, after TD3+BC (Fujimoto and Gu,
2021): on every batch the actor's loss (-mean Q) becomes
loss_actor / max(|loss_actor|, 1) + W x the mean over the cloned transitions
of the squared distance (summed over the two actions, in [0, 1]) from its
deterministic action to the pilot's. Their alpha is W = 2 / alpha (0.8 for
their 2.5), up to their divisor mean |Q|. ``--bc-states pilot`` clones the
pilot's own flights (transitions flagged ``"pilot"``, towards their stored
actions); ``all`` every transition of the batch, each labelled with the
pilot's action for its observation, as in DAgger (Ross et al., 2011): the
learner is also taught on the states its own flights reach, where the
pilot's never go. Both are hyper-parameters: a resume must give the run's.
Every other flag is ``python -m uavsim.train``'s.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uavsim.enums import Role
from uavsim.pilot import Pilot
from uavsim.rl.hooks import Hook, Run
from uavsim.rl.logs import EpisodeLog

BC_STATES = ("pilot", "all")


def pilot_worlds(num_worlds: int, evader: int, interceptor: int) -> dict[Role, np.ndarray]:
    """The worlds (bool [N]) where the pilot flies each role: the interceptor in the first
    ``interceptor`` worlds, the evader in the last ``evader``, so that the two never share a world."""
    idx = np.arange(num_worlds)
    return {Role.EVADER: idx >= num_worlds - evader, Role.INTERCEPTOR: idx < interceptor}


class StandInPolicy(TensorDictModuleBase):
    """A role's policy with some worlds flown by a scripted pilot instead.

    ``policy`` acts in every world as usual (its exploration state carries
    on); in the worlds of ``worlds`` (bool [N]) its action is then replaced by
    ``pilot(raw observations)``, the raw observations being the tensordict's
    NORMALIZED ones times ``scale``. The transitions keep the pilot's actions,
    so an off-policy learner fed with them learns from the pilot's flights.
    """

    def __init__(self, policy: nn.Module, pilot, worlds, scale):
        super().__init__()
        self.policy = policy
        self.pilot = pilot
        self.worlds = torch.as_tensor(np.asarray(worlds, dtype=bool))
        self.scale = np.asarray(scale, dtype=np.float64)
        self.in_keys = list(getattr(policy, "in_keys", ["observation"]))
        self.out_keys = list(getattr(policy, "out_keys", ["action"]))

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        """The policy's actions, the pilot's in its worlds."""
        td = self.policy(td)
        n = len(self.worlds)
        if self.worlds.any():
            obs = td.get("observation").detach().to("cpu", torch.float64).reshape(n, -1).numpy()
            act = td.get("action").detach().clone()
            flown = torch.as_tensor(self.pilot(obs[self.worlds.numpy()] * self.scale), dtype=act.dtype)
            act.view(n, -1)[self.worlds.to(act.device)] = flown.reshape(int(self.worlds.sum()), -1).to(act.device)
            td.set("action", act)
        return td


def pilot_expert(pilot: Pilot, role: Role, scale):
    """The pilot's actions as torch for a batch of ``role``'s NORMALIZED observations
    (raw = NORMALIZED x ``scale``): the labels of ``--bc-states all``."""
    scale = np.asarray(scale, dtype=np.float64)

    def expert(obs: torch.Tensor) -> torch.Tensor:
        raw = obs.detach().to("cpu", torch.float64).numpy() * scale
        return torch.as_tensor(pilot.act_as(role, raw), dtype=obs.dtype, device=obs.device)

    return expert


class BehaviourCloning:
    """An actor-loss hook of :class:`uavsim.rl.algorithms.Learner` (TD3, DDPG): TD3+BC's term.

    Every batch's actor loss is normalised (so that its gradient keeps one
    scale whether or not the batch holds a cloned transition; the clamp keeps
    a Q near 0 from blowing the Q term up); ``loss_bc`` is set on the batches
    that clone, which under ``states="all"`` is every batch.
    """

    def __init__(self, weight: float, states: str = "pilot", expert=None):
        """``expert`` (needed for ``states="all"``): the pilot's actions [B, 2] in [0, 1] for a
        batch of NORMALIZED observations [B, 13]."""
        if not (math.isfinite(weight) and weight > 0):
            raise ValueError(f"the cloning weight must be a finite number > 0, not {weight}")
        if states not in BC_STATES:
            raise ValueError(f"bc_states must be one of {BC_STATES}, not {states!r}")
        if states == "all" and expert is None:
            raise ValueError('bc_states="all" labels every observation with the pilot\'s action: give expert')
        self.weight, self.states, self.expert = weight, states, expert

    def __call__(self, learner, sample: TensorDictBase, out: TensorDictBase) -> TensorDictBase:
        out = out.clone(False)
        actor = out.get("loss_actor") / out.get("loss_actor").detach().abs().clamp_min(1.0)
        obs = sample.get("observation").reshape(-1, sample.get("observation").shape[-1])
        if self.states == "all":
            flown = torch.ones(obs.shape[0], dtype=torch.bool, device=obs.device)
            with torch.no_grad():
                wanted = self.expert(obs)
        else:
            flown = sample.get("pilot").reshape(-1) if "pilot" in sample.keys() else None
            wanted = sample.get("action").reshape(obs.shape[0], -1)[flown] if flown is not None else None
        if flown is not None and bool(flown.any()):
            with set_exploration_type(ExplorationType.DETERMINISTIC):
                td = TensorDict({"observation": obs[flown]}, batch_size=[int(flown.sum())])
                mine = learner.actor(td).get("action")
            bc = ((mine - wanted) ** 2).sum(-1).mean()
            out.set("loss_bc", bc)
            actor = actor + self.weight * bc
        out.set("loss_actor", actor)
        return out


class PilotWorlds(Hook):
    """The pilot in some worlds (:func:`pilot_worlds`), their own episode logs, and the cloning term."""

    name = "pilot_worlds"
    carried = {"evader_pilot_worlds": 0, "interceptor_pilot_worlds": 0}
    fixed = {"bc_weight": 0.0, "bc_states": "pilot"}

    def __init__(self):
        self.flown: dict[Role, np.ndarray] = {}
        self.logs: dict[Role, EpisodeLog] = {}
        self.carried_episodes: dict[Role, int] = {}

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser) -> None:
        """``--<role>-pilot-worlds``, ``--bc-weight``, ``--bc-states``."""
        for r, where in (("evader", "last"), ("interceptor", "first")):
            parser.add_argument(
                f"--{r}-pilot-worlds",
                type=int,
                default=None,
                metavar="K",
                help=f"the baseline pilot flies the {r} in the {where} K worlds (both learners still learn "
                "from every world); their episodes go to episodes_<role>_pilot.csv (default 0; a resume "
                "keeps the run's)",
            )
        parser.add_argument(
            "--bc-weight", type=float, default=0.0, help="TD3, DDPG: weight of the cloning term (0: off)"
        )
        parser.add_argument(
            "--bc-states", choices=BC_STATES, default="pilot", help="what the cloning term covers (see the script)"
        )

    def check(self, args) -> None:
        """The pilot worlds leave the learners a world; the cloning term has what it clones."""
        k = {Role.EVADER: args.evader_pilot_worlds, Role.INTERCEPTOR: args.interceptor_pilot_worlds}
        if args.bc_weight and args.algo == "sac":
            raise SystemExit("--bc-weight applies to td3 and ddpg (TD3+BC's normalisation)")
        if not (math.isfinite(args.bc_weight) and args.bc_weight >= 0):
            raise SystemExit(f"--bc-weight must be a finite number >= 0, not {args.bc_weight}")
        if args.bc_weight and not any(k.values()):
            raise SystemExit(
                "--bc-weight clones the pilot for the role(s) it flies in some worlds: give "
                "--interceptor-pilot-worlds or --evader-pilot-worlds"
            )
        if args.bc_states != "pilot" and not args.bc_weight:
            raise SystemExit(f"--bc-states {args.bc_states} chooses what --bc-weight clones: give --bc-weight")
        if any(k.values()):
            if args.self_play != "single":
                raise SystemExit("--evader-pilot-worlds/--interceptor-pilot-worlds apply to --self-play single only")
            if min(k.values()) < 0 or sum(k.values()) >= args.num_worlds:
                raise SystemExit(
                    f"--evader-pilot-worlds {k[Role.EVADER]} and --interceptor-pilot-worlds "
                    f"{k[Role.INTERCEPTOR]} must be >= 0 and leave at least one of the "
                    f"{args.num_worlds} worlds to the two learners"
                )

    def setup(self, run: Run) -> None:
        """The pilot stands in for the learners in its worlds, which the main logs then leave out."""
        args, env = run.args, run.env
        self.flown = pilot_worlds(env.num_envs, args.evader_pilot_worlds, args.interceptor_pilot_worlds)
        pilot = Pilot(env.spec_info.config)
        for r in run.roles:
            if not self.flown[r].any():
                continue  # (a role the pilot does not fly keeps its plain loss)
            scale = env.spec_info.role(r).observation.scale
            act = lambda o, r=r: pilot.act_as(r, o)  # noqa: E731
            run.policy.policies[r.short_name] = StandInPolicy(run.learners[r].explore, act, self.flown[r], scale)
            if args.bc_weight:
                expert = pilot_expert(pilot, r, scale)
                run.learners[r].actor_loss = BehaviourCloning(args.bc_weight, args.bc_states, expert)
        self.stand_in = self.flown[Role.EVADER] | self.flown[Role.INTERCEPTOR]
        run.log_worlds = run.log_worlds & ~self.stand_in
        # (a segment without pilot worlds carries the count on for a later one)
        for r in run.roles:
            ck = run.resumed["roles"][r.short_name] if run.resumed else {}
            self.carried_episodes[r] = int(ck.get("pilot_episodes", 0))
            if self.carried_episodes[r] and not (run.out / f"episodes_{r.short_name}_pilot.csv").exists():
                raise SystemExit(f"--resume {run.out}: episodes_{r.short_name}_pilot.csv is missing")

    def start(self, run: Run) -> None:
        """The episodes of the pilot's worlds (either role flown), logged apart."""
        if not self.stand_in.any():
            return
        for r in run.roles:
            self.logs[r] = EpisodeLog(
                run.out / f"episodes_{r.short_name}_pilot.csv",
                run.env.num_envs,
                algo=run.args.algo,
                scenario=run.scenario.short_name,
                role=r,
                seed=run.args.seed,
                t0=run.t0,
                start_episode=self.carried_episodes[r],
                worlds=self.stand_in,
            )

    def on_transitions(self, run: Run, role, flat, batch) -> None:
        """Flag the pilot's transitions (none in the random warm-up) for ``--bc-states pilot``."""
        # Set in every batch: a resume may change the pilot worlds, and a
        # restored buffer's rows must all carry the flag.
        piloted = self.flown[role] & (run.frames - batch.numel() >= run.warm_up)
        n = len(piloted)
        flat.set("pilot", torch.as_tensor(piloted).reshape(n, 1).expand(batch.shape).clone())
        if role in self.logs:
            self.logs[role].add_batch(flat, batch, run.frames)

    def checkpoint_meta(self, run: Run, role) -> dict:
        """The pilot logs' episode counts, which a resume continues."""
        return {"pilot_episodes": self.logs[role].episodes if role in self.logs else self.carried_episodes[role]}

    def summary(self, run: Run) -> dict:
        """The pilot's worlds and episodes by role."""
        return {
            "pilot_worlds": {r.short_name: int(self.flown[r].sum()) for r in run.roles},
            "pilot_episodes": {r.short_name: lg.episodes for r, lg in self.logs.items()},
        }

    def close(self) -> None:
        """Close the pilot logs."""
        for lg in self.logs.values():
            lg.close()


if __name__ == "__main__":
    from uavsim.train import main

    sys.exit(main(experiments=[PilotWorlds]))
