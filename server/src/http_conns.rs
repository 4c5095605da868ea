//! The open connections of one capped HTTP listener and what each is doing,
//! so that at the cap a new connection takes the place of the one that
//! matters least: the oldest that has not sent a request head yet (a
//! half-sent or silent connection), else the oldest idle keep-alive one.
//! A connection in a request or streaming its response (a viewer's event
//! stream) is never taken; with no other, the new connection is refused.
//!
//! An honest client sends its request as it connects, so a flood of
//! half-sent requests evicts only its own kind, as on the doorbell.

use std::collections::VecDeque;
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};

use axum::body::Body;
use axum::http;
use axum::Router;
use bytes::Bytes;
use http_body::Frame;
use tokio_util::sync::CancellationToken;

/// No request head yet.
const FRESH: u8 = 0;
/// A request or its response body in progress.
const BUSY: u8 = 1;
/// Between requests on a kept-alive connection.
const IDLE: u8 = 2;

/// One connection's entry.
struct Entry {
    id: u64,
    phase: Arc<AtomicU8>,
    evict: CancellationToken,
}

/// A listener's open connections (see the module docs).
pub struct Conns {
    max: usize,
    list: Mutex<VecDeque<Entry>>,
    next: AtomicU64,
}

/// A connection's place; gives it back when dropped.
pub struct Place {
    id: u64,
    /// Fired when a newer connection took this place.
    pub evicted: CancellationToken,
    phase: Arc<AtomicU8>,
    conns: Arc<Conns>,
}

impl Drop for Place {
    fn drop(&mut self) {
        let mut list = self.conns.lock();
        if let Some(i) = list.iter().position(|e| e.id == self.id) {
            list.remove(i);
        }
    }
}

impl Conns {
    /// A table of at most `max` connections.
    pub fn new(max: usize) -> Arc<Self> {
        Arc::new(Self {
            max: max.max(1),
            list: Mutex::default(),
            next: AtomicU64::new(0),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, VecDeque<Entry>> {
        // Nothing panics under the lock: a poisoned list is whole.
        self.list.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A place for a new connection, `(place, evicted one)`; `None` when
    /// the table is full of connections in a request.
    pub fn admit(self: &Arc<Self>) -> Option<(Place, bool)> {
        let mut list = self.lock();
        let mut evicted = false;
        if list.len() >= self.max {
            let of = |phase: u8| {
                list.iter()
                    .position(|e| e.phase.load(Ordering::Acquire) == phase)
            };
            let victim = of(FRESH).or_else(|| of(IDLE))?;
            if let Some(e) = list.remove(victim) {
                e.evict.cancel();
            }
            evicted = true;
        }
        let id = self.next.fetch_add(1, Ordering::Relaxed);
        let (phase, evict) = (Arc::new(AtomicU8::new(FRESH)), CancellationToken::new());
        list.push_back(Entry {
            id,
            phase: Arc::clone(&phase),
            evict: evict.clone(),
        });
        let place = Place {
            id,
            evicted: evict,
            phase,
            conns: Arc::clone(self),
        };
        Some((place, evicted))
    }
}

impl Place {
    /// `app` as this connection's service: each request marks it busy until
    /// its response body is done or dropped.
    pub fn service(
        &self,
        app: Router,
    ) -> impl tower::Service<
        http::Request<hyper::body::Incoming>,
        Response = http::Response<Body>,
        Error = std::convert::Infallible,
        Future = impl Send,
    > + Clone {
        let phase = Arc::clone(&self.phase);
        tower::service_fn(move |req: http::Request<hyper::body::Incoming>| {
            phase.store(BUSY, Ordering::Release);
            let (phase, app) = (Arc::clone(&phase), app.clone());
            async move {
                let resp = tower::ServiceExt::oneshot(app, req).await?;
                Ok(resp.map(|inner| {
                    Body::new(Tracked {
                        inner,
                        phase: BusyGuard(phase),
                    })
                }))
            }
        })
    }
}

/// Sets its connection idle when dropped (the response body ended).
struct BusyGuard(Arc<AtomicU8>);

impl Drop for BusyGuard {
    fn drop(&mut self) {
        self.0.store(IDLE, Ordering::Release);
    }
}

/// A response body that keeps its connection marked busy while it lives.
struct Tracked {
    inner: Body,
    #[allow(dead_code)] // Held for its Drop.
    phase: BusyGuard,
}

impl http_body::Body for Tracked {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        Pin::new(&mut self.inner).poll_frame(cx)
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fresh_go_first_then_the_idle_never_the_busy() {
        let conns = Conns::new(3);
        let (a, _) = conns.admit().unwrap();
        let (b, _) = conns.admit().unwrap();
        let (c, _) = conns.admit().unwrap();
        a.phase.store(BUSY, Ordering::Release);
        c.phase.store(IDLE, Ordering::Release);
        // b is the oldest that sent nothing.
        let (d, evicted) = conns.admit().unwrap();
        assert!(evicted && b.evicted.is_cancelled() && !c.evicted.is_cancelled());
        drop(b);
        // Then the idle c, not the busy a.
        d.phase.store(BUSY, Ordering::Release);
        let (_e, evicted) = conns.admit().unwrap();
        assert!(evicted && c.evicted.is_cancelled() && !a.evicted.is_cancelled());
        drop(c);
        // All busy now: refused.
        _e.phase.store(BUSY, Ordering::Release);
        assert!(conns.admit().is_none());
    }
}
