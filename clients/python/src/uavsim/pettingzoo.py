"""PettingZoo environment of the intercept scenario: agents ``"evader"`` and ``"interceptor"``.

:func:`parallel_env` returns a :class:`UavParallelEnv`: one server session of
one world with both roles joined from this process. Each step sends both
agents' actions with both requests in flight together (the server's tick
barrier waits for both), then returns the per-agent dictionaries.

Observations are the 13 raw SI values of each role (float64 by default);
actions (a1, a2) in [0, 1]. ``infos[agent]`` carries ``dt_min``, ``outcome``
(a :class:`uavsim.Outcome`) and ``episode_steps``. Both agents' episodes end
together (the interceptor's ends when the evader's does).

:func:`env` gives the AEC form (PettingZoo's ``parallel_to_aec`` conversion).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from .client import reset_together, step_together
from .client.shard import open_shards, resolve_address
from .enums import AutoresetMode, Outcome, Role, Scenario
from .spaces import boxes

__all__ = ["UavParallelEnv", "parallel_env", "env", "AGENTS"]

#: The agents, in the server's role order.
AGENTS = ("evader", "interceptor")
_ROLES = {"evader": Role.EVADER, "interceptor": Role.INTERCEPTOR}


class UavParallelEnv(ParallelEnv):
    """The intercept scenario as a PettingZoo :class:`~pettingzoo.ParallelEnv`.

    Args:
        address: ``"host:port"`` of the server (default ``$UAVSIM_ADDRESS``).
        seed: session seed (else random); ``reset(seed=...)`` re-seeds.
        settings: simulation overrides by dotted path.
        observation_scaling: ``"raw"`` (default) or ``"normalized"``.
        dtype: float dtype of spaces and observations (default float64).
        clip_actions: clip finite actions into [0, 1] before sending instead
            of raising :class:`ValueError`.
        timeout: per-call deadline in seconds.
        label: session label.
        action_repeat: control periods each step holds the actions for (1 to 100; see :meth:`uavsim.Client.create_session`).
        dimensions: 2 (default) or 3, two quadrotors in the 3-D world (27
            observations and 4 rotor commands per agent).
        render_mode: must be ``None``.

    Attributes:
        session_id: the server session's id.
    """

    metadata = {"name": "uavsim_intercept_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self,
        address: str | None = None,
        *,
        seed: int | None = None,
        settings: Mapping[str, Any] | None = None,
        observation_scaling: str | None = None,
        dtype=np.float64,
        clip_actions: bool = False,
        timeout: float = 30.0,
        label: str = "",
        action_repeat: int = 1,
        dimensions: int = 2,
        render_mode: str | None = None,
    ):
        """Connect, create the session and join both roles."""
        if render_mode is not None:
            raise ValueError(f"uavsim envs do not render (render_mode={render_mode!r})")
        self.render_mode = None
        address = resolve_address(address)
        if not isinstance(address, str):
            raise ValueError("the PettingZoo env takes one address")
        self.possible_agents = list(AGENTS)
        self.agents = []
        self._shards = open_shards(
            address,
            Scenario.INTERCEPT,
            1,
            [_ROLES[name] for name in AGENTS],
            seed=seed,
            settings=settings,
            autoreset=AutoresetMode.DISABLED,
            observation_scaling=observation_scaling,
            clip=clip_actions,
            timeout=timeout,
            label=label or "pettingzoo intercept",
            action_repeat=action_repeat,
            dimensions=dimensions,
        )
        self._closed = False
        self._agents = {name: self._shards.agent(_ROLES[name]) for name in AGENTS}
        session = self._shards.sessions[0]
        self.session_id = session.session_id
        self._dtype = np.dtype(dtype)
        spec = session.spec
        self._obs_spaces = {}
        self._act_spaces = {}
        for name in AGENTS:
            o, a = boxes(spec.role(_ROLES[name]), self._dtype, spec.observation_size, spec.action_size)
            self._obs_spaces[name] = o
            self._act_spaces[name] = a
        self.observation_spaces = dict(self._obs_spaces)
        self.action_spaces = dict(self._act_spaces)
        self._idle_action = np.zeros((1, spec.action_size))

    def observation_space(self, agent: str):
        """The (cached) observation Box of ``agent``."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str):
        """The (cached) action Box of ``agent``."""
        return self._act_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Reset the world (both roles in one reset tick); returns ``(observations, infos)``."""
        results = reset_together([self._agents[a] for a in AGENTS], seed=seed)
        self.agents = list(AGENTS)
        obs = {a: r.observations[0].astype(self._dtype) for a, r in zip(AGENTS, results)}
        infos = {
            a: {"dt_min": float(r.dt_min[0]), "outcome": Outcome.RUNNING, "episode_steps": 0}
            for a, r in zip(AGENTS, results)
        }
        return obs, infos

    def step(self, actions: dict[str, Any]):
        """Step both roles together; returns the five per-agent dictionaries.

        Every live agent needs an action; an agent already done (never the
        case today, both end together) is sent zero thrust.
        """
        if not self.agents:
            return {}, {}, {}, {}, {}
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for live agent(s) {missing}")
        batch = [
            np.asarray(actions[a], dtype=np.float64).reshape(1, -1) if a in self.agents else self._idle_action
            for a in AGENTS
        ]
        results = step_together([self._agents[a] for a in AGENTS], batch)
        live = list(self.agents)
        obs, rew, term, trunc, infos = {}, {}, {}, {}, {}
        for a, r in zip(AGENTS, results):
            if a not in live:
                continue
            obs[a] = r.observations[0].astype(self._dtype)
            rew[a] = float(r.rewards[0])
            term[a] = bool(r.terminated[0])
            trunc[a] = bool(r.truncated[0])
            infos[a] = {
                "dt_min": float(r.dt_min[0]),
                "outcome": Outcome(int(r.outcome[0])),
                "episode_steps": int(r.episode_steps[0]),
            }
        self.agents = [a for a in live if not (term[a] or trunc[a])]
        return obs, rew, term, trunc, infos

    def render(self):
        """No rendering (returns ``None``)."""
        return None

    def close(self):
        """Leave both roles, close the session and disconnect (idempotent)."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        self._shards.close()


def parallel_env(address: str | None = None, **kwargs) -> UavParallelEnv:
    """The intercept scenario as a PettingZoo parallel env (see :class:`UavParallelEnv`)."""
    return UavParallelEnv(address, **kwargs)


def env(address: str | None = None, **kwargs):
    """The intercept scenario as a PettingZoo AEC env (``parallel_to_aec`` of :func:`parallel_env`)."""
    return parallel_to_aec(parallel_env(address, **kwargs))
