"""Plain-data views of the protocol messages: specs, server and session
descriptions, and the decoded results of steps and resets.

Arrays travel as packed little-endian bytes and are decoded with
:func:`numpy.frombuffer` (see :mod:`uavsim._codec`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _codec
from .._proto.uavsim.v1 import uavsim_pb2 as pb
from ..enums import AutoresetMode, ObservationScaling, Outcome, Role, Scenario

__all__ = [
    "RoleLike",
    "ArraySpec",
    "RoleSpec",
    "SessionSpec",
    "Limits",
    "ServerInfo",
    "SessionInfo",
    "StepResult",
    "ResetResult",
    "WorldStates",
]

#: What the API accepts as a role: a :class:`uavsim.Role`, its name or its value.
RoleLike = Role | str | int


@dataclass(frozen=True)
class ArraySpec:
    """Names, bounds, scales and units of the values of one array (proto ``ArraySpec``)."""

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    scale: np.ndarray
    units: tuple[str, ...]

    @classmethod
    def from_proto(cls, msg: pb.ArraySpec) -> ArraySpec:
        """Convert a protobuf ``ArraySpec``."""
        return cls(
            names=tuple(msg.names),
            low=np.array(msg.low, dtype=np.float64),
            high=np.array(msg.high, dtype=np.float64),
            scale=np.array(msg.scale, dtype=np.float64),
            units=tuple(msg.units),
        )

    @property
    def size(self) -> int:
        """Number of values."""
        return len(self.names) if self.names else int(self.low.size)


@dataclass(frozen=True)
class RoleSpec:
    """The spec of one role of a session (proto ``RoleSpec``)."""

    role: Role
    agent_controlled: bool
    observation: ArraySpec
    action: ArraySpec

    @classmethod
    def from_proto(cls, msg: pb.RoleSpec) -> RoleSpec:
        """Convert a protobuf ``RoleSpec``."""
        return cls(
            role=Role.parse(msg.role),
            agent_controlled=bool(msg.agent_controlled),
            observation=ArraySpec.from_proto(msg.observation),
            action=ArraySpec.from_proto(msg.action),
        )


@dataclass(frozen=True)
class SessionSpec:
    """Everything needed to build spaces for a session (proto ``SessionSpec``)."""

    scenario: Scenario
    num_worlds: int
    seed: int
    autoreset: AutoresetMode
    observation_scaling: ObservationScaling
    control_period: float
    roles: tuple[RoleSpec, ...]
    config_json: str
    observation_size: int
    action_size: int
    #: Control periods one step holds the actions for (the decision period
    #: is ``action_repeat * control_period``).
    action_repeat: int = 1
    #: 2 for the planar world, 3 for the quadrotor world.
    dimensions: int = 2

    @classmethod
    def from_proto(cls, msg: pb.SessionSpec) -> SessionSpec:
        """Convert a protobuf ``SessionSpec``."""
        autoreset = AutoresetMode.parse(msg.autoreset)
        scaling = ObservationScaling.parse(msg.observation_scaling)
        return cls(
            scenario=Scenario.parse(msg.scenario),
            num_worlds=int(msg.num_worlds),
            seed=int(msg.seed),
            autoreset=AutoresetMode.NEXT_STEP if autoreset == AutoresetMode.UNSPECIFIED else autoreset,
            observation_scaling=ObservationScaling.RAW if scaling == ObservationScaling.UNSPECIFIED else scaling,
            control_period=float(msg.control_period),
            roles=tuple(RoleSpec.from_proto(r) for r in msg.roles),
            config_json=msg.config_json,
            observation_size=int(msg.observation_size) or 13,
            action_size=int(msg.action_size) or 2,
            action_repeat=int(msg.action_repeat) or 1,
            dimensions=int(msg.dimensions) or 2,
        )

    @property
    def config(self) -> dict[str, Any]:
        """The effective simulation settings, parsed from :attr:`config_json`."""
        return json.loads(self.config_json) if self.config_json else {}

    @property
    def agent_roles(self) -> tuple[Role, ...]:
        """The roles controlled by agents (the others are flown by the baseline pilot)."""
        return tuple(r.role for r in self.roles if r.agent_controlled)

    def role(self, role: RoleLike) -> RoleSpec:
        """The :class:`RoleSpec` of ``role``.

        Raises:
            KeyError: when the scenario has no such role.
        """
        want = Role.parse(role)
        for r in self.roles:
            if r.role == want:
                return r
        raise KeyError(f"the {self.scenario.short_name} scenario has no {want.short_name} role")


@dataclass(frozen=True)
class Limits:
    """Caps the server enforces (proto ``Limits``)."""

    max_sessions: int
    max_worlds_per_session: int
    max_message_bytes: int
    barrier_deadline_ms: int
    session_idle_ttl_ms: int


@dataclass(frozen=True)
class ServerInfo:
    """What the server is and allows (proto ``ServerInfo``)."""

    protocol_version: str
    server_version: str
    capabilities: tuple[str, ...]
    limits: Limits
    scenarios: tuple[Scenario, ...]
    default_config_json: str

    @classmethod
    def from_proto(cls, msg: pb.ServerInfo) -> ServerInfo:
        """Convert a protobuf ``ServerInfo``."""
        lim = msg.limits
        return cls(
            protocol_version=msg.protocol_version,
            server_version=msg.server_version,
            capabilities=tuple(msg.capabilities),
            limits=Limits(
                max_sessions=int(lim.max_sessions),
                max_worlds_per_session=int(lim.max_worlds_per_session),
                max_message_bytes=int(lim.max_message_bytes),
                barrier_deadline_ms=int(lim.barrier_deadline_ms),
                session_idle_ttl_ms=int(lim.session_idle_ttl_ms),
            ),
            scenarios=tuple(Scenario.parse(s) for s in msg.scenarios),
            default_config_json=msg.default_config_json,
        )

    @property
    def default_config(self) -> dict[str, Any]:
        """The server's default simulation settings, parsed from JSON."""
        return json.loads(self.default_config_json) if self.default_config_json else {}


@dataclass(frozen=True)
class SessionInfo:
    """A session's spec and state (proto ``SessionInfo``)."""

    session_id: str
    spec: SessionSpec
    joined_roles: tuple[Role, ...]
    ticks: int
    label: str
    idle_ms: int

    @classmethod
    def from_proto(cls, msg: pb.SessionInfo) -> SessionInfo:
        """Convert a protobuf ``SessionInfo``."""
        return cls(
            session_id=msg.session_id,
            spec=SessionSpec.from_proto(msg.spec),
            joined_roles=tuple(Role.parse(r) for r in msg.joined_roles),
            ticks=int(msg.ticks),
            label=msg.label,
            idle_ms=int(msg.idle_ms),
        )


@dataclass
class StepResult:
    """One step of all N worlds, as numpy arrays (decoded ``StepResponse``).

    Attributes:
        observations: float64 [N, 13], this role's observations after the step.
        rewards: float64 [N].
        terminated: bool [N], the episode ended by a terminal condition.
        truncated: bool [N], the episode hit the time limit.
        dt_min: float64 [N], this role's dt_min in the new state.
        outcome: uint8 [N] of :class:`uavsim.Outcome` values.
        final_observations: float64 [N, 13] (SAME_STEP autoreset only, zeros
            where no episode ended), else ``None``.
        final_dt_min: float64 [N] (SAME_STEP only), else ``None``.
        reset: bool [N], this step reset the world (NEXT_STEP) or reset it
            after it ended (SAME_STEP).
        tick: the session tick this step completed.
        episode_steps: uint32 [N], steps taken in the current episode.
    """

    observations: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    dt_min: np.ndarray
    outcome: np.ndarray
    final_observations: np.ndarray | None
    final_dt_min: np.ndarray | None
    reset: np.ndarray
    tick: int
    episode_steps: np.ndarray

    @property
    def done(self) -> np.ndarray:
        """bool [N]: ``terminated | truncated``."""
        return self.terminated | self.truncated

    def outcomes(self) -> list[Outcome]:
        """The outcome of each world as :class:`uavsim.Outcome` members."""
        return [Outcome(int(v)) for v in self.outcome]

    @classmethod
    def from_proto(cls, msg: pb.StepResponse, num_worlds: int, obs_size: int) -> StepResult:
        """Decode a protobuf ``StepResponse`` of ``num_worlds`` worlds."""
        n = num_worlds
        return cls(
            observations=_codec.decode_f64(msg.observations, (n, obs_size), "observations"),
            rewards=_codec.decode_f64(msg.rewards, (n,), "rewards"),
            terminated=_codec.decode_bool(msg.terminated, n, "terminated"),
            truncated=_codec.decode_bool(msg.truncated, n, "truncated"),
            dt_min=_codec.decode_f64(msg.dt_min, (n,), "dt_min"),
            outcome=_codec.decode_u8(msg.outcome, n, "outcome"),
            final_observations=_codec.decode_optional_f64(msg.final_observations, (n, obs_size), "final_observations"),
            final_dt_min=_codec.decode_optional_f64(msg.final_dt_min, (n,), "final_dt_min"),
            reset=_codec.decode_bool(msg.reset, n, "reset") if msg.reset else np.zeros(n, dtype=bool),
            tick=int(msg.tick),
            episode_steps=_codec.decode_u32(msg.episode_steps, n, "episode_steps"),
        )

    @classmethod
    def concatenate(cls, parts: Sequence[StepResult]) -> StepResult:
        """Join per-shard results along the world axis (``tick`` is the first shard's)."""
        if len(parts) == 1:
            return parts[0]

        def cat(name):
            vals = [getattr(p, name) for p in parts]
            if all(v is None for v in vals):
                return None
            if any(v is None for v in vals):
                ref = next(v for v in vals if v is not None)
                vals = [
                    v if v is not None else np.zeros((len(p.rewards),) + ref.shape[1:], ref.dtype)
                    for v, p in zip(vals, parts)
                ]
            return np.concatenate(vals, axis=0)

        return cls(
            observations=cat("observations"),
            rewards=cat("rewards"),
            terminated=cat("terminated"),
            truncated=cat("truncated"),
            dt_min=cat("dt_min"),
            outcome=cat("outcome"),
            final_observations=cat("final_observations"),
            final_dt_min=cat("final_dt_min"),
            reset=cat("reset"),
            tick=parts[0].tick,
            episode_steps=cat("episode_steps"),
        )


class ResetResult(tuple):
    """``(observations [N, 13], dt_min [N])``, unpackable as a pair, plus ``.tick``."""

    def __new__(cls, observations: np.ndarray, dt_min: np.ndarray, tick: int = 0):
        """Build the pair; ``tick`` is the session tick the reset completed."""
        self = super().__new__(cls, (observations, dt_min))
        self.tick = int(tick)
        return self

    @property
    def observations(self) -> np.ndarray:
        """float64 [N, 13]: this role's observations (worlds not reset keep theirs)."""
        return self[0]

    @property
    def dt_min(self) -> np.ndarray:
        """float64 [N]: this role's dt_min in the current state."""
        return self[1]

    @classmethod
    def from_proto(cls, msg: pb.ResetResponse, num_worlds: int, obs_size: int) -> ResetResult:
        """Decode a protobuf ``ResetResponse``."""
        return cls(
            _codec.decode_f64(msg.observations, (num_worlds, obs_size), "observations"),
            _codec.decode_f64(msg.dt_min, (num_worlds,), "dt_min"),
            int(msg.tick),
        )

    @classmethod
    def concatenate(cls, parts: Sequence[ResetResult]) -> ResetResult:
        """Join per-shard results along the world axis."""
        if len(parts) == 1:
            return parts[0]
        return cls(
            np.concatenate([p[0] for p in parts]),
            np.concatenate([p[1] for p in parts]),
            parts[0].tick,
        )


class WorldStates:
    """Each world's bodies in world coordinates (``GetWorldStates``): the
    observations are in the body frame, these are where things are.

    Attributes:
        tick: the session tick the states follow.
        names: the names of one world's values (``t``, ``evader_x``,
            ``evader_y``, ``evader_h``, ..., ``target_vh``); the world is
            (x, y, H), a 2-D world its x-H plane (y = 0).
        states: float64 [N, len(names)].
    """

    def __init__(self, tick: int, names: Sequence[str], states: np.ndarray):
        """Wrap decoded values."""
        self.tick = int(tick)
        self.names = tuple(names)
        self.states = states

    def __getitem__(self, name: str) -> np.ndarray:
        """float64 [N]: the value called ``name`` in every world."""
        try:
            return self.states[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no world state {name!r}; the server sends {', '.join(self.names)}") from None

    def vector(self, body: str, quantity: str = "") -> np.ndarray:
        """float64 [N, 3]: ``body``'s (``"evader"``, ``"opponent"``, ``"target"``)
        position, or with ``quantity="v"`` its velocity, as (x, y, H)."""
        return np.stack([self[f"{body}_{quantity}{axis}"] for axis in "xyh"], axis=1)

    @classmethod
    def from_proto(cls, msg: pb.WorldStates, num_worlds: int) -> WorldStates:
        """Decode a protobuf ``WorldStates``."""
        names = list(msg.names)
        return cls(msg.tick, names, _codec.decode_f64(msg.states, (num_worlds, len(names)), "states"))
