//! The admission layer: the outermost middleware of every RPC.
//!
//! - It admits an RPC only with a server-wide and a per-connection slot
//!   (RESOURCE_EXHAUSTED at once otherwise, never queued). The slots are
//!   held until the response body ends, so a StepStream counts for its
//!   whole life.
//! - A panic in a handler becomes INTERNAL for that request; the server goes
//!   on.
//! - A call whose reply is not ready by its deadline (its `grpc-timeout`, at
//!   most the server's request timeout) is answered DEADLINE_EXCEEDED with
//!   reason CALL_DEADLINE, and its handler dropped.
//! - Reply bytes are budgeted per connection and server-wide: handlers
//!   [`reserve`] a reply's size before doing the work (refused with
//!   RESOURCE_EXHAUSTED, nothing done), and this layer hands a reply to
//!   HTTP/2 in chunks of [`CHUNK_BYTES`] only as the client's flow-control
//!   window takes them, so an unread reply stays counted here until read.
//!   [`crate::conn::Connections::close_stalled`] closes a connection whose
//!   ready replies go unread for the reader timeout.

use std::future::Future;
use std::panic::AssertUnwindSafe;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use bytes::Bytes;
use futures_util::future::CatchUnwind;
use futures_util::FutureExt;
use http_body::{Body, Frame, SizeHint};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tonic::codegen::http;
use tonic::{Response, Status};

use crate::conn::{ConnInfo, ConnState};
use crate::error::{Error, Reason, Result};

/// Largest piece of a reply handed to HTTP/2 at once.
pub const CHUNK_BYTES: usize = 16 * 1024;

/// The connection a request came on (plain or behind TLS).
pub fn conn_of(ext: &http::Extensions) -> Option<&ConnInfo> {
    ext.get::<ConnInfo>().or_else(|| {
        ext.get::<tonic::transport::server::TlsConnectInfo<ConnInfo>>()
            .map(|t| t.get_ref())
    })
}

/// Reply bytes set aside on a connection; released when dropped. Moved
/// (not boxed: no allocation) into a response's extensions, from which the
/// admission layer takes it.
#[derive(Debug)]
pub struct Reservation {
    conn: Arc<ConnState>,
    bytes: usize,
    ready: AtomicBool,
}

impl Reservation {
    /// Marks the reply as ready to send: from now on the connection counts
    /// as stalled if its client does not take it.
    pub fn mark_ready(&self) {
        if !self.ready.swap(true, Ordering::AcqRel) {
            self.conn.unread.fetch_add(self.bytes, Ordering::AcqRel);
            self.conn.progress();
        }
    }
}

/// A clone sets nothing aside: http's extensions require `Clone`, and the
/// bytes must be released once, by the original.
impl Clone for Reservation {
    fn clone(&self) -> Self {
        Self {
            conn: Arc::clone(&self.conn),
            bytes: 0,
            ready: AtomicBool::new(false),
        }
    }
}

impl Drop for Reservation {
    fn drop(&mut self) {
        if self.ready.load(Ordering::Acquire) {
            self.conn.unread.fetch_sub(self.bytes, Ordering::AcqRel);
            self.conn.progress();
        }
        self.conn.reserved.fetch_sub(self.bytes, Ordering::AcqRel);
        self.conn
            .conns
            .held_total
            .fetch_sub(self.bytes, Ordering::AcqRel);
    }
}

/// Sets `bytes` aside on `conn`, or RESOURCE_EXHAUSTED when that would
/// exceed the connection's or the server's reply budget.
pub fn reserve(conn: &ConnInfo, bytes: usize) -> Result<Reservation, Error> {
    let state = &conn.state;
    let limits = &state.conns.limits;
    let mine = state.reserved.fetch_add(bytes, Ordering::AcqRel) + bytes;
    let all = state.conns.held_total.fetch_add(bytes, Ordering::AcqRel) + bytes;
    let reservation = Reservation {
        conn: Arc::clone(state),
        bytes,
        ready: AtomicBool::new(false),
    };
    let buffered = state.buffered.load(Ordering::Acquire);
    if mine + buffered > limits.reply_budget_per_connection {
        return Err(Error::refused(Reason::ReplyBudget, format!(
            "this connection holds {} bytes of replies not yet read; a reply of {bytes} more would exceed its budget of {} bytes (read the replies, or use more connections)",
            mine + buffered - bytes,
            limits.reply_budget_per_connection
        )));
    }
    if all > limits.reply_budget_total {
        return Err(Error::refused(
            Reason::ReplyBudget,
            format!(
                "the server holds its budget of {} bytes of unread replies; retry later",
                limits.reply_budget_total
            ),
        ));
    }
    Ok(reservation)
}

/// Reserves `bytes` on the request's connection (nothing without one, as
/// when the fuzzing harness calls the service directly).
pub(crate) fn reserve_on(conn: Option<&ConnInfo>, bytes: usize) -> Result<Option<Reservation>> {
    conn.map(|c| reserve(c, bytes)).transpose()
}

/// `reply` as a response whose bytes are counted on the connection, or
/// RESOURCE_EXHAUSTED when its budget is spent.
pub(crate) fn budgeted<T: prost::Message>(
    conn: Option<&ConnInfo>,
    reply: T,
) -> Result<Response<T>> {
    let reservation = reserve_on(conn, reply.encoded_len())?;
    Ok(with_reservation(reply, reservation))
}

/// `reply` as a response that carries `reservation` (its bytes stay
/// counted on the connection until the body is sent).
pub(crate) fn with_reservation<T>(reply: T, reservation: Option<Reservation>) -> Response<T> {
    let mut resp = Response::new(reply);
    if let Some(r) = reservation {
        resp.extensions_mut().insert(r);
    }
    resp
}

/// The `grpc-timeout` header's duration (`<digits><H|M|S|m|u|n>`), if valid.
fn grpc_timeout(headers: &http::HeaderMap) -> Option<Duration> {
    let v = headers.get("grpc-timeout")?.to_str().ok()?;
    let (digits, unit) = v.split_at(v.len().checked_sub(1)?);
    if digits.is_empty() || digits.len() > 8 {
        return None;
    }
    let n: u64 = digits.parse().ok()?;
    Some(match unit {
        "H" => Duration::from_secs(n * 3600),
        "M" => Duration::from_secs(n * 60),
        "S" => Duration::from_secs(n),
        "m" => Duration::from_millis(n),
        "u" => Duration::from_micros(n),
        "n" => Duration::from_nanos(n),
        _ => return None,
    })
}

/// The layer (see the module docs).
#[derive(Clone, Debug)]
pub struct AdmissionLayer {
    rpcs: Arc<Semaphore>,
    request_timeout: Duration,
}

impl AdmissionLayer {
    /// Admits at most `max_rpcs` RPCs at once server-wide, each given at
    /// most `request_timeout` to its reply's headers.
    pub fn new(max_rpcs: usize, request_timeout: Duration) -> Self {
        Self {
            rpcs: Arc::new(Semaphore::new(max_rpcs.max(1))),
            request_timeout,
        }
    }
}

impl<S> tower::Layer<S> for AdmissionLayer {
    type Service = Admission<S>;
    fn layer(&self, inner: S) -> Admission<S> {
        Admission {
            inner,
            rpcs: Arc::clone(&self.rpcs),
            request_timeout: self.request_timeout,
        }
    }
}

/// The service of [`AdmissionLayer`].
#[derive(Clone, Debug)]
pub struct Admission<S> {
    inner: S,
    rpcs: Arc<Semaphore>,
    request_timeout: Duration,
}

/// An RPC's slots: server-wide and on its connection.
type Slots = (OwnedSemaphorePermit, Option<OwnedSemaphorePermit>);

type BoxError = Box<dyn std::error::Error + Send + Sync>;

fn refusal(e: Error) -> http::Response<tonic::body::Body> {
    Status::from(e).into_http()
}

impl<S, ReqB> tower::Service<http::Request<ReqB>> for Admission<S>
where
    S: tower::Service<http::Request<ReqB>, Response = http::Response<tonic::body::Body>>,
    S::Error: Into<BoxError>,
{
    type Response = http::Response<tonic::body::Body>;
    type Error = BoxError;
    type Future = AdmissionFuture<S::Future>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), BoxError>> {
        self.inner.poll_ready(cx).map_err(Into::into)
    }

    fn call(&mut self, req: http::Request<ReqB>) -> Self::Future {
        let conn = conn_of(req.extensions()).map(|c| Arc::clone(&c.state));
        let Ok(global) = Arc::clone(&self.rpcs).try_acquire_owned() else {
            return AdmissionFuture::Refused {
                error: Some(Error::refused(
                    Reason::ServerLimit,
                    "the server is at its limit of RPCs in flight; retry later",
                )),
            };
        };
        let local = match &conn {
            Some(c) => match Arc::clone(&c.rpcs).try_acquire_owned() {
                Ok(p) => Some(p),
                Err(_) => {
                    return AdmissionFuture::Refused {
                        error: Some(Error::refused(
                            Reason::ServerLimit,
                            "this connection is at its limit of RPCs and streams in flight",
                        )),
                    }
                }
            },
            None => None,
        };
        let budget = grpc_timeout(req.headers())
            .map_or(self.request_timeout, |t| t.min(self.request_timeout));
        AdmissionFuture::Admitted {
            inner: AssertUnwindSafe(self.inner.call(req)).catch_unwind(),
            deadline: tokio::time::sleep(budget),
            budget,
            slots: Some((global, local)),
            conn,
        }
    }
}

pin_project_lite::pin_project! {
    /// The response future of [`Admission`] (a named future: no Box per RPC):
    /// a refusal, or the handler (its panics caught, its deadline running)
    /// with the RPC's slots and connection, which move into the response body.
    #[allow(missing_docs)]
    #[project = AdmissionProj]
    pub enum AdmissionFuture<F> {
        /// Refused before the handler ran.
        Refused {
            error: Option<Error>,
        },
        /// Running the handler.
        Admitted {
            #[pin]
            inner: CatchUnwind<AssertUnwindSafe<F>>,
            #[pin]
            deadline: tokio::time::Sleep,
            budget: Duration,
            slots: Option<Slots>,
            conn: Option<Arc<ConnState>>,
        },
    }
}

impl<F, E> Future for AdmissionFuture<F>
where
    F: Future<Output = Result<http::Response<tonic::body::Body>, E>>,
    E: Into<BoxError>,
{
    type Output = Result<http::Response<tonic::body::Body>, BoxError>;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        match self.project() {
            AdmissionProj::Refused { error } => {
                let e = error
                    .take()
                    .unwrap_or_else(|| Error::refused(Reason::Internal, "a refusal polled twice"));
                Poll::Ready(Ok(refusal(e)))
            }
            AdmissionProj::Admitted {
                inner,
                deadline,
                budget,
                slots,
                conn,
            } => {
                let out = match inner.poll(cx) {
                    Poll::Ready(out) => out,
                    Poll::Pending => {
                        std::task::ready!(deadline.poll(cx));
                        return Poll::Ready(Ok(refusal(Error::refused(
                            Reason::CallDeadline,
                            format!("the call's deadline of {budget:?} passed before its reply"),
                        ))));
                    }
                };
                let resp = match out {
                    Ok(Ok(resp)) => resp,
                    Ok(Err(e)) => return Poll::Ready(Err(e.into())),
                    Err(_) => {
                        tracing::error!("a request handler panicked; answered INTERNAL");
                        return Poll::Ready(Ok(refusal(Error::refused(
                            Reason::Internal,
                            "the server failed on this request (a bug); it goes on serving",
                        ))));
                    }
                };
                let (mut parts, body) = resp.into_parts();
                let reservation = parts.extensions.remove::<Reservation>();
                if let Some(r) = &reservation {
                    r.mark_ready();
                }
                let body = MeteredBody {
                    inner: body,
                    rest: Bytes::new(),
                    reservation,
                    conn: conn.take(),
                    _slots: slots.take(),
                };
                Poll::Ready(Ok(http::Response::from_parts(
                    parts,
                    tonic::body::Body::new(body),
                )))
            }
        }
    }
}

/// A response body that holds its RPC's slots until it ends and hands its
/// data to HTTP/2 in chunks, counting what it still holds on its connection.
struct MeteredBody {
    inner: tonic::body::Body,
    /// The part of the last data frame not yet handed on.
    rest: Bytes,
    /// A unary reply's reservation, released once it is encoded (its bytes
    /// are then counted as `rest`).
    reservation: Option<Reservation>,
    conn: Option<Arc<ConnState>>,
    _slots: Option<Slots>,
}

impl MeteredBody {
    fn take_chunk(&mut self) -> Bytes {
        let n = self.rest.len().min(CHUNK_BYTES);
        let chunk = self.rest.split_to(n);
        if let Some(c) = &self.conn {
            c.buffered.fetch_sub(n, Ordering::AcqRel);
            c.conns.held_total.fetch_sub(n, Ordering::AcqRel);
            c.progress();
        }
        chunk
    }
}

impl Drop for MeteredBody {
    fn drop(&mut self) {
        let n = self.rest.len();
        if let (Some(c), true) = (&self.conn, n > 0) {
            c.buffered.fetch_sub(n, Ordering::AcqRel);
            c.conns.held_total.fetch_sub(n, Ordering::AcqRel);
        }
    }
}

impl Body for MeteredBody {
    type Data = Bytes;
    type Error = Status;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, Status>>> {
        let this = self.get_mut();
        if !this.rest.is_empty() {
            return Poll::Ready(Some(Ok(Frame::data(this.take_chunk()))));
        }
        let frame = match std::task::ready!(Pin::new(&mut this.inner).poll_frame(cx)) {
            Some(Ok(frame)) => frame,
            other => {
                this.reservation = None;
                return Poll::Ready(other);
            }
        };
        match frame.into_data() {
            Ok(data) => {
                if let Some(c) = &this.conn {
                    c.buffered.fetch_add(data.len(), Ordering::AcqRel);
                    c.conns.held_total.fetch_add(data.len(), Ordering::AcqRel);
                }
                this.rest = data;
                // Encoded: its bytes are counted in `buffered` from now on.
                this.reservation = None;
                Poll::Ready(Some(Ok(Frame::data(this.take_chunk()))))
            }
            Err(frame) => {
                this.reservation = None;
                Poll::Ready(Some(Ok(frame)))
            }
        }
    }

    fn is_end_stream(&self) -> bool {
        self.rest.is_empty() && self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        let inner = self.inner.size_hint();
        let mut hint = SizeHint::new();
        hint.set_lower(inner.lower() + self.rest.len() as u64);
        if let Some(u) = inner.upper() {
            hint.set_upper(u + self.rest.len() as u64);
        }
        hint
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicU64, AtomicUsize};

    use tokio_util::sync::CancellationToken;

    use super::*;
    use crate::conn::{ConnLimits, Connections};

    fn conn() -> ConnInfo {
        let conns = Connections::new(ConnLimits::default());
        let state = Arc::new(ConnState {
            id: 1,
            conns,
            rpcs: Arc::new(Semaphore::new(4)),
            reserved: AtomicUsize::new(0),
            buffered: AtomicUsize::new(0),
            unread: AtomicUsize::new(0),
            last_progress_ms: AtomicU64::new(0),
            kill: CancellationToken::new(),
        });
        ConnInfo {
            id: 1,
            remote_addr: None,
            closed: CancellationToken::new(),
            state,
        }
    }

    /// A reservation's bytes are released once, by the original: its clones
    /// (made only if someone clones a response's extensions) hold nothing.
    #[test]
    fn a_clone_holds_and_releases_nothing() {
        let c = conn();
        let r = reserve(&c, 1000).unwrap();
        let twin = r.clone();
        twin.mark_ready();
        assert_eq!(c.state.unread.load(Ordering::Acquire), 0);
        drop(twin);
        assert_eq!(c.state.held_bytes(), 1000);
        assert_eq!(c.state.conns.held_bytes(), 1000);
        r.mark_ready();
        assert_eq!(c.state.unread.load(Ordering::Acquire), 1000);
        drop(r);
        assert_eq!(c.state.held_bytes(), 0);
        assert_eq!(c.state.conns.held_bytes(), 0);
        assert_eq!(c.state.unread.load(Ordering::Acquire), 0);
    }
}
