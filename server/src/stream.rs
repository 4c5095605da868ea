//! The StepStream scheduler: reads a stream's requests, runs them (those
//! of different agents at once), and sends the responses in request order.
//!
//! It knows nothing of sessions: the service hands it a function that
//! answers one request and one that words a refusal, and gets back the
//! response stream. Every request read gets exactly one response, also at
//! shutdown; a transport error or shutdown ends the stream with a status
//! after the responses owed.

use std::future::Future;
use std::pin::Pin;

use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tokio_stream::{Stream, StreamExt};
use tokio_util::sync::CancellationToken;
use tonic::{Status, Streaming};
use tracing::Instrument;
use uavsim_proto::v1 as pb;

use crate::admission::Reservation;
use crate::error::{Error, Reason};

/// Responses a StepStream keeps queued before it stops reading requests.
const STREAM_QUEUE: usize = 16;

/// Why streams end, and requests read but not begun are refused, at shutdown.
const SHUTTING_DOWN: &str = "the server is shutting down";

/// A stream reply and the reservation of its bytes on the connection.
pub type StreamOut = (pb::StreamResponse, Option<Reservation>);

/// The responses of one StepStream, as tonic sends them.
pub type ResponseStream =
    Pin<Box<dyn Stream<Item = Result<pb::StreamResponse, Status>> + Send + 'static>>;

/// Serves one StepStream: `answer` runs a request, `refuse` words the
/// in-band error reply to a request refused without running (at shutdown);
/// `shutting_down` stops the reading.
pub fn serve<A, F, R>(
    mut inbound: Streaming<pb::StreamRequest>,
    shutting_down: CancellationToken,
    answer: A,
    refuse: R,
) -> ResponseStream
where
    A: Fn(pb::StreamRequest) -> F + Send + 'static,
    F: Future<Output = StreamOut> + Send + 'static,
    R: Fn(u64, Error) -> pb::StreamResponse + Send + 'static,
{
    let (tx, rx) = mpsc::channel::<Result<StreamOut, Status>>(STREAM_QUEUE);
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
                        pipeline.push(session, agent, Box::pin(answer(req)));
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
                    _ = shutting_down.cancelled(), if input_end.is_none() => {
                        // Requests already started are answered; one read but not
                        // begun is refused, so that every request read gets its reply.
                        if let Some(req) = held.take() {
                            let refused = refuse(req.request_id, Error::refused(Reason::ShuttingDown, SHUTTING_DOWN));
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
    Box::pin(out)
}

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
    Pending(Pin<Box<dyn Future<Output = StreamOut> + Send>>),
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
        answer: Pin<Box<dyn Future<Output = StreamOut> + Send>>,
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
