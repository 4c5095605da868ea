//! The server's domain errors and their one mapping onto gRPC statuses.
//!
//! Every status the server sends comes from an [`Error`]: its gRPC code, its
//! message, and a machine-readable [`Reason`] in a `google.rpc.ErrorInfo`
//! (domain [`REASON_DOMAIN`]) among the status details, so that clients
//! branch on the reason, never on timing or message text. A StepStream's
//! in-band `StreamError` carries the same reason.

use std::collections::HashMap;

use thiserror::Error as ThisError;
use tonic_types::{ErrorDetails, StatusExt};
use uavsim::SimError;

/// The `domain` of every `ErrorInfo` the server sends.
pub const REASON_DOMAIN: &str = "uavsim.v1";

/// Why a request failed, finer than its status code; sent as
/// `ErrorInfo.reason` (the SCREAMING_CASE names below).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Reason {
    /// A request field is malformed (INVALID_ARGUMENT).
    InvalidRequest,
    /// A setting is unknown or out of its bounds (INVALID_ARGUMENT).
    InvalidSetting,
    /// An action array has the wrong length or a value that is not finite
    /// or outside [0, 1] (INVALID_ARGUMENT).
    InvalidAction,
    /// No such session (NOT_FOUND).
    SessionNotFound,
    /// No such agent in the session (NOT_FOUND).
    AgentNotFound,
    /// The session was closed (NOT_FOUND for new requests).
    SessionClosed,
    /// The role already has an agent (ALREADY_EXISTS).
    RoleTaken,
    /// The owner token or join secret is missing or wrong (PERMISSION_DENIED).
    BadCredential,
    /// A world must be reset first (FAILED_PRECONDITION).
    NeedsReset,
    /// This agent already took part in the pending or running tick, or
    /// the partner's pending tick is of another kind (FAILED_PRECONDITION).
    TickConflict,
    /// A server cap: sessions, worlds, message size, RPCs in flight
    /// (RESOURCE_EXHAUSTED).
    ServerLimit,
    /// The tenant's quota (RESOURCE_EXHAUSTED).
    TenantQuota,
    /// The connection's or the server's budget of unread reply bytes
    /// (RESOURCE_EXHAUSTED).
    ReplyBudget,
    /// The partner did not arrive within the barrier deadline; nothing
    /// advanced, retry (DEADLINE_EXCEEDED).
    BarrierTimeout,
    /// The call's own deadline (grpc-timeout, or the server's request
    /// timeout) passed before its reply (DEADLINE_EXCEEDED).
    CallDeadline,
    /// The partner left or disconnected (ABORTED).
    PartnerLeft,
    /// The session was closed while this request waited in a tick (ABORTED).
    SessionAborted,
    /// The server is shutting down (UNAVAILABLE).
    ShuttingDown,
    /// No or a wrong bearer token (UNAUTHENTICATED).
    Unauthenticated,
    /// A Step asked for its results in shared memory without a region
    /// (FAILED_PRECONDITION: ShareStepResults first).
    NotShared,
    /// Shared memory is not available on this server's platform
    /// (UNIMPLEMENTED).
    NoSharedMemory,
    /// A bug on the server's side (INTERNAL).
    Internal,
}

impl Reason {
    /// The reason as sent in `ErrorInfo.reason`.
    pub fn as_str(self) -> &'static str {
        match self {
            Reason::InvalidRequest => "INVALID_REQUEST",
            Reason::InvalidSetting => "INVALID_SETTING",
            Reason::InvalidAction => "INVALID_ACTION",
            Reason::SessionNotFound => "SESSION_NOT_FOUND",
            Reason::AgentNotFound => "AGENT_NOT_FOUND",
            Reason::SessionClosed => "SESSION_CLOSED",
            Reason::RoleTaken => "ROLE_TAKEN",
            Reason::BadCredential => "BAD_CREDENTIAL",
            Reason::NeedsReset => "NEEDS_RESET",
            Reason::TickConflict => "TICK_CONFLICT",
            Reason::ServerLimit => "SERVER_LIMIT",
            Reason::TenantQuota => "TENANT_QUOTA",
            Reason::ReplyBudget => "REPLY_BUDGET",
            Reason::BarrierTimeout => "BARRIER_TIMEOUT",
            Reason::CallDeadline => "CALL_DEADLINE",
            Reason::PartnerLeft => "PARTNER_LEFT",
            Reason::SessionAborted => "SESSION_ABORTED",
            Reason::ShuttingDown => "SHUTTING_DOWN",
            Reason::Unauthenticated => "UNAUTHENTICATED",
            Reason::NotShared => "NOT_SHARED",
            Reason::NoSharedMemory => "NO_SHARED_MEMORY",
            Reason::Internal => "INTERNAL",
        }
    }

    /// The gRPC code of this reason.
    pub fn code(self) -> tonic::Code {
        use tonic::Code;
        match self {
            Reason::InvalidRequest | Reason::InvalidSetting | Reason::InvalidAction => {
                Code::InvalidArgument
            }
            Reason::SessionNotFound | Reason::AgentNotFound | Reason::SessionClosed => {
                Code::NotFound
            }
            Reason::RoleTaken => Code::AlreadyExists,
            Reason::BadCredential => Code::PermissionDenied,
            Reason::NeedsReset | Reason::TickConflict | Reason::NotShared => {
                Code::FailedPrecondition
            }
            Reason::NoSharedMemory => Code::Unimplemented,
            Reason::ServerLimit | Reason::TenantQuota | Reason::ReplyBudget => {
                Code::ResourceExhausted
            }
            Reason::BarrierTimeout | Reason::CallDeadline => Code::DeadlineExceeded,
            Reason::PartnerLeft | Reason::SessionAborted => Code::Aborted,
            Reason::ShuttingDown => Code::Unavailable,
            Reason::Unauthenticated => Code::Unauthenticated,
            Reason::Internal => Code::Internal,
        }
    }
}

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
    /// Any other refusal: its reason (which fixes its code) and message.
    #[error("{message}")]
    Refused {
        /// Why.
        reason: Reason,
        /// What happened, for people.
        message: String,
    },
}

impl Error {
    /// An [`Error::InvalidArgument`] for `field`.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// A refusal for `reason`.
    pub fn refused(reason: Reason, message: impl Into<String>) -> Self {
        Error::Refused {
            reason,
            message: message.into(),
        }
    }

    /// NOT_FOUND for session `id`: what an unknown id gets, and what a
    /// caller of another tenant gets for a session that exists (the same
    /// words, so that the answer does not tell the two apart).
    pub fn no_session(id: &str) -> Self {
        Self::refused(
            Reason::SessionNotFound,
            format!("no session {}", crate::ids::show(id)),
        )
    }

    /// Why the request failed.
    pub fn reason(&self) -> Reason {
        match self {
            Error::Sim(e) => match e {
                SimError::NeedsReset { .. } => Reason::NeedsReset,
                SimError::Config(_) => Reason::InvalidSetting,
                SimError::WrongLength { .. }
                | SimError::NonFiniteAction { .. }
                | SimError::ActionOutOfRange { .. } => Reason::InvalidAction,
                SimError::InvalidArgument { .. }
                | SimError::NotAnAgentRole { .. }
                | SimError::WrongRoleCount { .. } => Reason::InvalidRequest,
            },
            Error::InvalidArgument { field, .. } if field == "actions" => Reason::InvalidAction,
            Error::InvalidArgument { .. } => Reason::InvalidRequest,
            Error::Refused { reason, .. } => *reason,
        }
    }

    /// The gRPC status code this error maps to.
    pub fn code(&self) -> tonic::Code {
        self.reason().code()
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
        let info =
            ErrorDetails::with_error_info(e.reason().as_str(), REASON_DOMAIN, HashMap::new());
        tonic::Status::with_error_details(e.code(), e.message(), info)
    }
}

/// Result with the server's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
