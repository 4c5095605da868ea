//! The barrier deadline: a lone agent waits at most the deadline, then gets
//! DEADLINE_EXCEEDED with nothing advanced and its action withdrawn; it can
//! retry. A role nobody joined blocks the tick the same way.

mod common;

use std::time::{Duration, Instant};

use common::*;
use tonic::Code;
use uavsim_proto::v1 as pb;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn waiting_agent_times_out_and_can_retry() {
    let mut cfg = config();
    cfg.barrier_deadline = Duration::from_millis(300);
    let server = start_with(cfg).await;
    let (s, mut ce, e, mut ci, i) = two_agents(&server, 2, 3, |_| {}).await;

    // Reset deadline: the evader resets alone.
    let t0 = Instant::now();
    assert_status(
        reset(&mut ce, &s, &e).await,
        Code::DeadlineExceeded,
        "nothing advanced",
    );
    let waited = t0.elapsed();
    assert!(
        waited >= Duration::from_millis(300) && waited < Duration::from_secs(3),
        "{waited:?}"
    );
    // Its reset was withdrawn: the interceptor alone now times out too
    // (rather than completing a tick with the stale reset).
    assert_status(
        reset(&mut ci, &s, &i).await,
        Code::DeadlineExceeded,
        "evader",
    );

    let (re, ri) = tokio::join!(reset(&mut ce, &s, &e), reset(&mut ci, &s, &i));
    let start = re.unwrap();
    assert_eq!(start.tick, ri.unwrap().tick);

    // Step deadline: nothing advanced, then a retry with the partner works.
    assert_status(
        step(&mut ce, &s, &e, actions(2)).await,
        Code::DeadlineExceeded,
        "interceptor",
    );
    let info = ce
        .get_session(pb::GetSessionRequest {
            session_id: s.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(info.ticks, start.tick, "nothing advanced");
    let (re, ri) = tokio::join!(
        step(&mut ce, &s, &e, actions(2)),
        step(&mut ci, &s, &i, actions(2))
    );
    let (re, ri) = (re.unwrap(), ri.unwrap());
    assert_eq!(re.tick, start.tick + 1);
    assert_eq!(ri.tick, start.tick + 1);
    assert_eq!(unpack_u32(&re.episode_steps), vec![1, 1]);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_role_not_joined_blocks_the_tick() {
    let mut cfg = config();
    cfg.barrier_deadline = Duration::from_millis(200);
    let server = start_with(cfg).await;
    let mut c = client(&server).await;
    let s = create(&mut c, create_req(pb::Scenario::Intercept, 1, 0)).await;
    let e = join(&mut c, &s, pb::Role::Evader).await;
    assert_status(
        reset(&mut c, &s, &e).await,
        Code::DeadlineExceeded,
        "interceptor (not joined)",
    );
    server.shutdown().await;
}
