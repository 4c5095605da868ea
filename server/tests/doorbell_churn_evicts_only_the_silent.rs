//! A flood of doorbell connections that never say hello, reconnecting as
//! fast as the server closes them, evicts only its own kind: an honest agent,
//! which sends its hello as it connects, gets its doorbell every time.
#![cfg(target_os = "linux")]

mod common;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use common::doorbell::*;
use common::*;
use tokio::io::AsyncReadExt;

/// Silent reconnecting clients, far more than the 64 places owing a hello.
const FLOODERS: usize = 300;
const HONEST_TRIES: usize = 40;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn honest_hellos_survive_a_reconnecting_flood() {
    let server = start().await;
    let mut c = client(&server).await;
    // The agent's first socket, closed again: its share of 4 stays free.
    let (s, a, region, first) = bound(&mut c, 1, 1).await;
    drop(first);
    let stop = Arc::new(AtomicBool::new(false));
    let evictions = Arc::new(AtomicU64::new(0));
    let mut flood = Vec::new();
    for _ in 0..FLOODERS {
        let (address, stop, evictions) = (
            region.doorbell.clone(),
            Arc::clone(&stop),
            Arc::clone(&evictions),
        );
        flood.push(tokio::spawn(async move {
            while !stop.load(Ordering::Relaxed) {
                let mut sock = connect(&address).await;
                let mut buf = [0u8; 16];
                // Wait to be closed (evicted), then come straight back.
                let r = tokio::time::timeout(Duration::from_secs(2), sock.read(&mut buf)).await;
                if matches!(r, Ok(Ok(0)) | Ok(Err(_))) {
                    evictions.fetch_add(1, Ordering::Relaxed);
                }
            }
        }));
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut refused = 0;
    for _ in 0..HONEST_TRIES {
        let mut sock = connect(&region.doorbell).await;
        let ok = tokio::time::timeout(Duration::from_secs(2), async {
            use tokio::io::AsyncWriteExt;
            sock.write_all(&hello(region.token, &s, &a)).await.is_ok() && accepted(&mut sock).await
        })
        .await
        .unwrap_or(false);
        if !ok {
            refused += 1;
        }
        // The doorbell allows 4 sockets per agent: give this one back.
        drop(sock);
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    stop.store(true, Ordering::Relaxed);
    for f in flood {
        let _ = f.await;
    }
    let churn = evictions.load(Ordering::Relaxed);
    // Meaningful only if the flood churned the places the honest one needs.
    assert!(churn > 500, "the flood was evicted only {churn} times");
    assert_eq!(
        refused, 0,
        "{refused} of {HONEST_TRIES} honest hellos lost beside {churn} evictions"
    );
    server.shutdown().await;
}

/// True when the server answered the hello with tick 0 (not a refusal, nor
/// a close).
async fn accepted(s: &mut tokio::net::UnixStream) -> bool {
    match s.read_u8().await {
        Ok(0) => s.read_u64_le().await.is_ok_and(|t| t == 0),
        _ => false,
    }
}
