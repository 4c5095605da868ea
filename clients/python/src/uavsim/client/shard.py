"""Several agents at once: stepping them together, one role spread over
several sessions and servers (:class:`ShardedAgent`), and
:func:`open_shards`, which creates (or joins) the sessions behind an
environment.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from .. import _codec
from ..enums import AutoresetMode, ObservationScaling, Role, Scenario
from ..errors import UavsimError
from .agent import Agent, StepFuture
from .client import Client, Session, random_seed
from .types import ResetResult, RoleLike, RoleSpec, StepResult

__all__ = [
    "ShardedAgent",
    "Shards",
    "open_shards",
    "reset_together",
    "resolve_address",
    "step_together",
]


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

    Shards made by :func:`open_shards` share one seed and have consecutive
    ``first_world_index`` values, so the worlds replay exactly what a single
    session of all of them would, however they are split.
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


# --------------------------------------------------------------------------
# The sessions behind an environment
# --------------------------------------------------------------------------


def resolve_address(address: str | Sequence[str] | None) -> str | list:
    """Return ``address``, or ``$UAVSIM_ADDRESS`` when it is ``None``.

    Raises:
        ValueError: neither is given.
    """
    if address is None:
        address = os.environ.get("UAVSIM_ADDRESS")
    if not address:
        raise ValueError("no uavsim server address: pass address='host:port' or set UAVSIM_ADDRESS")
    if isinstance(address, str):
        return address
    return list(address)


def _agent_roles(scenario: Scenario, roles: Sequence[Role], opponent: str | None) -> list[Role]:
    """The ``agent_roles`` of a session created for playing ``roles``."""
    if len(roles) > 1:
        # Every role is played here: there is no opponent to choose.
        return list(roles)
    (role,) = roles
    if scenario != Scenario.INTERCEPT:
        if role != Role.EVADER:
            raise ValueError(f"the {scenario.short_name} scenario has only the evader role, not {role.short_name}")
        if opponent not in (None, "baseline"):
            raise ValueError(f"opponent={opponent!r} applies only to the intercept scenario")
        return [Role.EVADER]
    opponent = opponent or "baseline"
    if opponent == "baseline":
        return [role]
    if opponent == "agent":
        return [Role.EVADER, Role.INTERCEPTOR]
    raise ValueError(f"opponent must be 'baseline' or 'agent', got {opponent!r}")


class Shards:
    """The clients, sessions and joined agents behind one environment, made
    by :func:`open_shards`: one shard (client, session, agents) per server.

    Attributes:
        clients: one :class:`uavsim.Client` per shard.
        sessions: the :class:`uavsim.Session` of each shard created here
            (empty when an existing session was joined).
        agents: role -> the :class:`uavsim.Agent` of that role in each shard.
    """

    def __init__(self):
        """Start empty; :func:`open_shards` fills it."""
        self.clients: list[Client] = []
        self.sessions: list[Session] = []
        self.agents: dict[Role, list[Agent]] = {}
        self._closed = False

    def agent(self, role: RoleLike) -> Agent | ShardedAgent:
        """``role`` over every shard: its :class:`uavsim.Agent` when there is
        one shard, else a :class:`ShardedAgent`."""
        agents = self.agents[Role.parse(role)]
        return agents[0] if len(agents) == 1 else ShardedAgent(agents)

    @property
    def session_ids(self) -> list[str]:
        """The session id of each shard."""
        return [a.session_id for a in next(iter(self.agents.values()))]

    @property
    def join_tickets(self) -> list[str | None]:
        """The join ticket of each shard's session (what a partner passes as
        ``session=``), ``None`` where its join secret is unknown."""
        return [c.join_ticket(sid) for c, sid in zip(self.clients, self.session_ids)]

    def close(self) -> None:
        """Leave every role, close the sessions created here and disconnect
        (idempotent).

        Raises:
            UavsimError: the first session that failed to close, once every
                session was tried and every client closed.
        """
        if self._closed:
            return
        self._closed = True
        first: UavsimError | None = None
        try:
            for agents in self.agents.values():
                for a in agents:
                    try:
                        a.leave()
                    except Exception:  # noqa: BLE001 - best effort: closing the session or the channel frees it
                        pass
            for s in self.sessions:
                try:
                    s.close()
                except UavsimError as exc:
                    first = first or exc
        finally:
            for c in self.clients:
                c.close()
        if first is not None:
            raise first


def open_shards(
    address: str | Sequence[str],
    scenario: Scenario | str | int,
    num_worlds: int,
    roles: Sequence[RoleLike],
    *,
    session: str | None = None,
    opponent: str | None = None,
    seed: int | None = None,
    settings: Mapping[str, Any] | None = None,
    autoreset: AutoresetMode | str | int | None = None,
    observation_scaling: ObservationScaling | str | int | None = None,
    clip: bool = False,
    timeout: float = 30.0,
    partner_wait: float = 0.0,
    label: str = "",
    action_repeat: int = 1,
    dimensions: int = 2,
) -> Shards:
    """Create (or join) the sessions of an environment and join ``roles`` in each.

    ``num_worlds`` worlds are spread as evenly as possible over one session
    per address, created with one seed and consecutive
    ``first_world_index`` values, so that together they replay exactly what
    a single session of ``num_worlds`` worlds would.

    Args:
        address: ``"host:port"``, or a list of them (one shard per server).
        scenario: the scenario of the sessions created.
        num_worlds: the worlds of all shards together (ignored with ``session``).
        roles: the roles this process plays; each is joined in every shard.
        session: the join ticket of an existing session to join instead of
            creating one (a single address only).
        opponent: with a single role of the intercept scenario,
            ``"baseline"`` (default: the server's pilot flies the other role)
            or ``"agent"`` (another process joins it).
        seed: the seed of every session created (default: one random seed).
        settings, autoreset, observation_scaling, label, action_repeat, dimensions: as for
            :meth:`uavsim.Client.create_session` (``action_repeat`` and
            ``dimensions`` only for sessions created here: a joined one has its creator's).
        clip: the agents' :attr:`uavsim.Agent.clip`.
        timeout: each client's call deadline in seconds.
        partner_wait: :attr:`uavsim.Agent.partner_wait` of agents in a
            session with more than one agent role.

    Raises:
        ValueError: ``session`` with several addresses, fewer worlds than
            addresses, or roles the scenario does not have.
        UavsimError: a client, session or join failed (what was opened is
            closed again).
    """
    addresses = [address] if isinstance(address, str) else list(address)
    if session is not None and len(addresses) != 1:
        raise ValueError("session= can only be joined on a single address")
    want = [Role.parse(r) for r in roles]
    num_worlds = int(num_worlds)
    if session is None:
        scen = Scenario.parse(scenario)
        agent_roles = _agent_roles(scen, want, opponent)
        if num_worlds < len(addresses):
            raise ValueError(f"num_envs={num_worlds} is smaller than the number of servers ({len(addresses)})")
        # One seed for all shards: world i of shard j is then world
        # first_world_index + i of a single session (see ShardedAgent).
        seed = random_seed() if seed is None else int(seed)
    shards = Shards()
    shards.agents = {r: [] for r in want}
    try:
        if session is not None:
            client = Client(addresses[0], timeout=timeout)
            shards.clients.append(client)
            for r in want:
                shards.agents[r].append(client.join(session, r, clip=clip))
        else:
            sizes = [len(c) for c in np.array_split(np.arange(num_worlds), len(addresses))]
            for addr, first, n in zip(addresses, np.cumsum([0, *sizes[:-1]]), sizes):
                client = Client(addr, timeout=timeout)
                shards.clients.append(client)
                sess = client.create_session(
                    scen,
                    num_worlds=n,
                    seed=seed,
                    first_world_index=int(first),
                    settings=settings,
                    autoreset=autoreset,
                    observation_scaling=observation_scaling,
                    agent_roles=agent_roles,
                    label=label,
                    action_repeat=action_repeat,
                    dimensions=dimensions,
                )
                shards.sessions.append(sess)
                for r in want:
                    shards.agents[r].append(sess.join(r, clip=clip))
    except BaseException:
        shards.close()
        raise
    for agents in shards.agents.values():
        for a in agents:
            if partner_wait and len(a.spec.agent_roles) > 1:
                a.partner_wait = float(partner_wait)
    return shards
