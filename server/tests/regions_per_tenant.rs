//! Shared step-results regions are capped per tenant (RESOURCE_EXHAUSTED,
//! `TENANT_QUOTA`, beyond `max_regions_per_tenant`) and live no longer than
//! their agent: leaving, disconnecting or closing the session frees them at
//! once, so one tenant that fills its cap and goes leaves the others theirs.

mod common;

use std::time::{Duration, Instant};

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;
use uavsim_server::TenantToken;

const CAP: usize = 3;

/// Regions open in this process (the server's): memfds by their name.
fn regions_open() -> usize {
    std::fs::read_dir("/proc/self/fd")
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .filter(|l| l.to_string_lossy().contains("uavsim-step-results"))
        .count()
}

/// Waits up to 5 s for `n` regions open.
async fn regions_become(n: usize) {
    let t0 = Instant::now();
    while regions_open() != n {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "{} regions open, not {n}",
            regions_open()
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// A one-world session of `c`'s tenant, joined: (session, agent, owner token).
async fn agent(c: &mut Authed) -> (String, String, String) {
    let created = c
        .create_session(create_req(pb::Scenario::FlyToPoint, 1, 1))
        .await
        .unwrap()
        .into_inner();
    let a = c
        .join_session(pb::JoinSessionRequest {
            session_id: created.session_id.clone(),
            role: pb::Role::Evader as i32,
            credential: created.owner_token.clone(),
        })
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    (created.session_id, a, created.owner_token)
}

async fn share(
    c: &mut Authed,
    (s, a, _): &(String, String, String),
) -> Result<pb::ShareStepResultsResponse, tonic::Status> {
    c.share_step_results(pb::ShareStepResultsRequest {
        session_id: s.clone(),
        agent_id: a.clone(),
    })
    .await
    .map(|r| r.into_inner())
}

#[tokio::test]
async fn a_tenant_at_its_cap_leaves_others_theirs_and_gets_them_back_at_once() {
    let mut cfg = config();
    cfg.tenants = vec![
        TenantToken::parse_line("alice tok-alice").unwrap(),
        TenantToken::parse_line("bob tok-bob").unwrap(),
    ];
    cfg.max_regions_per_tenant = CAP;
    let server = start_with(cfg).await;
    assert_eq!(regions_open(), 0);

    // Alice fills her cap; one more is refused, saying why; re-sharing an
    // agent that has one still works (it replaces it).
    let mut alice = as_token(&server, "tok-alice").await;
    let mut agents = Vec::new();
    for _ in 0..CAP {
        let a = agent(&mut alice).await;
        share(&mut alice, &a).await.unwrap();
        agents.push(a);
    }
    let extra = agent(&mut alice).await;
    let refused = share(&mut alice, &extra).await.unwrap_err();
    assert_eq!(refused.code(), Code::ResourceExhausted, "{refused:?}");
    assert!(
        refused.message().contains("3 shared step-results regions"),
        "{refused:?}"
    );
    let details = tonic_types::StatusExt::get_error_details(&refused);
    assert_eq!(details.error_info().unwrap().reason, "TENANT_QUOTA");
    share(&mut alice, &agents[0]).await.unwrap();
    assert_eq!(regions_open(), CAP);

    // Bob is not starved by Alice.
    let mut bob = as_token(&server, "tok-bob").await;
    let b = agent(&mut bob).await;
    share(&mut bob, &b).await.unwrap();
    regions_become(CAP + 1).await;

    // Leaving frees a region at once, and so does closing a session.
    let (s0, a0, _) = &agents[0];
    alice
        .leave_session(pb::LeaveSessionRequest {
            session_id: s0.clone(),
            agent_id: a0.clone(),
        })
        .await
        .unwrap();
    assert_eq!(regions_open(), CAP);
    let (s1, _, owner1) = &agents[1];
    alice
        .close_session(pb::CloseSessionRequest {
            session_id: s1.clone(),
            owner_token: owner1.clone(),
        })
        .await
        .unwrap();
    assert_eq!(regions_open(), CAP - 1);

    // Alice's connection goes: her last region goes with her agents, at once
    // (not at the session's idle TTL), and her whole cap is hers again.
    drop(alice);
    regions_become(1).await;
    let mut alice = as_token(&server, "tok-alice").await;
    for _ in 0..CAP {
        let a = agent(&mut alice).await;
        share(&mut alice, &a).await.unwrap();
    }
    share(&mut bob, &b).await.unwrap();
    regions_become(CAP + 1).await;
    server.shutdown().await;
}
