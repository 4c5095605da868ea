//! The viewer's and the metrics' listeners are capped like the gRPC port:
//! at the cap a new connection takes the place of the oldest that has sent
//! no request head (closed at once, and counted), so a flood of half-sent
//! requests evicts only its own kind and an honest request is served; one
//! that has not sent a whole head within the header timeout is closed; when
//! every connection is in a request a new one is closed at once; and the
//! gRPC port is served all along.

mod common;

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use common::*;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use uavsim_proto::v1 as pb;
use uavsim_server::{Server, ServerConfig};

const CAP: usize = 8;
const EXTRA: usize = 40;
const HEADER_TIMEOUT: Duration = Duration::from_millis(1500);

fn capped() -> ServerConfig {
    ServerConfig {
        viewer_listen: Some("127.0.0.1:0".parse().unwrap()),
        metrics_listen: Some("127.0.0.1:0".parse().unwrap()),
        http_max_connections: CAP,
        http_header_timeout: HEADER_TIMEOUT,
        ..config()
    }
}

/// Time until the server closes `s` (EOF or an error), at most `limit`.
async fn closed_within(s: &mut TcpStream, limit: Duration) -> Option<Duration> {
    let t0 = Instant::now();
    let mut buf = [0u8; 1024];
    loop {
        match tokio::time::timeout(limit.saturating_sub(t0.elapsed()), s.read(&mut buf)).await {
            Err(_) => return None,
            Ok(Ok(0)) | Ok(Err(_)) => return Some(t0.elapsed()),
            Ok(Ok(_)) => {}
        }
    }
}

/// A connection that sent half a request head, as a slow-loris client does.
async fn half_sent(addr: SocketAddr, path: &str) -> TcpStream {
    let mut s = TcpStream::connect(addr).await.unwrap();
    let head = format!("GET {path} HTTP/1.1\r\nHost: x\r\n");
    s.write_all(head.as_bytes()).await.unwrap();
    s
}

/// The counter of connections `listener` refused, read from the registry.
fn refused(server: &Server, listener: &str) -> f64 {
    let scrape = server.metrics().render(server.registry().as_ref());
    let name = format!("uavsim_connections_refused_total{{listener=\"{listener}\"}} ");
    scrape
        .lines()
        .find_map(|l| l.strip_prefix(name.as_str()))
        .map_or(0.0, |v| v.parse().unwrap())
}

/// Floods `addr` with half-sent requests: each beyond the cap closes the
/// oldest at once, an honest request is served meanwhile, the last ones are
/// closed after the header timeout, and gRPC works throughout.
async fn capped_listener(server: &Server, addr: SocketAddr, path: &str, name: &str) {
    let t0 = Instant::now();
    let mut flood = Vec::new();
    for _ in 0..CAP + EXTRA {
        flood.push(half_sent(addr, path).await);
    }
    let (evicted, held) = flood.split_at_mut(EXTRA);
    for s in evicted.iter_mut() {
        let t = closed_within(s, Duration::from_millis(500)).await;
        assert!(
            t.is_some(),
            "{name}: the oldest half-sent connection makes room at once"
        );
    }
    assert!(
        t0.elapsed() < HEADER_TIMEOUT,
        "checked before any timed out"
    );
    assert_eq!(
        refused(server, name),
        EXTRA as f64,
        "{name}: evictions counted"
    );
    // An honest request among the flood takes a half-sent one's place.
    let r = common::http::get(addr, path, &[]).await;
    assert_eq!(r.status, 200, "{name}: {}", r.body);
    // The gRPC port is untouched by it.
    client(server)
        .await
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    // The half-sent ones left are closed after the header timeout, not before
    // (but one, which the honest request took the place of).
    let mut closed = 0;
    for s in held.iter_mut() {
        let t = closed_within(s, HEADER_TIMEOUT * 3).await;
        let since = t0.elapsed();
        assert!(t.is_some(), "{name}: a half-sent request head is closed");
        if since >= HEADER_TIMEOUT - Duration::from_millis(200) {
            closed += 1;
        }
    }
    assert!(closed >= CAP - 1, "{name}: {closed} of {CAP} timed out");
}

#[tokio::test]
async fn the_viewer_listener_is_capped() {
    let server = start_with(capped()).await;
    let v = server.viewer_addr().unwrap();
    capped_listener(&server, v, "/api/sessions", "viewer").await;
    // Their slots came back: a fresh request is served.
    let r = common::http::get(v, "/api/sessions", &[]).await;
    assert_eq!(r.status, 200, "{}", r.body);
    // Connections in a request are never taken: with the cap's worth of
    // event streams open, a new connection is closed at once.
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 1, 1).await;
    let path = format!("/api/sessions/{s}/frames");
    let mut streams = Vec::new();
    for _ in 0..CAP {
        let e = common::http::Events::open(v, &path).await;
        assert_eq!(e.status, 200);
        streams.push(e);
    }
    let mut late = half_sent(v, "/api/sessions").await;
    assert!(
        closed_within(&mut late, Duration::from_millis(500))
            .await
            .is_some(),
        "a connection beyond busy ones is closed at once"
    );
    tokio::time::sleep(Duration::from_millis(60)).await;
    step(&mut c, &s, &a, actions(1)).await.unwrap();
    for e in streams.iter_mut() {
        assert!(e.next().await.is_some(), "the streams go on");
    }
    server.shutdown().await;
}

#[tokio::test]
async fn the_metrics_listener_is_capped() {
    let server = start_with(capped()).await;
    let m = server.metrics_addr().unwrap();
    capped_listener(&server, m, "/metrics", "metrics").await;
    // A kept-alive connection is served, then closed once it asks nothing
    // more within the header timeout.
    let mut s = TcpStream::connect(m).await.unwrap();
    s.write_all(b"GET /metrics HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    while !String::from_utf8_lossy(&got).contains("uavsim_sessions") {
        let n = tokio::time::timeout(Duration::from_secs(5), s.read(&mut buf))
            .await
            .expect("a response")
            .unwrap();
        assert!(n > 0, "the response ends early");
        got.extend_from_slice(&buf[..n]);
    }
    assert!(got.starts_with(b"HTTP/1.1 200 OK"));
    let t = closed_within(&mut s, HEADER_TIMEOUT * 3).await;
    assert!(
        t.is_some_and(|t| t >= HEADER_TIMEOUT - Duration::from_millis(200)),
        "an idle kept-alive connection is closed after the header timeout: {t:?}"
    );
    server.shutdown().await;
}

/// The status of one GET of `path`, or `None` when the connection was
/// closed before a response head came.
async fn try_get(addr: SocketAddr, path: &str) -> Option<u16> {
    let mut s = TcpStream::connect(addr).await.ok()?;
    let head = format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    s.write_all(head.as_bytes()).await.ok()?;
    let mut buf = [0u8; 12];
    tokio::time::timeout(Duration::from_secs(2), s.read_exact(&mut buf))
        .await
        .ok()?
        .ok()?;
    std::str::from_utf8(&buf[9..12]).ok()?.parse().ok()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn honest_requests_survive_a_reconnecting_flood() {
    let server = start_with(capped()).await;
    let v = server.viewer_addr().unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let mut flood = Vec::new();
    for _ in 0..200 {
        let stop = std::sync::Arc::clone(&stop);
        flood.push(tokio::spawn(async move {
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let Ok(mut s) = TcpStream::connect(v).await else {
                    continue;
                };
                let _ = s
                    .write_all(b"GET /api/sessions HTTP/1.1\r\nHost: x\r\n")
                    .await;
                let _ = closed_within(&mut s, Duration::from_secs(2)).await;
            }
        }));
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let before = refused(&server, "viewer");
    let mut lost = 0;
    for _ in 0..40 {
        if try_get(v, "/api/sessions").await != Some(200) {
            lost += 1;
        }
    }
    let churn = refused(&server, "viewer") - before;
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for f in flood {
        let _ = f.await;
    }
    assert!(churn > 200.0, "the flood was evicted only {churn} times");
    assert_eq!(
        lost, 0,
        "{lost} of 40 honest requests lost beside {churn} evictions"
    );
    server.shutdown().await;
}
