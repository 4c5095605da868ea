//! Load shedding and memory caps: RPCs beyond the per-connection and the
//! server-wide in-flight limits are answered at once with
//! RESOURCE_EXHAUSTED (never queued), the server keeps serving the rest,
//! and the total-worlds cap bounds what all sessions may hold.

mod common;

use std::time::{Duration, Instant};

use bytes::Bytes;
use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

/// `k` intercept sessions with only the evader joined (on `c`): an evader
/// reset then waits for a partner that never comes, for the barrier deadline.
async fn waiting_sessions(c: &mut Client, k: usize) -> Vec<(String, String)> {
    let mut v = Vec::new();
    for i in 0..k {
        let s = create(c, create_req(pb::Scenario::Intercept, 1, i as u64)).await;
        let a = join(c, &s, pb::Role::Evader).await;
        v.push((s, a));
    }
    v
}

fn blocked_reset(
    c: &Client,
    s: &str,
    a: &str,
) -> tokio::task::JoinHandle<Result<(), tonic::Status>> {
    let mut c = c.clone();
    let req = pb::ResetRequest {
        session_id: s.to_string(),
        agent_id: a.to_string(),
        mask: Bytes::new(),
        seed: None,
    };
    tokio::spawn(async move { c.reset(req).await.map(|_| ()) })
}

#[tokio::test]
async fn per_connection_limit_sheds_with_resource_exhausted() {
    let mut cfg = config();
    cfg.max_concurrent_rpcs_per_connection = 2;
    cfg.barrier_deadline = Duration::from_millis(1500);
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let sessions = waiting_sessions(&mut c, 3).await;
    // Two RPCs wait in their ticks on this connection...
    let held: Vec<_> = sessions[..2]
        .iter()
        .map(|(s, a)| blocked_reset(&c, s, a))
        .collect();
    tokio::time::sleep(Duration::from_millis(300)).await;
    // ...so a third one on it is shed at once, not queued.
    let t0 = Instant::now();
    let r = c
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .map(|_| ());
    assert_status(
        r,
        Code::ResourceExhausted,
        "this connection is at its limit",
    );
    assert!(
        t0.elapsed() < Duration::from_millis(500),
        "{:?}",
        t0.elapsed()
    );
    // Another connection is not affected.
    let mut other = client(&server).await;
    other
        .get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    // When the held RPCs end (DEADLINE_EXCEEDED: no partner), the connection serves again.
    for h in held {
        assert_status(h.await.unwrap(), Code::DeadlineExceeded, "no partner");
    }
    c.get_server_info(pb::GetServerInfoRequest {})
        .await
        .unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn server_wide_limit_sheds_with_resource_exhausted_and_counts_it() {
    let mut cfg = config();
    cfg.max_concurrent_rpcs = 2;
    cfg.barrier_deadline = Duration::from_millis(1500);
    let server = start_with(cfg).await;
    let mut c1 = client(&server).await;
    let sessions = waiting_sessions(&mut c1, 2).await;
    let c2 = client(&server).await;
    let held = vec![
        blocked_reset(&c1, &sessions[0].0, &sessions[0].1),
        blocked_reset(&c2, &sessions[1].0, &sessions[1].1),
    ];
    tokio::time::sleep(Duration::from_millis(300)).await;
    // A third RPC on any connection is shed.
    let mut c3 = client(&server).await;
    let t0 = Instant::now();
    let r = c3.list_sessions(list_req()).await.map(|_| ());
    assert_eq!(r.unwrap_err().code(), Code::ResourceExhausted);
    assert!(t0.elapsed() < Duration::from_millis(500));
    assert!(server.metrics().errors_with(Code::ResourceExhausted) >= 1);
    for h in held {
        assert_eq!(h.await.unwrap().unwrap_err().code(), Code::DeadlineExceeded);
    }
    c3.list_sessions(list_req()).await.unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn total_worlds_cap_bounds_all_sessions() {
    let mut cfg = config();
    cfg.max_total_worlds = 10;
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let s1 = create(&mut c, create_req(pb::Scenario::FlyToPoint, 6, 0)).await;
    assert_status(
        c.create_session(create_req(pb::Scenario::FlyToPoint, 5, 0))
            .await,
        Code::ResourceExhausted,
        "max_total_worlds of 10",
    );
    let s2 = create(&mut c, create_req(pb::Scenario::FlyToPoint, 4, 0)).await;
    assert_eq!(server.registry().total_worlds(), 10);
    c.close_session(close_req(&s1)).await.unwrap();
    create(&mut c, create_req(pb::Scenario::FlyToPoint, 5, 0)).await;
    assert_eq!(server.registry().total_worlds(), 9);
    // The existing sessions keep working.
    let a = join(&mut c, &s2, pb::Role::Evader).await;
    reset(&mut c, &s2, &a).await.unwrap();
    step(&mut c, &s2, &a, actions(4)).await.unwrap();
    server.shutdown().await;
}
