"""The connection to one server: the grpcio channel (or the native
transport beside it), bearer-token metadata, deadlines, and the conversion
of failed calls into :class:`uavsim.UavsimError`.

:class:`Connection` is the base of :class:`uavsim.Client`: agents and
streams make their calls through it, so that they depend on this module
rather than on the client's session bookkeeping.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import grpc

from .._native import NativeStub  # imports uavsim_native only when used
from .._proto.uavsim.v1 import uavsim_pb2 as pb
from .._proto.uavsim.v1 import uavsim_pb2_grpc as pb_grpc
from ..errors import UavsimError, Unavailable, from_rpc_error
from .tls import TlsConfig, channel_credentials
from .types import ServerInfo

__all__ = ["TRANSPORTS", "Connection"]

#: The values of ``Client(transport=...)``.
TRANSPORTS = ("grpcio", "native")

#: Extra seconds a step/reset waits beyond the server's barrier deadline, so
#: the server's own DEADLINE_EXCEEDED (nothing advanced, retry allowed) comes
#: back rather than a client-side timeout.
_BARRIER_MARGIN_S = 5.0


def _normalize_address(address: str) -> str:
    address = str(address).strip()
    for prefix in ("grpc://", "http://", "https://"):
        if address.startswith(prefix):
            address = address[len(prefix) :]
    return address.rstrip("/")


class Connection:
    """A channel to one uavsim server and the calls made on it.

    The arguments are those of :class:`uavsim.Client` (which see), less
    ``check``: the constructor opens the channel without contacting the
    server.

    Attributes:
        address: ``"host:port"`` of the server.
        timeout: default deadline in seconds of each call.
        connect_timeout: deadline of the first call, and of the native
            transport's TCP connection.
        transport: ``"grpcio"`` or ``"native"``: what unary calls go through.
    """

    def __init__(
        self,
        address: str,
        *,
        timeout: float = 30.0,
        connect_timeout: float = 5.0,
        options: Sequence[tuple[str, Any]] | None = None,
        token: str | None = None,
        tls: bool | TlsConfig | None = None,
        transport: str | None = None,
    ):
        """Open the channel (and, for ``transport="native"``, the native connection)."""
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
            self._channel = grpc.secure_channel(self.address, channel_credentials(tls), options=opts)
        else:
            self._channel = grpc.insecure_channel(self.address, options=opts)
        self._stub = pb_grpc.SimulatorStub(self._channel)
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

    # -- calls --------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError("this uavsim.Client is closed")

    def _call(self, name: str, request, timeout: float | None = None, connect: bool = False):
        """Invoke a unary RPC, converting failures into :class:`UavsimError`."""
        self._check_open()
        method = getattr(self._stub, name)
        t = self.timeout if timeout is None else timeout
        try:
            return method(request, timeout=t, wait_for_ready=False, metadata=self._metadata)
        except grpc.RpcError as err:
            raise self._convert(err, name, connect, t) from None

    def _future(self, name: str, request, timeout: float | None = None):
        """Start a unary RPC on grpcio and return its :class:`grpc.Future`
        (the native transport makes blocking calls only); ``timeout``
        defaults to :meth:`barrier_timeout`, as only steps and resets are
        made this way."""
        self._check_open()
        t = self.barrier_timeout() if timeout is None else timeout
        return getattr(self._stub, name).future(request, timeout=t, wait_for_ready=False, metadata=self._metadata)

    def _convert(
        self, err: grpc.RpcError, name: str, connect: bool = False, timeout: float | None = None
    ) -> UavsimError:
        """The :class:`UavsimError` of a failed call; with ``connect``, a
        deadline reads as an unreachable server."""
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

    # -- server -------------------------------------------------------------

    def server_info(self, timeout: float | None = None) -> ServerInfo:
        """Protocol version, capabilities and limits of the server (``GetServerInfo``)."""
        info = ServerInfo.from_proto(self._call("GetServerInfo", pb.GetServerInfoRequest(), timeout, connect=True))
        # Kept for barrier_timeout: the server's barrier deadline bounds steps.
        self._info = info
        return info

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
