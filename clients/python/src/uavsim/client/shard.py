"""Several agents at once: stepping them together, and one role spread over
several sessions and servers (:class:`ShardedAgent`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from .. import _codec
from ..errors import UavsimError
from .agent import Agent, StepFuture
from .types import ResetResult, RoleSpec, StepResult

__all__ = ["ShardedAgent", "reset_together", "step_together"]


def step_together(agents: Sequence[Agent], actions: Sequence[Any]) -> list[StepResult]:
    """Step several agents with all requests in flight together.

    This is what a single process controlling both roles of a two-agent
    session needs: the server's tick completes only when both sent theirs.
    All actions are validated before anything is sent.
    """
    reqs = [a._step_request(x) for a, x in zip(agents, actions, strict=True)]
    futs = [a._future("Step", r, a._decode_step, None) for a, r in zip(agents, reqs)]
    return _gather(futs)


def reset_together(agents: Sequence[Agent], mask=None, seed: int | None = None) -> list[ResetResult]:
    """Reset several agents (same mask and seed) with all requests in flight together."""
    futs = [a.reset_async(mask, seed) for a in agents]
    return _gather(futs)


def _gather(futs: Sequence[StepFuture]) -> list:
    results, first_err = [], None
    for f in futs:
        try:
            results.append(f.result())
        except UavsimError as exc:
            results.append(None)
            first_err = first_err or exc
    if first_err is not None:
        raise first_err
    return results


class ShardedAgent:
    """One role over several sessions (possibly on several servers), seen as one batch.

    Worlds ``[offsets[j], offsets[j+1])`` live in ``agents[j]``. Steps and
    resets go to all shards concurrently and the results are concatenated.
    It offers the parts of the :class:`Agent` interface the environments use
    (``num_worlds``, ``spec``, ``role``, ``role_spec``, ``reset``, ``step``,
    ``reset_async``/``step_async`` returning futures).

    Shards created with one seed and consecutive ``first_world_index``
    values replay exactly what a single session of all their worlds would,
    however they are split.
    """

    def __init__(self, agents: Sequence[Agent]):
        """Group already joined agents (same scenario and role)."""
        if not agents:
            raise ValueError("ShardedAgent needs at least one agent")
        self.agents = list(agents)
        self.role = self.agents[0].role
        sizes = [a.num_worlds for a in self.agents]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.spec = replace(self.agents[0].spec, num_worlds=int(self.offsets[-1]))
        self.clip = self.agents[0].clip

    @property
    def num_worlds(self) -> int:
        """Total number of worlds."""
        return self.spec.num_worlds

    @property
    def role_spec(self) -> RoleSpec:
        """The :class:`RoleSpec` of the role."""
        return self.spec.role(self.role)

    @property
    def session_ids(self) -> list[str]:
        """The session id of each shard."""
        return [a.session_id for a in self.agents]

    def _split(self, arr):
        return [arr[self.offsets[j] : self.offsets[j + 1]] for j in range(len(self.agents))]

    def reset_async(self, mask=None, seed: int | None = None) -> _MultiFuture:
        """Reset every shard concurrently. Shards are sessions created with
        consecutive ``first_world_index`` values, so one ``seed`` for all of
        them replays exactly what a single session would."""
        masks = [None] * len(self.agents) if mask is None else self._split(np.asarray(mask))
        futs = [a.reset_async(m, seed) for a, m in zip(self.agents, masks)]
        return _MultiFuture(futs, ResetResult)

    def reset(self, mask=None, seed: int | None = None) -> ResetResult:
        """Reset worlds on every shard (see :meth:`Agent.reset`)."""
        return self.reset_async(mask, seed).result()

    def step_async(self, actions, *, clip: bool | None = None) -> _MultiFuture:
        """Step every shard concurrently (actions validated first)."""
        a = _codec.validate_actions(
            actions, self.num_worlds, self.spec.action_size, clip=self.clip if clip is None else clip
        )
        reqs = [ag._step_request(part, validate=False) for ag, part in zip(self.agents, self._split(a))]
        futs = [ag._future("Step", r, ag._decode_step, None) for ag, r in zip(self.agents, reqs)]
        return _MultiFuture(futs, StepResult)

    def step(self, actions, *, clip: bool | None = None) -> StepResult:
        """Step all worlds (see :meth:`Agent.step`)."""
        return self.step_async(actions, clip=clip).result()

    def leave(self) -> None:
        """Leave every shard."""
        for a in self.agents:
            a.leave()


class _MultiFuture:
    """The futures of a :class:`ShardedAgent` call, concatenated on :meth:`result`."""

    def __init__(self, futs, kind):
        self._futs = futs
        self._kind = kind

    def result(self, timeout: float | None = None):
        """Gather and concatenate the shards' results.

        ``timeout`` is taken for the :class:`StepFuture` interface only: each
        shard's call keeps the deadline it was started with.
        """
        return self._kind.concatenate(_gather(self._futs))
