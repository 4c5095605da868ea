//! NOT_FOUND: unknown sessions and unknown agent ids.

mod common;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn unknown_sessions_and_agents_are_not_found() {
    let server = start().await;
    let mut c = client(&server).await;
    let (s, a, _) = ready_session(&mut c, 1, 1).await;

    assert_status(
        step(&mut c, "s-nope", &a, actions(1)).await,
        Code::NotFound,
        "no session",
    );
    assert_status(
        reset(&mut c, "s-nope", &a).await,
        Code::NotFound,
        "no session",
    );
    assert_status(
        c.get_session(pb::GetSessionRequest {
            session_id: "s-nope".into(),
        })
        .await,
        Code::NotFound,
        "no session",
    );
    assert_status(
        c.close_session(close_req("s-nope")).await,
        Code::NotFound,
        "no session",
    );
    assert_status(
        c.join_session(pb::JoinSessionRequest {
            credential: String::new(),
            session_id: "s-nope".into(),
            role: pb::Role::Evader as i32,
        })
        .await,
        Code::NotFound,
        "no session",
    );
    // An agent id that never joined this session; the message says that an
    // agent is bound to its connection (what a connection-per-call client meets).
    assert_status(
        step(&mut c, &s, "a-stranger", actions(1)).await,
        Code::NotFound,
        "belongs to the connection it joined on",
    );
    assert_status(
        reset(&mut c, &s, "a-stranger").await,
        Code::NotFound,
        "has not joined",
    );
    assert_status(
        c.leave_session(pb::LeaveSessionRequest {
            session_id: s.clone(),
            agent_id: "a-stranger".into(),
        })
        .await,
        Code::NotFound,
        "has not joined",
    );
    // An agent of another session.
    let (_s2, a2, _) = ready_session(&mut c, 1, 2).await;
    assert_status(
        step(&mut c, &s, &a2, actions(1)).await,
        Code::NotFound,
        "has not joined",
    );
    // The real agent still steps.
    step(&mut c, &s, &a, actions(1)).await.unwrap();
    server.shutdown().await;
}
