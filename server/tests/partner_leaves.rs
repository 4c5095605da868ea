//! A waiting agent gets ABORTED when its partner leaves, drops its
//! connection, or the session is closed.

mod common;

use std::time::{Duration, Instant};

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn partner_leaving_aborts_the_waiter() {
    let server = start().await;
    let (s, mut ce, e, mut ci, i) = two_agents(&server, 2, 1, |_| {}).await;
    let (a, b) = tokio::join!(reset(&mut ce, &s, &e), reset(&mut ci, &s, &i));
    a.unwrap();
    b.unwrap();

    let (s2, e2) = (s.clone(), e.clone());
    let mut ce2 = ce.clone();
    let waiter = tokio::spawn(async move { step(&mut ce2, &s2, &e2, actions(2)).await });
    tokio::time::sleep(Duration::from_millis(150)).await;
    let t0 = Instant::now();
    ci.leave_session(pb::LeaveSessionRequest {
        session_id: s.clone(),
        agent_id: i.clone(),
    })
    .await
    .unwrap();
    let r = waiter.await.unwrap();
    assert!(
        t0.elapsed() < Duration::from_millis(1000),
        "aborted promptly"
    );
    assert_status(r, Code::Aborted, "partner interceptor left the session");
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn partner_dropping_its_connection_aborts_the_waiter() {
    let mut cfg = config();
    cfg.barrier_deadline = std::time::Duration::from_secs(10);
    let server = start_with(cfg).await;
    let (s, mut ce, e, ci, _i) = two_agents(&server, 2, 1, |_| {}).await;
    let (s2, e2) = (s.clone(), e.clone());
    let mut ce2 = ce.clone();
    let t0 = Instant::now();
    let waiter = tokio::spawn(async move { reset(&mut ce2, &s2, &e2).await });
    tokio::time::sleep(Duration::from_millis(150)).await;
    drop(ci); // the interceptor's only connection goes away
    let r = waiter.await.unwrap();
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "aborted before the deadline"
    );
    assert_status(r, Code::Aborted, "partner interceptor disconnected");
    // Its role is free again.
    let info = ce
        .get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.joined_roles, vec![pb::Role::Evader as i32]);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn closing_the_session_aborts_the_waiter() {
    let server = start().await;
    let (s, mut ce, e, mut ci, _i) = two_agents(&server, 1, 1, |_| {}).await;
    let (s2, e2) = (s.clone(), e.clone());
    let mut ce2 = ce.clone();
    let waiter = tokio::spawn(async move { reset(&mut ce2, &s2, &e2).await });
    tokio::time::sleep(Duration::from_millis(150)).await;
    ci.close_session(close_req(&s)).await.unwrap();
    assert_status(waiter.await.unwrap(), Code::Aborted, "closed");
    assert_status(reset(&mut ce, &s, &e).await, Code::NotFound, "no session");
    server.shutdown().await;
}
