//! ALREADY_EXISTS: a taken role cannot be joined twice.

mod common;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test]
async fn a_taken_role_cannot_be_joined_twice() {
    let server = start().await;
    let mut c = client(&server).await;
    let mut other = client(&server).await;
    let s = create(&mut c, create_req(pb::Scenario::Intercept, 2, 0)).await;
    join(&mut c, &s, pb::Role::Evader).await;
    let r = other
        .join_session(pb::JoinSessionRequest {
            credential: cred(&s),
            session_id: s.clone(),
            role: pb::Role::Evader as i32,
        })
        .await;
    assert_status(r, Code::AlreadyExists, "role evader");
    // The other role is still free.
    join(&mut other, &s, pb::Role::Interceptor).await;
    let r = c
        .join_session(pb::JoinSessionRequest {
            credential: cred(&s),
            session_id: s.clone(),
            role: pb::Role::Interceptor as i32,
        })
        .await;
    assert_status(r, Code::AlreadyExists, "already taken");
    server.shutdown().await;
}
