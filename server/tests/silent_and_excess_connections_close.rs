//! A connection that sends no HTTP/2 preface within the handshake timeout is
//! closed, and connections beyond the cap are closed at once; a client that
//! speaks is served past both.

mod common;

use std::time::{Duration, Instant};

use common::*;
use tokio::io::AsyncReadExt;
use tokio::net::TcpStream;
use uavsim_proto::v1 as pb;

/// Time until the server closes `s` (reads EOF or an error), at most `limit`.
async fn closed_after(s: &mut TcpStream, limit: Duration) -> Option<Duration> {
    let t0 = Instant::now();
    let mut buf = [0u8; 256];
    loop {
        match tokio::time::timeout(limit.saturating_sub(t0.elapsed()), s.read(&mut buf)).await {
            Err(_) => return None,
            Ok(Ok(0)) | Ok(Err(_)) => return Some(t0.elapsed()),
            Ok(Ok(_)) => {} // the server's SETTINGS frame
        }
    }
}

#[tokio::test]
async fn silent_connections_time_out() {
    let mut cfg = config();
    cfg.handshake_timeout = Duration::from_millis(300);
    let server = start_with(cfg).await;
    let mut silent = TcpStream::connect(server.local_addr()).await.unwrap();
    let t = closed_after(&mut silent, Duration::from_secs(3))
        .await
        .expect("a silent connection is closed");
    assert!(t >= Duration::from_millis(250), "{t:?}");
    // A real client outlives the handshake timeout.
    let mut c = client(&server).await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    c.get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    assert_eq!(server.connections().live(), 1);
    server.shutdown().await;
}

#[tokio::test]
async fn connections_beyond_the_cap_are_closed_at_once() {
    let mut cfg = config();
    cfg.max_connections = 2;
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let _held = TcpStream::connect(server.local_addr()).await.unwrap();
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut extra = TcpStream::connect(server.local_addr()).await.unwrap();
    let t = closed_after(&mut extra, Duration::from_secs(2))
        .await
        .expect("the third connection is closed");
    assert!(t < Duration::from_millis(500), "{t:?}");
    c.get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    drop(_held);
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut again = client(&server).await;
    again
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    server.shutdown().await;
}
