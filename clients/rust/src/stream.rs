//! Pipelined stepping over `StepStream`.

use std::collections::VecDeque;

use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Code, Status, Streaming};

use uavsim_proto::v1 as pb;
use uavsim_proto::v1::stream_request::Kind as ReqKind;
use uavsim_proto::v1::stream_response::Kind as RespKind;

use crate::error::{Error, Result};
use crate::output::{ResetOutput, StepOutput};
use crate::session::Agent;

/// The body of a successful stream reply.
#[derive(Clone, Debug, PartialEq)]
pub enum ReplyBody {
    /// The answer to a step request.
    Step(StepOutput),
    /// The answer to a reset request.
    Reset(ResetOutput),
}

/// One reply of the stream, for the request with id `request_id`.
#[derive(Debug)]
pub struct Reply {
    /// The id [`AgentStream::send_step`] or [`AgentStream::send_reset`]
    /// returned for the request.
    pub request_id: u64,
    /// The decoded answer, or the error the request got (an
    /// [`Error::Status`] with the server's code; the stream stays open).
    pub result: Result<ReplyBody>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sent {
    Step,
    Reset,
}

enum Rx {
    Opening(
        JoinHandle<std::result::Result<tonic::Response<Streaming<pb::StreamResponse>>, Status>>,
    ),
    Open(Streaming<pb::StreamResponse>),
    Closed,
}

/// A pipelined handle on one agent's `StepStream`.
///
/// Send any number of requests ([`send_step`](Self::send_step),
/// [`send_reset`](Self::send_reset)) without waiting, then receive the
/// replies in the same order with [`recv`](Self::recv). Keeping a few
/// requests in flight hides the network round trip; note that a step's
/// actions are fixed when it is sent, so a policy that needs the previous
/// observation pipelines across independent batches or keeps one in flight.
///
/// ```no_run
/// # async fn demo(agent: uavsim_client::Agent) -> uavsim_client::Result<()> {
/// let n = agent.num_worlds();
/// let mut stream = agent.stream().await?;
/// stream.send_reset(None, None).await?;
/// for _ in 0..4 {
///     stream.send_step(&vec![0.6; n * 2]).await?;
/// }
/// let _reset = stream.recv_reset().await?;
/// for _ in 0..4 {
///     let out = stream.recv_step().await?;
///     println!("tick {}", out.tick);
/// }
/// stream.finish().await?;
/// # Ok(()) }
/// ```
pub struct AgentStream {
    agent: Agent,
    tx: Option<mpsc::Sender<pb::StreamRequest>>,
    rx: Rx,
    next_id: u64,
    pending: VecDeque<(u64, Sent)>,
}

impl std::fmt::Debug for AgentStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AgentStream")
            .field("agent_id", &self.agent.agent_id())
            .field("next_id", &self.next_id)
            .field("in_flight", &self.pending.len())
            .finish()
    }
}

impl AgentStream {
    pub(crate) async fn open(agent: Agent) -> Result<Self> {
        let (tx, rx) = mpsc::channel(agent.client().options().stream_buffer.max(1));
        let mut raw = agent.client().raw();
        // The call resolves only once the server sends its response headers,
        // which a server may delay until the first request: run it aside so
        // requests can be queued meanwhile.
        let call = tokio::spawn(async move { raw.step_stream(ReceiverStream::new(rx)).await });
        Ok(Self {
            agent,
            tx: Some(tx),
            rx: Rx::Opening(call),
            next_id: 1,
            pending: VecDeque::new(),
        })
    }

    /// The agent this stream steps.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// Requests sent and not yet received.
    pub fn in_flight(&self) -> usize {
        self.pending.len()
    }

    async fn send(&mut self, kind: ReqKind, sent: Sent) -> Result<u64> {
        let tx = self.tx.as_ref().ok_or(Error::StreamClosed)?;
        let id = self.next_id;
        if tx
            .send(pb::StreamRequest {
                request_id: id,
                kind: Some(kind),
            })
            .await
            .is_err()
        {
            // The call is gone: report why (e.g. UNAUTHENTICATED) if it
            // never opened, a closed stream otherwise.
            self.tx = None;
            if matches!(self.rx, Rx::Opening(_)) {
                self.receiver().await?;
            }
            return Err(Error::StreamClosed);
        }
        self.next_id += 1;
        self.pending.push_back((id, sent));
        Ok(id)
    }

    /// Queues a step with `actions` (N x 2) and returns its request id.
    /// Waits only when the outgoing buffer is full.
    pub async fn send_step(&mut self, actions: &[f64]) -> Result<u64> {
        let req = self.agent.step_request(actions);
        self.send(ReqKind::Step(req), Sent::Step).await
    }

    /// Queues a reset (see [`Agent::reset`]) and returns its request id.
    pub async fn send_reset(&mut self, mask: Option<&[bool]>, seed: Option<u64>) -> Result<u64> {
        let req = self.agent.reset_request(mask, seed);
        self.send(ReqKind::Reset(req), Sent::Reset).await
    }

    async fn receiver(&mut self) -> Result<&mut Streaming<pb::StreamResponse>> {
        if let Rx::Opening(handle) = &mut self.rx {
            let opened = handle.await;
            self.rx = Rx::Closed;
            match opened {
                Ok(Ok(resp)) => self.rx = Rx::Open(resp.into_inner()),
                Ok(Err(status)) => return Err(status.into()),
                Err(e) => return Err(Error::protocol(format!("step stream task failed: {e}"))),
            }
        }
        match &mut self.rx {
            Rx::Open(s) => Ok(s),
            _ => Err(Error::StreamClosed),
        }
    }

    /// Receives the reply to the oldest request in flight. The outer error
    /// is a failure of the stream itself (after which it is closed); a
    /// rejected request comes back as `Ok(Reply { result: Err(..) })`.
    pub async fn recv(&mut self) -> Result<Reply> {
        let Some(&(id, sent)) = self.pending.front() else {
            return Err(Error::InvalidArgument(
                "recv with no request in flight".into(),
            ));
        };
        let n = self.agent.num_worlds();
        let obs = self.agent.observation_size();
        let msg = match self.receiver().await?.message().await {
            Ok(Some(m)) => m,
            Ok(None) => {
                self.rx = Rx::Closed;
                return Err(Error::StreamClosed);
            }
            Err(status) => {
                self.rx = Rx::Closed;
                return Err(status.into());
            }
        };
        if msg.request_id != id {
            self.rx = Rx::Closed;
            return Err(Error::protocol(format!(
                "stream response for request {} while expecting {id}",
                msg.request_id
            )));
        }
        self.pending.pop_front();
        let result = match (msg.kind, sent) {
            (Some(RespKind::Step(s)), Sent::Step) => {
                StepOutput::decode(s, n, obs).map(ReplyBody::Step)
            }
            (Some(RespKind::Reset(r)), Sent::Reset) => {
                ResetOutput::decode(r, n, obs).map(ReplyBody::Reset)
            }
            (Some(RespKind::Error(e)), _) => {
                // The in-band reason becomes the status's ErrorInfo, as on a unary call.
                let info = tonic_types::ErrorDetails::with_error_info(
                    e.reason,
                    crate::error::REASON_DOMAIN,
                    std::collections::HashMap::new(),
                );
                let status = <Status as tonic_types::StatusExt>::with_error_details(
                    Code::from_i32(e.code),
                    e.message,
                    info,
                );
                Err(status.into())
            }
            (other, _) => Err(Error::protocol(format!(
                "request {id} ({sent:?}) got a mismatched reply: {:?}",
                other.map(|k| match k {
                    RespKind::Step(_) => "step",
                    RespKind::Reset(_) => "reset",
                    RespKind::Error(_) => "error",
                })
            ))),
        };
        Ok(Reply {
            request_id: id,
            result,
        })
    }

    /// Receives the next reply, expecting a step; a rejected request is
    /// returned as its error.
    pub async fn recv_step(&mut self) -> Result<StepOutput> {
        match self.recv().await?.result? {
            ReplyBody::Step(s) => Ok(s),
            ReplyBody::Reset(_) => Err(Error::InvalidArgument(
                "next reply is a reset, not a step".into(),
            )),
        }
    }

    /// Receives the next reply, expecting a reset.
    pub async fn recv_reset(&mut self) -> Result<ResetOutput> {
        match self.recv().await?.result? {
            ReplyBody::Reset(r) => Ok(r),
            ReplyBody::Step(_) => Err(Error::InvalidArgument(
                "next reply is a step, not a reset".into(),
            )),
        }
    }

    /// Sends one step and waits for its reply (nothing else may be in
    /// flight).
    pub async fn step(&mut self, actions: &[f64]) -> Result<StepOutput> {
        if !self.pending.is_empty() {
            return Err(Error::InvalidArgument(
                "step() with requests in flight: use recv()".into(),
            ));
        }
        self.send_step(actions).await?;
        self.recv_step().await
    }

    /// Sends one reset and waits for its reply (nothing else may be in
    /// flight).
    pub async fn reset(&mut self, mask: Option<&[bool]>, seed: Option<u64>) -> Result<ResetOutput> {
        if !self.pending.is_empty() {
            return Err(Error::InvalidArgument(
                "reset() with requests in flight: use recv()".into(),
            ));
        }
        self.send_reset(mask, seed).await?;
        self.recv_reset().await
    }

    /// Half-closes the stream, receives the replies still in flight and
    /// returns them in order.
    pub async fn finish(mut self) -> Result<Vec<Reply>> {
        self.tx = None;
        let mut replies = Vec::with_capacity(self.pending.len());
        while !self.pending.is_empty() {
            replies.push(self.recv().await?);
        }
        Ok(replies)
    }
}
