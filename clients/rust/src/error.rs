//! The client's error type.

use tonic::Code;

/// The `domain` of the server's `ErrorInfo`s.
pub const REASON_DOMAIN: &str = "uavsim.v1";

/// The reason the server gives for a barrier wait that timed out with
/// nothing advanced (DEADLINE_EXCEEDED): the request may be sent again.
pub const BARRIER_TIMEOUT: &str = "BARRIER_TIMEOUT";

/// Shorthand for `Result<T, uavsim_client::Error>`.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong talking to a uavsim server.
///
/// Whatever the variant, [`Error::code`] gives a gRPC status code and
/// [`Error::message`] a human-readable message, so callers can branch on
/// the code alone:
///
/// ```
/// use uavsim_client::{Code, Error};
/// let err = Error::from(tonic::Status::invalid_argument("actions[7]: 1.5 is outside [0, 1]"));
/// assert_eq!(err.code(), Code::InvalidArgument);
/// assert_eq!(err.message(), "actions[7]: 1.5 is outside [0, 1]");
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The server answered with a gRPC status (INVALID_ARGUMENT, NOT_FOUND,
    /// DEADLINE_EXCEEDED, ...). The status code and message are the server's,
    /// untouched. A rejected request on a step stream also lands here.
    ///
    /// So does a call that a broken connection cut off, always as
    /// UNAVAILABLE (tonic alone says INTERNAL, CANCELLED or UNKNOWN by the
    /// moment it broke); [`is_graceful_go_away`](crate::is_graceful_go_away)
    /// tells whether the server is known not to have applied it.
    #[error("server returned {}: {}", code_name(.0.code()), .0.message())]
    Status(Box<tonic::Status>),

    /// Connecting failed (bad endpoint, connection refused, TLS handshake).
    #[error("transport error: {0}")]
    Transport(#[from] tonic::transport::Error),

    /// The caller passed something the client refuses before sending it
    /// (an unparsable address, a token that is not valid header text, TLS
    /// asked for in a build without the `tls` feature, ...).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),

    /// The server's answer broke the protocol (a byte array of the wrong
    /// length, an unknown enum value, a missing field, an out-of-order
    /// stream response). Points at a server or version mismatch.
    #[error("protocol error: {0}")]
    Protocol(String),

    /// The step stream ended (the server closed it, or it was closed here)
    /// while requests were still expected.
    #[error("step stream closed")]
    StreamClosed,
}

impl Error {
    /// The gRPC status code of the error.
    ///
    /// [`Error::Status`] gives the server's code; the other variants map to
    /// the code a server would have used: transport errors and a closed
    /// stream are `Unavailable`, client-side argument errors
    /// `InvalidArgument`, protocol errors `Internal`.
    pub fn code(&self) -> Code {
        match self {
            Error::Status(s) => s.code(),
            Error::Transport(_) | Error::StreamClosed => Code::Unavailable,
            Error::InvalidArgument(_) => Code::InvalidArgument,
            Error::Protocol(_) => Code::Internal,
        }
    }

    /// The error's message: the server's status message for
    /// [`Error::Status`], a description otherwise.
    pub fn message(&self) -> std::borrow::Cow<'_, str> {
        match self {
            Error::Status(s) => std::borrow::Cow::Borrowed(s.message()),
            Error::InvalidArgument(m) | Error::Protocol(m) => std::borrow::Cow::Borrowed(m),
            other => std::borrow::Cow::Owned(other.to_string()),
        }
    }

    /// The server's full status, when the error came from the server.
    pub fn status(&self) -> Option<&tonic::Status> {
        match self {
            Error::Status(s) => Some(s),
            _ => None,
        }
    }

    /// The server's machine-readable reason (`ErrorInfo.reason` in the
    /// status details, e.g. `BARRIER_TIMEOUT`, `PARTNER_LEFT`,
    /// `NEEDS_RESET`, `ROLE_TAKEN`); `None` for errors the server did not
    /// send, or a server that sends no reasons.
    pub fn reason(&self) -> Option<String> {
        let status = self.status()?;
        let details = tonic_types::StatusExt::get_error_details(status);
        details
            .error_info()
            .filter(|i| i.domain == REASON_DOMAIN)
            .map(|i| i.reason.clone())
    }

    /// True when the server reported a barrier timeout (reason
    /// `BARRIER_TIMEOUT`): in a two-agent session the partner did not
    /// arrive in time and nothing advanced, so the same request may simply
    /// be sent again. A call's own deadline (reason `CALL_DEADLINE`, or a
    /// client-side timeout) is not.
    pub fn is_retryable_tick_timeout(&self) -> bool {
        self.code() == Code::DeadlineExceeded && self.reason().as_deref() == Some(BARRIER_TIMEOUT)
    }

    pub(crate) fn protocol(msg: impl Into<String>) -> Self {
        Error::Protocol(msg.into())
    }
}

impl From<tonic::Status> for Error {
    /// Wraps the status. A status that tonic made on this side from a broken
    /// connection (not one the server sent) becomes UNAVAILABLE, as in the
    /// other gRPC implementations: tonic itself reports a lost connection as
    /// INTERNAL (a GOAWAY), CANCELLED ("connection closed") or UNKNOWN
    /// ("transport error") depending on the moment it broke, so without this
    /// a caller could not tell a dead server from a server-side fault.
    fn from(status: tonic::Status) -> Self {
        if status.code() == Code::Unavailable || !is_connection_failure(&status) {
            return Error::Status(Box::new(status));
        }
        let msg = if is_graceful_go_away(&status) {
            format!(
                "the server closed the connection (HTTP/2 GOAWAY, NO_ERROR) before it read \
                 this request, so it did not apply it: the server is shutting down ({})",
                status.message()
            )
        } else {
            let cause = std::error::Error::source(&status)
                .map(|c| format!(": {c}"))
                .unwrap_or_default();
            format!(
                "the connection to the server failed before the reply came ({}{cause}); \
                 whether the server applied the request is unknown",
                status.message()
            )
        };
        Error::Status(Box::new(tonic::Status::unavailable(msg)))
    }
}

/// The `h2::Error` in a status's source chain, if any.
fn h2_cause(status: &tonic::Status) -> Option<&h2::Error> {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = std::error::Error::source(status);
    while let Some(e) = cause {
        if let Some(h2) = e.downcast_ref::<h2::Error>() {
            return Some(h2);
        }
        cause = e.source();
    }
    None
}

/// True when tonic made `status` on this side because the connection broke.
///
/// A status the server sent has no source. One with a transport or HTTP/2
/// connection error as its source is a connection failure; an HTTP/2 stream
/// reset (RST_STREAM) is not, because it ends just that call, and tonic
/// already maps its reason the way the gRPC spec says; nor is a client-side
/// timeout.
fn is_connection_failure(status: &tonic::Status) -> bool {
    if let Some(h2) = h2_cause(status) {
        return !h2.is_reset();
    }
    let mut cause: Option<&(dyn std::error::Error + 'static)> = std::error::Error::source(status);
    let mut transport = false;
    while let Some(e) = cause {
        // A client-side deadline (`Endpoint::timeout`) also arrives wrapped
        // as a transport error; the connection is fine, so it keeps its code.
        if e.is::<tonic::TimeoutExpired>() {
            return false;
        }
        transport |= e.is::<tonic::transport::Error>();
        cause = e.source();
    }
    transport
}

/// True when `status` came from the server's graceful GOAWAY (reason
/// NO_ERROR, as a draining server sends on SIGTERM) arriving before the
/// server had read the request: the server never saw the request, so sending
/// it again (to another replica) cannot apply it twice.
///
/// ```
/// let plain = tonic::Status::internal("boom");
/// assert!(!uavsim_client::is_graceful_go_away(&plain));
/// ```
pub fn is_graceful_go_away(status: &tonic::Status) -> bool {
    h2_cause(status).is_some_and(|h2| {
        h2.is_go_away() && h2.is_remote() && h2.reason() == Some(h2::Reason::NO_ERROR)
    })
}

/// The upper-snake name of a code (`INVALID_ARGUMENT`), as gRPC spells it.
pub(crate) fn code_name(code: Code) -> &'static str {
    match code {
        Code::Ok => "OK",
        Code::Cancelled => "CANCELLED",
        Code::Unknown => "UNKNOWN",
        Code::InvalidArgument => "INVALID_ARGUMENT",
        Code::DeadlineExceeded => "DEADLINE_EXCEEDED",
        Code::NotFound => "NOT_FOUND",
        Code::AlreadyExists => "ALREADY_EXISTS",
        Code::PermissionDenied => "PERMISSION_DENIED",
        Code::ResourceExhausted => "RESOURCE_EXHAUSTED",
        Code::FailedPrecondition => "FAILED_PRECONDITION",
        Code::Aborted => "ABORTED",
        Code::OutOfRange => "OUT_OF_RANGE",
        Code::Unimplemented => "UNIMPLEMENTED",
        Code::Internal => "INTERNAL",
        Code::Unavailable => "UNAVAILABLE",
        Code::DataLoss => "DATA_LOSS",
        Code::Unauthenticated => "UNAUTHENTICATED",
    }
}
