"""Networks, hyper-parameters and the :class:`Learner` (torchrl SAC, TD3, DDPG).

Actor and critics are 400-300 ReLU MLPs (the paper). Every policy is
tanh-squashed into the action box [0, 1]^2 (SAC: a TanhNormal with low=0,
high=1; TD3/DDPG: a TanhModule onto [0, 1], plus additive Gaussian
exploration noise projected back into the box), so the server never sees an
action outside [0, 1] and nothing is clipped silently.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler
from torchrl.modules import MLP, AdditiveGaussianModule, ProbabilisticActor, TanhModule, TanhNormal, ValueOperator
from torchrl.objectives import DDPGLoss, SACLoss, SoftUpdate, TD3Loss

from .options import ALGOS, AlgoConfig

__all__ = ["ALGOS", "AlgoConfig", "Learner", "make_actor", "make_critic", "resolve_device", "updates_due"]

HIDDEN = (400, 300)
#: The observation scaling every policy is trained and evaluated on.
OBS_SCALING = "normalized"

#: ``actor_loss(learner, sample, losses) -> losses``: a change to the actor's
#: loss on each gradient step (behaviour cloning, say); extra ``loss_*`` keys
#: it sets are averaged and reported with the others.
ActorLossHook = Callable[["Learner", TensorDictBase, TensorDictBase], TensorDictBase]


def resolve_device(name: str) -> torch.device:
    """``auto``: CUDA where torch sees a GPU, else the CPU; ``cpu`` / ``cuda`` as given."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise SystemExit("--device cuda: torch sees no CUDA device (try --device auto)")
    return torch.device(name)


def action_spec(act_dim: int = 2, device: torch.device | str = "cpu") -> Bounded:
    """The action box [0, 1]^act_dim of one world."""
    return Bounded(low=0.0, high=1.0, shape=(act_dim,), dtype=torch.float32, device=device)


def make_actor(algo: str, obs_dim: int = 13, act_dim: int = 2, device: torch.device | str = "cpu"):
    """The policy network (keys ``observation`` -> ``action``), actions in [0, 1], on ``device``."""
    spec = action_spec(act_dim, device)
    if algo == "sac":
        net = nn.Sequential(
            MLP(in_features=obs_dim, out_features=2 * act_dim, num_cells=list(HIDDEN), activation_class=nn.ReLU),
            NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=1e-4),
        )
        module = TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"])
        actor = ProbabilisticActor(
            module,
            in_keys=["loc", "scale"],
            out_keys=["action"],
            spec=spec,
            distribution_class=TanhNormal,
            distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
            return_log_prob=False,
        )
    elif algo in ("td3", "ddpg"):
        net = MLP(in_features=obs_dim, out_features=act_dim, num_cells=list(HIDDEN), activation_class=nn.ReLU)
        actor = TensorDictSequential(
            TensorDictModule(net, in_keys=["observation"], out_keys=["param"]),
            TanhModule(in_keys=["param"], out_keys=["action"], spec=spec),
        )
    else:
        raise ValueError(f"unknown algo {algo!r}; expected one of {ALGOS}")
    return actor.to(device)


def make_critic(obs_dim: int = 13, act_dim: int = 2, device: torch.device | str = "cpu") -> ValueOperator:
    """Q(s, a): 400-300 ReLU on the concatenated observation and action."""
    net = MLP(in_features=obs_dim + act_dim, out_features=1, num_cells=list(HIDDEN), activation_class=nn.ReLU)
    return ValueOperator(net, in_keys=["observation", "action"], out_keys=["state_action_value"]).to(device)


def _noisy(actor, spec: Bounded, sigma: float):
    """TD3/DDPG exploration: constant Gaussian noise on the action, projected into the box."""
    return TensorDictSequential(
        actor, AdditiveGaussianModule(spec=spec, sigma_init=sigma, sigma_end=sigma, annealing_num_steps=1)
    )


class Learner:
    """One agent: actor, critic(s), torchrl loss, optimizers, target updates and replay buffer."""

    def __init__(
        self,
        algo: str,
        cfg: AlgoConfig,
        *,
        obs_dim: int = 13,
        act_dim: int = 2,
        device: torch.device | str = "cpu",
        actor_loss: ActorLossHook | None = None,
    ):
        """Networks, optimizers and replay buffer live on ``device``. ``actor_loss``
        (see :data:`ActorLossHook`) changes the actor's loss on every step."""
        self.algo, self.cfg, self.device = algo, cfg, torch.device(device)
        self.actor_loss = actor_loss
        self.actor = make_actor(algo, obs_dim, act_dim, self.device)
        critic = make_critic(obs_dim, act_dim, self.device)
        spec = action_spec(act_dim, self.device)
        # Lazy shapes are set by a first forward, which the losses need.
        dummy = TensorDict({"observation": torch.zeros(4, obs_dim, device=self.device)}, batch_size=[4])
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
            self.explore = _noisy(self.actor, spec, cfg.expl_sigma)
        else:
            self.loss = DDPGLoss(self.actor, critic, loss_function="l2")
            self.explore = _noisy(self.actor, spec, cfg.expl_sigma)
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.target = SoftUpdate(self.loss, tau=cfg.tau)
        actor_params = list(self.loss.actor_network_params.flatten_keys().values())
        critic_td = self.loss.value_network_params if algo == "ddpg" else self.loss.qvalue_network_params
        self.opt_actor = torch.optim.Adam(actor_params, lr=cfg.lr_actor)
        self.opt_critic = torch.optim.Adam(list(critic_td.flatten_keys().values()), lr=cfg.lr_critic)
        self.opt_alpha = torch.optim.Adam([self.loss.log_alpha], lr=cfg.lr_alpha) if algo == "sac" else None
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.buffer_size, device=self.device),
            sampler=RandomSampler(),
            batch_size=cfg.batch_size,
        )
        self.num_updates = 0
        self.last_losses: dict[str, float] = {}

    def extend(self, flat: TensorDictBase) -> None:
        """Add transitions (a flat tensordict, see :func:`uavsim.rl.buffer.transitions`)."""
        self.buffer.extend(flat.reshape(-1).to(self.device))

    def _step(self, out: TensorDictBase) -> tuple[str, ...]:
        """One optimizer step on the losses ``out``; returns the keys to report."""
        if self.algo == "sac":
            opts = (self.opt_actor, self.opt_critic, self.opt_alpha)
            for o in opts:
                o.zero_grad()
            (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
            for o in opts:
                o.step()
            return ("loss_actor", "loss_qvalue", "loss_alpha", "alpha")
        self.opt_critic.zero_grad()
        self.opt_actor.zero_grad()
        if self.algo == "td3":
            # TD3's delayed policy updates: the actor steps on every policy_delay-th step only.
            if self.num_updates % self.cfg.policy_delay == 0:
                (out["loss_qvalue"] + out["loss_actor"]).backward()
                self.opt_actor.step()
            else:
                out["loss_qvalue"].backward()
            self.opt_critic.step()
            return ("loss_actor", "loss_qvalue")
        (out["loss_value"] + out["loss_actor"]).backward()
        self.opt_critic.step()
        self.opt_actor.step()
        return ("loss_actor", "loss_value")

    def update(self, n: int) -> dict[str, float]:
        """``n`` gradient steps; returns the mean of each loss (finite floats)."""
        sums: dict[str, float] = {}
        counts: dict[str, int] = {}
        for _ in range(n):
            sample = self.buffer.sample()
            out = self.loss(sample)
            if self.actor_loss is not None:
                out = self.actor_loss(self, sample, out)
            self.num_updates += 1
            keys = self._step(out)
            self.target.step()
            # A hook's own terms, on the steps where it set them.
            keys = (*keys, *(k for k in out.keys() if isinstance(k, str) and k.startswith("loss_") and k not in keys))
            for k in keys:
                sums[k] = sums.get(k, 0.0) + float(out[k].detach())
                counts[k] = counts.get(k, 0) + 1
        if n > 0:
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


def updates_due(frames: int, rate: float) -> int:
    """Gradient steps owed after ``frames`` frames collected while learning at
    ``rate`` per frame: floor(frames x rate). One product of the totals, so
    that no rounding accumulates over a long run (the 1e-9 absorbs a product
    such as 90 x 0.7 landing just under its integer)."""
    return int(math.floor(frames * rate + 1e-9))


def finite(losses: dict[str, float]) -> bool:
    """Whether every loss is a finite number."""
    return all(math.isfinite(v) for v in losses.values())
