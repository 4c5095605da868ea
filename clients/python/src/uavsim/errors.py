"""Exceptions raised for server errors.

Every error the server returns (a gRPC status) is raised as a subclass of
:class:`UavsimError` chosen by its status code, carrying ``.code`` (a
:class:`grpc.StatusCode`) and ``.details`` (the server's message, which names
the offending field, e.g. ``"actions[7]: 1.5 is outside [0, 1]"``).

The subclasses also derive from the closest built-in exception, so generic
handlers work: :class:`InvalidArgument` is a :class:`ValueError`,
:class:`NotFound` a :class:`LookupError`, :class:`DeadlineExceeded` a
:class:`TimeoutError`, :class:`PermissionDenied` a :class:`PermissionError`
and :class:`Unavailable` a :class:`ConnectionError`.

Invalid actions caught on the client side (wrong shape, not finite, outside
[0, 1]) raise a plain :class:`ValueError` before anything is sent.
"""

from __future__ import annotations

import grpc

__all__ = [
    "UavsimError",
    "Cancelled",
    "UnknownError",
    "InvalidArgument",
    "DeadlineExceeded",
    "NotFound",
    "AlreadyExists",
    "PermissionDenied",
    "ResourceExhausted",
    "FailedPrecondition",
    "Aborted",
    "OutOfRange",
    "Unimplemented",
    "Internal",
    "Unavailable",
    "DataLoss",
    "Unauthenticated",
    "error_for_code",
    "from_rpc_error",
    "reason_from_status_details",
    "REASON_DOMAIN",
    "BARRIER_TIMEOUT",
    "status_code_from_int",
]


#: The ``domain`` of the server's ``google.rpc.ErrorInfo`` details.
REASON_DOMAIN = "uavsim.v1"
#: The reason of a barrier wait that timed out with nothing advanced.
BARRIER_TIMEOUT = "BARRIER_TIMEOUT"


class UavsimError(Exception):
    """A server-side error, or a transport failure, of a uavsim RPC.

    Attributes:
        code: the :class:`grpc.StatusCode` of the failure.
        details: the server's message (or the transport's description).
        rpc: the name of the RPC that failed (e.g. ``"Step"``), when known.
        reason: the server's machine-readable reason (``"BARRIER_TIMEOUT"``,
            ``"PARTNER_LEFT"``, ``"NEEDS_RESET"``, ``"ROLE_TAKEN"``, ... as
            listed in the protocol), or ``None`` when the server gave none
            (a client-side failure). Branch on this, not on ``details``.
    """

    #: The status code this class stands for (``None`` for the base class).
    status_code: grpc.StatusCode | None = None

    def __init__(self, code: grpc.StatusCode, details: str, rpc: str | None = None, reason: str | None = None):
        """Build the error from a status code, a message, the RPC's name and the reason."""
        self.code = code
        self.details = details
        self.rpc = rpc
        self.reason = reason or None
        where = f"{rpc}: " if rpc else ""
        super().__init__(f"{where}{code.name}: {details}")

    def __reduce__(self):
        """Pickle support (errors cross process boundaries in tests)."""
        return (type(self), (self.code, self.details, self.rpc, self.reason))


class Cancelled(UavsimError):
    """CANCELLED: the call was cancelled (usually by the client)."""

    status_code = grpc.StatusCode.CANCELLED


class UnknownError(UavsimError):
    """UNKNOWN: an error the server did not classify."""

    status_code = grpc.StatusCode.UNKNOWN


class InvalidArgument(UavsimError, ValueError):
    """INVALID_ARGUMENT: a bad field (unknown setting path, bad action, ...)."""

    status_code = grpc.StatusCode.INVALID_ARGUMENT


class DeadlineExceeded(UavsimError, TimeoutError):
    """DEADLINE_EXCEEDED: the client's timeout, or the two-agent barrier deadline.

    At the barrier nothing advanced and the same request may be retried.

    Attributes:
        barrier: True when the server's two-agent barrier deadline expired
            (reason ``BARRIER_TIMEOUT``: the partner is late, nothing
            advanced), False for the call's own deadline, whether the client
            or the server (reason ``CALL_DEADLINE``) saw it pass.
    """

    status_code = grpc.StatusCode.DEADLINE_EXCEEDED

    @property
    def barrier(self) -> bool:
        """True for the server's barrier timeout (see the class docs)."""
        return self.reason == BARRIER_TIMEOUT


class NotFound(UavsimError, LookupError):
    """NOT_FOUND: no such session or agent (closed, expired or never created)."""

    status_code = grpc.StatusCode.NOT_FOUND


class AlreadyExists(UavsimError):
    """ALREADY_EXISTS: the role was already taken by another agent."""

    status_code = grpc.StatusCode.ALREADY_EXISTS


class PermissionDenied(UavsimError, PermissionError):
    """PERMISSION_DENIED: no right credential for the session (joining
    without its join ticket, or closing without its owner token)."""

    status_code = grpc.StatusCode.PERMISSION_DENIED


class ResourceExhausted(UavsimError):
    """RESOURCE_EXHAUSTED: a server limit (sessions, worlds, message size) was hit."""

    status_code = grpc.StatusCode.RESOURCE_EXHAUSTED


class FailedPrecondition(UavsimError):
    """FAILED_PRECONDITION: e.g. stepping before reset, an ended world, or sending twice in a tick."""

    status_code = grpc.StatusCode.FAILED_PRECONDITION


class Aborted(UavsimError):
    """ABORTED: the partner left or disconnected, or the session was closed mid-tick."""

    status_code = grpc.StatusCode.ABORTED


class OutOfRange(UavsimError):
    """OUT_OF_RANGE."""

    status_code = grpc.StatusCode.OUT_OF_RANGE


class Unimplemented(UavsimError):
    """UNIMPLEMENTED: the server does not offer this RPC or feature."""

    status_code = grpc.StatusCode.UNIMPLEMENTED


class Internal(UavsimError):
    """INTERNAL: a server bug."""

    status_code = grpc.StatusCode.INTERNAL


class Unavailable(UavsimError, ConnectionError):
    """UNAVAILABLE: the server cannot be reached (not running, wrong address, shut down)."""

    status_code = grpc.StatusCode.UNAVAILABLE


class DataLoss(UavsimError):
    """DATA_LOSS."""

    status_code = grpc.StatusCode.DATA_LOSS


class Unauthenticated(UavsimError):
    """UNAUTHENTICATED."""

    status_code = grpc.StatusCode.UNAUTHENTICATED


_BY_CODE = {
    cls.status_code: cls
    for cls in (
        Cancelled,
        UnknownError,
        InvalidArgument,
        DeadlineExceeded,
        NotFound,
        AlreadyExists,
        PermissionDenied,
        ResourceExhausted,
        FailedPrecondition,
        Aborted,
        OutOfRange,
        Unimplemented,
        Internal,
        Unavailable,
        DataLoss,
        Unauthenticated,
    )
}

_CODE_BY_INT = {code.value[0]: code for code in grpc.StatusCode}


def status_code_from_int(value: int) -> grpc.StatusCode:
    """Map a google.rpc.Code integer (as in ``StreamError.code``) to a :class:`grpc.StatusCode`."""
    return _CODE_BY_INT.get(int(value), grpc.StatusCode.UNKNOWN)


def error_for_code(
    code: grpc.StatusCode, details: str, rpc: str | None = None, reason: str | None = None
) -> UavsimError:
    """Build the :class:`UavsimError` subclass instance for ``code``."""
    cls = _BY_CODE.get(code, UavsimError)
    return cls(code, details, rpc, reason)


def reason_from_status_details(raw: bytes | None) -> str | None:
    """The ``ErrorInfo.reason`` in a serialized ``google.rpc.Status``
    (the ``grpc-status-details-bin`` trailer), if the server put one there."""
    if not raw:
        return None
    from google.rpc import error_details_pb2, status_pb2

    try:
        status = status_pb2.Status.FromString(raw)
    except Exception:  # a malformed trailer is no reason
        return None
    for detail in status.details:
        info = error_details_pb2.ErrorInfo()
        if detail.Is(info.DESCRIPTOR) and detail.Unpack(info) and info.domain == REASON_DOMAIN:
            return info.reason
    return None


def _reason_of(err: grpc.RpcError) -> str | None:
    reason = getattr(err, "reason", None)
    if callable(reason):  # a native transport error carries it directly
        return reason()
    trailers = err.trailing_metadata() if hasattr(err, "trailing_metadata") else None
    for key, value in trailers or ():
        if key == "grpc-status-details-bin":
            return reason_from_status_details(value)
    return None


def from_rpc_error(err: grpc.RpcError, rpc: str | None = None, address: str | None = None) -> UavsimError:
    """Convert a :class:`grpc.RpcError` into the matching :class:`UavsimError`.

    For UNAVAILABLE the message names the address that could not be reached.
    """
    code = err.code() if hasattr(err, "code") else grpc.StatusCode.UNKNOWN
    details = err.details() if hasattr(err, "details") else str(err)
    if code is None:
        code = grpc.StatusCode.UNKNOWN
    details = details or ""
    if code == grpc.StatusCode.UNAVAILABLE and address:
        details = f"uavsim server at {address} is unavailable (is it running?): {details}"
    return error_for_code(code, details, rpc, _reason_of(err))
