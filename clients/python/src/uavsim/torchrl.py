"""torchrl environments backed by a uavsim server (extra ``uavsim-client[torch]``).

* :class:`UavEnv` - one role over N worlds of one session, an
  :class:`~torchrl.envs.EnvBase` with ``batch_size=[N]``. Keys:
  ``"observation"`` [N, 13], ``"dt_min"`` [N, 1], ``"outcome"`` [N, 1]
  (int64 :class:`uavsim.Outcome` values), ``"action"`` [N, 2] in [0, 1],
  ``"reward"`` [N, 1], ``"done"``/``"terminated"``/``"truncated"`` [N, 1].
  Partial resets: a ``"_reset"`` [N, 1] mask in the reset tensordict resets
  only those worlds (what torchrl's collectors and
  ``rollout(break_when_any_done=False)`` send). The server session runs with
  autoreset disabled, so torchrl decides when worlds reset.
* :class:`UavMultiAgentEnv` - the intercept scenario with both roles in this
  process, following torchrl's MARL conventions (as its PettingZoo wrapper):
  groups ``"evader"`` and ``"interceptor"`` of one agent each, with
  ``(group, "observation")`` [N, 1, 13], ``(group, "action")`` [N, 1, 2],
  ``(group, "reward")`` [N, 1, 1], ``(group, "done"|"terminated"|"truncated")``
  [N, 1, 1], plus root ``"done"``/``"terminated"``/``"truncated"`` [N, 1];
  ``env.group_map`` maps each group to its agent names.

Floating-point tensors are float32 by default (``dtype=`` to change; the
physics itself is f64 on the server). Actions are validated (finite, in
[0, 1]) unless ``clip_actions=True``, which clips finite values.
``set_seed(s)`` re-seeds the worlds at the next reset.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

try:
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase
except ImportError as _exc:  # pragma: no cover - depends on the install
    raise ImportError(
        f"uavsim.torchrl needs torch, torchrl and tensordict ({_exc}); install the extra from the repository: pip install './clients/python[torch]'"
    ) from _exc

from .client import Agent, ShardedAgent, reset_together, step_together
from .client.shard import open_shards, resolve_address
from .enums import AutoresetMode, Outcome, Role, Scenario

__all__ = ["UavEnv", "UavMultiAgentEnv"]

_NUM_OUTCOMES = len(Outcome)


def _obs_spec(role_spec, shape_prefix, obs_size, dtype, device):
    low = torch.as_tensor(role_spec.observation.low, dtype=dtype)
    high = torch.as_tensor(role_spec.observation.high, dtype=dtype)
    shape = (*shape_prefix, obs_size)
    if low.numel() == obs_size and torch.isfinite(low).all() and torch.isfinite(high).all():
        return Bounded(
            low=low.expand(shape).clone(), high=high.expand(shape).clone(), shape=shape, dtype=dtype, device=device
        )
    return Unbounded(shape=shape, dtype=dtype, device=device)


def _done_specs(shape, device):
    return {
        k: Categorical(n=2, shape=shape, dtype=torch.bool, device=device) for k in ("done", "terminated", "truncated")
    }


def _reset_mask(tensordict: TensorDictBase | None, keys, n: int) -> np.ndarray | None:
    """World mask from the ``_reset`` entries present, or ``None`` for a full reset."""
    if tensordict is None:
        return None
    mask = None
    for key in keys:
        r = tensordict.get(key, None)
        if r is None:
            continue
        r = r.reshape(n, -1).any(-1).cpu().numpy()
        mask = r if mask is None else (mask | r)
    if mask is None or mask.all():
        return None
    return mask


def _close(env: UavEnv | UavMultiAgentEnv, raise_if_closed: bool) -> None:
    """Close ``env``'s sessions, then its torchrl side even when that failed."""
    try:
        env._shards.close()
    finally:
        try:
            EnvBase.close(env, raise_if_closed=raise_if_closed)
        except TypeError:  # older torchrl without raise_if_closed
            EnvBase.close(env)


def _to_numpy_actions(action: torch.Tensor, n: int, size: int) -> np.ndarray:
    return action.detach().to("cpu", torch.float64).reshape(n, size).numpy()


class UavEnv(EnvBase):
    """N worlds of one role as a batched torchrl environment.

    Args:
        address: ``"host:port"`` (default ``$UAVSIM_ADDRESS``), or a list of
            addresses to spread the worlds over several servers.
        scenario: ``"fly_to_point"``, ``"evade"`` or ``"intercept"``.
        num_envs: number of worlds N (the env's batch size).
        role: the role this env plays (``"interceptor"`` only in intercept).
        session: the join ticket (``"<session_id>:<join_secret>"``) of an
            existing session to join (e.g. another process's
            ``env.join_ticket``, created with ``opponent="agent"``) instead of
            creating one.
        opponent: intercept only: ``"baseline"`` (default) or ``"agent"``
            (another process joins the other role with this env's
            ``join_ticket``).
        seed: session seed (else random).
        settings, observation_scaling, timeout, label, action_repeat, dimensions: see
            :meth:`uavsim.Client.create_session` (``dimensions=3``: the
            quadrotor world, fly_to_point and evade so far).
        dtype: floating dtype of observations, actions and rewards (default float32).
        device: torch device of the tensors (default cpu).
        clip_actions: clip finite actions into [0, 1] instead of raising.
        partner_wait: with another process playing the other role, seconds
            a reset or step waits for it (see :class:`uavsim.envs.UavEnv`).
        shared_memory: with one server on this host, step through its
            doorbell and take the results through shared memory
            (:meth:`uavsim.Agent.share_results`; the same results). Default
            True; it falls back to the network by itself. ``shares_results``
            tells which.
    """

    def __init__(
        self,
        address: str | Sequence[str] | None = None,
        scenario: Scenario | str = Scenario.FLY_TO_POINT,
        num_envs: int = 1,
        *,
        role: Role | str = Role.EVADER,
        session: str | None = None,
        opponent: str | None = None,
        seed: int | None = None,
        settings: Mapping[str, Any] | None = None,
        observation_scaling: str | None = None,
        dtype: torch.dtype = torch.float32,
        device: str | torch.device | None = None,
        clip_actions: bool = False,
        timeout: float = 30.0,
        partner_wait: float = 60.0,
        label: str = "",
        action_repeat: int = 1,
        dimensions: int = 2,
        shared_memory: bool = True,
    ):
        """Connect, create (or join) the session(s) and build the specs."""
        self.role = Role.parse(role)
        scen = Scenario.parse(scenario)
        self._shards = open_shards(
            resolve_address(address),
            scen,
            num_envs,
            [self.role],
            session=session,
            opponent=opponent,
            seed=seed,
            settings=settings,
            autoreset=AutoresetMode.DISABLED,
            observation_scaling=observation_scaling,
            clip=clip_actions,
            timeout=timeout,
            partner_wait=partner_wait,
            label=label or f"torchrl {scen.short_name} {self.role.short_name}",
            action_repeat=action_repeat,
            dimensions=dimensions,
        )
        self._agent = self._shards.agent(self.role)
        # One session's unary steps only (shards step through futures).
        share = shared_memory and isinstance(self._agent, Agent)
        #: True when step results come through shared memory.
        self.shares_results = bool(share and self._agent.share_results())
        spec = self._agent.spec
        self.num_envs = spec.num_worlds
        self.session_id = self._shards.session_ids[0]
        #: What a partner process passes as ``session=`` (the first shard's).
        self.join_ticket = self._shards.join_tickets[0]
        self.scenario = spec.scenario
        self.spec_info = spec
        self._dtype = dtype
        self._obs_size = spec.observation_size
        self._act_size = spec.action_size
        self._pending_seed: int | None = None
        super().__init__(device=device, batch_size=torch.Size([self.num_envs]))
        n = self.num_envs
        dev = self.device
        self.observation_spec = Composite(
            observation=_obs_spec(self._agent.role_spec, (n,), self._obs_size, dtype, dev),
            dt_min=Unbounded(shape=(n, 1), dtype=dtype, device=dev),
            outcome=Categorical(n=_NUM_OUTCOMES, shape=(n, 1), dtype=torch.int64, device=dev),
            shape=(n,),
            device=dev,
        )
        self.action_spec = Bounded(low=0.0, high=1.0, shape=(n, self._act_size), dtype=dtype, device=dev)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=dtype, device=dev)
        self.done_spec = Composite(**_done_specs((n, 1), dev), shape=(n,), device=dev)

    @property
    def agent(self) -> Agent | ShardedAgent:
        """The underlying :class:`uavsim.Agent` (or :class:`uavsim.ShardedAgent`)."""
        return self._agent

    def _set_seed(self, seed: int | None) -> None:
        """Re-seed the worlds at the next reset (world i's episodes derive from (seed, i, k))."""
        self._pending_seed = None if seed is None else int(seed)

    def _tensor(self, arr: np.ndarray, dtype=None) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(arr)).to(device=self.device, dtype=dtype or self._dtype)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.num_envs
        mask = _reset_mask(tensordict, ["_reset"], n)
        seed, self._pending_seed = self._pending_seed, None
        obs, dt_min = self._agent.reset(mask=mask, seed=seed)
        zeros = torch.zeros((n, 1), dtype=torch.bool, device=self.device)
        return TensorDict(
            {
                "observation": self._tensor(obs),
                "dt_min": self._tensor(dt_min).reshape(n, 1),
                "outcome": torch.zeros((n, 1), dtype=torch.int64, device=self.device),
                "done": zeros,
                "terminated": zeros.clone(),
                "truncated": zeros.clone(),
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = self.num_envs
        res = self._agent.step(_to_numpy_actions(tensordict.get("action"), n, self._act_size))
        term = torch.from_numpy(res.terminated).to(self.device).reshape(n, 1)
        trunc = torch.from_numpy(res.truncated).to(self.device).reshape(n, 1)
        return TensorDict(
            {
                "observation": self._tensor(res.observations),
                "dt_min": self._tensor(res.dt_min).reshape(n, 1),
                "outcome": self._tensor(res.outcome, torch.int64).reshape(n, 1),
                "reward": self._tensor(res.rewards).reshape(n, 1),
                "done": term | trunc,
                "terminated": term,
                "truncated": trunc,
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Leave, close the sessions this env created and disconnect."""
        _close(self, raise_if_closed)


class UavMultiAgentEnv(EnvBase):
    """The intercept scenario with both roles driven from this process (torchrl MARL layout).

    Groups ``"evader"`` and ``"interceptor"`` hold one agent each (see the
    module docstring for the keys). Both roles' requests are in flight
    together, as the server's tick barrier requires.

    Args:
        address: ``"host:port"`` (default ``$UAVSIM_ADDRESS``).
        num_envs: number of worlds N.
        seed, settings, observation_scaling, timeout, label, action_repeat: as for :class:`UavEnv`.
        dtype, device, clip_actions, dimensions: as for :class:`UavEnv`.
    """

    #: group name -> agent names (one agent per group).
    group_map = {"evader": ["evader"], "interceptor": ["interceptor"]}

    def __init__(
        self,
        address: str | None = None,
        num_envs: int = 1,
        *,
        seed: int | None = None,
        settings: Mapping[str, Any] | None = None,
        observation_scaling: str | None = None,
        dtype: torch.dtype = torch.float32,
        device: str | torch.device | None = None,
        clip_actions: bool = False,
        timeout: float = 30.0,
        label: str = "",
        action_repeat: int = 1,
        dimensions: int = 2,
    ):
        """Connect, create the session, join both roles and build the specs."""
        address = resolve_address(address)
        if not isinstance(address, str):
            raise ValueError("UavMultiAgentEnv takes one address")
        self._shards = open_shards(
            address,
            Scenario.INTERCEPT,
            num_envs,
            [Role.parse(g) for g in self.group_map],
            seed=seed,
            settings=settings,
            autoreset=AutoresetMode.DISABLED,
            observation_scaling=observation_scaling,
            clip=clip_actions,
            timeout=timeout,
            label=label or "torchrl multi-agent intercept",
            action_repeat=action_repeat,
            dimensions=dimensions,
        )
        self._agents = {g: self._shards.agent(g) for g in self.group_map}
        session = self._shards.sessions[0]
        spec = session.spec
        self.session_id = session.session_id
        self.spec_info = spec
        self.num_envs = spec.num_worlds
        self._dtype = dtype
        self._obs_size = spec.observation_size
        self._act_size = spec.action_size
        self._pending_seed: int | None = None
        super().__init__(device=device, batch_size=torch.Size([self.num_envs]))
        n, dev = self.num_envs, self.device
        obs, act, rew, done = {}, {}, {}, {}
        for g in self.group_map:
            rs = spec.role(Role.parse(g))
            obs[g] = Composite(
                observation=_obs_spec(rs, (n, 1), self._obs_size, dtype, dev),
                dt_min=Unbounded(shape=(n, 1, 1), dtype=dtype, device=dev),
                shape=(n, 1),
                device=dev,
            )
            act[g] = Composite(
                action=Bounded(low=0.0, high=1.0, shape=(n, 1, self._act_size), dtype=dtype, device=dev),
                shape=(n, 1),
                device=dev,
            )
            rew[g] = Composite(reward=Unbounded(shape=(n, 1, 1), dtype=dtype, device=dev), shape=(n, 1), device=dev)
            done[g] = Composite(**_done_specs((n, 1, 1), dev), shape=(n, 1), device=dev)
        self.observation_spec = Composite(
            **obs,
            outcome=Categorical(n=_NUM_OUTCOMES, shape=(n, 1), dtype=torch.int64, device=dev),
            shape=(n,),
            device=dev,
        )
        self.action_spec = Composite(**act, shape=(n,), device=dev)
        self.reward_spec = Composite(**rew, shape=(n,), device=dev)
        self.done_spec = Composite(**_done_specs((n, 1), dev), **done, shape=(n,), device=dev)

    def _set_seed(self, seed: int | None) -> None:
        """Re-seed the worlds at the next reset."""
        self._pending_seed = None if seed is None else int(seed)

    def _tensor(self, arr: np.ndarray, dtype=None) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(arr)).to(device=self.device, dtype=dtype or self._dtype)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.num_envs
        keys = ["_reset"] + [(g, "_reset") for g in self.group_map]
        mask = _reset_mask(tensordict, keys, n)
        seed, self._pending_seed = self._pending_seed, None
        results = reset_together([self._agents[g] for g in self.group_map], mask=mask, seed=seed)
        out = {
            "outcome": torch.zeros((n, 1), dtype=torch.int64, device=self.device),
            **self._zero_done((n, 1)),
        }
        for g, (obs, dt_min) in zip(self.group_map, results):
            out[g] = TensorDict(
                {
                    "observation": self._tensor(obs).reshape(n, 1, self._obs_size),
                    "dt_min": self._tensor(dt_min).reshape(n, 1, 1),
                    **self._zero_done((n, 1, 1)),
                },
                batch_size=(n, 1),
                device=self.device,
            )
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _zero_done(self, shape):
        z = torch.zeros(shape, dtype=torch.bool, device=self.device)
        return {"done": z, "terminated": z.clone(), "truncated": z.clone()}

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = self.num_envs
        actions = [_to_numpy_actions(tensordict.get((g, "action")), n, self._act_size) for g in self.group_map]
        results = step_together([self._agents[g] for g in self.group_map], actions)
        out: dict = {}
        any_term = torch.zeros((n, 1), dtype=torch.bool, device=self.device)
        any_trunc = torch.zeros_like(any_term)
        for g, r in zip(self.group_map, results):
            term = torch.from_numpy(r.terminated).to(self.device).reshape(n, 1, 1)
            trunc = torch.from_numpy(r.truncated).to(self.device).reshape(n, 1, 1)
            any_term |= term.reshape(n, 1)
            any_trunc |= trunc.reshape(n, 1)
            out[g] = TensorDict(
                {
                    "observation": self._tensor(r.observations).reshape(n, 1, self._obs_size),
                    "dt_min": self._tensor(r.dt_min).reshape(n, 1, 1),
                    "reward": self._tensor(r.rewards).reshape(n, 1, 1),
                    "done": term | trunc,
                    "terminated": term,
                    "truncated": trunc,
                },
                batch_size=(n, 1),
                device=self.device,
            )
        out["outcome"] = self._tensor(results[0].outcome, torch.int64).reshape(n, 1)
        out["terminated"] = any_term
        out["truncated"] = any_trunc
        out["done"] = any_term | any_trunc
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Leave both roles, close the session and disconnect."""
        _close(self, raise_if_closed)
