//! Connection tracking: every accepted TCP connection gets an id and a
//! token that fires when the connection is dropped, visible to handlers as
//! request extension [`ConnInfo`]. JoinSession uses it to treat an agent
//! whose connection closed as having left.

use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::task::{Context, Poll};

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio_stream::wrappers::TcpListenerStream;
use tokio_stream::{Stream, StreamExt};
use tokio_util::sync::CancellationToken;
use tonic::transport::server::Connected;

static NEXT_CONN: AtomicU64 = AtomicU64::new(1);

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
}

/// A TCP stream that fires its [`ConnInfo::closed`] token when dropped.
#[derive(Debug)]
pub struct TrackedStream {
    inner: TcpStream,
    info: ConnInfo,
}

impl TrackedStream {
    /// Wraps an accepted stream (and turns Nagle's algorithm off: replies are
    /// small and latency-bound).
    pub fn new(inner: TcpStream) -> Self {
        let _ = inner.set_nodelay(true);
        let info = ConnInfo {
            id: NEXT_CONN.fetch_add(1, Ordering::Relaxed),
            remote_addr: inner.peer_addr().ok(),
            closed: CancellationToken::new(),
        };
        Self { inner, info }
    }
}

impl Drop for TrackedStream {
    fn drop(&mut self) {
        self.info.closed.cancel();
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
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl AsyncWrite for TrackedStream {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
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
        Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }
    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }
}

/// The accepted connections of `listener`, tracked. Accept errors (e.g. out
/// of file descriptors) are logged and skipped so the server keeps serving.
pub fn incoming(listener: TcpListener) -> impl Stream<Item = io::Result<TrackedStream>> {
    TcpListenerStream::new(listener).filter_map(|r| match r {
        Ok(s) => Some(Ok(TrackedStream::new(s))),
        Err(e) => {
            tracing::warn!("accept failed: {e}");
            None
        }
    })
}
