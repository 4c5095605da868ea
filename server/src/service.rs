//! The `uavsim.v1.Simulator` gRPC service: decodes and validates requests at
//! the edge, delegates to the [`Registry`] and [`Session`]s, and maps errors
//! to statuses (through `From<Error> for Status` only).

use std::pin::Pin;
use std::sync::Arc;

use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::Stream;
use tokio_util::sync::CancellationToken;
use tonic::{Request, Response, Status, Streaming};
use tracing::Instrument;
use uavsim::{SimConfig, ACTION_SIZE};
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_server::Simulator;

use crate::conn::ConnInfo;
use crate::convert;
use crate::error::{Error, Result};
use crate::metrics::Metrics;
use crate::registry::Registry;
use crate::session::{Reply, Session, TickKind};

/// Responses a StepStream keeps queued before it stops reading requests.
const STREAM_QUEUE: usize = 16;

/// The service's state, shared by every RPC.
#[derive(Clone, Debug)]
pub struct SimulatorService {
    registry: Arc<Registry>,
    limits: pb::Limits,
    shutting_down: CancellationToken,
    metrics: Option<Arc<Metrics>>,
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
        }
    }

    /// Records step durations and rejected stream requests into `metrics`.
    pub fn with_metrics(mut self, metrics: Option<Arc<Metrics>>) -> Self {
        self.metrics = metrics;
        self
    }

    async fn reset_inner(&self, req: pb::ResetRequest) -> Result<pb::ResetResponse> {
        let session = self.registry.get(&req.session_id)?;
        let mask = convert::decode_mask(&req.mask, session.num_worlds())?;
        let kind = TickKind::Reset {
            mask,
            seed: req.seed,
        };
        match session.submit(&req.agent_id, kind, Vec::new()).await? {
            Reply::Reset(r) => Ok(r),
            Reply::Step(_) => Err(Error::Internal("a reset got a step reply".into())),
        }
    }

    async fn step_inner(&self, req: pb::StepRequest) -> Result<pb::StepResponse> {
        let t0 = std::time::Instant::now();
        let r = self.step_once(req).await;
        if let Some(m) = &self.metrics {
            if r.is_ok() {
                m.step_seconds.observe(t0.elapsed().as_secs_f64());
            }
        }
        r
    }

    async fn step_once(&self, req: pb::StepRequest) -> Result<pb::StepResponse> {
        let session = self.registry.get(&req.session_id)?;
        if let Some(reply) = session.step_single(&req.agent_id, &req.actions) {
            return reply;
        }
        let actions =
            convert::decode_f64le("actions", &req.actions, session.num_worlds() * ACTION_SIZE)?;
        match session
            .submit(&req.agent_id, TickKind::Step, actions)
            .await?
        {
            Reply::Step(r) => Ok(r),
            Reply::Reset(_) => Err(Error::Internal("a step got a reset reply".into())),
        }
    }

    async fn stream_one(&self, req: pb::StreamRequest) -> pb::StreamResponse {
        use pb::stream_response::Kind as Out;
        let kind = match req.kind {
            Some(pb::stream_request::Kind::Step(s)) => {
                let span = tracing::debug_span!("stream_step", session_id = %s.session_id);
                self.step_inner(s).instrument(span).await.map(Out::Step)
            }
            Some(pb::stream_request::Kind::Reset(r)) => {
                let span = tracing::debug_span!("stream_reset", session_id = %r.session_id);
                self.reset_inner(r).instrument(span).await.map(Out::Reset)
            }
            None => Err(Error::invalid("kind", "a step or a reset is required")),
        };
        let kind = kind.unwrap_or_else(|e| {
            tracing::debug!(request_id = req.request_id, "stream request refused: {e}");
            if let Some(m) = &self.metrics {
                m.error(e.code());
            }
            Out::Error(pb::StreamError {
                code: e.code() as i32,
                message: e.message(),
            })
        });
        pb::StreamResponse {
            request_id: req.request_id,
            kind: Some(kind),
        }
    }
}

/// Watches the connection an agent joined on and treats the agent as having
/// left when it closes.
fn watch_connection(
    session: &Arc<Session>,
    agent_id: String,
    left: CancellationToken,
    conn: &ConnInfo,
) {
    let closed = conn.closed.clone();
    let weak = Arc::downgrade(session);
    tokio::spawn(async move {
        tokio::select! {
            _ = closed.cancelled() => {
                if let Some(s) = weak.upgrade() {
                    s.disconnected(&agent_id);
                }
            }
            _ = left.cancelled() => {}
        }
    });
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
            ]
            .iter()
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
        let req = request.into_inner();
        let span = tracing::info_span!("CreateSession", session_id = tracing::field::Empty);
        let _e = span.enter();
        let r = self.registry.create(&req).map(|s| {
            span.record("session_id", s.id());
            tracing::info!(
                num_worlds = s.num_worlds(),
                label = %s.label(),
                "session created"
            );
            pb::CreateSessionResponse {
                session_id: s.id().to_string(),
                spec: Some(s.spec().clone()),
            }
        });
        log_result(&r);
        Ok(Response::new(r?))
    }

    async fn get_session(
        &self,
        request: Request<pb::GetSessionRequest>,
    ) -> Result<Response<pb::SessionInfo>, Status> {
        let req = request.into_inner();
        let _e = tracing::debug_span!("GetSession", session_id = %req.session_id).entered();
        let r = self.registry.get(&req.session_id).map(|s| s.info());
        log_result(&r);
        Ok(Response::new(r?))
    }

    async fn list_sessions(
        &self,
        _request: Request<pb::ListSessionsRequest>,
    ) -> Result<Response<pb::ListSessionsResponse>, Status> {
        let _e = tracing::debug_span!("ListSessions").entered();
        let sessions = self.registry.list().iter().map(|s| s.info()).collect();
        Ok(Response::new(pb::ListSessionsResponse { sessions }))
    }

    async fn close_session(
        &self,
        request: Request<pb::CloseSessionRequest>,
    ) -> Result<Response<pb::CloseSessionResponse>, Status> {
        let req = request.into_inner();
        let _e = tracing::info_span!("CloseSession", session_id = %req.session_id).entered();
        let r = self
            .registry
            .close(&req.session_id, "was closed")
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
        let conn = request.extensions().get::<ConnInfo>().cloned().or_else(|| {
            request
                .extensions()
                .get::<tonic::transport::server::TlsConnectInfo<ConnInfo>>()
                .map(|t| t.get_ref().clone())
        });
        let req = request.into_inner();
        let _e = tracing::info_span!("JoinSession", session_id = %req.session_id).entered();
        let r = (|| {
            let session = self.registry.get(&req.session_id)?;
            let role = convert::role_from_pb("role", req.role)?;
            let (agent_id, left) = session.join(role)?;
            if let Some(conn) = &conn {
                watch_connection(&session, agent_id.clone(), left, conn);
            }
            tracing::info!(%role, %agent_id, conn = conn.as_ref().map(|c| c.id), "agent joined");
            Ok(pb::JoinSessionResponse {
                agent_id,
                spec: Some(session.spec().clone()),
            })
        })();
        log_result(&r);
        Ok(Response::new(r?))
    }

    async fn leave_session(
        &self,
        request: Request<pb::LeaveSessionRequest>,
    ) -> Result<Response<pb::LeaveSessionResponse>, Status> {
        let req = request.into_inner();
        let _e = tracing::info_span!("LeaveSession", session_id = %req.session_id).entered();
        let r = self
            .registry
            .get(&req.session_id)
            .and_then(|s| s.leave(&req.agent_id))
            .map(|()| pb::LeaveSessionResponse {});
        if r.is_ok() {
            tracing::info!(agent_id = %req.agent_id, "agent left");
        }
        log_result(&r);
        Ok(Response::new(r?))
    }

    async fn reset(
        &self,
        request: Request<pb::ResetRequest>,
    ) -> Result<Response<pb::ResetResponse>, Status> {
        let req = request.into_inner();
        let span = tracing::debug_span!("Reset", session_id = %req.session_id);
        let r = self.reset_inner(req).instrument(span.clone()).await;
        span.in_scope(|| log_result(&r));
        Ok(Response::new(r?))
    }

    async fn step(
        &self,
        request: Request<pb::StepRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        let req = request.into_inner();
        let span = tracing::debug_span!("Step", session_id = %req.session_id);
        let r = self.step_inner(req).instrument(span.clone()).await;
        span.in_scope(|| log_result(&r));
        Ok(Response::new(r?))
    }

    type StepStreamStream =
        Pin<Box<dyn Stream<Item = Result<pb::StreamResponse, Status>> + Send + 'static>>;

    async fn step_stream(
        &self,
        request: Request<Streaming<pb::StreamRequest>>,
    ) -> Result<Response<Self::StepStreamStream>, Status> {
        let mut inbound = request.into_inner();
        let (tx, rx) = mpsc::channel(STREAM_QUEUE);
        let svc = self.clone();
        let span = tracing::debug_span!("StepStream");
        tokio::spawn(
            async move {
                loop {
                    let next = tokio::select! {
                        biased;
                        _ = svc.shutting_down.cancelled() => {
                            let _ = tx.send(Err(Status::unavailable("the server is shutting down"))).await;
                            break;
                        }
                        m = inbound.message() => m,
                    };
                    match next {
                        Ok(Some(req)) => {
                            let resp = svc.stream_one(req).await;
                            if tx.send(Ok(resp)).await.is_err() {
                                break; // the client went away
                            }
                        }
                        Ok(None) => break, // the client finished sending
                        Err(status) => {
                            // A malformed frame or a reset stream cannot be answered in order.
                            tracing::debug!("stream ended by a transport error: {status}");
                            let _ = tx.send(Err(status)).await;
                            break;
                        }
                    }
                }
            }
            .instrument(span),
        );
        Ok(Response::new(Box::pin(ReceiverStream::new(rx))))
    }
}
