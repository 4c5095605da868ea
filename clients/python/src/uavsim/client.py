"""The uavsim gRPC client: sessions, agents, stepping (unary, futures, stream).

A typical single-agent loop::

    import numpy as np
    import uavsim

    with uavsim.Client("127.0.0.1:50051") as client:
        with client.create_session("fly_to_point", num_worlds=64, seed=1) as session:
            agent = session.join("evader")
            obs, dt_min = agent.reset()
            for _ in range(100):
                res = agent.step(np.full((64, 2), 0.6))
                obs = res.observations

Arrays travel as packed little-endian bytes and are decoded with
:func:`numpy.frombuffer`. Server errors raise :class:`uavsim.UavsimError`
subclasses (see :mod:`uavsim.errors`); invalid actions are caught before
sending and raise :class:`ValueError`.
"""

from __future__ import annotations

import collections
import json
import os
import queue
import secrets
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Union

import grpc
import numpy as np

from . import _codec
from ._native import NativeStub, rpc_error  # imports uavsim_native only when used
from ._proto.uavsim.v1 import uavsim_pb2 as pb
from ._proto.uavsim.v1 import uavsim_pb2_grpc as pb_grpc
from .enums import AutoresetMode, ObservationScaling, Outcome, Role, Scenario
from .errors import (
    DeadlineExceeded,
    UavsimError,
    Unavailable,
    error_for_code,
    from_rpc_error,
    status_code_from_int,
)

__all__ = [
    "Client",
    "TlsConfig",
    "Session",
    "Agent",
    "StepStream",
    "StepFuture",
    "ShardedAgent",
    "StepResult",
    "ResetResult",
    "ArraySpec",
    "RoleSpec",
    "SessionSpec",
    "SessionInfo",
    "ServerInfo",
    "Limits",
    "step_together",
    "reset_together",
    "parse_join_ticket",
]

RoleLike = Role | str | int

#: The values of ``Client(transport=...)``.
TRANSPORTS = ("grpcio", "native")

#: Extra seconds a step/reset waits beyond the server's barrier deadline, so
#: the server's own DEADLINE_EXCEEDED (nothing advanced, retry allowed) comes
#: back rather than a client-side timeout.
_BARRIER_MARGIN_S = 5.0


# --------------------------------------------------------------------------
# Plain-data views of the protocol messages
# --------------------------------------------------------------------------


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


# --------------------------------------------------------------------------
# Client
# --------------------------------------------------------------------------


def _normalize_address(address: str) -> str:
    address = str(address).strip()
    for prefix in ("grpc://", "http://", "https://"):
        if address.startswith(prefix):
            address = address[len(prefix) :]
    return address.rstrip("/")


PemLike = Union[bytes, str, "os.PathLike[str]"]


@dataclass(frozen=True)
class TlsConfig:
    """TLS settings for :class:`Client` (``tls=TlsConfig(...)``).

    Each PEM may be given as bytes, as PEM text, or as a path to a file.

    Attributes:
        ca_cert: CA certificate(s) that sign the server's certificate
            (default: gRPC's bundled roots).
        client_cert: a client certificate chain, for mutual TLS.
        client_key: the client certificate's private key.
        server_name: the name to verify the server's certificate against
            (default: the address's host), e.g. ``"localhost"`` when
            connecting to ``127.0.0.1``.
    """

    ca_cert: PemLike | None = None
    client_cert: PemLike | None = None
    client_key: PemLike | None = None
    server_name: str | None = None


def _pem(value: PemLike | None) -> bytes | None:
    if value is None:
        return None
    if isinstance(value, bytes):
        return value
    text = str(value) if not isinstance(value, str) else value
    if text.lstrip().startswith("-----BEGIN"):
        return text.encode()
    with open(text, "rb") as f:
        return f.read()


def _tls_credentials(tls: TlsConfig) -> grpc.ChannelCredentials:
    if (tls.client_cert is None) != (tls.client_key is None):
        raise ValueError("TlsConfig: client_cert and client_key go together")
    return grpc.ssl_channel_credentials(
        root_certificates=_pem(tls.ca_cert),
        private_key=_pem(tls.client_key),
        certificate_chain=_pem(tls.client_cert),
    )


def _settings_to_proto(settings: Mapping[str, Any] | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in (settings or {}).items():
        out[str(key)] = value if isinstance(value, str) else json.dumps(value)
    return out


def _random_seed() -> int:
    return secrets.randbits(63)


#: Separates a join ticket's session id from its join secret (session ids
#: never contain it).
_TICKET_SEP = ":"


def parse_join_ticket(ticket: str) -> tuple[str, str | None]:
    """Split a join ticket ``"<session_id>:<join_secret>"`` into its parts.

    A bare session id (no ``":"``) gives ``(session_id, None)``.

    Raises:
        ValueError: an empty id, or a ticket with an empty secret.
    """
    text = str(ticket).strip()
    sid, sep, secret = text.partition(_TICKET_SEP)
    if not sid:
        raise ValueError(f"not a session id or join ticket: {ticket!r}")
    if not sep:
        return sid, None
    if not secret:
        raise ValueError(f"join ticket {ticket!r} has an empty join secret")
    return sid, secret


def _make_ticket(session_id: str, join_secret: str | None) -> str | None:
    return f"{session_id}{_TICKET_SEP}{join_secret}" if join_secret else None


class Client:
    """A connection to one uavsim server.

    Args:
        address: ``"host:port"`` of the server (``grpc://`` prefix allowed).
        timeout: default deadline in seconds of each RPC. Steps and resets
            wait at least the server's barrier deadline plus a margin.
        connect_timeout: how long the first call (``server_info``, made in
            the constructor when ``check=True``) may take; a dead server
            (connection refused) fails at once with :class:`uavsim.Unavailable`.
        check: contact the server in the constructor (default) so that a
            wrong address fails here rather than on the first step.
        options: extra gRPC channel options.
        token: a bearer token sent as ``authorization: Bearer <token>`` with
            every call (default ``$UAVSIM_TOKEN``; none when unset).
        tls: ``None``/``False`` for plain text (the default, unless the
            address starts with ``https://``), ``True`` for TLS with gRPC's
            bundled roots, or a :class:`TlsConfig` (own CA, client
            certificate for mutual TLS, server name).
        transport: ``"grpcio"`` (default, or ``$UAVSIM_TRANSPORT``, which a
            TLS client ignores) or
            ``"native"``: unary calls (steps, resets, session management)
            and :meth:`Agent.stream` through the ``uavsim_native`` extension
            (tonic; several times less client CPU per call; plain text only),
            while the ``*_async`` futures stay on grpcio. Same messages, same
            errors, same results.

    Sessions and credentials: :meth:`create_session` returns a
    :class:`Session` with the session's ``owner_token`` (which
    :meth:`close_session` needs) and ``join_secret``; the client remembers
    both, so that :meth:`join` and :meth:`close_session` by bare session id
    keep working for the sessions it created. Another process joins with the
    session's *join ticket* (``session.join_ticket``,
    ``"<session_id>:<join_secret>"``): ``Client(addr).join(ticket, role)``.
    A join ticket does not let its holder close the session.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(
        self,
        address: str,
        *,
        timeout: float = 30.0,
        connect_timeout: float = 5.0,
        check: bool = True,
        options: Sequence[tuple[str, Any]] | None = None,
        token: str | None = None,
        tls: bool | TlsConfig | None = None,
        transport: str | None = None,
    ):
        """Open the channel (and, with ``check``, probe the server)."""
        from_env = transport is None
        transport = (os.environ.get("UAVSIM_TRANSPORT") or "grpcio") if from_env else transport
        if transport not in TRANSPORTS:
            raise ValueError(f"transport must be one of {TRANSPORTS}, got {transport!r}")
        if tls is None:
            tls = str(address).strip().startswith("https://")
        if tls is True:
            tls = TlsConfig()
        self.address = _normalize_address(address)
        self.timeout = float(timeout)
        self.connect_timeout = float(connect_timeout)
        opts = [
            ("grpc.max_receive_message_length", -1),
            ("grpc.max_send_message_length", -1),
            ("grpc.enable_http_proxy", 0),
        ]
        if isinstance(tls, TlsConfig) and tls.server_name:
            opts.append(("grpc.ssl_target_name_override", tls.server_name))
        opts.extend(options or [])
        if isinstance(tls, TlsConfig):
            self._channel = grpc.secure_channel(self.address, _tls_credentials(tls), options=opts)
        else:
            self._channel = grpc.insecure_channel(self.address, options=opts)
        self._stub = pb_grpc.SimulatorStub(self._channel)
        #: ``"grpcio"`` or ``"native"``: what unary calls go through.
        self.transport = transport
        if transport == "native" and isinstance(tls, TlsConfig):
            if from_env:
                # $UAVSIM_TRANSPORT is a preference: a TLS client keeps working.
                transport = self.transport = "grpcio"
            else:
                self._channel.close()
                raise ValueError("transport='native' has no TLS: use transport='grpcio' with tls")
        if transport == "native":
            self._stub = NativeStub(self.address, self._stub, self.connect_timeout)
        token = os.environ.get("UAVSIM_TOKEN") if token is None else token
        self._metadata = (("authorization", f"Bearer {token}"),) if token else None
        self._info: ServerInfo | None = None
        self._closed = False
        #: session id -> owner_token of the sessions this client created.
        self._owner_tokens: dict[str, str] = {}
        #: session id -> join_secret of the sessions this client created or
        #: was handed a join ticket of.
        self._join_secrets: dict[str, str] = {}
        self._credentials_lock = threading.Lock()
        if check:
            self.server_info(timeout=self.connect_timeout)

    # -- plumbing ---------------------------------------------------------

    def _call(self, name: str, request, timeout: float | None = None, connect: bool = False):
        """Invoke a unary RPC, converting failures into :class:`UavsimError`."""
        if self._closed:
            raise ValueError("this uavsim.Client is closed")
        method = getattr(self._stub, name)
        t = self.timeout if timeout is None else timeout
        try:
            return method(request, timeout=t, wait_for_ready=False, metadata=self._metadata)
        except grpc.RpcError as err:
            raise self._convert(err, name, connect, t) from None

    def _convert(
        self, err: grpc.RpcError, name: str, connect: bool = False, timeout: float | None = None
    ) -> UavsimError:
        exc = from_rpc_error(err, name, self.address)
        if connect and exc.code == grpc.StatusCode.DEADLINE_EXCEEDED:
            exc = Unavailable(
                grpc.StatusCode.UNAVAILABLE,
                f"uavsim server at {self.address} did not answer within {timeout} s (is it running?)",
                name,
            )
        return exc

    def barrier_timeout(self) -> float:
        """The deadline used for steps and resets: the client timeout, but at
        least the server's barrier deadline plus a margin."""
        info = self._info
        if info is None or not info.limits.barrier_deadline_ms:
            return self.timeout
        return max(self.timeout, info.limits.barrier_deadline_ms / 1000.0 + _BARRIER_MARGIN_S)

    def wait_ready(self, timeout: float = 10.0) -> ServerInfo:
        """Wait until the server answers (for a server that is still starting).

        Raises:
            Unavailable: when it does not answer within ``timeout`` seconds.
        """
        try:
            grpc.channel_ready_future(self._channel).result(timeout=timeout)
        except grpc.FutureTimeoutError:
            raise Unavailable(
                grpc.StatusCode.UNAVAILABLE,
                f"uavsim server at {self.address} did not come up within {timeout} s",
                "wait_ready",
            ) from None
        return self.server_info(timeout=timeout)

    # -- server -----------------------------------------------------------

    def server_info(self, timeout: float | None = None) -> ServerInfo:
        """Protocol version, capabilities and limits of the server (``GetServerInfo``)."""
        msg = self._call("GetServerInfo", pb.GetServerInfoRequest(), timeout, connect=True)
        lim = msg.limits
        info = ServerInfo(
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
        self._info = info
        return info

    # -- sessions -----------------------------------------------------------

    def create_session(
        self,
        scenario: Scenario | str | int,
        num_worlds: int = 1,
        seed: int | None = None,
        settings: Mapping[str, Any] | None = None,
        autoreset: AutoresetMode | str | int | None = None,
        observation_scaling: ObservationScaling | str | int | None = None,
        agent_roles: Iterable[RoleLike] | None = None,
        label: str = "",
        first_world_index: int = 0,
    ) -> Session:
        """Create a session of ``num_worlds`` worlds (``CreateSession``).

        Args:
            scenario: ``"fly_to_point"``, ``"evade"`` or ``"intercept"`` (or a
                :class:`uavsim.Scenario`).
            num_worlds: number of independent worlds.
            seed: seed of every episode (world i's k-th episode derives from
                ``(seed, i, k)``); ``None`` draws a random one.
            settings: overrides by dotted path, e.g. ``{"dt_min.v_max": 30}``;
                non-string values are sent as JSON.
            autoreset: ``"next_step"`` (server default), ``"same_step"`` or
                ``"disabled"``.
            observation_scaling: ``"raw"`` (default, SI units) or ``"normalized"``.
            agent_roles: the roles agents will control; ``None`` means every
                role of the scenario. Roles left out are flown by the
                server's baseline pilot.
            label: free-form label shown by :meth:`list_sessions`.
            first_world_index: global index of this session's first world
                when one vector env is spread over several sessions or
                servers: world i replays world ``first_world_index + i`` of a
                single session with the same seed.

        Returns:
            a :class:`Session` that closes the server session when used as a
            context manager.
        """
        req = pb.CreateSessionRequest(
            scenario=Scenario.parse(scenario),
            num_worlds=int(num_worlds),
            seed=_random_seed() if seed is None else int(seed),
            settings=_settings_to_proto(settings),
            autoreset=AutoresetMode.parse(autoreset) if autoreset is not None else 0,
            observation_scaling=ObservationScaling.parse(observation_scaling) if observation_scaling is not None else 0,
            agent_roles=[Role.parse(r) for r in (agent_roles or [])],
            label=label or "",
            first_world_index=int(first_world_index),
        )
        resp = self._call("CreateSession", req)
        sid = resp.session_id
        with self._credentials_lock:
            if resp.owner_token:
                self._owner_tokens[sid] = resp.owner_token
            if resp.join_secret:
                self._join_secrets[sid] = resp.join_secret
        return Session(
            self,
            sid,
            SessionSpec.from_proto(resp.spec),
            owned=True,
            owner_token=resp.owner_token or None,
            join_secret=resp.join_secret or None,
        )

    def _resolve(self, session: str) -> tuple[str, str | None, bool]:
        """Parse a session id or join ticket into ``(session_id, join_secret
        or None, whether the secret came from the ticket)``; a bare id gets
        the secret this client remembers for it."""
        sid, secret = parse_join_ticket(session)
        if secret is not None:
            return sid, secret, True
        with self._credentials_lock:
            return sid, self._join_secrets.get(sid), False

    def _remember_secret(self, session_id: str, join_secret: str) -> None:
        with self._credentials_lock:
            self._join_secrets[session_id] = join_secret

    def owner_token(self, session_id: str) -> str | None:
        """The owner token of a session this client created (else ``None``)."""
        sid, _ = parse_join_ticket(session_id)
        with self._credentials_lock:
            return self._owner_tokens.get(sid)

    def join_ticket(self, session_id: str) -> str | None:
        """The join ticket (``"<session_id>:<join_secret>"``) of a session this
        client created or was handed a ticket of (else ``None``)."""
        sid, secret = parse_join_ticket(session_id)
        if secret is None:
            with self._credentials_lock:
                secret = self._join_secrets.get(sid)
        return _make_ticket(sid, secret)

    def session(self, session: str) -> Session:
        """A :class:`Session` handle of an existing session, by id or join
        ticket (not owned: its context manager does not close the server
        session). A ticket's secret is kept for :meth:`Session.join`."""
        sid, secret, from_ticket = self._resolve(session)
        info = self.get_session(sid)
        if from_ticket:
            self._remember_secret(sid, secret)
        return Session(self, sid, info.spec, owned=False, owner_token=self.owner_token(sid), join_secret=secret)

    def get_session(self, session_id: str) -> SessionInfo:
        """Describe one session (``GetSession``); takes a session id or a join ticket."""
        sid, _ = parse_join_ticket(session_id)
        return SessionInfo.from_proto(self._call("GetSession", pb.GetSessionRequest(session_id=sid)))

    def list_sessions(self, page_size: int | None = None) -> list[SessionInfo]:
        """The live sessions of this client's tenant (every session for an
        admin token), following ``ListSessions`` pages to the last one.

        Args:
            page_size: sessions asked for per page (1 to 1000; default the
                server's, 100).
        """
        size = 0 if page_size is None else int(page_size)
        out: list[SessionInfo] = []
        token = ""
        seen = set()
        while True:
            resp = self._call("ListSessions", pb.ListSessionsRequest(page_size=size, page_token=token))
            out.extend(SessionInfo.from_proto(s) for s in resp.sessions)
            token = resp.next_page_token
            if not token:
                return out
            if token in seen:
                raise error_for_code(
                    grpc.StatusCode.INTERNAL, f"the server repeated page token {token!r}", "ListSessions"
                )
            seen.add(token)

    def close_session(self, session_id: str, owner_token: str | None = None) -> None:
        """Close a session (``CloseSession``); agents waiting in a tick get ABORTED.

        Args:
            session_id: the session's id (a join ticket is read as its id:
                its secret cannot close the session).
            owner_token: the session's owner token; default the one this
                client got when it created the session. Not needed with an
                admin bearer token.

        Raises:
            PermissionDenied: without the session's owner token.
            NotFound: no such session.
        """
        sid, _ = parse_join_ticket(session_id)
        if owner_token is None:
            with self._credentials_lock:
                owner_token = self._owner_tokens.get(sid)
        self._call("CloseSession", pb.CloseSessionRequest(session_id=sid, owner_token=owner_token or ""))
        self._forget(sid)

    def _forget(self, session_id: str) -> None:
        with self._credentials_lock:
            self._owner_tokens.pop(session_id, None)
            self._join_secrets.pop(session_id, None)

    def join(
        self,
        session: str,
        role: RoleLike = Role.EVADER,
        *,
        clip: bool = False,
        credential: str | None = None,
    ) -> Agent:
        """Take ``role`` of a session and return an :class:`Agent` (``JoinSession``).

        Args:
            session: a join ticket ``"<session_id>:<join_secret>"`` (what a
                partner process is handed, :attr:`Session.join_ticket`), or
                the bare id of a session this client created (or was handed
                a ticket of before).
            role: the role to take.
            clip: when True the agent clips finite actions into [0, 1] before
                sending instead of raising :class:`ValueError`.
            credential: the session's owner token or join secret, overriding
                what the ticket or this client knows.

        Raises:
            PermissionDenied: no right credential (a bare id of a session
                another client created).
            AlreadyExists: the role is taken.
            InvalidArgument: the session does not hand this role to agents.
            NotFound: no such session.
        """
        r = Role.parse(role)
        sid, secret, from_ticket = self._resolve(session)
        if credential is None:
            with self._credentials_lock:
                credential = self._owner_tokens.get(sid)
            if credential is None:
                credential = secret
        req = pb.JoinSessionRequest(session_id=sid, role=r, credential=credential or "")
        resp = self._call("JoinSession", req)
        if from_ticket and credential == secret:
            # The ticket worked: later joins by bare id may reuse its secret.
            self._remember_secret(sid, secret)
        return Agent(self, sid, resp.agent_id, r, SessionSpec.from_proto(resp.spec), clip=clip)

    def leave(self, session_id: str, agent_id: str) -> None:
        """Give a role back (``LeaveSession``)."""
        self._call("LeaveSession", pb.LeaveSessionRequest(session_id=session_id, agent_id=agent_id))

    # -- lifetime -----------------------------------------------------------

    def close(self) -> None:
        """Close the channel (idempotent)."""
        if not self._closed:
            self._closed = True
            self._channel.close()
            if self.transport == "native":
                # Drops the native connection, and with it the roles joined
                # on it, as closing the grpcio channel does.
                self._stub.channel.close()

    def __enter__(self) -> Client:
        """Return self."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the channel."""
        self.close()

    def __repr__(self) -> str:
        """``Client('host:port')``."""
        return f"Client({self.address!r})"


# --------------------------------------------------------------------------
# Session
# --------------------------------------------------------------------------


class Session:
    """A handle of a server session.

    Attributes:
        client: the :class:`Client` it belongs to.
        session_id: the server's opaque id. It names the session but is no
            credential: give another process :attr:`join_ticket` instead.
        spec: the :class:`SessionSpec`.
        owned: True when this handle created the session; then leaving the
            ``with`` block closes it on the server.
        owner_token: the credential that closes the session (and joins it),
            known to the client that created it; else ``None``. Keep it.
        join_secret: the credential that joins the session but cannot close
            it, known when this client created the session or was handed its
            ticket; else ``None``.
    """

    def __init__(
        self,
        client: Client,
        session_id: str,
        spec: SessionSpec,
        owned: bool = False,
        owner_token: str | None = None,
        join_secret: str | None = None,
    ):
        """Wrap an existing session id (and the credentials known for it)."""
        self.client = client
        self.session_id = session_id
        self.spec = spec
        self.owned = owned
        self.owner_token = owner_token
        self.join_secret = join_secret
        self._closed = False

    @property
    def join_ticket(self) -> str | None:
        """``"<session_id>:<join_secret>"``: what a partner process passes to
        :meth:`Client.join` (or ``session=`` of the environments) to take a
        role. ``None`` when the join secret is unknown here."""
        return _make_ticket(self.session_id, self.join_secret)

    @property
    def num_worlds(self) -> int:
        """Number of worlds N."""
        return self.spec.num_worlds

    def join(self, role: RoleLike = Role.EVADER, *, clip: bool = False) -> Agent:
        """Take ``role`` of this session (see :meth:`Client.join`)."""
        return self.client.join(self.session_id, role, clip=clip, credential=self.owner_token or self.join_secret)

    def info(self) -> SessionInfo:
        """The session's current :class:`SessionInfo`."""
        return self.client.get_session(self.session_id)

    def close(self) -> None:
        """Close the session on the server (idempotent; a session already gone is fine)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.client.close_session(self.session_id, owner_token=self.owner_token)
        except UavsimError as exc:
            if exc.code not in (grpc.StatusCode.NOT_FOUND, grpc.StatusCode.UNAVAILABLE):
                raise

    def __enter__(self) -> Session:
        """Return self."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the session if this handle created it."""
        if self.owned:
            self.close()

    def __repr__(self) -> str:
        """Session id, scenario and size."""
        return f"Session({self.session_id!r}, {self.spec.scenario.short_name}, num_worlds={self.num_worlds})"


# --------------------------------------------------------------------------
# Agent
# --------------------------------------------------------------------------


class StepFuture:
    """A step or reset in flight; :meth:`result` returns the decoded result.

    Obtained from :meth:`Agent.step_async` / :meth:`Agent.reset_async`, it lets
    one thread have the requests of several agents in flight at once (the
    two-agent tick barrier needs both).
    """

    def __init__(self, future, decode, convert):
        """Wrap a gRPC future with a decoder and an error converter."""
        self._future = future
        self._decode = decode
        self._convert = convert

    def result(self, timeout: float | None = None):
        """Block until done; return the :class:`StepResult`/:class:`ResetResult`
        or raise the :class:`UavsimError`."""
        try:
            msg = self._future.result(timeout=timeout)
        except grpc.FutureTimeoutError:
            raise DeadlineExceeded(
                grpc.StatusCode.DEADLINE_EXCEEDED, f"no response within {timeout} s", "StepFuture.result"
            ) from None
        except grpc.RpcError as err:
            raise self._convert(err) from None
        return self._decode(msg)

    def done(self) -> bool:
        """True when the response (or error) has arrived."""
        return self._future.done()

    def cancel(self) -> bool:
        """Cancel the call."""
        return self._future.cancel()


class Agent:
    """One role of a session, as returned by :meth:`Client.join`.

    Attributes:
        client, session_id, agent_id, role, spec: as named.
        clip: when True, finite actions outside [0, 1] are clipped before
            sending (instead of raising :class:`ValueError`). Clipping is
            never done silently by default.
        partner_wait: seconds :meth:`reset` and :meth:`step` keep retrying
            when the server's two-agent barrier deadline expires (the partner
            is late; nothing advanced, so a retry is safe). 0 (default)
            raises :class:`uavsim.DeadlineExceeded` at once.
    """

    def __init__(
        self, client: Client, session_id: str, agent_id: str, role: Role, spec: SessionSpec, *, clip: bool = False
    ):
        """Wrap a joined agent handle."""
        self.partner_wait = 0.0
        self.client = client
        self.session_id = session_id
        self.agent_id = agent_id
        self.role = role
        self.spec = spec
        self.clip = clip
        self.last_tick = 0
        self._left = False

    @property
    def num_worlds(self) -> int:
        """Number of worlds N."""
        return self.spec.num_worlds

    @property
    def role_spec(self) -> RoleSpec:
        """This agent's :class:`RoleSpec` (observation and action bounds)."""
        return self.spec.role(self.role)

    # -- requests ----------------------------------------------------------

    def _reset_request(self, mask, seed) -> pb.ResetRequest:
        req = pb.ResetRequest(
            session_id=self.session_id,
            agent_id=self.agent_id,
            mask=_codec.encode_mask(mask, self.num_worlds),
        )
        if seed is not None:
            req.seed = int(seed)
        return req

    def _step_request(self, actions, clip: bool | None = None, validate: bool = True) -> pb.StepRequest:
        clip = self.clip if clip is None else clip
        if validate:
            a = _codec.validate_actions(actions, self.num_worlds, self.spec.action_size, clip=clip)
        else:
            a = np.ascontiguousarray(actions, dtype="<f8")
        return pb.StepRequest(session_id=self.session_id, agent_id=self.agent_id, actions=a.tobytes())

    def _decode_reset(self, msg) -> ResetResult:
        res = ResetResult.from_proto(msg, self.num_worlds, self.spec.observation_size)
        self.last_tick = res.tick
        return res

    def _decode_step(self, msg) -> StepResult:
        res = StepResult.from_proto(msg, self.num_worlds, self.spec.observation_size)
        self.last_tick = res.tick
        return res

    # -- unary ---------------------------------------------------------------

    def reset(self, mask=None, seed: int | None = None, timeout: float | None = None) -> ResetResult:
        """Reset all worlds, or those where ``mask`` (N booleans) is true.

        Args:
            mask: ``None`` for every world, else a boolean array of length N.
            seed: a new seed for the reset worlds (their episode counters
                restart at 0); without it each reset world moves on to its
                next episode. In a two-agent session both agents must send
                the same mask and seed.
            timeout: deadline in seconds (default: :meth:`Client.barrier_timeout`).

        Returns:
            ``(observations [N, 13], dt_min [N])`` as a :class:`ResetResult`.
        """
        t = self.client.barrier_timeout() if timeout is None else timeout
        req = self._reset_request(mask, seed)
        return self._decode_reset(self._retrying(lambda: self.client._call("Reset", req, t)))

    def step(
        self, actions, timeout: float | None = None, *, clip: bool | None = None, validate: bool = True
    ) -> StepResult:
        """Step all N worlds with ``actions`` (float [N, 2], each in [0, 1]).

        Args:
            actions: array-like of shape (N, 2) (or (2,) for one world).
            timeout: deadline in seconds (default: :meth:`Client.barrier_timeout`).
            clip: override :attr:`clip` for this call.
            validate: check the actions on the client (default); ``False``
                sends them as they are (the server still rejects bad ones).

        Raises:
            ValueError: actions of the wrong shape, not finite, or outside
                [0, 1] (unless clipping).
        """
        req = self._step_request(actions, clip, validate)
        t = self.client.barrier_timeout() if timeout is None else timeout
        return self._decode_step(self._retrying(lambda: self.client._call("Step", req, t)))

    def _retrying(self, call):
        """Run ``call``, retrying server barrier deadlines for :attr:`partner_wait` seconds."""
        end = time.monotonic() + self.partner_wait
        while True:
            try:
                return call()
            except DeadlineExceeded as exc:
                if not exc.barrier or time.monotonic() >= end:
                    raise

    # -- futures ---------------------------------------------------------------

    def _future(self, name, req, decode, timeout):
        if self.client._closed:
            raise ValueError("this uavsim.Client is closed")
        t = self.client.barrier_timeout() if timeout is None else timeout
        fut = getattr(self.client._stub, name).future(
            req, timeout=t, wait_for_ready=False, metadata=self.client._metadata
        )
        return StepFuture(fut, decode, lambda err: self.client._convert(err, name))

    def reset_async(self, mask=None, seed: int | None = None, timeout: float | None = None) -> StepFuture:
        """Like :meth:`reset` but returns at once with a :class:`StepFuture`."""
        return self._future("Reset", self._reset_request(mask, seed), self._decode_reset, timeout)

    def step_async(self, actions, timeout: float | None = None, *, clip: bool | None = None) -> StepFuture:
        """Like :meth:`step` but returns at once with a :class:`StepFuture`
        (actions are validated before anything is sent)."""
        return self._future("Step", self._step_request(actions, clip), self._decode_step, timeout)

    # -- stream ----------------------------------------------------------------

    def stream(self, timeout: float | None = None) -> StepStream:
        """Open a pipelined :class:`StepStream` (the ``StepStream`` RPC) for this agent."""
        return StepStream(self, timeout=timeout)

    # -- lifetime ----------------------------------------------------------------

    def leave(self) -> None:
        """Give the role back (idempotent; a session already gone is fine)."""
        if self._left:
            return
        self._left = True
        try:
            self.client.leave(self.session_id, self.agent_id)
        except UavsimError as exc:
            if exc.code not in (grpc.StatusCode.NOT_FOUND, grpc.StatusCode.UNAVAILABLE):
                raise

    def __repr__(self) -> str:
        """Role, session and size."""
        return f"Agent({self.role.short_name}, session={self.session_id!r}, num_worlds={self.num_worlds})"


_SENTINEL = object()


class StepStream:
    """Pipelined stepping over one ``StepStream`` bidirectional stream.

    Requests are queued with :meth:`send_step` / :meth:`send_reset` (which
    return at once) and their responses are read, in order, with
    :meth:`recv`. Several requests may be in flight, which hides the network
    round trip, e.g.::

        with agent.stream() as s:
            s.send_reset(seed=0)
            s.recv()
            s.send_step(a0)
            for a in more_actions:
                s.send_step(a)        # queued while the previous is stepping
                res = s.recv()        # response of the previous request

    A request the server rejects gives an error response; :meth:`recv` raises
    it as a :class:`UavsimError` and the stream stays usable.
    Note that actions sent ahead cannot depend on observations not yet
    received; :meth:`step` (send then receive) is the non-pipelined form.
    """

    def __init__(self, agent: Agent, timeout: float | None = None):
        """Open the stream for ``agent``; ``timeout`` bounds each :meth:`recv`."""
        self.agent = agent
        self.timeout = timeout
        self._requests: queue.Queue[Any] = queue.Queue()
        self._responses: queue.Queue[Any] = queue.Queue()
        self._pending: collections.deque[tuple[int, str]] = collections.deque()
        self._next_id = 1
        self._closed = False
        self._broken: UavsimError | None = None
        client = agent.client
        if client._closed:
            raise ValueError("this uavsim.Client is closed")
        #: The native stream (``transport="native"``): requests are sent and
        #: replies read directly, with no reader thread; else ``None``.
        self._native = None
        if client.transport == "native":
            try:
                self._native = client._stub.open_stream(client._metadata, client.timeout)
            except grpc.RpcError as err:
                raise client._convert(err, "StepStream") from None
            self._native_failure = client._stub.module.RpcFailure
            return
        self._call = client._stub.StepStream(self._request_iter(), wait_for_ready=False, metadata=client._metadata)
        self._reader = threading.Thread(target=self._read, name="uavsim-stepstream", daemon=True)
        self._reader.start()

    def _native_get(self, timeout: float):
        """The next native reply as a ``StreamResponse``, a :class:`UavsimError`
        or ``_SENTINEL`` (like the grpcio reader's queue); raises
        :class:`queue.Empty` when ``timeout`` passes."""
        try:
            data = self._native.recv(timeout)
        except TimeoutError:  # our wait ran out; the stream is fine
            raise queue.Empty from None
        except self._native_failure as exc:  # the stream ended with this status
            return self.agent.client._convert(rpc_error(exc), "StepStream")
        return _SENTINEL if data is None else pb.StreamResponse.FromString(data)

    def _request_iter(self):
        while True:
            item = self._requests.get()
            if item is _SENTINEL:
                return
            yield item

    def _read(self):
        try:
            for resp in self._call:
                self._responses.put(resp)
        except grpc.RpcError as err:
            if err.code() != grpc.StatusCode.CANCELLED or not self._closed:
                self._responses.put(self.agent.client._convert(err, "StepStream"))
        self._responses.put(_SENTINEL)

    @property
    def in_flight(self) -> int:
        """Requests sent whose responses were not received yet."""
        return len(self._pending)

    def _send(self, kind: str, **fields) -> int:
        if self._closed:
            raise ValueError("this StepStream is closed")
        if self._broken is not None:
            raise self._broken
        rid = self._next_id
        self._next_id += 1
        req = pb.StreamRequest(request_id=rid, **fields)
        if self._native is not None:
            try:
                self._native.send(req.SerializeToString())
            except self._native_failure as exc:
                # The stream has ended; not marked broken here, so that recv
                # still gives the replies that arrived and then the stream's
                # own final status.
                raise self.agent.client._convert(rpc_error(exc), "StepStream") from None
        else:
            self._requests.put(req)
        self._pending.append((rid, kind))
        return rid

    def send_step(self, actions, *, clip: bool | None = None) -> int:
        """Queue a step of all worlds; returns its request id. Actions are validated first."""
        return self._send("step", step=self.agent._step_request(actions, clip))

    def send_reset(self, mask=None, seed: int | None = None) -> int:
        """Queue a reset (see :meth:`Agent.reset`); returns its request id."""
        return self._send("reset", reset=self.agent._reset_request(mask, seed))

    def recv(self, timeout: float | None = None) -> StepResult | ResetResult:
        """Receive the oldest outstanding response.

        Returns:
            a :class:`StepResult` or :class:`ResetResult`.

        Raises:
            UavsimError: the server rejected that request (stream stays open),
                or the stream broke (then every later call raises too).
            DeadlineExceeded: nothing arrived within ``timeout`` seconds.
            RuntimeError: nothing is in flight.
        """
        if not self._pending:
            raise RuntimeError("StepStream.recv: no request in flight")
        if self._broken is not None:
            raise self._broken
        t = self.timeout if timeout is None else timeout
        if t is None:
            t = self.agent.client.barrier_timeout()
        try:
            resp = self._native_get(t) if self._native is not None else self._responses.get(timeout=t)
        except queue.Empty:
            raise DeadlineExceeded(
                grpc.StatusCode.DEADLINE_EXCEEDED, f"no stream response within {t} s", "StepStream"
            ) from None
        if resp is _SENTINEL or isinstance(resp, UavsimError):
            if resp is _SENTINEL:
                resp = error_for_code(grpc.StatusCode.ABORTED, "the server closed the step stream", "StepStream")
            self._broken = resp
            raise resp
        rid, kind = self._pending.popleft()
        if resp.request_id != rid:
            err = error_for_code(
                grpc.StatusCode.INTERNAL,
                f"stream response for request {resp.request_id} while {rid} was expected",
                "StepStream",
            )
            self._broken = err
            raise err
        which = resp.WhichOneof("kind")
        if which == "error":
            raise error_for_code(
                status_code_from_int(resp.error.code), resp.error.message, "StepStream", resp.error.reason
            )
        if which == "step":
            return self.agent._decode_step(resp.step)
        if which == "reset":
            return self.agent._decode_reset(resp.reset)
        raise error_for_code(grpc.StatusCode.INTERNAL, f"empty stream response to request {rid}", "StepStream")

    def step(self, actions, *, clip: bool | None = None) -> StepResult:
        """Send a step and wait for its response (all earlier responses must be received)."""
        if self._pending:
            raise RuntimeError("StepStream.step: receive the outstanding responses first")
        self.send_step(actions, clip=clip)
        return self.recv()

    def reset(self, mask=None, seed: int | None = None) -> ResetResult:
        """Send a reset and wait for its response (nothing may be in flight)."""
        if self._pending:
            raise RuntimeError("StepStream.reset: receive the outstanding responses first")
        self.send_reset(mask, seed)
        return self.recv()

    def close(self) -> None:
        """Half-close the stream and stop the reader (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._native is not None:
            self._native.close()
            return
        self._requests.put(_SENTINEL)
        self._reader.join(timeout=2.0)
        if self._reader.is_alive():
            self._call.cancel()
            self._reader.join(timeout=2.0)

    def __enter__(self) -> StepStream:
        """Return self."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the stream."""
        self.close()


# --------------------------------------------------------------------------
# Several agents at once
# --------------------------------------------------------------------------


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

    Note: shard j's session is seeded with a seed derived from ``(seed, j)``,
    so the worlds' episodes depend on how the worlds were split.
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
        return _MultiFuture(self, futs, ResetResult)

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
        return _MultiFuture(self, futs, StepResult)

    def step(self, actions, *, clip: bool | None = None) -> StepResult:
        """Step all worlds (see :meth:`Agent.step`)."""
        return self.step_async(actions, clip=clip).result()

    def leave(self) -> None:
        """Leave every shard."""
        for a in self.agents:
            a.leave()


class _MultiFuture:
    """The futures of a :class:`ShardedAgent` call, concatenated on :meth:`result`."""

    def __init__(self, owner: ShardedAgent, futs, kind):
        self._owner = owner
        self._futs = futs
        self._kind = kind

    def result(self, timeout: float | None = None):
        """Gather and concatenate the shards' results."""
        return self._kind.concatenate(_gather(self._futs))
