//! [`Session`] (one session of N worlds) and [`Agent`] (one role in it).

use std::sync::Arc;

use uavsim_proto::v1 as pb;

use crate::client::{make_ticket, Client, Credentials};
use crate::codec;
use crate::error::{Error, Result};
use crate::output::{ResetOutput, StepOutput, WorldStates};
use crate::stream::AgentStream;
use crate::types::{Role, RoleSpec, SessionInfo, SessionSpec};

/// A session of N worlds on the server. Dropping the handle does not close
/// the session: call [`Session::close`] (or let the server's idle TTL do it).
///
/// Its `Debug` output names the credentials it holds but not their values.
#[derive(Clone)]
pub struct Session {
    client: Client,
    id: Arc<str>,
    spec: Arc<SessionSpec>,
    owner_token: Option<Arc<str>>,
    join_secret: Option<Arc<str>>,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let hidden = |v: &Option<Arc<str>>| v.as_ref().map(|_| "<hidden>");
        f.debug_struct("Session")
            .field("client", &self.client)
            .field("id", &self.id)
            .field("spec", &self.spec)
            .field("owner_token", &hidden(&self.owner_token))
            .field("join_secret", &hidden(&self.join_secret))
            .finish()
    }
}

impl Session {
    pub(crate) fn new(client: Client, id: String, spec: SessionSpec, creds: Credentials) -> Self {
        Self {
            client,
            id: id.into(),
            spec: Arc::new(spec),
            owner_token: creds.owner_token,
            join_secret: creds.join_secret,
        }
    }

    /// The session's id. It names the session but is no credential: give
    /// another process [`Session::join_ticket`] to join.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The owner token (closes the session, and joins it): known to the
    /// client that created the session.
    pub fn owner_token(&self) -> Option<&str> {
        self.owner_token.as_deref()
    }

    /// The join secret (joins the session but cannot close it): known when
    /// this client created the session or opened it with a join ticket.
    pub fn join_secret(&self) -> Option<&str> {
        self.join_secret.as_deref()
    }

    /// The join ticket `"<session_id>:<join_secret>"`: what a partner
    /// process passes to [`Client::open_session`] or [`Client::join`] to
    /// take a role. `None` when the join secret is unknown here.
    pub fn join_ticket(&self) -> Option<String> {
        self.join_secret
            .as_deref()
            .map(|s| make_ticket(&self.id, s))
    }

    /// The session's spec.
    pub fn spec(&self) -> &SessionSpec {
        &self.spec
    }

    /// N, the number of worlds.
    pub fn num_worlds(&self) -> usize {
        self.spec.num_worlds
    }

    /// The client this session talks through.
    pub fn client(&self) -> &Client {
        &self.client
    }

    /// Takes `role` and returns its agent handle, sending the owner token or
    /// join secret this handle (or its client) knows. PERMISSION_DENIED
    /// without a right one; ALREADY_EXISTS when the role is taken;
    /// INVALID_ARGUMENT when the session does not hand it to agents.
    pub async fn join(&self, role: Role) -> Result<Agent> {
        let known = self.client.credentials_of(&self.id);
        let credential = self
            .owner_token
            .clone()
            .or(known.owner_token)
            .or_else(|| self.join_secret.clone())
            .or(known.join_secret);
        let r = self
            .client
            .raw()
            .join_session(pb::JoinSessionRequest {
                session_id: self.id.to_string(),
                role: role as i32,
                credential: credential.as_deref().unwrap_or("").to_string(),
            })
            .await?
            .into_inner();
        if let Some(secret) = &self.join_secret {
            if credential.as_ref() == Some(secret) {
                // It worked: later joins by bare id may reuse it.
                self.client.remember_join_secret(&self.id, secret);
            }
        }
        let spec = match r.spec {
            Some(s) => Arc::new(SessionSpec::try_from(s)?),
            None => self.spec.clone(),
        };
        Ok(Agent {
            client: self.client.clone(),
            session_id: self.id.clone(),
            agent_id: r.agent_id.into(),
            role,
            spec,
        })
    }

    /// The session's current state (joined roles, ticks, idle time).
    pub async fn info(&self) -> Result<SessionInfo> {
        self.client.get_session(&self.id).await
    }

    /// Closes the session with its owner token (this handle's, else its
    /// client's). Agents waiting in a tick get ABORTED. PERMISSION_DENIED
    /// without the owner token (e.g. a handle opened with a join ticket).
    pub async fn close(self) -> Result<()> {
        match &self.owner_token {
            Some(token) => self.client.close_session_with_token(&self.id, token).await,
            None => self.client.close_session(&self.id).await,
        }
    }
}

/// One role of a session, held by this client: reset, step, stream, leave.
///
/// Actions are one flat row-major slice of N x 2 values `(a1, a2)` per
/// world, each finite and within `[0, 1]`; the server rejects anything else
/// with INVALID_ARGUMENT naming the index (nothing is clipped here).
#[derive(Clone, Debug)]
pub struct Agent {
    client: Client,
    session_id: Arc<str>,
    agent_id: Arc<str>,
    role: Role,
    spec: Arc<SessionSpec>,
}

impl Agent {
    /// The session's id.
    pub fn session_id(&self) -> &str {
        &self.session_id
    }
    /// This agent's opaque id.
    pub fn agent_id(&self) -> &str {
        &self.agent_id
    }
    /// The role this agent holds.
    pub fn role(&self) -> Role {
        self.role
    }
    /// The session's spec.
    pub fn spec(&self) -> &SessionSpec {
        &self.spec
    }
    /// The spec of this agent's role (observation and action names and
    /// bounds).
    pub fn role_spec(&self) -> Option<&RoleSpec> {
        self.spec.role(self.role)
    }
    /// N, the number of worlds.
    pub fn num_worlds(&self) -> usize {
        self.spec.num_worlds
    }
    /// Width of one observation row (13).
    pub fn observation_size(&self) -> usize {
        self.spec.observation_size
    }
    /// Width of one action row (2).
    pub fn action_size(&self) -> usize {
        self.spec.action_size
    }

    pub(crate) fn client(&self) -> &Client {
        &self.client
    }

    pub(crate) fn reset_request(
        &self,
        mask: Option<&[bool]>,
        seed: Option<u64>,
    ) -> pb::ResetRequest {
        pb::ResetRequest {
            session_id: self.session_id.to_string(),
            agent_id: self.agent_id.to_string(),
            mask: mask.map(codec::encode_bool_u8).unwrap_or_default(),
            seed,
        }
    }

    pub(crate) fn step_request(&self, actions: &[f64]) -> pb::StepRequest {
        pb::StepRequest {
            session_id: self.session_id.to_string(),
            agent_id: self.agent_id.to_string(),
            actions: codec::encode_f64_le(actions),
            shared_results: false,
        }
    }

    /// Resets every world (`mask = None`) or those where `mask[i]` is true,
    /// optionally restarting their episode counters from `seed`. In a
    /// two-agent session this is a tick: it completes once both agents ask
    /// (with the same mask and seed).
    pub async fn reset(&self, mask: Option<&[bool]>, seed: Option<u64>) -> Result<ResetOutput> {
        let r = self
            .client
            .raw()
            .reset(self.reset_request(mask, seed))
            .await?
            .into_inner();
        ResetOutput::decode(r, self.num_worlds(), self.observation_size())
    }

    /// Steps all N worlds with `actions` (N x 2, row-major). In a
    /// two-agent session this is a tick: it completes once both agents have
    /// sent their actions (DEADLINE_EXCEEDED after the barrier deadline with
    /// nothing advanced: retry; ABORTED if the partner left).
    pub async fn step(&self, actions: &[f64]) -> Result<StepOutput> {
        let r = self
            .client
            .raw()
            .step(self.step_request(actions))
            .await?
            .into_inner();
        StepOutput::decode(r, self.num_worlds(), self.observation_size())
    }

    /// Where each world's bodies are, in world coordinates (positions,
    /// velocities, the evader's attitude, D), between ticks; changes nothing.
    pub async fn world_states(&self) -> Result<WorldStates> {
        let r = self
            .client
            .raw()
            .get_world_states(pb::GetWorldStatesRequest {
                session_id: self.session_id.to_string(),
                agent_id: self.agent_id.to_string(),
            })
            .await?
            .into_inner();
        WorldStates::decode(r, self.num_worlds())
    }

    /// Opens a pipelined step stream for this agent (`StepStream`): send
    /// several requests, receive the responses in order.
    pub async fn stream(&self) -> Result<AgentStream> {
        AgentStream::open(self.clone()).await
    }

    /// Gives the role back. A partner waiting in a tick gets ABORTED.
    pub async fn leave(self) -> Result<()> {
        self.client
            .raw()
            .leave_session(pb::LeaveSessionRequest {
                session_id: self.session_id.to_string(),
                agent_id: self.agent_id.to_string(),
            })
            .await?;
        Ok(())
    }
}

#[allow(dead_code)]
fn _assert_send_sync() {
    fn is<T: Send + Sync>() {}
    is::<Session>();
    is::<Agent>();
    is::<Error>();
}
