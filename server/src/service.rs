//! The `uavsim.v1.Simulator` gRPC service: decodes and validates requests at
//! the edge, delegates to the [`Registry`] and [`Session`]s, and maps errors
//! to statuses (through `From<Error> for Status` only).

use std::pin::Pin;
use std::sync::Arc;

use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::{Stream, StreamExt};
use tokio_util::sync::CancellationToken;
use tonic::{Request, Response, Status, Streaming};
use tracing::Instrument;
use uavsim::{SimConfig, ACTION_SIZE};
use uavsim_proto::v1 as pb;
use uavsim_proto::v1::simulator_server::Simulator;

use crate::admission::{conn_of, reserve, Reservation};
use crate::auth::Tenant;
use crate::conn::ConnInfo;
use crate::convert;
use crate::error::{Error, Reason, Result};
use crate::metrics::Metrics;
use crate::registry::{Registry, REPLY_BYTES_PER_WORLD};
use crate::session::{Reply, Session, TickKind};

/// Responses a StepStream keeps queued before it stops reading requests.
const STREAM_QUEUE: usize = 16;
/// Bytes a reply takes beyond its per-world arrays, at most.
const REPLY_OVERHEAD: usize = 256;

/// Reply bytes a Step or Reset of `session` takes at most, reserved on the
/// connection before the tick (so a refusal advances nothing).
fn tick_reply_bytes(session: &Session) -> usize {
    session.num_worlds() * REPLY_BYTES_PER_WORLD + REPLY_OVERHEAD
}

/// Reserves `bytes` on the request's connection (nothing without one, as
/// when the fuzzing harness calls the service directly).
fn reserve_on(conn: Option<&ConnInfo>, bytes: usize) -> Result<Option<Arc<Reservation>>> {
    conn.map(|c| reserve(c, bytes)).transpose()
}

/// `reply` as a response whose bytes are counted on the connection, or
/// RESOURCE_EXHAUSTED when its budget is spent.
fn budgeted<T: prost::Message>(conn: Option<&ConnInfo>, reply: T) -> Result<Response<T>> {
    let reservation = reserve_on(conn, reply.encoded_len())?;
    Ok(with_reservation(reply, reservation))
}

fn with_reservation<T>(reply: T, reservation: Option<Arc<Reservation>>) -> Response<T> {
    let mut resp = Response::new(reply);
    if let Some(r) = reservation {
        resp.extensions_mut().insert(r);
    }
    resp
}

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

    async fn reset_inner(
        &self,
        req: pb::ResetRequest,
        conn: Option<&ConnInfo>,
    ) -> Result<(pb::ResetResponse, Option<Arc<Reservation>>)> {
        let session = self.registry.get(&req.session_id)?;
        let reservation = reserve_on(conn, tick_reply_bytes(&session))?;
        let mask = convert::decode_mask(&req.mask, session.num_worlds())?;
        let kind = TickKind::Reset {
            mask,
            seed: req.seed,
        };
        match session.submit(&req.agent_id, kind, Vec::new()).await? {
            Reply::Reset(r) => Ok((r, reservation)),
            Reply::Step(_) => Err(Error::refused(Reason::Internal, "a reset got a step reply")),
        }
    }

    async fn step_inner(
        &self,
        req: pb::StepRequest,
        conn: Option<&ConnInfo>,
    ) -> Result<(pb::StepResponse, Option<Arc<Reservation>>)> {
        let t0 = std::time::Instant::now();
        let r = self.step_once(req, conn).await;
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
    ) -> Result<(pb::StepResponse, Option<Arc<Reservation>>)> {
        let session = self.registry.get(&req.session_id)?;
        let reservation = reserve_on(conn, tick_reply_bytes(&session))?;
        if let Some(reply) = session.step_single(&req.agent_id, &req.actions) {
            return reply.map(|r| (r, reservation));
        }
        let actions =
            convert::decode_f64le("actions", &req.actions, session.num_worlds() * ACTION_SIZE)?;
        match session
            .submit(&req.agent_id, TickKind::Step, actions)
            .await?
        {
            Reply::Step(r) => Ok((r, reservation)),
            Reply::Reset(_) => Err(Error::refused(Reason::Internal, "a step got a reset reply")),
        }
    }

    /// Answers one stream request; the reply's bytes stay reserved on the
    /// connection until the stream hands it to the encoder.
    async fn stream_one(&self, req: pb::StreamRequest, conn: Option<ConnInfo>) -> StreamOut {
        use pb::stream_response::Kind as Out;
        let conn = conn.as_ref();
        let kind = match req.kind {
            Some(pb::stream_request::Kind::Step(s)) => {
                let span = tracing::debug_span!("stream_step", session_id = %s.session_id);
                let r = self.step_inner(s, conn).instrument(span).await;
                r.map(|(r, res)| (Out::Step(r), res))
            }
            Some(pb::stream_request::Kind::Reset(r)) => {
                let span = tracing::debug_span!("stream_reset", session_id = %r.session_id);
                let r = self.reset_inner(r, conn).instrument(span).await;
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

/// A stream reply and the reservation of its bytes.
type StreamOut = (pb::StreamResponse, Option<Arc<Reservation>>);

/// Why streams end, and requests read but not begun are refused, at shutdown.
const SHUTTING_DOWN: &str = "the server is shutting down";

/// Requests in flight on one StepStream, oldest first.
///
/// Responses go out in request order, but the requests of different agents
/// (the evader's and the interceptor's of one session, say) run at the same
/// time: served one by one, a stream carrying both roles of a two-agent
/// session would wait at the step barrier for the partner request queued
/// behind it until the barrier deadline. Requests of the same agent, and any
/// without one, still run one after the other, so a pipelined agent's steps
/// apply in the order sent.
#[derive(Default)]
struct Pipeline {
    slots: std::collections::VecDeque<Slot>,
}

/// One request of a [`Pipeline`]: its session and agent, and the future that
/// answers it until it has.
struct Slot {
    session_id: String,
    agent_id: String,
    answer: Answer,
}

// At most STREAM_MAX_IN_FLIGHT of these live at once: boxing the response
// would cost an allocation per request to save a few hundred bytes.
#[allow(clippy::large_enum_variant)]
enum Answer {
    Pending(Pin<Box<dyn std::future::Future<Output = StreamOut> + Send>>),
    Ready(StreamOut),
}

/// Requests a stream holds at once, running or answered and waiting their
/// turn to be sent: as many as the reply queue, so a stream may lead with the
/// evader's requests of up to this many two-agent sessions before their
/// interceptors' (more wait at the barrier until the deadline).
const STREAM_MAX_IN_FLIGHT: usize = STREAM_QUEUE;

fn request_agent(req: &pb::StreamRequest) -> (&str, &str) {
    match &req.kind {
        Some(pb::stream_request::Kind::Step(s)) => (&s.session_id, &s.agent_id),
        Some(pb::stream_request::Kind::Reset(r)) => (&r.session_id, &r.agent_id),
        None => ("", ""),
    }
}

impl Pipeline {
    fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Whether `req` may start now: there is room, and no request still
    /// running is of the same agent of the same session (or lacks an agent).
    /// One that has finished and waits for its turn to be sent does not count:
    /// its effect is already in the session.
    fn admits(&self, req: &pb::StreamRequest) -> bool {
        let (session, agent) = request_agent(req);
        self.slots.len() < STREAM_MAX_IN_FLIGHT
            && self.slots.iter().all(|s| {
                matches!(s.answer, Answer::Ready(_))
                    || s.session_id != session
                    || (!agent.is_empty() && !s.agent_id.is_empty() && s.agent_id != agent)
            })
    }

    /// Queues an answer that needs no work (a request refused as it arrives).
    fn push_ready(&mut self, resp: pb::StreamResponse) {
        self.slots.push_back(Slot {
            session_id: String::new(),
            agent_id: String::new(),
            answer: Answer::Ready((resp, None)),
        });
    }

    fn push(
        &mut self,
        session_id: String,
        agent_id: String,
        answer: Pin<Box<dyn std::future::Future<Output = StreamOut> + Send>>,
    ) {
        self.slots.push_back(Slot {
            session_id,
            agent_id,
            answer: Answer::Pending(answer),
        });
    }

    /// Drives every request in flight. Ready with the oldest one's response
    /// once it has one (a younger one that finishes first keeps its response
    /// until its turn), or with `None` when only a younger one finished: a
    /// request held back by it may start now.
    fn poll_oldest(
        &mut self,
        cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Option<StreamOut>> {
        let mut finished = false;
        for slot in &mut self.slots {
            if let Answer::Pending(fut) = &mut slot.answer {
                if let std::task::Poll::Ready(resp) = fut.as_mut().poll(cx) {
                    slot.answer = Answer::Ready(resp);
                    finished = true;
                }
            }
        }
        if matches!(
            self.slots.front(),
            Some(Slot {
                answer: Answer::Ready(_),
                ..
            })
        ) {
            if let Some(Slot {
                answer: Answer::Ready(resp),
                ..
            }) = self.slots.pop_front()
            {
                return std::task::Poll::Ready(Some(resp));
            }
        }
        if finished {
            std::task::Poll::Ready(None)
        } else {
            std::task::Poll::Pending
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

/// The caller's tenant, as the auth interceptor found it (the unnamed one
/// when the service is called without it, as the fuzzing harness does).
fn tenant_of<T>(request: &Request<T>) -> Arc<Tenant> {
    request
        .extensions()
        .get::<Arc<Tenant>>()
        .cloned()
        .unwrap_or_default()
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
        let tenant = tenant_of(&request);
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let span = tracing::info_span!("CreateSession", session_id = tracing::field::Empty);
        let _e = span.enter();
        let r = self.registry.create(&req, &tenant).and_then(|s| {
            span.record("session_id", s.id());
            tracing::info!(
                num_worlds = s.num_worlds(),
                label = %s.label(),
                tenant = %s.ownership().tenant,
                "session created"
            );
            let reply = pb::CreateSessionResponse {
                session_id: s.id().to_string(),
                spec: Some(s.spec().clone()),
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
            .and_then(|s| budgeted(conn.as_ref(), s.info()));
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
        let r = self
            .registry
            .list_page(&tenant, req.page_size as usize, &req.page_token)
            .and_then(|(page, next_page_token)| {
                let reply = pb::ListSessionsResponse {
                    sessions: page.iter().map(|s| s.info()).collect(),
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
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let _e = tracing::info_span!("JoinSession", session_id = %req.session_id).entered();
        let r = (|| {
            let session = self.registry.get(&req.session_id)?;
            let role = convert::role_from_pb("role", req.role)?;
            let reply = pb::JoinSessionResponse {
                agent_id: String::new(),
                spec: Some(session.spec().clone()),
            };
            // Reserved before joining, so that a refusal takes no role.
            let reservation = reserve_on(conn.as_ref(), prost::Message::encoded_len(&reply) + 64)?;
            let (agent_id, left) = session.join(role, &req.credential)?;
            if let Some(conn) = &conn {
                watch_connection(&session, agent_id.clone(), left, conn);
            }
            tracing::info!(%role, %agent_id, conn = conn.as_ref().map(|c| c.id), "agent joined");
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
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let span = tracing::debug_span!("Reset", session_id = %req.session_id);
        let r = self
            .reset_inner(req, conn.as_ref())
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
        let conn = conn_of(request.extensions()).cloned();
        let req = request.into_inner();
        let span = tracing::debug_span!("Step", session_id = %req.session_id);
        let r = self
            .step_inner(req, conn.as_ref())
            .instrument(span.clone())
            .await;
        span.in_scope(|| log_result(&r));
        let (reply, reservation) = r?;
        Ok(with_reservation(reply, reservation))
    }

    type StepStreamStream =
        Pin<Box<dyn Stream<Item = Result<pb::StreamResponse, Status>> + Send + 'static>>;

    async fn step_stream(
        &self,
        request: Request<Streaming<pb::StreamRequest>>,
    ) -> Result<Response<Self::StepStreamStream>, Status> {
        let conn = conn_of(request.extensions()).cloned();
        let mut inbound = request.into_inner();
        let (tx, rx) = mpsc::channel::<Result<StreamOut, Status>>(STREAM_QUEUE);
        let svc = self.clone();
        let span = tracing::debug_span!("StepStream");
        let guard_tx = tx.clone();
        let task = tokio::spawn(
            async move {
                let mut pipeline = Pipeline::default();
                // Read, not started yet: it waits for a conflicting request.
                let mut held: Option<pb::StreamRequest> = None;
                // Set once no more requests will be read: None when the client
                // finished sending, else the status that ends the stream after
                // the responses owed.
                let mut input_end: Option<Option<Status>> = None;
                loop {
                    if let Some(req) = held.take() {
                        if pipeline.admits(&req) {
                            let (session, agent) = request_agent(&req);
                            let (session, agent) = (session.to_owned(), agent.to_owned());
                            let svc = svc.clone();
                            let conn = conn.clone();
                            pipeline.push(
                                session,
                                agent,
                                Box::pin(async move { svc.stream_one(req, conn).await }),
                            );
                        } else {
                            held = Some(req);
                        }
                    }
                    if held.is_none() && pipeline.is_empty() {
                        if let Some(end) = input_end.take() {
                            if let Some(status) = end {
                                let _ = tx.send(Err(status)).await;
                            }
                            break;
                        }
                    }
                    tokio::select! {
                        biased;
                        _ = svc.shutting_down.cancelled(), if input_end.is_none() => {
                            // Requests already started are answered; one read but not
                            // begun is refused, so that every request read gets its reply.
                            if let Some(req) = held.take() {
                                let refused = svc.refusal(req.request_id, Error::refused(Reason::ShuttingDown, SHUTTING_DOWN));
                                pipeline.push_ready(refused);
                            }
                            input_end = Some(Some(Error::refused(Reason::ShuttingDown, SHUTTING_DOWN).into()));
                        }
                        resp = std::future::poll_fn(|cx| pipeline.poll_oldest(cx)), if !pipeline.is_empty() => {
                            // (None: a younger request finished; the loop retries the held one)
                            if let Some(resp) = resp {
                                if tx.send(Ok(resp)).await.is_err() {
                                    break; // the client went away
                                }
                            }
                        }
                        m = inbound.message(), if held.is_none() && input_end.is_none() => match m {
                            Ok(Some(req)) => held = Some(req),
                            Ok(None) => input_end = Some(None), // the client finished sending
                            Err(status) => {
                                // A malformed frame or a reset stream cannot be answered in order.
                                tracing::debug!("stream ended by a transport error: {status}");
                                input_end = Some(Some(status));
                            }
                        },
                    }
                }
            }
            .instrument(span),
        );
        // A panic in the stream's task ends the stream with INTERNAL, not
        // with the clean end a dropped sender would look like.
        tokio::spawn(async move {
            if task.await.is_err_and(|e| e.is_panic()) {
                tracing::error!("a StepStream task panicked; ending the stream with INTERNAL");
                let bug = Error::refused(
                    Reason::Internal,
                    "the server failed on this stream (a bug); it goes on serving",
                );
                let _ = guard_tx.send(Err(bug.into())).await;
            }
        });
        // The reservation is released as the encoder takes the reply (its
        // bytes are then counted by the admission layer's body).
        let out = ReceiverStream::new(rx).map(|r| r.map(|(reply, _reservation)| reply));
        Ok(Response::new(Box::pin(out)))
    }
}
