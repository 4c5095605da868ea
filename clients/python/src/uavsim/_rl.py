"""Private helpers of :mod:`uavsim.train`, :mod:`uavsim.evaluate` and :mod:`uavsim.plot`.

Networks (400-300 ReLU actor and critics, as in the paper), torchrl losses
(SACLoss, TD3Loss, DDPGLoss) with their optimizers and target updates, a
replay buffer, the per-episode CSV log and the checkpoint format.

Actions: every policy is tanh-squashed into the action box [0, 1]^2 (SAC: a
TanhNormal with low=0, high=1; TD3/DDPG: a TanhModule onto [0, 1], plus
additive Gaussian exploration noise projected back into the box), so the
server never sees an action outside [0, 1] and nothing is clipped silently.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler
from torchrl.modules import MLP, AdditiveGaussianModule, ProbabilisticActor, TanhModule, TanhNormal, ValueOperator
from torchrl.objectives import DDPGLoss, SACLoss, SoftUpdate, TD3Loss

from .enums import Outcome, Role

ALGOS = ("sac", "td3", "ddpg")
HIDDEN = (400, 300)
#: What ``AlgoConfig.bc_states`` may be.
BC_STATES = ("pilot", "all")
OBS_SCALING = "normalized"
CHECKPOINT_FORMAT = "uavsim-policy-v1"


@dataclass
class AlgoConfig:
    """Hyper-parameters shared by the three algorithms (defaults used for results/)."""

    gamma: float = 0.99
    lr_actor: float = 3e-4
    lr_critic: float = 3e-4
    lr_alpha: float = 3e-4
    tau: float = 0.005
    batch_size: int = 256
    buffer_size: int = 1_000_000
    #: TD3/DDPG exploration noise (std, action units on [0, 1]).
    expl_sigma: float = 0.1
    #: TD3 target policy smoothing noise / clip (action units on [0, 1]).
    policy_noise: float = 0.1
    noise_clip: float = 0.25
    #: TD3 actor update period.
    policy_delay: int = 2
    #: SAC initial temperature.
    alpha_init: float = 0.2
    #: Weight of a behaviour-cloning term on the transitions a pilot flew
    #: (their ``"pilot"`` flag, see train's ``--<role>-pilot-worlds``), after
    #: TD3+BC (Fujimoto and Gu, 2021): on every batch the actor's loss
    #: (TD3/DDPG: -mean Q) becomes loss_actor / max(|loss_actor|, 1) +
    #: bc_weight x the mean over the flagged transitions of the squared
    #: distance (summed over the two actions, in [0, 1]) from its
    #: deterministic action to the pilot's. Their alpha is bc_weight = 2 / alpha
    #: (0.8 for their 2.5), up to their divisor mean |Q|. 0: off.
    bc_weight: float = 0.0
    #: Which transitions the cloning term covers. ``"pilot"``: those flagged
    #: ``"pilot"``, towards the actions stored with them (the pilot's own
    #: flights). ``"all"``: every transition of the batch, towards the pilot's
    #: action for its observation (the Learner's ``expert``), so that the
    #: actor is also labelled on the states its own flights reach, as in
    #: DAgger (Ross et al., 2011), where the pilot's flights never go.
    bc_states: str = "pilot"


def action_spec(act_dim: int = 2) -> Bounded:
    """The action box [0, 1]^act_dim of one world."""
    return Bounded(low=0.0, high=1.0, shape=(act_dim,), dtype=torch.float32)


def make_actor(algo: str, obs_dim: int = 13, act_dim: int = 2):
    """The policy network (keys ``observation`` -> ``action``), actions in [0, 1]."""
    spec = action_spec(act_dim)
    if algo == "sac":
        net = nn.Sequential(
            MLP(in_features=obs_dim, out_features=2 * act_dim, num_cells=list(HIDDEN), activation_class=nn.ReLU),
            NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=1e-4),
        )
        module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
        return ProbabilisticActor(
            module,
            in_keys=["loc", "scale"],
            out_keys=["action"],
            spec=spec,
            distribution_class=TanhNormal,
            distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
            return_log_prob=False,
        )
    if algo in ("td3", "ddpg"):
        net = MLP(in_features=obs_dim, out_features=act_dim, num_cells=list(HIDDEN), activation_class=nn.ReLU)
        return TensorDictSequential(
            TensorDictModule(net, in_keys=["observation"], out_keys=["param"]),
            TanhModule(in_keys=["param"], out_keys=["action"], spec=spec),
        )
    raise ValueError(f"unknown algo {algo!r}; expected one of {ALGOS}")


def make_critic(obs_dim: int = 13, act_dim: int = 2) -> ValueOperator:
    """Q(s, a): 400-300 ReLU on the concatenated observation and action."""
    net = MLP(in_features=obs_dim + act_dim, out_features=1, num_cells=list(HIDDEN), activation_class=nn.ReLU)
    return ValueOperator(net, in_keys=["observation", "action"], out_keys=["state_action_value"])


class Learner:
    """One agent: actor, critic(s), torchrl loss, optimizers, target updates and replay buffer."""

    def __init__(
        self,
        algo: str,
        cfg: AlgoConfig,
        *,
        obs_dim: int = 13,
        act_dim: int = 2,
        total_anneal_frames: int = 1_000_000,
        expert: Callable[[torch.Tensor], torch.Tensor] | None = None,
    ):
        """``expert`` (needed for ``cfg.bc_states == "all"`` with a cloning
        weight): the pilot's actions [B, act_dim] in [0, 1] for a batch of the
        buffer's (NORMALIZED) observations [B, obs_dim]."""
        if cfg.bc_weight and algo == "sac":
            # (the TD3+BC normalisation by |loss_actor| needs loss_actor = -Q)
            raise ValueError("bc_weight applies to td3 and ddpg")
        if not (cfg.bc_weight >= 0 and np.isfinite(cfg.bc_weight)):
            raise ValueError(f"bc_weight must be a finite number >= 0, not {cfg.bc_weight}")
        if cfg.bc_states not in BC_STATES:
            raise ValueError(f"bc_states must be one of {BC_STATES}, not {cfg.bc_states!r}")
        if cfg.bc_weight and cfg.bc_states == "all" and expert is None:
            raise ValueError('bc_states="all" labels every observation with the pilot\'s action: give expert')
        self.expert = expert
        self.algo = algo
        self.cfg = cfg
        self.actor = make_actor(algo, obs_dim, act_dim)
        critic = make_critic(obs_dim, act_dim)
        spec = action_spec(act_dim)
        # Initialise lazy shapes with a dummy forward.
        dummy = TensorDict({"observation": torch.zeros(4, obs_dim)}, batch_size=[4])
        with torch.no_grad():
            self.actor(dummy)
            critic(dummy)
        if algo == "sac":
            self.loss = SACLoss(
                self.actor,
                critic,
                num_qvalue_nets=2,
                loss_function="l2",
                action_spec=spec,
                alpha_init=cfg.alpha_init,
                delay_qvalue=True,
            )
            self.explore = self.actor
        elif algo == "td3":
            self.loss = TD3Loss(
                self.actor,
                critic,
                action_spec=spec,
                num_qvalue_nets=2,
                loss_function="l2",
                policy_noise=cfg.policy_noise,
                noise_clip=cfg.noise_clip,
            )
            self.explore = TensorDictSequential(
                self.actor,
                AdditiveGaussianModule(
                    spec=spec, sigma_init=cfg.expl_sigma, sigma_end=cfg.expl_sigma, annealing_num_steps=1
                ),
            )
        else:
            self.loss = DDPGLoss(self.actor, critic, loss_function="l2")
            self.explore = TensorDictSequential(
                self.actor,
                AdditiveGaussianModule(
                    spec=spec, sigma_init=cfg.expl_sigma, sigma_end=cfg.expl_sigma, annealing_num_steps=1
                ),
            )
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.target = SoftUpdate(self.loss, tau=cfg.tau)
        actor_params = list(self.loss.actor_network_params.flatten_keys().values())
        if algo == "ddpg":
            critic_params = list(self.loss.value_network_params.flatten_keys().values())
        else:
            critic_params = list(self.loss.qvalue_network_params.flatten_keys().values())
        self.opt_actor = torch.optim.Adam(actor_params, lr=cfg.lr_actor)
        self.opt_critic = torch.optim.Adam(critic_params, lr=cfg.lr_critic)
        self.opt_alpha = torch.optim.Adam([self.loss.log_alpha], lr=cfg.lr_alpha) if algo == "sac" else None
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.buffer_size),
            sampler=RandomSampler(),
            batch_size=cfg.batch_size,
        )
        self.num_updates = 0
        self.last_losses: dict[str, float] = {}

    def extend(self, flat: TensorDictBase) -> None:
        """Add transitions (a flat tensordict, see :func:`transitions`)."""
        self.buffer.extend(flat.reshape(-1))

    def _with_cloning(self, sample: TensorDictBase, out: TensorDictBase) -> TensorDictBase:
        """``out`` with its actor loss regularised towards the pilot's actions
        (``cfg.bc_weight``; unchanged when off). Every batch is normalised, so
        that the actor's gradient keeps one scale whether or not the batch
        holds a pilot flight (``loss_bc`` is set only where it does; under
        ``bc_states="all"`` every batch is cloned, so on every step)."""
        if self.cfg.bc_weight <= 0:
            return out
        out = out.clone(False)
        # (the clamp: a Q near 0 must not blow the Q term up)
        actor = out.get("loss_actor") / out.get("loss_actor").detach().abs().clamp_min(1.0)
        obs = sample.get("observation").reshape(-1, sample.get("observation").shape[-1])
        if self.cfg.bc_states == "all":
            flown = torch.ones(obs.shape[0], dtype=torch.bool)
            with torch.no_grad():
                wanted = torch.as_tensor(self.expert(obs), dtype=obs.dtype)
        else:
            flown = sample.get("pilot").reshape(-1) if "pilot" in sample.keys() else None
            wanted = sample.get("action").reshape(obs.shape[0], -1)[flown] if flown is not None else None
        if flown is not None and bool(flown.any()):
            from torchrl.envs.utils import ExplorationType, set_exploration_type

            with set_exploration_type(ExplorationType.DETERMINISTIC):
                mine = self.actor(TensorDict({"observation": obs[flown]}, batch_size=[int(flown.sum())])).get("action")
            bc = ((mine - wanted) ** 2).sum(-1).mean()
            out.set("loss_bc", bc)
            actor = actor + self.cfg.bc_weight * bc
        out.set("loss_actor", actor)
        return out

    def update(self, n: int) -> dict[str, float]:
        """``n`` gradient steps; returns the mean of each loss (finite floats)."""
        sums: dict[str, float] = {}
        counts: dict[str, int] = {}
        for _ in range(n):
            sample = self.buffer.sample()
            out = self._with_cloning(sample, self.loss(sample))
            self.num_updates += 1
            if self.algo == "sac":
                total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
                for o in (self.opt_actor, self.opt_critic, self.opt_alpha):
                    o.zero_grad()
                total.backward()
                for o in (self.opt_actor, self.opt_critic, self.opt_alpha):
                    o.step()
                keys = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha")
            elif self.algo == "td3":
                self.opt_critic.zero_grad()
                self.opt_actor.zero_grad()
                if self.num_updates % self.cfg.policy_delay == 0:
                    (out["loss_qvalue"] + out["loss_actor"]).backward()
                    self.opt_actor.step()
                else:
                    out["loss_qvalue"].backward()
                self.opt_critic.step()
                keys = ("loss_actor", "loss_qvalue")
            else:
                self.opt_critic.zero_grad()
                self.opt_actor.zero_grad()
                (out["loss_value"] + out["loss_actor"]).backward()
                self.opt_critic.step()
                self.opt_actor.step()
                keys = ("loss_actor", "loss_value")
            self.target.step()
            if "loss_bc" in out.keys():
                keys = (*keys, "loss_bc")
            for k in keys:
                sums[k] = sums.get(k, 0.0) + float(out[k].detach())
                counts[k] = counts.get(k, 0) + 1
        if n > 0:
            # (loss_bc: over the steps whose batch was cloned, see _with_cloning)
            self.last_losses = {k: v / counts[k] for k, v in sums.items()}
        return self.last_losses

    def state_dict(self) -> dict:
        """Full training state (loss module incl. critics and targets, optimizers)."""
        d = {
            "loss": self.loss.state_dict(),
            "opt_actor": self.opt_actor.state_dict(),
            "opt_critic": self.opt_critic.state_dict(),
            "num_updates": self.num_updates,
        }
        if self.opt_alpha is not None:
            d["opt_alpha"] = self.opt_alpha.state_dict()
        return d

    def load_state_dict(self, d: dict) -> None:
        """Restore what :meth:`state_dict` saved (the replay buffer is not part of it)."""
        if ("opt_alpha" in d) != (self.opt_alpha is not None):
            raise ValueError(f"the training state is not one of a {self.algo} learner")
        self.loss.load_state_dict(d["loss"])
        self.opt_actor.load_state_dict(d["opt_actor"])
        self.opt_critic.load_state_dict(d["opt_critic"])
        if self.opt_alpha is not None:
            self.opt_alpha.load_state_dict(d["opt_alpha"])
        self.num_updates = int(d["num_updates"])


def transitions(td: TensorDictBase) -> TensorDict:
    """The keys the losses need, from a collector batch of a single-role env (any batch shape)."""
    nxt = td.get("next")
    return TensorDict(
        {
            "observation": td.get("observation"),
            "action": td.get("action"),
            "next": TensorDict(
                {
                    "observation": nxt.get("observation"),
                    "reward": nxt.get("reward"),
                    "done": nxt.get("done"),
                    "terminated": nxt.get("terminated"),
                },
                batch_size=td.batch_size,
            ),
        },
        batch_size=td.batch_size,
    )


def group_transitions(td: TensorDictBase, group: str) -> TensorDict:
    """Flat transitions of one group of a :class:`uavsim.torchrl.UavMultiAgentEnv` batch."""
    g = td.get(group)
    ng = td.get(("next", group))
    sq = lambda t: t.squeeze(-2)  # noqa: E731 - [.., 1, k] -> [.., k]
    return TensorDict(
        {
            "observation": sq(g.get("observation")),
            "action": sq(g.get("action")),
            "next": TensorDict(
                {
                    "observation": sq(ng.get("observation")),
                    "reward": sq(ng.get("reward")),
                    # Both roles' episodes end together.
                    "done": td.get(("next", "done")),
                    "terminated": sq(ng.get("terminated")),
                },
                batch_size=td.batch_size,
            ),
        },
        batch_size=td.batch_size,
    )


class GroupPolicy(TensorDictModuleBase):
    """Runs one flat policy per group of a multi-agent tensordict (``(group, "observation")`` -> ``(group, "action")``)."""

    def __init__(self, policies: dict[str, nn.Module]):
        super().__init__()
        self.groups = list(policies)
        self.policies = nn.ModuleDict(policies)
        self.in_keys = [(g, "observation") for g in self.groups]
        self.out_keys = [(g, "action") for g in self.groups]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        for g in self.groups:
            sub = td.get(g)
            self.policies[g](sub)
            td.set(g, sub)
        return td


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
        td = self.policy(td)
        n = len(self.worlds)
        if self.worlds.any():
            obs = td.get("observation").detach().to("cpu", torch.float64).reshape(n, -1).numpy()
            act = td.get("action")
            flown = torch.as_tensor(self.pilot(obs[self.worlds.numpy()] * self.scale), dtype=act.dtype)
            act = act.detach().clone()
            act.view(n, -1)[self.worlds] = flown.reshape(int(self.worlds.sum()), -1).to(act.device)
            td.set("action", act)
        return td


# --------------------------------------------------------------------------- episodes

CSV_FIELDS = [
    "episode",
    "wall_time_s",
    "frames",
    "algo",
    "scenario",
    "role",
    "seed",
    "world",
    "length",
    "return",
    "final_reward",
    "outcome",
    "success",
    "intercepted",
    "crashed",
    "timeout",
]

_CRASH = {
    Role.EVADER: {Outcome.EVADER_OUT_OF_BOUNDS, Outcome.EVADER_SPIN},
    Role.INTERCEPTOR: {Outcome.INTERCEPTOR_OUT_OF_BOUNDS, Outcome.INTERCEPTOR_SPIN},
}


def outcome_flags(role: Role, outcome: int) -> dict:
    """success / intercepted / crashed / timeout of one finished episode, seen from ``role``."""
    o = Outcome(int(outcome))
    success = o == Outcome.REACHED if role == Role.EVADER else o == Outcome.INTERCEPTED
    return {
        "success": int(success),
        "intercepted": int(o == Outcome.INTERCEPTED),
        "crashed": int(o in _CRASH[role]),
        "timeout": int(o == Outcome.TIME_LIMIT),
    }


class EpisodeLog:
    """Accumulates per-world returns over collector batches and writes one CSV row per finished episode."""

    def __init__(
        self,
        path: Path,
        num_worlds: int,
        *,
        algo: str,
        scenario: str,
        role: Role,
        seed: int,
        t0: float,
        start_episode: int = 0,
        worlds: np.ndarray | None = None,
    ):
        """``start_episode > 0`` continues an existing log (a resumed run): rows
        are appended and numbered from ``start_episode + 1``; rows beyond it
        (written after the checkpoint being resumed) are dropped first.
        ``worlds`` (bool [N]): log the episodes of these worlds only (default: all)."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        kept: list[dict] = []
        if start_episode:
            with open(self.path, newline="") as f:
                kept = [r for r in csv.DictReader(f) if int(r["episode"]) <= start_episode]
            if len(kept) != start_episode:
                raise ValueError(f"{self.path} has {len(kept)} episodes, the checkpoint {start_episode}")
            # Rewritten through a temporary file: the history survives a
            # failure here.
            tmp = self.path.with_suffix(".csv.tmp")
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
                w.writeheader()
                w.writerows(kept)
            os.replace(tmp, self.path)
            self._f = open(self.path, "a", newline="")
            self._w = csv.DictWriter(self._f, fieldnames=CSV_FIELDS)
        else:
            self._f = open(self.path, "w", newline="")
            self._w = csv.DictWriter(self._f, fieldnames=CSV_FIELDS)
            self._w.writeheader()
        self.ret = np.zeros(num_worlds)
        self.len = np.zeros(num_worlds, dtype=np.int64)
        self.worlds = np.ones(num_worlds, dtype=bool) if worlds is None else np.asarray(worlds, dtype=bool)
        self.meta = {"algo": algo, "scenario": scenario, "role": role.short_name, "seed": seed}
        self.role = role
        self.t0 = t0
        self.episodes = start_episode
        self.recent: list[dict] = [
            {**r, **{k: float(r[k]) for k in ("success", "intercepted", "crashed", "timeout")}} for r in kept[-200:]
        ]

    def add(self, reward: np.ndarray, done: np.ndarray, outcome: np.ndarray, frames: int) -> None:
        """``reward``, ``done``, ``outcome`` of shape [N, T] (time last)."""
        now = time.monotonic() - self.t0
        for t in range(reward.shape[1]):
            self.ret += reward[:, t]
            self.len += 1
            for i in np.flatnonzero(done[:, t]):
                if not self.worlds[i]:
                    self.ret[i] = 0.0
                    self.len[i] = 0
                    continue
                self.episodes += 1
                row = {
                    "episode": self.episodes,
                    "wall_time_s": round(now, 2),
                    "frames": frames,
                    **self.meta,
                    "world": int(i),
                    "length": int(self.len[i]),
                    "return": round(float(self.ret[i]), 4),
                    "final_reward": round(float(reward[i, t]), 4),
                    "outcome": Outcome(int(outcome[i, t])).short_name,
                    **outcome_flags(self.role, outcome[i, t]),
                }
                self._w.writerow(row)
                self.recent.append(row)
                self.ret[i] = 0.0
                self.len[i] = 0
        self.recent = self.recent[-200:]
        self._f.flush()

    def rate(self, key: str) -> float:
        """Mean of ``key`` over the last (up to) 200 episodes."""
        return float(np.mean([r[key] for r in self.recent])) if self.recent else float("nan")

    def close(self) -> None:
        self._f.close()


# --------------------------------------------------------------------------- checkpoints


def save_policy(path: Path, learner: Learner, meta: dict) -> None:
    """Small checkpoint: the actor's state_dict and what is needed to rebuild it."""
    save_policy_state(path, learner.algo, learner.actor.state_dict(), meta)


def save_policy_state(path: Path, algo: str, actor_state: dict, meta: dict) -> None:
    """:func:`save_policy` from an actor ``state_dict`` (a kept copy, say)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(
        {"format": CHECKPOINT_FORMAT, "algo": algo, "observation_scaling": OBS_SCALING, "actor": actor_state, **meta},
        tmp,
    )
    os.replace(tmp, path)


def save_full(path: Path, learner: Learner, meta: dict) -> None:
    """Training checkpoint: actor, critics, targets and optimizers (state_dicts)."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(
        {
            "format": CHECKPOINT_FORMAT,
            "algo": learner.algo,
            "observation_scaling": OBS_SCALING,
            "actor": learner.actor.state_dict(),
            "train_state": learner.state_dict(),
            **meta,
        },
        tmp,
    )
    os.replace(tmp, path)


BUFFER_STAMP = "uavsim.json"


def dump_buffer(path: Path, learner: Learner, stamp: dict) -> Path | None:
    """Write the replay buffer (torchrl's ``dumps``) into ``<path>.tmp``,
    stamped with ``stamp`` (the checkpoint it goes with) once complete;
    :func:`commit_buffer` then swaps it in. Returns the folder, or None for an
    empty buffer (nothing written).

    The two steps go either side of the checkpoint they belong to, so that
    a run killed at any moment leaves, in ``path`` or ``<path>.tmp``, a
    complete buffer with its checkpoint's stamp (see :func:`find_buffer`).
    """
    if len(learner.buffer) == 0:
        return None
    tmp = Path(path).with_name(Path(path).name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    learner.buffer.dumps(tmp)
    (tmp / BUFFER_STAMP).write_text(json.dumps(stamp))
    return tmp


def commit_buffer(path: Path) -> None:
    """Swap ``<path>.tmp`` (from :func:`dump_buffer`) in as ``path``."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    old = path.with_name(path.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def buffer_stamp(path: Path) -> dict | None:
    """The stamp of a buffer folder written by :func:`dump_buffer`, or None."""
    f = Path(path) / BUFFER_STAMP
    return json.loads(f.read_text()) if f.is_file() else None


def remove_buffer(path: Path) -> bool:
    """Delete a saved buffer (``path`` and its ``.tmp`` and ``.old`` companions); True if there was one."""
    path = Path(path)
    found = False
    for p in (path, path.with_name(path.name + ".tmp"), path.with_name(path.name + ".old")):
        if p.exists():
            found = True
            shutil.rmtree(p, ignore_errors=True)
    return found


def find_buffer(path: Path, stamp: dict) -> tuple[Path | None, list[dict]]:
    """The folder among ``path`` and ``<path>.tmp`` whose stamp is ``stamp`` (None if none), and the
    other stamps found."""
    path = Path(path)
    seen = []
    # (.old never holds the newest checkpoint's buffer: commit_buffer moves the
    # previous one there, after the new one is complete in .tmp)
    for cand in (path, path.with_name(path.name + ".tmp")):
        st = buffer_stamp(cand)
        if st is None:
            continue
        if st == stamp:
            return cand, seen
        seen.append(st)
    return None, seen


def load_buffer(path: Path, learner: Learner) -> int:
    """Refill ``learner``'s replay buffer from a :func:`dump_buffer` folder; returns its length."""
    learner.buffer.loads(Path(path))
    return len(learner.buffer)


def load_policy(path: Path):
    """(actor module in eval mode, checkpoint dict) from a policy or full checkpoint."""
    ck = torch.load(Path(path), map_location="cpu", weights_only=False)
    if ck.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a uavsim policy checkpoint")
    actor = make_actor(ck["algo"])
    with torch.no_grad():
        actor(TensorDict({"observation": torch.zeros(1, 13)}, batch_size=[1]))
    actor.load_state_dict(ck["actor"])
    actor.eval()
    return actor, ck
