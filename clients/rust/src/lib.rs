//! # uavsim-client: a typed async client for the uavsim.v1 protocol
//!
//! Connect to a `uavsim-server`, create sessions of N independent worlds,
//! join a role, and reset and step them with flat `f64` slices:
//!
//! ```no_run
//! use uavsim_client::{Client, Role, Scenario, SessionConfig};
//! # async fn demo() -> uavsim_client::Result<()> {
//! let client = Client::connect("127.0.0.1:50051").await?;
//! let session = client
//!     .create_session(SessionConfig::new(Scenario::FlyToPoint).num_worlds(4).seed(1))
//!     .await?;
//! let agent = session.join(Role::Evader).await?;
//! let reset = agent.reset(None, None).await?;
//! assert_eq!(reset.observations.len(), 4 * agent.observation_size());
//! let out = agent.step(&[0.6; 4 * 2]).await?;
//! println!("rewards {:?}, outcomes {:?}", out.rewards, out.outcome);
//! session.close().await?;
//! # Ok(()) }
//! ```
//!
//! - [`Client`] (cheap to clone) with [`ClientOptions`]: plain text by
//!   default, a bearer token sent as `authorization: Bearer <token>`, and
//!   TLS behind the `tls` cargo feature (rustls/ring via tonic's
//!   `tls-ring`).
//! - [`Session`] and [`Agent`] handles; a session's owner token closes it,
//!   its join ticket ([`Session::join_ticket`], `"<session_id>:<join_secret>"`)
//!   lets another process join it ([`Client::join`]).
//! - [`StepOutput`] and [`ResetOutput`]
//!   decode the protocol's packed little-endian arrays ([`codec`]) into
//!   `Vec`s, with [`Outcome`] values per world.
//! - [`AgentStream`]: pipelined stepping over `StepStream`.
//! - [`Doorbell`] (Linux): stepping a server on this host through shared
//!   memory and a Unix socket, without a gRPC call per step.
//! - [`Error`] keeps the server's gRPC [`Code`] and message
//!   ([`Error::code`], [`Error::message`]).
//!
//! Examples (`cargo run --release -p uavsim-client --example NAME -- --help`):
//! `random_agent`, `pilot`, `self_play`, `loadgen`.
#![warn(missing_docs)]

mod client;
pub mod codec;
#[cfg(target_os = "linux")]
mod doorbell;
mod error;
mod output;
mod session;
mod stream;
mod types;

pub use client::{
    parse_join_ticket, AuthInterceptor, Client, ClientOptions, RawClient, SessionPage, TlsOptions,
};
#[cfg(target_os = "linux")]
pub use doorbell::Doorbell;
pub use error::{is_graceful_go_away, Error, Result, BARRIER_TIMEOUT};
pub use output::{ResetOutput, StepOutput, WorldStates};
pub use session::{Agent, Session};
pub use stream::{AgentStream, Reply, ReplyBody};
pub use tonic::Code;
pub use types::{
    ArraySpec, AutoresetMode, Limits, ObservationScaling, Outcome, OutcomeExt, Role, RoleSpec,
    Scenario, ServerInfo, SessionConfig, SessionInfo, SessionSpec,
};
/// The generated protocol types (`uavsim_proto::v1`).
pub use uavsim_proto::v1 as proto;
/// The protocol version this client speaks.
pub use uavsim_proto::PROTOCOL_VERSION;
