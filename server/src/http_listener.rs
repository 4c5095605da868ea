//! The capped HTTP/1.1 listener that the viewer and the metrics endpoint
//! serve their axum routers on, so that neither can be used to exhaust the
//! server's file descriptors or memory.
//!
//! Each listener holds at most `max_connections`; beyond it a new connection
//! takes the place of the oldest one that has not sent a request head (else
//! of the oldest idle one), or is closed at once when every connection is in
//! a request ([`crate::http_conns`]; both counted, and logged once per
//! interval). hyper's own
//! header-read timeout closes a connection that has not sent a whole request
//! head within `header_timeout`, which hyper also applies to a keep-alive
//! connection waiting for its next request. A connection that moves no
//! bytes either way for `idle_timeout` is closed too: that covers an event
//! stream whose client stopped reading (its writes stall) and frees its
//! slot.

use std::future::Future;
use std::io;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Duration;

use axum::Router;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use prometheus_client::metrics::counter::Counter;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::time::{Instant, Sleep};
use tokio_util::sync::CancellationToken;

use crate::http_conns::Conns;
use crate::log_every::LogEvery;

/// Largest request head hyper buffers per connection (its minimum is 8 KiB):
/// bounds a capped listener's memory.
const MAX_HEAD_BYTES: usize = 64 * 1024;

/// What bounds one HTTP listener's connections.
#[derive(Clone, Copy, Debug)]
pub struct HttpLimits {
    /// Connections open at most; more are closed at once.
    pub max_connections: usize,
    /// A connection must send a whole request head within this long (also
    /// the wait for the next request on a keep-alive connection).
    pub header_timeout: Duration,
    /// A connection that moves no bytes either way this long is closed.
    pub idle_timeout: Duration,
}

impl Default for HttpLimits {
    fn default() -> Self {
        Self {
            max_connections: 256,
            header_timeout: Duration::from_secs(10),
            idle_timeout: Duration::from_secs(60),
        }
    }
}

/// One capped listener: its name (in logs and the refused-connections
/// metric), its limits and what it does to each accepted socket.
pub struct HttpListener {
    /// `viewer` or `metrics`.
    pub name: &'static str,
    /// Its limits.
    pub limits: HttpLimits,
    /// Counts the connections refused for the cap.
    pub refused: Counter,
    /// Socket options set on every accepted connection.
    pub tune: fn(&TcpStream),
}

/// Serves `app` on `listener` under `l`'s limits until `stop` fires; each
/// open connection then finishes its response in flight and closes.
pub async fn serve(listener: TcpListener, app: Router, l: HttpListener, stop: CancellationToken) {
    let conns = Conns::new(l.limits.max_connections);
    let yield_every = (l.limits.max_connections / 16).max(1);
    let mut accepted_since_yield = 0;
    let refused_log = LogEvery::new("connection refused");
    let errors_log = LogEvery::new("accept failed; backing off");
    let mut backoff = Duration::from_millis(5);
    loop {
        let accepted = tokio::select! {
            _ = stop.cancelled() => return,
            a = listener.accept() => a,
        };
        let (tcp, peer) = match accepted {
            Ok(a) => a,
            Err(e) if crate::conn::per_connection_error(&e) => continue,
            Err(e) => {
                // EMFILE and the like last until connections close: wait, do not spin.
                errors_log.hit(format_args!("{}: {e} (retrying in {backoff:?})", l.name));
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(Duration::from_secs(1));
                continue;
            }
        };
        backoff = Duration::from_millis(5);
        let Some((place, evicted)) = conns.admit() else {
            l.refused.inc();
            refused_log.hit(format_args!(
                "{} {peer}: the listener holds its maximum of {} connections, all in a request",
                l.name, l.limits.max_connections
            ));
            drop(tcp);
            continue;
        };
        if evicted {
            l.refused.inc();
            refused_log.hit(format_args!(
                "{}: at its maximum of {} connections, closed the oldest that sent no request",
                l.name, l.limits.max_connections
            ));
        }
        (l.tune)(&tcp);
        let io = TokioIo::new(IdleIo::new(tcp, l.limits.idle_timeout));
        let conn = http1::Builder::new()
            .timer(TokioTimer::new())
            .header_read_timeout(l.limits.header_timeout)
            .max_buf_size(MAX_HEAD_BYTES)
            .serve_connection(io, TowerToHyperService::new(place.service(app.clone())));
        let (stop, name) = (stop.clone(), l.name);
        tokio::spawn(async move {
            tokio::pin!(conn);
            let r = tokio::select! {
                r = conn.as_mut() => r,
                _ = place.evicted.cancelled() => return,
                _ = stop.cancelled() => {
                    conn.as_mut().graceful_shutdown();
                    conn.await
                }
            };
            if let Err(e) = r {
                tracing::debug!(%peer, "{name} connection closed: {e}");
            }
            drop(place);
        });
        // Lets new connections read their request heads (and so count as
        // busy) before later connects take their places: an honest one is
        // evicted only after `max_connections` newer ones, so a yield every
        // sixteenth of that suffices and drains a flooded backlog sooner.
        accepted_since_yield += 1;
        if accepted_since_yield >= yield_every {
            accepted_since_yield = 0;
            tokio::task::yield_now().await;
        }
    }
}

/// A TCP stream that fails once no byte has moved either way for its idle
/// timeout (its timer is polled from whichever of read or write hyper waits on).
struct IdleIo {
    inner: TcpStream,
    idle: Duration,
    last: Instant,
    timer: Pin<Box<Sleep>>,
}

impl IdleIo {
    fn new(inner: TcpStream, idle: Duration) -> Self {
        let last = Instant::now();
        Self {
            inner,
            idle,
            last,
            timer: Box::pin(tokio::time::sleep_until(last + idle)),
        }
    }

    /// An error once idle too long; otherwise arms the timer for `cx`.
    fn check(&mut self, cx: &mut Context<'_>) -> io::Result<()> {
        while self.timer.as_mut().poll(cx).is_ready() {
            let deadline = self.last + self.idle;
            if Instant::now() >= deadline {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "closed by the server: no bytes moved within the idle timeout",
                ));
            }
            self.timer.as_mut().reset(deadline);
        }
        Ok(())
    }

    fn moved<T>(&mut self, r: &Poll<io::Result<T>>, n: impl FnOnce(&T) -> usize) {
        if let Poll::Ready(Ok(v)) = r {
            if n(v) > 0 {
                self.last = Instant::now();
            }
        }
    }
}

impl AsyncRead for IdleIo {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = &mut *self;
        this.check(cx)?;
        let before = buf.filled().len();
        let r = Pin::new(&mut this.inner).poll_read(cx, buf);
        let got = buf.filled().len() - before;
        this.moved(&r, |_| got);
        r
    }
}

impl AsyncWrite for IdleIo {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = &mut *self;
        this.check(cx)?;
        let r = Pin::new(&mut this.inner).poll_write(cx, buf);
        this.moved(&r, |n| *n);
        r
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        let this = &mut *self;
        this.check(cx)?;
        let r = Pin::new(&mut this.inner).poll_write_vectored(cx, bufs);
        this.moved(&r, |n| *n);
        r
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}
