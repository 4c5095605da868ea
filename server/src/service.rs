//! The `uavsim.v1.Simulator` gRPC service: each handler turns its request
//! into domain arguments at the edge ([`crate::edge`]), delegates to the
//! [`Registry`] and [`Session`]s, and maps what they return onto the
//! protocol's messages (tick replies come ready from [`crate::reply`];
//! session descriptions are mapped here). Errors become statuses through
//! `From<Error> for Status` only; StepStream is scheduled by [`crate::stream`].

use std::sync::Arc;

use tokio_util::sync::CancellationToken;
use tonic::{Request, Response, Status, Streaming};
use tracing::Instrument;
use uavsim::SimConfig;
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_server::Simulator;

use crate::admission::{budgeted, conn_of, reserve_on, with_reservation, Reservation};
use crate::auth::{tenant_of, Tenant};
use crate::conn::{watch_connection, ConnInfo};
use crate::convert::{session_info, session_spec};
use crate::edge::{self, reply_bytes_per_world, Actions};
use crate::error::{Error, Result};
use crate::ids::new_token;
use crate::metrics::Metrics;
use crate::registry::Registry;
use crate::reply::encode_f64le;
use crate::session::{Session, TickKind};
use crate::shared::{RegionQuota, DEFAULT_REGIONS_PER_TENANT};
use crate::stream::{self, ResponseStream, StreamOut};

/// Bytes a reply takes beyond its per-world arrays, at most.
const REPLY_OVERHEAD: usize = 256;

/// Reply bytes a Step or Reset of `session` takes at most, reserved on the
/// connection before the tick (so a refusal advances nothing).
fn tick_reply_bytes(session: &Session) -> usize {
    session.num_worlds() * reply_bytes_per_world(session.observation_size()) + REPLY_OVERHEAD
}

/// The service's state, shared by every RPC.
#[derive(Clone, Debug)]
pub struct SimulatorService {
    registry: Arc<Registry>,
    limits: pb::Limits,
    shutting_down: CancellationToken,
    metrics: Option<Arc<Metrics>>,
    doorbell: Option<Arc<str>>,
    regions: Arc<RegionQuota>,
}

impl SimulatorService {
    /// A service over `registry`; `shutting_down` ends open streams.
    pub fn new(
        registry: Arc<Registry>,
        limits: pb::Limits,
        shutting_down: CancellationToken,
    ) -> Self {
        Self {
            registry,
            limits,
            shutting_down,
            metrics: None,
            doorbell: None,
            regions: RegionQuota::new(DEFAULT_REGIONS_PER_TENANT),
        }
    }

    /// Lets each tenant hold at most `cap` shared step-results regions.
    pub fn with_regions_per_tenant(mut self, cap: usize) -> Self {
        self.regions = RegionQuota::new(cap);
        self
    }

    /// Names the step doorbell's address ([`crate::doorbell`]) in
    /// ShareStepResults replies.
    pub fn with_doorbell(mut self, address: Option<String>) -> Self {
        self.doorbell = address.map(Into::into);
        self
    }

    /// Records step durations and rejected stream requests into `metrics`.
    pub fn with_metrics(mut self, metrics: Option<Arc<Metrics>>) -> Self {
        self.metrics = metrics;
        self
    }

    async fn reset_inner(
        &self,
        req: pb::ResetRequest,
        conn: Option<&ConnInfo>,
        tenant: &Tenant,
    ) -> Result<(pb::ResetResponse, Option<Reservation>)> {
        let session = self
            .registry
            .get_agent(&req.session_id, &req.agent_id, tenant)?;
        let reservation = reserve_on(conn, tick_reply_bytes(&session))?;
        let mask = edge::reset_mask(&req.mask, session.num_worlds())?;
        let kind = TickKind::Reset {
            mask,
            seed: req.seed,
        };
        let reply = session.submit(&req.agent_id, kind, Vec::new()).await?;
        Ok((reply.into_reset()?, reservation))
    }

    /// The doorbell's step, timed. No tenant is asked: the doorbell's
    /// hello matched the agent's region token, which only a
    /// ShareStepResults of the agent's own tenant hands out.
    pub(crate) async fn step_inner(
        &self,
        req: pb::StepRequest,
        conn: Option<&ConnInfo>,
    ) -> Result<(pb::StepResponse, Option<Reservation>)> {
        self.step_timed(req, conn, None).await
    }

    /// A Step as the RPC runs it for `tenant` (`None`: the doorbell's), timed.
    async fn step_timed(
        &self,
        req: pb::StepRequest,
        conn: Option<&ConnInfo>,
        tenant: Option<&Tenant>,
    ) -> Result<(pb::StepResponse, Option<Reservation>)> {
        let t0 = std::time::Instant::now();
        let r = self.step_once(req, conn, tenant).await;
        if let Some(m) = &self.metrics {
            if r.is_ok() {
                m.step_seconds.observe(t0.elapsed().as_secs_f64());
            }
        }
        r
    }

    async fn step_once(
        &self,
        req: pb::StepRequest,
        conn: Option<&ConnInfo>,
        tenant: Option<&Tenant>,
    ) -> Result<(pb::StepResponse, Option<Reservation>)> {
        let session = match tenant {
            Some(t) => self.registry.get_agent(&req.session_id, &req.agent_id, t)?,
            None => self.registry.get(&req.session_id)?,
        };
        if req.shared_results {
            // Refused before anything steps: the tick must not be lost.
            session.shared().check(&req.agent_id)?;
        }
        let reservation = reserve_on(conn, tick_reply_bytes(&session))?;
        let actions = Actions::checked(&req.actions, session.num_worlds(), session.action_size())?;
        let reply = match session.step_single(&req.agent_id, actions) {
            Some(reply) => reply?,
            None => {
                session
                    .submit(&req.agent_id, TickKind::Step, actions.to_vec())
                    .await?
            }
        };
        let mut reply = reply.into_step()?;
        if req.shared_results {
            session.shared().deliver(&req.agent_id, &mut reply)?;
        }
        Ok((reply, reservation))
    }

    /// Answers one stream request; the reply's bytes stay reserved on the
    /// connection until the stream hands it to the encoder.
    async fn stream_one(
        &self,
        req: pb::StreamRequest,
        conn: Option<ConnInfo>,
        tenant: &Tenant,
    ) -> StreamOut {
        use pb::stream_response::Kind as Out;
        let conn = conn.as_ref();
        let kind = match req.kind {
            Some(pb::stream_request::Kind::Step(s)) => {
                let span = tracing::debug_span!("stream_step", session_id = %s.session_id);
                let r = self
                    .step_timed(s, conn, Some(tenant))
                    .instrument(span)
                    .await;
                r.map(|(r, res)| (Out::Step(r), res))
            }
            Some(pb::stream_request::Kind::Reset(r)) => {
                let span = tracing::debug_span!("stream_reset", session_id = %r.session_id);
                let r = self.reset_inner(r, conn, tenant).instrument(span).await;
                r.map(|(r, res)| (Out::Reset(r), res))
            }
            None => Err(Error::invalid("kind", "a step or a reset is required")),
        };
        match kind {
            Ok((kind, reservation)) => {
                if let Some(r) = &reservation {
                    r.mark_ready();
                }
                (
                    pb::StreamResponse {
                        request_id: req.request_id,
                        kind: Some(kind),
                    },
                    reservation,
                )
            }
            Err(e) => (self.refusal(req.request_id, e), None),
        }
    }

    /// The in-band error reply to stream request `request_id`.
    fn refusal(&self, request_id: u64, e: Error) -> pb::StreamResponse {
        tracing::debug!(request_id, "stream request refused: {e}");
        if let Some(m) = &self.metrics {
            m.error(e.code());
        }
        pb::StreamResponse {
            request_id,
            kind: Some(pb::stream_response::Kind::Error(pb::StreamError {
                code: e.code() as i32,
                message: e.message(),
                reason: e.reason().as_str().to_string(),
            })),
        }
    }
}

fn log_result<T>(r: &Result<T>) {
    if let Err(e) = r {
        tracing::debug!(code = ?e.code(), "refused: {e}");
    }
}

#[tonic::async_trait]
impl Simulator for SimulatorService {
    async fn get_server_info(
        &self,
        _request: Request<pb::GetServerInfoRequest>,
    ) -> Result<Response<pb::ServerInfo>, Status> {
        let _e = tracing::debug_span!("GetServerInfo").entered();
        Ok(Response::new(pb::ServerInfo {
            protocol_version: uavsim_proto::PROTOCOL_VERSION.to_string(),
            server_version: env!("CARGO_PKG_VERSION").to_string(),
            capabilities: [
                "step_stream",
                "shared_sessions",
                "autoreset_next_step",
                "autoreset_same_step",
                "autoreset_disabled",
                "observation_scaling",
                "settings_overrides",
                "reset_mask",
                "world_states",
            ]
            .iter()
            .chain(self.doorbell.as_ref().map(|_| &"step_doorbell"))
            .map(|s| s.to_string())
            .collect(),
            limits: Some(self.limits),
            scenarios: vec![
                pb::Scenario::FlyToPoint as i32,
                pb::Scenario::Evade as i32,
                pb::Scenario::Intercept as i32,
            ],
            default_config_json: SimConfig::default().to_json(),
        }))
    }

    async fn create_session(
        &self,
        request: Request<pb::CreateSessionRequest>,
    ) -> Result<Response<pb::CreateSessionResponse>, Status> {
        let tenant = tenant_of(&request);
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let span = tracing::info_span!("CreateSession", session_id = tracing::field::Empty);
        let _e = span.enter();
        let r = self
            .registry
            .check_serving()
            .and_then(|()| edge::create_session(&req, self.registry.create_limits()))
            .and_then(|new| self.registry.create(new, &tenant))
            .and_then(|s| {
                span.record("session_id", s.id());
                tracing::info!(
                    num_worlds = s.num_worlds(),
                    label = %s.label(),
                    tenant = %s.ownership().tenant,
                    "session created"
                );
                let reply = pb::CreateSessionResponse {
                    session_id: s.id().to_string(),
                    spec: Some(session_spec(s.spec())),
                    owner_token: s.ownership().owner_token().to_string(),
                    join_secret: s.ownership().join_secret().to_string(),
                };
                budgeted(conn.as_ref(), reply).inspect_err(|_| {
                    // Nobody will learn its credentials: it must not linger.
                    let _ = self
                        .registry
                        .close(s.id(), "was closed: its reply could not be sent");
                })
            });
        log_result(&r);
        Ok(r?)
    }

    async fn get_session(
        &self,
        request: Request<pb::GetSessionRequest>,
    ) -> Result<Response<pb::SessionInfo>, Status> {
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let _e = tracing::debug_span!("GetSession", session_id = %req.session_id).entered();
        let r = self
            .registry
            .get(&req.session_id)
            .and_then(|s| budgeted(conn.as_ref(), session_info(&s.info())));
        log_result(&r);
        Ok(r?)
    }

    async fn list_sessions(
        &self,
        request: Request<pb::ListSessionsRequest>,
    ) -> Result<Response<pb::ListSessionsResponse>, Status> {
        let tenant = tenant_of(&request);
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let _e = tracing::debug_span!("ListSessions").entered();
        let r = edge::page_size(req.page_size).and_then(|size| {
            let (page, next_page_token) = self.registry.list_page(&tenant, size, &req.page_token);
            let reply = pb::ListSessionsResponse {
                sessions: page.iter().map(|s| session_info(&s.info())).collect(),
                next_page_token,
            };
            budgeted(conn.as_ref(), reply)
        });
        log_result(&r);
        Ok(r?)
    }

    async fn close_session(
        &self,
        request: Request<pb::CloseSessionRequest>,
    ) -> Result<Response<pb::CloseSessionResponse>, Status> {
        let tenant = tenant_of(&request);
        let req = request.into_inner();
        let _e = tracing::info_span!("CloseSession", session_id = %req.session_id).entered();
        let r = self
            .registry
            .close_owned(&req.session_id, &req.owner_token, &tenant, "was closed")
            .map(|()| pb::CloseSessionResponse {});
        if r.is_ok() {
            tracing::info!("session closed");
        }
        log_result(&r);
        Ok(Response::new(r?))
    }

    async fn join_session(
        &self,
        request: Request<pb::JoinSessionRequest>,
    ) -> Result<Response<pb::JoinSessionResponse>, Status> {
        let tenant = tenant_of(&request);
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let _e = tracing::info_span!("JoinSession", session_id = %req.session_id).entered();
        let r = (|| {
            let session = self
                .registry
                .get_joinable(&req.session_id, &tenant, &req.credential)?;
            let role = edge::role("role", req.role)?;
            let reply = pb::JoinSessionResponse {
                agent_id: String::new(),
                spec: Some(session_spec(session.spec())),
            };
            // Reserved before joining, so that a refusal takes no role.
            let reservation = reserve_on(conn.as_ref(), prost::Message::encoded_len(&reply) + 64)?;
            let (agent_id, left) = session.join_as(role, &req.credential, &tenant.name)?;
            if let Some(conn) = &conn {
                watch_connection(&session, agent_id.clone(), left, conn);
            }
            // The agent id is a handle on the agent: never above DEBUG.
            tracing::info!(%role, conn = conn.as_ref().map(|c| c.id), "agent joined");
            tracing::debug!(%agent_id, "agent joined");
            Ok(with_reservation(
                pb::JoinSessionResponse { agent_id, ..reply },
                reservation,
            ))
        })();
        log_result(&r);
        Ok(r?)
    }

    async fn leave_session(
        &self,
        request: Request<pb::LeaveSessionRequest>,
    ) -> Result<Response<pb::LeaveSessionResponse>, Status> {
        let tenant = tenant_of(&request);
        let req = request.into_inner();
        let _e = tracing::info_span!("LeaveSession", session_id = %req.session_id).entered();
        let r = self
            .registry
            .get_agent(&req.session_id, &req.agent_id, &tenant)
            .and_then(|s| s.leave(&req.agent_id))
            .map(|()| pb::LeaveSessionResponse {});
        if r.is_ok() {
            tracing::info!("agent left");
            tracing::debug!(agent_id = %req.agent_id, "agent left");
        }
        log_result(&r);
        Ok(Response::new(r?))
    }

    async fn reset(
        &self,
        request: Request<pb::ResetRequest>,
    ) -> Result<Response<pb::ResetResponse>, Status> {
        let tenant = tenant_of(&request);
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let span = tracing::debug_span!("Reset", session_id = %req.session_id);
        let r = self
            .reset_inner(req, conn.as_ref(), &tenant)
            .instrument(span.clone())
            .await;
        span.in_scope(|| log_result(&r));
        let (reply, reservation) = r?;
        Ok(with_reservation(reply, reservation))
    }

    async fn step(
        &self,
        request: Request<pb::StepRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        let tenant = tenant_of(&request);
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let span = tracing::debug_span!("Step", session_id = %req.session_id);
        let r = self
            .step_timed(req, conn.as_ref(), Some(&tenant))
            .instrument(span.clone())
            .await;
        span.in_scope(|| log_result(&r));
        let (reply, reservation) = r?;
        Ok(with_reservation(reply, reservation))
    }

    async fn share_step_results(
        &self,
        request: Request<pb::ShareStepResultsRequest>,
    ) -> Result<Response<pb::ShareStepResultsResponse>, Status> {
        let tenant = tenant_of(&request);
        let req = request.into_inner();
        let _e = tracing::debug_span!("ShareStepResults", session_id = %req.session_id).entered();
        let r = (|| {
            let s = self
                .registry
                .get_agent(&req.session_id, &req.agent_id, &tenant)?;
            let lease = || self.regions.take(&tenant.name);
            let mut reply = s.share_results(&req.agent_id, new_token(), lease)?;
            reply.doorbell = self.doorbell.as_deref().unwrap_or_default().to_string();
            Ok(reply)
        })();
        log_result(&r);
        Ok(Response::new(r?))
    }

    async fn get_world_states(
        &self,
        request: Request<pb::GetWorldStatesRequest>,
    ) -> Result<Response<pb::WorldStates>, Status> {
        let tenant = tenant_of(&request);
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let _e = tracing::debug_span!("GetWorldStates", session_id = %req.session_id).entered();
        let r = self
            .registry
            .get_agent(&req.session_id, &req.agent_id, &tenant)
            .and_then(|s| s.world_states(&req.agent_id))
            .and_then(|(tick, states)| {
                let reply = pb::WorldStates {
                    tick,
                    names: uavsim::WORLD_STATE_NAMES.map(String::from).to_vec(),
                    states: encode_f64le(&states),
                };
                budgeted(conn.as_ref(), reply)
            });
        log_result(&r);
        Ok(r?)
    }

    type StepStreamStream = ResponseStream;

    async fn step_stream(
        &self,
        request: Request<Streaming<pb::StreamRequest>>,
    ) -> Result<Response<Self::StepStreamStream>, Status> {
        let tenant = tenant_of(&request);
        let conn = conn_of(request.extensions()).cloned();
        let (answering, refusing) = (self.clone(), self.clone());
        let responses = stream::serve(
            request.into_inner(),
            self.shutting_down.clone(),
            move |req| {
                let (svc, conn, tenant) = (answering.clone(), conn.clone(), Arc::clone(&tenant));
                async move { svc.stream_one(req, conn, &tenant).await }
            },
            move |request_id, e| refusing.refusal(request_id, e),
        );
        Ok(Response::new(responses))
    }
}
