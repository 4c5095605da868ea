//! Waiting at the barrier is use: a session whose agent just timed out
//! there is not reaped under it, so the retry finds its session.

mod common;

use std::time::Duration;

use common::*;
use tonic::Code;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_retry_after_the_barrier_deadline_finds_its_session() {
    let mut cfg = config();
    // The wait outlasts the idle TTL: before the fix the reaper closed the
    // session the moment the wait ended.
    cfg.barrier_deadline = Duration::from_millis(800);
    cfg.session_idle_ttl = Duration::from_millis(300);
    let server = start_with(cfg).await;
    let (s, mut ce, e, mut ci, i) = two_agents(&server, 1, 4, |_| {}).await;
    for _ in 0..2 {
        assert_status(
            reset(&mut ce, &s, &e).await,
            Code::DeadlineExceeded,
            "retry",
        );
        // The reaper runs every 75 ms: give it several turns.
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let (re, ri) = tokio::join!(reset(&mut ce, &s, &e), reset(&mut ci, &s, &i));
    re.unwrap();
    ri.unwrap();
    server.shutdown().await;
}
