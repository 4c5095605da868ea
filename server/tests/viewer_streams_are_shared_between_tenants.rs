//! One tenant cannot take every viewer event stream: it holds at most its
//! share (429 beyond it) while another tenant still gets its stream, and a
//! stream whose browser stopped reading gives its slot back after the idle
//! timeout.

mod common;

use std::time::{Duration, Instant};

use common::http::{stuck, Events};
use common::*;
use tokio::io::AsyncReadExt;
use uavsim_proto::v1 as pb;
use uavsim_server::{ServerConfig, TenantToken};

/// More than the server's 32 stream slots.
const GREEDY: usize = 40;
const SHARE: usize = 4;

fn two_tenants() -> ServerConfig {
    ServerConfig {
        viewer_listen: Some("127.0.0.1:0".parse().unwrap()),
        viewer_streams_per_tenant: SHARE,
        tenants: vec![
            TenantToken::parse_line("alice tok-alice").unwrap(),
            TenantToken::parse_line("bob tok-bob").unwrap(),
        ],
        ..config()
    }
}

async fn session_of(server: &uavsim_server::Server, token: &'static str, n: u32) -> String {
    as_token(server, token)
        .await
        .create_session(create_req(pb::Scenario::FlyToPoint, n, 1))
        .await
        .unwrap()
        .into_inner()
        .session_id
}

#[tokio::test]
async fn a_tenant_holds_at_most_its_share_of_streams() {
    let server = start_with(two_tenants()).await;
    let v = server.viewer_addr().unwrap();
    let a = session_of(&server, "tok-alice", 2).await;
    let b = session_of(&server, "tok-bob", 2).await;

    // Alice opens more streams than the server has and reads none of them.
    let path = format!("/api/sessions/{a}/frames?token=tok-alice");
    let mut alice = Vec::new();
    for _ in 0..GREEDY {
        alice.push(Events::open(v, &path).await);
    }
    let ok = alice.iter().filter(|e| e.status == 200).count();
    let limited = alice.iter().filter(|e| e.status == 429).count();
    assert_eq!((ok, limited), (SHARE, GREEDY - SHARE), "alice's streams");

    // Bob still gets his.
    let bob = Events::open(v, &format!("/api/sessions/{b}/frames?token=tok-bob")).await;
    assert_eq!(bob.status, 200, "{}", bob.head);
    assert!(bob.head.contains("text/event-stream"), "{}", bob.head);
    drop(alice);
    server.shutdown().await;
}

#[tokio::test]
async fn a_stream_nobody_reads_gives_its_slot_back() {
    let idle = Duration::from_millis(1500);
    let server = start_with(ServerConfig {
        viewer_streams_per_tenant: 1,
        http_idle_timeout: idle,
        ..two_tenants()
    })
    .await;
    let v = server.viewer_addr().unwrap();
    let mut c = as_token(&server, "tok-alice").await;
    // 64 worlds: each frame is several KiB, so the stuck socket fills fast.
    let created = c
        .create_session(create_req(pb::Scenario::FlyToPoint, 64, 1))
        .await
        .unwrap()
        .into_inner();
    let s = created.session_id;
    let agent = c
        .join_session(pb::JoinSessionRequest {
            session_id: s.clone(),
            role: pb::Role::Evader as i32,
            credential: created.owner_token,
        })
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    c.reset(pb::ResetRequest {
        session_id: s.clone(),
        agent_id: agent.clone(),
        ..Default::default()
    })
    .await
    .unwrap();
    let path = format!("/api/sessions/{s}/frames?token=tok-alice");
    let mut stuck_viewer = stuck(v, &path).await;
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(Events::open(v, &path).await.status, 429, "the slot is held");

    // Frames flow until the stuck socket is full; then nothing moves on it.
    let t0 = Instant::now();
    let mut freed = None;
    while t0.elapsed() < idle * 4 {
        let req = pb::StepRequest {
            session_id: s.clone(),
            agent_id: agent.clone(),
            actions: actions(64),
            shared_results: false,
        };
        c.step(req).await.unwrap();
        tokio::time::sleep(Duration::from_millis(20)).await;
        let mut probe = Events::open(v, &path).await;
        if probe.status == 200 {
            assert!(
                probe.next().await.is_some(),
                "the new stream carries frames"
            );
            freed = Some(t0.elapsed());
            break;
        }
    }
    let freed = freed.expect("the stuck stream's slot comes back");
    assert!(
        freed >= idle,
        "freed after {freed:?}, not before the idle timeout"
    );
    // The stuck socket was closed: after the bytes it holds, EOF.
    let mut buf = vec![0u8; 1 << 16];
    let end = tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            match stuck_viewer.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(_) => {}
            }
        }
    })
    .await;
    assert!(end.is_ok(), "the stuck stream was closed");
    server.shutdown().await;
}
