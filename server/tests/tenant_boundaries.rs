//! A tenant reaches only its own sessions and agents: tenant B (or the
//! admin) holding A's session and agent ids gets NOT_FOUND, worded as for an
//! unknown session, on every agent-scoped RPC and stream request, and A's
//! agent goes on stepping with its results in its own region.

mod common;

use bytes::Bytes;
use common::region::read_region;
use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;
use uavsim_server::{BearerToken, TenantToken};

/// Asserts `r` is the NOT_FOUND an unknown session `s` gets.
#[track_caller]
fn hidden<T: std::fmt::Debug>(r: Result<T, tonic::Status>, s: &str) {
    assert_status(r, Code::NotFound, &format!("no session {s:?}"));
}

/// Every agent-scoped call of `c` on session `s` and agent `a` is NOT_FOUND.
async fn all_hidden(c: &mut Authed, s: &str, a: &str) {
    let (sid, aid) = (s.to_string(), a.to_string());
    let step = pb::StepRequest {
        session_id: sid.clone(),
        agent_id: aid.clone(),
        actions: actions(2),
        shared_results: false,
    };
    let reset = pb::ResetRequest {
        session_id: sid.clone(),
        agent_id: aid.clone(),
        mask: Bytes::new(),
        seed: None,
    };
    hidden(c.step(step.clone()).await, s);
    hidden(
        c.step(pb::StepRequest {
            shared_results: true,
            ..step.clone()
        })
        .await,
        s,
    );
    hidden(c.reset(reset.clone()).await, s);
    let states = pb::GetWorldStatesRequest {
        session_id: sid.clone(),
        agent_id: aid.clone(),
    };
    hidden(c.get_world_states(states).await, s);
    let share = pb::ShareStepResultsRequest {
        session_id: sid.clone(),
        agent_id: aid.clone(),
    };
    hidden(c.share_step_results(share).await, s);
    let leave = pb::LeaveSessionRequest {
        session_id: sid.clone(),
        agent_id: aid.clone(),
    };
    hidden(c.leave_session(leave).await, s);
    let join = pb::JoinSessionRequest {
        session_id: sid.clone(),
        role: pb::Role::Interceptor as i32,
        credential: String::new(),
    };
    hidden(c.join_session(join).await, s);
    // The stream answers each request in band, the same way.
    let requests = vec![
        pb::StreamRequest {
            request_id: 1,
            kind: Some(pb::stream_request::Kind::Step(step)),
        },
        pb::StreamRequest {
            request_id: 2,
            kind: Some(pb::stream_request::Kind::Reset(reset)),
        },
    ];
    let mut out = c
        .step_stream(tokio_stream::iter(requests))
        .await
        .unwrap()
        .into_inner();
    for id in [1, 2] {
        let r = out.message().await.unwrap().expect("an answer per request");
        assert_eq!(r.request_id, id);
        let Some(pb::stream_response::Kind::Error(e)) = r.kind else {
            panic!("stream request {id} was answered {:?}", r.kind);
        };
        assert_eq!(e.code, Code::NotFound as i32, "{e:?}");
        assert_eq!(e.message, format!("no session {s:?}"));
    }
}

#[tokio::test]
async fn another_tenant_cannot_reach_a_session_or_its_agent() {
    let mut cfg = config();
    cfg.tenants = vec![
        TenantToken::parse_line("alice tok-alice").unwrap(),
        TenantToken::parse_line("bob tok-bob").unwrap(),
    ];
    cfg.admin_token = Some(BearerToken::new("tok-admin").unwrap());
    let server = start_with(cfg).await;
    let mut alice = as_token(&server, "tok-alice").await;
    let mut bob = as_token(&server, "tok-bob").await;
    let mut admin = as_token(&server, "tok-admin").await;

    let created = alice
        .create_session(create_req(pb::Scenario::FlyToPoint, 2, 7))
        .await
        .unwrap()
        .into_inner();
    let s = created.session_id.clone();
    let a = alice
        .join_session(pb::JoinSessionRequest {
            session_id: s.clone(),
            role: pb::Role::Evader as i32,
            credential: created.owner_token.clone(),
        })
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    let reset = pb::ResetRequest {
        session_id: s.clone(),
        agent_id: a.clone(),
        mask: Bytes::new(),
        seed: None,
    };
    assert_eq!(alice.reset(reset).await.unwrap().into_inner().tick, 1);
    let region = alice
        .share_step_results(pb::ShareStepResultsRequest {
            session_id: s.clone(),
            agent_id: a.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    let shared_step = pb::StepRequest {
        session_id: s.clone(),
        agent_id: a.clone(),
        actions: actions(2),
        shared_results: true,
    };
    let first = alice.step(shared_step.clone()).await.unwrap().into_inner();
    assert_eq!(first.tick, 2);
    let before = read_region(&region.path, region.token, 2);

    // Bob, and the admin, know both ids: to them the session does not exist.
    all_hidden(&mut bob, &s, &a).await;
    all_hidden(&mut admin, &s, &a).await;
    // An unknown id is answered in the same words.
    all_hidden(&mut bob, "s0-nothing", &a).await;
    // The admin still describes every session.
    admin
        .get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await
        .unwrap();

    // Alice's agent is untouched: nothing stepped, reset or left, and its
    // results still land in its own region.
    let info = alice
        .get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.ticks, 2, "only Alice's reset and step ticked");
    let next = alice.step(shared_step).await.unwrap().into_inner();
    assert_eq!(next.tick, 3);
    assert!(next.shared_results && next.observations.is_empty());
    let after = read_region(&region.path, region.token, 3);
    assert_eq!(after[0].len(), before[0].len(), "a whole observation array");
    assert_ne!(after[0], before[0], "the region holds the new step");
    alice
        .get_world_states(pb::GetWorldStatesRequest {
            session_id: s.clone(),
            agent_id: a.clone(),
        })
        .await
        .unwrap();
    server.shutdown().await;
}

#[tokio::test]
async fn a_partner_tenant_reaches_only_its_own_agent() {
    let mut cfg = config();
    cfg.tenants = vec![
        TenantToken::parse_line("alice tok-alice").unwrap(),
        TenantToken::parse_line("bob tok-bob").unwrap(),
    ];
    let server = start_with(cfg).await;
    let mut alice = as_token(&server, "tok-alice").await;
    let mut bob = as_token(&server, "tok-bob").await;
    let created = alice
        .create_session(create_req(pb::Scenario::Intercept, 1, 2))
        .await
        .unwrap()
        .into_inner();
    let s = created.session_id.clone();
    let join = |role: pb::Role, credential: &str| pb::JoinSessionRequest {
        session_id: s.clone(),
        role: role as i32,
        credential: credential.into(),
    };
    let e = alice
        .join_session(join(pb::Role::Evader, &created.owner_token))
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    // Bob was handed the join secret: he plays the interceptor.
    let i = bob
        .join_session(join(pb::Role::Interceptor, &created.join_secret))
        .await
        .unwrap()
        .into_inner()
        .agent_id;
    // Each reaches the session, but not the other's agent.
    for (c, other) in [(&mut bob, &e), (&mut alice, &i)] {
        assert_status(
            c.leave_session(pb::LeaveSessionRequest {
                session_id: s.clone(),
                agent_id: other.clone(),
            })
            .await,
            Code::NotFound,
            "has not joined",
        );
        c.get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await
        .unwrap();
    }
    // Both agents are still there and tick together.
    let reset = |a: &str| pb::ResetRequest {
        session_id: s.clone(),
        agent_id: a.to_string(),
        mask: Bytes::new(),
        seed: None,
    };
    let (ra, rb) = tokio::join!(alice.reset(reset(&e)), bob.reset(reset(&i)));
    assert_eq!(ra.unwrap().into_inner().tick, 1);
    assert_eq!(rb.unwrap().into_inner().tick, 1);
    server.shutdown().await;
}
