//! Connections: the hardened accept loop and per-connection state.
//!
//! Every accepted TCP connection gets an id, a token that fires when it is
//! dropped (JoinSession treats an agent whose connection closed as having
//! left), and a [`ConnState`] that the admission layer ([`crate::admission`])
//! counts its RPCs and unsent reply bytes in. The accept loop caps live
//! connections, backs off on accept errors such as EMFILE instead of spinning
//! (logging them, and refusals, once per interval: [`crate::log_every`]), and a connection that does not send the
//! 24-byte HTTP/2 preface within the handshake timeout, or whose replies stay
//! unread past the reader timeout, is closed.

use std::collections::HashMap;
use std::future::Future;
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, Weak};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use prometheus_client::metrics::counter::Counter;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tokio::time::Sleep;
use tokio_stream::Stream;
use tokio_util::sync::{CancellationToken, WaitForCancellationFutureOwned};
use tonic::transport::server::Connected;

use crate::log_every::LogEvery;
use crate::session::Session;

static NEXT_CONN: AtomicU64 = AtomicU64::new(1);

/// Bytes of the HTTP/2 client preface (`PRI * HTTP/2.0...`).
const PREFACE_BYTES: usize = 24;

/// What bounds connections and the bytes held for them.
#[derive(Clone, Copy, Debug)]
pub struct ConnLimits {
    /// Live connections at most; more are accepted and closed at once.
    pub max_connections: usize,
    /// A connection must send the HTTP/2 preface within this long.
    pub handshake_timeout: Duration,
    /// A connection with replies ready whose client has read none of them
    /// for this long is closed (its memory returned).
    pub reader_timeout: Duration,
    /// RPCs (streams included, for their whole life) open at most per connection.
    pub max_rpcs_per_connection: usize,
    /// Reply bytes held at most per connection (reserved before the work,
    /// released once handed to HTTP/2 in chunks).
    pub reply_budget_per_connection: usize,
    /// Reply bytes held at most over all connections.
    pub reply_budget_total: usize,
}

impl Default for ConnLimits {
    fn default() -> Self {
        Self {
            max_connections: 4096,
            handshake_timeout: Duration::from_secs(10),
            reader_timeout: Duration::from_secs(30),
            max_rpcs_per_connection: 1024,
            reply_budget_per_connection: 256 << 20,
            reply_budget_total: 2 << 30,
        }
    }
}

/// The server's live connections and their shared totals.
#[derive(Debug)]
pub struct Connections {
    /// The limits.
    pub limits: ConnLimits,
    epoch: Instant,
    live: AtomicUsize,
    /// Reply bytes reserved or buffered over all connections.
    pub(crate) held_total: AtomicUsize,
    table: Mutex<HashMap<u64, Weak<ConnState>>>,
    /// Stalled readers are a client's doing: logged once per interval.
    stalled_log: LogEvery,
}

impl Connections {
    /// No connections yet, under `limits`.
    pub fn new(limits: ConnLimits) -> Arc<Self> {
        Arc::new(Self {
            limits,
            epoch: Instant::now(),
            live: AtomicUsize::new(0),
            held_total: AtomicUsize::new(0),
            table: Mutex::new(HashMap::new()),
            stalled_log: LogEvery::new("closed a connection whose client read none of its replies"),
        })
    }

    /// Live connections.
    pub fn live(&self) -> usize {
        self.live.load(Ordering::Acquire)
    }

    /// Reply bytes held over all connections.
    pub fn held_bytes(&self) -> usize {
        self.held_total.load(Ordering::Acquire)
    }

    pub(crate) fn now_ms(&self) -> u64 {
        self.epoch.elapsed().as_millis() as u64
    }

    /// Closes the connections whose ready replies went unread for longer
    /// than the reader timeout; returns how many.
    pub fn close_stalled(&self) -> usize {
        let now = self.now_ms();
        let limit = self.limits.reader_timeout.as_millis() as u64;
        let conns: Vec<Arc<ConnState>> = {
            let table = self.table.lock().unwrap_or_else(|e| e.into_inner());
            table.values().filter_map(Weak::upgrade).collect()
        };
        let mut closed = 0;
        for c in conns {
            let waiting = c.unread.load(Ordering::Acquire) + c.buffered.load(Ordering::Acquire);
            let since = now.saturating_sub(c.last_progress_ms.load(Ordering::Acquire));
            if waiting > 0 && since > limit && !c.kill.is_cancelled() {
                self.stalled_log.hit(format_args!(
                    "conn {}: {waiting} bytes unread for {since} ms",
                    c.id
                ));
                c.kill.cancel();
                closed += 1;
            }
        }
        closed
    }
}

/// One connection's counters, shared by its requests.
#[derive(Debug)]
pub struct ConnState {
    /// Unique id of the connection within the process.
    pub id: u64,
    pub(crate) conns: Arc<Connections>,
    /// Admits its RPCs (streams for their whole life).
    pub(crate) rpcs: Arc<Semaphore>,
    /// Reply bytes reserved for work under way or replies not yet encoded.
    pub(crate) reserved: AtomicUsize,
    /// Encoded reply bytes the admission layer still holds.
    pub(crate) buffered: AtomicUsize,
    /// Bytes of replies ready to go that the client has not pulled yet.
    pub(crate) unread: AtomicUsize,
    pub(crate) last_progress_ms: AtomicU64,
    /// Fired to close the connection.
    pub(crate) kill: CancellationToken,
}

impl ConnState {
    /// Records that the client took a reply chunk.
    pub(crate) fn progress(&self) {
        self.last_progress_ms
            .store(self.conns.now_ms(), Ordering::Release);
    }

    /// Reply bytes this connection holds (reserved or buffered).
    pub fn held_bytes(&self) -> usize {
        self.reserved.load(Ordering::Acquire) + self.buffered.load(Ordering::Acquire)
    }
}

/// What a handler knows about the connection a request came on.
#[derive(Clone, Debug)]
pub struct ConnInfo {
    /// Unique id of the connection within the process.
    pub id: u64,
    /// The peer's address.
    pub remote_addr: Option<SocketAddr>,
    /// Fired when the server drops the connection (peer closed, reset or
    /// timed out).
    pub closed: CancellationToken,
    /// Its counters.
    pub state: Arc<ConnState>,
}

/// A TCP stream that fires its [`ConnInfo::closed`] token when dropped,
/// fails once its connection is killed, and fails a handshake that is late.
pub struct TrackedStream {
    inner: TcpStream,
    info: ConnInfo,
    killed: Pin<Box<WaitForCancellationFutureOwned>>,
    /// Until the preface has arrived: its deadline and the bytes read so far.
    handshake: Option<(Pin<Box<Sleep>>, usize)>,
}

impl std::fmt::Debug for TrackedStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrackedStream")
            .field("id", &self.info.id)
            .finish_non_exhaustive()
    }
}

impl TrackedStream {
    /// Wraps an accepted stream counted in `conns` (and turns Nagle's
    /// algorithm off: replies are small and latency-bound).
    pub fn new(inner: TcpStream, conns: &Arc<Connections>) -> Self {
        let _ = inner.set_nodelay(true);
        let id = NEXT_CONN.fetch_add(1, Ordering::Relaxed);
        let state = Arc::new(ConnState {
            id,
            conns: Arc::clone(conns),
            rpcs: Arc::new(Semaphore::new(conns.limits.max_rpcs_per_connection.max(1))),
            reserved: AtomicUsize::new(0),
            buffered: AtomicUsize::new(0),
            unread: AtomicUsize::new(0),
            last_progress_ms: AtomicU64::new(conns.now_ms()),
            kill: CancellationToken::new(),
        });
        conns.live.fetch_add(1, Ordering::AcqRel);
        conns
            .table
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(id, Arc::downgrade(&state));
        let killed = Box::pin(state.kill.clone().cancelled_owned());
        let handshake = Some((
            Box::pin(tokio::time::sleep(conns.limits.handshake_timeout)),
            0,
        ));
        let info = ConnInfo {
            id,
            remote_addr: inner.peer_addr().ok(),
            closed: CancellationToken::new(),
            state,
        };
        Self {
            inner,
            info,
            killed,
            handshake,
        }
    }

    fn check_alive(&mut self, cx: &mut Context<'_>) -> io::Result<()> {
        if self.killed.as_mut().poll(cx).is_ready() {
            return Err(io::Error::new(
                io::ErrorKind::TimedOut,
                "closed by the server: its replies went unread",
            ));
        }
        if let Some((deadline, _)) = &mut self.handshake {
            if deadline.as_mut().poll(cx).is_ready() {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "closed by the server: no HTTP/2 preface within the handshake timeout",
                ));
            }
        }
        Ok(())
    }
}

impl Drop for TrackedStream {
    fn drop(&mut self) {
        self.info.closed.cancel();
        let conns = &self.info.state.conns;
        conns.live.fetch_sub(1, Ordering::AcqRel);
        conns
            .table
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&self.info.id);
    }
}

impl Connected for TrackedStream {
    type ConnectInfo = ConnInfo;
    fn connect_info(&self) -> ConnInfo {
        self.info.clone()
    }
}

impl AsyncRead for TrackedStream {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        if let Err(e) = self.check_alive(cx) {
            return Poll::Ready(Err(e));
        }
        let before = buf.filled().len();
        let r = Pin::new(&mut self.inner).poll_read(cx, buf);
        if let (Poll::Ready(Ok(())), Some((_, seen))) = (&r, &mut self.handshake) {
            *seen += buf.filled().len() - before;
            if *seen >= PREFACE_BYTES {
                self.handshake = None;
            }
        }
        r
    }
}

impl AsyncWrite for TrackedStream {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        if let Err(e) = self.check_alive(cx) {
            return Poll::Ready(Err(e));
        }
        Pin::new(&mut self.inner).poll_write(cx, buf)
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        if let Err(e) = self.check_alive(cx) {
            return Poll::Ready(Err(e));
        }
        Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }
    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

/// The accepted connections of a listener, tracked, capped and with
/// back-off on accept errors (see the module docs).
pub struct Incoming {
    listener: TcpListener,
    conns: Arc<Connections>,
    backoff: Duration,
    pause: Option<Pin<Box<Sleep>>>,
    errors: LogEvery,
    refused: LogEvery,
    refused_count: Option<Counter>,
}

impl std::fmt::Debug for Incoming {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Incoming").finish_non_exhaustive()
    }
}

/// Shortest and longest pause after an accept error.
const BACKOFF_MIN: Duration = Duration::from_millis(5);
const BACKOFF_MAX: Duration = Duration::from_secs(1);

/// True for accept errors about one connection (retry at once); others,
/// such as EMFILE, ENFILE, ENOBUFS and ENOMEM, persist until resources free.
pub(crate) fn per_connection_error(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::ConnectionAborted
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionRefused
            | io::ErrorKind::Interrupted
            | io::ErrorKind::WouldBlock
    )
}

/// The tracked connections of `listener`, counted in `conns`.
pub fn incoming(listener: TcpListener, conns: Arc<Connections>) -> Incoming {
    Incoming {
        listener,
        conns,
        backoff: BACKOFF_MIN,
        pause: None,
        errors: LogEvery::new("accept failed; backing off"),
        refused: LogEvery::new("connection refused"),
        refused_count: None,
    }
}

impl Incoming {
    /// Counts the connections refused for the cap in `counter` too.
    pub fn counting(mut self, counter: Counter) -> Self {
        self.refused_count = Some(counter);
        self
    }
}

impl Stream for Incoming {
    type Item = io::Result<TrackedStream>;

    fn poll_next(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        let this = self.get_mut();
        loop {
            if let Some(p) = &mut this.pause {
                std::task::ready!(p.as_mut().poll(cx));
                this.pause = None;
            }
            match std::task::ready!(this.listener.poll_accept(cx)) {
                Ok((stream, peer)) => {
                    this.backoff = BACKOFF_MIN;
                    if this.conns.live() >= this.conns.limits.max_connections {
                        if let Some(c) = &this.refused_count {
                            c.inc();
                        }
                        this.refused.hit(format_args!(
                            "{peer}: the server holds its maximum of {} connections",
                            this.conns.limits.max_connections
                        ));
                        drop(stream);
                        continue;
                    }
                    return Poll::Ready(Some(Ok(TrackedStream::new(stream, &this.conns))));
                }
                Err(e) if per_connection_error(&e) => continue,
                Err(e) => {
                    this.errors
                        .hit(format_args!("{e} (retrying in {:?})", this.backoff));
                    this.pause = Some(Box::pin(tokio::time::sleep(this.backoff)));
                    this.backoff = (this.backoff * 2).min(BACKOFF_MAX);
                }
            }
        }
    }
}

/// Watches the connection an agent joined on and treats the agent as having
/// left when it closes.
pub(crate) fn watch_connection(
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
