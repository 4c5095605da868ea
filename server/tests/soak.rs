//! Soak: sessions stepping without pause plus constant session churn
//! (create, step, close), with the server's VmRSS sampled from /proc every
//! 500 ms. The RSS after warm-up must stay flat: the last third's median at
//! most 10 % + 8 MiB above the first third's. `soak_short_rss_flat` runs in
//! CI (8 s, debug binary); the long one is ignored:
//!
//! ```text
//! UAVSIM_SERVER_BIN=target/release/uavsim-server UAVSIM_SOAK_SECS=300 \
//!   cargo test -p uavsim-server --test soak -- --ignored --nocapture
//! ```

mod common;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::proc::Running;
use common::*;
use tonic::transport::Endpoint;
use uavsim_proto::v1::simulator_client::SimulatorClient;

fn median(v: &mut [u64]) -> u64 {
    v.sort_unstable();
    v[v.len() / 2]
}

async fn soak(secs: f64, sessions: u64, worlds: u32) {
    let mut srv = Running::start("127.0.0.1:0", &["--session-ttl", "30"]);
    let ch = Endpoint::from_shared(format!("http://{}", srv.addr))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let steps = Arc::new(AtomicU64::new(0));
    let churned = Arc::new(AtomicU64::new(0));
    let errors = Arc::new(AtomicU64::new(0));
    let mut tasks = Vec::new();
    for i in 0..sessions {
        let (ch, stop, steps, errors) = (ch.clone(), stop.clone(), steps.clone(), errors.clone());
        tasks.push(tokio::spawn(async move {
            let mut c = SimulatorClient::new(ch);
            let (s, a, _) = ready_session(&mut c, worlds, i).await;
            while !stop.load(Ordering::Relaxed) {
                match step(&mut c, &s, &a, actions(worlds as usize)).await {
                    Ok(_) => steps.fetch_add(1, Ordering::Relaxed),
                    Err(_) => errors.fetch_add(1, Ordering::Relaxed),
                };
            }
        }));
    }
    // Churn: sessions created, stepped, closed, and some left for the reaper.
    {
        let (ch, stop, churned, errors) =
            (ch.clone(), stop.clone(), churned.clone(), errors.clone());
        tasks.push(tokio::spawn(async move {
            let mut c = SimulatorClient::new(ch);
            let mut k = 0u64;
            while !stop.load(Ordering::Relaxed) {
                let (s, a, _) = ready_session(&mut c, 8, k).await;
                for _ in 0..5 {
                    if step(&mut c, &s, &a, actions(8)).await.is_err() {
                        errors.fetch_add(1, Ordering::Relaxed);
                    }
                }
                if c.close_session(close_req(&s)).await.is_err() {
                    errors.fetch_add(1, Ordering::Relaxed);
                }
                k += 1;
                churned.fetch_add(1, Ordering::Relaxed);
            }
        }));
    }
    let t0 = Instant::now();
    let mut samples: Vec<(f64, u64)> = Vec::new();
    while t0.elapsed().as_secs_f64() < secs {
        tokio::time::sleep(Duration::from_millis(500)).await;
        samples.push((t0.elapsed().as_secs_f64(), srv.rss_kib()));
    }
    stop.store(true, Ordering::Relaxed);
    for t in tasks {
        t.await.unwrap();
    }
    let total = steps.load(Ordering::Relaxed);
    let errs = errors.load(Ordering::Relaxed);
    // Warm-up: the first 20 % of the run.
    let warm: Vec<u64> = samples
        .iter()
        .filter(|(t, _)| *t >= secs * 0.2)
        .map(|(_, r)| *r)
        .collect();
    assert!(warm.len() >= 6, "too few samples: {samples:?}");
    let third = warm.len() / 3;
    let first = median(&mut warm[..third].to_vec());
    let last = median(&mut warm[warm.len() - third..].to_vec());
    let max = *warm.iter().max().unwrap();
    println!(
        "FIGURE soak: {secs:.0} s, {sessions} sessions x {worlds} worlds + churn ({} sessions created and closed): {total} steps ({:.0}/s, {:.0} world-steps/s), {errs} errors; VmRSS after warm-up: first-third median {:.1} MiB, last-third median {:.1} MiB, max {:.1} MiB",
        churned.load(Ordering::Relaxed),
        total as f64 / secs,
        total as f64 * worlds as f64 / secs,
        first as f64 / 1024.0,
        last as f64 / 1024.0,
        max as f64 / 1024.0,
    );
    println!(
        "RSS samples (s, MiB): {}",
        samples
            .iter()
            .map(|(t, r)| format!("{t:.0}:{:.1}", *r as f64 / 1024.0))
            .collect::<Vec<_>>()
            .join(" ")
    );
    assert_eq!(errs, 0);
    assert!(
        last as f64 <= first as f64 * 1.10 + 8.0 * 1024.0,
        "RSS grew from {first} KiB to {last} KiB"
    );
    srv.signal("TERM");
    assert!(srv.wait_exit(Duration::from_secs(10)).0.success());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn soak_short_rss_flat() {
    soak(8.0, 16, 16).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "minutes long: run by hand (see the module docs)"]
async fn soak_long_rss_flat() {
    let secs = std::env::var("UAVSIM_SOAK_SECS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300.0);
    let sessions = std::env::var("UAVSIM_SOAK_SESSIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64);
    soak(secs, sessions, 16).await;
}
