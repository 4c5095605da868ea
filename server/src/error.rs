//! The server's domain errors and their one mapping onto gRPC status codes.

use thiserror::Error as ThisError;
use uavsim::SimError;

/// Everything a request can fail with. [`From<Error> for tonic::Status`] is
/// the single place where these become gRPC status codes.
#[derive(Clone, Debug, ThisError, PartialEq)]
pub enum Error {
    /// The simulation refused the request (bad setting, bad action, world
    /// needing a reset, ...).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A request field is malformed; `field` names it (e.g. `actions`, `mask[3]`).
    #[error("{field}: {reason}")]
    InvalidArgument {
        /// The offending field.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A session or agent does not exist.
    #[error("{0}")]
    NotFound(String),
    /// A role is already taken.
    #[error("{0}")]
    AlreadyExists(String),
    /// The caller lacks the credential: a session's owner token or join secret.
    #[error("{0}")]
    PermissionDenied(String),
    /// The request is valid but not now (e.g. stepping twice in one tick).
    #[error("{0}")]
    FailedPrecondition(String),
    /// A server cap was hit (sessions, worlds, message size).
    #[error("{0}")]
    ResourceExhausted(String),
    /// A two-agent tick did not complete within the barrier deadline.
    #[error("{0}")]
    DeadlineExceeded(String),
    /// A tick was abandoned: the partner left or disconnected, or the session closed.
    #[error("{0}")]
    Aborted(String),
    /// The server is shutting down.
    #[error("{0}")]
    Unavailable(String),
    /// A bug on the server's side.
    #[error("{0}")]
    Internal(String),
}

impl Error {
    /// An [`Error::InvalidArgument`] for `field`.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The gRPC status code this error maps to.
    pub fn code(&self) -> tonic::Code {
        use tonic::Code;
        match self {
            Error::Sim(e) => match e {
                SimError::NeedsReset { .. } => Code::FailedPrecondition,
                SimError::Config(_)
                | SimError::WrongLength { .. }
                | SimError::NonFiniteAction { .. }
                | SimError::ActionOutOfRange { .. }
                | SimError::InvalidArgument { .. }
                | SimError::NotAnAgentRole { .. }
                | SimError::WrongRoleCount { .. } => Code::InvalidArgument,
            },
            Error::InvalidArgument { .. } => Code::InvalidArgument,
            Error::NotFound(_) => Code::NotFound,
            Error::AlreadyExists(_) => Code::AlreadyExists,
            Error::PermissionDenied(_) => Code::PermissionDenied,
            Error::FailedPrecondition(_) => Code::FailedPrecondition,
            Error::ResourceExhausted(_) => Code::ResourceExhausted,
            Error::DeadlineExceeded(_) => Code::DeadlineExceeded,
            Error::Aborted(_) => Code::Aborted,
            Error::Unavailable(_) => Code::Unavailable,
            Error::Internal(_) => Code::Internal,
        }
    }
}

/// Longest status message sent, bytes: messages quote request values (a
/// setting, an id), and a status message travels as an HTTP/2 header.
pub const MAX_MESSAGE_CHARS: usize = 1024;

impl Error {
    /// The message as sent to the client: cut to [`MAX_MESSAGE_CHARS`].
    pub fn message(&self) -> String {
        let m = self.to_string();
        if m.len() <= MAX_MESSAGE_CHARS {
            return m;
        }
        let mut end = MAX_MESSAGE_CHARS;
        while !m.is_char_boundary(end) {
            end -= 1;
        }
        format!("{}... ({} bytes in all)", &m[..end], m.len())
    }
}

impl From<Error> for tonic::Status {
    fn from(e: Error) -> Self {
        tonic::Status::new(e.code(), e.message())
    }
}

/// Result with the server's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
