//! 1,000 concurrent sessions stepped at once, each its own world series, all
//! correct and independent (each matches a lone session of its seed).

mod common;

use std::time::Instant;

use common::*;

const SESSIONS: usize = 1000;
const STEPS: usize = 10;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_thousand_concurrent_sessions() {
    let server = start().await;
    // A few connections, many multiplexed streams each.
    let mut clients = Vec::new();
    for _ in 0..8 {
        clients.push(client(&server).await);
    }
    let t0 = Instant::now();
    let barrier = std::sync::Arc::new(tokio::sync::Barrier::new(SESSIONS));
    let mut tasks = Vec::new();
    for k in 0..SESSIONS {
        let mut c = clients[k % clients.len()].clone();
        let barrier = barrier.clone();
        tasks.push(tokio::spawn(async move {
            let (s, a, _) = ready_session(&mut c, 1, k as u64).await;
            // Everyone steps at once.
            barrier.wait().await;
            let mut last = None;
            for _ in 0..STEPS {
                last = Some(step(&mut c, &s, &a, actions(1)).await.expect("step"));
            }
            (k, last.unwrap())
        }));
    }
    let mut results = Vec::new();
    for t in tasks {
        results.push(t.await.unwrap());
    }
    let elapsed = t0.elapsed();
    assert_eq!(results.len(), SESSIONS);
    let listed = clients[0]
        .list_sessions(uavsim_proto::v1::ListSessionsRequest {
            page_size: 1000,
            page_token: String::new(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.sessions.len(), SESSIONS);
    assert!(listed.sessions.iter().all(|s| s.ticks == 1 + STEPS as u64));
    // Spot-check independence: sessions 0 and 999 replayed alone give the same replies.
    for &k in &[0usize, 999] {
        let mut c = clients[0].clone();
        let (s, a, _) = ready_session(&mut c, 1, k as u64).await;
        let mut last = None;
        for _ in 0..STEPS {
            last = Some(step(&mut c, &s, &a, actions(1)).await.unwrap());
        }
        let alone = last.unwrap();
        let crowd = &results[k].1;
        assert_eq!(alone.observations, crowd.observations);
        assert_eq!(alone.rewards, crowd.rewards);
    }
    eprintln!("{SESSIONS} sessions x {STEPS} steps in {elapsed:?}");
    server.shutdown().await;
}
