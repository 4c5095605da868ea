//! Shared helpers of the integration tests: an in-process server on
//! 127.0.0.1:0, tonic clients, packed-array codecs and session shortcuts.
#![allow(dead_code)]

pub mod certs;
pub mod doorbell;
pub mod hostile;
pub mod http;
pub mod proc;
pub mod raw;
pub mod region;

use std::collections::HashMap;
use std::time::Duration;

use bytes::Bytes;
use tonic::transport::Channel;
use tonic::Code;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_client::SimulatorClient;
use uavsim_server::{Server, ServerConfig};

/// A tonic client of the Simulator service.
pub type Client = SimulatorClient<Channel>;

/// A test configuration: port 0, a short barrier deadline.
pub fn config() -> ServerConfig {
    ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        barrier_deadline: Duration::from_millis(1500),
        shutdown_grace: Duration::from_secs(2),
        ..ServerConfig::default()
    }
}

/// Starts a server with `config()`.
pub async fn start() -> Server {
    start_with(config()).await
}

/// Starts a server with `cfg`.
pub async fn start_with(cfg: ServerConfig) -> Server {
    Server::start(cfg).await.expect("server starts")
}

/// A client on its own new connection to `server`.
pub async fn client(server: &Server) -> Client {
    let url = format!("http://{}", server.local_addr());
    let channel = Channel::from_shared(url)
        .unwrap()
        .connect()
        .await
        .expect("connect");
    SimulatorClient::new(channel)
        .max_decoding_message_size(usize::MAX)
        .max_encoding_message_size(usize::MAX)
}

/// Adds a tenant's bearer token to every request.
pub type AuthFn =
    Box<dyn FnMut(tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> + Send>;
/// A client whose every request carries a bearer token.
pub type Authed = SimulatorClient<tonic::service::interceptor::InterceptedService<Channel, AuthFn>>;

/// A client of `server` on its own connection, sending `token` with every call.
pub async fn as_token(server: &Server, token: &'static str) -> Authed {
    let ch = Channel::from_shared(format!("http://{}", server.local_addr()))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let auth: AuthFn = Box::new(move |mut r: tonic::Request<()>| {
        let v: tonic::metadata::MetadataValue<_> = format!("Bearer {token}").parse().unwrap();
        r.metadata_mut().insert("authorization", v);
        Ok(r)
    });
    SimulatorClient::with_interceptor(ch, auth)
}

/// Packs f64 values as F64LE.
pub fn pack(values: &[f64]) -> Bytes {
    values
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect::<Vec<u8>>()
        .into()
}

/// Unpacks F64LE bytes.
pub fn unpack(bytes: &[u8]) -> Vec<f64> {
    assert_eq!(bytes.len() % 8, 0, "F64LE length");
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// Unpacks U32LE bytes.
pub fn unpack_u32(bytes: &[u8]) -> Vec<u32> {
    bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// Hover-ish actions for `n` worlds (0.6, 0.6 each).
pub fn actions(n: usize) -> Bytes {
    pack(&vec![0.6; n * 2])
}

/// A create request for `scenario` with `n` worlds and `seed`.
pub fn create_req(scenario: pb::Scenario, n: u32, seed: u64) -> pb::CreateSessionRequest {
    pb::CreateSessionRequest {
        scenario: scenario as i32,
        num_worlds: n,
        seed,
        ..Default::default()
    }
}

/// Settings from pairs.
pub fn settings(pairs: &[(&str, &str)]) -> HashMap<String, String> {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// The owner tokens of the sessions [`create`] made, by session id.
static OWNERS: std::sync::Mutex<Option<HashMap<String, String>>> = std::sync::Mutex::new(None);

/// Remembers the owner token of a session created without [`create`].
#[allow(dead_code)]
pub fn remember(created: &pb::CreateSessionResponse) {
    OWNERS
        .lock()
        .unwrap()
        .get_or_insert_with(HashMap::new)
        .insert(created.session_id.clone(), created.owner_token.clone());
}

/// The owner token of a session [`create`] made ("" for any other id).
#[allow(dead_code)]
pub fn cred(session: &str) -> String {
    OWNERS
        .lock()
        .unwrap()
        .as_ref()
        .and_then(|m| m.get(session).cloned())
        .unwrap_or_default()
}

/// A close request with the session's owner token.
#[allow(dead_code)]
pub fn close_req(session: &str) -> pb::CloseSessionRequest {
    pb::CloseSessionRequest {
        session_id: session.to_string(),
        owner_token: cred(session),
    }
}

/// The first page of sessions.
#[allow(dead_code)]
pub fn list_req() -> pb::ListSessionsRequest {
    pb::ListSessionsRequest::default()
}

/// Creates a session, returning its id (its owner token is kept for [`cred`]).
pub async fn create(c: &mut Client, req: pb::CreateSessionRequest) -> String {
    let created = c.create_session(req).await.expect("create").into_inner();
    remember(&created);
    created.session_id
}

/// Joins `role` of `session`, returning the agent id.
pub async fn join(c: &mut Client, session: &str, role: pb::Role) -> String {
    c.join_session(pb::JoinSessionRequest {
        session_id: session.to_string(),
        role: role as i32,
        credential: cred(session),
    })
    .await
    .expect("join")
    .into_inner()
    .agent_id
}

/// A single-agent fly-to-point session of `n` worlds, joined and reset:
/// (session id, agent id, reset reply).
pub async fn ready_session(
    c: &mut Client,
    n: u32,
    seed: u64,
) -> (String, String, pb::ResetResponse) {
    let s = create(c, create_req(pb::Scenario::FlyToPoint, n, seed)).await;
    let a = join(c, &s, pb::Role::Evader).await;
    let r = reset(c, &s, &a).await.expect("reset");
    (s, a, r)
}

/// Shares `agent`'s step results: its region and doorbell.
pub async fn share(c: &mut Client, session: &str, agent: &str) -> pb::ShareStepResultsResponse {
    c.share_step_results(pb::ShareStepResultsRequest {
        session_id: session.to_string(),
        agent_id: agent.to_string(),
    })
    .await
    .expect("share step results")
    .into_inner()
}

/// Resets every world.
pub async fn reset(
    c: &mut Client,
    session: &str,
    agent: &str,
) -> Result<pb::ResetResponse, tonic::Status> {
    c.reset(pb::ResetRequest {
        session_id: session.to_string(),
        agent_id: agent.to_string(),
        mask: Bytes::new(),
        seed: None,
    })
    .await
    .map(|r| r.into_inner())
}

/// Steps with `actions`.
pub async fn step(
    c: &mut Client,
    session: &str,
    agent: &str,
    actions: Bytes,
) -> Result<pb::StepResponse, tonic::Status> {
    c.step(pb::StepRequest {
        session_id: session.to_string(),
        agent_id: agent.to_string(),
        actions,
        shared_results: false,
    })
    .await
    .map(|r| r.into_inner())
}

/// Asserts `r` failed with `code` and a message containing `needle`.
#[track_caller]
pub fn assert_status<T: std::fmt::Debug>(r: Result<T, tonic::Status>, code: Code, needle: &str) {
    match r {
        Ok(v) => panic!("expected {code:?} containing {needle:?}, got Ok({v:?})"),
        Err(s) => {
            assert_eq!(s.code(), code, "status {s:?}");
            assert!(
                s.message().contains(needle),
                "message {:?} lacks {needle:?}",
                s.message()
            );
        }
    }
}

/// An intercept session with both roles as agents, each joined on its own
/// connection: (session, evader client, evader id, interceptor client, interceptor id).
pub async fn two_agents(
    server: &Server,
    n: u32,
    seed: u64,
    extra: impl FnOnce(&mut pb::CreateSessionRequest),
) -> (String, Client, String, Client, String) {
    let mut ce = client(server).await;
    let mut ci = client(server).await;
    let mut req = create_req(pb::Scenario::Intercept, n, seed);
    extra(&mut req);
    let s = create(&mut ce, req).await;
    let e = join(&mut ce, &s, pb::Role::Evader).await;
    let i = join(&mut ci, &s, pb::Role::Interceptor).await;
    (s, ce, e, ci, i)
}
