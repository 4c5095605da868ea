//! The client's error type.

use tonic::Code;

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

    /// True when the server reported DEADLINE_EXCEEDED, which in a
    /// two-agent session means the partner did not arrive in time and
    /// nothing advanced: the same request may simply be sent again.
    pub fn is_retryable_tick_timeout(&self) -> bool {
        self.code() == Code::DeadlineExceeded
    }

    pub(crate) fn protocol(msg: impl Into<String>) -> Self {
        Error::Protocol(msg.into())
    }
}

impl From<tonic::Status> for Error {
    fn from(status: tonic::Status) -> Self {
        Error::Status(Box::new(status))
    }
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
