"""The client of one uavsim server (:class:`Client`) and its handles of
server sessions (:class:`Session`): creating, finding, joining and closing
sessions, with the credentials each needs.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import grpc

from .._proto.uavsim.v1 import uavsim_pb2 as pb
from ..enums import AutoresetMode, ObservationScaling, Role, Scenario
from ..errors import UavsimError, error_for_code
from .agent import Agent
from .credentials import CredentialStore, make_join_ticket, parse_join_ticket
from .tls import TlsConfig
from .transport import Connection
from .types import RoleLike, SessionInfo, SessionSpec

__all__ = ["Client", "Session"]


def _settings_to_proto(settings: Mapping[str, Any] | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in (settings or {}).items():
        out[str(key)] = value if isinstance(value, str) else json.dumps(value)
    return out


def random_seed() -> int:
    """A random 63-bit session seed (what ``seed=None`` draws)."""
    return secrets.randbits(63)


class Client(Connection):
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
            and :meth:`uavsim.Agent.stream` through the ``uavsim_native`` extension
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
        super().__init__(
            address,
            timeout=timeout,
            connect_timeout=connect_timeout,
            options=options,
            token=token,
            tls=tls,
            transport=transport,
        )
        #: The owner tokens of the sessions this client created, and the
        #: join secrets of those and of the ones it was handed tickets of.
        self._credentials = CredentialStore()
        if check:
            self.server_info(timeout=self.connect_timeout)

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
        action_repeat: int = 1,
        dimensions: int = 2,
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
            action_repeat: control periods each step holds the actions for
                (1 to 100): the agents decide every ``action_repeat`` periods,
                and a step's reward is the sum over the periods flown (a world
                stops where its episode ends).
            dimensions: 2 (the paper's planar world) or 3 (the quadrotor
                world: 27 observations and 4 actions per world, every
                scenario; see docs/world3d.md).

        Returns:
            a :class:`Session` that closes the server session when used as a
            context manager.
        """
        req = pb.CreateSessionRequest(
            scenario=Scenario.parse(scenario),
            num_worlds=int(num_worlds),
            seed=random_seed() if seed is None else int(seed),
            settings=_settings_to_proto(settings),
            autoreset=AutoresetMode.parse(autoreset) if autoreset is not None else 0,
            observation_scaling=ObservationScaling.parse(observation_scaling) if observation_scaling is not None else 0,
            agent_roles=[Role.parse(r) for r in (agent_roles or [])],
            label=label or "",
            first_world_index=int(first_world_index),
            action_repeat=int(action_repeat),
            dimensions=int(dimensions),
        )
        resp = self._call("CreateSession", req)
        sid = resp.session_id
        self._credentials.remember(sid, resp.owner_token, resp.join_secret)
        return Session(
            self,
            sid,
            SessionSpec.from_proto(resp.spec),
            owned=True,
            owner_token=resp.owner_token or None,
            join_secret=resp.join_secret or None,
        )

    def owner_token(self, session_id: str) -> str | None:
        """The owner token of a session this client created (else ``None``)."""
        sid, _ = parse_join_ticket(session_id)
        return self._credentials.owner_token(sid)

    def join_ticket(self, session_id: str) -> str | None:
        """The join ticket (``"<session_id>:<join_secret>"``) of a session this
        client created or was handed a ticket of (else ``None``)."""
        sid, secret = parse_join_ticket(session_id)
        return make_join_ticket(sid, secret if secret is not None else self._credentials.join_secret(sid))

    def session(self, session: str) -> Session:
        """A :class:`Session` handle of an existing session, by id or join
        ticket (not owned: its context manager does not close the server
        session). A ticket's secret is kept for :meth:`Session.join`."""
        sid, secret, from_ticket = self._credentials.resolve(session)
        info = self.get_session(sid)
        if from_ticket:
            self._credentials.remember(sid, join_secret=secret)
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
            owner_token = self._credentials.owner_token(sid)
        self._call("CloseSession", pb.CloseSessionRequest(session_id=sid, owner_token=owner_token or ""))
        self._credentials.forget(sid)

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
        sid, secret, from_ticket = self._credentials.resolve(session)
        if credential is None:
            credential = self._credentials.owner_token(sid) or secret
        req = pb.JoinSessionRequest(session_id=sid, role=r, credential=credential or "")
        resp = self._call("JoinSession", req)
        if from_ticket and credential == secret:
            # The ticket worked: later joins by bare id may reuse its secret.
            self._credentials.remember(sid, join_secret=secret)
        return Agent(self, sid, resp.agent_id, r, SessionSpec.from_proto(resp.spec), clip=clip)

    # -- lifetime -----------------------------------------------------------

    def __enter__(self) -> Client:
        """Return self."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the channel."""
        self.close()

    def __repr__(self) -> str:
        """``Client('host:port')``."""
        return f"Client({self.address!r})"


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
        return make_join_ticket(self.session_id, self.join_secret)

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
