//! A panic in a session's simulation becomes INTERNAL for that session
//! alone (which is closed); the server and its other sessions go on.

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panicking_tick_fails_only_its_session() {
    let mut cfg = config();
    // A 2-D world's step costs 6 units and its reset 8: one world's ticks
    // run inline, two worlds' (12 and 16) on the tick pool; both paths are hit.
    cfg.inline_max_cost = 10;
    let server = start_with(cfg).await;
    let fast_calls = Arc::new(AtomicUsize::new(0));
    let calls = Arc::clone(&fast_calls);
    server
        .registry()
        .set_tick_hook(Some(Arc::new(move |label: &str| {
            let fast_step = label == "fast" && calls.fetch_add(1, Ordering::SeqCst) == 1;
            if label == "boom" || fast_step {
                panic!("injected by the test");
            }
        })));
    let mut c = client(&server).await;
    let (good, ga, _) = ready_session(&mut c, 1, 1).await;
    for n in [1, 2] {
        let mut req = create_req(pb::Scenario::FlyToPoint, n, 7);
        req.label = "boom".into();
        let s = create(&mut c, req).await;
        let a = join(&mut c, &s, pb::Role::Evader).await;
        assert_status(reset(&mut c, &s, &a).await, Code::Internal, "panicked");
        assert_status(
            step(&mut c, &s, &a, actions(n as usize)).await,
            Code::NotFound,
            "closed",
        );
        // The healthy session, on the same connection, goes on.
        step(&mut c, &good, &ga, actions(1)).await.unwrap();
    }
    // The single-agent fast path (a step inline without the barrier): its
    // reset (the hook's first call) passes, its first step panics.
    let mut req = create_req(pb::Scenario::FlyToPoint, 1, 8);
    req.label = "fast".into();
    let s = create(&mut c, req).await;
    let a = join(&mut c, &s, pb::Role::Evader).await;
    reset(&mut c, &s, &a).await.unwrap();
    assert_status(
        step(&mut c, &s, &a, actions(1)).await,
        Code::Internal,
        "panicked",
    );
    assert_status(
        step(&mut c, &s, &a, actions(1)).await,
        Code::NotFound,
        "closed",
    );
    step(&mut c, &good, &ga, actions(1)).await.unwrap();
    let listed = c.list_sessions(list_req()).await.unwrap().into_inner();
    assert_eq!(
        listed.sessions.len(),
        1,
        "only the healthy session is listed"
    );
    server.shutdown().await;
}
