"""Policies as the collector and the evaluations run them."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type


class GroupPolicy(TensorDictModuleBase):
    """Runs one flat policy per group of a multi-agent tensordict (``(group, "observation")`` -> ``(group, "action")``)."""

    def __init__(self, policies: dict[str, nn.Module]):
        super().__init__()
        self.groups = list(policies)
        self.policies = nn.ModuleDict(policies)
        self.in_keys = [(g, "observation") for g in self.groups]
        self.out_keys = [(g, "action") for g in self.groups]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        """Each group's actions from its observations, in place."""
        for g in self.groups:
            sub = td.get(g)
            self.policies[g](sub)
            td.set(g, sub)
        return td


def actor_policy(actor) -> Callable[[np.ndarray], np.ndarray]:
    """A deterministic numpy policy (NORMALIZED observations -> actions in [0, 1]) from a torchrl
    actor (SAC: the TanhNormal's mode; TD3/DDPG: no noise), on whatever device the actor is."""
    device = next(actor.parameters()).device

    def act(obs_normalized: np.ndarray) -> np.ndarray:
        obs = torch.as_tensor(obs_normalized, dtype=torch.float32, device=device)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            a = actor(TensorDict({"observation": obs}, batch_size=[len(obs)])).get("action")
        # (float32 rounding only: the squashing keeps the action in [0, 1])
        return np.clip(a.double().cpu().numpy(), 0.0, 1.0)

    return act


def normalized(policy: Callable[[np.ndarray], np.ndarray], scale) -> Callable[[np.ndarray], np.ndarray]:
    """A raw-observation policy from a NORMALIZED-observation one (raw = NORMALIZED x ``scale``)."""
    return lambda raw: policy(raw / scale)
