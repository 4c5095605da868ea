"""The native unary transport: the grpcio stub's unary methods made through
``uavsim_native`` (tonic on the calling thread, see ``clients/python/native``).

Only bytes cross into Rust: requests are serialized and replies parsed with
the same generated protobuf classes as on the grpcio path, and failures are
raised as :class:`grpc.RpcError` look-alikes, so everything above the stub
(error classes, retries, decoding) is shared by both transports.
``.future()`` calls stay on grpcio; a :class:`uavsim.StepStream` runs over
a native stream through ``uavsim.client.stream.NativePipe``, which
:meth:`NativeStub.open_stream` opens.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import grpc

from ._proto.uavsim.v1 import uavsim_pb2 as pb
from .errors import status_code_from_int

__all__ = ["NativeStub", "NativeRpcError", "import_native", "rpc_error"]


def import_native():
    """Import ``uavsim_native``, or explain how to install it."""
    try:
        import uavsim_native
    except ImportError as exc:
        raise ImportError(
            "transport='native' needs the uavsim_native extension: pip install ./clients/python/native "
            "(make venv installs it), or use transport='grpcio'"
        ) from exc
    return uavsim_native


class NativeRpcError(grpc.RpcError):
    """A failed native call, shaped like grpcio's errors (``code()``, ``details()``)."""

    def __init__(self, code: grpc.StatusCode, details: str, reason: str | None = None):
        super().__init__(f"{code.name}: {details}")
        self._code = code
        self._details = details
        self._reason = reason or None

    def code(self) -> grpc.StatusCode:
        """The gRPC status code."""
        return self._code

    def details(self) -> str:
        """The status message."""
        return self._details

    def reason(self) -> str | None:
        """The server's ErrorInfo reason, if any."""
        return self._reason


def rpc_error(failure) -> NativeRpcError:
    """The :class:`NativeRpcError` of a ``uavsim_native.RpcFailure``."""
    code, message, reason = failure.args
    return NativeRpcError(status_code_from_int(code), message, reason)


class _NativeUnary:
    """One unary method: called natively, ``.future()`` through grpcio."""

    def __init__(self, native, module, path: str, response_cls, grpc_method):
        self._native = native
        self._failure = module.RpcFailure
        self._path = path
        self._parse = response_cls.FromString
        self._grpc = grpc_method

    def __call__(
        self,
        request,
        timeout: float | None = None,
        wait_for_ready: bool | None = None,
        metadata: Sequence[tuple[str, str]] | None = None,
        **_: Any,
    ):
        try:
            data = self._native.unary(
                self._path, request.SerializeToString(), timeout, list(metadata) if metadata else None
            )
        except self._failure as exc:
            raise rpc_error(exc) from None
        return self._parse(data)

    def future(self, *args, **kwargs):
        """As grpcio's ``future`` (this transport makes blocking calls only)."""
        return self._grpc.future(*args, **kwargs)


class NativeStub:
    """A stand-in for ``SimulatorStub``: unary methods native (its
    ``StepStream`` attribute is grpcio's; :meth:`open_stream` is the native one).

    Args:
        address: ``host:port`` of the server.
        grpc_stub: the grpcio stub, for ``StepStream`` and futures.
        connect_timeout: seconds to wait for the TCP connection.
    """

    def __init__(self, address: str, grpc_stub, connect_timeout: float):
        module = import_native()
        #: The ``uavsim_native`` module (its ``RpcFailure`` is what calls raise).
        self.module = module
        self.channel = module.Channel(address, connect_timeout=connect_timeout)
        service = pb.DESCRIPTOR.services_by_name["Simulator"]
        for method in service.methods:
            grpc_method = getattr(grpc_stub, method.name)
            if method.client_streaming or method.server_streaming:
                setattr(self, method.name, grpc_method)
                continue
            response_cls = getattr(pb, method.output_type.name)
            path = f"/{service.full_name}/{method.name}"
            setattr(self, method.name, _NativeUnary(self.channel, module, path, response_cls, grpc_method))

    def open_stream(self, metadata: Sequence[tuple[str, str]] | None = None, timeout: float | None = None):
        """Open ``StepStream`` natively (the server must answer within
        ``timeout`` seconds); returns a ``uavsim_native.Stream``.

        Raises:
            NativeRpcError: the server refused it or cannot be reached.
        """
        try:
            return self.channel.stream("/uavsim.v1.Simulator/StepStream", list(metadata) if metadata else None, timeout)
        except self.module.RpcFailure as exc:
            raise rpc_error(exc) from None
