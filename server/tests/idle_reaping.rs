//! Idle-session reaping: a session untouched for longer than the TTL is
//! closed by the server; one in use stays.

mod common;

use std::time::Duration;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_sessions_are_reaped() {
    let mut cfg = config();
    cfg.session_idle_ttl = Duration::from_millis(400);
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let idle = create(&mut c, create_req(pb::Scenario::FlyToPoint, 1, 0)).await;
    let (busy, a, _) = ready_session(&mut c, 1, 0).await;
    for _ in 0..12 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        step(&mut c, &busy, &a, actions(1)).await.unwrap();
    }
    assert_status(
        c.get_session(pb::GetSessionRequest { session_id: idle })
            .await,
        Code::NotFound,
        "no session",
    );
    let listed = c
        .list_sessions(pb::ListSessionsRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.sessions.len(), 1);
    assert_eq!(listed.sessions[0].session_id, busy);
    assert!(listed.sessions[0].idle_ms < 400);
    server.shutdown().await;
}
