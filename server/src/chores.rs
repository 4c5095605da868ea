//! The server's small background chores: a task that runs a closure at a
//! fixed period until shutdown (idle-session reaping, stalled-connection
//! sweeping), and binding the optional side listeners (metrics, viewer).

use std::net::SocketAddr;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;

/// Runs `chore` every `period` until `stop` fires.
pub fn every(
    period: Duration,
    stop: CancellationToken,
    mut chore: impl FnMut() + Send + 'static,
) -> JoinHandle<()> {
    tokio::spawn(async move {
        let mut ticks = tokio::time::interval(period);
        loop {
            tokio::select! {
                _ = stop.cancelled() => break,
                _ = ticks.tick() => chore(),
            }
        }
    })
}

/// Binds `addr` when one is given (port 0 picks one), with the bound address.
pub async fn bind_optional(
    addr: Option<SocketAddr>,
) -> std::io::Result<(Option<TcpListener>, Option<SocketAddr>)> {
    match addr {
        Some(a) => {
            let l = TcpListener::bind(a).await?;
            let bound = l.local_addr()?;
            Ok((Some(l), Some(bound)))
        }
        None => Ok((None, None)),
    }
}
